"""Scoring a model on a dataset split: pixel metrics and detection rate per distance (Table I, Fig. 9)."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from polarwater_detector.calibration import StereoCalibration, load_calibration
from polarwater_detector.dataset import (
    DofpReadouts,
    FrameRecord,
    Names,
    dataset_rig,
    frame_on_disk,
    load_gt_depth,
)
from polarwater_detector.dofp import Pattern
from polarwater_detector.frames import GeometryCache, processed_frames, split_frames
from polarwater_detector.images import frame_index, shifted_frame_path
from polarwater_detector.model import WaterModel
from polarwater_detector.pipeline import Detection, FrameGeometry, classify
from polarwater_detector.temporal import DEFAULT_TEMPORAL, TemporalConfig, TemporalFilter, filter_prior

DISTANCE_EDGES_M = (3.0, 5.0, 10.0, 20.0, 35.0, 60.0, 100.0)
METRIC_KEYS = ("accuracy", "recall", "precision", "f1", "iou")


def pixel_metrics(tp: int, fp: int, fn: int, tn: int) -> dict[str, float | None]:
    """Accuracy, recall, precision, F1 and IoU of water pixels; None where undefined (0/0).

    Also the baselines of a detector that finds nothing: ``no_water_accuracy``, the accuracy of
    calling no pixel water, ``(fp + tn) / N`` (most pixels are dry, so it is high), and
    ``balanced_accuracy``, the mean of recall and specificity, which is 0.5 for that detector (and for
    any detector that guesses at random).
    """

    def ratio(num: int, den: int) -> float | None:
        return num / den if den else None

    recall, specificity = ratio(tp, tp + fn), ratio(tn, tn + fp)
    return {
        "accuracy": ratio(tp + tn, tp + fp + fn + tn),
        "recall": ratio(tp, tp + fn),
        "precision": ratio(tp, tp + fp),
        "f1": ratio(2 * tp, 2 * tp + fp + fn),
        "iou": ratio(tp, tp + fp + fn),
        "no_water_accuracy": ratio(fp + tn, tp + fp + fn + tn),
        "balanced_accuracy": None if recall is None or specificity is None else (recall + specificity) / 2,
    }


@dataclass
class Scorer:
    """Accumulates confusion counts and per-distance detection counts over frames.

    Attributes
    ----------
    edges_m : sequence of float
        Distance bin edges [m].
    """

    edges_m: Sequence[float] = DISTANCE_EDGES_M
    counts: np.ndarray = field(default_factory=lambda: np.zeros(4, dtype=np.int64))  # tp, fp, fn, tn
    gt_per_bin: np.ndarray = field(init=False)
    tp_per_bin: np.ndarray = field(init=False)

    def __post_init__(self) -> None:
        if len(self.edges_m) < 2 or np.any(np.diff(self.edges_m) <= 0):
            raise ValueError(f"edges_m must increase, got {self.edges_m}")
        self.gt_per_bin = np.zeros(len(self.edges_m) - 1, dtype=np.int64)
        self.tp_per_bin = np.zeros(len(self.edges_m) - 1, dtype=np.int64)

    def add(self, predicted: np.ndarray, truth: np.ndarray, distance_m: np.ndarray) -> None:
        """Add one frame: predicted and true boolean water masks, per-pixel distance [m] (NaN = unknown)."""
        if not predicted.shape == truth.shape == distance_m.shape:
            raise ValueError(f"shapes differ: {predicted.shape}, {truth.shape}, {distance_m.shape}")
        tp = predicted & truth
        self.counts += [
            tp.sum(),
            (predicted & ~truth).sum(),
            (~predicted & truth).sum(),
            (~predicted & ~truth).sum(),
        ]
        finite = np.isfinite(distance_m)
        bins = np.digitize(distance_m[finite], self.edges_m) - 1
        inside = (bins >= 0) & (bins < len(self.gt_per_bin))
        self.gt_per_bin += np.bincount(
            bins[inside], weights=truth[finite][inside], minlength=len(self.gt_per_bin)
        ).astype(np.int64)
        self.tp_per_bin += np.bincount(
            bins[inside], weights=tp[finite][inside], minlength=len(self.gt_per_bin)
        ).astype(np.int64)

    def report(self) -> dict[str, Any]:
        """Return the metrics (:func:`pixel_metrics`) and the distance bins ``per_distance``.

        Each bin is ``{min_m, max_m, gt_pixels, detection_rate}``.

        Returns
        -------
        dict
        """
        result: dict[str, Any] = pixel_metrics(*(int(c) for c in self.counts))
        result["per_distance"] = [
            {
                "min_m": float(lo),
                "max_m": float(hi),
                "gt_pixels": int(gt),
                "detection_rate": (int(tp) / int(gt)) if gt else None,
            }
            for lo, hi, gt, tp in zip(
                self.edges_m[:-1], self.edges_m[1:], self.gt_per_bin, self.tp_per_bin, strict=False
            )
        ]
        return result


def frame_distance(geometry: FrameGeometry, record: FrameRecord, calib: StereoCalibration) -> np.ndarray:
    """Per-pixel distance [m]: ground-truth depth when the dataset has it, else the ground plane's depth."""
    gt_path = record.gt_path("depth")
    if gt_path is not None:
        return load_gt_depth(gt_path, geometry.shape)
    return geometry.plane.depth(geometry.shape, calib.fx, calib.baseline_m)


def temporal_history(record: FrameRecord, history: int) -> list[Path]:
    """Earlier frames of a record, oldest first.

    Those its split line names, else up to ``history`` predecessors on disk (an image, or a DoFP
    rig's raws: :func:`~polarwater_detector.dataset.frame_on_disk`).
    """
    if record.earlier:
        named = [p for p in record.earlier if frame_on_disk(p)]
        # lists may name earlier frames newest first; order them by frame number when it parses
        if all(frame_index(p) is not None for p in named):
            named.sort(key=lambda path: frame_index(path) or 0)
        return named
    candidates = (shifted_frame_path(record.image, -k) for k in range(history, 0, -1))
    return [p for p in candidates if p is not None and frame_on_disk(p)]


def has_full_history(record: FrameRecord, history: int) -> bool:
    """Tell whether a line's earlier frames are all on disk (naming none: ``history`` predecessors)."""
    if record.listed_earlier:
        return record.full_history
    return history > 0 and len(temporal_history(record, history)) == history


def filter_with_history(
    geometry: FrameGeometry,
    detection: Detection,
    record: FrameRecord,
    model: WaterModel,
    cache: GeometryCache,
    temporal_config: TemporalConfig = DEFAULT_TEMPORAL,
) -> tuple[np.ndarray, dict[str, int]]:
    """Accumulated log-likelihood ratio [nats] of a processed frame after its earlier frames.

    The earlier frames' geometry comes from ``cache`` (computed once however many records name them), and
    so do the ground homographies between them (aligned once however many models score the frames).

    Returns
    -------
    tuple
        The ``(H, W)`` accumulated ratio and the filter's homography :meth:`~TemporalFilter.stats`.
    """
    history = TemporalFilter(cache.calib, temporal_config, model, cache.homographies)
    for earlier in processed_frames(temporal_history(record, temporal_config.history), cache):
        history.update(
            earlier.geometry,
            None if earlier.geometry is None else classify(earlier.geometry, model),
            key=earlier.path.resolve(),
        )
    accumulated = history.update(geometry, detection, key=record.image.resolve())
    assert accumulated is not None  # the current frame is not flagged
    return accumulated, history.stats()


def evaluate(
    model: WaterModel,
    data_dir: str | Path,
    seq: Names,
    split: Names = "test",
    temporal: bool = False,
    remap: tuple[str, str] | list[tuple[str, str]] | None = None,
    temporal_config: TemporalConfig = DEFAULT_TEMPORAL,
    cache: GeometryCache | None = None,
    calib: StereoCalibration | None = None,
    dofp_pattern: Pattern | None = None,
) -> dict[str, Any]:
    """Score a model on ``<seq>_<split>.txt`` with the pipeline settings it was trained with.

    Predictions are in rectified coordinates; each ground-truth mask is rectified (nearest
    neighbour, by the left map) before it is compared.

    Parameters
    ----------
    model : WaterModel
        Trained model (its :attr:`~polarwater_detector.model.WaterModel.config` runs the pipeline).
    data_dir : str or pathlib.Path
        Dataset folder (its own calibration is used).
    seq, split : str
        Split list to score.
    temporal : bool
        Also score the temporally filtered masks (:mod:`polarwater_detector.temporal`), using each
        record's earlier frames.
    remap : tuple of str or list of tuple, optional
        Path-prefix remaps for the split list.
    temporal_config : TemporalConfig
        Temporal settings.
    cache : GeometryCache, optional
        Geometry shared with other models on the same frames; built for the model's settings.
    calib : StereoCalibration, optional
        Calibration to use (``--calib``); by default the cache's or the dataset's (:func:`load_calibration`).
    dofp_pattern : Pattern, optional
        A DoFP rig's 2x2 pattern order to read every raw with (``--dofp-pattern``); by default each
        sequence's record (:func:`~polarwater_detector.dataset.dofp_readout`). Not with ``cache``
        (whose own readouts are used).

    Returns
    -------
    dict
        ``accuracy, recall, precision, f1, iou`` (None where undefined), ``frames`` (scored),
        ``skipped`` (flagged count), ``flagged`` (``{image, reason}`` list), ``per_distance``,
        ``calibration`` (its source), ``full_history`` (scored frames whose earlier frames were all
        on disk: those the list names, else ``temporal_config.history`` predecessors), for a DoFP
        rig ``dofp_pattern`` (each sequence's pattern order read, ``"a,b,c,d"`` row-major);
        with ``temporal`` also ``temporal`` holding the same metrics and bins for the filtered masks,
        ``single_with_prior`` those of the single frames decided on the filter's prior alone (ratio
        plus prior log-odds > 0, no history: what the prior does without the tracking) and
        ``homography`` (:meth:`TemporalFilter.stats` summed over the records).

    Raises
    ------
    ConfigError
        If the data's rig (:func:`~polarwater_detector.dataset.dataset_rig`) is not the model's.
    """
    model.check_rig(dataset_rig(data_dir, seq), f"{data_dir} ({seq})")
    if cache is None:
        readouts = DofpReadouts(dofp_pattern)
        cache = GeometryCache(
            load_calibration(data_dir) if calib is None else calib, model.config, readouts=readouts
        )
    elif dofp_pattern is not None:
        raise ValueError("dofp_pattern: give it to the geometry cache's readouts, not with a cache")
    calib = cache.calib if calib is None else calib
    cache.check(calib, model.config)
    single, filtered, prior_only = Scorer(), Scorer(), Scorer()
    flagged: list[dict[str, str]] = []
    homography: dict[str, int] = {}
    frames = full_history = 0
    for item in split_frames(data_dir, seq, split, cache, remap):
        geometry = item.frame.geometry
        if geometry is None or item.truth is None:
            flagged.append({"image": str(item.record.image), "reason": str(item.frame.flagged)})
            continue
        detection = classify(geometry, model)
        distance = frame_distance(geometry, item.record, calib)
        full_history += has_full_history(item.record, temporal_config.history)
        single.add(detection.mask, item.truth, distance)
        if temporal:
            accumulated, stats = filter_with_history(
                geometry, detection, item.record, model, cache, temporal_config
            )
            filtered.add(accumulated > 0, item.truth, distance)
            prior = filter_prior(model, temporal_config)
            prior_only.add(detection.log_likelihood_ratio + prior > 0, item.truth, distance)
            for key, count in stats.items():
                homography[key] = homography.get(key, 0) + count
        frames += 1
    report = single.report()
    report.update(
        frames=frames,
        skipped=len(flagged),
        flagged=flagged,
        calibration=calib.source,
        full_history=full_history,
    )
    if model.rig == "dofp":
        report["dofp_pattern"] = cache.readouts.patterns()
    if temporal:
        report["temporal"] = filtered.report()
        report["single_with_prior"] = prior_only.report()
        report["homography"] = homography
    return report


def format_report(report: dict[str, Any]) -> str:
    """Plain-text table of an :func:`evaluate` report (single-frame and, when present, temporal columns)."""
    columns = [("single", report)] + ([("temporal", report["temporal"])] if "temporal" in report else [])

    def cell(value: float | None) -> str:
        return "    n/a" if value is None else f"{value:7.3f}"

    lines = [
        f"frames {report['frames']}, skipped {report['skipped']}"
        + (f", {report['full_history']} with a full history" if "full_history" in report else ""),
        "metric      " + " ".join(f"{n:>8}" for n, _ in columns),
    ]
    lines += [f"{key:<12}" + " ".join(f" {cell(r[key])}" for _, r in columns) for key in METRIC_KEYS]
    lines.append(f"accuracy of calling no pixel water: {cell(report['no_water_accuracy']).strip()}")
    lines.append("detection rate by distance [m]   gt_pixels")
    for index, row in enumerate(report["per_distance"]):
        rates = " ".join(f" {cell(r['per_distance'][index]['detection_rate'])}" for _, r in columns)
        lines.append(f"{row['min_m']:5.0f}-{row['max_m']:<5.0f}  {rates}   {row['gt_pixels']}")
    return "\n".join(lines)
