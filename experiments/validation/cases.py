"""What the validator checks: the angles, tolerances, light sources, puddles and its configuration."""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from typing import Any

from polarwater_detector.errors import ConfigError
from polarwater_simulator import physics
from polarwater_simulator.water_slab import MU_MAPPINGS, WaterSlab, single_pass

FULL_ANGLES = (*(float(a) for a in range(0, 90, 5)), 89.0)
QUICK_ANGLES = (0.0, 20.0, 40.0, 60.0, 70.0, 80.0, 85.0, 89.0)
SOURCE_AXIS = (0.0, 1.0, 0.0)  # horizontal, perpendicular to the camera's reflection plane
# Low, so that the water seen at grazing angles is near the origin: Mitsuba offsets a ray leaving a
# surface by 8.9e-5 (1 + max|p|) m, which at 11 m (85 deg seen from 1 m) skipped ~1 mm of a 1 cm
# puddle (0.3 optical depth at tau = 3) and biased the render there.
CAMERA_HEIGHT_M = 0.02
STRIP_FOV_DEG = 96.0
STRIP_PITCH_DEG = 44.0
SUPERSAMPLE = 4
REL_TOLERANCE = 0.005
LOBE_TOLERANCE = 0.0025  # the noise-free reflected lobe: flags a 0.5 % error where 3 SE < 0.25 %
MAX_ANGLE_DEG = 89.5  # bins keep pixels (and their footprints) below the horizon
N_SE = 3.0
MODEL_TARGET = 0.05
METER_BATCHES = 8
# Sweep samples per puddle, fixed before any render from the slab model's predicted return p
# (:func:`sweep_spp`): a bin's relative standard error goes as 1 / sqrt(p * spp), so spp is scaled
# by SWEEP_REFERENCE_RETURN / p, clamped to [1, SWEEP_MAX_SPP_FACTOR] x the base ``sweep_spp``
# and rounded to a power of two in log2.
SWEEP_REFERENCE_RETURN = 0.25
SWEEP_MAX_SPP_FACTOR = 4
PARAMETERS = ("measured", *MU_MAPPINGS)


@dataclass(frozen=True)
class Source:
    """A uniform light source: energy split and its Mitsuba polarization."""

    E_perp_S: float
    E_par_S: float
    dop: float
    angle_deg: float


SOURCES = {
    "unpolarized": Source(0.5, 0.5, 0.0, 0.0),
    "perp80": Source(0.9, 0.1, 0.8, 0.0),
    "par80": Source(0.1, 0.9, 0.8, 90.0),
}

# the first generation's puddle (single_pass of mu_p = mu_b = 0.2), now defined by its optics
DEFAULT_PUDDLE = single_pass(0.2, 0.2)

SWEEP = (
    WaterSlab(0.05, 0.90, 0.50, depth_m=0.02, ior=1.333),
    WaterSlab(0.10, 0.99, 0.00, depth_m=0.05, ior=1.340),
    WaterSlab(0.20, 0.50, 0.30, depth_m=0.10, ior=1.330),
    WaterSlab(0.30, 0.80, 0.10, depth_m=0.01, ior=1.335),
    WaterSlab(0.50, 0.95, 0.40, depth_m=0.03, ior=1.333, g=0.3),
    WaterSlab(0.70, 0.60, 0.50, depth_m=0.08, ior=1.338),
    WaterSlab(1.00, 0.99, 0.20, depth_m=0.04, ior=1.330),
    WaterSlab(1.30, 0.70, 0.00, depth_m=0.06, ior=1.340),
    WaterSlab(1.70, 0.90, 0.30, depth_m=0.02, ior=1.333, g=0.5),
    WaterSlab(2.00, 0.50, 0.10, depth_m=0.10, ior=1.336),
    WaterSlab(2.50, 0.97, 0.50, depth_m=0.05, ior=1.332),
    WaterSlab(3.00, 0.85, 0.25, depth_m=0.01, ior=1.340),
)


@dataclass(frozen=True)
class ValidationConfig:
    """What the validator renders; ``quick`` gives a small, fast version."""

    quick: bool = False
    n: float = physics.N_WATER
    parameters: str = "measured"
    mu_particles: float = 0.2
    mu_bottom: float = 0.2
    puddle: WaterSlab = DEFAULT_PUDDLE
    spp: int = 512
    sweep_spp: int = 256
    meter_spp: int = 1 << 21
    rows: int = 1024
    columns: int = 8
    seed: int = 0
    angles_deg: tuple[float, ...] = field(default=FULL_ANGLES)

    @classmethod
    def create(
        cls,
        quick: bool = False,
        spp: int | None = None,
        seed: int = 0,
        n: float = physics.N_WATER,
        parameters: str = "measured",
    ) -> ValidationConfig:
        """Build the full (default) or quick configuration, with optional overrides."""
        base: dict[str, Any] = (
            dict(spp=128, sweep_spp=64, meter_spp=1 << 17, rows=256, columns=4, angles_deg=QUICK_ANGLES)
            if quick
            else {}
        )
        if spp is not None:
            base.update(spp=spp, sweep_spp=spp)
        return cls(quick=quick, seed=seed, n=n, parameters=parameters, **base)

    def __post_init__(self) -> None:
        if self.spp <= 0 or self.sweep_spp <= 0 or self.meter_spp < METER_BATCHES:
            raise ConfigError(f"spp must be > 0, got {self.spp}")
        if not self.n > 0:
            raise ConfigError(f"n must be > 0, got {self.n}")
        if self.parameters not in PARAMETERS:
            raise ConfigError(f"--parameters must be one of {', '.join(PARAMETERS)}, got {self.parameters!r}")
        if len(self.angles_deg) < 2 or min(self.angles_deg) < 0 or max(self.angles_deg) >= 90:
            raise ValueError("angles_deg must hold at least two angles in [0, 90)")

    @property
    def bin_half_width_deg(self) -> float:
        """Half width of the angle bins of the validation [deg]."""
        return 0.25 if self.rows >= 1024 else 0.5

    @property
    def sweep_bin_half_width_deg(self) -> float:
        """Half width of the sweep's angle bins [deg]: wide, for 8x the pixels at a quarter of the spp."""
        return 2.0

    def slab(self) -> WaterSlab:
        """Return the rendered puddle: the configured optics, or ``mu`` through a named mapping."""
        if self.parameters == "measured":
            return replace(self.puddle, ior=self.n)
        return MU_MAPPINGS[self.parameters](self.mu_particles, self.mu_bottom, ior=self.n)
