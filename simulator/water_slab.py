"""A laterally infinite puddle: smooth water over suspended particles and a diffuse bottom.

This is the physical puddle of the paper's Fig. 3, used by the energy-model
validator. The water surface is Mitsuba's smooth ``dielectric``, which keeps
full polarization; the particles are a homogeneous participating medium with
the depolarizing Henyey-Greenstein phase function; the bottom is ``diffuse``.
Both the medium and the bottom depolarize, as the paper assumes.

The puddle, :class:`WaterSlab`, is defined by its physical properties (optical
depth, albedo, asymmetry, bottom reflectance, depth, index), the same type the
refined model (:mod:`polarwater_simulator.radiative_transfer`) takes. The paper's
``mu_particles`` and ``mu_bottom`` are then *measured* by the validator
(:func:`irradiance_meter`: upwelling flux just below the surface over the
entering flux).

:data:`MU_MAPPINGS` keeps the first generation's mapping of given ``mu``
onto a medium, ``single_pass``, so that its figures can be reproduced: one
vertical pass through the water of depth ``h`` interacts with probability
``mu_particles / albedo``, and the bottom returns ``mu_bottom`` of what
reaches it::

    exp(-sigma_t h) = 1 - mu_particles / albedo,   rho_bottom = mu_bottom / exp(-sigma_t h)
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, replace
from typing import Any

import numpy as np
from polarwater_simulator import materials
from polarwater_simulator.physics import N_WATER

SLAB_HALF_SIZE_M = 1.0e3
# The surface is a cube mesh: its top face's diagonal edge must not pass under the camera or the
# meter, where float precision over 10 km triangles lets ~0.1 mm wide strips of rays leak through
# (-1.5 % at 0 deg in the reflected lobe before this shift). The bottom is an analytic rectangle.
SLAB_SHIFT_M = (0.0, 0.5 * SLAB_HALF_SIZE_M)
BOTTOM_OFFSET_M = 1.0e-4
SENSOR_DEPTH_M = 2.0e-4
SENSOR_HALF_SIZE_M = 0.01
LOBES = ("reflection", "transmission")


@dataclass(frozen=True)
class WaterSlab:
    """A laterally infinite puddle: its optics and its depth.

    The one water-slab type: the Mitsuba scene of this module and the adding-doubling model
    (:mod:`polarwater_simulator.radiative_transfer`) take the same numbers; only the Mitsuba
    medium needs ``depth_m`` (for ``sigma_t``).

    Parameters
    ----------
    optical_depth : float
        Vertical optical depth of the particle layer, ``sigma_t depth_m`` [-], >= 0.
    albedo : float
        Single-scattering albedo of the particles [-], in [0, 1].
    bottom_reflectance : float
        Lambertian reflectance of the bottom [-], in [0, 1].
    depth_m : float
        Water depth [m].
    ior : float
        Refractive index of water relative to air [-], >= 1.
    g : float
        Henyey-Greenstein asymmetry parameter [-], in (-1, 1); 0 is isotropic.

    Examples
    --------
    >>> round(WaterSlab(0.5, 0.9, 0.2, depth_m=0.0501).sigma_t, 6)
    10.0
    >>> WaterSlab(0.25, 0.9, 0.26).ior
    1.333
    """

    optical_depth: float = 0.0
    albedo: float = 0.9
    bottom_reflectance: float = 0.0
    depth_m: float = 0.05
    ior: float = N_WATER
    g: float = 0.0

    def __post_init__(self) -> None:
        if not (np.isfinite(self.optical_depth) and self.optical_depth >= 0):
            raise ValueError(f"optical_depth must be finite and >= 0, got {self.optical_depth!r}")
        for name in ("albedo", "bottom_reflectance"):
            value = getattr(self, name)
            if not 0.0 <= value <= 1.0:
                raise ValueError(f"{name} must lie in [0, 1], got {value!r}")
        if not (np.isfinite(self.ior) and self.ior >= 1.0):
            raise ValueError(f"ior must be finite and >= 1, got {self.ior!r}")
        if not -1.0 < self.g < 1.0:
            raise ValueError(f"g must lie in (-1, 1), got {self.g!r}")
        if not self.depth_m > SENSOR_DEPTH_M + BOTTOM_OFFSET_M:
            raise ValueError(f"depth_m must exceed {SENSOR_DEPTH_M + BOTTOM_OFFSET_M} m, got {self.depth_m}")

    @property
    def critical_cosine(self) -> float:
        """Cosine of the critical angle inside the water, ``sqrt(1 - 1/ior^2)`` [-]."""
        return float(np.sqrt(1.0 - 1.0 / self.ior**2))

    @property
    def sigma_t(self) -> float:
        """Extinction coefficient of the particles [1/m].

        The bottom lies :data:`BOTTOM_OFFSET_M` above the floor of the water
        volume, so ``optical_depth`` is reached between the surface and it.
        """
        return float(self.optical_depth / (self.depth_m - BOTTOM_OFFSET_M))

    @property
    def sensor_optical_depth(self) -> float:
        """Optical depth between the surface and the irradiance meter [-]."""
        return self.sigma_t * SENSOR_DEPTH_M

    def without_particles(self) -> WaterSlab:
        """Return the same puddle in clear water."""
        return replace(self, optical_depth=0.0)

    def with_black_bottom(self) -> WaterSlab:
        """Return the same puddle over a black bottom."""
        return replace(self, bottom_reflectance=0.0)

    def to_mitsuba(self, lobe: str | None = None) -> dict[str, Any]:
        """Shapes and medium of the slab, as entries of a Mitsuba scene dict.

        ``lobe`` ("reflection" or "transmission") keeps only that lobe of the
        water surface (plugin ``lobe``), which removes the random choice
        between the two and its variance.
        """
        import mitsuba as mi

        half = SLAB_HALF_SIZE_M
        h = self.depth_m
        surface: dict[str, Any] = {**materials.water(), "int_ior": self.ior}
        if lobe is not None:
            if lobe not in LOBES:
                raise ValueError(f"lobe must be one of {LOBES}, got {lobe!r}")
            surface = {"type": "lobe", "lobe": lobe, "nested": surface}
        entries: dict[str, Any] = {
            "water_surface": {
                "type": "cube",
                "to_world": mi.ScalarTransform4f()
                .translate([*SLAB_SHIFT_M, -h / 2])
                .scale([half, half, h / 2]),
                "bsdf": surface,
            },
            "bottom": {
                "type": "rectangle",
                "to_world": mi.ScalarTransform4f()
                .translate([0, 0, -h + BOTTOM_OFFSET_M])
                .scale([half, half, 1]),
                "bsdf": {
                    "type": "diffuse",
                    "reflectance": {"type": "spectrum", "value": self.bottom_reflectance},
                },
            },
        }
        if self.sigma_t > 0:
            entries["particles"] = materials.particles(self.sigma_t, self.albedo, self.g)
            for name in ("water_surface", "bottom"):
                entries[name]["interior"] = {"type": "ref", "id": "particles"}
            entries["bottom"]["exterior"] = {"type": "ref", "id": "particles"}
        return entries

    def irradiance_meter(self, upwelling: bool, spp: int) -> dict[str, Any]:
        """Build an ``irradiancemeter`` just below the surface, facing down (``upwelling``) or up.

        A small, invisible (``null``) square at :data:`SENSOR_DEPTH_M` below the
        surface, inside the medium; it records the flux crossing it from below
        (upwelling) or from above, on a 1x1 film.
        """
        import mitsuba as mi

        to_world = mi.ScalarTransform4f().translate([0, 0, -SENSOR_DEPTH_M])
        if upwelling:
            to_world = to_world.rotate([1, 0, 0], 180)
        meter: dict[str, Any] = {
            "type": "rectangle",
            "to_world": to_world.scale([SENSOR_HALF_SIZE_M, SENSOR_HALF_SIZE_M, 1]),
            "bsdf": {"type": "null"},
            "sensor": {
                "type": "irradiancemeter",
                "film": {"type": "hdrfilm", "width": 1, "height": 1, "rfilter": {"type": "box"}},
                "sampler": {"type": "independent", "sample_count": int(spp)},
            },
        }
        if self.sigma_t > 0:
            ref = {"type": "ref", "id": "particles"}
            meter.update(interior=ref, exterior=ref)
            meter["sensor"]["medium"] = ref
        return meter


def single_pass(
    mu_particles: float,
    mu_bottom: float,
    depth_m: float = 0.05,
    albedo: float = 0.9,
    ior: float = N_WATER,
) -> WaterSlab:
    """Map the paper's ``mu`` onto a slab as the first generation did (see module docstring).

    Examples
    --------
    >>> slab = single_pass(0.2, 0.2)
    >>> round(slab.optical_depth, 4), round(slab.bottom_reflectance, 4)
    (0.2513, 0.2571)
    """
    if not 0 <= mu_particles < albedo <= 1:
        raise ValueError("need 0 <= mu_particles < albedo <= 1")
    if not 0 <= mu_bottom <= 1 or mu_particles + mu_bottom > 1:
        raise ValueError("need 0 <= mu_bottom and mu_particles + mu_bottom <= 1")
    transmittance = 1.0 - mu_particles / albedo
    return WaterSlab(
        optical_depth=float(-np.log(transmittance)),
        albedo=albedo,
        bottom_reflectance=float(min(mu_bottom / transmittance, 1.0)),
        depth_m=depth_m,
        ior=ior,
    )


MU_MAPPINGS: dict[str, Callable[..., WaterSlab]] = {"single_pass": single_pass}
