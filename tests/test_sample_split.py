"""Samples where they matter (render.sky_spp): the per-pixel sample renderer and its direct-sky mask."""

import numpy as np
import pytest
from polarwater_detector.errors import ConfigError
from polarwater_simulator.scene_config import parse_scene


@pytest.fixture(scope="module")
def renderer(tiny_scene, mi):
    from polarwater_simulator.pipeline import SequenceRenderer

    config = parse_scene(tiny_scene(camera={"width": 48, "height": 27, "focal_px": 27.0}))
    renderer = SequenceRenderer.create(config, mi)
    renderer.pose.move(renderer.world.cameras(0)[0])
    return renderer


def test_equal_counts_give_mitsubas_render(renderer):
    """Every pixel at spp: the wavefront of mi.render, the same sampler draws, so the same image."""
    from polarwater_simulator.render import render_stokes
    from polarwater_simulator.sample_split import render_stokes_counts

    reference = render_stokes(renderer.scene, 4, seed=11)
    counts = np.full(reference.shape[:2], 4)
    image = render_stokes_counts(renderer.scene, counts, 11, renderer.config.render.max_depth)
    scale = np.abs(reference).max()
    assert scale > 0
    np.testing.assert_allclose(image, reference, rtol=0, atol=1e-5 * scale)  # float sums' order only


def test_direct_sky_mask_keeps_every_hit_and_its_margin(renderer):
    """No pixel whose centre ray hits the scene, nor any within the margin, is direct sky."""
    from polarwater_simulator.groundtruth import first_hits
    from polarwater_simulator.sample_split import direct_sky_mask

    _, depth = first_hits(renderer.scene, renderer.world.cameras(0)[0])
    hit = np.isfinite(depth)
    sky = direct_sky_mask(renderer.scene, margin=2)
    assert 0.1 < sky.mean() < 0.7  # the tiny scene's sky above its horizon
    assert not (sky & hit).any()
    rows, cols = np.nonzero(hit)
    for dy in range(-2, 3):
        for dx in range(-2, 3):
            r, c = rows + dy, cols + dx
            inside = (r >= 0) & (r < hit.shape[0]) & (c >= 0) & (c < hit.shape[1])
            assert not sky[r[inside], c[inside]].any()
    assert direct_sky_mask(renderer.scene, margin=0).sum() > sky.sum()  # the margin takes pixels out


def test_the_sky_at_one_sample_is_unbiased(renderer):
    """Direct-sky pixels at 1 spp average to the 32-spp sky; the other pixels keep the full budget."""
    from polarwater_simulator.render import render_stokes
    from polarwater_simulator.sample_split import direct_sky_mask, render_stokes_split

    sky = direct_sky_mask(renderer.scene)
    reference = render_stokes(renderer.scene, 32, seed=5)
    depth = renderer.config.render.max_depth
    splits = [render_stokes_split(renderer.scene, 16, 1, seed, depth) for seed in range(2)]
    s0_sky, s0_ref = np.mean(splits, axis=0)[sky][:, 0].mean(), reference[sky][:, 0].mean()
    assert abs(s0_sky / s0_ref - 1) < 0.02
    # the other pixels keep the 16-spp noise: their spread about the reference is mi.render's at 16
    ground = render_stokes(renderer.scene, 16, seed=0)
    spread = np.std(splits[0][~sky] - reference[~sky])
    assert spread < 1.5 * np.std(ground[~sky] - reference[~sky])


def test_counts_and_config_are_checked(renderer):
    from polarwater_simulator.sample_split import render_stokes_counts, sample_counts

    assert sample_counts(np.array([[True, False]]), 8, 2).tolist() == [[2, 8]]
    with pytest.raises(ValueError, match="sky_spp"):
        sample_counts(np.array([[True]]), 4, 5)
    with pytest.raises(ValueError, match="counts"):
        render_stokes_counts(renderer.scene, np.zeros((27, 48)), 0, 3)
    with pytest.raises(ConfigError, match="sky_spp"):
        parse_scene({"name": "x", "render": {"spp": 4, "sky_spp": 8}})


def test_a_frame_renders_with_sky_spp_and_says_so(tiny_scene, mi, tmp_path):
    import json

    from polarwater_simulator.pipeline import SequenceRenderer

    config = parse_scene(tiny_scene(render={"spp": 2, "sky_spp": 1}, drive={"frames": 1}))
    renderer = SequenceRenderer.create(config, mi)
    renderer.render_frame(0, tmp_path, mi.variant())
    meta = json.loads((tmp_path / config.sequence.paths(0)["meta"]).read_text())
    assert meta["spp"] == 2 and meta["sky_spp"] == 1
