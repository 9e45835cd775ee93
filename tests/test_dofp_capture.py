"""The DoFP rig in the frame pipeline: capture, layers, writer, and one tiny render."""

import json

import cv2
import numpy as np
import pytest
from polarwater_detector.intrinsics import Intrinsics
from polarwater_detector.layout import DOFP_LAYERS, frame_paths
from polarwater_simulator import capture, frame_writer, illumination
from polarwater_simulator.camera import StereoRig
from polarwater_simulator.groundtruth import GroundTruth
from polarwater_simulator.render import StereoStokes
from polarwater_simulator.scene_config import CameraConfig, parse_scene

pa = pytest.importorskip("polanalyser")

LIGHT = illumination.Illumination(1.0, np.pi)  # a white diffuser has radiance 1


def dofp_camera(**sensor):
    return CameraConfig(
        width=16, height=16, focal_px=16.0, response="srgb", polarizer={"rig": "dofp", "dofp": sensor}
    )


def stored_stokes(shape, s0, dolp, aolp_up_deg):
    """Rendered Stokes images (H, W, 4, 3) in polarwater's stored frame (angles towards image-up)."""
    a = np.radians(aolp_up_deg)
    s = np.zeros((*shape, 4, 3))
    s[:, :, 0], s[:, :, 1], s[:, :, 2] = s0, s0 * dolp * np.cos(2 * a), s0 * dolp * np.sin(2 * a)
    return s


def test_films_settings_have_no_dofp_sensor():
    assert capture.CaptureSettings.of(CameraConfig(), False, LIGHT).dofp is None


def test_white_diffuser_maps_to_the_exposure_through_a_dofp_pixel():
    settings = capture.CaptureSettings.of(dofp_camera(noise=False, transmittance=0.8), False, LIGHT)
    assert settings.exposure == pytest.approx(1.0 / 0.4)
    view = capture.capture_dofp(stored_stokes((8, 8), 0.5, 0.0, 0.0), np.zeros((8, 8)), settings, None)
    assert view["truth"][0, 0, 0, 0] == pytest.approx(0.5 / 0.4)
    np.testing.assert_allclose(view["angles"].mean(axis=0) / 4095, 0.5, atol=1 / 4095)


def test_capture_dofp_gives_back_the_stokes_in_the_camera_frame():
    settings = capture.CaptureSettings.of(dofp_camera(noise=False, adc_bits=16), False, LIGHT)
    angles = capture.dofp_angle_maps(settings.dofp, (8, 8), seed=0)[0]
    view = capture.capture_dofp(stored_stokes((8, 8), 0.5, 0.6, 30.0), angles, settings, None)
    assert view["raw"].dtype == np.uint16 and view["raw"].shape == (8, 8)
    assert view["angles"].shape == (4, 8, 8) and view["image"].shape == (8, 8, 3)
    truth = view["truth"]
    assert truth.shape == (8, 8, 3, 3) and truth[0, 0, 2, 0] < 0  # +30 deg towards up: S2 < 0 down
    inner = np.s_[2:-2, 2:-2]
    np.testing.assert_allclose(view["stokes"][inner][..., 0], truth[inner].mean(axis=-1), atol=2e-4)
    dolp, aolp = view["polarization"]
    np.testing.assert_allclose(dolp[inner], 0.6, atol=1e-3)
    np.testing.assert_allclose(np.degrees(aolp[inner]), 150.0, atol=0.1)


def test_capture_stereo_writes_every_dofp_layer(tmp_path):
    settings = capture.CaptureSettings.of(dofp_camera(angle_sigma_deg=1.0, crosstalk=0.02), False, LIGHT)
    maps = capture.dofp_angle_maps(settings.dofp, (8, 8), seed=4)
    assert not np.array_equal(*maps)  # each camera its own defects, the same every frame
    np.testing.assert_array_equal(maps[0], capture.dofp_angle_maps(settings.dofp, (8, 8), seed=4)[0])
    s = stored_stokes((8, 8), 0.5, 0.3, 10.0)
    cameras = StereoRig(Intrinsics.centred(8, 8, 8.0)).cameras()
    frame = capture.capture_stereo(StereoStokes(s, s, 0.0), cameras, settings, np.random.default_rng(0), maps)
    assert frame.image.shape == (8, 16, 3) and set(frame.layers) == set(DOFP_LAYERS)
    with pytest.raises(ValueError, match="angle maps"):
        capture.capture_stereo(StereoStokes(s, s, 0.0), cameras, settings, np.random.default_rng(0))

    gt = GroundTruth(*(np.zeros((8, 8)) for _ in range(4)), angles=np.zeros((2, 8, 8)))
    layers = frame_writer.frame_layers(frame.image, None, gt, frame.layers)
    meta = {"files": {name: "x" for name in layers}}
    frame_writer.write_frame(tmp_path, "s", 0, layers, meta, "png")
    paths = frame_paths("s", 0, "png", DOFP_LAYERS)
    raw = cv2.imread(str(tmp_path / paths["dofp_raw_left"]), cv2.IMREAD_UNCHANGED)
    np.testing.assert_array_equal(raw, frame.layers["dofp_raw_left"])  # 16-bit PNG, exact
    # polanalyser's own functions read the raw mosaic unchanged
    images = pa.demosaicing(raw, pa.COLOR_PolarMono)
    stored = np.load(tmp_path / paths["dofp_angles_left"])
    np.testing.assert_allclose(stored, np.stack(images), atol=1e-3)  # 0, 45, 90, 135 deg
    assert np.load(tmp_path / paths["dofp_stokes_right"]).shape == (8, 8, 3, 1)
    assert np.load(tmp_path / paths["dofp_polarization_left"]).shape == (2, 8, 8, 1)


def test_films_frame_paths_have_no_dofp_layers():
    assert not set(frame_paths("s", 0, "png", ())) & set(DOFP_LAYERS)
    films = parse_scene({"name": "x"}).sequence.optional_layers
    assert not set(films) & set(DOFP_LAYERS)
    rig = parse_scene({"name": "x", "camera": {"polarizer": {"rig": "dofp"}}}).sequence.optional_layers
    assert set(DOFP_LAYERS) <= set(rig)


def test_tiny_dofp_render_writes_the_dofp_layers(tiny_scene, mi, variant, tmp_path):
    from polarwater_simulator.generate import generate

    config = parse_scene(
        tiny_scene(
            camera={"polarizer": {"rig": "dofp"}}, drive={"frames": 1}, render={"stokes_layers": False}
        )
    )
    generate(config, tmp_path, variant, progress=False)
    paths = config.sequence.paths(0)
    assert set(DOFP_LAYERS) <= set(paths) and "stokes_left" not in paths
    for rel in paths.values():
        assert (tmp_path / rel).is_file(), rel
    raw = cv2.imread(str(tmp_path / paths["dofp_raw_left"]), cv2.IMREAD_UNCHANGED)
    assert raw.dtype == np.uint16 and raw.shape == (18, 32) and raw.max() <= 4095
    truth = np.load(tmp_path / paths["dofp_truth_left"])
    assert truth.shape == (18, 32, 3, 3) and truth.dtype == np.float32
    meta = json.loads((tmp_path / paths["meta"]).read_text())
    assert meta["dofp"]["pattern"] == [[90.0, 45.0], [135.0, 0.0]] and meta["dofp"]["pixel_pitch_um"] == 3.45
    assert set(meta["files"]) == set(paths) - {"meta"}


def test_off_axis_pixels_see_the_field_at_a_film_like_angle_and_the_truth_follows():
    """Off axis the micro-polarizers leave the per-ray frame's angles; the truth is the sensor's view."""
    camera = CameraConfig(
        width=32,
        height=32,
        focal_px=16.0,
        response="srgb",
        polarizer={"rig": "dofp", "dofp": {"noise": False, "adc_bits": 16}},
    )
    settings = capture.CaptureSettings.of(camera, False, LIGHT)
    cameras = StereoRig(Intrinsics.centred(32, 32, 16.0)).cameras()  # 90 deg field of view
    rays = capture.dofp_ray_angles(cameras[0])
    offset = (rays - np.reshape([0.0, 45.0, 90.0, 135.0], (4, 1, 1)) + 90.0) % 180.0 - 90.0  # [deg]
    assert np.abs(offset[:, 16, 16]).max() < 0.2  # near the axis
    assert np.abs(offset[0]).max() < 1e-9 and abs(offset[2, 0, 0]) > 10.0  # as the films: H exact, V off
    s = stored_stokes((32, 32), 0.5, 0.6, 45.0)
    maps = capture.dofp_angle_maps(settings.dofp, (32, 32), seed=0)
    frame = capture.capture_stereo(StereoStokes(s, s, 0.0), cameras, settings, np.random.default_rng(0), maps)
    truth, from_raw = frame.layers["dofp_truth_left"], frame.layers["dofp_stokes_left"]
    inner = np.s_[2:-2, 2:-2]
    np.testing.assert_allclose(from_raw[inner][..., 0], truth[inner].mean(axis=-1), atol=3e-3)
    _, aolp = capture.dofp.polarization_products(truth)
    assert np.degrees(aolp[16, 16, 0]) == pytest.approx(135.0, abs=0.1)  # +45 towards up, on axis
    assert abs(np.degrees(aolp[0, 0, 0]) - 135.0) > 5.0
