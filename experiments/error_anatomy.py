"""Where a held-out model's errors come from: its ranking, its threshold, the surfaces and the features.

The generalization study (:mod:`polarwater_experiments.generalization`) finds that a model trained
on other worlds loses most of its F1 on a new world, and most of that is precision. This study
takes that loss apart on the same worlds, with the same training draws (the held-out row's K
worlds of replicate ``r`` and seed ``r``, :func:`~polarwater_experiments.generalization.training_draw`),
beside the interleaved row (each test world's own ``train`` split), with the headline features
(with azimuth). Every test frame's per-pixel log-likelihood ratio is kept as a histogram of
:data:`EDGES_NATS`, so that:

``ranking``
    the average precision (AP, threshold-free: how well the ratio orders water above dry pixels,
    eq ``ap``) says whether the features still separate water on a new world;
``threshold``
    the F1 at the trained decision (ratio > 1, 0 nats), at the one threshold that is best over
    all test worlds together, and at each world's own best threshold, say how much of the loss a
    recalibrated decision could win back. Both are oracles (chosen on the test worlds), upper
    bounds of what recalibration gives, and labelled so;
``surfaces``
    each false-positive pixel is attributed to the surface class its centre ray hits first
    (:mod:`polarwater_simulator.surface_classes`, the world's scene loaded again) and to its
    distance bin (the ground-truth depth);
``features``
    the two-sample Kolmogorov-Smirnov statistic of each feature between a test world's water
    (and dry ground) pixels and those of the training pool (held out: every training world, of
    which each replicate draws K), or of the world's own training frames (interleaved: 0.27 m from
    the test frames, a floor), on :data:`SAMPLES_PER_FRAME` pixels per class and frame: the
    features whose distribution moves between worlds and not within one.

The average precision is the step-wise sum over the thresholds from high to low (as
:func:`sklearn.metrics.average_precision_score` computes it on the binned scores)::

    AP = sum_k (R_k - R_{k-1}) P_k                                          (ap)

Figures are means over the test worlds (each world's mean over replicates first) with the standard
error over worlds; a paired difference is taken world by world.

Run: ``polarwater experiment error_anatomy --size paper --data BENCHMARK_SET --out DIR``.
"""

from __future__ import annotations

import itertools
import logging
import math
import time
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from polarwater_detector.evaluate import DISTANCE_EDGES_M
from polarwater_experiments.generalization import fmt, world_mean

logger = logging.getLogger(__name__)

EDGES_NATS: np.ndarray = np.round(np.arange(-40.0, 40.0 + 0.125, 0.25), 6)
"""Thresholds of the log-likelihood ratio histogram [nats]; a pixel is water above a threshold.
0 (the trained decision) is one of them; below the first lie the ratios of ``-inf`` (off the ground)."""
SAMPLES_PER_FRAME = 400
"""Pixels per class (water, dry ground) and frame kept for the feature-shift statistics."""
SIZES = {"test": ("quick", 1), "reduced": ("reduced", 2), "paper": ("paper", 2)}
"""Size -> the generalization world set it reads and the training replicates per protocol."""
PROTOCOLS = ("held_out", "interleaved")
"""The rows compared: trained on other worlds, trained on the world's own ``train`` split."""
DISTANCE_LABELS = (
    f"< {DISTANCE_EDGES_M[0]:g} m",
    *(f"{a:g}-{b:g} m" for a, b in itertools.pairwise(DISTANCE_EDGES_M)),
    f"> {DISTANCE_EDGES_M[-1]:g} m",
    "no depth",
)
"""The false positives' distance bins: below the first edge, the scorer's bins, beyond, no depth."""
FAR_M = 35.0
"""Where the findings' far field begins [m] (an edge of the scorer's bins)."""
FAR_BINS = tuple(
    label for label, low in zip(DISTANCE_LABELS, (0.0, *DISTANCE_EDGES_M), strict=False) if low >= FAR_M
)
"""The distance bins beyond :data:`FAR_M`."""


# -- the score histogram ----------------------------------------------------------------------------------


def score_bins(llr: np.ndarray, edges: np.ndarray = EDGES_NATS) -> np.ndarray:
    """The histogram bin of each log-likelihood ratio: ``b`` with ``edges[b-1] < llr <= edges[b]``.

    A ratio above threshold ``edges[j]`` lies in a bin ``> j``; ``-inf`` and NaN (never water) in bin 0.

    >>> score_bins(np.array([-np.inf, -40.0, 0.0, 0.1, 99.0, np.nan]), np.array([-40.0, 0.0, 40.0])).tolist()
    [0, 0, 1, 2, 3, 0]
    """
    values = np.where(np.isnan(llr), -np.inf, llr)
    return np.searchsorted(edges, values, side="left")


@dataclass
class Histogram:
    """Counts of water and dry pixels per :func:`score_bins` bin (``len(edges) + 1`` bins)."""

    water: np.ndarray = field(default_factory=lambda: np.zeros(EDGES_NATS.size + 1, np.int64))
    dry: np.ndarray = field(default_factory=lambda: np.zeros(EDGES_NATS.size + 1, np.int64))

    def add(self, llr: np.ndarray, truth: np.ndarray) -> None:
        """Add a frame's ratios and its boolean water truth (same shape)."""
        if llr.shape != truth.shape:
            raise ValueError(f"shapes differ: {llr.shape}, {truth.shape}")
        bins = score_bins(llr)
        self.water += np.bincount(bins[truth], minlength=self.water.size)
        self.dry += np.bincount(bins[~truth], minlength=self.dry.size)

    def to_json(self) -> dict[str, list[int]]:
        """The counts as lists."""
        return {"water": self.water.tolist(), "dry": self.dry.tolist()}


def above(counts: np.ndarray) -> np.ndarray:
    """Pixels above each threshold: ``out[j] = counts[j + 1:].sum()`` (``len(counts) - 1`` values).

    >>> above(np.array([1, 2, 3])).tolist()
    [5, 3]
    """
    return np.cumsum(counts[::-1])[::-1][1:]


def f1_curve(water: np.ndarray, dry: np.ndarray) -> np.ndarray:
    """F1 of calling water every pixel above each threshold of :data:`EDGES_NATS` (NaN: no water at all)."""
    tp, fp = above(water).astype(float), above(dry).astype(float)
    positives = float(water.sum())
    denominator = tp + fp + positives  # 2 tp + fp + fn
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(denominator > 0, 2 * tp / denominator, np.nan)


def average_precision(water: np.ndarray, dry: np.ndarray) -> float | None:
    """Average precision, eq ``ap``, the bins taken as tied scores, highest first (None: no water).

    >>> average_precision(np.array([0, 0, 2]), np.array([3, 0, 0]))
    1.0
    >>> average_precision(np.array([1, 1]), np.array([1, 1]))
    0.5
    """
    positives = int(water.sum())
    if positives == 0:
        return None
    tp, fp = np.cumsum(water[::-1]), np.cumsum(dry[::-1])
    seen = (water[::-1] + dry[::-1]) > 0
    precision = np.divide(tp, tp + fp, out=np.zeros(tp.size), where=seen)
    recall_step = water[::-1] / positives
    return float(np.sum(recall_step[seen] * precision[seen]))


def best_threshold(water: np.ndarray, dry: np.ndarray) -> tuple[float | None, float | None]:
    """The best F1 over the thresholds and its threshold [nats] (the lowest, on ties); None without water."""
    curve = f1_curve(water, dry)
    if not np.isfinite(curve).any():
        return None, None
    j = int(np.nanargmax(curve))
    return float(curve[j]), float(EDGES_NATS[j])


def f1_at(water: np.ndarray, dry: np.ndarray, threshold: float) -> float | None:
    """F1 at a threshold of :data:`EDGES_NATS` [nats]."""
    j = int(np.flatnonzero(np.isclose(EDGES_NATS, threshold))[0])
    value = f1_curve(water, dry)[j]
    return None if math.isnan(value) else float(value)


# -- one model on one world --------------------------------------------------------------------------------


@dataclass
class Tally:
    """One model's test frames of one world: the score histogram, false positives by class and distance."""

    classes: int
    histogram: Histogram = field(default_factory=Histogram)
    class_pixels: np.ndarray = field(init=False)
    class_fp: np.ndarray = field(init=False)
    distance_fp: np.ndarray = field(default_factory=lambda: np.zeros(len(DISTANCE_LABELS), np.int64))

    def __post_init__(self) -> None:
        self.class_pixels = np.zeros(self.classes, np.int64)
        self.class_fp = np.zeros(self.classes, np.int64)

    def add(self, llr: np.ndarray, truth: np.ndarray, labels: np.ndarray, distance_m: np.ndarray) -> None:
        """Add a frame: ratios, water truth, class labels (uint8) and distance [m] (NaN: none), one shape."""
        if not llr.shape == truth.shape == labels.shape == distance_m.shape:
            raise ValueError(f"shapes differ: {llr.shape}, {truth.shape}, {labels.shape}, {distance_m.shape}")
        self.histogram.add(llr, truth)
        false = (llr > 0) & ~truth
        self.class_pixels += np.bincount(labels.ravel(), minlength=self.classes)[: self.classes]
        self.class_fp += np.bincount(labels[false], minlength=self.classes)[: self.classes]
        where = np.digitize(distance_m[false], DISTANCE_EDGES_M)
        where[~np.isfinite(distance_m[false])] = len(DISTANCE_LABELS) - 1
        self.distance_fp += np.bincount(where, minlength=len(DISTANCE_LABELS))

    def to_json(self, names: tuple[str, ...]) -> dict[str, Any]:
        """The tally and its figures: precision, recall and F1 at 0 nats, AP, the world's best F1."""
        water, dry = self.histogram.water, self.histogram.dry
        tp, fp = int(above(water)[_ZERO]), int(above(dry)[_ZERO])
        positives = int(water.sum())
        best, threshold = best_threshold(water, dry)
        return {
            "precision": tp / (tp + fp) if tp + fp else None,
            "recall": tp / positives if positives else None,
            "f1": f1_at(water, dry, 0.0),
            "ap": average_precision(water, dry),
            "best_f1": best,
            "best_threshold_nats": threshold,
            "histogram": self.histogram.to_json(),
            "class_pixels": dict(zip(names, self.class_pixels.tolist(), strict=True)),
            "class_fp": dict(zip(names, self.class_fp.tolist(), strict=True)),
            "distance_fp": dict(zip(DISTANCE_LABELS, self.distance_fp.tolist(), strict=True)),
        }


_ZERO = int(np.flatnonzero(EDGES_NATS == 0.0)[0])


def feature_sample(
    features: np.ndarray, truth: np.ndarray, ground: np.ndarray, rng: np.random.Generator
) -> dict[str, np.ndarray]:
    """Up to :data:`SAMPLES_PER_FRAME` water and dry ground pixels' features, ``{class: (n, F)}``."""
    out = {}
    for name, pick in (("water", truth & ground), ("dry", ~truth & ground)):
        rows = features[pick]
        if len(rows) > SAMPLES_PER_FRAME:
            rows = rows[rng.choice(len(rows), SAMPLES_PER_FRAME, replace=False)]
        out[name] = rows
    return out


def ks_shift(test: np.ndarray, reference: np.ndarray, names: tuple[str, ...]) -> dict[str, float | None]:
    """Kolmogorov-Smirnov statistic of each feature column between two samples (None: one is empty)."""
    from scipy.stats import ks_2samp

    if len(test) == 0 or len(reference) == 0:
        return dict.fromkeys(names)
    return {name: float(ks_2samp(test[:, i], reference[:, i]).statistic) for i, name in enumerate(names)}


# -- the study ---------------------------------------------------------------------------------------------


class Labeller:
    """The surface class of each rectified left pixel of a world's frames (its scene loaded once)."""

    def __init__(self, mi: Any, config: Any, calib: Any) -> None:
        from polarwater_simulator.pipeline import illumination
        from polarwater_simulator.surface_classes import label_scene
        from polarwater_simulator.world import build_world

        self.world = build_world(config)
        first = config.sequence.test_frames()[0]
        self.scene = label_scene(mi, self.world, self.world.cameras(first)[0], illumination(self.world))
        self.calib = calib

    def __call__(self, frame: int) -> np.ndarray:
        """The (H, W) uint8 class labels (surface_classes.CLASSES) of ``frame``."""
        from polarwater_simulator.surface_classes import class_labels

        return self.calib.rectify_labels(class_labels(self.scene, self.world.cameras(frame)[0]))


def _samples(data: Path, seq: Any, split: Any, cache: Any, features: tuple[str, ...], seed: int) -> Any:
    """Pooled :func:`feature_sample` of every frame of a split."""
    from polarwater_detector.frames import split_frames

    rng = np.random.default_rng(seed)
    pooled: dict[str, list[np.ndarray]] = {"water": [], "dry": []}
    for item in split_frames(data, seq, split, cache):
        geometry = item.frame.geometry
        if geometry is None or item.truth is None:
            continue
        sample = feature_sample(geometry.features(features), item.truth, geometry.ground, rng)
        for name in pooled:
            pooled[name].append(sample[name])
    return _stack(pooled, len(features))


def _stack(pooled: dict[str, list[np.ndarray]], columns: int) -> dict[str, np.ndarray]:
    return {name: np.concatenate(rows) if rows else np.zeros((0, columns)) for name, rows in pooled.items()}


def world_anatomy(
    data: Path,
    world: str,
    models: dict[str, list[Any]],
    cache: Any,
    labeller: Callable[[int], np.ndarray],
    features: tuple[str, ...],
) -> dict[str, Any]:
    """Every model's :class:`Tally` on ``world``'s test split, and the test frames' feature sample."""
    from polarwater_detector.evaluate import frame_distance
    from polarwater_detector.frames import split_frames
    from polarwater_detector.images import frame_index
    from polarwater_detector.pipeline import classify
    from polarwater_simulator.surface_classes import CLASSES

    tallies = {row: [Tally(len(CLASSES)) for _ in row_models] for row, row_models in models.items()}
    rng = np.random.default_rng(7)
    pooled: dict[str, list[np.ndarray]] = {"water": [], "dry": []}
    for item in split_frames(data, world, "test", cache):
        geometry = item.frame.geometry
        if geometry is None or item.truth is None:
            continue
        index = frame_index(item.record.image)
        if index is None:
            raise ValueError(f"{item.record.image}: no frame number in the name")
        labels = labeller(index)
        distance = frame_distance(geometry, item.record, cache.calib)
        for row, row_models in models.items():
            for tally, model in zip(tallies[row], row_models, strict=True):
                tally.add(classify(geometry, model).log_likelihood_ratio, item.truth, labels, distance)
        sample = feature_sample(geometry.features(features), item.truth, geometry.ground, rng)
        for name in pooled:
            pooled[name].append(sample[name])
    test = _stack(pooled, len(features))
    return {"tallies": {row: [t.to_json(CLASSES) for t in ts] for row, ts in tallies.items()}, "sample": test}


def run_anatomy(
    out: str | Path,
    size: str = "reduced",
    scenario: str = "on_road",
    data: str | Path | None = None,
    progress: bool = True,
    worlds: int | None = None,
) -> dict[str, Any]:
    """Train both rows' models, tally every test world; write ``error_anatomy.json`` and ``.md``.

    ``data`` reads a rendered set of the scenario's worlds (the benchmark set at ``paper``), its
    first ``worlds`` of those complete; without it the set is rendered into ``out/worlds``.
    """
    from polarwater_detector.errors import ConfigError
    from polarwater_detector.fileio import ensure_folder, write_json, write_text
    from polarwater_detector.training import train
    from polarwater_experiments import generalization as gen
    from polarwater_experiments.runs import WITH_AZIMUTH
    from polarwater_simulator.backend import load_mitsuba
    from tqdm import tqdm

    if size not in SIZES:
        raise ConfigError(f"unknown error_anatomy size {size!r}; choose one of {', '.join(SIZES)}")
    set_name, replicates = SIZES[size]
    out = ensure_folder(out)
    start = time.perf_counter()
    held_set = gen.held_out_set(out, set_name, replicates, scenario, data, progress, worlds)
    mi = load_mitsuba(held_set.variant)
    folder, cache, pool, tests, draws = (
        held_set.folder,
        held_set.cache,
        held_set.pool,
        held_set.tests,
        held_set.draws,
    )
    features = WITH_AZIMUTH
    held = [
        train(folder, worlds, ("train", "test"), features=features, seed=r, cache=cache)
        for r, worlds in enumerate(draws)
    ]
    reference = _samples(folder, pool, ("train", "test"), cache, features, seed=11)
    worlds_out: dict[str, Any] = {}
    values = gen.world_values(held_set.worlds)
    for world in tqdm(tests, desc="error anatomy", unit="world", disable=not progress):
        own = [
            train(folder, world.name, "train", features=features, seed=r, cache=cache)
            for r in range(replicates)
        ]
        labeller = Labeller(mi, world.config, cache.calib)
        anatomy = world_anatomy(
            folder, world.name, {"held_out": held, "interleaved": own}, cache, labeller, features
        )
        own_sample = _samples(folder, world.name, "train", cache, features, seed=13)
        sample = anatomy["sample"]
        worlds_out[world.name] = {
            "values": values[world.name],
            "rows": anatomy["tallies"],
            "feature_shift": {
                "held_out": {c: ks_shift(sample[c], reference[c], features) for c in ("water", "dry")},
                "interleaved": {c: ks_shift(sample[c], own_sample[c], features) for c in ("water", "dry")},
            },
            "samples": {c: len(sample[c]) for c in ("water", "dry")},
        }
    result = {
        "size": size,
        "world_set": set_name,
        "worlds_read": worlds,
        "scenario": held_set.scenario.name,
        "data": str(folder),
        "features": list(features),
        "replicates": replicates,
        "train_worlds": pool,
        "training_draws": draws,
        "test_worlds": [w.name for w in tests],
        "edges_nats": EDGES_NATS.tolist(),
        "worlds": worlds_out,
        "seconds": time.perf_counter() - start,
    }
    write_json(out / "error_anatomy.json", result, sort_keys=False, allow_nan=True)
    write_text(out / "error_anatomy.md", markdown(result))
    plot_anatomy(result, out / "error_anatomy.png")
    return result


def run(
    out: Path,
    setting: str,
    scenario: str | None = None,
    data: list[Path] | None = None,
    worlds: int | None = None,
) -> str:
    """The study at ``setting`` (``data``: one folder of the scenario's worlds); prints its findings."""
    from polarwater_experiments.study_runs import _progress, one_folder

    folder = one_folder(data, "error_anatomy")
    result = run_anatomy(out, setting, scenario or "on_road", folder, _progress(), worlds)
    return "\n".join(findings(result))


# -- summaries ---------------------------------------------------------------------------------------------


def _mean(values: Iterable[Any]) -> float | None:
    finite = [float(v) for v in values if v is not None and math.isfinite(float(v))]
    return float(np.mean(finite)) if finite else None


def per_world(result: dict[str, Any], row: str, key: str) -> dict[str, float | None]:
    """Each test world's ``key`` of ``row``, the mean over its replicates."""
    return {w: _mean(t[key] for t in entry["rows"][row]) for w, entry in result["worlds"].items()}


def metric(result: dict[str, Any], row: str, key: str) -> dict[str, Any]:
    """``key`` of ``row``: mean +- SE over the test worlds."""
    return world_mean(list(per_world(result, row, key).values()))


def paired(result: dict[str, Any], key: str) -> dict[str, Any]:
    """Held out minus interleaved ``key``, world by world: mean +- SE."""
    held, own = per_world(result, "held_out", key), per_world(result, "interleaved", key)
    differences: list[float | None] = []
    for world, value in held.items():
        other = own[world]
        differences.append(None if value is None or other is None else value - other)
    return world_mean(differences)


def world_curves(result: dict[str, Any], row: str) -> np.ndarray:
    """Each test world's F1 at every threshold (mean over replicates), ``(worlds, thresholds)``."""
    curves = []
    for entry in result["worlds"].values():
        per = [
            f1_curve(np.array(t["histogram"]["water"]), np.array(t["histogram"]["dry"]))
            for t in entry["rows"][row]
        ]
        curves.append(np.nanmean(per, axis=0) if per else np.full(EDGES_NATS.size, np.nan))
    return np.array(curves)


def common_threshold(result: dict[str, Any], row: str) -> dict[str, Any]:
    """The one threshold best for all test worlds together (mean F1 over worlds), and that F1 +- SE."""
    curves = world_curves(result, row)
    mean = np.nanmean(curves, axis=0)
    j = int(np.nanargmax(mean))
    best = world_mean([float(v) for v in curves[:, j] if math.isfinite(v)])
    return {"threshold_nats": float(EDGES_NATS[j])} | best


def shares(result: dict[str, Any], row: str, key: str) -> dict[str, dict[str, Any]]:
    """Each class's (or distance bin's) share of ``row``'s false positives: mean +- SE over worlds."""
    names = next(iter(result["worlds"].values()))["rows"][row][0][key]
    per: dict[str, list[float | None]] = {name: [] for name in names}
    for entry in result["worlds"].values():
        totals = {name: sum(t[key][name] for t in entry["rows"][row]) for name in names}
        total = sum(totals.values())
        for name in names:
            per[name].append(totals[name] / total if total else None)
    return {name: world_mean(values) for name, values in per.items()}


def fp_rates(result: dict[str, Any], row: str) -> dict[str, dict[str, Any]]:
    """Each class's FP rate (its FP pixels over its pixels): mean +- SE over the worlds with it."""
    names = next(iter(result["worlds"].values()))["rows"][row][0]["class_pixels"]
    per: dict[str, list[float | None]] = {name: [] for name in names}
    for entry in result["worlds"].values():
        for name in names:
            pixels = sum(t["class_pixels"][name] for t in entry["rows"][row])
            fp = sum(t["class_fp"][name] for t in entry["rows"][row])
            per[name].append(fp / pixels if pixels else None)
    return {name: world_mean(values) for name, values in per.items()}


def feature_shifts(result: dict[str, Any], row: str, kind: str) -> dict[str, dict[str, Any]]:
    """Each feature's KS statistic for ``kind`` (water or dry) pixels in ``row``: mean +- SE over worlds."""
    return {
        name: world_mean([entry["feature_shift"][row][kind][name] for entry in result["worlds"].values()])
        for name in result["features"]
    }


# -- presentation ------------------------------------------------------------------------------------------


def findings(result: dict[str, Any]) -> list[str]:
    """What the numbers say: ranking, threshold, surfaces, distance and features, each from its figures."""
    worlds = len(result["worlds"])
    lines = []
    held_ap, own_ap = metric(result, "held_out", "ap"), metric(result, "interleaved", "ap")
    lines.append(
        f"ranking: average precision held out {fmt(held_ap)} against interleaved {fmt(own_ap)} "
        f"(paired {fmt(paired(result, 'ap'), sign=True)}, {worlds} test worlds): "
        + (
            "the features order a new world's pixels much worse, not only on the wrong side of the threshold"
            if (paired(result, "ap")["mean"] or 0.0) < -0.1
            else "the ordering of the pixels mostly survives on a new world"
        )
    )
    held_f1, own_f1 = metric(result, "held_out", "f1"), metric(result, "interleaved", "f1")
    common, best = common_threshold(result, "held_out"), metric(result, "held_out", "best_f1")
    gap = (own_f1["mean"] or 0.0) - (held_f1["mean"] or 0.0)
    won = (common["mean"] or 0.0) - (held_f1["mean"] or 0.0)
    verdict = (
        f"one recalibrated threshold wins back at most {100 * won / gap:.0f} % of the held-out loss"
        if gap > 0
        else "the held-out row loses nothing to the interleaved one here"
    )
    lines.append(
        f"threshold: held-out F1 {fmt(held_f1)} at the trained decision (0 nats), {fmt(common)} at the "
        f"one threshold best over the test worlds ({common['threshold_nats']:+g} nats, an oracle), "
        f"{fmt(best)} at each world's own best (an oracle); interleaved {fmt(own_f1)}: {verdict}"
    )
    fp_share = shares(result, "held_out", "class_fp")
    top = sorted(((v["mean"] or 0.0, k) for k, v in fp_share.items()), reverse=True)[:3]
    rates_held, rates_own = fp_rates(result, "held_out"), fp_rates(result, "interleaved")
    rises = [
        ((rates_held[k]["mean"] or 0.0) - (rates_own[k]["mean"] or 0.0), k)
        for k in rates_held
        if rates_held[k]["mean"] is not None and rates_own[k]["mean"] is not None
    ]
    line = "surfaces: the held-out false positives lie on "
    line += ", ".join(f"{k} {fmt(fp_share[k])}" for _, k in top)
    line += " (shares of the false-positive pixels)"
    if rises:
        most = max(rises)[1]
        line += (
            f"; the largest rise of a class's false-positive rate over the interleaved row is {most}'s, "
            f"from {fmt(rates_own[most])} to {fmt(rates_held[most])}"
        )
    lines.append(line)
    by_distance = shares(result, "held_out", "distance_fp")
    far = world_mean(
        [
            sum(_world_share(entry, "held_out", "distance_fp", k) or 0.0 for k in FAR_BINS)
            for entry in result["worlds"].values()
        ]
    )
    largest = max((v["mean"] or 0.0, k) for k, v in by_distance.items())[1]
    lines.append(
        f"distance: {fmt(far)} of the held-out false-positive pixels lie beyond {FAR_M:g} m; "
        f"the bin holding most is {largest} ({fmt(by_distance[largest])})"
    )
    for kind in ("water", "dry"):
        held, own = feature_shifts(result, "held_out", kind), feature_shifts(result, "interleaved", kind)
        order = sorted(((held[n]["mean"] or 0.0, n) for n in held), reverse=True)
        moved = [n for _, n in order if _exceeds(held[n], own[n])]
        stable = [n for _, n in order if n not in moved]
        lines.append(
            f"features ({kind} pixels): KS statistic against the training pool (within the world's own "
            "frames in brackets); moved between worlds more than within one (by two SE): "
            + (", ".join(f"{n} {fmt(held[n])} ({fmt(own[n])})" for n in moved) or "none")
            + "; not: "
            + (", ".join(f"{n} {fmt(held[n])} ({fmt(own[n])})" for n in stable) or "none")
        )
    return [line for line in lines if line]


def _exceeds(a: dict[str, Any], b: dict[str, Any]) -> bool:
    """Whether summary ``a`` lies above ``b`` by more than two standard errors of their difference."""
    if a["mean"] is None or b["mean"] is None:
        return False
    return a["mean"] - b["mean"] > 2 * math.hypot(a["se"] or 0.0, b["se"] or 0.0)


def _world_share(entry: dict[str, Any], row: str, key: str, name: str) -> float | None:
    totals = [sum(t[key][n] for t in entry["rows"][row]) for n in entry["rows"][row][0][key]]
    total = sum(totals)
    return sum(t[key][name] for t in entry["rows"][row]) / total if total else None


def summary_table(result: dict[str, Any]) -> Any:
    """Both rows: precision, recall, F1 at 0 nats, AP, the common and own best thresholds' F1."""
    from polarwater_experiments.tables import Column, Measured, Table

    def cell(summary: dict[str, Any]) -> Measured:
        return Measured(summary["mean"], summary["se"])

    rows = []
    for row in PROTOCOLS:
        common = common_threshold(result, row)
        rows.append(
            (
                row.replace("_", " "),
                *(cell(metric(result, row, key)) for key in ("precision", "recall", "f1", "ap")),
                cell(common),
                common["threshold_nats"],
                cell(metric(result, row, "best_f1")),
            )
        )
    return Table(
        f"Where the held-out F1 goes ({len(result['worlds'])} test worlds of {result['scenario']}, "
        f"{result['replicates']} replicate(s), with azimuth): mean +- SE over test worlds. AP: average "
        "precision (threshold-free). Common: the one threshold best over all test worlds; own: each "
        "world's best threshold; both are oracles chosen on the test worlds.",
        (
            Column("row"),
            Column("precision", fmt="{:.3f}"),
            Column("recall", fmt="{:.3f}"),
            Column("F1 (0 nats)", fmt="{:.3f}"),
            Column("AP", fmt="{:.3f}"),
            Column("F1 (common)", fmt="{:.3f}"),
            Column("common threshold", unit="nats", fmt="{:+.2f}"),
            Column("F1 (own best)", fmt="{:.3f}"),
        ),
        rows,
    )


def class_table(result: dict[str, Any]) -> Any:
    """False positives by surface class, both rows: share of the FP pixels and the class's FP rate."""
    from polarwater_experiments.tables import Column, Measured, Table

    held, own = shares(result, "held_out", "class_fp"), shares(result, "interleaved", "class_fp")
    rate_held, rate_own = fp_rates(result, "held_out"), fp_rates(result, "interleaved")
    rows = [
        (
            name,
            Measured(_pct(held[name]["mean"]), _pct(held[name]["se"])),
            Measured(_pct(own[name]["mean"]), _pct(own[name]["se"])),
            Measured(_pct(rate_held[name]["mean"]), _pct(rate_held[name]["se"])),
            Measured(_pct(rate_own[name]["mean"]), _pct(rate_own[name]["se"])),
        )
        for name in held
        if rate_held[name]["worlds"]
    ]
    rows.sort(key=lambda r: -(r[1].value or 0.0))
    return Table(
        "False positives by surface class (the shape each pixel's centre ray hits first; sky: none, "
        "a pixel below the fitted horizon that sees past the ground): the class's "
        "share of all false-positive pixels, and its false-positive rate (its FP pixels over its pixels), "
        "held out and interleaved; mean +- SE over the test worlds that show the class.",
        (
            Column("class"),
            Column("share of FP, held out", unit="%", fmt="{:.1f}"),
            Column("share of FP, interleaved", unit="%", fmt="{:.1f}"),
            Column("FP rate, held out", unit="%", fmt="{:.2f}"),
            Column("FP rate, interleaved", unit="%", fmt="{:.2f}"),
        ),
        rows,
    )


def _pct(value: float | None) -> float | None:
    return None if value is None else 100.0 * value


def feature_table(result: dict[str, Any]) -> Any:
    """KS statistic per feature, water and dry pixels, across worlds (held out) and within one world."""
    from polarwater_experiments.tables import Column, Measured, Table

    cells = {(row, kind): feature_shifts(result, row, kind) for row in PROTOCOLS for kind in ("water", "dry")}
    rows = [
        (name, *(Measured(cells[key][name]["mean"], cells[key][name]["se"]) for key in cells))
        for name in result["features"]
    ]
    return Table(
        "How far each feature's distribution moves: the two-sample KS statistic between a test world's "
        "test pixels and the training pool's pixels (held out) or the world's own training frames' "
        "(interleaved), water and dry ground pixels apart; mean +- SE over test worlds (0: the same "
        "distribution, 1: disjoint).",
        (
            Column("feature"),
            *(Column(f"{kind}, {row.replace('_', ' ')}", fmt="{:.2f}") for row, kind in cells),
        ),
        rows,
    )


def world_table(result: dict[str, Any]) -> Any:
    """Each test world: its sun, sky, exposure and puddles beside both rows' precision, F1 and AP."""
    from polarwater_experiments.tables import Column, Table

    keys = ("precision", "f1", "ap")
    held = {k: per_world(result, "held_out", k) for k in keys}
    own = {k: per_world(result, "interleaved", k) for k in keys}
    rows = []
    for name, entry in result["worlds"].items():
        v = entry["values"]
        rows.append(
            (
                name,
                v.get("sun_zenith_deg"),
                str(v.get("sky.model")),
                v.get("camera.exposure"),
                v.get("puddles.count"),
                *(held[k][name] for k in keys),
                *(own[k][name] for k in keys),
            )
        )
    return Table(
        "Per test world: drawn values beside the held-out and interleaved precision, F1 (0 nats) and AP "
        "(means over replicates).",
        (
            Column("world"),
            Column("sun zenith", unit="deg", fmt="{:.1f}"),
            Column("sky"),
            Column("exposure", fmt="{:.2f}"),
            Column("puddles", fmt="{:d}"),
            *(Column(f"{k}, held out", fmt="{:.3f}") for k in keys),
            *(Column(f"{k}, interleaved", fmt="{:.3f}") for k in keys),
        ),
        rows,
    )


def tables(result: dict[str, Any]) -> tuple[Any, ...]:
    """The summary, class, feature and per-world tables."""
    return summary_table(result), class_table(result), feature_table(result), world_table(result)


def markdown(result: dict[str, Any]) -> str:
    """The findings, then the tables."""
    from polarwater_experiments.tables import study_markdown

    heading = f"Error anatomy: where the held-out F1 goes ({result['scenario']}, {result['size']})"
    return study_markdown(heading, findings(result), tables(result))


FIGURE_CAPTION = (
    "Left: F1 against the decision threshold on the log-likelihood ratio, mean over the test worlds "
    "(band: SE over worlds), for models trained on other worlds (held out) and on the world's own "
    "training frames (interleaved); the dashed line is the trained decision (0 nats). Look at how far "
    "the held-out curve's peak lies from 0 and how far below the interleaved one it stays. Middle: "
    "where the held-out false positives lie, by surface class. Right: how far each feature's "
    "distribution moves between worlds (KS statistic, water pixels) against within a world."
)


def plot_anatomy(result: dict[str, Any], path: str | Path) -> Path:
    """The figure of :data:`FIGURE_CAPTION`."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from polarwater_detector.fileio import write_figure

    fig, axes = plt.subplots(1, 3, figsize=(15, 4.2))
    colours = {"held_out": "tab:red", "interleaved": "tab:blue"}
    for row in PROTOCOLS:
        curves = world_curves(result, row)
        mean = np.nanmean(curves, axis=0)
        counts = np.maximum(np.sum(np.isfinite(curves), axis=0), 1)
        se = np.nanstd(curves, axis=0, ddof=min(1, curves.shape[0] - 1)) / np.sqrt(counts)
        axes[0].plot(EDGES_NATS, mean, color=colours[row], label=row.replace("_", " "))
        axes[0].fill_between(EDGES_NATS, mean - se, mean + se, color=colours[row], alpha=0.2)
    axes[0].axvline(0.0, color="0.3", ls="--", lw=0.8)
    axes[0].set(xlabel="threshold on the log-likelihood ratio [nats]", ylabel="F1", xlim=(-20, 20))
    axes[0].legend()
    held = shares(result, "held_out", "class_fp")
    ranked = sorted((k for k in held if (held[k]["mean"] or 0.0) > 0), key=lambda k: -held[k]["mean"])[:10]
    axes[1].barh(
        ranked[::-1],
        [100 * (held[k]["mean"] or 0.0) for k in ranked[::-1]],
        xerr=[100 * (held[k]["se"] or 0.0) for k in ranked[::-1]],
        color="tab:red",
    )
    axes[1].set(xlabel="share of the held-out false-positive pixels [%]")
    names = result["features"]
    x = np.arange(len(names))
    for offset, row in ((-0.2, "held_out"), (0.2, "interleaved")):
        shift = feature_shifts(result, row, "water")
        axes[2].bar(
            x + offset,
            [shift[n]["mean"] or 0.0 for n in names],
            0.4,
            yerr=[shift[n]["se"] or 0.0 for n in names],
            color=colours[row],
            label=row.replace("_", " "),
        )
    axes[2].set(xticks=x, xticklabels=names, ylabel="KS statistic, water pixels", ylim=(0, 1))
    axes[2].legend()
    write_figure(path, fig, dpi=100, bbox_inches="tight")
    plt.close(fig)
    return Path(path)


def sections(out: Path) -> list[Any]:
    """The report's section, from ``error_anatomy/error_anatomy.json``."""
    from polarwater_experiments.report import StudyPage

    page = StudyPage(
        "error_anatomy",
        "Error anatomy: where the held-out F1 goes",
        "error anatomy",
        findings,
        tables,
        plot_anatomy,
        FIGURE_CAPTION,
    )
    return page.sections(out)
