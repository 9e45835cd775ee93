"""Ego-motion of the road from images (ground homography) and log-likelihood accumulation."""

import numpy as np
import pytest
from polarwater_detector.config import PipelineConfig
from polarwater_detector.geometry import plane_from_pose
from polarwater_detector.ground import GroundPlane, Horizon
from polarwater_detector.pipeline import Detection, FrameGeometry, process_geometry
from polarwater_detector.stereo import StereoConfig
from polarwater_detector.temporal import TemporalConfig, TemporalFilter, ground_homography, motion_homography
from polarwater_detector.testing import SyntheticCamera, render, road_texture

STEP_M = 0.3  # 32 km/h at 30 frames/s


def _true_homography(camera: SyntheticCamera, step_m: float) -> np.ndarray:
    """H = K (I - t n^T / h) K^-1 for a forward drive of ``step_m`` (camera frame t, downward normal n)."""
    k = camera.calibration().matrix()
    rot = camera.rotation()
    t = rot.T @ np.array([0.0, 0.0, step_m])
    n = rot.T @ np.array([0.0, 1.0, 0.0])
    return k @ (np.eye(3) - np.outer(t, n) / camera.height_m) @ np.linalg.inv(k)


def _apply(h, points):
    p = np.c_[points, np.ones(len(points))] @ h.T
    return p[:, :2] / p[:, 2:]


CONFIG = PipelineConfig(stereo=StereoConfig(scale=1.0))


def _geometry(camera, frame):
    return process_geometry(frame.side_by_side(), camera.calibration(), CONFIG)


@pytest.mark.parametrize("roll_deg, speed_error", [(0.0, 1.0), (3.0, 1.0), (0.0, 1.4), (3.0, 0.7)])
def test_ground_homography_matches_motion(roll_deg, speed_error):
    """Seeded from the fitted planes with a speed off by up to 40 %, ECC recovers the true motion."""
    camera = SyntheticCamera(roll_deg=roll_deg)
    texture = road_texture(5)
    a, b = (_geometry(camera, render(camera, forward_m=s, texture=texture, seed=5)) for s in (0.0, STEP_M))
    config = TemporalConfig(speed_mps=speed_error * STEP_M * 30.0, frame_interval_s=1.0 / 30.0)
    result = ground_homography(a, b, camera.calibration(), config)
    assert result.refined, result.reason
    v, u = np.mgrid[110:175:8, 20:300:20]
    points = np.c_[u.ravel(), v.ravel()].astype(float)
    truth = _apply(_true_homography(camera, STEP_M), points)
    error = np.linalg.norm(_apply(result.homography, points) - truth, axis=1)
    seed_error = np.linalg.norm(_apply(result.seed, points) - truth, axis=1)
    assert np.median(error) < 0.5 and error.max() < 2.0
    if speed_error != 1.0:
        assert seed_error.max() > 3 * error.max()  # the refinement, not the seed, is right


def test_seed_is_the_plane_induced_homography():
    camera = SyntheticCamera(roll_deg=2.0)
    calib = camera.calibration()
    plane = plane_from_pose(calib, camera.height_m, camera.pitch_deg, camera.roll_deg)
    np.testing.assert_allclose(
        motion_homography(plane, calib, STEP_M),
        _true_homography(camera, STEP_M) / _true_homography(camera, STEP_M)[2, 2],
        atol=1e-9,
    )


def test_alignment_fails_without_texture_and_is_counted():
    camera = SyntheticCamera()
    calib = camera.calibration()
    flat = np.full((180, 320, 3), 128, np.uint8)
    plane = plane_from_pose(calib, camera.height_m, camera.pitch_deg)
    horizon = Horizon(plane.a, plane.b, plane.c)
    ground = horizon.below((180, 320))
    angles = np.zeros((180, 320), np.float32)
    geometry = FrameGeometry(flat, flat, plane, horizon, ground, angles, angles)
    result = ground_homography(geometry, geometry, calib)
    assert not result.refined and result.homography is None and result.reason
    seeded = ground_homography(geometry, geometry, calib, TemporalConfig(fallback="seed"))
    assert seeded.homography is not None and np.array_equal(seeded.homography, seeded.seed)
    filt = TemporalFilter(calib)
    llr = Detection(np.where(ground, 1.0, -np.inf).astype(np.float32))
    filt.update(geometry, llr)
    filt.update(geometry, llr)
    assert filt.stats() == {"attempts": 1, "failures": 1}


def _result(left, llr, flagged=None):
    """Make a (geometry, detection) pair with the ground below row 60; (None, None) when flagged."""
    if flagged:
        return None, None
    ground = np.zeros(llr.shape, bool)
    ground[60:] = True
    angles = np.zeros(llr.shape, np.float32)
    geometry = FrameGeometry(
        left, left, GroundPlane(0.0, 0.05, -3.0), Horizon(0.0, 0.05, -3.0), ground, angles, angles
    )
    return geometry, Detection(np.where(ground, llr, -np.inf).astype(np.float32))


def test_accumulation_static_scene():
    frame = render(SyntheticCamera(), seed=4)
    llr = np.full((180, 320), 2.0, np.float32)
    llr[150:, :40] = 20.0
    # a static scene: no motion expected, and ECC confirms the identity
    filt = TemporalFilter(SyntheticCamera().calibration(), TemporalConfig(decay=0.5, clip=8.0, speed_mps=0.0))
    first = filt.update(*_result(frame.left, llr))
    second = filt.update(*_result(frame.left, llr))
    assert first[100, 100] == pytest.approx(2.0) and first[170, 10] == pytest.approx(8.0)
    assert second[100, 100] == pytest.approx(3.0, abs=0.05) and second[170, 10] == pytest.approx(
        12.0, abs=0.3
    )
    assert second[10, 10] == -8.0
    assert filt.update(*_result(frame.left, llr, flagged="no ground")) is None
    assert filt.update(*_result(frame.left, llr))[100, 100] == pytest.approx(2.0)  # history was reset


def _model_with_prior(water_fraction):
    from polarwater_detector.calibration import nominal_calibration
    from polarwater_detector.model import fit_water_model

    rng = np.random.default_rng(0)
    x = rng.normal(0, 1, (400, 2)).astype(np.float32)
    return fit_water_model(
        x,
        x[:, 0] > 0,
        ("sat_l", "val_l"),
        nominal_calibration(),
        n_components=2,
        water_fraction=water_fraction,
    )


@pytest.mark.parametrize("prior", ["model", "none"])
def test_the_prior_turns_weak_persistent_evidence_down_and_strong_evidence_up(prior):
    """A rim-like ratio of +1.5 nats each frame against water's +6, with the training share of water 4.7 %."""
    frame = render(SyntheticCamera(), seed=4)
    llr = np.full((180, 320), -4.0, np.float32)
    llr[100:120, 100:200] = 1.5  # weak but persistent: a wet rim
    llr[150:170, 100:200] = 6.0  # water
    model = _model_with_prior(0.047)
    assert model.prior_log_odds == pytest.approx(-3.0, abs=0.01)
    config = TemporalConfig(decay=0.5, clip=8.0, speed_mps=0.0, prior=prior)
    filt = TemporalFilter(SyntheticCamera().calibration(), config, model)
    outputs = [filt.update(*_result(frame.left, llr)) for _ in range(3)]
    shift = -3.0 if prior == "model" else 0.0
    # 1.5 (1 + 0.5 + 0.25) = 2.6 < 3 after three frames; 6 > 3 from the first frame on
    for count, out in enumerate(outputs, start=1):
        weight = sum(0.5**k for k in range(count))
        assert out[110, 150] == pytest.approx(1.5 * weight + shift, abs=0.1)
        assert out[160, 150] == pytest.approx(6.0 * weight + shift, abs=0.3)
        assert (out[110, 150] > 0) == (prior == "none") and out[160, 150] > 0
    assert outputs[-1][10, 10] == -8.0  # above the horizon


@pytest.mark.parametrize("floor", [1.0, 8.0])
def test_earlier_frames_veto_water_only_down_to_the_floor(floor):
    """Water missed from afar (-8 nats) and seen now (+4): the floored history does not veto it."""
    frame = render(SyntheticCamera(), seed=4)
    earlier, now = (np.full((180, 320), value, np.float32) for value in (-8.0, 4.0))
    config = TemporalConfig(decay=0.6, clip=8.0, speed_mps=0.0, history_floor=floor)
    filt = TemporalFilter(SyntheticCamera().calibration(), config, _model_with_prior(0.047))
    filt.update(*_result(frame.left, earlier))
    out = filt.update(*_result(frame.left, now))
    assert out[120, 160] == pytest.approx(4.0 - 0.6 * floor - 3.0, abs=0.1)
    assert (out[120, 160] > 0) == (floor < 1.6)


def test_temporal_input_checks():
    with pytest.raises(ValueError, match="decay"):
        TemporalConfig(decay=1.0)
    with pytest.raises(ValueError, match="prior"):
        TemporalConfig(prior="flat")
    frame = render(SyntheticCamera(), seed=4)
    geometry, _ = _result(frame.left, np.zeros((180, 320), np.float32))
    with pytest.raises(ValueError, match="with a model"):
        TemporalFilter(SyntheticCamera().calibration()).update(geometry, None)


def test_history_from_a_split_line_is_ordered_oldest_first(tmp_path):
    from polarwater_detector.dataset import FrameRecord
    from polarwater_detector.evaluate import temporal_history

    paths = [tmp_path / f"img_{i:09d}.png" for i in range(4)]
    for p in paths:
        p.write_bytes(b"x")
    record = FrameRecord(paths[3], paths[3], (paths[2], paths[1], paths[0]), "s", tmp_path)
    assert temporal_history(record, 2) == paths[:3]


def test_temporal_study_judges_the_target_from_the_numbers():
    from polarwater_experiments.temporal_study import format_rows

    def row(precision, recall):
        return {
            "frames": 3,
            "homography": {"attempts": 10, "failures": 1},
            "single": {"precision": 0.80, "recall": 0.99, "f1": 0.89},
            "single + prior": {"precision": 0.95, "recall": 0.95, "f1": 0.95},
            "temporal": {"precision": precision, "recall": recall, "f1": 0.9},
        }

    text = format_rows(
        {"met": row(0.91, 0.975), "recall lost": row(0.95, 0.96), "too little": row(0.89, 0.99)}
    )
    verdicts = [line.split()[-2:] for line in text.splitlines() if " temporal " in line]
    assert verdicts == [["target", "met"], ["target", "missed"], ["target", "missed"]]
    assert "9/10" in text and "(+0.110)" in text
    from polarwater_experiments.temporal_study import tracking_table

    rows = {"met": row(0.91, 0.975), "recall lost": row(0.95, 0.96)}
    for r in rows.values():  # the per-seed differences a seeded study stores
        r["precision_gain"] = r["temporal"]["precision"] - r["single"]["precision"]
        r["recall_loss"] = r["single"]["recall"] - r["temporal"]["recall"]
    table = tracking_table(rows)
    assert [r[-1] for r in table.rows] == ["met", "missed"] and table.rows[0][-2] == "9/10"


def test_temporal_study_over_seeds_averages_paired_differences(tmp_path):
    from polarwater_detector.testing import write_dataset
    from polarwater_experiments.runs import WITH_AZIMUTH
    from polarwater_experiments.temporal_study import format_rows, study_row

    data = write_dataset(tmp_path, SyntheticCamera(), frames=8, seed=5)
    row = study_row(data, "synth", WITH_AZIMUTH, seeds=2)
    assert row["seeds"] == 2 and row["se"]["precision_gain"] is not None
    # the mean of the per-seed differences is the difference of the means
    assert row["precision_gain"] == pytest.approx(row["temporal"]["precision"] - row["single"]["precision"])
    assert row["recall_loss"] == pytest.approx(row["single"]["recall"] - row["temporal"]["recall"])
    assert "+-" in format_rows({"synth": row}) and "(2 seeds)" in format_rows({"synth": row})


def test_seeded_scores_check_the_ground_truth_once(tmp_path, monkeypatch):
    """The ground-truth check depends on the geometry only: three trainings run it once."""
    from polarwater_detector.testing import write_dataset
    from polarwater_experiments import runs

    data = write_dataset(tmp_path, SyntheticCamera(), frames=6, seed=2)
    calls = []
    check = runs.ground_truth_check
    monkeypatch.setattr(runs, "ground_truth_check", lambda *a: calls.append(1) or check(*a))
    report = runs.train_and_score_seeds(data, "synth", runs.WITH_AZIMUTH, 3)
    assert len(calls) == 1 and report["seeds"] == 3
    assert report["ground_truth_check"]["frames"] == check(data, "synth", runs.geometry_cache(data))["frames"]
