"""Masks and predictions share the rectified grid with an SN*.conf, and predict writes the raw grid.

The calibration is SN1994-like (the authors' ZED: k1 = -0.17, small rotations, cameras apart by
13 px in cx), so the rectified and the raw left view differ by many pixels towards the corners.
The pipeline is replaced by a perfect detector that returns the rectified ground truth.
"""

import importlib

import cv2
import numpy as np
import pytest
from polarwater_detector import layout
from polarwater_detector.calibration import load_calibration
from polarwater_detector.config import PipelineConfig
from polarwater_detector.dataset import write_gt_float
from polarwater_detector.evaluate import evaluate
from polarwater_detector.ground import GroundPlane, Horizon
from polarwater_detector.images import read_mask
from polarwater_detector.model import WaterModel
from polarwater_detector.pipeline import Detection, FrameGeometry
from polarwater_detector.predict import predict

SN1994_LIKE = """[LEFT_CAM_HD]
cx=657.9
cy=378.7
fx=699.9
fy=699.9
k1=-0.173
k2=0.0275

[RIGHT_CAM_HD]
cx=670.9
cy=375.0
fx=700.0
fy=700.0
k1=-0.1726
k2=0.0274

[STEREO]
BaseLine=120.05
CV_HD=-0.00064
RX_HD=0.0056
RZ_HD=-0.003
"""
W, H = 1280, 720
evaluate_module = importlib.import_module("polarwater_detector.evaluate")  # the package exports evaluate()
predict_module = importlib.import_module("polarwater_detector.predict")
frames_module = importlib.import_module("polarwater_detector.frames")


def _iou(a, b):
    return (a & b).sum() / (a | b).sum()


def _truth():
    mask = np.zeros((H, W), np.uint8)
    cv2.ellipse(mask, (420, 560), (220, 70), 0, 0, 360, 255, -1)  # a large puddle
    cv2.ellipse(mask, (1100, 630), (22, 9), 0, 0, 360, 255, -1)  # a small one near the corner (65 px off)
    return mask


@pytest.fixture()
def data(tmp_path):
    (tmp_path / "SN1994.conf").write_text(SN1994_LIKE)
    (tmp_path / "video_on_road").mkdir()
    (tmp_path / "masks/on_road").mkdir(parents=True)
    (tmp_path / "gt/on_road").mkdir(parents=True)
    rng = np.random.default_rng(0)
    cv2.imwrite(
        str(tmp_path / "video_on_road/img_000000020.ppm"), rng.integers(0, 255, (H, 2 * W, 3), np.uint8)
    )
    cv2.imwrite(str(tmp_path / "masks/on_road/left_mask_000000020.png"), _truth())
    write_gt_float(tmp_path / layout.gt_path("on_road", "depth", 20), np.full((H, W), 8.0, np.float32))
    (tmp_path / "on_road_test.txt").write_text(
        "video_on_road/img_000000020.ppm masks/on_road/left_mask_000000020.png\n"
    )
    return tmp_path


class _PerfectModel:
    features = ("sat_l",)
    config = PipelineConfig()
    prior_log_odds = 0.0  # the WaterModel interface the temporal filter reads (no prior)
    rig, source = "films", ""  # and the rig check of evaluate and predict
    check_rig = WaterModel.check_rig


def _perfect(monkeypatch, module, calib, truth):
    """Replace the pipeline's two stages in ``module``: the prediction is the rectified ground truth."""

    def process_geometry(frame, calib_, config=None, name="frame", start=None, polarization=None):
        views = frame if isinstance(frame, tuple) else (frame[:, :W], frame[:, W:])
        left, right = calib_.rectify(*views)
        angles = np.zeros((H, W), np.float32)
        plane = GroundPlane(0.0, 0.05, -10.0)
        horizon = Horizon(plane.a, plane.b, plane.c)
        return FrameGeometry(left, right, plane, horizon, np.ones((H, W), bool), angles, angles)

    def classify(geometry, model, step=None):
        return Detection(np.where(calib.rectify_mask(truth), 5.0, -5.0).astype(np.float32))

    monkeypatch.setattr(frames_module, "process_geometry", process_geometry)
    monkeypatch.setattr(predict_module, "process_geometry", process_geometry)
    monkeypatch.setattr(module, "classify", classify)


def test_the_calibration_is_non_trivial(data):
    calib = load_calibration(data)
    assert calib.raw is not None and calib.source.endswith("SN1994.conf [HD]")
    truth = _truth() > 0
    rectified = calib.rectify_mask(truth)
    small = np.zeros_like(truth)
    small[560:, 1000:] = True
    # scoring a rectified prediction against the raw mask, as train/evaluate once did, misses the small puddle
    assert _iou(rectified & small, truth & small) == 0.0
    assert _iou(rectified, truth) < 0.9


def test_a_perfect_prediction_scores_iou_one(data, monkeypatch):
    calib = load_calibration(data)
    truth = read_mask(data / "masks/on_road/left_mask_000000020.png", (H, W))
    _perfect(monkeypatch, evaluate_module, calib, truth)
    report = evaluate(_PerfectModel(), data, "on_road", "test")
    assert report["frames"] == 1 and report["calibration"].endswith("SN1994.conf [HD]")
    assert report["iou"] == 1.0 and report["precision"] == 1.0 and report["recall"] == 1.0


def test_predict_writes_the_raw_grid_and_the_rectified_one_on_request(data, tmp_path, monkeypatch):
    calib = load_calibration(data)
    truth = read_mask(data / "masks/on_road/left_mask_000000020.png", (H, W))
    _perfect(monkeypatch, predict_module, calib, truth)
    out = tmp_path / "out"
    summary = predict(
        _PerfectModel(), data / "video_on_road", out, calib=calib, progress=False, rectified=True
    )
    assert summary["frames"] == 1 and summary["calibration"].endswith("SN1994.conf [HD]")
    raw = cv2.imread(str(out / "mask_img_000000020.png"), cv2.IMREAD_GRAYSCALE) > 0
    rectified = cv2.imread(str(out / "rectified_mask_img_000000020.png"), cv2.IMREAD_GRAYSCALE) > 0
    assert np.array_equal(rectified, calib.rectify_mask(truth))
    assert _iou(raw, truth) > 0.97  # nearest-neighbour there and back loses only edge pixels
    small = np.zeros_like(truth)
    small[560:, 1000:] = True
    assert _iou(raw & small, truth & small) > 0.85
    assert _iou(rectified & small, truth & small) < 0.5
    assert not raw[-5:, -5:].any()  # raw corners lie outside the rectified view (alpha = 0): never water
    assert (out / "ratio_img_000000020.png").is_file() and (
        out / "rectified_ratio_img_000000020.png"
    ).is_file()


class _ModelOf(_PerfectModel):
    def __init__(self, calib):
        self.calib = calib

    def stereo_calibration(self):
        return self.calib


def test_predict_without_calib_refuses_a_mismatch(data, tmp_path):
    from polarwater_detector.calibration import nominal_calibration
    from polarwater_detector.errors import CalibrationError, DataError

    model = _ModelOf(nominal_calibration(1280, 720))  # e.g. trained on synthetic 1280x720 frames
    with pytest.raises(
        CalibrationError, match=r"SN1994.conf \[HD\] beside the input differs from the model's"
    ):
        predict(model, data / "video_on_road", tmp_path / "a", progress=False)
    frames = tmp_path / "elsewhere" / "frames"  # no calibration beside these
    frames.mkdir(parents=True)
    cv2.imwrite(str(frames / "img_000000001.ppm"), np.zeros((360, 1280, 3), np.uint8))
    with pytest.raises(DataError, match="1280x360 frames, but the model's calibration .* is for 2560x720"):
        predict(model, frames, tmp_path / "b", progress=False)
