"""Clear-sky radiance models shared by numpy code and the Mitsuba emitter.

Models are chosen by name from :data:`SKY_MODELS` (``sky.model`` in a scene
file); every model is normalized so that the zenith radiance at 550 nm
equals ``scale``.

``"cie_clear"`` (default): the CIE standard general sky, clear type 12
(ISO 15469:2004 / CIE S 011/E:2003 [4]_), whose relative luminance is

    L / L_z = f(chi) phi(Z) / (f(Z_s) phi(0))                         (eq ``cie_general_sky``)
    phi(Z) = 1 + a exp(b / cos Z),  f(chi) = 1 + c (exp(d chi) - exp(d pi / 2)) + e cos^2 chi

with the view's zenith angle ``Z``, the sun's ``Z_s``, the scattering angle
``chi`` and, for type 12, a = -1, b = -0.32, c = 10, d = -3, e = 0.45
(:data:`CIE_CLEAR`). It sets the 550 nm radiance of every direction; the
single-scattering model below sets its colour (the ratio of its radiance at
each wavelength to its radiance at 550 nm in that direction), so the zenith
stays blue and the horizon whiter. With sun zenith 35 deg, 2 deg above the
horizon, the CIE sky is 1.31x the zenith at 90 deg from the sun's azimuth and
1.38x opposite it, where the single-scattering sky is 6.1x and 7.9x.

``"cie_general"``: any of the 15 CIE standard general skies (``cie_type`` 1 to
15 of :data:`CIE_SKY_TYPES`, ISO 15469 Table 1: 1-5 overcast, 6-10 partly
cloudy, 11-15 clear; type 12 is :data:`CIE_CLEAR`), eq ``cie_general_sky``
for its 550 nm radiance and a colour model of :data:`SKY_COLOURS` for the
rest of the spectrum: ``"preetham"`` (default: Preetham et al.'s
turbidity-dependent chromaticity as a CIE daylight spectrum,
:mod:`polarwater_simulator.sky_colour`, turned towards overcast daylight by
the type's :data:`CIE_CLOUD_FRACTION`) or ``"single_scattering"`` (the colour
``"cie_clear"`` uses, so that type 12 with it is ``"cie_clear"`` exactly).

Why the ``"cie_clear"`` horizon is orange-brown: its colour is the
single-scattering ratio ``L(lambda) / L(550)``. Toward the horizon
``1 - exp(-tau / mu)`` saturates at every wavelength (the optical path is many
Rayleigh depths at 450 nm, about one at 650 nm), so the horizon takes the
colour of the 5778 K sun after its own Rayleigh extinction: with the sun at
zenith 40 deg, 2 deg above the horizon and 90 deg from the sun it is at
x, y = 0.325, 0.347 (about 5700 K and above the daylight locus, a yellow-olive
against the camera's D65 white, and dimmer than the sky above it). A real
clear horizon is whitened by multiple scattering and aerosols, which
Preetham's fit to a multiple-scattering, turbid atmosphere carries: 0.316,
0.322 (about 6600 K, by the daylight locus) at the default T = 4, with the
zenith at 0.252, 0.260 (tests/test_sky_colour.py checks these against the
model and against measured clear skies).

``"rayleigh"``: single-scattering Rayleigh sky over a plane-parallel,
optically thin atmosphere [1]_. For a view of zenith cosine ``mu`` and
scattering angle ``gamma`` from the sun,

    L(lambda) = E(lambda) * P(gamma) * (1 - exp(-tau(lambda) / mu)) * exp(-tau(lambda) m_sun)

with the Rayleigh phase function ``P = 3/4 (1 + cos^2 gamma)``, the Rayleigh
optical depth ``tau(lambda) = tau_550 (550 / lambda)^4`` [2]_, the solar air
mass ``m_sun`` of Kasten & Young [3]_ and a 5778 K black-body sun ``E``. Its
``1 - exp(-tau / mu)`` term brightens the sky far too much toward the
horizon for a real atmosphere (it ignores multiple scattering and the
extinction of the scattered light on its way down).

``spectrum="flat"`` removes the colour: a spectrally flat sky with the same
angular pattern (``tau`` fixed at ``tau_550``, a flat sun), for validation.

All functions take an array namespace ``xp`` (numpy, or a drjit-compatible
shim) so that the renderer and the analysis evaluate the same formulas.

References
----------
.. [1] S. Chandrasekhar, *Radiative Transfer*, 1960, Ch. I.
.. [2] A. Bucholtz, "Rayleigh-scattering calculations for the terrestrial
   atmosphere", Appl. Opt. 34, 1995 (tau_550 = 0.0966 at sea level).
.. [3] F. Kasten, A. T. Young, "Revised optical air mass tables and
   approximation formula", Appl. Opt. 28, 1989.
.. [4] CIE S 011/E:2003 (ISO 15469:2004), *Spatial distribution of daylight -
   CIE standard general sky*; R. Kittler, R. Perez, S. Darula, "A set of
   standard skies characterizing daylight conditions for computer and energy
   conscious design", US-SK project report, 1998; S. Darula, R. Kittler,
   "CIE general sky standard defining luminance distributions", eSim 2002.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from types import SimpleNamespace
from typing import Any

import numpy as np
from polarwater_simulator import sky_colour

SKY_SPECTRA = ("rayleigh", "flat")
DEFAULT_SPECTRUM = "rayleigh"
DEFAULT_MODEL = "cie_clear"
TAU_550 = 0.0966
MU_MIN = 0.02
SUN_TEMPERATURE_K = 5778.0
REFERENCE_NM = 550.0

NUMPY = SimpleNamespace(exp=np.exp, maximum=np.maximum, where=np.where, sqrt=np.sqrt)
NUMPY.cos, NUMPY.acos = np.cos, lambda c: np.arccos(np.clip(c, -1.0, 1.0))
NUMPY.interp_regular = sky_colour.interp_regular


@dataclass(frozen=True)
class CieParameters:
    """Gradation (a, b) and scattering indicatrix (c, d, e) of a CIE standard general sky."""

    a: float
    b: float
    c: float
    d: float
    e: float


CIE_CLEAR = CieParameters(a=-1.0, b=-0.32, c=10.0, d=-3.0, e=0.45)  # type 12, ISO 15469 Table 1

_GRADATIONS = {
    1: (4.0, -0.70),
    2: (1.1, -0.8),
    3: (0.0, -1.0),
    4: (-1.0, -0.55),
    5: (-1.0, -0.32),
    6: (-1.0, -0.15),
}
_INDICATRICES = {
    1: (0.0, -1.0, 0.0),
    2: (2.0, -1.5, 0.15),
    3: (5.0, -2.5, 0.30),
    4: (10.0, -3.0, 0.45),
    5: (16.0, -3.0, 0.30),
    6: (24.0, -2.8, 0.15),
}
# (gradation group, indicatrix group) of each standard sky, ISO 15469 / CIE S 011 Table 1
_TYPE_GROUPS = {
    1: (1, 1), 2: (1, 2), 3: (2, 1), 4: (2, 2), 5: (3, 1), 6: (3, 2), 7: (3, 3), 8: (3, 4),
    9: (4, 2), 10: (4, 3), 11: (4, 4), 12: (5, 4), 13: (5, 5), 14: (6, 5), 15: (6, 6),
}  # fmt: skip
CIE_SKY_TYPES: dict[int, CieParameters] = {
    number: CieParameters(*_GRADATIONS[g], *_INDICATRICES[i]) for number, (g, i) in _TYPE_GROUPS.items()
}
"""The 15 CIE standard general skies by number: 1-5 overcast, 6-10 partly cloudy, 11-15 clear."""

CIE_SKY_DESCRIPTIONS = {
    1: "CIE standard overcast sky, steep gradation towards the zenith, azimuthal uniformity",
    2: "overcast, steep gradation and slight brightening towards the sun",
    3: "overcast, moderately graded, azimuthal uniformity",
    4: "overcast, moderately graded and slight brightening towards the sun",
    5: "sky of uniform luminance",
    6: "partly cloudy, no gradation towards the zenith, slight brightening towards the sun",
    7: "partly cloudy, no gradation towards the zenith, brighter circumsolar region",
    8: "partly cloudy, no gradation towards the zenith, distinct solar corona",
    9: "partly cloudy, with the obscured sun",
    10: "partly cloudy, with brighter circumsolar region",
    11: "white-blue sky with distinct solar corona",
    12: "CIE standard clear sky, low illuminance turbidity",
    13: "CIE standard clear sky, polluted atmosphere",
    14: "cloudless turbid sky with broad solar corona",
    15: "white-blue turbid sky with broad solar corona",
}
CIE_CLOUD_FRACTION = {
    number: 1.0 if number <= 5 else 0.5 if number <= 10 else 0.0 for number in CIE_SKY_TYPES
}
"""Share of the sky's light that comes through cloud [-], by the standard's three groups of types.

Overcast (1-5): 1; partly cloudy (6-10): 0.5, the middle of the group (an assumption: the
standard gives luminance shapes, not cover); clear (11-15): 0. It sets how far the colour turns
to overcast daylight (:func:`polarwater_simulator.sky_colour.cloudy_chromaticity`) and the
degree of polarization falls (:func:`polarwater_simulator.sky_polarization.cloudy_eta_max`).
"""


CIE_GROUPS = ((1, 5, "overcast"), (6, 10, "partly cloudy"), (11, 15, "clear"))
"""The standard's three groups of types: first type, last type, name."""


def cie_group(cie_type: int) -> str:
    """The group of CIE standard general sky ``cie_type`` (:data:`CIE_GROUPS`).

    >>> cie_group(3), cie_group(6), cie_group(15)
    ('overcast', 'partly cloudy', 'clear')
    """
    cie_parameters(cie_type)
    return next(name for low, high, name in CIE_GROUPS if low <= cie_type <= high)


def cie_parameters(cie_type: int) -> CieParameters:
    """The gradation and indicatrix parameters of CIE standard sky ``cie_type`` (1 to 15).

    >>> cie_parameters(12) == CIE_CLEAR, cie_parameters(1)
    (True, CieParameters(a=4.0, b=-0.7, c=0.0, d=-1.0, e=0.0))
    """
    if int(cie_type) not in CIE_SKY_TYPES or int(cie_type) != cie_type:
        raise ValueError(f"cie_type must be an integer from 1 to 15, got {cie_type!r}")
    return CIE_SKY_TYPES[int(cie_type)]


SKY_COLOUR_NAMES = ("preetham", "single_scattering")  # the keys of SKY_COLOURS


@dataclass(frozen=True)
class SkyOptions:
    """Parameters of the ``"cie_general"`` model: CIE type (1-15), turbidity [-] and colour model."""

    cie_type: int = 12
    turbidity: float = 4.0
    colour: str = "preetham"

    def __post_init__(self) -> None:
        cie_parameters(self.cie_type)
        sky_colour.validate_turbidity(self.turbidity)
        if self.colour not in SKY_COLOUR_NAMES:
            raise ValueError(
                f"unknown sky colour {self.colour!r}; choose one of {', '.join(SKY_COLOUR_NAMES)}"
            )

    @property
    def cloud_fraction(self) -> float:
        """:data:`CIE_CLOUD_FRACTION` of the type [-]."""
        return CIE_CLOUD_FRACTION[self.cie_type]


DEFAULT_OPTIONS = SkyOptions()


def cie_gradation(cos_zenith: Any, p: CieParameters = CIE_CLEAR, xp: Any = NUMPY) -> Any:
    """Luminance gradation phi(Z) = 1 + a exp(b / cos Z) of eq ``cie_general_sky`` [-]; 1 at the horizon.

    >>> round(float(cie_gradation(1.0)), 4)  # 1 - exp(-0.32)
    0.2739
    """
    return 1.0 + p.a * xp.exp(p.b / xp.maximum(cos_zenith, 1e-6))


def cie_indicatrix(chi: Any, p: CieParameters = CIE_CLEAR, xp: Any = NUMPY) -> Any:
    """Scattering indicatrix f(chi) = 1 + c (exp(d chi) - exp(d pi/2)) + e cos^2 chi [-].

    ``chi`` is the angular distance from the sun [rad].

    >>> round(float(cie_indicatrix(np.pi / 2)), 6)
    1.0
    """
    cos_chi = _cos(chi, xp)
    return 1.0 + p.c * (xp.exp(p.d * chi) - float(np.exp(p.d * np.pi / 2))) + p.e * cos_chi * cos_chi


def _cos(angle: Any, xp: Any) -> Any:
    return np.cos(angle) if xp is NUMPY else xp.cos(angle)


def _acos(cosine: Any, xp: Any) -> Any:
    return np.arccos(np.clip(cosine, -1.0, 1.0)) if xp is NUMPY else xp.acos(cosine)


def cie_relative_luminance(
    cos_view: Any, cos_gamma: Any, cos_sun: float, p: CieParameters = CIE_CLEAR, xp: Any = NUMPY
) -> Any:
    """Sky luminance relative to the zenith, eq ``cie_general_sky``; 0 below the horizon [-].

    Parameters
    ----------
    cos_view : array_like
        Cosine of the viewed direction's zenith angle Z [-].
    cos_gamma : array_like
        Cosine of the angular distance chi between the view and the sun [-].
    cos_sun : float
        Cosine of the solar zenith angle Z_s [-].
    p : CieParameters
        The sky type's parameters (default: clear type 12).

    Examples
    --------
    Sun at zenith 35 deg, 2 deg above the horizon, 90 deg and 180 deg in azimuth from the sun:

    >>> z, zs = np.radians(88.0), np.radians(35.0)
    >>> side = np.cos(zs) * np.cos(z)
    >>> opposite = np.cos(zs + z)
    >>> [round(float(cie_relative_luminance(np.cos(z), c, np.cos(zs))), 3) for c in (side, opposite)]
    [1.309, 1.376]
    """
    zenith_sun = float(np.arccos(np.clip(cos_sun, -1.0, 1.0)))
    norm = float(cie_indicatrix(zenith_sun, p) * cie_gradation(1.0, p))
    chi = _acos(cos_gamma, xp)
    value = cie_indicatrix(chi, p, xp) * cie_gradation(cos_view, p, xp) / norm
    return xp.where(cos_view > 0.0, value, 0.0)


def validate_model(model: str) -> str:
    """Raise ``ValueError`` unless ``model`` names a sky radiance model of :data:`SKY_MODELS`."""
    if model not in SKY_MODELS:
        raise ValueError(f"unknown sky model {model!r}; choose one of {', '.join(SKY_MODELS)}")
    return model


def validate_spectrum(spectrum: str) -> str:
    """Raise ``ValueError`` unless ``spectrum`` is a known sky spectrum model."""
    if spectrum not in SKY_SPECTRA:
        raise ValueError(f"unknown sky spectrum {spectrum!r}; choose one of {', '.join(SKY_SPECTRA)}")
    return spectrum


def optical_depth(wavelength_nm: Any, tau_550: float, spectrum: str, xp: Any = NUMPY) -> Any:
    """Rayleigh optical depth [-] at ``wavelength_nm`` [nm].

    >>> round(float(optical_depth(450.0, 0.0966, "rayleigh")), 4)
    0.2156
    """
    if spectrum == "flat":
        return wavelength_nm * 0.0 + tau_550
    ratio2 = (REFERENCE_NM / wavelength_nm) ** 2
    return tau_550 * (ratio2 * ratio2)


def air_mass(cos_zenith: float) -> float:
    """Kasten-Young relative optical air mass [-] for a solar zenith cosine [-].

    >>> round(air_mass(1.0), 4)
    0.9997
    """
    mu = max(float(cos_zenith), 0.0)
    zenith_deg = float(np.degrees(np.arccos(mu)))
    return 1.0 / (mu + 0.50572 * max(96.07995 - zenith_deg, 1e-3) ** -1.6364)


def sun_spectrum(wavelength_nm: Any, spectrum: str, xp: Any = NUMPY) -> Any:
    """Relative solar spectral irradiance, 1 at 550 nm [-].

    A 5778 K black body (Planck's law) for ``"rayleigh"``; 1 for ``"flat"``.

    >>> round(float(sun_spectrum(550.0, "rayleigh")), 6)
    1.0
    """
    if spectrum == "flat":
        return wavelength_nm * 0.0 + 1.0
    c2 = 1.4387769e7  # second radiation constant [nm K]
    ratio = REFERENCE_NM / wavelength_nm
    ratio = ratio * (ratio * ratio) * (ratio * ratio)
    return (
        ratio
        * (np.expm1(c2 / (REFERENCE_NM * SUN_TEMPERATURE_K)))
        / (xp.exp(c2 / (wavelength_nm * SUN_TEMPERATURE_K)) - 1.0)
    )


def relative_radiance(cos_view: Any, cos_gamma: Any, cos_sun: float, tau: Any, xp: Any = NUMPY) -> Any:
    """Unnormalized single-scattering sky radiance; 0 below the horizon [-].

    >>> float(relative_radiance(-0.1, 0.0, 1.0, 0.1))
    0.0
    """
    mu = xp.maximum(cos_view, MU_MIN)
    phase = 0.75 * (1.0 + cos_gamma * cos_gamma)
    value = phase * (1.0 - xp.exp(-tau / mu)) * xp.exp(-tau * air_mass(cos_sun))
    return xp.where(cos_view > 0.0, value, 0.0)


def rayleigh_spectral_radiance(
    cos_view: Any, cos_gamma: Any, cos_sun: float, wavelength_nm: Any, tau_550: float, spectrum: str, xp: Any
) -> Any:
    """Unnormalized single-scattering spectral radiance (model ``"rayleigh"``) [-]."""
    tau = optical_depth(wavelength_nm, tau_550, spectrum, xp)
    return relative_radiance(cos_view, cos_gamma, cos_sun, tau, xp) * sun_spectrum(
        wavelength_nm, spectrum, xp
    )


@dataclass(frozen=True)
class SkyQuery:
    """Where and in what atmosphere a colour model is evaluated: the arguments of :data:`SKY_MODELS`."""

    cos_view: Any
    cos_gamma: Any
    cos_sun: float
    tau_550: float
    spectrum: str
    xp: Any


def cie_spectral_radiance(
    cos_view: Any, cos_gamma: Any, cos_sun: float, wavelength_nm: Any, tau_550: float, spectrum: str, xp: Any
) -> Any:
    """CIE clear-sky luminance with the single-scattering colour (model ``"cie_clear"``) [-].

    The colour is the single-scattering radiance at ``wavelength_nm`` over its
    radiance at 550 nm in the same direction (1 for ``spectrum="flat"``).
    """
    luminance = cie_relative_luminance(cos_view, cos_gamma, cos_sun, CIE_CLEAR, xp)
    if spectrum == "flat":
        return luminance
    coloured = rayleigh_spectral_radiance(cos_view, cos_gamma, cos_sun, wavelength_nm, tau_550, spectrum, xp)
    reference = rayleigh_spectral_radiance(cos_view, cos_gamma, cos_sun, REFERENCE_NM, tau_550, spectrum, xp)
    return luminance * coloured / xp.maximum(reference, 1e-30)


def single_scattering_colour(q: SkyQuery, wavelength_nm: Any, options: SkyOptions) -> tuple[Any, Any]:
    """Single-scattering radiance at ``wavelength_nm`` and at 550 nm, same direction [-]."""
    geometry = (q.cos_view, q.cos_gamma, q.cos_sun)
    coloured = rayleigh_spectral_radiance(*geometry, wavelength_nm, q.tau_550, q.spectrum, q.xp)
    return coloured, rayleigh_spectral_radiance(*geometry, REFERENCE_NM, q.tau_550, q.spectrum, q.xp)


def preetham_colour(q: SkyQuery, wavelength_nm: Any, options: SkyOptions) -> tuple[Any, Any]:
    """Preetham's chromaticity as a daylight spectrum over its 550 nm value, and 1 [-]."""
    turbid = (options.turbidity, options.cloud_fraction, REFERENCE_NM)
    return sky_colour.preetham_colour(q.cos_view, q.cos_gamma, q.cos_sun, wavelength_nm, *turbid, q.xp), 1.0


SKY_COLOURS: dict[str, Callable[[SkyQuery, Any, SkyOptions], tuple[Any, Any]]] = {
    "preetham": preetham_colour,
    "single_scattering": single_scattering_colour,
}
"""Colour models of ``"cie_general"``: a direction's radiance at a wavelength and at 550 nm (or 1
with the ratio first), up to a common factor [-]."""


def cie_general_spectral_radiance(
    cos_view: Any,
    cos_gamma: Any,
    cos_sun: float,
    wavelength_nm: Any,
    tau_550: float,
    spectrum: str,
    xp: Any,
    options: SkyOptions = DEFAULT_OPTIONS,
) -> Any:
    """CIE general sky ``options.cie_type`` with the colour ``options.colour`` (model ``"cie_general"``) [-].

    >>> z, zs = np.cos(np.radians(60.0)), np.cos(np.radians(40.0))
    >>> clear = cie_spectral_radiance(z, 0.3, zs, 450.0, TAU_550, "rayleigh", NUMPY)
    >>> same = SkyOptions(12, colour="single_scattering")
    >>> bool(cie_general_spectral_radiance(z, 0.3, zs, 450.0, TAU_550, "rayleigh", NUMPY, same) == clear)
    True
    """
    luminance = cie_relative_luminance(cos_view, cos_gamma, cos_sun, cie_parameters(options.cie_type), xp)
    if spectrum == "flat":
        return luminance
    query = SkyQuery(cos_view, cos_gamma, cos_sun, tau_550, spectrum, xp)
    coloured, reference = SKY_COLOURS[options.colour](query, wavelength_nm, options)
    return luminance * coloured / xp.maximum(reference, 1e-30)  # in cie_clear's order: the same bytes


SKY_MODELS: dict[str, Callable[..., Any]] = {
    "cie_clear": cie_spectral_radiance,
    "rayleigh": rayleigh_spectral_radiance,
    "cie_general": cie_general_spectral_radiance,
}
"""The sky model registry: name -> radiance function; the scene schema's ``sky.model`` names."""
MODELS_WITH_OPTIONS = frozenset({"cie_general"})  # models that take a SkyOptions after xp


def sky_radiance(
    cos_view: Any,
    cos_gamma: Any,
    cos_sun: float,
    wavelength_nm: Any = REFERENCE_NM,
    scale: float = 1.0,
    tau_550: float = TAU_550,
    spectrum: str = DEFAULT_SPECTRUM,
    xp: Any = NUMPY,
    model: str = DEFAULT_MODEL,
    options: SkyOptions = DEFAULT_OPTIONS,
) -> Any:
    """Spectral sky radiance, ``scale`` at the zenith at 550 nm [scale units].

    Parameters
    ----------
    cos_view : array_like
        Cosine of the viewed direction's zenith angle [-].
    cos_gamma : array_like
        Cosine of the scattering angle between the sun and the view [-].
    cos_sun : float
        Cosine of the solar zenith angle [-].
    wavelength_nm : array_like
        Wavelength [nm].
    scale : float
        Zenith radiance at 550 nm [any radiance unit].
    tau_550 : float
        Rayleigh optical depth at 550 nm [-].
    spectrum : str
        Spectral model, one of :data:`SKY_SPECTRA`.
    xp : namespace
        Array functions (numpy or a drjit shim).
    model : str
        Angular radiance model, a name of :data:`SKY_MODELS`.
    options : SkyOptions
        CIE type, turbidity and colour of ``"cie_general"`` (ignored by the others).

    Examples
    --------
    >>> round(float(sky_radiance(1.0, 0.5, 0.5, scale=2.0, spectrum="flat")), 6)
    2.0
    >>> bool(sky_radiance(0.05, 0.0, 1.0, model="rayleigh") > 3 * sky_radiance(0.05, 0.0, 1.0))
    True
    """
    radiance = SKY_MODELS[validate_model(model)]
    extra = (options,) if model in MODELS_WITH_OPTIONS else ()
    zenith = radiance(1.0, cos_sun, cos_sun, REFERENCE_NM, tau_550, spectrum, NUMPY, *extra)
    value = radiance(cos_view, cos_gamma, cos_sun, wavelength_nm, tau_550, spectrum, xp, *extra)
    return value * (scale / float(zenith))


def sun_transmittance(
    cos_sun: float,
    wavelength_nm: Any = REFERENCE_NM,
    tau_550: float = TAU_550,
    spectrum: str = DEFAULT_SPECTRUM,
    xp: Any = NUMPY,
) -> Any:
    """Direct-beam transmittance of the Rayleigh atmosphere [-].

    >>> round(float(sun_transmittance(1.0, spectrum="flat")), 4)
    0.9079
    """
    tau = optical_depth(wavelength_nm, tau_550, spectrum, xp)
    return xp.exp(-tau * air_mass(cos_sun)) * sun_spectrum(wavelength_nm, spectrum, xp)


def hemisphere_quadrature(samples: int = 256) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Midpoint rule over the upper hemisphere (z up).

    Returns the zenith cosines (samples, 2 samples), the unit directions
    (..., 3) and the solid angle of each cell [sr].

    >>> mu, d, w = hemisphere_quadrature(512)
    >>> round(float(w.sum()), 3), round(float(np.sum(mu * w)), 3)  # 2 pi and pi
    (6.283, 3.142)
    """
    t = (np.arange(samples) + 0.5) * (0.5 * np.pi / samples)
    p = (np.arange(2 * samples) + 0.5) * (np.pi / samples)
    tt, pp = np.meshgrid(t, p, indexing="ij")
    directions = np.stack([np.sin(tt) * np.cos(pp), np.sin(tt) * np.sin(pp), np.cos(tt)], -1)
    return np.cos(tt), directions, np.sin(tt) * (0.5 * np.pi / samples) * (np.pi / samples)
