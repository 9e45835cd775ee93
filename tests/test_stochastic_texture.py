"""Stochastic tiling of the ground textures: no tile repeats over the visible road (issue 21)."""

import numpy as np
import pytest
from polarwater_simulator import materials
from polarwater_simulator import stochastic_texture as st

STEP_M = 0.02
# the road ahead of the ZED as a 1280x720 frame sees it in detail: 4 to 14 m, the lane width
FOOTPRINT_M = ((4.0, 14.0), (-3.5, 3.5))
REPEAT_THRESHOLD = 0.3


def _footprint():
    (x0, x1), (y0, y1) = FOOTPRINT_M
    return np.meshgrid(np.arange(x0, x1, STEP_M), np.arange(y0, y1, STEP_M), indexing="ij")


def autocorrelation(field):
    """Normalized autocorrelation [-] of a 2D field at every lag (unbiased: each lag over its overlap)."""
    f = field - field.mean()
    shape = tuple(2 * n for n in f.shape)
    power = np.abs(np.fft.rfft2(f, s=shape)) ** 2
    overlap = np.fft.irfft2(np.abs(np.fft.rfft2(np.ones_like(f), s=shape)) ** 2, s=shape)
    c = np.fft.irfft2(power, s=shape) / np.maximum(np.round(overlap), 1.0)
    return c / c[0, 0]


def repetition(field, tile_m):
    """Autocorrelation at the tile period along and across the road, and its peak beyond half a tile.

    The peak is over all lags up to half the footprint.
    """
    c = autocorrelation(field)
    k = int(round(tile_m / STEP_M))
    n0, n1 = field.shape
    lag0 = np.fft.fftfreq(2 * n0, 1.0 / (2 * n0))[:, None] * STEP_M
    lag1 = np.fft.fftfreq(2 * n1, 1.0 / (2 * n1))[None, :] * STEP_M
    beyond = (
        (np.hypot(lag0, lag1) > tile_m / 2)
        & (np.abs(lag0) < n0 * STEP_M / 2)
        & (np.abs(lag1) < n1 * STEP_M / 2)
    )
    return float(c[k, 0]), float(c[0, k]), float(c[beyond].max())


@pytest.mark.parametrize("kind", sorted(materials.GROUND_TEXTURES))
def test_no_tile_repeat_over_the_visible_road(kind):
    """The former repeat tiling correlates fully at its tile period; stochastic tiling does not."""
    texture, seed = materials.GROUND_TEXTURES[kind], getattr(materials.FIXED_TEXTURES, kind)
    x, y = _footprint()
    old = st.repeated_pattern(x, y, materials.pattern(kind, seed), texture.tile_m)
    new = st.stochastic_pattern(x, y, st.gaussian_tile((kind, seed)), texture.tile_m, seed)
    old_along, old_across, old_peak = repetition(old, texture.tile_m)
    assert min(old_along, old_across, old_peak) > 0.95  # the baseline repeats: the measure sees it
    along, across, peak = repetition(new, texture.tile_m)
    assert max(abs(along), abs(across)) < 0.05
    assert peak < REPEAT_THRESHOLD
    # and the texture is the same material: its histogram and fine grain stay
    deciles = [0.1, 0.5, 0.9]
    np.testing.assert_allclose(np.quantile(new, deciles), np.quantile(old, deciles), atol=0.03)
    assert autocorrelation(new)[1, 0] == pytest.approx(autocorrelation(old)[1, 0], abs=0.1)


def test_tiling_is_deterministic_from_the_seed():
    x, y = np.random.default_rng(0).uniform(-30, 200, (2, 500))
    tile = st.gaussian_tile(("gravel", 12))
    a = st.stochastic_pattern(x, y, tile, 1.0, seed=5)
    assert np.array_equal(a, st.stochastic_pattern(x, y, tile, 1.0, seed=5))
    assert not np.allclose(a, st.stochastic_pattern(x, y, tile, 1.0, seed=6))


def test_blend_is_continuous_across_triangle_edges():
    """Tiling and blending leaves no seams: neighbouring points 1 mm apart differ as the tile's grain does."""
    x = np.arange(0.0, 20.0, 0.001)
    tile = st.gaussian_tile(("gravel", 12))
    p = st.stochastic_pattern(x, np.full_like(x, 0.37), tile, 1.0, seed=3)
    q = st.repeated_pattern(x, np.full_like(x, 0.37), materials.pattern("gravel", 12), 1.0)
    assert np.abs(np.diff(p)).max() < 3 * np.abs(np.diff(q)).max()


@pytest.mark.parametrize("kind", sorted(materials.GROUND_TEXTURES))
def test_mitsuba_plugin_matches_numpy(mi, kind):
    import drjit as dr

    seeds = materials.FIXED_TEXTURES
    texture = materials.GROUND_TEXTURES[kind]
    plugin = mi.load_dict(materials.ground_texture(kind, seeds))
    base = mi.load_dict({"type": "srgb", "color": list(texture.base)})
    x, y = np.random.default_rng(1).uniform((-20, -10), (250, 10), (3000, 2)).T
    si = dr.zeros(mi.SurfaceInteraction3f, x.size)
    si.uv = mi.Point2f(x, y)
    si.wavelengths = mi.UnpolarizedSpectrum(550.0)
    got = np.array(plugin.eval_1(si)) / np.array(base.eval_1(si))
    seed = getattr(seeds, kind)
    p = st.stochastic_pattern(x, y, st.gaussian_tile((kind, seed)), texture.tile_m, seed)
    error = np.abs(got - (1.0 + texture.spread * (2.0 * p - 1.0)))
    # float32 uv (world metres, rotated) against float64: a few texels at sharp stone seams differ most
    assert np.quantile(error, 0.99) < 0.01 and error.max() < 0.05
    spectral = np.array(plugin.eval(si)[0])
    assert np.all(spectral > 0.0) and np.std(spectral) > 0.1 * np.mean(spectral)


def test_repeat_tiling_keeps_the_former_bitmaps():
    seeds = materials.TextureSeeds(tiling="repeat")
    assert materials.ground_texture("gravel", seeds)["type"] == "bitmap"
    assert materials.asphalt(seeds=seeds)["diffuse_reflectance"]["type"] == "bitmap"
    assert materials.ground_texture("grass", materials.FIXED_TEXTURES)["type"] == "stochastic_tiles"
    with pytest.raises(ValueError, match="tiling"):
        materials.ground_texture("gravel", materials.TextureSeeds(tiling="mirror"))
