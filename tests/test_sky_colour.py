"""The CIE general sky types, cloudy polarization, turbidity and the clear sky's colour (issue 21)."""

import warnings

import numpy as np
import pytest
from polarwater_simulator import sky, sky_colour, sky_polarization

# ISO 15469:2004 / CIE S 011/E:2003 Table 1, typed again here: (a, b, c, d, e) of each standard sky
STANDARD_TABLE = {
    1: (4.0, -0.70, 0, -1.0, 0.00),
    2: (4.0, -0.70, 2, -1.5, 0.15),
    3: (1.1, -0.8, 0, -1.0, 0.00),
    4: (1.1, -0.8, 2, -1.5, 0.15),
    5: (0.0, -1.0, 0, -1.0, 0.00),
    6: (0.0, -1.0, 2, -1.5, 0.15),
    7: (0.0, -1.0, 5, -2.5, 0.30),
    8: (0.0, -1.0, 10, -3.0, 0.45),
    9: (-1.0, -0.55, 2, -1.5, 0.15),
    10: (-1.0, -0.55, 5, -2.5, 0.30),
    11: (-1.0, -0.55, 10, -3.0, 0.45),
    12: (-1.0, -0.32, 10, -3.0, 0.45),
    13: (-1.0, -0.32, 16, -3.0, 0.30),
    14: (-1.0, -0.15, 16, -3.0, 0.30),
    15: (-1.0, -0.15, 24, -2.8, 0.15),
}
SUN_ZENITH = np.radians(40.0)
SUN = np.array([np.sin(SUN_ZENITH), 0.0, np.cos(SUN_ZENITH)])


def _direction(zenith_deg, azimuth_deg):
    t, p = np.radians(zenith_deg), np.radians(azimuth_deg)
    return np.stack(np.broadcast_arrays(np.sin(t) * np.cos(p), np.sin(t) * np.sin(p), np.cos(t)), -1)


def _standard_luminance(number, zenith, chi, sun_zenith):
    """L / L_z straight from the standard's formula and table (math module, one point at a time)."""
    import math

    a, b, c, d, e = STANDARD_TABLE[number]

    def phi(z):
        return 1 + a * math.exp(b / math.cos(z)) if z < math.pi / 2 else 1.0

    def f(x):
        return 1 + c * (math.exp(d * x) - math.exp(d * math.pi / 2)) + e * math.cos(x) ** 2

    return f(chi) * phi(zenith) / (f(sun_zenith) * phi(0.0))


@pytest.mark.parametrize("number", sorted(STANDARD_TABLE))
def test_each_cie_type_matches_the_standards_formula_and_table(number):
    d = _direction(*np.meshgrid(np.linspace(0, 89, 12), np.linspace(0, 350, 8), indexing="ij")).reshape(-1, 3)
    got = sky.sky_radiance(
        d[:, 2], d @ SUN, SUN[2], spectrum="flat", model="cie_general", options=sky.SkyOptions(number)
    )
    chi = np.arccos(np.clip(d @ SUN, -1, 1))
    points = zip(np.arccos(d[:, 2]), chi, strict=True)
    expected = [_standard_luminance(number, z, x, SUN_ZENITH) for z, x in points]
    np.testing.assert_allclose(got, expected, rtol=1e-9)


def test_published_luminance_ratios():
    """Type 1 is the CIE (Moon-Spencer) overcast sky, (1 + 2 cos Z) / 3: zenith about 3x the horizon."""
    horizon = _standard_luminance(1, np.radians(89.999), 1.0, SUN_ZENITH)
    assert 1.0 / horizon == pytest.approx(3.0, rel=0.01)  # 1 + 4 exp(-0.7) = 2.986
    zenith = np.radians(np.arange(0.0, 61.0, 4.0))
    d = _direction(np.degrees(zenith), 120.0)
    overcast = sky.sky_radiance(
        d[:, 2], d @ SUN, SUN[2], spectrum="flat", model="cie_general", options=sky.SkyOptions(1)
    )
    # within 4 % up to zenith 60 deg (the exponential gradation falls faster low down: 0.41 vs 0.49 at 80)
    np.testing.assert_allclose(overcast, (1 + 2 * np.cos(zenith)) / 3, rtol=0.04)
    # type 1 and 3 are azimuthally uniform, type 5 uniform everywhere
    for number in (1, 3, 5):
        ring = _direction(60.0, np.arange(0, 360, 30.0))
        values = sky.sky_radiance(ring[:, 2], ring @ SUN, SUN[2], 550.0, model="cie_general",
                                  spectrum="flat", options=sky.SkyOptions(number))  # fmt: skip
        np.testing.assert_allclose(values, values[0], rtol=1e-12)
    uniform = sky.sky_radiance(d[:, 2], d @ SUN, SUN[2], spectrum="flat", model="cie_general",
                               options=sky.SkyOptions(5))  # fmt: skip
    np.testing.assert_allclose(uniform, 1.0, rtol=1e-12)
    # clear type 12 at sun zenith 35 deg, 2 deg above the horizon opposite the sun: 1.376 (issue 8)
    sun35, view = _direction(35.0, 0.0), _direction(88.0, 180.0)
    clear = sky.sky_radiance(view[2], view @ sun35, sun35[2], spectrum="flat", model="cie_general",
                             options=sky.SkyOptions(12))  # fmt: skip
    assert float(clear) == pytest.approx(1.376, abs=5e-4)


def _former_cie_clear(cos_view, cos_gamma, cos_sun, wavelength_nm):
    """The cie_clear model as it was before issue 21 (its code, copied)."""
    luminance = sky.cie_relative_luminance(cos_view, cos_gamma, cos_sun, sky.CIE_CLEAR, sky.NUMPY)
    args = (sky.TAU_550, "rayleigh", sky.NUMPY)
    coloured = sky.rayleigh_spectral_radiance(cos_view, cos_gamma, cos_sun, wavelength_nm, *args)
    reference = sky.rayleigh_spectral_radiance(cos_view, cos_gamma, cos_sun, sky.REFERENCE_NM, *args)
    return luminance * coloured / np.maximum(reference, 1e-30)


def test_type_12_with_single_scattering_colour_is_cie_clear_byte_for_byte(mi):
    import drjit as dr

    assert sky.CIE_SKY_TYPES[12] == sky.CIE_CLEAR
    d = np.random.default_rng(0).normal(size=(256, 3))
    d[:, 2] = np.abs(d[:, 2]) + 0.02
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    same = sky.SkyOptions(12, colour="single_scattering")
    for wavelength in (400.0, 550.0, 700.0):
        clear = sky.sky_radiance(d[:, 2], d @ SUN, SUN[2], wavelength, model="cie_clear")
        general = sky.sky_radiance(d[:, 2], d @ SUN, SUN[2], wavelength, model="cie_general", options=same)
        assert np.array_equal(clear, general)
        former = _former_cie_clear(d[:, 2], d @ SUN, SUN[2], wavelength)
        zenith = _former_cie_clear(1.0, SUN[2], SUN[2], sky.REFERENCE_NM)
        assert np.array_equal(clear, former * (1.0 / float(zenith)))
    spectra = []
    for model, extra in (("cie_clear", {}), ("cie_general", {"cie_type": 12, "colour": "single_scattering"})):
        emitter = mi.load_dict(
            {"type": "polarized_sky", "sun_direction": mi.ScalarVector3f(*SUN), "model": model, **extra}
        )
        si = dr.zeros(mi.SurfaceInteraction3f, len(d))
        si.wi = mi.Vector3f(*(-d.T))
        si.wavelengths = mi.UnpolarizedSpectrum(420.0, 510.0, 600.0, 690.0)
        value = emitter.eval(si)
        spectra.append(np.array([[np.array(value[i, 0][k]) for k in range(4)] for i in range(3)]))
    assert np.array_equal(spectra[0], spectra[1])


@pytest.mark.parametrize(("number", "expected"), [(1, 0.16), (5, 0.16), (7, 0.48), (12, 0.8), (15, 0.8)])
def test_degree_of_polarization_falls_under_cloud(mi, number, expected):
    """Eq cloudy_eta_max: 90 deg from the sun the DoP is eta: 0.8 clear, 0.16 overcast (Hegedus 2007)."""
    import drjit as dr

    def dop(**props):
        sun = mi.ScalarVector3f(-(0.5**0.5), 0.0, 0.5**0.5)
        emitter = mi.load_dict({"type": "polarized_sky", "sun_direction": sun, "eta_max": 0.8, **props})
        si = dr.zeros(mi.SurfaceInteraction3f, 1)
        si.wi = mi.Vector3f(-(0.5**0.5), 0.0, -(0.5**0.5))  # 45 deg up, 90 deg from the sun
        si.wavelengths = mi.UnpolarizedSpectrum(550.0)
        s = emitter.eval(si)
        s0, s1, s2 = (float(np.array(s[i, 0][0])[0]) for i in range(3))
        return np.hypot(s1, s2) / s0

    assert dop(model="cie_general", cie_type=number) == pytest.approx(expected, abs=1e-5)
    assert dop(model="cie_general", cie_type=number, cloud_polarization="none") == pytest.approx(
        0.8, abs=1e-5
    )
    assert dop(model="cie_clear") == pytest.approx(0.8, abs=1e-5)  # the clear model is left as it was
    # the angle pattern stays (Pomozi 2001, Hegedus 2007): only the degree changes
    assert sky_polarization.cloudy_eta_max(0.8, sky.CIE_CLOUD_FRACTION[number]) == pytest.approx(expected)


# -- colour ---------------------------------------------------------------------------------------
def _chromaticity(spectrum_of, step=5.0):
    """CIE 1931 xy and CCT [K] of a spectrum (colour-science's 2 deg observer and Ohno 2013)."""
    import colour

    wl = np.arange(360.0, 831.0, step)
    cmfs = (
        colour.MSDS_CMFS["CIE 1931 2 Degree Standard Observer"]
        .copy()
        .align(colour.SpectralShape(360, 830, step))
    )
    xyz = np.asarray(spectrum_of(wl))[:, None] * cmfs.values
    total = xyz.sum(0)
    xy = total[:2] / total.sum()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        uv = colour.UCS_to_uv(colour.XYZ_to_UCS(total))
        cct, duv = colour.temperature.uv_to_CCT_Ohno2013(uv)
    return xy, float(cct), float(duv)


def _sky_xy(model, zenith_deg, azimuth_deg, **options):
    view = _direction(zenith_deg, azimuth_deg)
    opts = sky.SkyOptions(**options) if options else sky.DEFAULT_OPTIONS
    return _chromaticity(
        lambda wl: [sky.sky_radiance(view[2], view @ SUN, SUN[2], w, model=model, options=opts) for w in wl]
    )


@pytest.mark.parametrize("turbidity", [2.0, 4.0, 7.0])
def test_spectrum_reproduces_preethams_own_chromaticity(turbidity):
    """The daylight spectrum of each direction has the xy that Preetham's model gives it."""
    for zenith, azimuth in ((0.0, 0.0), (60.0, 45.0), (88.0, 90.0), (88.0, 180.0), (30.0, 0.0)):
        view = _direction(zenith, azimuth)
        model_xy = np.array(
            sky_colour.preetham_chromaticity(view[2], view @ SUN, SUN[2], turbidity, sky.NUMPY), dtype=float
        )
        xy, _, _ = _sky_xy("cie_general", zenith, azimuth, turbidity=turbidity)
        np.testing.assert_allclose(xy, model_xy, atol=0.003)


def test_clear_sky_chromaticity_against_measured_skies():
    """Zenith x 0.25-0.28 (clear skies, e.g. Hernandez-Andres et al. 2001); horizon by the daylight locus.

    The former single-scattering colour misses the horizon: 2 deg up it is ~5800 K and above the
    daylight locus (yellowish), the Preetham sky at the default turbidity is ~6600 K.
    """
    (xz, yz), zenith_cct, _ = _sky_xy("cie_general", 0.0, 0.0)
    assert 0.25 <= xz <= 0.28 and 0.25 <= yz <= 0.29 and zenith_cct > 10000.0
    for azimuth in (90.0, 180.0):
        _, cct, duv = _sky_xy("cie_general", 88.0, azimuth)
        locus = _chromaticity(lambda wl, t=cct: _daylight(wl, t))[2]  # the daylight locus's own Duv there
        assert abs(cct - 6500.0) < 600.0 and abs(duv - locus) < 0.007
        _, old_cct, old_duv = _sky_xy("cie_clear", 88.0, azimuth)
        assert abs(old_cct - 6500.0) > 600.0  # the baseline is off: the measure can fail
    # turbidity whitens and warms the horizon and the zenith (Preetham et al. Fig. 6)
    ccts = [_sky_xy("cie_general", 88.0, 90.0, turbidity=t)[1] for t in (2.0, 4.0, 8.0)]
    assert ccts[0] > ccts[1] > ccts[2]
    # an overcast sky is neutral daylight, about 6500 K, everywhere
    for zenith in (0.0, 88.0):
        (x, y), cct, _ = _sky_xy("cie_general", zenith, 90.0, cie_type=1)
        assert abs(x - sky_colour.D65_XY[0]) < 0.002 and abs(y - sky_colour.D65_XY[1]) < 0.002


def _daylight(wl, cct):
    import colour

    xy = colour.temperature.CCT_to_xy_CIE_D(cct)
    sd = colour.sd_CIE_illuminant_D_series(xy)
    return [sd[w] for w in wl]


def test_daylight_basis_against_colour_science():
    import colour
    from colour.colorimetry import SDS_BASIS_FUNCTIONS_CIE_ILLUMINANT_D_SERIES as basis

    wl = np.arange(300.0, 831.0, 10.0)
    for name, table in zip(("S0", "S1", "S2"), sky_colour.daylight_basis(wl, sky.NUMPY), strict=True):
        np.testing.assert_allclose(table, basis[name][wl], atol=1e-9)
    xy = colour.temperature.CCT_to_xy_CIE_D(6504.0 * 1.4388 / 1.4380)
    ours = sky_colour.daylight_ratio(wl, *xy, 550.0, sky.NUMPY)
    theirs = colour.sd_CIE_illuminant_D_series(xy)[wl] / colour.sd_CIE_illuminant_D_series(xy)[550.0]
    np.testing.assert_allclose(ours, theirs, rtol=0.01)


def test_emitter_colour_matches_numpy(mi):
    """The drjit path (table lookups per wavelength lane) gives the numpy radiance."""
    import drjit as dr

    d = np.random.default_rng(2).normal(size=(128, 3))
    d[:, 2] = np.abs(d[:, 2]) + 0.02
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    for number, turbidity in ((12, 4.0), (8, 6.0), (2, 3.0)):
        emitter = mi.load_dict(
            {
                "type": "polarized_sky",
                "sun_direction": mi.ScalarVector3f(*SUN),
                "model": "cie_general",
                "cie_type": number,
                "turbidity": turbidity,
            }
        )
        si = dr.zeros(mi.SurfaceInteraction3f, len(d))
        si.wi = mi.Vector3f(*(-d.T))
        lanes = (405.0, 487.5, 561.0, 702.0)
        si.wavelengths = mi.UnpolarizedSpectrum(*lanes)
        value = emitter.eval(si)
        options = sky.SkyOptions(number, turbidity)
        for k, wavelength in enumerate(lanes):
            expected = sky.sky_radiance(
                d[:, 2], d @ SUN, SUN[2], wavelength, model="cie_general", options=options
            )
            np.testing.assert_allclose(np.array(value[0, 0][k]), expected, rtol=2e-4)


def test_options_are_validated():
    with pytest.raises(ValueError, match="cie_type"):
        sky.SkyOptions(16)
    with pytest.raises(ValueError, match="turbidity"):
        sky.SkyOptions(12, 1.0)
    with pytest.raises(ValueError, match="colour"):
        sky.SkyOptions(12, 4.0, "hosek")


def test_scene_options_need_cie_general_and_leave_old_records_alone():
    from polarwater_detector.errors import ConfigError
    from polarwater_simulator.scene_config import SceneConfig, parse_scene

    old = SceneConfig(name="a")
    assert not set(sky.SkyOptions.__dataclass_fields__) & set(old.model_dump(mode="json")["sky"])
    cloudy = parse_scene({"name": "a", "sky": {"model": "cie_general", "cie_type": 3, "turbidity": 6.0}})
    record = cloudy.model_dump(mode="json")["sky"]
    assert record["cie_type"] == 3 and record["turbidity"] == 6.0 and record["colour"] == "preetham"
    assert SceneConfig.model_validate(cloudy.model_dump(mode="json")) == cloudy
    assert cloudy.sky.options() == sky.SkyOptions(3, 6.0)
    with pytest.raises(ConfigError, match="cie_type need model: cie_general"):
        parse_scene({"name": "a", "sky": {"cie_type": 3}})
    with pytest.raises(ConfigError, match="sky.cie_type"):
        parse_scene({"name": "a", "sky": {"model": "cie_general", "cie_type": 16}})
    with pytest.raises(ConfigError, match="sky.turbidity"):
        parse_scene({"name": "a", "sky": {"model": "cie_general", "turbidity": 12.0}})
