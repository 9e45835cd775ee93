"""Clear-sky polarization patterns: degree and field direction of the sky's linear polarization.

Patterns are chosen by name from :data:`POLARIZATION_MODELS` (``sky.polarization``
in a scene file). Directions are unit vectors in a frame whose z axis is the
zenith; each model returns the degree of linear polarization and the
oscillation direction of its polarized part (a unit vector perpendicular to the
viewing direction; its sign carries no meaning).

``"rayleigh"`` (default): the paper's eq 1 (eq ``rayleigh_scattering``),
``DoP = eta_max sin^2 gamma / (1 + cos^2 gamma)`` with the field perpendicular
to the scattering plane, ``e ~ sun x view``. Its only zeros are the sun and the
anti-sun (index +1 singularities).

``"berry"``: Berry, Dennis & Lee [1]_. Multiple scattering splits each of those
singularities into two of index +1/2 along the solar vertical: the Babinet
(above the sun) and Brewster (below) neutral points, the Arago point (above the
anti-sun) and a fourth below it. In the stereographic projection of the sky
``zeta = tan(theta / 2) exp(i phi) = (x + i y) / (1 + z)`` the pattern is the
complex function (eq ``berry_w``)

    w(zeta) = -4 (zeta - zeta_Bab)(zeta - zeta_Bre)(zeta - zeta_Ara)(zeta - zeta_4)
              / ((1 + |zeta|^2)^2 |zeta_Bab - zeta_4| |zeta_Bre - zeta_Ara|)

with the sun-side points ``delta / 2`` on either side of the sun,
``zeta_Bab, zeta_Bre = tan((theta_s -+ delta / 2) / 2) exp(i phi_s)``, and the
anti-sun points their antipodes, ``zeta_Ara = -1 / conj(zeta_Bre)``,
``zeta_4 = -1 / conj(zeta_Bab)`` (eq ``berry_neutral_points``). The field makes
the angle ``arg(w exp(-2 i phi_s)) / 2`` with the projection's x axis (the
projection is conformal, so the angle carries over to the sky), and
``DoP = eta_max |w| / (2 - |w|)``. With ``delta = 0``, ``|w| = sin^2 gamma``
and the pattern is exactly eq 1 (checked in ``tests/test_sky.py``).
``delta`` is the angular separation of the Babinet and Brewster points; 30 deg
(each 15 deg from the sun) is typical of observations.

Under cloud (eq ``cloudy_eta_max``): clouds scatter many times and send on
light of low polarization, while the angle of polarization keeps the clear
sky's pattern (Pomozi, Horvath & Wehner [2]_ for partly cloudy skies;
Hegedus et al. [3]_ measured p < 16 % under totally overcast skies, with the
same angle pattern). With a share ``cloud`` of the sky's light coming through
cloud, each pattern's maximum degree becomes

    eta_cloudy = (1 - cloud) eta_max + cloud min(eta_max, p_overcast)

with ``p_overcast`` = :data:`OVERCAST_DOP` = 0.16, the upper end of their
measurements (model ``"hegedus2007"`` of :data:`CLOUD_DEPOLARIZATION`;
``"none"`` keeps ``eta_max``). The CIE sky types give ``cloud``
(:data:`polarwater_simulator.sky.CIE_CLOUD_FRACTION`).

All functions take an array namespace ``xp`` (numpy or the emitter's drjit
shim, with ``sqrt``, ``maximum`` and ``where``) and use no complex numbers, so
that the renderer and the analysis evaluate the same formulas.

References
----------
.. [1] M. V. Berry, M. R. Dennis, R. L. Lee Jr, "Polarization singularities in
   the clear sky", New J. Phys. 6, 162 (2004).
.. [2] I. Pomozi, G. Horvath, R. Wehner, "How the clear-sky angle of
   polarization pattern continues underneath clouds: full-sky measurements
   and implications for animal orientation", J. Exp. Biol. 204, 2933 (2001).
.. [3] R. Hegedus, S. Akesson, G. Horvath, "Polarization patterns of thick
   clouds: overcast skies have distribution of the angle of polarization
   similar to that of clear skies", J. Opt. Soc. Am. A 24(8), 2347 (2007).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np
from polarwater_simulator.sky import NUMPY

DEFAULT_POLARIZATION = "rayleigh"
NEUTRAL_POINT_SEPARATION_DEG = 30.0
NEUTRAL_POINTS = ("babinet", "brewster", "arago", "fourth")
Vector = tuple[Any, Any, Any]
OVERCAST_DOP = 0.16  # [-] Hegedus et al. 2007: degree of linear polarization under total overcast below 16 %
CLOUD_DEPOLARIZATION = ("hegedus2007", "none")
DEFAULT_CLOUD_DEPOLARIZATION = "hegedus2007"


def cloudy_eta_max(eta_max: float, cloud: float, model: str = DEFAULT_CLOUD_DEPOLARIZATION) -> float:
    """Maximum degree of polarization with a share ``cloud`` [-] of cloud light, eq ``cloudy_eta_max``.

    Parameters
    ----------
    eta_max : float
        The clear sky's maximum degree of polarization [-].
    cloud : float
        Share of the sky's light that comes through cloud, in [0, 1] [-].
    model : {"hegedus2007", "none"}
        See :data:`CLOUD_DEPOLARIZATION`.

    Examples
    --------
    >>> cloudy_eta_max(0.8, 0.0), cloudy_eta_max(0.8, 1.0), round(cloudy_eta_max(0.8, 0.5), 6)
    (0.8, 0.16, 0.48)
    >>> cloudy_eta_max(0.8, 1.0, "none")
    0.8
    """
    if model not in CLOUD_DEPOLARIZATION:
        raise ValueError(
            f"unknown cloud depolarization {model!r}; choose one of {', '.join(CLOUD_DEPOLARIZATION)}"
        )
    if not 0.0 <= cloud <= 1.0:
        raise ValueError(f"cloud must lie in [0, 1], got {cloud}")
    if model == "none" or cloud == 0.0:
        return float(eta_max)
    return float((1.0 - cloud) * eta_max + cloud * min(eta_max, OVERCAST_DOP))


def validate_polarization(model: str) -> str:
    """Raise ``ValueError`` unless ``model`` names a pattern of :data:`POLARIZATION_MODELS`."""
    if model not in POLARIZATION_MODELS:
        raise ValueError(
            f"unknown sky polarization {model!r}; choose one of {', '.join(POLARIZATION_MODELS)}"
        )
    return model


def _solar_vertical(sun: np.ndarray, separation_deg: float) -> tuple[float, float, float]:
    sun = np.asarray(sun, dtype=float)
    if sun.shape != (3,) or not np.isclose(np.linalg.norm(sun), 1.0):
        raise ValueError(f"sun must be a unit 3-vector, got {sun.tolist()}")
    if not 0.0 <= separation_deg < 180.0:
        raise ValueError(f"separation_deg must lie in [0, 180), got {separation_deg}")
    theta = float(np.arccos(np.clip(sun[2], -1.0, 1.0)))
    return theta, float(np.arctan2(sun[1], sun[0])), float(np.radians(separation_deg) / 2)


def neutral_points(
    sun: np.ndarray, separation_deg: float = NEUTRAL_POINT_SEPARATION_DEG
) -> dict[str, np.ndarray]:
    """Return the unit directions (z up) of the four neutral points, eq ``berry_neutral_points``.

    Babinet and Brewster lie on the solar vertical ``delta / 2`` above and below
    the sun; Arago and the fourth point are the antipodes of Brewster and Babinet.

    Parameters
    ----------
    sun : array_like, shape (3,)
        Unit vector towards the sun, z up [-].
    separation_deg : float
        Angular separation delta of the Babinet and Brewster points [deg].

    Examples
    --------
    Sun at zenith 40 deg, delta 30 deg: Babinet at zenith 25 deg, Brewster at 55 deg;
    Arago, 15 deg above the anti-sun, is still 35 deg below the horizon (it rises
    only with a low sun), and the fourth point is below it:

    >>> s = np.array([np.sin(np.radians(40)), 0.0, np.cos(np.radians(40))])
    >>> p = neutral_points(s, 30.0)
    >>> [round(float(np.degrees(np.arccos(p[k][2]))), 6) for k in NEUTRAL_POINTS]
    [25.0, 55.0, 125.0, 155.0]
    """
    theta, azimuth, half = _solar_vertical(sun, separation_deg)

    def at(zenith: float) -> np.ndarray:
        return np.array([np.sin(zenith) * np.cos(azimuth), np.sin(zenith) * np.sin(azimuth), np.cos(zenith)])

    babinet, brewster = at(theta - half), at(theta + half)
    return {"babinet": babinet, "brewster": brewster, "arago": -brewster, "fourth": -babinet}


def berry_w(
    x: Any, y: Any, z: Any, sun: np.ndarray, separation_deg: float, xp: Any = NUMPY
) -> tuple[Any, Any]:
    """Real and imaginary parts of ``w exp(-2 i phi_s)`` (eq ``berry_w``) for directions (x, y, z).

    Each sun-side point ``b`` pairs with its antipode ``-1 / conj(b)``; the pair's
    factor ``(zeta - b)(zeta + 1 / conj(b)) / |b + 1 / conj(b)|`` equals
    ``(zeta - b)(1 + zeta conj(b)) / (1 + |b|^2)`` times ``exp(i phi_s)``, which
    stays finite when ``b`` crosses the zenith and its antipode the nadir, and
    cancels ``exp(-2 i phi_s)``.
    """
    theta, azimuth, half = _solar_vertical(sun, separation_deg)
    one_plus_z = xp.maximum(1.0 + z, 1e-12)
    zr, zi = x / one_plus_z, y / one_plus_z
    re: Any = -4.0
    im: Any = 0.0
    for zenith in (theta - half, theta + half):
        b = complex(np.tan(zenith / 2) * np.exp(1j * azimuth))
        ar, ai = zr - b.real, zi - b.imag  # zeta - b
        cr, ci = 1.0 + zr * b.real + zi * b.imag, zi * b.real - zr * b.imag  # 1 + zeta conj(b)
        weight = 1.0 / (1.0 + abs(b) ** 2)
        pr, pi = (ar * cr - ai * ci) * weight, (ar * ci + ai * cr) * weight
        re, im = re * pr - im * pi, re * pi + im * pr
    r2 = zr * zr + zi * zi
    scale = 1.0 / ((1.0 + r2) * (1.0 + r2))
    return re * scale, im * scale


def _stereographic_axes(x: Any, y: Any, z: Any, xp: Any) -> tuple[Vector, Vector]:
    """Return unit tangent vectors along the projection's x and y axes at direction (x, y, z)."""
    one_plus_z = xp.maximum(1.0 + z, 1e-12)
    u, v = x / one_plus_z, y / one_plus_z
    # d(direction)/du and d(direction)/dv of direction = (2u, 2v, 1 - r^2) / (1 + r^2), up to 2 / (1 + r^2)^2
    du = (1.0 + v * v - u * u, -2.0 * u * v, -2.0 * u)
    dv = (-2.0 * u * v, 1.0 + u * u - v * v, -2.0 * v)
    norm = 1.0 + u * u + v * v  # both have this length: the projection is conformal
    return (du[0] / norm, du[1] / norm, du[2] / norm), (dv[0] / norm, dv[1] / norm, dv[2] / norm)


def rayleigh_pattern(
    x: Any, y: Any, z: Any, sun: np.ndarray, eta_max: float, separation_deg: float, xp: Any = NUMPY
) -> tuple[Any, Vector]:
    """Eq 1: degree of polarization and field direction ``sun x view`` (``separation_deg`` unused)."""
    sx, sy, sz = (float(v) for v in sun)  # Python floats: numpy scalars would pull drjit arrays into numpy
    cos_gamma = x * sx + y * sy + z * sz
    cos2 = cos_gamma * cos_gamma
    dop = eta_max * (1.0 - cos2) / (1.0 + cos2)
    field = (sy * z - sz * y, sz * x - sx * z, sx * y - sy * x)
    norm = xp.sqrt(xp.maximum(field[0] * field[0] + field[1] * field[1] + field[2] * field[2], 1e-30))
    return dop, (field[0] / norm, field[1] / norm, field[2] / norm)


def berry_pattern(
    x: Any, y: Any, z: Any, sun: np.ndarray, eta_max: float, separation_deg: float, xp: Any = NUMPY
) -> tuple[Any, Vector]:
    """Berry, Dennis & Lee: degree of polarization and field direction with four neutral points."""
    re, im = berry_w(x, y, z, sun, separation_deg, xp)
    magnitude = xp.sqrt(re * re + im * im)
    dop = eta_max * magnitude / (2.0 - magnitude)
    cos2 = xp.where(magnitude > 1e-12, re / xp.maximum(magnitude, 1e-12), 1.0)
    cos_half = xp.sqrt(xp.maximum(0.5 * (1.0 + cos2), 0.0))
    sin_half = xp.sqrt(xp.maximum(0.5 * (1.0 - cos2), 0.0))
    sin_half = xp.where(im < 0.0, -sin_half, sin_half)
    du, dv = _stereographic_axes(x, y, z, xp)
    field = tuple(cos_half * a + sin_half * b for a, b in zip(du, dv, strict=True))
    return dop, (field[0], field[1], field[2])


POLARIZATION_MODELS: dict[str, Callable[..., tuple[Any, Vector]]] = {
    "rayleigh": rayleigh_pattern,
    "berry": berry_pattern,
}
"""The polarization registry: pattern name -> function; the scene schema's ``sky.polarization`` names."""


def sky_polarization(
    directions: np.ndarray,
    sun: np.ndarray,
    eta_max: float = 0.8,
    model: str = DEFAULT_POLARIZATION,
    separation_deg: float = NEUTRAL_POINT_SEPARATION_DEG,
) -> tuple[np.ndarray, np.ndarray]:
    """Degree of polarization (...) and unit field direction (..., 3) for unit ``directions`` (..., 3).

    Examples
    --------
    Eq 1 at 90 deg from the sun, and the same point for the Berry pattern:

    >>> sun = np.array([0.0, 0.0, 1.0])
    >>> view = np.array([[1.0, 0.0, 0.0]])
    >>> dop, field = sky_polarization(view, sun, 0.8)
    >>> round(float(dop[0]), 6), (field[0] + 0.0).round(6).tolist()
    (0.8, [0.0, 1.0, 0.0])
    >>> round(float(sky_polarization(view, sun, 0.8, "berry", 0.0)[0][0]), 6)
    0.8
    """
    d = np.asarray(directions, dtype=float)
    if d.shape[-1] != 3:
        raise ValueError(f"expected directions (..., 3), got shape {d.shape}")
    pattern = POLARIZATION_MODELS[validate_polarization(model)]
    dop, field = pattern(
        d[..., 0], d[..., 1], d[..., 2], np.asarray(sun, dtype=float), eta_max, separation_deg
    )
    return np.asarray(dop), np.stack(field, axis=-1)
