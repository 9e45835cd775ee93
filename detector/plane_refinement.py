"""Step 2b: refine the ground plane by direct alignment of the two views on the ground triangle.

SGBM fits a fronto-parallel surface inside each block and along its smoothing paths, so on the strongly
slanted road it shrinks the disparity's growth with the row (the fitted slope came out about 10 % low)
and its sub-pixel step is biased towards whole pixels. Both bias the plane, and the horizon is an
extrapolation of the plane 100 to 400 rows above the triangle, which multiplies the bias.

The refinement removes the slant before it measures anything: the right view is warped onto the left
through the current plane (:func:`~polarwater_detector.warp.warp_right_to_left`), so that the road's
remaining disparity ``delta`` is small and nearly constant in each block. One Lucas-Kanade step per block
(Lucas and Kanade 1981) measures it on locally contrast-normalised views (which cancels the brightness
difference the polarizers cause)::

    delta_k = sum_k(g (W - L)) / sum_k(g^2),    g = dW/du                                  (1)

with ``W`` the warped right view, ``L`` the left and the sums over block ``k``. A Cauchy fit of
``delta_k`` over the block centres (:func:`~polarwater_detector.ground.cauchy_fit`, each block weighted
by its ``sum g^2``) updates the plane, so blocks of water, cars or kerbs inside the triangle are outliers
of the fit rather than pixels mixed into a block average. A coarse level (both views at half size)
first widens the reach; the fine levels run at full size, where the road texture is.

The alignment is only as good as the texture the two views share. Its sharpness, the median over the
blocks the update fitted (the Cauchy fit's inliers, within ``cauchy_scale_px``; all blocks used when
fewer than ``min_blocks`` are) of ``m_k(1) / m_k(0) - 1`` with ``m_k(s)`` the block's mean squared
misfit ``(W - L)^2`` at ``s`` pixels off the plane (the mean of both sides), separates the cases
measured here (on every block used, before the inliers were chosen: a puddle covering the near road
then dragged the median down to 0.05-0.08 on correct planes, on-road Table I frames 41 and 118): 0.20 to 0.38
on the grained asphalt of 1280x720 renders (4 to 64 spp, denoised), 1.5 undenoised at 256 spp, 0.4 to
10 on the ray-cast test frames, against 0.01 to 0.06 on the earlier, nearly textureless renders and on
a 4 spp 640x360 render, where the misfit is flat and the plane drifted by 100 px of horizon. Views
that share no texture (independent noise) score about 0. On the lead's Table I on-road frames (16 spp)
correct refinements scored 0.09 to 0.22, hence the threshold of 0.08. Below ``min_sharpness`` (or
when the plane would move more than ``max_move_px`` from its start) the fitted plane is kept; SGBM's
plane can be off by 100 px of horizon there, which a 30 px bound leaves to the refinement.
"""

from __future__ import annotations

import dataclasses
import logging
import math
from dataclasses import dataclass

import cv2
import numpy as np
from polarwater_detector.calibration import StereoCalibration
from polarwater_detector.errors import NoGroundError
from polarwater_detector.ground import (
    DEFAULT_PLANE_FIT,
    GroundPlane,
    PlaneFitConfig,
    cauchy_fit,
    fit_ground_plane,
    triangle_box,
    triangle_mask,
)
from polarwater_detector.stereo import REFERENCE_WIDTH_PX, check_stereo_views, contrast_normalized
from polarwater_detector.warp import warp_right_to_left

logger = logging.getLogger(__name__)

REFINE_METHODS = ("none", "blocks")


@dataclass(frozen=True)
class PlaneRefineConfig:
    """Settings of the direct plane refinement.

    Attributes
    ----------
    method : str
        ``"blocks"`` (default): Lucas-Kanade block shifts on the plane-warped views, eq. (1), then a
        robust plane update; ``"none"``: keep the plane fitted to the SGBM disparities.
    apex_row : float
        Apex row of the refinement's triangle, a fraction of the height [-], at least
        ``horizon_margin`` below the starting plane's horizon; its base is the fit triangle's bottom.
        Taller than the SGBM fit's triangle (apex 0.55): the horizon is an extrapolation of the
        plane, and the refinement measures the far, fine-textured road that SGBM cannot. On the
        budget drive (36 frames at 16, 64 and 256 spp, the 7 m puddle filling up to 44 % of the fit
        triangle) the horizon error went from median 2.0 / 95th percentile 12.6 / max 24 px with the
        fit triangle to 0.7 / 1.7 / 1.9 px with 0.47 (0.45: 0.65 / 1.7 / 2.2; 0.50: 0.66 / 2.4 / 4.7).
    base : tuple of float
        Left and right ends of the refinement triangle's base, fractions of the width [-].
    horizon_margin : float
        Least distance of the apex below the starting plane's horizon, a fraction of the height [-].
    block_px : tuple of int
        Block height and width [px, full resolution].
    coarse_iterations : int
        Updates on the half-size views first (each block covers the same scene area) [-].
    iterations : int
        Most updates at full size [-]; they stop earlier once an update moves the plane by less than
        ``tol_px`` everywhere in the triangle.
    tol_px : float
        Convergence threshold on the plane's change at the triangle's corners [px].
    row_step : int
        Use every ``row_step``-th row of the triangle (2 halves the work; the shifts are horizontal,
        so the rows left out change nothing but the number of samples) [-].
    normalize_sigma_px : float
        Gaussian window of the local contrast normalisation [px at a 320 px wide image, scaled with
        the width] (as :attr:`~polarwater_detector.stereo.StereoConfig.normalize_sigma_px`); no
        pre-smoothing, which would erase the road's fine texture. 0: align the grey views as they are.
    min_texture : float
        Least mean squared gradient ``sum g^2 / n`` of a block on the normalised views [-].
    max_shift_px : float
        Blocks whose shift (1) is larger are left out of the update [px].
    cauchy_scale_px : float
        Cauchy scale of the plane update over the block shifts [px].
    min_blocks : int
        Fewest usable blocks for an update; with fewer, the plane is kept as it is.
    min_correlation : float
        After the updates have converged, they are run again on the blocks whose views correlate at
        least this much (normalised cross-correlation after the warp by the converged plane) [-];
        -1 skips that pass. Water decorrelates the polarised views (the left one passes its
        reflection, the right one blocks much of it), so its blocks drop out. On the budget drive
        (12 frames, 64 spp, the 7 m puddle filling 8 to 44 % of the triangle) the horizon error's
        95th percentile fell from 10.7 to 9.8 px and its median rose from 2.6 to 2.9 px; on the
        first 10 frames the 95th percentile fell from 6.9 to 4.9 px. (Gating from the start would
        also drop road blocks that are still misaligned by a pixel or more.)
    min_sharpness : float
        Least sharpness (relative rise of the blocks' misfit one pixel off the plane, module notes)
        at full size [-]; below it the refinement is not trusted and the fitted plane is kept.
    max_move_px : float
        The refined plane may differ from the start by this much at the fit triangle's corners [px];
        beyond it the fitted plane is kept (the sharpness guard is the one against drift).
    rounds : int
        Times the whole refinement runs, each round from the previous round's plane and on the
        triangle that plane gives (its apex follows the horizon, ``horizon_margin``) [-]. One round's
        result still depends on where it started: on 8 Table I on-road test frames (1280x720, 16 spp)
        the planes refined from the full-size and the quarter-size SGBM seeds differed by up to
        1.6 px of horizon after one round and by at most 0.02 px after two. So the plane is a
        property of the views, not of the seed, and a cheaper seed gives the same plane.
    """

    method: str = "blocks"
    apex_row: float = 0.47
    base: tuple[float, float] = (0.05, 0.95)
    horizon_margin: float = 0.05
    block_px: tuple[int, int] = (16, 32)
    coarse_iterations: int = 1
    iterations: int = 6
    tol_px: float = 0.02
    row_step: int = 2
    normalize_sigma_px: float = 8.0
    min_texture: float = 1e-3
    max_shift_px: float = 1.5
    cauchy_scale_px: float = 0.2
    min_blocks: int = 12
    min_correlation: float = 0.5
    min_sharpness: float = 0.08
    max_move_px: float = 30.0
    rounds: int = 2

    def __post_init__(self) -> None:
        if not 0 <= self.apex_row < 1 or not 0 <= self.base[0] < self.base[1] <= 1 or self.horizon_margin < 0:
            raise ValueError(f"invalid refinement triangle (apex_row, base, horizon_margin) in {self}")
        if self.method not in REFINE_METHODS:
            raise ValueError(f"method must be one of {', '.join(REFINE_METHODS)}, got {self.method!r}")
        height, width = self.block_px
        if height < 2 or width < 2 or height % max(self.row_step, 1):
            raise ValueError(
                f"block_px must be at least 2x2 and its height a multiple of row_step, got {self.block_px}"
            )
        if (
            min(self.coarse_iterations, self.iterations) < 0
            or self.row_step < 1
            or self.min_blocks < 3
            or self.rounds < 1
        ):
            raise ValueError(f"invalid iteration counts, rounds, row_step or min_blocks in {self}")
        if (
            min(self.max_shift_px, self.cauchy_scale_px, self.tol_px) <= 0
            or min(self.min_texture, self.normalize_sigma_px) < 0
        ):
            raise ValueError(f"scales must be positive and min_texture >= 0 in {self}")


DEFAULT_PLANE_REFINE = PlaneRefineConfig()
"""The default refinement settings."""


def refine_ground_plane(
    left: np.ndarray,
    right: np.ndarray,
    plane: GroundPlane,
    config: PlaneRefineConfig = DEFAULT_PLANE_REFINE,
    region: PlaneFitConfig = DEFAULT_PLANE_FIT,
    allowed: np.ndarray | None = None,
) -> GroundPlane:
    """Refine a ground disparity plane by aligning the views block by block on the ground triangle.

    Parameters
    ----------
    left, right : numpy.ndarray
        Rectified views, ``(H, W, 3)`` BGR uint8 of equal shape.
    plane : GroundPlane
        Starting plane [px] (from :func:`~polarwater_detector.ground.fit_ground_plane`); it must be
        within about one pixel of disparity in the triangle's lower half (two with the coarse level).
    config : PlaneRefineConfig
        Refinement settings.
    region : PlaneFitConfig
        Its triangle is the region aligned.
    allowed : numpy.ndarray, optional
        Boolean ``(H, W)`` mask; only blocks whose corners it holds are used (the geometry study
        passes the true road, to measure what other surfaces in the triangle cost).

    Returns
    -------
    GroundPlane
        The refined plane (``inlier_fraction``: fraction of the blocks used within the Cauchy
        scale); ``plane`` itself when ``config.method`` is ``"none"``, when the triangle holds fewer
        than ``min_blocks`` textured blocks (views narrower than about 500 px), or when the
        refinement is not trusted (``min_sharpness``, ``max_move_px``; logged at debug level).

    Raises
    ------
    ValueError
        If the views differ in shape or are not colour uint8 images.
    """
    check_stereo_views(left, right)
    if config.method == "none":
        return plane
    shape = (left.shape[0], left.shape[1])
    if allowed is not None and allowed.shape != shape:
        raise ValueError(f"allowed must be a {shape} mask, got {allowed.shape}")
    corners = _triangle_corners(shape, region)  # the move bound holds on the fit triangle
    current = plane
    built: dict[tuple[PlaneFitConfig, int], list[_Level]] = {}  # a later round on the same box reuses it
    for number in range(config.rounds):
        aligned = _refinement_region(shape, current, config, region)
        levels = _levels(left, right, current, config, aligned, allowed, built)
        if not levels:
            break
        refined, sharpness = _iterate(levels, current, shape, _triangle_corners(shape, aligned), config)
        moved = float(np.abs(_plane_at(refined, corners) - _plane_at(plane, corners)).max())
        if not sharpness >= config.min_sharpness or moved > config.max_move_px:
            logger.debug(
                "plane refinement round %d not trusted (sharpness %.3f, moved %.2f px): %s plane kept",
                number + 1,
                sharpness,
                moved,
                "the fitted" if number == 0 else "the previous round's",
            )
            break
        current = refined
    return current


def refine_or_reseed(
    left: np.ndarray,
    right: np.ndarray,
    disparity: np.ndarray,
    fitted: GroundPlane,
    config: PlaneRefineConfig = DEFAULT_PLANE_REFINE,
    region: PlaneFitConfig = DEFAULT_PLANE_FIT,
    fallback: PlaneFitConfig | None = None,
    calib: StereoCalibration | None = None,
    seed: int = 0,
    allowed: np.ndarray | None = None,
) -> GroundPlane:
    """Refine an SGBM fit; when the refinement declines it, refit on ``fallback``'s points and refine that.

    Parameters
    ----------
    left, right, config, region, allowed
        As in :func:`refine_ground_plane`.
    disparity : numpy.ndarray
        ``(H, W)`` disparity [px] ``fitted`` was fitted to, NaN where invalid.
    fitted : GroundPlane
        Its fit on ``region``'s triangle (:func:`~polarwater_detector.ground.fit_ground_plane`).
    fallback : PlaneFitConfig, optional
        Region of the second fit (the far road,
        :data:`~polarwater_detector.config.FAR_ROAD`); None: no second try.
    calib, seed
        As in :func:`~polarwater_detector.ground.fit_ground_plane`.

    Returns
    -------
    GroundPlane
        The refined plane from the first seed the refinement trusts; ``fitted`` when it trusts none
        (or the second fit finds no ground).
    """
    plane = refine_ground_plane(left, right, fitted, config, region, allowed)
    if plane is not fitted or fallback is None:
        return plane
    try:
        second = fit_ground_plane(disparity, fallback, seed=seed, calib=calib)
    except NoGroundError:
        return fitted
    again = refine_ground_plane(left, right, second, config, region, allowed)
    return fitted if again is second else again


def _refinement_region(
    shape: tuple[int, int], plane: GroundPlane, config: PlaneRefineConfig, fit: PlaneFitConfig
) -> PlaneFitConfig:
    """The fit triangle with the refinement's apex row (kept below the plane's horizon) and base."""
    centre = fit.apex[0] * (shape[1] - 1)
    horizon = -(plane.a * centre + plane.c) / plane.b if plane.b > 0 else 0.0
    apex = max(config.apex_row, horizon / (shape[0] - 1) + config.horizon_margin)
    apex = min(apex, fit.bottom - 0.05)
    return dataclasses.replace(fit, apex=(fit.apex[0], apex), base=config.base)


def _levels(
    left: np.ndarray,
    right: np.ndarray,
    plane: GroundPlane,
    config: PlaneRefineConfig,
    region: PlaneFitConfig,
    allowed: np.ndarray | None,
    built: dict[tuple[PlaneFitConfig, int], list[_Level]] | None = None,
) -> list[_Level]:
    """The updates to run, in order: the coarse level's, then the full-size level's (empty: no room).

    ``built`` holds the levels already made for this pair of views, by region and first column.
    """
    shape = (left.shape[0], left.shape[1])
    rows, cols = triangle_box(shape, region)
    if rows.stop - rows.start < 2 * config.block_px[0]:
        return []
    # the right view is sampled up to the plane's disparity left of each left pixel: widen the box
    base = [(cols.start, rows.stop - 1.0), (cols.stop - 1.0, rows.stop - 1.0)]
    reach = max(plane.a * u + plane.b * v + plane.c for u, v in base) + 2 * config.max_shift_px + 2
    box = _Box(rows.start, max(cols.start - max(math.ceil(reach), 0), 0), config.row_step)
    if built is not None and (region, box.col0) in built:
        return built[region, box.col0]
    cols = slice(box.col0, cols.stop)
    triangle = triangle_mask(shape, region, rows, cols)
    if allowed is not None:
        triangle &= allowed[rows, cols]
    views = [_normalized_band(view, rows, cols, config) for view in (left, right)]
    levels = [_Level.build(views, 1.0, box, triangle, config)] * config.iterations
    if config.coarse_iterations:
        coarse = [cv2.resize(v, None, fx=0.5, fy=0.5, interpolation=cv2.INTER_AREA) for v in views]
        levels = [_Level.build(coarse, 0.5, box, triangle, config)] * config.coarse_iterations + levels
    if built is not None:
        built[region, box.col0] = levels
    return levels


def _iterate(
    levels: list[_Level],
    plane: GroundPlane,
    shape: tuple[int, int],
    corners: np.ndarray,
    config: PlaneRefineConfig,
) -> tuple[GroundPlane, float]:
    """Run the updates until one moves the plane by less than ``tol_px``, then the correlation-gated pass.

    Returns the plane and the sharpness, measured at the first full-size update of the last pass (with
    the gated pass, at the plane the first pass converged to).
    """
    sharpness = np.nan
    passes = [(levels, False, config.coarse_iterations)]
    if config.min_correlation > -1:
        passes.append((levels[config.coarse_iterations :], True, 0))
    for number, (pass_levels, gated, first) in enumerate(passes):
        for index, level in enumerate(pass_levels):
            first_fine = number == len(passes) - 1 and index == first
            step = level.update(plane, shape, config, measure_sharpness=first_fine, gated=gated)
            if step is None:
                break
            update, level_sharpness = step
            if first_fine:
                sharpness = level_sharpness
            change = np.abs(_plane_at(update, corners) - _plane_at(plane, corners)).max()
            plane = update
            if level.scale == 1.0 and change < config.tol_px:
                break
    return plane, sharpness


def _triangle_corners(shape: tuple[int, int], region: PlaneFitConfig) -> np.ndarray:
    """``(3, 2)`` apex and base corners ``(u, v)`` of the triangle [px]."""
    last_u, last_v = shape[1] - 1.0, shape[0] - 1.0
    return np.array(
        [
            [region.apex[0] * last_u, region.apex[1] * last_v],
            [region.base[0] * last_u, region.bottom * last_v],
            [region.base[1] * last_u, region.bottom * last_v],
        ]
    )


def _plane_at(plane: GroundPlane, points: np.ndarray) -> np.ndarray:
    """Plane disparity [px] at ``(N, 2)`` points ``(u, v)`` [px]."""
    result: np.ndarray = plane.a * points[:, 0] + plane.b * points[:, 1] + plane.c
    return result


def _normalized_band(view: np.ndarray, rows: slice, cols: slice, config: PlaneRefineConfig) -> np.ndarray:
    """Float32 contrast-normalised grey ``view[rows, cols]``, every ``row_step``-th row.

    The normalisation runs with a margin of half a window above and below.
    """
    sigma = config.normalize_sigma_px * view.shape[1] / REFERENCE_WIDTH_PX
    step = config.row_step
    margin = step * math.ceil(sigma / (2 * step))
    start, stop = max(rows.start - margin, rows.start % step), min(rows.stop + margin, view.shape[0])
    grey = cv2.cvtColor(view[start:stop:step, cols], cv2.COLOR_BGR2GRAY)
    if sigma == 0:
        band: np.ndarray = grey.astype(np.float32) / 32.0  # about the normalised views' contrast
    else:
        band = contrast_normalized(grey, 0.0, sigma, coarse=True, row_step=step)
    first = (rows.start - start) // step
    return band[first : first + len(range(rows.start, rows.stop, step))]


@dataclass(frozen=True)
class _Box:
    """Where the pixel grid of a level lies in the view: rows ``row0 + k row_step``, columns from ``col0``.

    A level at ``scale`` (1 or 0.5, the latter made with ``INTER_AREA``) has its pixel ``(x, y)`` at
    ``u = col0 + (x + 0.5) / scale - 0.5`` and ``v = row0 + row_step ((y + 0.5) / scale - 0.5)``.
    """

    row0: int
    col0: int
    row_step: int

    def to_view(self, x: np.ndarray, y: np.ndarray, scale: float) -> tuple[np.ndarray, np.ndarray]:
        """View coordinates ``(u, v)`` [px] of level pixels ``(x, y)``."""
        return self.col0 + (x + 0.5) / scale - 0.5, self.row0 + self.row_step * ((y + 0.5) / scale - 0.5)

    def plane_in_level(self, plane: GroundPlane, scale: float) -> GroundPlane:
        """The disparity plane in a level's pixels and units, ``scale d(u(x, y), v(x, y))``."""
        half = 0.5 - 0.5 * scale
        return GroundPlane(
            a=plane.a,
            b=plane.b * self.row_step,
            c=scale * plane.c
            + plane.a * (scale * self.col0 + half)
            + plane.b * (scale * self.row0 + self.row_step * half),
        )


@dataclass(frozen=True)
class _Level:
    """The normalised views at one scale and their block grid."""

    views: list[np.ndarray]
    scale: float
    box: _Box
    block: tuple[int, int]  # rows, columns of a block [level px]
    inside: np.ndarray  # blocks whose four corners lie in the triangle
    centres: tuple[np.ndarray, np.ndarray]  # view (u, v) of the block centres along each axis [px]

    @classmethod
    def build(
        cls, views: list[np.ndarray], scale: float, box: _Box, triangle: np.ndarray, config: PlaneRefineConfig
    ) -> _Level:
        block_h = max(2, round(config.block_px[0] * scale / box.row_step))
        block_w = max(2, round(config.block_px[1] * scale))
        n_rows, n_cols = views[0].shape[0] // block_h, views[0].shape[1] // block_w
        first_x, first_y = np.arange(n_cols) * block_w, np.arange(n_rows) * block_h
        inside = np.ones((n_rows, n_cols), dtype=bool)
        for dy in (0, block_h - 1):
            for dx in (0, block_w - 1):
                u, v = box.to_view(first_x + dx, first_y + dy, scale)
                u_index = np.clip(np.rint(u).astype(int) - box.col0, 0, triangle.shape[1] - 1)
                v_index = np.clip(np.rint(v).astype(int) - box.row0, 0, triangle.shape[0] - 1)
                inside &= triangle[v_index[:, None], u_index[None, :]]
        centres = box.to_view(first_x + (block_w - 1) / 2, first_y + (block_h - 1) / 2, scale)
        return cls(views, scale, box, (block_h, block_w), inside, centres)

    def update(
        self,
        plane: GroundPlane,
        shape: tuple[int, int],
        config: PlaneRefineConfig,
        measure_sharpness: bool = False,
        gated: bool = False,
    ) -> tuple[GroundPlane, float] | None:
        """One plane update from the block shifts (1), and the sharpness at ``plane`` if asked (else NaN).

        None when too few blocks are usable.
        """
        left, right = self.views
        (n_rows, n_cols), (block_h, block_w) = self.inside.shape, self.block
        crop = np.s_[: n_rows * block_h, : n_cols * block_w]
        warped = warp_right_to_left(right[crop], self.box.plane_in_level(plane, self.scale))
        error = cv2.subtract(warped, left[crop])
        gradient = cv2.Sobel(warped, cv2.CV_32F, 1, 0, ksize=1, scale=0.5)
        grid = (n_cols, n_rows)
        texture = cv2.resize(cv2.multiply(gradient, gradient), grid, interpolation=cv2.INTER_AREA)
        push = cv2.resize(cv2.multiply(gradient, error), grid, interpolation=cv2.INTER_AREA)
        textured = self.inside & (texture > config.min_texture)
        if gated:
            textured &= _block_correlation(warped, left[crop], grid) >= config.min_correlation
        shift = np.zeros(push.shape, dtype=np.float64)
        np.divide(push, texture * self.scale, out=shift, where=textured)  # -> view disparity [px]
        usable = textured & (np.abs(shift) <= config.max_shift_px)
        if usable.sum() < config.min_blocks:
            return None
        v_index, u_index = np.nonzero(usable)
        u, v = self.centres[0][u_index], self.centres[1][v_index]
        su, sv = shape[1] / 2.0, shape[0] / 2.0
        design = np.column_stack([u / su - 1.0, v / sv - 1.0, np.ones_like(u)])
        weight = np.sqrt(texture[usable] / texture[usable].mean()).astype(np.float64)
        target = shift[usable].astype(np.float64)
        delta = cauchy_fit(
            design * weight[:, None], target * weight, config.cauchy_scale_px, iterations=10, tol=1e-6
        )
        if delta is None:
            return None
        du, dv, d0 = delta
        residual = design @ delta - target
        refined = GroundPlane(
            a=plane.a + du / su,
            b=plane.b + dv / sv,
            c=plane.c + d0 - du - dv,
            inlier_fraction=float(np.mean(np.abs(residual) <= config.cauchy_scale_px)),
        )
        sharpness = np.nan
        if measure_sharpness:  # on the blocks the update fitted (its inliers): the road, not the water
            inliers = np.zeros_like(usable)
            inliers[v_index, u_index] = np.abs(residual) <= config.cauchy_scale_px
            measured = inliers if inliers.sum() >= config.min_blocks else usable
            sharpness = _sharpness(warped, left[crop], error, grid, measured)
        return refined, sharpness


def _block_correlation(warped: np.ndarray, left: np.ndarray, grid: tuple[int, int]) -> np.ndarray:
    """Normalised cross-correlation of the two views in every block of a ``grid`` (columns, rows) [-]."""

    def mean(values: np.ndarray) -> np.ndarray:
        means: np.ndarray = cv2.resize(values, grid, interpolation=cv2.INTER_AREA)
        return means

    mw, ml = mean(warped), mean(left)
    cov = mean(cv2.multiply(warped, left)) - mw * ml
    var_w = mean(cv2.multiply(warped, warped)) - mw * mw
    var_l = mean(cv2.multiply(left, left)) - ml * ml
    correlation: np.ndarray = cov / np.sqrt(np.maximum(var_w * var_l, 1e-12))
    return correlation


def _sharpness(
    warped: np.ndarray, left: np.ndarray, error: np.ndarray, grid: tuple[int, int], usable: np.ndarray
) -> float:
    """Median over the ``usable`` blocks of ``m(1) / m(0) - 1`` (module notes): the misfit one pixel off."""

    def block_means(values: np.ndarray) -> np.ndarray:
        means: np.ndarray = cv2.resize(values, grid, interpolation=cv2.INTER_AREA)
        return means

    on_plane = block_means(cv2.multiply(error, error))
    off = np.zeros_like(error)
    for shifted in (warped[:, :-2], warped[:, 2:]):  # W(u - 1) and W(u + 1) against L(u)
        miss = cv2.subtract(shifted, left[:, 1:-1])
        off[:, 1:-1] += 0.5 * cv2.multiply(miss, miss)
    off[:, [0, -1]] = off[:, [1, -2]]
    rise = block_means(off)[usable] / np.maximum(on_plane[usable], 1e-12)
    return float(np.median(rise)) - 1.0
