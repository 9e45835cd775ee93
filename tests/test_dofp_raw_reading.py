"""The detector reads a DoFP rig's raw mosaic itself: demosaic, Stokes, DoLP/AoLP, as polanalyser does.

The raw (``gt/<seq>/dofp_raw_left_*.png``, 16-bit PNG) is what a real camera gives; the simulator's
Stokes-from-the-raw layer (``dofp_stokes_left``) is an output to check against, not an input.
"""

import json

import cv2
import numpy as np
import pytest
from polarwater_detector import fileio, layout
from polarwater_detector.calibration import read_zed_conf
from polarwater_detector.dataset import dofp_raw_path, dofp_readout, load_dofp_polarization
from polarwater_detector.dofp import DofpReadout, rectify_stokes, stokes_from_raw
from polarwater_detector.errors import DataError, MissingFileError
from polarwater_detector.features import Polarization, aolp_match

pa = pytest.importorskip("polanalyser")
dofp = pytest.importorskip("polarwater_simulator.dofp")
capture = pytest.importorskip("polarwater_simulator.capture")

SHAPE = (48, 64)


def _scene_stokes(rng):
    """Camera-frame Stokes (H, W, 3, 3): a strongly polarized 'water' patch on a weakly polarized road."""
    s0 = rng.uniform(0.2, 0.6, SHAPE)
    dolp = np.full(SHAPE, 0.04)
    aolp = rng.uniform(0, np.pi, SHAPE)
    dolp[30:44, 10:40], aolp[30:44, 10:40] = 0.6, np.radians(5.0)
    stokes = np.stack([s0, s0 * dolp * np.cos(2 * aolp), s0 * dolp * np.sin(2 * aolp)], axis=-1)
    return np.repeat(stokes[..., None], 3, axis=-1)


def _write_frame(root, sensor, seed=0):
    """One DoFP frame in the layout: the simulator's raw, its Stokes layer, the camera's record."""
    rng = np.random.default_rng(seed)
    stokes = _scene_stokes(rng)
    raw = dofp.raw_mosaic(stokes, sensor, dofp.pixel_angles(SHAPE, sensor.pattern), rng)
    layer = dofp.stokes_from_raw(raw, sensor).astype(np.float32)  # what dofp_stokes_left holds
    image = root / layout.image_path("synth", 0, "png")
    image.parent.mkdir(parents=True)
    grey = np.zeros((SHAPE[0], 2 * SHAPE[1], 3), np.uint8)
    fileio.write_image(image, grey)
    (root / "gt" / "synth").mkdir(parents=True)
    fileio.write_image(root / layout.gt_path("synth", "dofp_raw_left", 0), raw)
    fileio.write_npy(root / layout.gt_path("synth", "dofp_stokes_left", 0), layer)
    record = {"camera": {"polarizer": {"rig": "dofp", "dofp": sensor.metadata()}}}
    fileio.write_json(root / layout.scene_path("synth"), record)
    return image, raw, layer


def test_the_detectors_stokes_from_the_raw_are_polanalysers(tmp_path):
    sensor = dofp.DofpSensor(transmittance=0.9)  # ER 300, 12-bit, noisy
    image, raw, _ = _write_frame(tmp_path, sensor)
    readout = dofp_readout(tmp_path, "synth")
    assert readout == sensor.readout and readout.pattern == dofp.IMX250_PATTERN
    on_disk = cv2.imread(str(dofp_raw_path(image)), cv2.IMREAD_UNCHANGED)
    np.testing.assert_array_equal(on_disk, raw)
    # polanalyser by hand on the same raw: its demosaic (IMX250 order), calcStokes, t and e
    img_000, img_045, img_090, img_135 = pa.demosaicing(on_disk, pa.COLOR_PolarMono)
    theirs = pa.calcStokes([img_000, img_045, img_090, img_135], np.deg2rad([0, 45, 90, 135])) / 4095
    theirs = theirs / 0.9
    theirs[..., 1:] /= (300 - 1) / (300 + 1)
    ours = stokes_from_raw(on_disk, readout)[..., 0]  # (H, W, 3)
    np.testing.assert_allclose(ours, theirs, rtol=0, atol=1e-12)
    dolp = np.where(theirs[..., 0] > 0, np.hypot(theirs[..., 1], theirs[..., 2]) / theirs[..., 0], 0.0)
    measured = load_dofp_polarization(image, SHAPE)
    np.testing.assert_allclose(measured.dolp, dolp, atol=1e-6)
    np.testing.assert_allclose(measured.aolp, pa.cvtStokesToAoLP(theirs), atol=1e-6)


def _srgb_by_hand(linear):
    """IEC 61966-2-1's transfer function, written out here (not the package's), then 8-bit rounding."""
    x = np.clip(linear, 0.0, 1.0)
    return np.round(255 * np.where(x <= 0.0031308, 12.92 * x, 1.055 * x ** (1 / 2.4) - 0.055)).astype(
        np.uint8
    )


@pytest.mark.parametrize("colour", [False, True])
def test_the_s0_pair_is_each_raws_mean_angle_image_as_the_simulator_records_it(tmp_path, colour):
    """Both views from their raws: polanalyser's four images' mean in full wells, sRGB, BGR as cv2 reads."""
    from polarwater_detector.dataset import load_dofp_frame

    sensor = dofp.DofpSensor(colour=colour)
    image, left_raw, _ = _write_frame(tmp_path, sensor)
    rng = np.random.default_rng(7)
    right_raw = dofp.raw_mosaic(_scene_stokes(rng), sensor, dofp.pixel_angles(SHAPE, sensor.pattern), rng)
    fileio.write_image(tmp_path / layout.gt_path("synth", "dofp_raw_right", 0), right_raw)
    frame = load_dofp_frame(image, SHAPE)
    code = pa.COLOR_PolarRGB if colour else pa.COLOR_PolarMono
    for view, raw in zip(frame.views, (left_raw, right_raw), strict=True):
        mean = np.mean(pa.demosaicing(raw, code), axis=0) / 4095  # BGR for colour, as cv2's images
        expected = _srgb_by_hand(mean if colour else np.repeat(mean[..., None], 3, axis=-1))
        assert view.dtype == np.uint8 and view.shape == (*SHAPE, 3)
        np.testing.assert_array_equal(view, expected)
    # the simulator's recorded frame of a DoFP view is that image (RGB there; written as BGR)
    stokes = _scene_stokes(np.random.default_rng(1))
    settings = capture.CaptureSettings(1.0, 1.0, "srgb", 1.0, False, None, sensor)
    view = capture.capture_dofp(stokes, dofp.pixel_angles(SHAPE, sensor.pattern), settings, rng)
    mean = np.mean(pa.demosaicing(view["raw"], code), axis=0) / 4095
    recorded = _srgb_by_hand(mean[..., ::-1] if colour else np.repeat(mean[..., None], 3, axis=-1))
    np.testing.assert_array_equal(view["image"], recorded)
    np.testing.assert_allclose(frame.polarization.dolp, load_dofp_polarization(image, SHAPE).dolp, atol=0)


def test_features_from_the_raw_match_those_from_the_old_stokes_layer(tmp_path):
    """The raw-first path gives the stored layer's features within float32 storage (stated tolerances)."""
    image, _, layer = _write_frame(tmp_path, dofp.DofpSensor())
    new, old = load_dofp_polarization(image, SHAPE), Polarization.from_stokes(layer)
    assert np.abs(new.dolp - old.dolp).max() < 1e-5  # DoLP [-]
    expected = np.full(SHAPE, np.radians(5.0))
    polarized = old.dolp > 1e-3  # where AoLP is defined beyond float32 rounding of S1, S2
    assert polarized.mean() > 0.95
    moved = np.abs(aolp_match(new.aolp, expected) - aolp_match(old.aolp, expected))
    assert moved[polarized].max() < 1e-4  # aolp_rel [-]
    water = np.s_[31:43, 11:39]
    assert np.abs(new.dolp[water].mean() - 0.6) < 0.02  # and the path reads water's polarization
    assert np.abs(aolp_match(new.aolp, expected)[water].mean()) > 0.95


def test_the_pattern_order_comes_from_the_record(tmp_path):
    """A raw of another 2x2 order is read right with its recorded order, wrong with polanalyser's."""
    pattern = ((0.0, 45.0), (135.0, 90.0))
    sensor = dofp.DofpSensor(pattern=pattern, noise=False, adc_bits=16, extinction_ratio=1e6)
    truth = np.broadcast_to(
        np.array([0.5, 0.5 * 0.5 * np.cos(np.radians(240)), 0.5 * 0.5 * np.sin(np.radians(240))])[:, None],
        (*SHAPE, 3, 1),
    )
    raw = dofp.raw_mosaic(truth, sensor, dofp.pattern_angles(SHAPE, pattern))
    inner = np.s_[4:-4, 4:-4]
    right = Polarization.from_stokes(stokes_from_raw(raw, DofpReadout(pattern, adc_bits=16)))
    np.testing.assert_allclose(np.degrees(right.aolp[inner]), 120.0, atol=0.1)
    np.testing.assert_allclose(right.dolp[inner], 0.5, atol=1e-3)
    wrong = Polarization.from_stokes(stokes_from_raw(raw, DofpReadout(adc_bits=16)))
    assert abs(np.degrees(wrong.aolp[24, 32]) - 120.0) > 10.0


def test_a_colour_raw_is_read_with_its_bayer_pattern(tmp_path):
    sensor = dofp.DofpSensor(colour=True, noise=False, adc_bits=16)
    image, _, layer = _write_frame(tmp_path, sensor)
    assert layer.shape == (*SHAPE, 3, 3)
    new, old = load_dofp_polarization(image, SHAPE), Polarization.from_stokes(layer)
    assert np.abs(new.dolp - old.dolp).max() < 1e-5
    assert abs(new.dolp[32:42, 14:36].mean() - 0.6) < 0.03


def test_bad_records_and_raws_are_one_line_naming_the_file(tmp_path):
    image, raw, _ = _write_frame(tmp_path, dofp.DofpSensor())
    scene = tmp_path / layout.scene_path("synth")
    record = json.loads(scene.read_text())
    del record["camera"]["polarizer"]["dofp"]["pattern"]
    fileio.write_json(scene, record)
    with pytest.raises(DataError, match=r"scene.json: camera.polarizer.dofp.pattern is missing"):
        load_dofp_polarization(image, SHAPE)
    record["camera"]["polarizer"]["dofp"]["pattern"] = [[0, 0], [90, 90]]
    fileio.write_json(scene, record)
    with pytest.raises(DataError, match=r"camera.polarizer.dofp.pattern: .*four angles"):
        load_dofp_polarization(image, SHAPE)
    record["camera"]["polarizer"]["dofp"] = {"pattern": [[90, 45], [135, 0]], "adc_bits": 8}
    fileio.write_json(scene, record)
    with pytest.raises(DataError, match=r"dofp_raw_left_000000000.png: values up to \d+ DN above the 8-bit"):
        load_dofp_polarization(image, SHAPE)
    scene.unlink()
    with pytest.raises(MissingFileError, match="no record of the DoFP camera"):
        load_dofp_polarization(image, SHAPE)
    assert load_dofp_polarization(tmp_path / "elsewhere" / "img_000000000.png", SHAPE) is None


ROLLED_ZED = """[LEFT_CAM_HD]
cx=657.9
cy=378.7
fx=699.9
fy=699.9
k1=-0.173
[RIGHT_CAM_HD]
cx=662.0
cy=372.5
fx=701.5
fy=701.5
k1=-0.168
[STEREO]
BaseLine=119.9
RZ_HD=-0.05
"""
"""A ZED-like raw calibration (barrel distortion like SN1994's) whose cameras are rolled 2.9 deg apart."""


def test_a_raw_zed_calibration_rectifies_the_stokes_and_turns_the_angle_with_the_image(tmp_path):
    """A horizontal field in the raw view is, once rectified, along the image of the raw's x axis."""
    from polarwater_detector.calibration import _raw_to_rectified_map

    (tmp_path / "SN1.conf").write_text(ROLLED_ZED)
    calib = read_zed_conf(tmp_path / "SN1.conf")
    height, width = calib.height, calib.width
    stokes = np.zeros((height, width, 3, 1), np.float32)
    stokes[:, :, 0], stokes[:, :, 1] = 1.0, 0.5  # DoLP 0.5 at AoLP 0 in the raw camera's axes
    rectified = Polarization.from_stokes(rectify_stokes(stokes, calib))
    # independently, by the forward map: the image of a short raw segment along x
    fx, fy = _raw_to_rectified_map(calib.raw, width, height)
    rows, cols = np.mgrid[100:620:40, 100:1180:40]
    direction = np.arctan2(fy[rows, cols + 1] - fy[rows, cols], fx[rows, cols + 1] - fx[rows, cols])
    u, v = np.round(fx[rows, cols]).astype(int), np.round(fy[rows, cols]).astype(int)
    inside = (u >= 1) & (u < width - 1) & (v >= 1) & (v < height - 1)
    got = rectified.aolp[v[inside], u[inside]]
    turned = np.mod(direction[inside] - got + np.pi / 2, np.pi) - np.pi / 2
    assert np.degrees(np.abs(direction[inside])).max() > 2.0  # the rectification does turn the axis
    # within 0.1 deg (the segment's image is read at its nearest rectified pixel), of a turn of > 2 deg
    assert np.degrees(np.abs(turned)).max() < 0.1
    np.testing.assert_allclose(rectified.dolp[v[inside], u[inside]], 0.5, atol=1e-4)
