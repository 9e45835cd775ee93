"""Sky colour with turbidity: Preetham chromaticity on CIE daylight spectra.

The colour of a direction is its CIE 1931 chromaticity (x, y), and from it a
spectrum. Preetham, Shirley & Smits [1]_ fit the clear sky's chromaticity
with the Perez form [2]_ whose five coefficients are linear in the
turbidity ``T``, over a zenith value that is a polynomial in ``T`` and the
sun's zenith angle ``theta_s`` (eq ``preetham_chromaticity``)::

    x(theta, gamma) = x_z F_x(theta, gamma) / F_x(0, theta_s)
    F(theta, gamma) = (1 + A exp(B / cos theta)) (1 + C exp(D gamma) + E cos^2 gamma)
    x_z = [T^2, T, 1] M_x [theta_s^3, theta_s^2, theta_s, 1]^T

and likewise for y. Their fit comes from Nishita et al.'s multiple-scattering
sky with aerosols, so it has what single Rayleigh scattering lacks: a pale
horizon that whitens with turbidity. The spectrum of a chromaticity is the
CIE daylight one, ``S = S_0 + M_1 S_1 + M_2 S_2`` with
(eq ``cie_daylight``, CIE 015:2018 [3]_ sec. 4.1)::

    M_1 = (-1.3515 - 1.7703 x + 5.9114 y) / (0.0241 + 0.2562 x - 0.7341 y)
    M_2 = (0.0300 - 31.4424 x + 30.0717 y) / (0.0241 + 0.2562 x - 0.7341 y)

which Preetham et al. use too. Under cloud the sky turns to the neutral
daylight of an overcast sky, about 6500 K [4]_: a share ``cloud`` of the
chromaticity is D65's (eq ``cloudy_chromaticity``).

Functions take an array namespace ``xp`` as :mod:`polarwater_simulator.sky`
does, with ``exp``, ``maximum``, ``cos``, ``acos`` and ``interp_regular``
(:func:`interp_regular` in numpy).

References
----------
.. [1] A. J. Preetham, P. Shirley, B. Smits, "A practical analytic model for
   daylight", SIGGRAPH 1999, Appendix A.2.
.. [2] R. Perez, R. Seals, J. Michalsky, "All-weather model for sky luminance
   distribution - preliminary configuration and validation", Solar Energy
   50(3), 1993.
.. [3] CIE 015:2018, *Colorimetry*, 4th ed., Table 6 (S_0, S_1, S_2 at 10 nm).
.. [4] J. Hernandez-Andres, J. Romero, J. L. Nieves, R. L. Lee Jr, "Color and
   spectral analysis of daylight in southern Europe", J. Opt. Soc. Am. A
   18(6), 2001 (overcast skies near 6500 K, clear zenith skies far bluer).
"""

from __future__ import annotations

from types import SimpleNamespace
from typing import Any

import numpy as np

DAYLIGHT_START_NM, DAYLIGHT_STEP_NM = 300.0, 10.0
# CIE daylight basis S_0, S_1, S_2 [-], 300 to 830 nm every 10 nm (CIE 015:2018 Table 6)
DAYLIGHT_S0 = (
    0.04, 6.0, 29.6, 55.3, 57.3, 61.8, 61.5, 68.8, 63.4, 65.8, 94.8, 104.8, 105.9, 96.8, 113.9, 125.6,
    125.5, 121.3, 121.3, 113.5, 113.1, 110.8, 106.5, 108.8, 105.3, 104.4, 100.0, 96.0, 95.1, 89.1, 90.5,
    90.3, 88.4, 84.0, 85.1, 81.9, 82.6, 84.9, 81.3, 71.9, 74.3, 76.4, 63.3, 71.7, 77.0, 65.2, 47.7, 68.6,
    65.0, 66.0, 61.0, 53.3, 58.9, 61.9,
)  # fmt: skip
DAYLIGHT_S1 = (
    0.02, 4.5, 22.4, 42.0, 40.6, 41.6, 38.0, 42.4, 38.5, 35.0, 43.4, 46.3, 43.9, 37.1, 36.7, 35.9, 32.6,
    27.9, 24.3, 20.1, 16.2, 13.2, 8.6, 6.1, 4.2, 1.9, 0.0, -1.6, -3.5, -3.5, -5.8, -7.2, -8.6, -9.5,
    -10.9, -10.7, -12.0, -14.0, -13.6, -12.0, -13.3, -12.9, -10.6, -11.6, -12.2, -10.2, -7.8, -11.2,
    -10.4, -10.6, -9.7, -8.3, -9.3, -9.8,
)  # fmt: skip
DAYLIGHT_S2 = (
    0.0, 2.0, 4.0, 8.5, 7.8, 6.7, 5.3, 6.1, 3.0, 1.2, -1.1, -0.5, -0.7, -1.2, -2.6, -2.9, -2.8, -2.6,
    -2.6, -1.8, -1.5, -1.3, -1.2, -1.0, -0.5, -0.3, 0.0, 0.2, 0.5, 2.1, 3.2, 4.1, 4.7, 5.1, 6.7, 7.3,
    8.6, 9.8, 10.2, 8.3, 9.6, 8.5, 7.0, 7.6, 8.0, 6.7, 5.2, 7.4, 6.8, 7.0, 6.4, 5.5, 6.1, 6.5,
)  # fmt: skip
D65_XY = (0.31271, 0.32902)  # CIE 015:2018 Table T.3, 2 deg observer
TURBIDITY_RANGE = (2.0, 10.0)  # Preetham et al.'s fit; the sky is hazy from about T = 6

# Perez coefficients (A, B, C, D, E) = slope * T + offset, Preetham et al. Appendix A.2
PREETHAM_X = ((-0.0193, -0.2592), (-0.0665, 0.0008), (-0.0004, 0.2125), (-0.0641, -0.8989), (-0.0033, 0.0452))
PREETHAM_Y = ((-0.0167, -0.2608), (-0.0950, 0.0092), (-0.0079, 0.2102), (-0.0441, -1.6537), (-0.0109, 0.0529))
ZENITH_X = (
    (0.00166, -0.00375, 0.00209, 0.0),
    (-0.02903, 0.06377, -0.03202, 0.00394),
    (0.11693, -0.21196, 0.06052, 0.25886),
)
ZENITH_Y = (
    (0.00275, -0.00610, 0.00317, 0.0),
    (-0.04214, 0.08970, -0.04153, 0.00516),
    (0.15346, -0.26756, 0.06670, 0.26688),
)


_NP = SimpleNamespace(exp=np.exp, maximum=np.maximum, cos=np.cos)


def validate_turbidity(turbidity: float) -> float:
    """Raise ``ValueError`` unless ``turbidity`` lies in :data:`TURBIDITY_RANGE`."""
    low, high = TURBIDITY_RANGE
    if not low <= float(turbidity) <= high:
        raise ValueError(f"turbidity must lie in [{low:g}, {high:g}], got {turbidity}")
    return float(turbidity)


def zenith_chromaticity(turbidity: float, sun_zenith_rad: float) -> tuple[float, float]:
    """Preetham's zenith chromaticity (x_z, y_z) [-] for turbidity ``T`` [-] and sun zenith [rad].

    >>> [round(v, 4) for v in zenith_chromaticity(3.0, np.radians(40.0))]
    [0.2477, 0.2535]
    """
    t = np.array([turbidity**2, turbidity, 1.0])
    s = np.array([sun_zenith_rad**3, sun_zenith_rad**2, sun_zenith_rad, 1.0])
    return float(t @ np.array(ZENITH_X) @ s), float(t @ np.array(ZENITH_Y) @ s)


def perez(cos_view: Any, gamma: Any, coefficients: tuple[float, ...], xp: Any) -> Any:
    """The Perez form F(theta, gamma) of eq ``preetham_chromaticity`` [-]."""
    a, b, c, d, e = coefficients
    cos_gamma = np.cos(gamma) if isinstance(gamma, float) else xp.cos(gamma)
    gradation = 1.0 + a * xp.exp(b / xp.maximum(cos_view, 1e-3))
    return gradation * (1.0 + c * xp.exp(d * gamma) + e * cos_gamma * cos_gamma)


def preetham_chromaticity(
    cos_view: Any, cos_gamma: Any, cos_sun: float, turbidity: float, xp: Any
) -> tuple[Any, Any]:
    """Clear-sky chromaticity (x, y) [-] of a direction, eq ``preetham_chromaticity``.

    Parameters
    ----------
    cos_view : array_like
        Cosine of the view's zenith angle [-].
    cos_gamma : array_like
        Cosine of the angle between the view and the sun [-].
    cos_sun : float
        Cosine of the sun's zenith angle [-].
    turbidity : float
        Linke-like turbidity T [-], 2 (very clear) to 10 (hazy).
    xp : namespace
        Array functions.

    Examples
    --------
    Sun at zenith 40 deg, T = 3: the zenith is blue (x_z of :func:`zenith_chromaticity`), the
    horizon 90 deg from the sun much paler:

    >>> from polarwater_simulator.sky import NUMPY
    >>> zs = np.radians(40.0)
    >>> [round(float(v), 4) for v in preetham_chromaticity(1.0, np.cos(zs), np.cos(zs), 3.0, NUMPY)]
    [0.2477, 0.2535]
    >>> [round(float(v), 3) for v in preetham_chromaticity(0.035, 0.0, np.cos(zs), 3.0, NUMPY)]
    [0.31, 0.315]
    """
    sun_zenith = float(np.arccos(np.clip(cos_sun, -1.0, 1.0)))
    x_z, y_z = zenith_chromaticity(turbidity, sun_zenith)
    gamma = xp.acos(cos_gamma)
    out = []
    for zenith_value, table in ((x_z, PREETHAM_X), (y_z, PREETHAM_Y)):
        coefficients = tuple(slope * turbidity + offset for slope, offset in table)
        norm = float(perez(1.0, sun_zenith, coefficients, _NP))
        out.append(perez(cos_view, gamma, coefficients, xp) * (zenith_value / norm))
    return out[0], out[1]


def cloudy_chromaticity(x: Any, y: Any, cloud: float) -> tuple[Any, Any]:
    """Eq ``cloudy_chromaticity``: a share ``cloud`` [-] of the chromaticity is overcast daylight (D65).

    >>> cloudy_chromaticity(0.27, 0.28, 1.0)
    (0.31271, 0.32902)
    """
    if cloud == 0.0:
        return x, y
    return x * (1.0 - cloud) + D65_XY[0] * cloud, y * (1.0 - cloud) + D65_XY[1] * cloud


def daylight_weights(x: Any, y: Any) -> tuple[Any, Any]:
    """M_1, M_2 of eq ``cie_daylight`` [-] for a chromaticity (x, y).

    >>> [round(float(m), 4) for m in daylight_weights(*D65_XY)]
    [-0.2904, -0.6688]
    """
    m = 0.0241 + 0.2562 * x - 0.7341 * y
    return (-1.3515 - 1.7703 * x + 5.9114 * y) / m, (0.0300 - 31.4424 * x + 30.0717 * y) / m


def daylight_basis(wavelength_nm: Any, xp: Any) -> tuple[Any, Any, Any]:
    """S_0, S_1, S_2 [-] at ``wavelength_nm`` [nm], linearly interpolated from the 10 nm table."""
    return tuple(
        xp.interp_regular(wavelength_nm, DAYLIGHT_START_NM, DAYLIGHT_STEP_NM, table)
        for table in (DAYLIGHT_S0, DAYLIGHT_S1, DAYLIGHT_S2)
    )


def daylight_ratio(wavelength_nm: Any, x: Any, y: Any, reference_nm: float, xp: Any) -> Any:
    """Daylight spectrum of chromaticity (x, y) at ``wavelength_nm`` over its value at ``reference_nm`` [-].

    >>> from polarwater_simulator.sky import NUMPY
    >>> round(float(daylight_ratio(450.0, *D65_XY, 550.0, NUMPY)), 3)  # D65's table: 117.01 / 104.05 = 1.125
    1.126
    """
    m1, m2 = daylight_weights(x, y)
    s0, s1, s2 = daylight_basis(wavelength_nm, xp)
    r0, r1, r2 = (
        float(interp_regular(reference_nm, DAYLIGHT_START_NM, DAYLIGHT_STEP_NM, table))
        for table in (DAYLIGHT_S0, DAYLIGHT_S1, DAYLIGHT_S2)
    )
    return (s0 + m1 * s1 + m2 * s2) / xp.maximum(r0 + m1 * r1 + m2 * r2, 1e-9)


def interp_regular(x: Any, start: float, step: float, table: tuple[float, ...]) -> Any:
    """Linear interpolation in a table sampled at ``start + k step``, clamped at its ends (numpy)."""
    return np.interp(x, start + step * np.arange(len(table)), np.asarray(table))


def preetham_colour(
    cos_view: Any,
    cos_gamma: Any,
    cos_sun: float,
    wavelength_nm: Any,
    turbidity: float,
    cloud: float,
    reference_nm: float,
    xp: Any,
) -> Any:
    """Radiance at ``wavelength_nm`` over radiance at ``reference_nm`` [-] of a direction's sky colour.

    Preetham's chromaticity (eq ``preetham_chromaticity``), moved towards overcast daylight by
    ``cloud`` (eq ``cloudy_chromaticity``), as a CIE daylight spectrum (eq ``cie_daylight``).
    """
    x, y = preetham_chromaticity(cos_view, cos_gamma, cos_sun, turbidity, xp)
    x, y = cloudy_chromaticity(x, y, cloud)
    return daylight_ratio(wavelength_nm, x, y, reference_nm, xp)
