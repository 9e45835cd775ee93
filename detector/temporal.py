"""Beyond the paper: tracking the road between frames and accumulating the evidence for water on it.

Ground homography between consecutive frames (:func:`ground_homography`):

1. **Seed** from the fitted ground planes and the expected motion. A previous-frame ground plane
   ``n . X = h`` (unit downward normal ``n``, height ``h``, from its disparity plane) and a forward
   drive of ``s = speed * interval`` along the ground's forward direction ``f`` move ground points by
   ``X' = X - s f``, that is ``H = K (I - s f n^T / h) K^-1`` (the vehicle's one yaw degree of
   freedom is left to the refinement, starting from zero).
2. **Refine** by direct image alignment of the ground: OpenCV's ECC (``cv2.findTransformECC`` with
   ``MOTION_HOMOGRAPHY``, the alignment the dataset's authors used) on the locally
   contrast-normalised left views, coarse to fine, masked to the road ahead (``region``) nearer
   than ``max_distance_m``.
3. **Check**: ECC must converge, reach a correlation of ``min_correlation`` and stay within
   ``max_seed_shift`` (a fraction of the width) of the seed on the ground; otherwise the pair
   counts as a failure and the filter falls back (``fallback``: drop the history, or use the seed).

Accumulation (:class:`TemporalFilter`) happens in world-fixed ground coordinates: the ground plane
as the first frame of a track sees it (its pixel grid, a projective chart of the road that does not
move with the car). Each frame's clipped log-likelihood ratio is resampled into that chart through
the chained homography, added to the discounted chart, and read back into the current view::

    L_t(x) = pi + l_t(x) + decay * A_{t-1}(G_t^-1 x),   A_t(w) = max(l_t(G_t w), -f) + decay * A_{t-1}(w)

with ``l_t`` the ratio clipped to ``[-c, c]``, so the history is resampled once per frame, never warped
frame after frame. Earlier frames count against water by ``f`` (``history_floor``) at most: they saw the
point from farther away, where water is detected less reliably, and should not veto a nearer view.
``L_t`` is the posterior log-odds of water of a road point given the frames that saw it (a log-odds
occupancy grid; ``decay`` discounts the evidence of earlier frames, which is not independent of the
current one). ``pi`` is the prior log-odds ``log(p / (1 - p))`` of the model's training frames
(``prior="model"``; ``p``, the share of water among their ground pixels, is 3 to 5 % on the rendered
drives, ``pi`` about -3 nats). A single frame then needs a ratio above ``-pi`` to count as water, a point
seen in several frames an average ratio of about ``-pi / (1 + decay + ...)``: wet rims and stains, whose
ratio is positive but small frame after frame, stay below it, while water, whose ratio is large, passes.
The single-frame detector keeps the paper's rule (ratio > 1).
"""

from __future__ import annotations

from collections.abc import Hashable
from dataclasses import dataclass
from typing import TYPE_CHECKING

import cv2
import numpy as np
from polarwater_detector.calibration import StereoCalibration
from polarwater_detector.ground import GroundPlane, PlaneFitConfig, ground_triangle
from polarwater_detector.pipeline import Detection, FrameGeometry
from polarwater_detector.stereo import REFERENCE_WIDTH_PX, normalize_view

if TYPE_CHECKING:
    from polarwater_detector.model import WaterModel

FALLBACKS = ("reset", "seed")
PRIORS = ("model", "none")


@dataclass(frozen=True)
class TemporalConfig:
    """Temporal filter settings.

    Attributes
    ----------
    decay : float
        Weight of the accumulated history, in [0, 1) [-]. With the prior, a point seen long enough
        is water when its mean ratio exceeds ``-pi (1 - decay)``. 0.6 and ``history_floor`` 1 were
        chosen by two-fold cross-validation on the training splits of two rendered 1280x720 drives
        (on- and off-road): the largest precision gain whose recall loss stayed within 0.02 in every
        fold (0.4 lost up to 0.022).
    prior : str
        ``"model"`` (default): add the model's prior log-odds of water
        (:attr:`~polarwater_detector.model.WaterModel.prior_log_odds`) to the accumulated ratio, so that
        the filter decides on the posterior; ``"none"``: equal priors (the accumulated ratio alone).
    clip : float
        Per-frame log-likelihood ratio bound [nats].
    history_floor : float
        Earlier frames' ratios count down to ``-history_floor`` at most [nats] (module notes).
    speed_mps : float
        Expected vehicle speed [m/s] (the speedometer's), for the seed.
    frame_interval_s : float
        Time between consecutive processed frames [s] (1 / fps times the frame step of the list).
    ecc_levels : int
        Most pyramid levels of the ECC refinement (each halves the size; none narrower than
        ``ecc_min_width_px``). A coarse level that does not converge leaves the warp to the next.
    ecc_min_width_px : int
        Narrowest pyramid level [px].
    ecc_iterations : int
        ECC iterations per level.
    ecc_eps : float
        ECC convergence threshold on the warp update.
    min_correlation : float
        Smallest enhanced correlation coefficient accepted [-].
    max_seed_shift : float
        Largest displacement of a ground control point between the seed and the refined homography,
        as a fraction of the view width [-] (0.12: 154 px at 1280 px; a seed from a speed 30 % off is
        up to about 65 px wrong there).
    max_distance_m : float
        Ground pixels farther than this (by the plane) are left out of the alignment [m].
    region : str
        Pixels aligned: ``"ground"`` (all below the horizon) or ``"triangle"`` (the road ahead: the
        triangle from the top centre to the bottom corners, which leaves out the verges, kerbs and parked
        cars at the sides).
    normalize : bool
        Align locally contrast-normalised views (see :func:`_alignment_view`).
    fallback : str
        On failure: ``"reset"`` (drop the history; default) or ``"seed"`` (use the seed homography).
    history : int
        Earlier frames used when a split list names none (neighbours in the video folder).
    """

    decay: float = 0.6
    prior: str = "model"
    clip: float = 8.0
    history_floor: float = 1.0
    speed_mps: float = 8.0
    frame_interval_s: float = 1.0 / 15.0
    ecc_levels: int = 3
    ecc_min_width_px: int = 300
    ecc_iterations: int = 60
    ecc_eps: float = 1e-5
    min_correlation: float = 0.6
    max_seed_shift: float = 0.12
    max_distance_m: float = 25.0
    region: str = "triangle"
    normalize: bool = True
    fallback: str = "reset"
    history: int = 2

    def __post_init__(self) -> None:
        if not 0 <= self.decay < 1:
            raise ValueError(f"decay must be in [0, 1), got {self.decay}")
        if self.region not in ("ground", "triangle"):
            raise ValueError(f"region must be 'ground' or 'triangle', got {self.region!r}")
        if self.prior not in PRIORS:
            raise ValueError(f"prior must be one of {', '.join(PRIORS)}, got {self.prior!r}")
        if self.fallback not in FALLBACKS:
            raise ValueError(f"fallback must be one of {', '.join(FALLBACKS)}, got {self.fallback!r}")
        if (
            self.clip <= 0
            or self.history_floor < 0
            or self.speed_mps < 0
            or self.frame_interval_s <= 0
            or self.ecc_levels < 1
            or self.ecc_iterations < 1
            or not 0 <= self.min_correlation <= 1
            or self.max_seed_shift <= 0
            or self.max_distance_m <= 0
            or self.history < 0
        ):
            raise ValueError(f"invalid temporal settings {self}")

    @property
    def step_m(self) -> float:
        """Expected forward motion between consecutive frames [m]."""
        return self.speed_mps * self.frame_interval_s


DEFAULT_TEMPORAL = TemporalConfig()
"""The default temporal settings."""


def ground_normal_height(plane: GroundPlane, calib: StereoCalibration) -> tuple[np.ndarray, float]:
    """Unit downward ground normal (camera frame) and camera height [m] of a disparity plane.

    ``K^T (a, b, c) = (f B / h) n`` (see :mod:`polarwater_detector.geometry`).
    """
    scaled = calib.matrix().T @ np.array([plane.a, plane.b, plane.c])
    norm = float(np.linalg.norm(scaled))
    return scaled / norm, calib.fx * calib.baseline_m / norm


def motion_homography(
    plane: GroundPlane, calib: StereoCalibration, step_m: float, yaw_rad: float = 0.0
) -> np.ndarray:
    """Ground homography (previous pixels -> current pixels) of a forward drive of ``step_m`` [m].

    ``H = K R (I - s f n^T / h) K^-1`` with the previous frame's ground normal ``n`` and height ``h``
    (from ``plane``), ``f`` the camera's forward axis projected on the ground and ``R`` a yaw of
    ``yaw_rad`` about the ground normal.
    """
    n, h = ground_normal_height(plane, calib)
    forward = np.array([0.0, 0.0, 1.0]) - n[2] * n
    forward /= np.linalg.norm(forward)
    k = calib.matrix()
    rotation = cv2.Rodrigues(n * yaw_rad)[0]
    motion = rotation @ (np.eye(3) - step_m * np.outer(forward, n) / h)
    homography = k @ motion @ np.linalg.inv(k)
    return homography / homography[2, 2]


def _alignment_view(left: np.ndarray, config: TemporalConfig) -> np.ndarray:
    """Grey left view for ECC: locally contrast-normalised (as for SGBM) unless ``config.normalize`` is off.

    The normalisation removes the slow shading of the road, which barely changes as the car drives
    and would otherwise dominate the correlation, and keeps the texture that moves with the ground.
    """
    grey = cv2.cvtColor(left, cv2.COLOR_BGR2GRAY)
    if not config.normalize:
        return grey.astype(np.float32)
    pixels = grey.shape[1] / REFERENCE_WIDTH_PX
    return normalize_view(grey, 1.0 * pixels, 8.0 * pixels).astype(np.float32)


def _alignment_mask(
    geometry: FrameGeometry, calib: StereoCalibration, max_distance_m: float, region: str = "ground"
) -> np.ndarray:
    depth = geometry.plane.depth(geometry.shape, calib.fx, calib.baseline_m)
    with np.errstate(invalid="ignore"):
        mask = geometry.ground & (depth < max_distance_m)
    if region == "triangle":
        mask &= ground_triangle(geometry.shape, PlaneFitConfig(apex=(0.5, 0.0), base=(0.0, 1.0), bottom=1.0))
    return mask


def _apply(homography: np.ndarray, points: np.ndarray) -> np.ndarray:
    p = np.c_[points, np.ones(len(points))] @ homography.T
    return p[:, :2] / p[:, 2:]


def _control_points(mask: np.ndarray) -> np.ndarray:
    v, u = np.nonzero(mask[::16, ::16])
    return np.c_[u * 16.0, v * 16.0] if u.size else np.zeros((0, 2))


@dataclass(frozen=True)
class HomographyResult:
    """Outcome of :func:`ground_homography`.

    Attributes
    ----------
    homography : numpy.ndarray or None
        Previous -> current pixel homography of the ground; None when alignment failed and the
        fallback is ``"reset"``.
    seed : numpy.ndarray
        The seed from the planes and the expected motion.
    refined : bool
        True when ECC succeeded and passed the checks.
    correlation : float
        ECC's enhanced correlation coefficient (NaN when it did not converge).
    reason : str
        Why the alignment failed, else ``""``.
    """

    homography: np.ndarray | None
    seed: np.ndarray
    refined: bool
    correlation: float
    reason: str = ""


def ground_homography(
    previous: FrameGeometry,
    current: FrameGeometry,
    calib: StereoCalibration,
    config: TemporalConfig = DEFAULT_TEMPORAL,
) -> HomographyResult:
    """Seeded, ECC-refined ground homography from the previous left view to the current one.

    Parameters
    ----------
    previous, current : FrameGeometry
        Consecutive processed frames.
    calib : StereoCalibration
        Their calibration.
    config : TemporalConfig
        Expected motion, ECC and acceptance settings.

    Returns
    -------
    HomographyResult
    """
    if previous.shape != current.shape:
        raise ValueError(f"frames differ in size: {previous.shape} and {current.shape}")
    seed = motion_homography(previous.plane, calib, config.step_m)
    template, moving = (_alignment_view(g.left, config) for g in (current, previous))
    mask = _alignment_mask(current, calib, config.max_distance_m, config.region)
    if mask.sum() < 500:
        return _failed(seed, config, np.nan, "too little ground to align")
    # ECC estimates W with moving(W x) ~ template(x): W maps current pixels to previous ones
    warp = np.linalg.inv(seed)
    warp = (warp / warp[2, 2]).astype(np.float32)
    criteria = (cv2.TERM_CRITERIA_EPS | cv2.TERM_CRITERIA_COUNT, config.ecc_iterations, config.ecc_eps)
    correlation = np.nan
    levels = max(
        1, min(config.ecc_levels, 1 + int(np.log2(max(template.shape[1] / config.ecc_min_width_px, 1))))
    )
    for level in range(levels - 1, -1, -1):
        factor = 0.5**level
        scale = np.diag([factor, factor, 1.0]).astype(np.float32)
        small = [
            cv2.resize(img, None, fx=factor, fy=factor, interpolation=cv2.INTER_AREA)
            for img in (template, moving)
        ]
        small_mask = cv2.resize(mask.astype(np.uint8), small[0].shape[::-1], interpolation=cv2.INTER_NEAREST)
        level_warp = (scale @ warp @ np.linalg.inv(scale)).astype(np.float32)
        try:
            correlation, level_warp = cv2.findTransformECC(
                small[0], small[1], level_warp, cv2.MOTION_HOMOGRAPHY, criteria, small_mask, 5
            )
        except cv2.error as exc:
            if level > 0:
                continue  # the finer levels start from the warp so far
            message = str(exc).strip().splitlines()[-1] if str(exc).strip() else "error"
            return _failed(seed, config, np.nan, f"ECC did not converge ({message[-60:]})")
        warp = np.linalg.inv(scale) @ level_warp @ scale
    refined = np.linalg.inv(warp)
    refined /= refined[2, 2]
    if not np.all(np.isfinite(refined)):
        return _failed(seed, config, correlation, "ECC returned a singular warp")
    if correlation < config.min_correlation:
        return _failed(seed, config, correlation, f"correlation {correlation:.2f} < {config.min_correlation}")
    points = _control_points(_alignment_mask(previous, calib, config.max_distance_m, config.region))
    shift = (
        float(np.max(np.linalg.norm(_apply(refined, points) - _apply(seed, points), axis=1)))
        if len(points)
        else 0.0
    )
    if shift > config.max_seed_shift * current.shape[1]:
        return _failed(seed, config, correlation, f"refinement moved {shift:.0f} px from the seed")
    return HomographyResult(refined, seed, True, float(correlation))


def _failed(seed: np.ndarray, config: TemporalConfig, correlation: float, reason: str) -> HomographyResult:
    return HomographyResult(
        seed if config.fallback == "seed" else None, seed, False, float(correlation), reason
    )


def filter_prior(model: WaterModel | None, config: TemporalConfig = DEFAULT_TEMPORAL) -> float:
    """Prior log-odds of water [nats] the filter adds: the model's with ``prior="model"``, else 0."""
    return model.prior_log_odds if model is not None and config.prior == "model" else 0.0


class TemporalFilter:
    """Accumulates the log-likelihood ratio over consecutive frames in world-fixed ground coordinates.

    Attributes
    ----------
    attempts, failures : int
        Frame pairs for which a ground homography was sought, and those where the ECC refinement
        failed (the filter then fell back, see :attr:`TemporalConfig.fallback`).
    last : HomographyResult or None
        The latest pair's outcome.
    prior_log_odds : float
        Added to the accumulated ratio [nats] (0 unless ``config.prior`` is ``"model"``).

    Parameters
    ----------
    calib : StereoCalibration
        Calibration of the frames.
    config : TemporalConfig
        Settings.
    model : WaterModel, optional
        The model whose ratios are accumulated; with ``config.prior == "model"`` its prior log-odds
        enter the output (without a model the prior is 0).
    homographies : dict, optional
        Ground homographies already aligned, by ``(previous key, key, config)`` (see :meth:`update`);
        shared between filters, e.g. between models scoring the same frames
        (:attr:`~polarwater_detector.frames.GeometryCache.homographies`): the alignment depends on the
        frames' geometry only.
    """

    def __init__(
        self,
        calib: StereoCalibration,
        config: TemporalConfig = DEFAULT_TEMPORAL,
        model: WaterModel | None = None,
        homographies: dict[tuple[Hashable, Hashable, TemporalConfig], HomographyResult] | None = None,
    ) -> None:
        self.calib = calib
        self.config = config
        self._homographies = homographies
        self.prior_log_odds = filter_prior(model, config)
        self.attempts = 0
        self.failures = 0
        self.last: HomographyResult | None = None
        self.reset()

    def reset(self) -> None:
        """Forget the history (after a flagged frame or a lost homography)."""
        self._previous: FrameGeometry | None = None
        self._previous_key: Hashable | None = None
        self._chart: np.ndarray | None = None  # accumulated ratio on the first frame's ground chart
        self._to_current: np.ndarray | None = None  # chart -> current pixels

    def stats(self) -> dict[str, int]:
        """Return the ``attempts`` and ``failures`` of the ground homography so far."""
        return {"attempts": self.attempts, "failures": self.failures}

    def update(
        self, geometry: FrameGeometry | None, detection: Detection | None, key: Hashable | None = None
    ) -> np.ndarray | None:
        """Add one frame and return its accumulated log-likelihood ratio.

        Parameters
        ----------
        geometry : FrameGeometry or None
            The frame's geometry; None for a flagged frame (the history is dropped).
        detection : Detection or None
            The model's verdict on it.
        key : hashable, optional
            The frame's identity (its path) for the shared ``homographies``; None: align afresh.

        Returns
        -------
        numpy.ndarray or None
            ``(H, W)`` float32 posterior log-odds of water [nats]: the prior plus the accumulated ratio
            on the ground, ``-clip`` elsewhere; water where > 0. None when the frame is flagged.
        """
        if geometry is None:
            self.reset()
            return None
        if detection is None:
            raise ValueError("temporal filtering needs frames processed with a model")
        current = np.clip(detection.log_likelihood_ratio, -self.config.clip, self.config.clip)
        height, width = current.shape
        if self._previous is not None and self._chart is not None and self._to_current is not None:
            self.attempts += 1
            self.last = self._align(self._previous, geometry, key)
            self.failures += not self.last.refined
            if self.last.homography is None:
                self.reset()
            else:
                self._to_current = self.last.homography @ self._to_current
        floor = -self.config.history_floor
        if self._chart is None or self._to_current is None:
            self._chart = np.where(geometry.ground, np.maximum(current, floor), 0.0).astype(np.float32)
            self._to_current = np.eye(3)
            self._previous, self._previous_key = geometry, key
            return self._posterior(geometry, current)
        # the discounted history, read into this view, plus this frame's ratio
        history = cv2.warpPerspective(self._chart, self._to_current, (width, height), flags=cv2.INTER_LINEAR)
        covered = cv2.warpPerspective(
            np.ones_like(self._chart, np.uint8), self._to_current, (width, height), flags=cv2.INTER_NEAREST
        ).astype(bool)
        out = np.where(geometry.ground & covered, current + self.config.decay * history, current)
        # then this frame's ratio (floored) joins the chart where this view sees the ground
        flags = cv2.INTER_LINEAR | cv2.WARP_INVERSE_MAP
        sampled = cv2.warpPerspective(current, self._to_current, (width, height), flags=flags, borderValue=0)
        seen = cv2.warpPerspective(
            geometry.ground.astype(np.uint8),
            self._to_current,
            (width, height),
            flags=cv2.INTER_NEAREST | cv2.WARP_INVERSE_MAP,
        ).astype(bool)
        self._chart = np.where(
            seen, np.maximum(sampled, floor) + self.config.decay * self._chart, self._chart
        ).astype(np.float32)
        self._previous, self._previous_key = geometry, key
        return self._posterior(geometry, out.astype(np.float32))

    def _align(
        self, previous: FrameGeometry, geometry: FrameGeometry, key: Hashable | None
    ) -> HomographyResult:
        """The ground homography previous -> current, from the shared store when both frames are keyed."""
        if self._homographies is None or key is None or self._previous_key is None:
            return ground_homography(previous, geometry, self.calib, self.config)
        memo = (self._previous_key, key, self.config)
        if memo not in self._homographies:
            self._homographies[memo] = ground_homography(previous, geometry, self.calib, self.config)
        return self._homographies[memo]

    def _posterior(self, geometry: FrameGeometry, accumulated: np.ndarray) -> np.ndarray:
        """Prior plus accumulated ratio on the ground, ``-clip`` elsewhere."""
        posterior = np.where(
            geometry.ground, accumulated + np.float32(self.prior_log_odds), -self.config.clip
        )
        return posterior.astype(np.float32)
