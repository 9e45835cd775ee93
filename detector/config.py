"""Settings of the per-frame pipeline, and their JSON form (stored in every model file)."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from typing import Any

from polarwater_detector.ground import PlaneFitConfig
from polarwater_detector.plane_refinement import PlaneRefineConfig
from polarwater_detector.stereo import StereoConfig

DISPARITY_REGIONS = ("image", "triangle")


FAR_ROAD = PlaneFitConfig(bottom=0.75)
"""The fit triangle cut at three quarters of the height: the fallback seed's region. A puddle filling the
near road decorrelates the SGBM points there: on the Table I on-road test frame 118 (1280x720) the fit
on the whole triangle put the horizon 310 px off (19 % inliers) and the refinement declined it; the far
road's fit was 14 px off, and refined to 2.2 px."""


@dataclass(frozen=True)
class PipelineConfig:
    """Settings of the per-frame pipeline.

    Attributes
    ----------
    stereo : StereoConfig
        SGBM settings (step 1).
    plane : PlaneFitConfig
        Ground triangle and robust fit settings (step 2).
    refine : PlaneRefineConfig
        Direct refinement of the fitted plane on the full-size views (step 2b), which makes the plane
        independent of the SGBM settings that seeded it.
    seed : int
        Seed of the plane-fit subsampling.
    classify_step : int
        Score the mixtures on every ``classify_step``-th row and column only, each pixel taking
        the ratio of the last pixel of its ``step x step`` block (nearest-neighbour upsampling; about
        ``step^2`` times less classification work). 1 (default, used for evaluation) scores every pixel.
    disparity_region : str
        Where SGBM runs: ``"image"`` (every row) or ``"triangle"`` (only the rows of the plane-fit
        triangle, plus a margin: the plane is all that later steps use).
    classify_refine : bool
        With ``classify_step > 1``, score again, pixel by pixel, every block whose coarse ratio is
        within ``refine_margin`` of the decision or differs in sign from a neighbouring block's; the
        mask is then exact except for water smaller than a block surrounded by confident blocks.
    refine_margin : float
        Log-likelihood ratio margin [nats] of ``classify_refine``.
    track_plane : int
        Start the plane refinement from the refined plane of an already processed frame of the same
        sequence at most this many frames away, instead of from an SGBM fit (0, default: always SGBM).
        A video's previous frame is the usual start; when the refinement does not trust the result
        from there, the frame falls back to SGBM. The refinement's second round makes the plane
        independent of its start (:attr:`~polarwater_detector.plane_refinement.PlaneRefineConfig.rounds`),
        so tracking saves the disparity and fit stages without moving the plane.
    track_refine : PlaneRefineConfig or None
        Refinement settings from a tracked start (None, default: ``refine``'s). A tracked start lies
        within a few pixels of horizon of the frame's own plane, far closer than an SGBM seed, which is
        what a second round is for; the fast settings refine it once, on every 4th row (their accuracy
        against the exact pipeline is measured in ``experiments/bench_detector.py``).
    fallback_plane : PlaneFitConfig or None
        When the refinement declines the SGBM fit, the plane is fitted again on this region's SGBM
        points and refined from there (:data:`FAR_ROAD`, default: the far road, where water rarely
        covers the whole width); None keeps the fit. (Rows beyond the fit's triangle have no
        disparity with ``disparity_region="triangle"``: the region lies inside it.)
    """

    stereo: StereoConfig = field(default_factory=StereoConfig)
    plane: PlaneFitConfig = field(default_factory=PlaneFitConfig)
    refine: PlaneRefineConfig = field(default_factory=PlaneRefineConfig)
    seed: int = 0
    classify_step: int = 1
    disparity_region: str = "image"
    classify_refine: bool = False
    refine_margin: float = 2.0
    track_plane: int = 0
    track_refine: PlaneRefineConfig | None = None
    fallback_plane: PlaneFitConfig | None = FAR_ROAD

    def __post_init__(self) -> None:
        if self.classify_step < 1:
            raise ValueError(f"classify_step must be a positive integer, got {self.classify_step}")
        if self.disparity_region not in DISPARITY_REGIONS:
            raise ValueError(
                f"disparity_region must be one of {', '.join(DISPARITY_REGIONS)}, "
                f"got {self.disparity_region!r}"
            )
        if self.refine_margin < 0:
            raise ValueError(f"refine_margin must be >= 0, got {self.refine_margin}")
        if self.track_plane < 0:
            raise ValueError(f"track_plane must be >= 0 frames, got {self.track_plane}")

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready nested dict (tuples become lists); :func:`pipeline_config_from_dict` reads it back."""
        return dataclasses.asdict(self)


TRACK_FRAMES = 4
"""The fast settings' :attr:`PipelineConfig.track_plane` [frames]: the dataset's on-road split lists name
frames 2 apart, the ZED records 30 a second."""

DEFAULT_PIPELINE = PipelineConfig()
"""The default settings (immutable, shared as the default argument of the pipeline's functions)."""

FAST_PIPELINE = PipelineConfig(
    stereo=StereoConfig(scale=0.25),
    disparity_region="triangle",
    classify_step=2,
    classify_refine=True,
    track_plane=TRACK_FRAMES,
    track_refine=PlaneRefineConfig(rounds=1, row_step=4),
)
"""Faster settings at 1280x720: the plane refinement starts from a neighbouring frame's plane (one round,
on every 4th row), or from SGBM at quarter size on the triangle's rows only where there is none (then
the exact pipeline's refinement); mixtures
scored on a 2x2 grid and again pixel by pixel near the decision (see ``experiments/bench_detector.py``)."""


PIPELINES = {"exact": DEFAULT_PIPELINE, "fast": FAST_PIPELINE}
"""Pipeline settings by name (``polarwater train --pipeline``); a model is scored with the settings it was
trained with."""


def pipeline_config_from_dict(data: dict[str, Any]) -> PipelineConfig:
    """Rebuild a :class:`PipelineConfig` from :meth:`PipelineConfig.to_dict`.

    Raises
    ------
    ValueError
        If a key is unknown or missing, or a value is out of range.

    Examples
    --------
    >>> config = PipelineConfig(stereo=StereoConfig(scale=0.5), classify_step=2)
    >>> pipeline_config_from_dict(config.to_dict()) == config
    True
    """
    if not isinstance(data, dict):
        raise ValueError(f"pipeline settings must be a JSON object, got {type(data).__name__}")
    nested = {
        "stereo": StereoConfig,
        "plane": PlaneFitConfig,
        "refine": PlaneRefineConfig,
        "track_refine": PlaneRefineConfig,
        "fallback_plane": PlaneFitConfig,
    }
    values = dict(data)
    for key, kind in nested.items():
        if values.get(key) is not None:
            values[key] = _dataclass_from_dict(kind, values[key], key)
    return _dataclass_from_dict(PipelineConfig, values, "pipeline")


def _dataclass_from_dict(kind: type, data: Any, where: str) -> Any:
    if isinstance(data, kind):
        return data
    if not isinstance(data, dict):
        raise ValueError(f"{where}: expected a JSON object, got {type(data).__name__}")
    names = {f.name for f in dataclasses.fields(kind)}
    unknown = sorted(set(data) - names)
    if unknown:
        raise ValueError(f"{where}: unknown setting(s) {', '.join(unknown)}")
    values = {k: tuple(v) if isinstance(v, list) else v for k, v in data.items()}
    try:
        return kind(**values)
    except TypeError as exc:
        raise ValueError(f"{where}: {exc}") from exc
