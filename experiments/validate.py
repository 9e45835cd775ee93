"""The energy-model validator: the paper's Fig. 4 from the models and from renders.

One strip camera looks down at a laterally infinite puddle (see
:mod:`polarwater_simulator.water_slab`); every image row sees the water at a different
reflection angle, so one render per light source gives the whole curve. The
camera is level (no roll) and its image rows lie in the vertical reflection
plane, so ``E_perp = (S0 + S1) / 2`` and ``E_par = (S0 - S1) / 2``. Rows above
the horizon see the source itself and normalize the render to the source's
radiance (total 1, as in the model).

Parameters with a definition. The paper's ``mu_particles`` and ``mu_bottom``
are fractions of the entering energy F^S that particles and the bottom send
back. The validator measures them with an irradiance meter just below the
surface (:meth:`WaterSlab.irradiance_meter`): ``mu_p + mu_b`` is the upwelling
flux there over the flux that entered, and ``mu_particles`` the same with the
bottom black; ``mu_bottom`` is the rest, what the bottom adds in this puddle.
``parameters="single_pass"`` instead takes ``mu`` as given and builds the
slab from them (the first generation's mapping, for its old figures).

Models (:data:`MODELS`): ``model`` is the paper's eqs ``reflr_energy_*`` with
these ``mu``; ``refined`` is the adding-doubling slab
(:mod:`polarwater_simulator.radiative_transfer`), which takes the puddle's
physical properties; ``refined_v1`` is the first generation's refinement
(:func:`polarwater_simulator.physics.reflected_energy_refined`), fed the single-pass
``mu`` of the measured ones (:func:`polarwater_simulator.physics.single_pass_mu`; before
2026-12-23 it took the measured ``mu`` and counted the internal reflections twice, 1.05-2.04x
the adding-doubling code). It assumes isotropic upwelling radiance: exact for clear water over
a Lambertian bottom, up to 1.8x the adding-doubling radiance at normal exit for a thin,
bright particle layer over a black bottom, whose upwelling radiance brightens towards grazing.

Cases: ``unpolarized``, ``perp80``, ``par80`` (the paper's three sources);
``specular`` (clear water over a black bottom) is rendered three ways: the
full dielectric (noisy: it picks reflection or refraction at random), its
reflected lobe alone (noise free, checked at 0.5 %) and its transmitted lobe
alone (must return nothing). ``specular_mirror`` is Mitsuba's smooth
``conductor`` at eta = n, k = 0, an independent noise-free Fresnel mirror.

``run_sweep`` repeats the three sources over :data:`SWEEP` puddles and
records the models' errors per angle.
"""

from __future__ import annotations

import logging
from collections.abc import Callable, Iterable
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np
from polarwater_detector.errors import ConfigError
from polarwater_detector.fileio import ensure_folder, read_json, write_json
from polarwater_simulator import physics
from polarwater_simulator import radiative_transfer as rt
from polarwater_simulator.camera import PinholeCamera
from polarwater_simulator.render import perp_par, render_stokes, stokes_integrator
from polarwater_simulator.sky import hemisphere_quadrature
from polarwater_simulator.water_slab import MU_MAPPINGS, WaterSlab, single_pass
from tqdm import tqdm

log = logging.getLogger(__name__)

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


def strip_camera(config: ValidationConfig) -> PinholeCamera:
    """Build the level, downward-pitched strip camera whose rows span 0..90 deg."""
    focal = (config.rows / 2) / np.tan(np.radians(STRIP_FOV_DEG / 2))
    return PinholeCamera.from_size(
        width=config.columns,
        height=config.rows,
        focal_px=focal,
        position=(0.0, 0.0, CAMERA_HEIGHT_M),
        pitch_deg=STRIP_PITCH_DEG,
    )


def _source_entry(mi: Any, source: Source) -> dict[str, Any]:
    return {
        "type": "polarized_source",
        "dop": source.dop,
        "angle": source.angle_deg,
        "axis": mi.ScalarVector3f(*SOURCE_AXIS),
    }


def _scene_dict(
    mi: Any,
    config: ValidationConfig,
    camera: PinholeCamera,
    slab: WaterSlab | None,
    source: Source,
    lobe: str | None = None,
) -> dict[str, Any]:
    scene: dict[str, Any] = {
        "type": "scene",
        "integrator": stokes_integrator(max_depth=64, volumetric=True),
        "sensor": camera.to_mitsuba(spp=config.spp, seed=config.seed),
        "source": _source_entry(mi, source),
    }
    if slab is None:  # noise-free Fresnel mirror
        scene["mirror"] = {
            "type": "rectangle",
            "to_world": mi.ScalarTransform4f().scale([1e4, 1e4, 1]),
            "bsdf": {"type": "conductor", "eta": config.n, "k": 0.0},
        }
    else:
        scene.update(slab.to_mitsuba(lobe))
    return scene


def render_case(
    mi: Any,
    config: ValidationConfig,
    slab: WaterSlab | None,
    source: Source,
    spp: int,
    lobe: str | None = None,
    seed: int = 0,
) -> tuple[np.ndarray, np.ndarray]:
    """Render one case: normalized per-pixel E_perp and E_par images."""
    camera = strip_camera(config)
    scene = mi.load_dict(_scene_dict(mi, config, camera, slab, source, lobe))
    stokes = render_stokes(scene, spp=spp, seed=seed).mean(axis=-1)
    sky_rows = camera.pixel_rays()[..., 2] > 0.02
    norm = float(stokes[sky_rows][:, 0].mean())
    perp, par = perp_par(stokes)
    return perp / norm, par / norm


def pixel_angles(config: ValidationConfig) -> tuple[np.ndarray, np.ndarray]:
    """Reflection angle at each pixel centre and at a supersampled grid [rad]."""
    camera = strip_camera(config)
    centre = np.arccos(np.clip(-camera.pixel_rays()[..., 2], -1, 1))
    sub = np.arccos(np.clip(-camera.pixel_rays(SUPERSAMPLE)[..., 2], -1, 1))
    return centre, sub


def bin_statistics(
    values: np.ndarray, theta: np.ndarray, angles_deg: tuple[float, ...], half_width_deg: float
) -> tuple[np.ndarray, np.ndarray]:
    """Mean and standard error of ``values`` over pixels within each angle bin.

    The standard error is that of the mean about a straight line in the angle,
    fitted to the bin's pixels: the signal's own change across the bin (steep
    near grazing angles) is not counted as noise.
    """
    deg = np.degrees(theta)
    means, ses = [], []
    for angle in angles_deg:
        inside = (np.abs(deg - angle) <= half_width_deg) & (deg <= MAX_ANGLE_DEG)
        sel, offset = values[inside], deg[inside] - angle
        if sel.size < 4:
            raise ValueError(f"no pixels near {angle} deg; raise the strip resolution")
        design = np.stack([np.ones_like(offset), offset - offset.mean()], axis=-1)
        residual = sel - design @ np.linalg.lstsq(design, sel, rcond=None)[0]
        means.append(sel.mean())
        ses.append(np.sqrt(np.sum(residual**2) / (sel.size - 2) / sel.size))
    return np.array(means), np.array(ses)


def binned_model(
    model: Any,
    theta_centre: np.ndarray,
    theta_sub: np.ndarray,
    angles_deg: tuple[float, ...],
    half_width_deg: float,
) -> tuple[np.ndarray, np.ndarray]:
    """Average a model ``theta -> (perp, par)`` over each bin's pixel footprints."""
    perp, par = model(theta_sub)
    perp_px, par_px = perp.mean(axis=-1), par.mean(axis=-1)
    return (
        bin_statistics(perp_px, theta_centre, angles_deg, half_width_deg)[0],
        bin_statistics(par_px, theta_centre, angles_deg, half_width_deg)[0],
    )


def _s_fraction(source: Source, to_sky: np.ndarray) -> np.ndarray:
    """Fraction of the source's radiance from ``to_sky`` polarized perpendicular to the incidence plane.

    The field rule of the ``polarized_source`` emitter, for a level water surface.
    """
    travel = -to_sky
    axis = np.asarray(SOURCE_AXIS)
    ref = axis - (travel @ axis)[..., None] * travel
    ref /= np.linalg.norm(ref, axis=-1, keepdims=True)
    a = np.radians(source.angle_deg)
    fld = np.cos(a) * ref + np.sin(a) * np.cross(travel, ref)
    s_dir = np.cross([0.0, 0.0, 1.0], travel)
    s_dir /= np.maximum(np.linalg.norm(s_dir, axis=-1, keepdims=True), 1e-12)
    return np.asarray((1 - source.dop) / 2 + source.dop * np.sum(fld * s_dir, -1) ** 2)


def _source_transmittance(source: Source, n: float, mu: np.ndarray, to_sky: np.ndarray) -> np.ndarray:
    frac_s = _s_fraction(source, to_sky)
    t_s, t_p = physics.fresnel_transmittance(np.arccos(mu), 1.0, n)
    return np.asarray(frac_s * t_s + (1 - frac_s) * t_p)


def entering_flux(source: Source, n: float, samples: int = 256) -> float:
    """Cosine-weighted flux entering the water from ``source``, over pi [radiance].

    Integrates the source's s and p parts over the sky hemisphere, with the
    field rule of the ``polarized_source`` emitter.
    """
    mu, to_sky, d_omega = hemisphere_quadrature(samples)
    entering = _source_transmittance(source, n, mu, to_sky)
    return float(np.sum(entering * mu * d_omega) / np.pi)


def source_transmittance(source: Source, n: float, azimuths: int = 128) -> rt.Transmittance:
    """``theta_air -> t``: the source's Fresnel transmittance averaged over azimuth [-]."""
    phi = (np.arange(azimuths) + 0.5) * (2 * np.pi / azimuths)

    def transmittance(theta: np.ndarray) -> np.ndarray:
        th = np.asarray(theta, dtype=float)[..., None]
        to_sky = np.stack(
            np.broadcast_arrays(np.sin(th) * np.cos(phi), np.sin(th) * np.sin(phi), np.cos(th)), -1
        )
        return _source_transmittance(source, n, np.cos(th), to_sky).mean(axis=-1)

    return transmittance


# --- the paper's mu, measured -------------------------------------------------------------


def _meter_scene(mi: Any, slab: WaterSlab | None, source: Source, upwelling: bool, spp: int) -> Any:
    scene: dict[str, Any] = {
        "type": "scene",
        "integrator": {"type": "volpath", "max_depth": 256},
        "source": _source_entry(mi, source),
    }
    if slab is None:  # the sky's irradiance, in air, on an upward-facing meter
        scene["meter"] = {
            "type": "rectangle",
            "to_world": mi.ScalarTransform4f().translate([0, 0, 1]).scale([0.01, 0.01, 1]),
            "bsdf": {"type": "null"},
            "sensor": {
                "type": "irradiancemeter",
                "film": {"type": "hdrfilm", "width": 1, "height": 1, "rfilter": {"type": "box"}},
                "sampler": {"type": "independent", "sample_count": spp},
            },
        }
    else:
        scene.update(slab.to_mitsuba())
        scene["meter"] = slab.irradiance_meter(upwelling, spp)
    return mi.load_dict(scene)


def render_irradiance(
    mi: Any, slab: WaterSlab | None, source: Source, upwelling: bool, spp: int, seed: int
) -> tuple[float, float]:
    """Mean and standard error of an irradiance-meter render (``METER_BATCHES`` seeds) [render units]."""
    batch = max(1, spp // METER_BATCHES)
    scene = _meter_scene(mi, slab, source, upwelling, batch)
    values = [
        float(np.mean(np.array(mi.render(scene, spp=batch, seed=seed + 7919 * k))))
        for k in range(METER_BATCHES)
    ]
    return float(np.mean(values)), float(np.std(values, ddof=1) / np.sqrt(len(values)))


def _ratio(num: tuple[float, float], den: tuple[float, float]) -> tuple[float, float]:
    value = num[0] / den[0]
    return value, abs(value) * float(np.hypot(num[1] / num[0] if num[0] else 0.0, den[1] / den[0]))


def _seed(config: ValidationConfig, name: str) -> int:
    return config.seed + 1009 * (list(SOURCES).index(name) if name in SOURCES else 0)


def sweep_seed(base: int, puddle: int, source: str) -> int:
    """Seed of one (puddle, source) of the sweep, independent of every other pair [-].

    ``numpy.random.SeedSequence(base, spawn_key=(puddle, source index))``'s
    first 32-bit word, reduced to 31 bits so that the meter's offsets
    (``+ 17``, ``+ 7919 k``) stay within Mitsuba's unsigned 32-bit seed.

    Examples
    --------
    >>> sweep_seed(0, 0, "unpolarized") != sweep_seed(0, 1, "unpolarized")
    True
    """
    if puddle < 0 or source not in SOURCES:
        raise ValueError(f"sweep_seed needs puddle >= 0 and a source of SOURCES, got {puddle}, {source!r}")
    sequence = np.random.SeedSequence(base, spawn_key=(puddle, list(SOURCES).index(source)))
    return int(sequence.generate_state(1, dtype=np.uint32)[0]) & 0x7FFFFFFF


def sweep_spp(base_spp: int, predicted_return: float) -> int:
    """Samples per pixel for a sweep puddle, from the slab model's predicted return [-].

    The relative standard error of a render bin goes as
    ``1 / sqrt(p * spp)`` for a return ``p`` (``mu_p + mu_b``, unpolarized
    source, predicted by :func:`radiative_transfer.returned_fraction`), so
    ``spp = base_spp * SWEEP_REFERENCE_RETURN / p`` keeps it near that of a
    puddle returning ``SWEEP_REFERENCE_RETURN`` at ``base_spp``. Clamped to
    ``[base_spp, SWEEP_MAX_SPP_FACTOR * base_spp]`` and rounded to the nearest
    power of two (in log2). Fixed before rendering: it never sees a render.

    Examples
    --------
    >>> sweep_spp(256, 0.06), sweep_spp(256, 0.138), sweep_spp(256, 0.6)
    (1024, 512, 256)
    """
    if base_spp <= 0 or not predicted_return > 0:
        raise ValueError(f"sweep_spp needs base_spp > 0 and a return > 0, got {base_spp}, {predicted_return}")
    wanted = base_spp * SWEEP_REFERENCE_RETURN / predicted_return
    clamped = float(np.clip(wanted, base_spp, SWEEP_MAX_SPP_FACTOR * base_spp))
    return int(min(2 ** round(np.log2(clamped)), SWEEP_MAX_SPP_FACTOR * base_spp))


def predicted_return(slab: WaterSlab) -> float:
    """The slab model's ``mu_p + mu_b`` of ``slab`` under the unpolarized source [-]."""
    source = SOURCES["unpolarized"]
    transmittance = source_transmittance(source, slab.ior)
    return rt.returned_fraction(slab, transmittance, slab.sensor_optical_depth)


def measure_mu(
    mi: Any,
    config: ValidationConfig,
    slab: WaterSlab,
    source: Source,
    sky: tuple[float, float],
    seed: int = 0,
) -> dict[str, Any]:
    """Measure the paper's ``mu`` of ``slab`` lit by ``source``, with the slab model's prediction.

    ``sky`` is the sky's irradiance on a horizontal meter in air (pi times its
    radiance, in render units); the entering flux is ``sky`` times
    :func:`entering_flux` (checked by :func:`run_validation`).
    """
    entered = (sky[0] * entering_flux(source, slab.ior), sky[1] * entering_flux(source, slab.ior))
    total = _ratio(render_irradiance(mi, slab, source, True, config.meter_spp, seed), entered)
    black = slab.with_black_bottom()
    particles = _ratio(render_irradiance(mi, black, source, True, config.meter_spp, seed + 1), entered)
    t_fn = source_transmittance(source, slab.ior)
    depth = slab.sensor_optical_depth
    return {
        "mu_total": total[0],
        "mu_total_se": total[1],
        "mu_particles": particles[0],
        "mu_particles_se": particles[1],
        "mu_bottom": total[0] - particles[0],
        "sensor_depth_m": float(depth / slab.sigma_t) if slab.sigma_t > 0 else None,
        "slab_model_mu_total": rt.returned_fraction(slab, t_fn, depth),
        "slab_model_mu_particles": rt.returned_fraction(black, t_fn, depth),
    }


# --- models ----------------------------------------------------------------------------------

Model = Callable[[np.ndarray], tuple[np.ndarray, np.ndarray]]


def _printed(source: Source, slab: WaterSlab, mu: dict[str, float]) -> Model:
    return lambda theta: physics.reflected_energy(
        source.E_perp_S, source.E_par_S, theta, mu["mu_particles"], mu["mu_bottom"], 1.0, slab.ior
    )


def _refined(source: Source, slab: WaterSlab, mu: dict[str, float]) -> Model:
    t_fn = source_transmittance(source, slab.ior)
    return lambda theta: rt.reflected_energy_slab(source.E_perp_S, source.E_par_S, theta, slab, t_fn)


def _refined_v1(source: Source, slab: WaterSlab, mu: dict[str, float]) -> Model:
    # the measured mu hold the internal reflections already: the series takes single-pass ones
    single = physics.single_pass_mu(mu["mu_particles"], mu["mu_bottom"], 1.0, slab.ior)
    return lambda theta: physics.reflected_energy_refined(
        source.E_perp_S,
        source.E_par_S,
        theta,
        *single,
        1.0,
        slab.ior,
        entering=entering_flux(source, slab.ior),
    )


MODELS: dict[str, Callable[[Source, WaterSlab, dict[str, float]], Model]] = {
    "model": _printed,
    "refined": _refined,
    "refined_v1": _refined_v1,
}


def _clip_mu(mu: dict[str, float]) -> dict[str, float]:
    """Measured ``mu`` limited to [0, 1] (noise can push a zero a hair below)."""
    p = float(np.clip(mu["mu_particles"], 0.0, 1.0))
    return {"mu_particles": p, "mu_bottom": float(np.clip(mu["mu_bottom"], 0.0, 1.0 - p))}


def measure_case(
    mi: Any,
    config: ValidationConfig,
    name: str,
    source: Source,
    slab: WaterSlab | None,
    spp: int,
    mu: dict[str, float] | None = None,
    lobe: str | None = None,
    half_width_deg: float | None = None,
    seed: int | None = None,
) -> dict[str, Any]:
    """Render one case and compare it with every model of :data:`MODELS` per angle.

    ``mu`` (``mu_particles``, ``mu_bottom``) feeds the printed model; a clear
    puddle over a black bottom, or the mirror, has ``mu = 0``. Each source
    renders with its own seed (``seed``, or the source's seed of the
    validation), so that the sources' noise is independent.
    """
    mu = _clip_mu(mu or {"mu_particles": 0.0, "mu_bottom": 0.0})
    centre, sub = pixel_angles(config)
    hw = config.bin_half_width_deg if half_width_deg is None else half_width_deg
    perp_img, par_img = render_case(
        mi, config, slab, source, spp, lobe, _seed(config, name) if seed is None else seed
    )
    perp, perp_se = bin_statistics(perp_img, centre, config.angles_deg, hw)
    par, par_se = bin_statistics(par_img, centre, config.angles_deg, hw)
    result: dict[str, Any] = {
        "source": {"E_perp_S": source.E_perp_S, "E_par_S": source.E_par_S},
        "mu": mu,
        "render": {
            "perp": perp.tolist(),
            "par": par.tolist(),
            "perp_se": perp_se.tolist(),
            "par_se": par_se.tolist(),
            "spp": spp,
        },
    }
    model_slab = slab if slab is not None else WaterSlab(ior=config.n)
    for key, factory in MODELS.items():
        m_perp, m_par = binned_model(factory(source, model_slab, mu), centre, sub, config.angles_deg, hw)
        result[key] = {
            "perp": m_perp.tolist(),
            "par": m_par.tolist(),
            "error_perp": (m_perp - perp).tolist(),
            "error_par": (m_par - par).tolist(),
            "rel_error_perp": ((m_perp - perp) / np.maximum(perp, 1e-12)).tolist(),
            "rel_error_par": ((m_par - par) / np.maximum(par, 1e-12)).tolist(),
        }
    return result


# --- checks and claims -------------------------------------------------------------------------


def _check(name: str, value: float, limit: float) -> dict[str, Any]:
    return {"name": name, "passed": bool(value <= limit), "value": float(value), "limit": float(limit)}


def specular_checks(
    case: dict[str, Any], label: str, angles: tuple[float, ...], tolerance: float = REL_TOLERANCE
) -> list[dict[str, Any]]:
    """Check (a): |render - Fresnel| <= 3 SE + ``tolerance`` x Fresnel, at every angle and polarization."""
    checks = []
    for pol in ("perp", "par"):
        model = np.asarray(case["model"][pol])
        render = np.asarray(case["render"][pol])
        se = np.asarray(case["render"][f"{pol}_se"])
        for angle, m, r, s in zip(angles, model, render, se, strict=False):
            checks.append(
                _check(
                    f"{label} E_{pol} at {angle:g} deg: |render - Fresnel|",
                    abs(r - m),
                    N_SE * s + tolerance * abs(m),
                )
            )
    return checks


def dark_checks(
    case: dict[str, Any], reference: dict[str, Any], label: str, angles: tuple[float, ...]
) -> list[dict[str, Any]]:
    """Check a render that must be black: |render| <= 3 SE + 0.5 % of the ``reference`` Fresnel value."""
    checks = []
    for pol in ("perp", "par"):
        for angle, r, s, m in zip(
            angles, case["render"][pol], case["render"][f"{pol}_se"], reference["model"][pol], strict=False
        ):
            checks.append(
                _check(f"{label} E_{pol} at {angle:g} deg: |render|", abs(r), N_SE * s + REL_TOLERANCE * m)
            )
    return checks


def entering_check(
    measured: tuple[float, float], sky: tuple[float, float], source: Source, n: float
) -> dict[str, Any]:
    """Downwelling flux just below a clear surface over a black bottom == sky x :func:`entering_flux`."""
    ratio, se = _ratio(measured, sky)
    expected = entering_flux(source, n)
    return _check(
        "entering flux below the surface: |render - Fresnel hemisphere integral|",
        abs(ratio - expected),
        N_SE * se + REL_TOLERANCE * expected,
    )


def mu_checks(mu: dict[str, Any], label: str) -> list[dict[str, Any]]:
    """Check the slab model's returned fractions against the irradiance meter, within 3 SE + 0.5 %."""
    return [
        _check(
            f"{label} {key}: |meter - slab model|",
            abs(mu[key] - mu[f"slab_model_{key}"]),
            N_SE * mu[f"{key}_se"] + REL_TOLERANCE * mu[f"slab_model_{key}"],
        )
        for key in ("mu_total", "mu_particles")
    ]


def claim_parallel_source(values: dict[str, Any], angles: tuple[float, ...]) -> dict[str, Any]:
    """Sec. II-B: with the parallel-polarized source, E_perp^R < E_par^R (for theta > 0).

    Returns ``holds`` and the angles > 0 where it holds and where it fails.
    """
    perp, par = np.asarray(values["perp"]), np.asarray(values["par"])
    tested = [(float(a), bool(p < q)) for a, p, q in zip(angles, perp, par, strict=False) if a > 0]
    holds_at = [a for a, ok in tested if ok]
    fails_at = [a for a, ok in tested if not ok]
    return {"holds": not fails_at, "holds_at": holds_at, "fails_at": fails_at}


def claim_difference_grows(values: dict[str, Any], angles: tuple[float, ...]) -> dict[str, Any]:
    """Sec. II-B: |E_perp^R - E_par^R| grows above 70 deg.

    ``holds`` when the largest difference at or above 70 deg exceeds every
    difference below 70 deg. Per angle >= 70 deg (after the first angle), the
    claim holds where the difference is larger than at the previous angle and
    fails where it is not.
    """
    a = np.asarray(angles, dtype=float)
    diff = np.abs(np.asarray(values["perp"]) - np.asarray(values["par"]))
    high, low = a >= 70, a < 70
    holds = bool(low.any() and high.any() and diff[high].max() > diff[low].max())
    steps = [
        (float(x), bool(d1 > d0)) for x, d0, d1 in zip(a[1:], diff[:-1], diff[1:], strict=False) if x >= 70
    ]
    return {
        "holds": holds,
        "holds_at": [x for x, ok in steps if ok],
        "fails_at": [x for x, ok in steps if not ok],
    }


def claim_checks(
    cases: dict[str, Any], angles: tuple[float, ...]
) -> tuple[list[dict[str, Any]], list[dict[str, Any]]]:
    """Check (b): both claims in the model (failing exits 1) and in the render (reported)."""
    claims = []
    for side in ("model", "refined", "render"):
        claims.append(
            {
                "claim": "par80: E_perp^R < E_par^R",
                "side": side,
                **claim_parallel_source(cases["par80"][side], angles),
            }
        )
        for name in SOURCES:
            claims.append(
                {
                    "claim": f"{name}: |E_perp^R - E_par^R| grows above 70 deg",
                    "side": side,
                    **claim_difference_grows(cases[name][side], angles),
                }
            )
    model_checks = [
        {
            "name": f"model claim, {c['claim']}",
            "passed": c["holds"],
            "value": float(c["holds"]),
            "limit": 1.0,
        }
        for c in claims
        if c["side"] == "model"
    ]
    return model_checks, claims


# --- findings: every number and angle from the data ---------------------------------------------


def worst_error(case: dict[str, Any], model: str, angles: Iterable[float]) -> dict[str, Any]:
    """Largest |relative error| of ``model`` over angles and polarizations, with where it is."""
    best: dict[str, Any] = {"rel_error": 0.0}
    for pol in ("perp", "par"):
        for angle, err, se, value in zip(
            angles,
            case[model][f"rel_error_{pol}"],
            case["render"][f"{pol}_se"],
            case["render"][pol],
            strict=False,
        ):
            if abs(err) > abs(best["rel_error"]) or "angle_deg" not in best:
                best = {
                    "rel_error": float(err),
                    "angle_deg": float(angle),
                    "pol": pol,
                    "render_rel_se": float(se / max(value, 1e-12)),
                }
    return best


def _pct(x: float) -> str:
    return f"{100 * x:+.1f}%"


def _where(w: dict[str, Any]) -> str:
    se = 100 * w["render_rel_se"]
    return f"{_pct(w['rel_error'])} in E_{w['pol']} at {w['angle_deg']:g} deg (render SE {se:.1f}%)"


def findings(
    cases: dict[str, Any],
    angles: tuple[float, ...],
    claims: list[dict[str, Any]],
    n: float = physics.N_WATER,
    mu: dict[str, Any] | None = None,
    lobe: dict[str, Any] | None = None,
) -> list[str]:
    """Write plain-language findings, each stating numbers computed from the arguments."""
    notes = []
    for name in SOURCES:
        case = cases[name]
        paper, refined = worst_error(case, "model", angles), worst_error(case, "refined", angles)
        r_s, _ = physics.fresnel_reflectance(np.radians(angles[0]), 1.0, n)
        diffuse_render = case["render"]["perp"][0] - case["source"]["E_perp_S"] * float(r_s)
        diffuse_paper = case["model"]["perp"][0] - case["source"]["E_perp_S"] * float(r_s)
        notes.append(
            f"{name}: the printed model's largest error is {_where(paper)}; the refined (adding-doubling) "
            f"model's is {_where(refined)}. At {angles[0]:g} deg the printed diffuse term "
            f"0.5 F^S (mu_p + mu_b) (1 - R_perp) is {diffuse_paper / diffuse_render:.2f} times the render's "
            f"diffuse part (render minus Fresnel reflection); n^2 = {n**2:.3f}."
        )
    if mu:
        for name, m in mu.items():
            notes.append(
                f"{name}: measured mu_particles = {m['mu_particles']:.4f} +- {m['mu_particles_se']:.4f}, "
                f"mu_bottom = {m['mu_bottom']:.4f}, "
                f"mu_p + mu_b = {m['mu_total']:.4f} +- {m['mu_total_se']:.4f} "
                f"(slab model {m['slab_model_mu_total']:.4f}, "
                f"{_pct(m['slab_model_mu_total'] / m['mu_total'] - 1)})."
            )
    for claim in claims:
        if claim["side"] == "render" and claim["fails_at"]:
            overall = "holds overall but" if claim["holds"] else "fails;"
            note = f"In the render, '{claim['claim']}' {overall} fails at {claim['fails_at']} deg"
            if claim["claim"].startswith("par80"):
                case = cases["par80"]
                diffs = []
                for angle in claim["fails_at"]:
                    i = angles.index(angle)
                    vals = {s: case[s]["par"][i] - case[s]["perp"][i] for s in ("render", "model", "refined")}
                    diffs.append(
                        f"at {angle:g} deg E_par^R - E_perp^R is {vals['render']:+.5f} in the render, "
                        f"{vals['model']:+.5f} in the printed model, "
                        f"{vals['refined']:+.5f} in the refined model"
                    )
                note += f" (Brewster's angle {np.degrees(np.arctan(n)):.1f} deg): " + "; ".join(diffs)
            notes.append(note + ".")
    if lobe is not None:
        power = [
            N_SE * se / max(m, 1e-12) + LOBE_TOLERANCE
            for pol in ("perp", "par")
            for se, m in zip(lobe["render"][f"{pol}_se"], lobe["model"][pol], strict=False)
        ]
        worst = worst_error(lobe, "model", angles)
        notes.append(
            f"specular reflected lobe (noise free, {lobe['render']['spp']} spp): "
            f"largest |render - Fresnel| is "
            f"{_pct(-worst['rel_error'] / (1 + worst['rel_error']))} of Fresnel in E_{worst['pol']} at "
            f"{worst['angle_deg']:g} deg; its check flags a relative error above {100 * max(power):.2f}% at "
            f"every angle (median {100 * float(np.median(power)):.2f}%)."
        )
    for side in ("model", "render"):
        values = cases["unpolarized"][side]
        diff = np.abs(np.asarray(values["perp"]) - np.asarray(values["par"]))
        peak = angles[int(np.argmax(diff))]
        if peak < angles[-1]:
            notes.append(
                f"{side}, unpolarized source: |E_perp^R - E_par^R| peaks at {peak:g} deg "
                f"({diff.max():.4f}) and falls to {diff[-1]:.4f} at {angles[-1]:g} deg."
            )
    return notes


# --- runs ---------------------------------------------------------------------------------------


def _json_slab(slab: WaterSlab) -> dict[str, Any]:
    return {**asdict(slab), "sigma_t_per_m": slab.sigma_t}


def _measured_mu(
    mi: Any, config: ValidationConfig, slab: WaterSlab, source: Source, sky: tuple[float, float], seed: int
) -> dict[str, Any]:
    if config.parameters == "measured":
        return measure_mu(mi, config, slab, source, sky, seed)
    return {"mu_particles": config.mu_particles, "mu_bottom": config.mu_bottom, "given": config.parameters}


def run_validation(config: ValidationConfig, mi: Any, out_dir: Path, progress: bool = True) -> dict[str, Any]:
    """Render every case, compare, check, and write ``validation.json`` and figures."""
    out_dir = Path(out_dir)
    ensure_folder(out_dir)
    slab = config.slab()
    clear = WaterSlab(ior=config.n)
    unpolarized = SOURCES["unpolarized"]
    sky = render_irradiance(mi, None, unpolarized, False, config.meter_spp, config.seed)
    entering = render_irradiance(mi, clear, unpolarized, False, config.meter_spp, config.seed)
    mu: dict[str, Any] = {}
    results: dict[str, Any] = {}
    jobs: list[tuple[str, Source, WaterSlab | None, int, str | None]] = [
        (name, src, slab, config.spp, None) for name, src in SOURCES.items()
    ]
    jobs += [
        ("specular", unpolarized, clear, 4 * config.spp, None),
        ("specular_reflection", unpolarized, clear, 8 * config.spp, "reflection"),
        ("specular_transmission", unpolarized, clear, config.spp, "transmission"),
        ("specular_mirror", unpolarized, None, config.spp, None),
    ]
    for name, src, water, spp, lobe in tqdm(jobs, desc="validate", unit="render", disable=not progress):
        if name in SOURCES:
            mu[name] = _measured_mu(mi, config, slab, src, sky, _seed(config, name) + 17)
        results[name] = measure_case(mi, config, name, src, water, spp, mu.get(name), lobe)
    extra = {
        key: results.pop(key) for key in ("specular_reflection", "specular_transmission", "specular_mirror")
    }
    angles = config.angles_deg
    checks = specular_checks(results["specular"], "specular", angles)
    checks += specular_checks(
        extra["specular_reflection"], "specular reflected lobe", angles, tolerance=LOBE_TOLERANCE
    )
    checks += dark_checks(
        extra["specular_transmission"], results["specular"], "specular transmitted lobe", angles
    )
    checks += specular_checks(extra["specular_mirror"], "specular_mirror", angles)
    checks.append(entering_check(entering, sky, unpolarized, config.n))
    if config.parameters == "measured":
        for name, m in mu.items():
            checks += mu_checks(m, name)
    model_checks, claims = claim_checks(results, angles)
    checks += model_checks
    report = {
        "parameters": {
            "n": config.n,
            "parameters": config.parameters,
            "mu_particles": mu["unpolarized"]["mu_particles"],
            "mu_bottom": mu["unpolarized"]["mu_bottom"],
            "slab": _json_slab(slab),
            "spp": config.spp,
            "meter_spp": config.meter_spp,
            "strip": [config.columns, config.rows],
            "seed": config.seed,
            "variant": mi.variant(),
            "tolerance": {"n_se": N_SE, "relative": REL_TOLERANCE, "model_target": MODEL_TARGET},
        },
        "angles_deg": list(angles),
        "quick": config.quick,
        "mu": mu,
        "cases": results,
        **extra,
        "claims": claims,
        "findings": findings(
            results,
            angles,
            claims,
            config.n,
            mu if config.parameters == "measured" else None,
            extra["specular_reflection"],
        ),
        "checks": checks,
    }
    report["passed"] = all(c["passed"] for c in checks)
    from polarwater_experiments.figures import plot_validation

    plot_validation(report, out_dir / "validation_fig4.png")
    write_json(out_dir / "validation.json", report, sort_keys=False, allow_nan=True)
    return report


def sweep_puddle(
    mi: Any, config: ValidationConfig, slab: WaterSlab, sky: tuple[float, float], index: int = 0
) -> dict[str, Any]:
    """One puddle of the sweep: measured ``mu``, render and model errors per source and angle.

    ``index`` (the puddle's place in the sweep) picks its seeds
    (:func:`sweep_seed`); its spp follow :func:`sweep_spp`.
    """
    p = predicted_return(slab)
    spp = sweep_spp(config.sweep_spp, p)
    entry: dict[str, Any] = {"slab": _json_slab(slab), "predicted_return": p, "spp": spp, "cases": {}}
    for name, source in SOURCES.items():
        seed = sweep_seed(config.seed, index, name)
        mu = measure_mu(mi, config, slab, source, sky, seed + 17)
        case = measure_case(
            mi,
            config,
            name,
            source,
            slab,
            spp,
            mu,
            half_width_deg=config.sweep_bin_half_width_deg,
            seed=seed,
        )
        entry["cases"][name] = {
            "mu": mu,
            "render": case["render"],
            **{
                k: {key: case[k][key] for key in ("perp", "par", "rel_error_perp", "rel_error_par")}
                for k in MODELS
            },
        }
    return entry


def sweep_summary(sweep: list[dict[str, Any]], angles: tuple[float, ...]) -> dict[str, Any]:
    """Per model: the largest |relative error| over the sweep, and per puddle, with where it is."""
    summary: dict[str, Any] = {}
    for model in MODELS:
        per_puddle = []
        for i, entry in enumerate(sweep):
            worst = {"rel_error": 0.0}
            for name, case in entry["cases"].items():
                w = worst_error(case, model, angles)
                if abs(w["rel_error"]) >= abs(worst["rel_error"]):
                    worst = {**w, "case": name, "puddle": i}
            per_puddle.append(worst)
        overall = max(per_puddle, key=lambda w: abs(w["rel_error"]))
        within = sum(abs(w["rel_error"]) <= MODEL_TARGET for w in per_puddle)
        summary[model] = {"worst": overall, "per_puddle": per_puddle, "puddles_within_target": within}
    return summary


def sweep_findings(
    summary: dict[str, Any], sweep: list[dict[str, Any]], angles: tuple[float, ...]
) -> list[str]:
    """Write the findings of the sweep, from its numbers."""
    notes = []
    for model, label in (("model", "printed"), ("refined", "refined (adding-doubling)")):
        s = summary[model]
        w = s["worst"]
        notes.append(
            f"{label} model: largest error over {len(sweep)} puddles x {len(SOURCES)} sources x "
            f"{len(angles)} angles is {_where(w)}, {w['case']} source, puddle {w['puddle']}; "
            f"{s['puddles_within_target']}/{len(sweep)} puddles within "
            f"{100 * MODEL_TARGET:.0f}% at every angle."
        )
    for w in summary["refined"]["per_puddle"]:
        if abs(w["rel_error"]) > MODEL_TARGET:
            slab = sweep[w["puddle"]]["slab"]
            case = sweep[w["puddle"]]["cases"][w["case"]]
            within_noise = abs(w["rel_error"]) <= MODEL_TARGET + N_SE * w["render_rel_se"]
            notes.append(
                f"refined model misses {100 * MODEL_TARGET:.0f}% on puddle {w['puddle']} "
                f"(tau {slab['optical_depth']:g}, albedo {slab['albedo']:g}, g {slab['g']:g}, "
                f"bottom {slab['bottom_reflectance']:g}): {_where(w)}, {w['case']} source; "
                f"{'within' if within_noise else 'beyond'} 5% + 3 SE; measured mu_p + mu_b "
                f"{case['mu']['mu_total']:.4f} vs slab model {case['mu']['slab_model_mu_total']:.4f}."
            )
    return notes


def run_sweep(
    config: ValidationConfig,
    mi: Any,
    out_dir: Path,
    puddles: tuple[WaterSlab, ...] = SWEEP,
    progress: bool = True,
) -> dict[str, Any]:
    """Render the three sources over ``puddles``; add ``sweep`` to ``validation.json``.

    Runs after (or without) :func:`run_validation`: an existing
    ``validation.json`` in ``out_dir`` keeps its other keys. The sweep's
    checks are the irradiance meter against the slab model (measurement
    chain) and the refined model's 5 % target at every angle.
    """
    out_dir = Path(out_dir)
    ensure_folder(out_dir)
    sky = render_irradiance(mi, None, SOURCES["unpolarized"], False, config.meter_spp, config.seed)
    sweep = []
    for i, slab in enumerate(tqdm(puddles, desc="sweep", unit="puddle", disable=not progress)):
        log.info("sweep puddle %d/%d: %s", i + 1, len(puddles), slab)
        sweep.append(sweep_puddle(mi, config, slab, sky, i))
    angles = config.angles_deg
    summary = sweep_summary(sweep, angles)
    checks = []
    for i, entry in enumerate(sweep):
        for name, case in entry["cases"].items():
            checks += mu_checks(case["mu"], f"sweep puddle {i} {name}")
            w = worst_error(case, "refined", angles)
            checks.append(
                _check(
                    f"sweep puddle {i} {name}: refined model's largest |relative error| "
                    f"(E_{w['pol']} at {w['angle_deg']:g} deg)",
                    abs(w["rel_error"]),
                    MODEL_TARGET,
                )
            )
    path = out_dir / "validation.json"
    report = (
        read_json(path, "validation results")
        if path.is_file()
        else {"angles_deg": list(angles), "quick": config.quick}
    )
    result: dict[str, Any] = {
        "spp": config.sweep_spp,
        "spp_per_puddle": [entry["spp"] for entry in sweep],
        "spp_rule": (
            f"spp = {config.sweep_spp} x {SWEEP_REFERENCE_RETURN:g} / predicted mu_p + mu_b (slab model, "
            f"unpolarized), clamped to [{config.sweep_spp}, {SWEEP_MAX_SPP_FACTOR * config.sweep_spp}], "
            "rounded to a power of two"
        ),
        "seed_rule": "SeedSequence(seed, spawn_key=(puddle, source index)), 31 bits",
        "meter_spp": config.meter_spp,
        "angles_deg": list(angles),
        "puddles": sweep,
        "summary": summary,
        "findings": sweep_findings(summary, sweep, angles),
        "checks": checks,
        "passed": all(c["passed"] for c in checks),
    }
    report["sweep"] = result
    from polarwater_experiments.figures import plot_sweep

    plot_sweep(result, out_dir / "validation_sweep.png")
    write_json(path, report, sort_keys=False, allow_nan=True)
    return report


def failed_checks(report: dict[str, Any]) -> list[str]:
    """One line per failed check (validation and sweep), naming the angle and the quantity."""
    checks = list(report.get("checks", [])) + list(report.get("sweep", {}).get("checks", []))
    return [f"{c['name']} = {c['value']:.3g} > {c['limit']:.3g}" for c in checks if not c["passed"]]
