"""The per-frame pipeline and training / evaluation on rendered puddle scenes with known geometry."""

import shutil

import cv2
import numpy as np
import pytest
from polarwater_detector.dataset import load_split
from polarwater_detector.errors import DataError, NoGroundError, TrainingDataError
from polarwater_detector.evaluate import (
    DISTANCE_EDGES_M,
    Scorer,
    evaluate,
    format_report,
    pixel_metrics,
    temporal_history,
)
from polarwater_detector.frames import GeometryCache
from polarwater_detector.geometry import plane_from_pose
from polarwater_detector.geometry_errors import angle_errors, pose_errors, split_errors
from polarwater_detector.pipeline import PipelineConfig, process_geometry
from polarwater_detector.stereo import StereoConfig
from polarwater_detector.testing import EllipticalPuddle, SyntheticCamera, render, true_angles, write_dataset
from polarwater_detector.training import train

CONFIG = PipelineConfig(stereo=StereoConfig(scale=1.0))  # 320x180 views: SGBM at full size


@pytest.fixture(scope="module")
def dataset(tmp_path_factory):
    return write_dataset(tmp_path_factory.mktemp("synth"), SyntheticCamera(), frames=10, seed=3)


@pytest.fixture(scope="module")
def model(dataset):
    return train(dataset, "synth", config=CONFIG, seed=0)


@pytest.mark.parametrize("roll_deg", [0.0, 4.0])
def test_frame_geometry_matches_truth(roll_deg):
    camera = SyntheticCamera(pitch_deg=5.0, roll_deg=roll_deg)
    calib = camera.calibration()
    frame = render(camera, (EllipticalPuddle(0.5, 9.0, 0.8, 1.5),), seed=2)
    result = process_geometry(frame.side_by_side(), calib, CONFIG)
    truth = plane_from_pose(calib, camera.height_m, camera.pitch_deg, camera.roll_deg)
    ground = result.ground & np.isfinite(frame.depth)
    err = np.abs(result.plane.disparity((180, 320)) - truth.disparity((180, 320)))[ground]
    assert np.percentile(err, 95) < 0.3  # [px]
    errors = pose_errors(result.plane, calib)
    assert abs(errors["horizon_row_error_px"]) < 3.0 and abs(errors["roll_deg_error"]) < 0.6
    assert abs(errors["height_m_error"]) < 0.1 and abs(errors["pitch_deg_error"]) < 0.7
    gt_theta, gt_psi = true_angles(camera)
    angle = angle_errors(result.theta, result.psi, gt_theta, gt_psi)
    assert angle["theta_p95_abs_deg"] < 1.0 and angle["psi_p95_abs_deg"] < 2.5
    # warped right view agrees with the left on textured ground (not on polarized water)
    road = ground & ~frame.water & (np.arange(180)[:, None] > 120)
    diff = np.abs(result.warped_right.astype(int) - result.left.astype(int)).mean(axis=2)[road]
    assert np.median(diff) < 6
    assert result.features("sat_l,sat_r,val_l,theta,psi").shape == (180, 320, 5)
    assert {"disparity", "plane", "warp", "angles"} <= set(result.timings)


def test_no_ground_raises_and_the_cache_flags_it(tmp_path):
    camera = SyntheticCamera()
    sky = np.full((180, 640, 3), 200, np.uint8)
    with pytest.raises(NoGroundError, match="valid disparities"):
        process_geometry(sky, camera.calibration(), CONFIG)
    cv2.imwrite(str(tmp_path / "sky.png"), sky)
    frame = GeometryCache(camera.calibration(), CONFIG).get(tmp_path / "sky.png")
    assert frame.geometry is None and "valid disparities" in frame.flagged


def test_frame_layout_errors():
    calib = SyntheticCamera().calibration()
    with pytest.raises(DataError, match="not a side-by-side"):
        process_geometry(np.zeros((180, 320, 3), np.uint8), calib)
    with pytest.raises(DataError, match="each view"):
        process_geometry((np.zeros((180, 320, 3), np.uint8), np.zeros((90, 160, 3), np.uint8)), calib)
    with pytest.raises(TypeError):
        process_geometry(np.zeros((180, 640, 3), np.uint8), {"fx": 1})


def test_trained_model_detects_water_on_held_out_frames(dataset, model):
    report = evaluate(model, dataset, "synth", "test")
    assert report["frames"] == 5 and report["skipped"] == 0
    assert report["recall"] > 0.9 and report["precision"] > 0.9 and report["iou"] > 0.8
    assert report["accuracy"] > report["no_water_accuracy"] + 0.5 * (1 - report["no_water_accuracy"])
    assert report["balanced_accuracy"] > 0.9
    assert [b["min_m"] for b in report["per_distance"]] == list(DISTANCE_EDGES_M[:-1])
    near = report["per_distance"][0]
    assert near["gt_pixels"] > 0 and near["detection_rate"] > 0.9
    assert "recall" in format_report(report)


def test_left_only_features_and_temporal(dataset):
    left_only = train(dataset, "synth", features="sat_l,val_l", config=CONFIG)
    report = evaluate(left_only, dataset, "synth", temporal=True)
    assert left_only.features == ("sat_l", "val_l")
    assert report["recall"] > 0.8 and report["temporal"]["recall"] > 0.8
    assert report["temporal"]["precision"] >= report["precision"] - 0.05
    assert "temporal" in format_report(report)


def test_training_without_water_fails(tmp_path):
    data = write_dataset(tmp_path, SyntheticCamera(), frames=2, seed=1)
    for mask in (data / "masks/synth").iterdir():
        cv2.imwrite(str(mask), np.zeros((180, 320), np.uint8))
    with pytest.raises(TrainingDataError, match="0 water"):
        train(data, "synth", config=CONFIG)


def test_flagged_frames_are_skipped_with_warning(dataset, model, tmp_path, caplog):
    data = tmp_path / "d"
    shutil.copytree(dataset, data)
    cv2.imwrite(str(data / "video_synth/img_000000001.png"), np.full((180, 640, 3), 90, np.uint8))
    with caplog.at_level("WARNING", logger="polarwater_detector.frames"):
        report = evaluate(model, data, "synth")
    skipped = [r.getMessage() for r in caplog.records if "skipped" in r.getMessage()]
    assert len(skipped) == 1 and skipped[0].startswith(str(data / "video_synth/img_000000001.png"))
    assert report["skipped"] == 1 and report["frames"] == 4
    assert report["flagged"][0]["image"].endswith("img_000000001.png")


def test_split_errors_cover_the_test_split(dataset):
    report = split_errors(dataset, "synth", "test", config=CONFIG)
    assert len(report["frames"]) == 5
    assert report["mean_abs"]["horizon_row_error_px"] < 3.0
    assert report["mean_abs"]["theta_mean_abs_deg"] < 1.0


def test_scorer_counts_and_bins():
    truth = np.zeros((4, 4), bool)
    truth[:2] = True
    pred = np.zeros((4, 4), bool)
    pred[0] = True
    pred[3, 0] = True
    distance = np.full((4, 4), 4.0)
    distance[1] = 12.0
    scorer = Scorer()
    scorer.add(pred, truth, distance)
    out = scorer.report()
    assert out["recall"] == 0.5 and out["precision"] == 0.8 and out["accuracy"] == 11 / 16
    assert out["per_distance"][0] == {"min_m": 3.0, "max_m": 5.0, "gt_pixels": 4, "detection_rate": 1.0}
    assert out["per_distance"][2]["gt_pixels"] == 4 and out["per_distance"][2]["detection_rate"] == 0.0
    assert out["per_distance"][1]["detection_rate"] is None
    assert pixel_metrics(0, 0, 0, 5)["precision"] is None
    assert pixel_metrics(0, 0, 4, 12)["balanced_accuracy"] == 0.5  # finding nothing
    assert pixel_metrics(0, 0, 4, 12)["no_water_accuracy"] == 0.75
    with pytest.raises(ValueError):
        Scorer(edges_m=(5.0, 3.0))


def test_temporal_history_from_list_and_neighbours(dataset):
    record = load_split(dataset, "synth", "test")[1]
    assert [p.name for p in temporal_history(record, 2)] == ["img_000000001.png", "img_000000002.png"]
    train_record = load_split(dataset, "synth", "train")[0]
    assert temporal_history(train_record, 2) == []
    assert [p.name for p in temporal_history(load_split(dataset, "synth", "train")[2], 1)] == [
        "img_000000003.png"
    ]


def test_each_frame_geometry_is_computed_once(dataset, monkeypatch):
    """Two feature sets trained, scored with history and checked against ground truth share one cache.

    The second model's temporal filter reuses the first's ground homographies, and scores as a fresh
    cache would.
    """
    from polarwater_detector import temporal

    aligned = []
    align = temporal.ground_homography
    monkeypatch.setattr(temporal, "ground_homography", lambda *a: aligned.append(1) or align(*a))
    cache = GeometryCache.for_dataset(dataset, CONFIG)
    counts = []
    for features in ("sat_l,val_l", "sat_l,sat_r,val_l,theta,psi"):
        model = train(dataset, "synth", features=features, cache=cache)
        assert model.config == CONFIG
        shared = evaluate(model, dataset, "synth", "test", temporal=True, cache=cache)
        counts.append(len(aligned))
    split_errors(dataset, "synth", "test", cache=cache)
    assert cache.computed == 10  # every frame of the dataset, once
    assert counts[0] > 0 and counts[1] == counts[0]  # each pair of frames aligned once
    fresh = evaluate(model, dataset, "synth", "test", temporal=True)
    assert shared["temporal"] == fresh["temporal"]
    with pytest.raises(ValueError, match="other pipeline settings"):
        evaluate(train(dataset, "synth", config=PipelineConfig()), dataset, "synth", cache=cache)
