"""Direct plane refinement (step 2b) against the true plane of ray-cast frames."""

import numpy as np
import pytest
from polarwater_detector.config import FAST_PIPELINE, PipelineConfig, pipeline_config_from_dict
from polarwater_detector.frames import GeometryCache
from polarwater_detector.geometry import plane_from_pose
from polarwater_detector.ground import DEFAULT_PLANE_FIT, GroundPlane
from polarwater_detector.intrinsics import Intrinsics
from polarwater_detector.pipeline import process_geometry
from polarwater_detector.plane_refinement import (
    PlaneRefineConfig,
    _plane_at,
    _triangle_corners,
    refine_ground_plane,
)
from polarwater_detector.testing import EllipticalPuddle, SyntheticCamera, render, write_dataset

W, H = 1280, 720  # the resolution of the targets


def _horizon_error(plane: GroundPlane, truth: GroundPlane) -> float:
    """Horizon row difference [px] of two planes at the principal point's column."""
    u = (W - 1) / 2
    return abs((plane.a * u + plane.c) / plane.b - (truth.a * u + truth.c) / truth.b)


def _corner_error(plane: GroundPlane, truth: GroundPlane) -> float:
    """Largest disparity difference [px] of two planes at the triangle's corners."""
    corners = _triangle_corners((H, W), DEFAULT_PLANE_FIT)
    return float(np.abs(_plane_at(plane, corners) - _plane_at(truth, corners)).max())


@pytest.fixture(scope="module", params=[0.0, 2.0], ids=["level", "rolled"])
def scene(request):
    camera = SyntheticCamera(Intrinsics.zed(W, H), roll_deg=request.param)
    frame = render(camera, (EllipticalPuddle(0.3, 8.0, 1.0, 2.0),))  # water inside the triangle: an outlier
    return frame, plane_from_pose(camera.calibration(), camera.height_m, camera.pitch_deg, camera.roll_deg)


@pytest.mark.parametrize(
    "wrong",
    [(0.0, 0.93, 1.0), (0.002, 1.05, -0.5)],
    ids=["flatter, nearer", "steeper, tilted"],
)
def test_refinement_recovers_the_true_plane_from_a_wrong_start(scene, wrong):
    frame, truth = scene
    da, fb, dc = wrong
    start = GroundPlane(truth.a + da, truth.b * fb, truth.c + dc)
    assert _corner_error(start, truth) > 0.6  # the start is off by more than half a pixel somewhere
    assert _horizon_error(start, truth) > 4.0
    refined = refine_ground_plane(frame.left, frame.right, start)
    assert _corner_error(refined, truth) < 0.1
    assert _horizon_error(refined, truth) < 2.0  # the target on rendered data
    assert refined.inlier_fraction > 0.5


def test_refinement_does_not_depend_on_its_start(scene):
    frame, truth = scene
    starts = [
        GroundPlane(truth.a, truth.b * 0.95, truth.c + 0.8),
        GroundPlane(truth.a, truth.b * 1.04, truth.c),
    ]
    first, second = (refine_ground_plane(frame.left, frame.right, s) for s in starts)
    assert _corner_error(first, second) < 0.05 < _corner_error(*starts)


def test_a_second_round_makes_the_plane_independent_of_a_far_start(scene):
    """Seeds 27-33 px of horizon off move the refinement's triangle: one round keeps a trace of the seed."""
    frame, truth = scene
    starts = [GroundPlane(truth.a, truth.b * 0.9, truth.c), GroundPlane(truth.a, truth.b * 1.1, truth.c)]
    assert min(_horizon_error(s, truth) for s in starts) > 25.0

    def refined(rounds: int) -> list[GroundPlane]:
        config = PlaneRefineConfig(rounds=rounds)
        return [refine_ground_plane(frame.left, frame.right, s, config) for s in starts]

    one, two = refined(1), refined(2)
    assert _horizon_error(*one) > 0.3  # measured 0.67 (level) and 0.62 (rolled)
    assert _horizon_error(*two) < 0.05  # measured < 0.001
    assert max(_horizon_error(p, truth) for p in two) < 1.0
    with pytest.raises(ValueError, match="rounds"):
        PlaneRefineConfig(rounds=0)


def test_views_without_shared_texture_keep_the_fitted_plane(scene):
    """Independent noise in the two views: a flat misfit, which must not move the plane (sharpness guard)."""
    frame, truth = scene
    rng = np.random.default_rng(3)
    left, right = (np.clip(rng.normal(128, 6, frame.left.shape), 0, 255).astype(np.uint8) for _ in range(2))
    start = GroundPlane(truth.a, truth.b * 0.97, truth.c + 0.5)
    assert refine_ground_plane(left, right, start) is start
    assert refine_ground_plane(frame.left, frame.right, start) is not start  # the real views do move it


def test_method_none_keeps_the_plane_and_bad_settings_are_refused(scene):
    frame, truth = scene
    start = GroundPlane(truth.a, truth.b, truth.c + 1.0)
    assert refine_ground_plane(frame.left, frame.right, start, PlaneRefineConfig(method="none")) is start
    with pytest.raises(ValueError, match="method"):
        PlaneRefineConfig(method="sgbm")
    with pytest.raises(ValueError, match="block_px"):
        PlaneRefineConfig(block_px=(15, 32), row_step=2)
    with pytest.raises(ValueError, match="equal-shape"):
        refine_ground_plane(frame.left, frame.right[:-1], start)


def test_refinement_settings_travel_with_the_pipeline_settings():
    config = PipelineConfig(refine=PlaneRefineConfig(block_px=(8, 16), iterations=2))
    assert pipeline_config_from_dict(config.to_dict()) == config
    with pytest.raises(ValueError, match="refine: unknown setting"):
        pipeline_config_from_dict({"refine": {"blocks": 3}})


def test_refinement_triangle_reaches_towards_the_horizon_but_stays_below_it():
    from polarwater_detector.plane_refinement import _refinement_region

    config = PlaneRefineConfig()
    low_horizon = GroundPlane(0.0, 0.068, -0.068 * 0.45 * (H - 1))  # horizon at 45 % of the height
    high_horizon = GroundPlane(0.0, 0.068, -0.068 * 0.30 * (H - 1))
    assert _refinement_region((H, W), high_horizon, config, DEFAULT_PLANE_FIT).apex[1] == config.apex_row
    apex = _refinement_region((H, W), low_horizon, config, DEFAULT_PLANE_FIT).apex[1]
    assert apex == pytest.approx(0.45 + config.horizon_margin)
    assert config.apex_row < DEFAULT_PLANE_FIT.apex[1]  # taller than the SGBM fit's triangle


def _horizon_moved(plane: GroundPlane, rows: float) -> GroundPlane:
    return GroundPlane(plane.a, plane.b, plane.c - rows * plane.b)


@pytest.fixture(scope="module")
def rig():
    camera = SyntheticCamera(Intrinsics.zed(W, H))
    frame = render(camera, (EllipticalPuddle(0.3, 8.0, 1.0, 2.0),))
    return camera.calibration(), (frame.left, frame.right)


def test_a_tracked_start_gives_the_sgbm_start_s_plane_without_the_disparity_stage(rig):
    calib, pair = rig
    fresh = process_geometry(pair, calib)
    tracked = process_geometry(pair, calib, start=_horizon_moved(fresh.plane, 2.0))
    assert _horizon_error(tracked.plane, fresh.plane) < 0.05
    assert tracked.timings["disparity"] == 0.0 < fresh.timings["disparity"]
    lost = process_geometry(pair, calib, start=_horizon_moved(fresh.plane, 150.0))  # not trusted: SGBM
    assert lost.timings["disparity"] > 0.0
    assert _horizon_error(lost.plane, fresh.plane) < 0.05


def test_a_tracked_start_is_refined_with_the_tracking_settings(rig, monkeypatch):
    """The fast settings refine a tracked start once on every 4th row; an SGBM seed fully.

    The tracked plane lies within 0.5 px of horizon of the exact pipeline's here.
    """
    from polarwater_detector import pipeline, plane_refinement

    calib, pair = rig
    exact = process_geometry(pair, calib)
    config = FAST_PIPELINE
    assert config.track_refine is not None and config.track_refine.rounds == 1
    assert pipeline_config_from_dict(config.to_dict()) == config
    assert pipeline_config_from_dict(PipelineConfig().to_dict()).track_refine is None
    used = []
    refine = pipeline.refine_ground_plane

    def spy(left, right, plane, settings, region, *allowed):
        used.append(settings)
        return refine(left, right, plane, settings, region, *allowed)

    monkeypatch.setattr(pipeline, "refine_ground_plane", spy)
    monkeypatch.setattr(plane_refinement, "refine_ground_plane", spy)
    tracked = process_geometry(pair, calib, config, start=_horizon_moved(exact.plane, 2.0))
    seeded = process_geometry(pair, calib, config)
    assert used == [config.track_refine, config.refine]
    assert tracked.timings["disparity"] == 0.0 < seeded.timings["disparity"]
    assert _horizon_error(tracked.plane, exact.plane) < 0.5


def test_the_cache_tracks_the_plane_between_neighbouring_frames_only(tmp_path):
    data = write_dataset(tmp_path, SyntheticCamera(Intrinsics.zed(W, H)), frames=4, seed=1)
    frames = sorted((data / "video_synth").glob("img_*"))
    assert len(frames) == 4
    with pytest.raises(ValueError, match="track_plane"):
        PipelineConfig(track_plane=-1)
    plain = GeometryCache.for_dataset(data, PipelineConfig())
    tracking = GeometryCache.for_dataset(data, PipelineConfig(track_plane=1))
    far = GeometryCache.for_dataset(data, PipelineConfig(track_plane=1))
    for path in frames:
        fresh, tracked = plain.get(path).geometry, tracking.get(path).geometry
        assert _horizon_error(tracked.plane, fresh.plane) < 0.05
        started = tracked.timings["disparity"] == 0.0
        assert started == (path != frames[0])  # every frame but the first starts from its predecessor
    for path in frames[::2]:  # frames 0 and 2: two apart, beyond a reach of 1
        assert far.get(path).geometry.timings["disparity"] > 0.0


def test_a_declined_fit_is_refined_again_from_the_far_road(rig, monkeypatch):
    """A declined SGBM fit: the fit on FAR_ROAD seeds the refinement; declined again, the fit stays."""
    from polarwater_detector import pipeline, plane_refinement
    from polarwater_detector.config import FAR_ROAD

    calib, pair = rig
    regions, refine, fit = [], plane_refinement.refine_ground_plane, pipeline.fit_ground_plane

    def spy_fit(disparity, region, **kwargs):
        regions.append(region)
        return fit(disparity, region, **kwargs)

    def declining(first_only):
        calls = []

        def spy(left, right, plane, settings, region, *allowed):
            calls.append(plane)
            if len(calls) == 1 or not first_only:
                return plane
            return refine(left, right, plane, settings, region, *allowed)

        return spy

    monkeypatch.setattr(pipeline, "fit_ground_plane", spy_fit)
    monkeypatch.setattr(plane_refinement, "fit_ground_plane", spy_fit)
    monkeypatch.setattr(plane_refinement, "refine_ground_plane", declining(first_only=True))
    rescued = process_geometry(pair, calib)
    assert regions == [DEFAULT_PLANE_FIT, FAR_ROAD]
    monkeypatch.setattr(plane_refinement, "refine_ground_plane", declining(first_only=False))
    kept = process_geometry(pair, calib)
    monkeypatch.undo()
    unrefined = process_geometry(pair, calib, PipelineConfig(refine=PlaneRefineConfig(method="none")))
    assert kept.plane == unrefined.plane != rescued.plane  # declined twice: the SGBM fit
    exact = process_geometry(pair, calib)
    assert _horizon_error(rescued.plane, exact.plane) < 0.05  # the far road's seed refines to the same plane
