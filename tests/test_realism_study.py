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
    # denoised: the dataset stores OIDN's albedo and normal guides, so recording it again is exact
    "render": {"spp": 2, "max_depth": 3, "layout": "compact", "denoise": True},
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
    with pytest.raises(ValueError, match="film"):
        realism.recapture(data, tmp_path / "x", "tilted", "tiny")
