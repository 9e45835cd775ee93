"""Image metrics of a budget against the reference: contrast, DoLP and AoLP, SGBM disparity errors."""

from __future__ import annotations

from typing import Any

import cv2
import numpy as np
from polarwater_experiments.render_budget.plan import AOLP_MIN_DOLP, SGBM_BAD_PX


def luminance(image: np.ndarray) -> np.ndarray:
    """Mean over the last (RGB) axis."""
    return np.asarray(image, dtype=np.float64).mean(axis=-1)


def contrast(h: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Return the films' contrast ``(H - V) / (H + V)`` of luminance images: the DoLP of horizontal light.

    >>> float(contrast(np.array([3.0]), np.array([1.0]))[0])
    0.5
    """
    total = h + v
    return np.where(total > 0, (h - v) / np.where(total > 0, total, 1.0), 0.0)


def dolp_aolp(stokes: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """DoLP [-] and AoLP [rad] of the luminance of Stokes images (..., 4, 3)."""
    s0, s1, s2 = (luminance(stokes[..., k, :]) for k in range(3))
    dolp = np.hypot(s1, s2) / np.where(s0 > 0, s0, 1.0)
    return dolp, 0.5 * np.arctan2(s2, s1)


def _sse(error: np.ndarray, masks: dict[str, np.ndarray]) -> dict[str, list[float]]:
    """Sum of squares and count of ``error`` in each region."""
    return {name: [float(np.sum(error[m] ** 2)), int(m.sum())] for name, m in masks.items()}


def _mean(values: np.ndarray, mask: np.ndarray) -> float | None:
    return float(values[mask].mean()) if mask.any() else None


def _stokes_errors(
    stokes: np.ndarray, ref_dolp: np.ndarray, ref_aolp: np.ndarray, masks: dict[str, np.ndarray]
) -> dict[str, Any]:
    dolp, aolp = dolp_aolp(stokes)
    wrapped = (aolp - ref_aolp + np.pi / 2) % np.pi - np.pi / 2
    polarized = {k: m & (ref_dolp >= AOLP_MIN_DOLP) for k, m in masks.items()}
    return {"dolp_sse": _sse(dolp - ref_dolp, masks), "aolp_sse": _sse(np.degrees(wrapped), polarized)}


def _sgbm_errors(views: list[np.ndarray], truth: np.ndarray, road: np.ndarray) -> dict[str, float]:
    from polarwater_detector.stereo import StereoConfig, compute_disparity

    left, right = (cv2.cvtColor(v, cv2.COLOR_RGB2BGR) for v in views)
    disparity = compute_disparity(left, right, StereoConfig())  # the detector's own SGBM settings
    valid = road & (truth > 0)
    matched = valid & np.isfinite(disparity)
    error = np.abs(disparity[matched] - truth[matched])
    return {
        "road_px": int(valid.sum()),
        "matched": int(matched.sum()),
        "abs_sum": float(error.sum()),
        "bad": int((error > SGBM_BAD_PX).sum()),
    }


def _rms(frames: list[dict[str, Any]], key: str, variant: str, region: str) -> float | None:
    sse = sum(f["pixels"][variant][key][region][0] for f in frames if key in f["pixels"][variant])
    count = sum(f["pixels"][variant][key][region][1] for f in frames if key in f["pixels"][variant])
    return float(np.sqrt(sse / count)) if count else None
