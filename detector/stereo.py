"""Step 1: semi-global block matching disparity (OpenCV ``StereoSGBM``, Hirschmueller 2008)."""

from __future__ import annotations

import math
from dataclasses import dataclass

import cv2
import numpy as np


@dataclass(frozen=True)
class StereoConfig:
    """SGBM parameters.

    Attributes
    ----------
    scale : float
        Resolution factor at which SGBM runs (0.5 = half size); the disparity only
        feeds the ground-plane fit, so a reduced resolution suffices.
    max_disparity_px : float
        Largest disparity searched, at full resolution [px] (64 px = 1.3 m at f 720, B 0.12 m).
    block_size : int
        Matching block side [px, reduced resolution], odd.
    uniqueness_ratio : int
        Margin [%] by which the best cost must beat the second best.
    speckle_window : int
        Largest speckle region removed [px]; 0 disables the filter.
    speckle_range : int
        Disparity variation inside a speckle [px].
    """

    scale: float = 0.5
    max_disparity_px: float = 64.0
    block_size: int = 5
    uniqueness_ratio: int = 10
    speckle_window: int = 50
    speckle_range: int = 2

    def __post_init__(self) -> None:
        if not 0 < self.scale <= 1:
            raise ValueError(f"scale must be in (0, 1], got {self.scale}")
        if self.max_disparity_px <= 0:
            raise ValueError(f"max_disparity_px must be positive, got {self.max_disparity_px}")
        if self.block_size < 1 or self.block_size % 2 == 0:
            raise ValueError(f"block_size must be a positive odd integer, got {self.block_size}")


def compute_disparity(left: np.ndarray, right: np.ndarray, config: StereoConfig = StereoConfig()) -> np.ndarray:
    """Left-view disparity map by SGBM (3-way mode) on grey images.

    Parameters
    ----------
    left, right : numpy.ndarray
        Rectified views, ``(H, W, 3)`` BGR uint8 of equal shape.
    config : StereoConfig
        SGBM parameters.

    Returns
    -------
    numpy.ndarray
        ``(H, W)`` float32 disparity [px, full resolution]; NaN where SGBM found no match.

    Raises
    ------
    ValueError
        If the views differ in shape or are not colour uint8 images.
    """
    if left.shape != right.shape or left.ndim != 3 or left.dtype != np.uint8 or right.dtype != np.uint8:
        raise ValueError(f"views must be equal-shape HxWx3 uint8, got {left.shape} {left.dtype} and {right.shape} {right.dtype}")
    height, width = left.shape[:2]
    small = [cv2.cvtColor(view, cv2.COLOR_BGR2GRAY) for view in (left, right)]
    if config.scale < 1:
        small = [cv2.resize(g, None, fx=config.scale, fy=config.scale, interpolation=cv2.INTER_AREA) for g in small]
    num_disp = 16 * max(1, math.ceil(config.max_disparity_px * config.scale / 16))
    channels = 1
    matcher = cv2.StereoSGBM_create(
        minDisparity=0, numDisparities=num_disp, blockSize=config.block_size,
        P1=8 * channels * config.block_size**2, P2=32 * channels * config.block_size**2,
        disp12MaxDiff=1, uniquenessRatio=config.uniqueness_ratio,
        speckleWindowSize=config.speckle_window, speckleRange=config.speckle_range,
        mode=cv2.STEREO_SGBM_MODE_SGBM_3WAY,
    )
    raw = matcher.compute(small[0], small[1])
    disparity = raw.astype(np.float32) / (16.0 * config.scale)
    disparity[raw <= 0] = np.nan
    if config.scale < 1:
        disparity = cv2.resize(disparity, (width, height), interpolation=cv2.INTER_NEAREST)
    return disparity
