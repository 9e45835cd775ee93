"""Step 1: semi-global block matching disparity (OpenCV ``StereoSGBM``, Hirschmueller 2008)."""

from __future__ import annotations

import math
from dataclasses import dataclass

import cv2
import numpy as np

REFERENCE_WIDTH_PX = 320.0
"""View width [px] at which the pixel-sized smoothing scales of :class:`StereoConfig` are given."""


@dataclass(frozen=True)
class StereoConfig:
    """SGBM parameters.

    Attributes
    ----------
    scale : float or None
        Resolution factor at which SGBM runs (0.5 = half size). None (default) picks
        ``min(1, max_width_px / W)``: full size below ``max_width_px``, where road
        disparities are only a few pixels and any reduction costs accuracy.
    max_width_px : float
        Widest image SGBM runs on when ``scale`` is None [px].
    max_disparity_px : float
        Largest disparity searched, at full resolution [px] (64 px = 1.3 m at f 720, B 0.12 m).
    block_size : int
        Matching block side [px, SGBM resolution], odd; large blocks average sensor /
        Monte-Carlo noise on the weakly textured road.
    uniqueness_ratio : int
        Margin [%] by which the best cost must beat the second best.
    speckle_window : int
        Largest speckle region removed [px]; 0 (default) disables the filter, which at low
        resolution mostly deletes correct road disparities that the robust plane fit can use.
    speckle_range : int
        Disparity variation inside a speckle [px].
    smooth_sigma_px : float
        Std of the Gaussian pre-smoothing of each grey view [px at a 320 px wide SGBM
        image, scaled with the width]; suppresses pixel noise that SGBM would match. 0 disables.
    normalize_sigma_px : float
        Std of the Gaussian window of the local contrast normalisation [px at 320 px wide,
        scaled]: each view becomes ``(g - mean) / std`` over this window, which cancels the
        brightness and contrast difference the two polarizers cause. 0 disables.
    """

    scale: float | None = None
    max_width_px: float = 800.0
    max_disparity_px: float = 64.0
    block_size: int = 11
    uniqueness_ratio: int = 5
    speckle_window: int = 0
    speckle_range: int = 2
    smooth_sigma_px: float = 1.0
    normalize_sigma_px: float = 8.0

    def __post_init__(self) -> None:
        if self.scale is not None and not 0 < self.scale <= 1:
            raise ValueError(f"scale must be in (0, 1] or None, got {self.scale}")
        if self.max_width_px <= 0 or self.max_disparity_px <= 0:
            raise ValueError(
                "max_width_px and max_disparity_px must be positive, "
                f"got {self.max_width_px}, {self.max_disparity_px}"
            )
        if self.block_size < 1 or self.block_size % 2 == 0:
            raise ValueError(f"block_size must be a positive odd integer, got {self.block_size}")
        if self.smooth_sigma_px < 0 or self.normalize_sigma_px < 0:
            raise ValueError(
                f"smoothing scales must be >= 0, got {self.smooth_sigma_px}, {self.normalize_sigma_px}"
            )

    def scale_for(self, width: int) -> float:
        """SGBM resolution factor for views ``width`` pixels wide."""
        return self.scale if self.scale is not None else min(1.0, self.max_width_px / width)


def contrast_normalized(
    grey: np.ndarray,
    smooth_sigma_px: float,
    normalize_sigma_px: float,
    coarse: bool = False,
    row_step: int = 1,
) -> np.ndarray:
    """Locally contrast-normalised grey view ``(g - mean) / (std + 0.5)``, float32.

    Parameters
    ----------
    grey : numpy.ndarray
        ``(H, W)`` grey view (uint8 or float) [grey levels].
    smooth_sigma_px, normalize_sigma_px : float
        Gaussian pre-smoothing and normalisation window stds [px, this image]; 0 disables the
        smoothing; the window must be positive.
    coarse : bool
        Compute the local mean and std on a copy reduced by the largest power of two up to
        ``normalize_sigma_px / 4`` and interpolate them back (a few times faster for wide windows;
        both are smooth on that scale).
    row_step : int
        ``grey`` holds every ``row_step``-th row of the view (with ``coarse`` only): the window is
        ``normalize_sigma_px / row_step`` rows tall.

    Returns
    -------
    numpy.ndarray
        ``(H, W)`` float32 [-]; the 0.5 grey-level floor of the std keeps flat regions flat instead
        of amplifying their noise.

    Raises
    ------
    ValueError
        If ``normalize_sigma_px`` is not positive, ``smooth_sigma_px`` is negative or ``row_step``
        is not 1 without ``coarse``.
    """
    if normalize_sigma_px <= 0 or smooth_sigma_px < 0 or row_step < 1 or (row_step > 1 and not coarse):
        raise ValueError(
            "need normalize_sigma_px > 0, smooth_sigma_px >= 0 and row_step >= 1 (> 1 with coarse only), "
            f"got {normalize_sigma_px}, {smooth_sigma_px}, {row_step}"
        )
    image: np.ndarray = grey.astype(np.float32)
    if smooth_sigma_px > 0:
        image = cv2.GaussianBlur(image, (0, 0), smooth_sigma_px)
    if coarse:
        return _coarse_normalized(image, normalize_sigma_px, row_step)
    detail = image - cv2.GaussianBlur(image, (0, 0), normalize_sigma_px)
    spread = np.sqrt(cv2.GaussianBlur(detail * detail, (0, 0), normalize_sigma_px))
    normalized: np.ndarray = detail / (spread + 0.5)
    return normalized


def _coarse_normalized(image: np.ndarray, sigma_px: float, row_step: int) -> np.ndarray:
    """:func:`contrast_normalized` with the local mean and ``1 / (std + 0.5)`` computed on a reduced copy.

    The image is padded (edge values repeated) to whole multiples of the reduction, which keeps
    OpenCV's area reduction on its fast integer-factor path.
    """
    factor = 2 ** max(int(np.log2(max(sigma_px / 4.0, 1.0))), 0)
    factor_y = max(factor // row_step, 1)
    height, width = image.shape
    padded = (-(-height // factor_y) * factor_y, -(-width // factor) * factor)
    small_size = (padded[1] // factor, padded[0] // factor_y)
    sigma_x, sigma_y = sigma_px / factor, sigma_px / (row_step * factor_y)

    def local_mean(values: np.ndarray) -> np.ndarray:
        values = cv2.copyMakeBorder(
            values, 0, padded[0] - height, 0, padded[1] - width, borderType=cv2.BORDER_REPLICATE
        )
        small = cv2.resize(values, small_size, interpolation=cv2.INTER_AREA)
        blurred = cv2.GaussianBlur(
            small, (0, 0), sigmaX=sigma_x, sigmaY=sigma_y, borderType=cv2.BORDER_REPLICATE
        )
        full: np.ndarray = cv2.resize(blurred, (padded[1], padded[0]), interpolation=cv2.INTER_LINEAR)
        return full[:height, :width]

    detail = cv2.subtract(image, local_mean(image))
    gain = 1.0 / (np.sqrt(np.maximum(local_mean(cv2.multiply(detail, detail)), 0.0)) + 0.5)
    normalized: np.ndarray = cv2.multiply(detail, gain.astype(np.float32))
    return normalized


def normalize_view(grey: np.ndarray, smooth_sigma_px: float, normalize_sigma_px: float) -> np.ndarray:
    """Smoothed, locally contrast-normalised grey view for matching.

    Parameters
    ----------
    grey : numpy.ndarray
        ``(H, W)`` uint8 grey view.
    smooth_sigma_px, normalize_sigma_px : float
        Gaussian pre-smoothing and normalisation window stds [px, this image]; 0 disables each.

    Returns
    -------
    numpy.ndarray
        ``(H, W)`` uint8, ``128 + 32 (g - mean) / (std + 0.5)`` (:func:`contrast_normalized`)
        clipped to 0..255.
    """
    if normalize_sigma_px <= 0:
        image: np.ndarray = grey.astype(np.float32)
        if smooth_sigma_px > 0:
            image = cv2.GaussianBlur(image, (0, 0), smooth_sigma_px)
        return np.clip(np.rint(image), 0, 255).astype(np.uint8)
    normalized = contrast_normalized(grey, smooth_sigma_px, normalize_sigma_px)
    return np.clip(np.rint(128.0 + 32.0 * normalized), 0, 255).astype(np.uint8)


DEFAULT_STEREO = StereoConfig()
"""The default SGBM settings."""


def check_stereo_views(left: np.ndarray, right: np.ndarray) -> None:
    """Refuse a stereo pair that is not two equal-shape HxWx3 uint8 views (``ValueError``)."""
    if left.shape != right.shape or left.ndim != 3 or left.dtype != np.uint8 or right.dtype != np.uint8:
        raise ValueError(
            "views must be equal-shape HxWx3 uint8, "
            f"got {left.shape} {left.dtype} and {right.shape} {right.dtype}"
        )


def compute_disparity(
    left: np.ndarray, right: np.ndarray, config: StereoConfig = DEFAULT_STEREO, rows: slice | None = None
) -> np.ndarray:
    """Left-view disparity map by SGBM (3-way mode) on normalised grey images.

    Parameters
    ----------
    left, right : numpy.ndarray
        Rectified views, ``(H, W, 3)`` BGR uint8 of equal shape.
    config : StereoConfig
        SGBM parameters.
    rows : slice, optional
        Only these rows are needed (the plane-fit region): SGBM runs on them plus a margin of
        twice the normalisation window and one block, and the rest of the map is NaN.

    Returns
    -------
    numpy.ndarray
        ``(H, W)`` float32 disparity [px, full resolution]; NaN where SGBM found no match.

    Raises
    ------
    ValueError
        If the views differ in shape or are not colour uint8 images.
    """
    check_stereo_views(left, right)
    height, width = left.shape[:2]
    scale = config.scale_for(width)
    if rows is not None:
        margin = math.ceil(
            2 * config.normalize_sigma_px * width / REFERENCE_WIDTH_PX + config.block_size / scale
        )
        start, stop = max(rows.start - margin, 0), min(rows.stop + margin, height)
        needed = np.full((height, width), np.nan, dtype=np.float32)
        inner = compute_disparity(left[start:stop], right[start:stop], config)
        needed[rows] = inner[rows.start - start : rows.stop - start]
        return needed
    small = [cv2.cvtColor(view, cv2.COLOR_BGR2GRAY) for view in (left, right)]
    if scale < 1:
        small = [cv2.resize(g, None, fx=scale, fy=scale, interpolation=cv2.INTER_AREA) for g in small]
    pixels = small[0].shape[1] / REFERENCE_WIDTH_PX
    small = [
        normalize_view(g, config.smooth_sigma_px * pixels, config.normalize_sigma_px * pixels) for g in small
    ]
    num_disp = 16 * max(1, math.ceil(config.max_disparity_px * scale / 16))
    matcher = cv2.StereoSGBM.create(
        minDisparity=0,
        numDisparities=num_disp,
        blockSize=config.block_size,
        P1=8 * config.block_size**2,
        P2=32 * config.block_size**2,
        disp12MaxDiff=1,
        uniquenessRatio=config.uniqueness_ratio,
        speckleWindowSize=config.speckle_window,
        speckleRange=config.speckle_range,
        mode=cv2.STEREO_SGBM_MODE_SGBM_3WAY,
    )
    raw = matcher.compute(small[0], small[1])
    disparity: np.ndarray = raw.astype(np.float32) / (16.0 * scale)
    disparity[raw <= 0] = np.nan
    if scale < 1:
        disparity = cv2.resize(disparity, (width, height), interpolation=cv2.INTER_NEAREST)
    return disparity
