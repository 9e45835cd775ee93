"""How much light the sky model and the sun deliver: the scene's illumination levels.

The sky emitter is normalized to a zenith radiance of 1 at 550 nm
(:mod:`polarwater_simulator.sky`). The scene's ``sky.diffuse_fraction`` fixes
the share of the sky in the global horizontal irradiance, which sets the
sun's normal irradiance (eq ``sun_normal``):

    E_sky = integral of L_sky(w) cos(theta) dw over the upper hemisphere
    E_glob = E_sky / f
    E_sun = E_sky (1 - f) / (f T_sun cos(theta_sun))

with ``T_sun`` the Rayleigh direct-beam transmittance at 550 nm. These are
values the builder (the sun emitter's strength) and the sensor model (the
exposure) take; nothing here touches Mitsuba.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from polarwater_simulator import sky

SKY_SAMPLES = 256
MIN_COS_SUN = 1e-3


def sky_horizontal_irradiance(
    sun_direction: np.ndarray,
    tau_550: float,
    spectrum: str,
    samples: int = SKY_SAMPLES,
    model: str = sky.DEFAULT_MODEL,
    options: sky.SkyOptions = sky.DEFAULT_OPTIONS,
) -> float:
    """Irradiance of the sky model on a horizontal plane at 550 nm, for zenith radiance 1 [sr].

    Parameters
    ----------
    sun_direction : array_like, shape (3,)
        Unit vector towards the sun, z up [-].
    tau_550 : float
        Rayleigh optical depth at 550 nm [-].
    spectrum : {"rayleigh", "flat"}
        Sky spectrum model.
    samples : int
        Zenith cells of the midpoint quadrature (twice as many in azimuth).
    model : str
        Sky radiance model (:data:`polarwater_simulator.sky.SKY_MODELS`).
    options : SkyOptions
        CIE type, turbidity and colour of the ``"cie_general"`` model.

    Examples
    --------
    A sky of radiance 1 everywhere would give pi; the Rayleigh sky is brighter
    toward the horizon and the sun than at the zenith:

    >>> e = sky_horizontal_irradiance(np.array([0.0, 0.0, 1.0]), 0.0966, "rayleigh", model="rayleigh")
    >>> bool(e > np.pi)
    True
    """
    sun = np.asarray(sun_direction, dtype=float)
    if sun.shape != (3,):
        raise ValueError(f"sun_direction must be a 3-vector, got shape {sun.shape}")
    mu, d, d_omega = sky.hemisphere_quadrature(samples)
    radiance = sky.sky_radiance(
        mu, d @ sun, float(sun[2]), tau_550=tau_550, spectrum=spectrum, model=model, options=options
    )
    return float(np.sum(radiance * mu * d_omega))


def _clear_share(clear: float, cloud: float) -> float:
    return clear


def _kasten_czeplak(clear: float, cloud: float) -> float:
    return clear + (1.0 - clear) * cloud**2


CLOUD_DIFFUSE = {"none": _clear_share, "kasten_czeplak1980": _kasten_czeplak}
"""How cloud cover moves the diffuse share of the global irradiance, by name (eq ``cloud_diffuse``)."""


def cloudy_diffuse_fraction(clear: float, cloud: float, model: str = "none") -> float:
    """The sky's share of the global horizontal irradiance under a cloud cover, eq ``cloud_diffuse``.

    ``"kasten_czeplak1980"``::

        f = f_0 + (1 - f_0) c^2                                             (cloud_diffuse)

    with ``f_0`` the clear sky's share [-] and ``c`` the cloud cover [0, 1]. Kasten and Czeplak
    (1980) fit ``D / G = 0.3 + 0.7 (N / 8)^2`` to ten years of hourly Hamburg data (``N`` the cover
    in oktas): this form with their clear-sky share 0.3 replaced by the scene's ``f_0``, so that a
    clear sky keeps its drawn share and an overcast one (``c = 1``) hides the sun (``f = 1``).
    ``"none"`` keeps ``f_0`` whatever the cover.

    Parameters
    ----------
    clear : float
        Clear-sky diffuse share ``f_0``, in (0, 1).
    cloud : float
        Cloud cover ``c`` [-], in [0, 1] (:data:`polarwater_simulator.sky.CIE_CLOUD_FRACTION` of a CIE type).
    model : str
        A key of :data:`CLOUD_DIFFUSE`.

    Returns
    -------
    float
        The diffuse share ``f``, in (0, 1].

    References
    ----------
    F. Kasten and G. Czeplak, "Solar and terrestrial radiation dependent on the amount and type of
    cloud", Solar Energy 24(2), 177-189, 1980.

    >>> [cloudy_diffuse_fraction(0.15, c, "kasten_czeplak1980") for c in (0.0, 1.0)]
    [0.15, 1.0]
    >>> round(cloudy_diffuse_fraction(0.3, 0.5, "kasten_czeplak1980"), 3)  # Kasten and Czeplak at 4 oktas
    0.475
    >>> cloudy_diffuse_fraction(0.15, 1.0)
    0.15
    """
    if model not in CLOUD_DIFFUSE:
        raise ValueError(f"unknown cloud diffuse model {model!r}; choose one of {', '.join(CLOUD_DIFFUSE)}")
    if not 0.0 < clear < 1.0 or not 0.0 <= cloud <= 1.0:
        raise ValueError(f"clear share must lie in (0, 1) and cloud cover in [0, 1], got {clear}, {cloud}")
    return float(CLOUD_DIFFUSE[model](clear, cloud))


@dataclass(frozen=True)
class Illumination:
    """Sky zenith radiance 1; the sun's normal irradiance at 550 nm; global horizontal irradiance."""

    sun_normal_irradiance: float
    global_horizontal: float

    @classmethod
    def of(
        cls,
        sun_direction: np.ndarray,
        tau_550: float,
        spectrum: str,
        diffuse_fraction: float,
        model: str = sky.DEFAULT_MODEL,
        options: sky.SkyOptions = sky.DEFAULT_OPTIONS,
    ) -> Illumination:
        """Eq ``sun_normal`` for a sun direction and the sky's optical depth, spectrum and diffuse share.

        The sun's beam on the ground and the sky add up to the global irradiance:

        >>> light = Illumination.of(np.array([0.0, 0.0, 1.0]), 0.0966, "rayleigh", 0.15)
        >>> beam = light.sun_normal_irradiance * float(sky.sun_transmittance(1.0))
        >>> round((beam + 0.15 * light.global_horizontal) / light.global_horizontal, 9)
        1.0
        """
        if not 0.0 < diffuse_fraction <= 1.0:
            raise ValueError(f"diffuse_fraction must lie in (0, 1], got {diffuse_fraction}")
        e_sky = sky_horizontal_irradiance(sun_direction, tau_550, spectrum, model=model, options=options)
        cos_sun = float(np.asarray(sun_direction, dtype=float)[2])
        transmittance = float(sky.sun_transmittance(cos_sun, tau_550=tau_550, spectrum=spectrum))
        f = diffuse_fraction
        e_sun = e_sky * (1.0 - f) / (f * transmittance * max(cos_sun, MIN_COS_SUN))
        return cls(e_sun, e_sky / f)
