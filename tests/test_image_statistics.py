"""Image statistics against natural images: power-spectrum slope and gradient kurtosis (issue 21)."""

import numpy as np
import pytest
from polarwater_experiments import image_statistics as stats


@pytest.mark.parametrize("alpha", [1.0, 1.88, 2.5])
def test_recovers_the_slope_of_power_law_noise(alpha):
    for seed in range(3):
        noise = stats.power_law_noise((360, 640), alpha, seed)
        got, se = stats.power_spectrum_slope(noise)
        assert got == pytest.approx(alpha, abs=0.1)
        assert se < 0.1


def test_white_noise_is_flat_and_gaussian():
    noise = np.random.default_rng(4).normal(size=(360, 640))
    alpha, _ = stats.power_spectrum_slope(noise)
    assert abs(alpha) < 0.1
    assert stats.gradient_kurtosis(noise) == pytest.approx(3.0, abs=0.1)
    # smooth power-law noise is Gaussian too: its gradients have kurtosis 3, whatever alpha
    assert stats.gradient_kurtosis(stats.power_law_noise((360, 640), 1.88, 1)) == pytest.approx(3.0, abs=0.2)


def test_sparse_edges_are_heavy_tailed():
    """A piecewise-constant image (a few occluding patches) has sparse gradients: kurtosis >> 3."""
    rng = np.random.default_rng(5)
    image = np.zeros((360, 640))
    for _ in range(40):
        y, x = rng.integers(0, 360), rng.integers(0, 640)
        image[y : y + rng.integers(10, 120), x : x + rng.integers(10, 200)] = rng.uniform()
    assert stats.gradient_kurtosis(image) > 20.0
    with pytest.raises(ValueError, match="uniform"):
        stats.gradient_kurtosis(np.ones((8, 8)))


def test_windowing_keeps_edges_from_faking_a_slope():
    """A smooth ramp (an image's non-periodic edges) adds no 1/f^2 power in the fit band."""
    y, x = np.mgrid[0:360, 0:640]
    white = np.random.default_rng(6).normal(size=(360, 640))
    alpha, _ = stats.power_spectrum_slope(white + 5.0 * x / 640.0 + 3.0 * y / 360.0)
    assert abs(alpha) < 0.25


def test_dataset_folder_end_to_end(tmp_path):
    import cv2

    for k in range(3):
        left = stats.power_law_noise((90, 160), 2.0, k)
        left = np.clip(128 + 40 * left / left.std(), 0, 255).astype(np.uint8)
        frame = np.concatenate([left, np.zeros_like(left)], axis=1)
        (tmp_path / "video_a").mkdir(exist_ok=True)
        cv2.imwrite(str(tmp_path / "video_a" / f"img_{k:09d}.png"), np.repeat(frame[..., None], 3, axis=2))
    result = stats.main([f"noise={tmp_path}", "--out", str(tmp_path / "out")])
    row = result["datasets"]["noise"]
    assert row["frames"] == 3 and row["alpha"]["se"] > 0
    assert 1.2 < row["alpha"]["mean"] < 2.6  # 8-bit sRGB of 1/f^2 noise: still far from white
    text = (tmp_path / "out" / "image_statistics.md").read_text()
    assert "| noise | 3 |" in text and "1.88" in text


def test_round_to_uncertainty():
    assert stats.round_to_uncertainty(1.8763, 0.0432) == "1.88 +- 0.04"
    assert stats.round_to_uncertainty(2.0, None) == "2"


def test_module_examples():
    import doctest

    assert doctest.testmod(stats).failed == 0
