"""The realism study's film swap: the same Stokes images recorded through either film frame."""

import cv2
import numpy as np
import pytest
from polarwater_experiments import realism
from polarwater_simulator import generate
from polarwater_simulator.scene_config import parse_scene

SCENE = {
    "name": "tiny",
    "seed": 2,
    "camera": {"width": 96, "height": 54, "focal_px": 54.0},
    "ground": {"length_m": 60.0},
    "puddles": {"count": 2, "distance_m": {"min": 5, "max": 20}},
    "drive": {"frames": 2, "speed_mps": 2.0, "fps": 1.0, "test_fraction": 0.0},
    # denoised, with what recapture reads (float32 Stokes, OIDN's guides), so recording it again is exact
    "render": {
        "spp": 2,
        "max_depth": 3,
        "layout": "compact",
        "denoise": True,
        **realism.RECAPTURE_RENDER["render"],
    },
}


@pytest.mark.slow
def test_recapture_reproduces_the_generator_and_the_old_film_changes_only_the_right_view(mi, tmp_path):
    data = tmp_path / "data"
    config = parse_scene(SCENE)
    generate.generate(config, data, mi.variant(), progress=False)
    same = realism.recapture(data, tmp_path / "lens_plane", "lens_plane", "tiny")
    old = realism.recapture(data, tmp_path / "per_ray", "per_ray", "tiny")
    for frame in config.sequence.rendered_frames:
        name = config.sequence.paths(frame)["image"]
        original, again, per_ray = (cv2.imread(str(d / name)).astype(int) for d in (data, same, old))
        np.testing.assert_array_equal(again, original)  # one sensor model: byte-identical
        w = original.shape[1] // 2
        np.testing.assert_array_equal(per_ray[:, :w], original[:, :w])  # horizontal film: same frame
        diff = np.abs(per_ray[:, w:] - original[:, w:]).max(axis=-1)
        assert diff.max() > 0  # the vertical film's frame differs off axis...
        assert diff[22:32, 40:56].max() <= 1  # ...and not near the optical axis
    assert not list(same.rglob("stokes_*")) and not list(same.rglob("guides_*"))  # the copy is lean
    # a rerun verifies the copy's images and keeps them; a damaged one makes it record them again
    image = same / config.sequence.paths(config.sequence.rendered_frames[0])["image"]
    stamp = image.stat().st_mtime_ns
    assert realism.recapture(data, same, "lens_plane", "tiny") == same and image.stat().st_mtime_ns == stamp
    image.write_bytes(b"damaged")
    realism.recapture(data, same, "lens_plane", "tiny")
    np.testing.assert_array_equal(cv2.imread(str(image)), cv2.imread(str(data / image.relative_to(same))))
    assert not realism._recaptured(same, {"film": "per_ray", "source_manifest": "x"})  # another film
    with pytest.raises(ValueError, match="film"):
        realism.recapture(data, tmp_path / "x", "tilted", "tiny")


@pytest.mark.slow
def test_quick_realism_study_scores_every_world_over_training_seeds(mi, tmp_path):
    """Each cell is a mean over the size's training seeds, and the seeds do train different models."""
    result = realism.run_realism(tmp_path, mi.variant(), size="quick", progress=False)
    seeds = realism.SIZES["quick"].seeds
    assert result["seeds"] == seeds > 1
    assert set(result["table1"]) == {
        "rayleigh/lens_plane",
        "rayleigh/per_ray",
        "cie_clear/lens_plane",
        "cie_clear/per_ray",
        "cie_clear_berry/lens_plane",
        "cie_clear_other_world/lens_plane",
    }
    errors = [row[fs]["se"]["precision"] for row in result["table1"].values() for fs in row]
    assert all(e is None or e >= 0 for e in errors) and any(e for e in errors)  # the seeds differ
    curve = result["range"]["cie_clear/lens_plane"]["per_distance"]
    assert all(isinstance(b["gt_pixels"], int) for b in curve)  # counts stay counts
    assert all(" +- " in f or "n/a" in f for f in result["findings"])
