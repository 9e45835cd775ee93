"""The dataset generator: layout, determinism, resume after kill -9, exact ground truth."""

import json
import os
import signal
import subprocess
import sys

import cv2
import numpy as np
import pytest
import yaml
from polarwater_detector import layout
from polarwater_detector.dataset import half_scale, load_gt_float, load_gt_stokes
from polarwater_simulator import generate, manifest
from polarwater_simulator.scene_config import parse_scene

W, H = 96, 54
SCENE = {
    "name": "tiny",
    "seed": 5,
    # sun behind the car: no glare off the road. The single-scattering sky keeps dry asphalt visibly
    # polarized (DoLP 0.08); under the CIE clear sky the horizontally polarized sky reflection and the
    # vertically polarized diffuse light leaving the pplastic base nearly cancel (DoLP 0.001-0.003).
    "sky": {"heading_deg": 180.0, "model": "rayleigh"},
    "camera": {"width": W, "height": H, "focal_px": 54.0},
    "ground": {"length_m": 80.0},
    "puddles": {
        "count": 3,
        "distance_m": {"min": 5, "max": 25},
        "spots": [{"distance_m": 5.0, "lateral_m": 0.0, "diameter_m": 2.5}],
    },
    "drive": {"frames": 3, "speed_mps": 2.0, "fps": 1.0, "test_fraction": 0.34},
    "render": {"spp": 4, "max_depth": 4, "layout": "compact"},
}
PATHS = parse_scene(SCENE).sequence.paths  # frame -> {layer: relative path}


@pytest.fixture(scope="module")
def tiny(mi, tmp_path_factory):
    out = tmp_path_factory.mktemp("tiny")
    summary = generate.generate(parse_scene(SCENE), out, mi.variant(), progress=False)
    return out, summary


def test_layout_matches_the_real_data(tiny):
    out, summary = tiny
    assert summary.rendered == [0, 1, 2]
    for frame in range(3):
        paths = PATHS(frame)
        image = cv2.imread(str(out / paths["image"]))
        assert image.shape == (H, 2 * W, 3)
        mask = cv2.imread(str(out / paths["mask"]), cv2.IMREAD_UNCHANGED)
        assert mask.shape == (H, W) and mask.dtype == np.uint8 and set(np.unique(mask)) <= {0, 255}
        with np.load(out / paths["stokes_left"]) as stored:  # the default: quantized, compressed .npz
            assert sorted(stored.files) == sorted(layout.STOKES_ARRAYS)
        stokes = load_gt_stokes(out / paths["stokes_left"], (H, W))
        assert stokes.shape == (H, W, 3, 3) and stokes.dtype == np.float32
        assert load_gt_float(out / paths["angles"]).shape == (2, H, W)
        meta = json.loads((out / paths["meta"]).read_text())
        assert {
            "intrinsics",
            "extrinsics",
            "sun",
            "sky",
            "puddles",
            "seed",
            "spp",
            "variant",
            "software",
        } <= set(meta)
    calib = json.loads((out / "calibration.json").read_text())
    assert {"fx", "fy", "cx", "cy", "baseline_m", "width", "height", "camera_height_m", "pitch_deg"} <= set(
        calib
    )
    assert (out / "tiny_train.txt").is_file() and (out / "tiny_test.txt").is_file()
    assert (out / "manifest.json").is_file() and (out / "timings.json").is_file()


def test_first_frame_sees_water_and_the_polarizers_differ_on_it(tiny):
    out, _ = tiny
    paths = PATHS(0)
    mask = cv2.imread(str(out / paths["mask"]), 0) > 0
    assert mask.mean() > 0.02
    s = load_gt_stokes(out / paths["stokes_left"]).mean(-1)
    ground = ~mask & (np.arange(H)[:, None] > H * 0.6)

    def dolp(region):  # of the region's mean Stokes vector: per-pixel 4-spp noise averages out
        mean = s[region].mean(axis=0)
        return np.hypot(mean[1], mean[2]) / mean[0]

    assert dolp(mask) > 2 * dolp(ground)  # water polarizes more than asphalt
    assert dolp(ground) > 0.01  # ...but dry asphalt polarizes a little (pplastic)
    image = cv2.imread(str(out / paths["image"])).astype(float)
    left, right = image[:, :W], image[:, W:]
    assert left[mask].mean() > right[mask].mean()  # horizontally polarized sky reflection


def test_disparity_agrees_with_depth(tiny):
    out, _ = tiny
    paths = PATHS(1)
    depth = load_gt_float(out / paths["depth"], (H, W))
    kitti = cv2.imread(str(out / paths["disparity"]), cv2.IMREAD_UNCHANGED)
    assert kitti.dtype == np.uint16
    calib = json.loads((out / "calibration.json").read_text())
    valid = np.isfinite(depth)
    expected = calib["fx"] * calib["baseline_m"] / depth[valid]
    np.testing.assert_allclose(kitti[valid] / 256.0, expected, atol=0.5 / 256 + 1e-6)
    assert np.all(kitti[~valid] == 0)


def test_split_lists_load_with_the_detector(tiny):
    from polarwater_detector.dataset import load_split

    out, _ = tiny
    test = load_split(out, "tiny", "test")
    train = load_split(out, "tiny", "train")
    assert len(test) + len(train) == 3
    assert all(r.image.is_file() and r.mask.is_file() for r in test + train)
    assert all(r.earlier == () for r in test + train)  # compact lists: image and mask only


def test_mask_equals_the_water_geometry_rendered_on_its_own(mi, tiny):
    """Render only the water surfaces, as emitters, through Mitsuba; compare with the mask."""
    from polarwater_simulator import builder
    from polarwater_simulator.pipeline import illumination
    from polarwater_simulator.world import build_world

    out, _ = tiny
    config = parse_scene(SCENE)
    world = build_world(config)
    left = world.cameras(0)[0]
    entries = builder.scene_dict(mi, world, left, illumination(world))
    only_water = {"type": "scene", "integrator": {"type": "direct"}, "sensor": left.to_mitsuba(spp=64)}
    for key, value in entries.items():
        if key.startswith("water_"):
            params = mi.traverse(value)
            positions = np.array(params["vertex_positions"]).reshape(-1, 3)
            only_water[key] = _emissive(mi, key, positions, np.array(params["faces"]).reshape(-1, 3))
    coverage = np.array(mi.render(mi.load_dict(only_water), spp=64))[..., :3].mean(-1)
    coverage /= coverage.max()
    mask = cv2.imread(str(out / PATHS(0)["mask"]), 0) > 0
    interior = (coverage > 0.99) | (coverage < 0.01)  # pixels not cut by an outline
    assert np.array_equal(mask[interior], coverage[interior] > 0.5)
    assert interior.mean() > 0.9


def _emissive(mi, name, positions, faces):
    props = mi.Properties()
    props["emitter"] = mi.load_dict({"type": "area", "radiance": {"type": "spectrum", "value": 1.0}})
    props["bsdf"] = mi.load_dict({"type": "diffuse", "reflectance": {"type": "spectrum", "value": 0.0}})
    mesh = mi.Mesh(name, len(positions), len(faces), props=props)
    params = mi.traverse(mesh)
    params["vertex_positions"] = mi.Float(positions.ravel())
    params["faces"] = mi.UInt32(faces.ravel().astype(np.uint32))
    params.update()
    return mesh


def test_same_scene_seed_and_variant_give_identical_files(mi, tiny, tmp_path):
    out, _ = tiny
    generate.generate(parse_scene(SCENE), tmp_path, mi.variant(), progress=False)
    first = json.loads((out / "manifest.json").read_text())["files"]
    second = json.loads((tmp_path / "manifest.json").read_text())["files"]
    assert first == second
    assert manifest.verify(tmp_path) == {"missing": [], "corrupted": [], "unlisted": []}


def test_verify_names_bad_files(tiny, tmp_path):
    import shutil

    out, _ = tiny
    copy = tmp_path / "copy"
    shutil.copytree(out, copy)
    mask = copy / PATHS(1)["mask"]
    mask.write_bytes(mask.read_bytes()[:-3] + b"xyz")
    (copy / PATHS(2)["depth"]).unlink()
    report = manifest.verify(copy)
    assert report["corrupted"] == [PATHS(1)["mask"]]
    assert report["missing"] == [PATHS(2)["depth"]]


# The child dies by SIGKILL at a fixed point: right after frame 1's metadata (written last) is
# renamed into place, before the manifest records frame 1. Every write goes through os.replace,
# so the hook wraps it; nothing races a poll.
_KILL_AFTER = """
import os, signal, sys
from polarwater_experiments.cli import main
target = os.environ["POLARWATER_TEST_KILL_AFTER"]
_replace = os.replace
def replace(src, dst, *args, **kwargs):
    _replace(src, dst, *args, **kwargs)
    if os.fspath(dst).endswith(target):
        os.kill(os.getpid(), signal.SIGKILL)
os.replace = replace
sys.exit(main(sys.argv[1:]))
"""


def test_resume_after_kill_renders_only_missing_frames(tiny, variant, tmp_path):
    out, _ = tiny
    scene = tmp_path / "tiny.yaml"
    scene.write_text(yaml.safe_dump(SCENE))
    target = tmp_path / "run"
    args = ["render", str(scene), "--out", str(target)]
    env = {**os.environ, "POLARWATER_VARIANT": variant}
    killed = subprocess.run(
        [sys.executable, "-c", _KILL_AFTER, *args],
        env={**env, "POLARWATER_TEST_KILL_AFTER": PATHS(1)["meta"]},
        capture_output=True,
        timeout=300,
    )
    assert killed.returncode == -signal.SIGKILL, killed.stderr.decode()[-2000:]
    # frame 1 is on disk but not yet in the manifest, so only frame 0 counts as done
    assert (target / PATHS(1)["meta"]).is_file()
    assert [f for f in range(3) if manifest.frame_done(target, parse_scene(SCENE).sequence, f)] == [0]
    cmd = [sys.executable, "-m", "polarwater_experiments", *args]
    result = subprocess.run(cmd, env=env, capture_output=True, text=True, timeout=300)
    assert result.returncode == 0, result.stderr
    assert "rendered 2 frame(s), skipped 1 complete" in result.stdout
    assert json.loads((target / "manifest.json").read_text()) == json.loads(
        (out / "manifest.json").read_text()
    )


def test_ray_backend_on_a_local_instance_gives_the_same_files(mi, tiny, tmp_path):
    pytest.importorskip("ray")
    out, _ = tiny
    config = parse_scene({**SCENE, "drive": {**SCENE["drive"], "frames": 3}})
    generate.generate(config, tmp_path, mi.variant(), backend="ray", progress=False)
    import ray

    ray.shutdown()
    assert json.loads((tmp_path / "manifest.json").read_text()) == json.loads(
        (out / "manifest.json").read_text()
    )


def test_bad_backend_and_other_scene_in_the_same_folder(mi, tiny):
    out, _ = tiny
    with pytest.raises(ValueError, match="backend"):
        generate.generate(parse_scene(SCENE), out, mi.variant(), backend="slurm", progress=False)
    other = parse_scene({**SCENE, "seed": 6})
    with pytest.raises(ValueError, match="different scene"):
        generate.generate(other, out, mi.variant(), progress=False)


def _polarization(stokes: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """DoLP [-] and AoLP [rad] of (H, W, 3, C) Stokes images, per channel."""
    s = stokes.astype(np.float64)
    with np.errstate(invalid="ignore", divide="ignore"):  # unlit pixels: NaN, left out by the callers
        return np.hypot(s[:, :, 1], s[:, :, 2]) / s[:, :, 0], 0.5 * np.arctan2(s[:, :, 2], s[:, :, 1])


def test_denoised_frames_store_the_guides_and_stokes_layers_can_be_left_out(tiny, mi, tmp_path):
    out, _ = tiny
    assert not list(out.rglob("guides_*")) and not list(out.rglob("stokes_float_*"))  # on request only
    kept = dict(SCENE, render=dict(SCENE["render"], stokes_precision="float", guides=True))  # same world
    generate.generate(parse_scene(kept), tmp_path / "kept", mi.variant(), progress=False)
    paths = parse_scene(kept).sequence.paths(0)
    assert "stokes_left" not in paths
    exact = np.load(tmp_path / "kept" / paths["stokes_float_left"])
    assert exact.shape == (H, W, 3, 3) and exact.dtype == np.float32
    half = load_gt_stokes(out / PATHS(0)["stokes_left"])
    scale = half_scale(float(np.abs(exact[:, :, 0]).max()))  # the same render: S0 scaled, rounded
    lit = exact[:, :, 0] > 0
    rounded = (exact[:, :, 0] * scale).astype(np.float16).astype(np.float32) / scale
    np.testing.assert_array_equal(half[:, :, 0][lit], rounded[lit])
    (dolp, aolp), (dolp_half, aolp_half) = _polarization(exact), _polarization(half)
    assert np.abs(dolp_half - dolp)[lit].max() <= 1e-3
    assert np.abs((aolp_half - aolp + np.pi / 2) % np.pi - np.pi / 2)[lit & (dolp > 0)].max() <= 1e-3
    guides = np.load(tmp_path / "kept" / paths["guides_left"])
    assert guides.shape == (H, W, 6) and guides.dtype == np.float16  # albedo, normal
    assert np.all((guides[..., :3] >= 0) & (guides[..., :3] <= 1))
    norms = np.linalg.norm(guides[..., 3:].astype(float), axis=-1)  # averaged over the guide spp
    assert abs(np.median(norms[norms > 0]) - 1) < 0.01
    lean = dict(
        SCENE, drive=dict(SCENE["drive"], frames=2), render=dict(SCENE["render"], stokes_layers=False)
    )
    config = parse_scene(lean)
    lean_out = tmp_path / "lean"
    generate.generate(config, lean_out, mi.variant(), progress=False)
    assert not list(lean_out.rglob("stokes_*")) and not list(lean_out.rglob("guides_*"))
    meta = json.loads((lean_out / config.sequence.paths(0)["meta"]).read_text())
    assert not any(k.startswith(("stokes", "guides")) for k in meta["files"])
    assert all(manifest.frame_done(lean_out, config.sequence, f) for f in range(2))  # resumable as is
    again = generate.generate(config, lean_out, mi.variant(), progress=False)
    assert again.rendered == []
