"""SGBM preprocessing: the photometric difference between the polarised views must not bias the ground fit."""

import numpy as np
import pytest
from polarwater_detector.geometry_errors import pose_errors
from polarwater_detector.pipeline import process_geometry
from polarwater_detector.stereo import StereoConfig, contrast_normalized, normalize_view
from polarwater_detector.testing import EllipticalPuddle, SyntheticCamera, render


def test_normalize_view_cancels_gain_and_offset():
    grey = np.random.default_rng(0).uniform(40, 160, (90, 160)).astype(np.uint8)
    dimmer = np.clip(0.6 * grey.astype(np.float32) + 10, 0, 255).astype(np.uint8)
    a, b = (normalize_view(g, 1.0, 8.0).astype(np.float32) for g in (grey, dimmer))
    assert np.median(np.abs(a - b)) <= 2.0


@pytest.mark.parametrize("row_step", [1, 2])
def test_coarse_normalization_matches_the_exact_one(row_step):
    rng = np.random.default_rng(1)
    rows = np.linspace(0, 1, 240)[:, None]
    shading = 60 + 120 * rows * np.linspace(0.5, 1, 500)[None, :]  # a slow ramp, as the road's shading
    grey = np.clip(shading + rng.normal(0, 12, (240, 500)), 0, 255).astype(np.uint8)
    exact = contrast_normalized(grey, 0.0, 32.0)[::row_step]
    coarse = contrast_normalized(grey[::row_step], 0.0, 32.0, coarse=True, row_step=row_step)
    inner = np.s_[32:-32, 32:-32]  # away from the borders, which the two treat differently
    assert np.std(exact[inner]) > 0.5  # the texture survives, normalised to unit-order contrast
    # the reduced copy widens the window a little (area step + blur): a few per cent of the contrast
    assert np.percentile(np.abs(coarse - exact)[inner], 95) < 0.1 * np.std(exact[inner])
    with pytest.raises(ValueError, match="row_step"):
        contrast_normalized(grey, 0.0, 32.0, row_step=2)


def test_scale_defaults_to_full_size_below_max_width():
    config = StereoConfig()
    assert config.scale_for(320) == config.scale_for(640) == 1.0
    assert config.scale_for(1280) == pytest.approx(config.max_width_px / 1280)
    assert StereoConfig(scale=0.5).scale_for(320) == 0.5
    with pytest.raises(ValueError):
        StereoConfig(smooth_sigma_px=-1.0)


@pytest.mark.parametrize("gain", [0.55, 1.6])
def test_ground_fit_survives_polarizer_gain_difference(gain):
    camera = SyntheticCamera(pitch_deg=5.0, roll_deg=0.0)
    calib = camera.calibration()
    frame = render(camera, (EllipticalPuddle(0.5, 9.0, 0.8, 1.5),), seed=2)
    right = np.clip(frame.right.astype(np.float32) * gain, 0, 255).astype(np.uint8)
    result = process_geometry((frame.left, right), calib)
    errors = pose_errors(result.plane, calib)
    assert abs(errors["horizon_row_error_px"]) < 3.0
    assert abs(errors["horizon_angle_error_deg"]) < 1.0
