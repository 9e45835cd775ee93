"""Generalization: the detector scored on worlds it has not seen, with errors over worlds and seeds.

Worlds are drawn from a scenario (:mod:`polarwater_simulator.scenario`) and rendered as the
sequences of one folder; each world's role (``train`` or ``test``) is fixed by its index. Every
test world's own ``test`` split is scored three ways, so the rows differ only in what was
trained on:

``interleaved``
    trained on the same world's ``train`` split, whose frames lie between the test frames a
    fraction of a metre away (the single-world protocol of Table I, kept as a labelled row);
``held_out``
    trained on ``K`` of the training worlds (all their listed frames), drawn afresh for each
    replicate, so the replicates vary the world draw and the training seed together;
``stretch`` (one long world of the scenario)
    trained on the first stretch of its drive and scored on frames ``stretch_gap_m`` beyond it
    (:class:`~polarwater_detector.layout.SequenceLayout`, ``split: stretch``). The gap is 200 m,
    twice the view range: at 100 m the leak check found a puddle of the test stretch in the
    training frames' instance maps (a far puddle is a few pixels, but it is seen).

A metric's value per (replicate, test world) forms a matrix; its summary gives the mean, the
standard error over worlds (of the per-world means), over replicates (of the per-replicate
means) and their root sum of squares, the figure's error. The range study is the held-out
models' detection rate per distance bin, averaged per world and then over the test worlds.
Every split is checked for leaks (:mod:`polarwater_experiments.splits`) before it is scored.
The stress axes come from the worlds' own draws: the test worlds are grouped by a drawn value
(sun zenith, sky model, sky polarization pattern, noise), with the difference of the groups'
means and its Welch standard error.
"""

from __future__ import annotations

import itertools
import logging
import math
import time
from dataclasses import asdict, dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np
from polarwater_detector.dataset import load_split
from polarwater_detector.evaluate import DISTANCE_EDGES_M
from polarwater_detector.fileio import ensure_folder, write_json, write_text
from polarwater_detector.intrinsics import zed_focal_px
from polarwater_experiments.dataset_card import dataset_card, plot_dataset_card
from polarwater_experiments.dataset_card import summary as card_summary
from polarwater_experiments.runs import (
    BUDGET_SPP,
    WITH_AZIMUTH,
    WITHOUT_AZIMUTH,
    geometry_cache,
    temporal_settings,
)
from polarwater_experiments.splits import check_no_leak, split_leaks
from polarwater_experiments.tables import round_to_uncertainty
from tqdm import tqdm

logger = logging.getLogger(__name__)
METRICS = ("accuracy", "recall", "precision", "f1")
FEATURE_SETS = {"without_azimuth": WITHOUT_AZIMUTH, "with_azimuth": WITH_AZIMUTH}


@dataclass(frozen=True)
class WorldSet:
    """A size of the study: resolution, spp, listed frames and worlds, training replicates.

    ``layout`` ``real`` renders each world's history frames (the benchmark set's layout);
    ``compact`` does not. ``train_worlds`` is K, the training worlds of one held-out replicate.
    ``keep_stokes`` keeps each frame's Stokes truth and OIDN guides (the film-frame recapture reads them).
    """

    name: str
    width: int
    height: int
    spp: int
    frames: int
    worlds: int
    replicates: int
    train_worlds: int
    layout: str = "compact"
    stretch_frames: int = 40
    stretch_spacing_m: float = 12.0
    stretch_gap_m: float = 200.0
    keep_stokes: bool = False

    def overrides(self) -> dict[str, Any]:
        """Scene overrides of every world: resolution, spp, layout, listed frames."""
        if self.layout == "real" and self.name == "paper":
            return {}  # the benchmark set as `polarwater render --scenario NAME --worlds N` renders it
        return {
            "camera": {"width": self.width, "height": self.height, "focal_px": zed_focal_px(self.width)},
            "render": {
                "spp": self.spp,
                "layout": self.layout,
                "stokes_layers": self.keep_stokes,
                "guides": self.keep_stokes,
            },
            "drive": {"frames": self.frames},
        }


SIZES = {
    "quick": WorldSet(
        "quick", 320, 180, 4, 3, 4, 2, 1, stretch_frames=14, stretch_spacing_m=30.0, keep_stokes=True
    ),
    "reduced": WorldSet("reduced", 640, 360, BUDGET_SPP, 8, 32, 4, 8, keep_stokes=True),
    "paper": WorldSet("paper", 1280, 720, BUDGET_SPP, 20, 50, 4, 8, layout="real"),
}
"""``quick`` for the tests; ``reduced`` 640x360 at the measured budget, 32 worlds of 8 frames,
with half-float Stokes and OIDN's guides kept so that the film frame can be recaptured;
``paper`` the benchmark set (1280x720, 50 worlds of 20 frames in the real layout)."""


def draw(scenario_name: str, size: WorldSet, worlds: int | None = None) -> tuple[Any, list[Any]]:
    """The scenario and its first ``worlds`` worlds at ``size``."""
    from polarwater_simulator.scenario import draw_worlds, load_scenario

    scenario = load_scenario(scenario_name)
    return scenario, draw_worlds(scenario, worlds or size.worlds, overrides=size.overrides())


def render_worlds(out: Path, variant: str, scenario: Any, worlds: list[Any], progress: bool = True) -> Path:
    """Render (or finish) the worlds into ``out``; returns ``out``."""
    from polarwater_simulator.generate import generate_many
    from polarwater_simulator.scenario import scenario_record

    generate_many(
        [w.config for w in worlds],
        out,
        variant,
        progress=progress,
        scenario=scenario_record(scenario, worlds),
    )
    return out


def render_rate(folder: Path) -> dict[str, Any] | None:
    """Frames rendered per hour, from the folder's ``timings.json`` (every frame's total, set-up included)."""
    import json

    path = folder / "timings.json"
    if not path.is_file():
        return None
    frames = json.loads(path.read_text()).get("frames", {})
    totals = [float(t.get("total_s", 0.0)) for t in frames.values()]
    if not totals or sum(totals) <= 0:
        return None
    return {
        "frames": len(totals),
        "seconds": sum(totals),
        "frames_per_hour": 3600.0 * len(totals) / sum(totals),
    }


def complete_worlds(folder: Path, worlds: list[Any], roles: tuple[str, ...] = ("train", "test")) -> list[Any]:
    """The leading worlds whose every frame is on disk (its metadata, written last), as drawn.

    A benchmark set rendered in part is scored on the worlds finished so far; at least two worlds
    of each of ``roles`` must be complete (a range set's worlds are all test worlds: ``("test",)``).

    A record an older polarwater wrote (before keys with defaults were added) is the same world
    when today's schema reads it as the drawn one (:func:`~polarwater_simulator.generate.same_scene_record`).

    Raises
    ------
    DataError
        Fewer than two worlds of a role in ``roles`` are complete, or a world on disk is another
        scene than the one drawn (another scenario or seed).
    """
    from polarwater_detector.errors import DataError
    from polarwater_detector.fileio import read_json
    from polarwater_detector.layout import meta_path, scene_path
    from polarwater_simulator.generate import same_scene_record

    done = []
    for world in worlds:
        seq = world.config.sequence
        if not all((folder / meta_path(world.name, f)).is_file() for f in seq.rendered_frames):
            break
        record = read_json(folder / scene_path(world.name), "scene record")
        if not same_scene_record(record, world.config.model_dump(mode="json")):
            raise DataError(f"{folder / scene_path(world.name)}: not the world this scenario and seed draw")
        done.append(world)
    done_roles = [w.role for w in done]
    if any(done_roles.count(role) < 2 for role in roles):
        need = " and ".join(f"two {role}" for role in roles)
        raise DataError(f"{folder}: {len(done)} complete world(s); the study needs {need} worlds")
    logger.info("%s: scoring the %d complete worlds of %d", folder, len(done), len(worlds))
    return done


def stretch_scene(scenario: Any, size: WorldSet) -> Any:
    """World 0 of the scenario as one long drive split by stretch (its own sequence ``<name>_stretch``)."""
    from polarwater_simulator.scenario import draw_world
    from polarwater_simulator.scene_config import parse_scene

    base = draw_world(scenario, 0, overrides=size.overrides()).config
    route = (size.stretch_frames - 1) * size.stretch_spacing_m
    data = base.model_dump(mode="json")
    data["name"] = f"{scenario.name}_stretch"
    speed = data["drive"]["speed_mps"]
    data["drive"] |= {
        "frames": size.stretch_frames,
        "fps": speed / size.stretch_spacing_m,
        "split": "stretch",
        "split_gap_m": size.stretch_gap_m,
        "test_fraction": 0.5,
        "history_frames": 0,
    }
    data["render"]["layout"] = "compact"
    reach = data["puddles"]["distance_m"]["max"]
    data["puddles"]["distance_m"] = {"min": data["puddles"]["distance_m"]["min"], "max": route + reach}
    data["puddles"]["count"] = int(round(data["puddles"]["count"] * (route + reach) / reach))
    data["puddles"]["spots"] = []
    data["ground"]["length_m"] = data["drive"]["start_m"] + route + reach + 50.0
    return parse_scene(data, f"{scenario.source} (stretch world)")


# -- summaries ---------------------------------------------------------------------------------------------


def summarize(matrix: list[list[float | None]]) -> dict[str, Any]:
    """Mean of a (replicate x world) matrix and its standard errors over worlds, replicates and both.

    ``None`` cells (a metric undefined on a world) are left out.

    >>> s = summarize([[0.8, 0.6], [0.7, 0.5]])
    >>> round(s["mean"], 3), round(s["se_worlds"], 3), round(s["se_replicates"], 3), round(s["se"], 3)
    (0.65, 0.1, 0.05, 0.112)
    """
    values = np.array([[np.nan if v is None else float(v) for v in row] for row in matrix], dtype=float)
    finite = np.isfinite(values)
    if not finite.any():
        return {
            "mean": None,
            "se": None,
            "se_worlds": None,
            "se_replicates": None,
            "worlds": 0,
            "replicates": 0,
        }
    per_world = np.array([col[np.isfinite(col)].mean() for col in values.T if np.isfinite(col).any()])
    per_replicate = np.array([row[np.isfinite(row)].mean() for row in values if np.isfinite(row).any()])
    se_w = _se(per_world)
    se_r = _se(per_replicate)
    parts = [s for s in (se_w, se_r) if s is not None]
    return {
        "mean": float(np.nanmean(values)),
        "se": float(math.sqrt(sum(s * s for s in parts))) if parts else None,
        "se_worlds": se_w,
        "se_replicates": se_r,
        "worlds": int(per_world.size),
        "replicates": int(per_replicate.size),
    }


def _se(values: np.ndarray) -> float | None:
    return float(values.std(ddof=1) / math.sqrt(values.size)) if values.size > 1 else None


def metric_matrix(cells: list[list[dict[str, Any]]], metric: str, temporal: bool = False) -> list[list[Any]]:
    """One metric of every (replicate, world) report, single-frame or temporally filtered."""
    return [
        [(c.get("temporal") or {}).get(metric) if temporal else c.get(metric) for c in row] for row in cells
    ]


def summarize_cells(cells: list[list[dict[str, Any]]]) -> dict[str, Any]:
    """:func:`summarize` of every metric, single-frame and temporal, and of the range bins."""
    out: dict[str, Any] = {"single": {}, "temporal": {}}
    for kind in out:
        temporal = kind == "temporal"
        for metric in METRICS:
            out[kind][metric] = summarize(metric_matrix(cells, metric, temporal))
        out[kind]["per_distance"] = range_bins(cells, temporal)
    return out


def range_bins(cells: list[list[dict[str, Any]]], temporal: bool = False) -> list[dict[str, Any]]:
    """Detection rate per distance bin: mean over replicates per world, then mean +- SE over worlds."""
    bins = []
    for index, (low, high) in enumerate(itertools.pairwise(DISTANCE_EDGES_M)):
        s = summarize(bin_matrix(cells, index, temporal))
        bins.append({"min_m": float(low), "max_m": float(high), **s})
    return bins


def bin_matrix(cells: list[list[dict[str, Any]]], index: int, temporal: bool = False) -> list[list[Any]]:
    """The (replicate x world) detection rates of distance bin ``index`` (None: no water in it)."""
    empty: list[dict[str, Any]] = [{}] * (len(DISTANCE_EDGES_M) - 1)
    reports = [[(c.get("temporal") or {}) if temporal else c for c in row] for row in cells]
    return [[r.get("per_distance", empty)[index].get("detection_rate") for r in row] for row in reports]


def world_rates(cells: list[list[dict[str, Any]]], index: int, temporal: bool = False) -> list[float]:
    """Each world's rate in bin ``index``, the mean over replicates (worlds with water only)."""
    rates = [_nanmean(list(column)) for column in zip(*bin_matrix(cells, index, temporal), strict=True)]
    return [r for r in rates if math.isfinite(r)]


RANGE_TARGET_SE = 0.05
"""The range study's target: the detection rate's standard error in every bin of :data:`RANGE_TARGET_M`."""
RANGE_TARGET_M = (3.0, 60.0)
"""The distances [m] whose bins the target covers."""


def worlds_for_target(
    se: float | None, worlds: int, target: float = RANGE_TARGET_SE, se_replicates: float | None = None
) -> int | None:
    """Test worlds a bin needs for its standard error to reach ``target``, at today's spread.

    ``worlds`` is the number of test worlds the SE ``se`` came from. The worlds with water in a
    bin grow in proportion to the test worlds, and the part of the SE over worlds falls as
    1/sqrt(n). The part over training replicates (``se_replicates``, :func:`summarize`: ``se`` is
    the root sum of squares of both) does not fall with more test worlds, so the study needs
    ``ceil(worlds (se^2 - se_r^2) / (target^2 - se_r^2))`` test worlds, and none are enough
    (``None``) when the replicates' part alone reaches the target (:func:`replicates_for_target`
    says how many replicates would do then). ``None`` without an SE.

    >>> worlds_for_target(0.10, 8), worlds_for_target(0.04, 8), worlds_for_target(None, 1)
    (32, 8, None)
    >>> worlds_for_target(0.06, 8, se_replicates=0.03), worlds_for_target(0.06, 8, se_replicates=0.05)
    (14, None)
    """
    if se is None or worlds < 2:
        return None
    if se <= target:
        return worlds
    replicate_part = (se_replicates or 0.0) ** 2
    if replicate_part >= target**2:
        return None
    return math.ceil(worlds * (se**2 - replicate_part) / (target**2 - replicate_part) - 1e-9)


def replicates_for_target(
    se_replicates: float | None, replicates: int, se_worlds: float | None, target: float = RANGE_TARGET_SE
) -> int | None:
    """Training replicates a bin needs for its SE to reach ``target`` at today's test worlds.

    The replicates' part of the SE falls as 1/sqrt(replicates), the worlds' part stays:
    ``ceil(replicates se_r^2 / (target^2 - se_w^2))``; ``None`` when the worlds' part alone reaches
    the target (more test worlds are needed first) or without both parts.

    >>> replicates_for_target(0.06, 4, 0.02), replicates_for_target(0.06, 4, 0.05)
    (7, None)
    """
    if se_replicates is None or se_worlds is None or replicates < 2 or se_worlds >= target:
        return None
    return max(replicates, math.ceil(replicates * se_replicates**2 / (target**2 - se_worlds**2) - 1e-9))


def range_target(bins: list[dict[str, Any]], test_worlds: int) -> dict[str, Any]:
    """The bins of :data:`RANGE_TARGET_M`: how many meet the target, the widest, what would reach it.

    A bin meets the target only with an SE over worlds: with water in one world the bin's SE is the
    replicates' alone, and says nothing of the spread between worlds. ``worlds_needed``: the test
    worlds that would bring every bin to the target (:func:`worlds_for_target`), ``None`` when the
    training replicates' part of some bin's SE reaches it alone; ``replicates_limited``: how many
    bins those are; ``replicates_needed``: the training replicates that would bring every bin to the
    target at today's test worlds (:func:`replicates_for_target`), ``None`` when some bin needs more
    worlds first.
    """
    low, high = RANGE_TARGET_M
    inside = [b for b in bins if b["min_m"] >= low and b["max_m"] <= high]
    met = sum(b["se"] is not None and b["se"] <= RANGE_TARGET_SE and b.get("worlds", 0) >= 2 for b in inside)
    known = [b for b in inside if b["se"] is not None]
    needed = [worlds_for_target(b["se"], test_worlds, se_replicates=b.get("se_replicates")) for b in known]
    short = [b for b in known if b["se"] > RANGE_TARGET_SE]
    replicates = [
        replicates_for_target(b.get("se_replicates"), b.get("replicates", 0), b.get("se_worlds"))
        for b in short
    ]
    worst = max(known, key=lambda b: b["se"], default=None)
    return {
        "target_se": RANGE_TARGET_SE,
        "bins": len(inside),
        "met": int(met),
        "worst": None if worst is None else {k: worst[k] for k in ("min_m", "max_m", "se", "worlds")},
        "worlds_needed": None if None in needed else max((n for n in needed if n is not None), default=None),
        "replicates_limited": int(sum(n is None for n in needed)),
        "replicates_needed": None
        if not short or None in replicates
        else max(r for r in replicates if r is not None),
    }


def target_needs(target: dict[str, Any], what: str = "test worlds") -> str:
    r"""What would bring a row's bins to the SE target (:func:`range_target`), in words.

    >>> target_needs({"worlds_needed": 60, "replicates_limited": 0, "replicates_needed": 5})
    'about 60 test worlds would reach it at this spread'
    >>> short = {"worlds_needed": None, "replicates_limited": 2, "replicates_needed": 9, "target_se": 0.05}
    >>> print(target_needs(short).replace("; ", ";\n"))
    more test worlds alone cannot reach it: in 2 bins the training replicates' part of the SE is 0.05 or more;
    about 9 training replicates would, at these test worlds
    """
    if target["worlds_needed"] is not None:
        return f"about {target['worlds_needed']} {what} would reach it at this spread"
    limited = target["replicates_limited"]
    text = (
        f"more {what} alone cannot reach it: in {limited} bin{'s' if limited != 1 else ''} the training "
        f"replicates' part of the SE is {target['target_se']:g} or more"
    )
    if target["replicates_needed"] is not None:
        return text + f"; about {target['replicates_needed']} training replicates would, at these {what}"
    return text + "; it needs more replicates and more worlds both"


def group_difference(values_a: list[float], values_b: list[float]) -> dict[str, Any]:
    """Means of two groups of worlds, their difference and its Welch standard error.

    >>> d = group_difference([0.8, 0.9], [0.6, 0.7])
    >>> round(d["difference"], 3), round(d["se"], 3)
    (0.2, 0.071)
    """
    a, b = np.asarray(values_a, dtype=float), np.asarray(values_b, dtype=float)
    a, b = a[np.isfinite(a)], b[np.isfinite(b)]
    if a.size < 2 or b.size < 2:
        return {
            "mean_a": None,
            "mean_b": None,
            "difference": None,
            "se": None,
            "n_a": int(a.size),
            "n_b": int(b.size),
        }
    se = math.sqrt(a.var(ddof=1) / a.size + b.var(ddof=1) / b.size)
    return {
        "mean_a": float(a.mean()),
        "mean_b": float(b.mean()),
        "difference": float(a.mean() - b.mean()),
        "se": se,
        "n_a": int(a.size),
        "n_b": int(b.size),
    }


# -- the protocols -------------------------------------------------------------------------------------------


def score_world(model: Any, data: Path, world: str, cache: Any, temporal: bool = True) -> dict[str, Any]:
    """Score ``world``'s test split; the report keeps the metrics, bins and counts (:func:`_strip`).

    ``temporal`` adds the temporally filtered scores (the world needs its history frames).
    """
    from polarwater_detector.evaluate import evaluate

    report = evaluate(
        model,
        data,
        world,
        "test",
        temporal=temporal,
        cache=cache,
        temporal_config=temporal_settings(data, world),
    )
    return _strip(report)


def _strip(report: dict[str, Any]) -> dict[str, Any]:
    temporal = report.get("temporal")
    out = {k: report.get(k) for k in (*METRICS, "per_distance", "frames", "skipped")}
    if temporal:
        out["temporal"] = {k: temporal.get(k) for k in (*METRICS, "per_distance")}
    return out


def interleaved_cells(
    data: Path, tests: list[str], features: tuple[str, ...], replicates: int, cache: Any, bar: Any
) -> list[list[dict[str, Any]]]:
    """Each test world scored by models trained on its own ``train`` split (one per seed)."""
    from polarwater_detector.errors import TrainingDataError
    from polarwater_detector.training import train

    cells = []
    for seed in range(replicates):
        row = []
        for world in tests:
            try:
                model = train(data, world, "train", features=features, seed=seed, cache=cache)
            except TrainingDataError as exc:  # no usable training frame in this world: an empty cell
                logger.warning("interleaved row, %s: %s", world, exc)
                row.append(_empty_cell(str(exc)))
            else:
                row.append(score_world(model, data, world, cache))
            bar.update(1)
        cells.append(row)
    return cells


def _empty_cell(reason: str) -> dict[str, Any]:
    bins = [{"detection_rate": None} for _ in DISTANCE_EDGES_M[1:]]
    cell: dict[str, Any] = {m: None for m in METRICS} | {"per_distance": bins, "error": reason}
    return cell | {"temporal": {m: None for m in METRICS} | {"per_distance": bins}}


def training_draw(pool: list[str], k: int, replicate: int) -> list[str]:
    """The ``k`` training worlds of held-out replicate ``replicate`` (a seeded draw from ``pool``).

    >>> training_draw(["a", "b", "c"], 2, 0) == training_draw(["a", "b", "c"], 2, 0)
    True
    """
    rng = np.random.default_rng(np.random.SeedSequence(20, spawn_key=(replicate,)))
    return sorted(rng.choice(pool, size=min(k, len(pool)), replace=False).tolist())


def held_out_cells(
    data: Path,
    pool: list[str],
    tests: list[str],
    features: tuple[str, ...],
    size: WorldSet,
    cache: Any,
    bar: Any,
) -> tuple[list[list[dict[str, Any]]], list[list[str]]]:
    """Each test world scored by models trained on K other worlds (a fresh draw and seed per replicate)."""
    from polarwater_detector.training import train

    cells, draws = [], []
    for replicate in range(size.replicates):
        worlds = training_draw(pool, size.train_worlds, replicate)
        model = train(data, worlds, ("train", "test"), features=features, seed=replicate, cache=cache)
        cells.append([score_world(model, data, world, cache) for world in tests])
        draws.append(worlds)
        bar.update(len(tests))
    return cells, draws


@dataclass
class HeldOutSet:
    """A scenario's complete worlds at a world-set size, checked for leaks and ready to train and score.

    ``tests`` are the test worlds (drawn :class:`~polarwater_simulator.scenario.World` objects);
    ``draws`` the training worlds of each replicate (:func:`training_draw`), as the held-out row draws them.
    """

    scenario: Any
    world_set: WorldSet
    folder: Path
    worlds: list[Any]
    pool: list[str]
    tests: list[Any]
    cache: Any
    draws: list[list[str]]
    variant: str


def held_out_set(
    out: Path,
    set_name: str,
    replicates: int,
    scenario: str,
    data: str | Path | None,
    progress: bool,
    worlds: int | None = None,
) -> HeldOutSet:
    """Render (into ``out/worlds``) or read (``data``) the worlds of ``SIZES[set_name]``; check the splits.

    ``worlds`` keeps only the first so many of the set (of those complete).
    """
    from polarwater_simulator.backend import choose_variant

    world_set = SIZES[set_name]
    variant = choose_variant()
    scenario_obj, drawn = draw(scenario, world_set, worlds)
    folder = Path(data) if data is not None else out / "worlds" / scenario_obj.name
    if data is None:
        render_worlds(folder, variant, scenario_obj, drawn, progress)
    drawn = complete_worlds(folder, drawn)
    pool = [w.name for w in drawn if w.role == "train"]
    tests = [w for w in drawn if w.role == "test"]
    check_splits(folder, pool, [w.name for w in tests])
    draws = [training_draw(pool, world_set.train_worlds, r) for r in range(replicates)]
    return HeldOutSet(
        scenario_obj, world_set, folder, drawn, pool, tests, geometry_cache(folder), draws, variant
    )


def check_splits(data: Path, pool: list[str], tests: list[str]) -> dict[str, Any]:
    """Leak checks: held-out worlds share nothing with the training pool; the interleaved row shares a world.

    The interleaved row is meant to share its world (it is labelled so); the check records what
    it shares, which is also the proof that the check can find a leak.
    """
    train = load_split(data, pool, ("train", "test"))
    test = load_split(data, tests, "test")
    held = check_no_leak(train, test, f"{data}: held-out worlds")
    own = split_leaks(load_split(data, tests, "train"), test)
    if not own.worlds:
        raise AssertionError("the interleaved row should share each world between train and test")
    return {"held_out": held.describe(), "interleaved": own.describe()}


def world_values(worlds: list[Any]) -> dict[str, dict[str, Any]]:
    """Each world's drawn values, with its sun zenith [deg] and the stress axes' values resolved.

    The sun's zenith is resolved for a site too; the axes' values are the world's scene's, drawn or not.
    """
    from polarwater_simulator.world import sun_position

    return {
        w.name: {
            **w.drawn,
            "sun_zenith_deg": sun_position(w.config).zenith_deg,
            "sky.model": w.config.sky.model,
            "sky.polarization": w.config.sky.polarization,
            "camera.noise.enabled": w.config.camera.noise.enabled,
            "camera.polarizer.efficiency": w.config.camera.polarizer.efficiency,
            "sky.tau_550": w.config.sky.tau_550,
            "ground.kind": w.config.ground.kind,
        }
        for w in worlds
    }


NUMERIC_AXES = (
    ("sun zenith", "sun_zenith_deg", "deg"),
    ("puddle size", "puddles.diameter_m.max", "m"),
    ("film efficiency", "camera.polarizer.efficiency", ""),
    ("sky turbidity", "sky.tau_550", ""),
)
"""Stress axes over a drawn number: (name, world value key, unit); the test worlds split at its median."""

CHOICE_AXES = (
    ("sky model", "sky.model", "cie_clear", "rayleigh"),
    ("sky polarization", "sky.polarization", "rayleigh", "berry"),
    ("sensor noise", "camera.noise.enabled", False, True),
    ("ground", "ground.kind", "asphalt", "gravel"),
)
"""Stress axes over a drawn choice: (name, world value key, value of group a, value of group b)."""


def axis_groups(
    tests: list[str], values: dict[str, dict[str, Any]]
) -> list[tuple[str, list[str], list[str], str, str]]:
    """The stress axes this set of test worlds spans: (name, group a, group b, label a, label b).

    A number splits at the test worlds' median (a: at or below); an axis is left out when a
    world lacks its value (an older scenario) or a group would hold fewer than two worlds.

    >>> v = {w: {"sky.tau_550": t} for w, t in zip("abcd", (0.1, 0.2, 0.3, 0.4))}
    >>> [(n, a, b, la) for n, a, b, la, _ in axis_groups(list("abcd"), v)]
    [('sky turbidity', ['a', 'b'], ['c', 'd'], '<= 0.25')]
    """
    out = []
    for name, key, unit in NUMERIC_AXES:
        if not all(isinstance(values[w].get(key), int | float) for w in tests):
            continue
        median = float(np.median([values[w][key] for w in tests]))
        shown = f"{median:.3g}" + (f" {unit}" if unit else "")
        group_a = [w for w in tests if values[w][key] <= median]
        out.append((name, group_a, [w for w in tests if w not in group_a], f"<= {shown}", f"> {shown}"))
    for name, key, value_a, value_b in CHOICE_AXES:
        group_a = [w for w in tests if values[w].get(key) == value_a]
        group_b = [w for w in tests if values[w].get(key) == value_b]
        out.append((name, group_a, group_b, _label(value_a), _label(value_b)))
    return [axis for axis in out if len(axis[1]) >= 2 and len(axis[2]) >= 2]


def _label(value: Any) -> str:
    return {False: "off", True: "on"}.get(value, str(value)) if isinstance(value, bool) else str(value)


def stress_axes(
    cells: list[list[dict[str, Any]]], tests: list[str], values: dict[str, dict[str, Any]]
) -> list[dict[str, Any]]:
    """The test worlds grouped by a drawn value: F1 and near/far detection rates per group, and the move."""
    per_world: dict[str, dict[str, Any]] = {
        w: {
            "f1": _nanmean([row[i].get("f1") for row in cells]),
            "rates": [
                _nanmean([row[i]["per_distance"][b]["detection_rate"] for row in cells])
                for b in range(len(DISTANCE_EDGES_M) - 1)
            ],
        }
        for i, w in enumerate(tests)
    }
    out = []
    for name, group_a, group_b, label_a, label_b in axis_groups(tests, values):
        out.append(
            {
                "axis": name,
                "a": label_a,
                "b": label_b,
                "f1": group_difference(
                    [per_world[w]["f1"] for w in group_a], [per_world[w]["f1"] for w in group_b]
                ),
                "rates": [
                    {
                        "min_m": float(DISTANCE_EDGES_M[b]),
                        "max_m": float(DISTANCE_EDGES_M[b + 1]),
                        **group_difference(
                            [per_world[w]["rates"][b] for w in group_a],
                            [per_world[w]["rates"][b] for w in group_b],
                        ),
                    }
                    for b in range(len(DISTANCE_EDGES_M) - 1)
                ],
            }
        )
    return out


def _nanmean(values: list[Any]) -> float:
    finite = [float(v) for v in values if v is not None and math.isfinite(float(v))]
    return float(np.mean(finite)) if finite else math.nan


def per_world_means(
    cells: list[list[dict[str, Any]]], tests: list[str], temporal: bool = False
) -> dict[str, dict[str, float]]:
    """Each test world's metrics (single frame; ``temporal``: filtered), averaged over the replicates.

    NaN where a metric is undefined in every replicate.
    """
    matrices = {m: metric_matrix(cells, m, temporal) for m in METRICS}
    return {w: {m: _nanmean([row[i] for row in matrices[m]]) for m in METRICS} for i, w in enumerate(tests)}


def curve_sizes(pool: int, k: int) -> list[int]:
    """The training-world counts of the curve: the powers of two below the pool, the pool, and the study's K.

    >>> curve_sizes(14, 8), curve_sizes(3, 8), curve_sizes(1, 8)
    ([1, 2, 4, 8, 14], [1, 2, 3], [1])
    """
    powers = {2**i for i in range(pool.bit_length()) if 2**i <= pool}
    return sorted(powers | {pool, min(k, pool)})


def training_curve(
    data: Path,
    pool: list[str],
    tests: list[str],
    size: WorldSet,
    cache: Any,
    study_cells: list[list[dict[str, Any]]],
    bar: Any,
) -> dict[str, Any]:
    """Held-out Table I (with azimuth) against the number K of training worlds.

    Each K has its own seeded draws of K worlds from the pool (:func:`training_draw`), a training
    seed per replicate; the study's own K reuses the held-out row's cells. A step is the paired
    per-world move of F1 from one K to the next, with its standard error over the test worlds, so a
    reader sees whether more training worlds still pay at the pool's size.
    """
    study_k = min(size.train_worlds, len(pool))
    rows: dict[str, Any] = {}
    per_world: dict[str, dict[str, dict[str, float]]] = {}
    for k in curve_sizes(len(pool), size.train_worlds):
        if k == study_k:
            cells = study_cells
        else:
            cells, _ = held_out_cells(
                data, pool, tests, WITH_AZIMUTH, replace(size, train_worlds=k), cache, bar
            )
        kinds = ("single", "temporal")
        rows[str(k)] = {
            kind: {m: summarize(metric_matrix(cells, m, kind == "temporal")) for m in METRICS}
            for kind in kinds
        }
        per_world[str(k)] = per_world_means(cells, tests)
    steps = [
        {"from": int(a), "to": int(b), **paired_difference(per_world[b], per_world[a], "f1")}
        for a, b in itertools.pairwise(rows)
    ]
    return {"ks": [int(k) for k in rows], "rows": rows, "per_world": per_world, "steps": steps}


def film_frame_row(
    out: Path, folder: Path, pool: list[str], tests: list[str], size: WorldSet, progress: bool
) -> dict[str, Any]:
    """The realism study's film-frame comparison under the held-out protocol.

    Every world is recorded again from its stored Stokes truth through each film
    (:func:`polarwater_experiments.realism.recapture`: the lens-plane dichroic film, and the former
    fixed angle in the per-ray frame), so that only the film differs; each copy is scored by the
    held-out protocol with azimuth (the same training draws and seeds). The move is the mean over
    test worlds of the per-world difference (lens plane minus per ray), with its standard error
    over worlds.
    """
    from polarwater_experiments.realism import FILMS, recapture

    rows: dict[str, Any] = {}
    per_world: dict[str, dict[str, dict[str, float]]] = {}
    for film in FILMS:
        data = recapture(folder, out / "film_frame" / film, film, [*pool, *tests])
        cache = geometry_cache(data)
        total = size.replicates * len(tests)
        with tqdm(total=total, desc=f"film {film}", unit="score", disable=not progress) as bar:
            cells, _ = held_out_cells(data, pool, tests, WITH_AZIMUTH, size, cache, bar)
        rows[film] = summarize_cells(cells)
        per_world[film] = per_world_means(cells, tests)
    a, b = FILMS
    moves = {m: paired_difference(per_world[a], per_world[b], m) for m in METRICS}
    return {"films": list(FILMS), "rows": rows, "per_world": per_world, "move": moves}


def stretch_row(out: Path, variant: str, scenario: Any, size: WorldSet, progress: bool) -> dict[str, Any]:
    """Train on a long world's first stretch, score frames more than the view range beyond it."""
    from polarwater_detector.training import train
    from polarwater_simulator.generate import generate

    config = stretch_scene(scenario, size)
    data = out / "stretch"
    generate(config, data, variant, progress=progress)
    seq = config.name
    leaks = check_no_leak(
        load_split(data, seq, "train"),
        load_split(data, seq, "test"),
        f"{data}: stretch split",
        same_world=True,
    )
    cache = geometry_cache(data)
    rows = {}
    for name, features in FEATURE_SETS.items():
        cells = []
        for seed in range(size.replicates):
            model = train(data, seq, "train", features=features, seed=seed, cache=cache)
            cells.append([score_world(model, data, seq, cache, temporal=False)])
        rows[name] = {"single": {m: summarize(metric_matrix(cells, m)) for m in METRICS}}
    sequence = config.sequence
    return {
        "sequence": seq,
        "train_frames": len(sequence.train_frames()),
        "test_frames": len(sequence.test_frames()),
        "gap_m": (sequence.test_frames()[0] - sequence.train_frames()[-1]) * sequence.spacing_m,
        "leaks": leaks.describe(),
        "rows": rows,
    }


def run_generalization(
    out: str | Path,
    variant: str,
    size: str = "reduced",
    scenario: str = "on_road",
    progress: bool = True,
    data: str | Path | None = None,
    worlds: int | None = None,
    stretch: bool = True,
) -> dict[str, Any]:
    """Render (or reuse) the worlds, score every protocol; write ``generalization.json``.

    ``data`` reuses a folder of the scenario's worlds (the benchmark set at ``paper`` size);
    ``worlds`` scores only the first so many (those rendered so far).
    """
    out = ensure_folder(out)
    if size not in SIZES:
        from polarwater_detector.errors import ConfigError

        raise ConfigError(f"unknown generalization size {size!r}; choose one of {', '.join(SIZES)}")
    world_set = SIZES[size]
    scenario_obj, drawn = draw(scenario, world_set, worlds)
    drawn_count = len(drawn)
    folder = Path(data) if data is not None else out / "worlds" / scenario_obj.name
    start = time.perf_counter()
    if data is None:
        render_worlds(folder, variant, scenario_obj, drawn, progress)
    else:
        drawn = complete_worlds(folder, drawn)
    rendered = time.perf_counter()
    pool = [w.name for w in drawn if w.role == "train"]
    tests = [w.name for w in drawn if w.role == "test"]
    splits = check_splits(folder, pool, tests)
    cache = geometry_cache(folder)
    rows: dict[str, Any] = {"interleaved": {}, "held_out": {}}
    cells_of: dict[str, Any] = {}
    curve_ks = curve_sizes(len(pool), world_set.train_worlds)
    total = world_set.replicates * len(tests) * (len(FEATURE_SETS) * 2 + len(curve_ks) - 1)
    with tqdm(total=total, desc="generalization", unit="score", disable=not progress) as bar:
        for name, features in FEATURE_SETS.items():
            inter = interleaved_cells(folder, tests, features, world_set.replicates, cache, bar)
            held, draws = held_out_cells(folder, pool, tests, features, world_set, cache, bar)
            rows["interleaved"][name] = summarize_cells(inter)
            rows["held_out"][name] = summarize_cells(held) | {"training_worlds": draws}
            cells_of[name] = {"interleaved": inter, "held_out": held}
        curve = training_curve(
            folder, pool, tests, world_set, cache, cells_of["with_azimuth"]["held_out"], bar
        )
    scored = time.perf_counter()
    values = world_values(drawn)
    result = {
        "size": asdict(world_set),
        "scenario": scenario_obj.name,
        "variant": variant,
        "data": str(folder),
        "worlds_drawn": drawn_count,
        "train_worlds": pool,
        "test_worlds": tests,
        "splits": splits,
        "rows": rows,
        "per_world": {
            name: {row: per_world_means(cells, tests) for row, cells in kinds.items()}
            for name, kinds in cells_of.items()
        },
        "training_curve": curve,
        "stress": stress_axes(cells_of["with_azimuth"]["held_out"], tests, values),
        "world_values": values,
        "seconds": {"render": rendered - start, "detector": scored - rendered},
        "render_rate": render_rate(folder),
    }
    card = dataset_card(folder, [w.name for w in drawn])
    result["dataset_card"] = card_summary(card)
    plot_dataset_card(card, out / "dataset_card.png")
    if world_set.keep_stokes:
        begin = time.perf_counter()
        result["film_frame"] = film_frame_row(out, folder, pool, tests, world_set, progress)
        result["seconds"]["film_frame"] = time.perf_counter() - begin
    if stretch:
        begin = time.perf_counter()
        result["stretch"] = stretch_row(out, variant, scenario_obj, world_set, progress)
        result["seconds"]["stretch"] = time.perf_counter() - begin
    write_json(out / "generalization.json", result, sort_keys=False, allow_nan=True)
    write_text(out / "generalization.md", markdown(result))
    return result


# -- presentation --------------------------------------------------------------------------------------------


def fmt(summary: dict[str, Any] | None, sign: bool = False) -> str:
    """``mean +- se`` rounded to the error's first significant digit (two when it starts with 1).

    ``sign`` writes the mean's sign (a move or a difference).

    >>> fmt({"mean": 0.81234, "se": 0.0234}), fmt({"mean": 0.81234, "se": 0.0123}), fmt({"mean": None})
    ('0.81 +- 0.02', '0.812 +- 0.012', 'n/a')
    >>> fmt({"mean": 0.05, "se": None}, sign=True)
    '+0.050'
    """
    if not summary or summary.get("mean") is None:
        return "n/a"
    mean, se = float(summary["mean"]), summary.get("se")
    if not se:
        return f"{mean:+.3f}" if sign else f"{mean:.3f}"
    return round_to_uncertainty(mean, se, sign=sign)


def data_notes(result: dict[str, Any]) -> list[str]:
    """What the scored worlds are: how many of those drawn, how K met the pool, what was left out.

    >>> r = {"size": {"train_worlds": 8, "replicates": 4}, "train_worlds": ["a", "b", "c"],
    ...      "test_worlds": ["d", "e"], "worlds_drawn": 50, "stress": []}
    >>> for note in data_notes(r):
    ...     print(note[:60])
    Scored on the first 5 complete worlds of the 50 drawn (the r
    K = 8 asks for more training worlds than the pool's 3: every
    No held-out road stretch in this run (`--no-stretch`).
    No stress axis: none splits the 2 test worlds into two group
    """
    size = result["size"]
    pool, tests = len(result["train_worlds"]), len(result["test_worlds"])
    k, replicates = size["train_worlds"], size["replicates"]
    notes = []
    drawn = result.get("worlds_drawn", pool + tests)
    if drawn > pool + tests:
        notes.append(
            f"Scored on the first {pool + tests} complete worlds of the {drawn} drawn "
            "(the rest not rendered yet)."
        )
    if k > pool:
        notes.append(
            f"K = {k} asks for more training worlds than the pool's {pool}: every replicate trains on all "
            f"{pool}, and the {replicates} replicates differ by training seed only."
        )
    else:
        notes.append(
            f"Each of the {replicates} replicates trains on its own draw of K = {k} of the {pool} training "
            "worlds, with its own training seed."
        )
    if "stretch" not in result:
        notes.append("No held-out road stretch in this run (`--no-stretch`).")
    if not result.get("stress"):
        notes.append(f"No stress axis: none splits the {tests} test worlds into two groups of at least two.")
    return notes


def format_generalization(result: dict[str, Any]) -> str:
    """Markdown: the report's tables (:func:`generalization_tables`) under a title, and the timings."""
    size = result["size"]
    lines = [
        f"## Generalization ({result['scenario']}, {size['width']}x{size['height']}, {size['spp']} spp; "
        f"{len(result['train_worlds'])} training worlds, {len(result['test_worlds'])} test worlds, "
        f"{size['replicates']} replicates, K = {size['train_worlds']})",
        "",
        *data_notes(result),
        "",
    ]
    for table in generalization_tables(result):
        lines += [table.to_markdown(), ""]
    rate, seconds = result.get("render_rate"), result["seconds"]
    lines.append(f"Detector (training and scoring every cell): {seconds['detector'] / 60:.1f} min.")
    if "film_frame" in seconds:
        minutes = seconds["film_frame"] / 60
        lines.append(f"Film-frame row (recapture and scoring, both films): {minutes:.1f} min.")
    if rate:
        lines.append(
            f"Rendering: {rate['frames']} frames in {rate['seconds'] / 3600:.2f} h of frame time, "
            f"{rate['frames_per_hour']:.0f} frames per hour (local backend, each world's set-up included)."
        )
    return "\n".join(lines)


def markdown(result: dict[str, Any]) -> str:
    """The study's page: the tables and timings, then the findings generated from them."""
    lines = [format_generalization(result), "", "## Findings (generated from the numbers above)", ""]
    lines += [f"- {f}" for f in findings(result)]
    return "\n".join(lines) + "\n"


def _num(value: float | None) -> str:
    return "n/a" if value is None else f"{value:.2f}"


def paired_difference(
    a: dict[str, dict[str, float]], b: dict[str, dict[str, float]], metric: str
) -> dict[str, Any]:
    """Mean over the worlds both hold of ``a[w][metric] - b[w][metric]``, and its standard error.

    >>> a, b = {"x": {"f1": 0.5}, "y": {"f1": 0.7}}, {"x": {"f1": 0.6}, "y": {"f1": 0.9}}
    >>> m = paired_difference(a, b, "f1")
    >>> round(m["mean"], 3), round(m["se"], 3), m["worlds"]
    (-0.15, 0.05, 2)
    """
    return world_mean([a[w][metric] - b[w][metric] for w in a if w in b])


def world_mean(values: list[float | None]) -> dict[str, Any]:
    """Mean of per-world values and its standard error over the worlds (None and NaN left out).

    >>> m = world_mean([0.5, None, 0.7])
    >>> round(m["mean"], 3), round(m["se"], 3), m["worlds"]
    (0.6, 0.1, 2)
    """
    finite = np.array([v for v in values if v is not None], dtype=float)
    finite = finite[np.isfinite(finite)]
    return {
        "mean": float(finite.mean()) if finite.size else None,
        "se": _se(finite),
        "worlds": int(finite.size),
    }


def paired_move(result: dict[str, Any], features: str, metric: str) -> dict[str, Any]:
    """Held-out minus interleaved on the same test worlds: the mean of the per-world differences.

    Both rows score each test world's own test frames, so the world's difficulty cancels; the
    error is the standard error of the differences over worlds (each a mean over replicates).
    """
    rows = result["per_world"][features]
    return paired_difference(rows["held_out"], rows["interleaved"], metric)


def findings(result: dict[str, Any]) -> list[str]:
    """Sentences generated from the numbers: interleaved against held-out, and which moves survive."""
    out = []
    for name in FEATURE_SETS:
        inter = result["rows"]["interleaved"][name]["single"]
        held = result["rows"]["held_out"][name]["single"]
        for metric in ("precision", "f1"):
            a, b = inter[metric], held[metric]
            move = paired_move(result, name, metric)
            if a["mean"] is None or b["mean"] is None or move["se"] is None:
                continue
            verdict = "beyond" if abs(move["mean"]) > 2 * move["se"] else "within"
            out.append(
                f"{name.replace('_', ' ')}: held-out {metric} {fmt(b)} against interleaved {fmt(a)} on the "
                f"same test frames: a paired move of {fmt(move)} over {move['worlds']} worlds, {verdict} "
                "two standard errors"
            )
    for kind in ("single", "temporal"):
        bins = result["rows"]["held_out"]["with_azimuth"][kind]["per_distance"]
        target = range_target(bins, len(result["test_worlds"]))
        worst = target["worst"]
        if worst is None:
            continue
        out.append(
            f"range ({kind}, held-out, with azimuth): the SE is <= {target['target_se']:g} in "
            f"{target['met']} of {target['bins']} bins from {RANGE_TARGET_M[0]:g} to "
            f"{RANGE_TARGET_M[1]:g} m; "
            f"the widest is {worst['se']:.2f} at {worst['min_m']:g}-{worst['max_m']:g} m over "
            f"{worst['worlds']} of {len(result['test_worlds'])} test worlds with water there; "
            + target_needs(target)
        )
    out += curve_findings(result)
    film = result.get("film_frame")
    if film:
        a, b = film["films"]
        for metric in ("precision", "f1"):
            move = film["move"][metric]
            if move["se"] is None:
                continue
            verdict = "survives" if abs(move["mean"]) > 2 * move["se"] else "does not survive"
            out.append(
                f"film frame ({a} - {b}), held-out: {metric} moves by {fmt(move)} paired over "
                f"{move['worlds']} worlds; it {verdict} world-to-world variation"
            )
    for axis in result["stress"]:
        f1 = axis["f1"]
        if f1["difference"] is None:
            continue
        verdict = "survives" if abs(f1["difference"]) > 2 * f1["se"] else "does not survive"
        shift = fmt({"mean": f1["difference"], "se": f1["se"]})
        out.append(
            f"{axis['axis']} ({axis['a']} - {axis['b']}): F1 moves by {shift} over worlds; "
            f"it {verdict} world-to-world variation"
        )
        rates = [r for r in axis["rates"] if r["difference"] is not None]
        if rates:
            top = max(rates, key=lambda r: abs(r["difference"]))
            verdict = "survives" if abs(top["difference"]) > 2 * top["se"] else "does not survive"
            out.append(
                f"{axis['axis']}: its largest detection-rate move is at {top['min_m']:g}-{top['max_m']:g} m, "
                f"{fmt({'mean': top['difference'], 'se': top['se']})}; it {verdict} world-to-world variation"
            )
    return out


def curve_findings(result: dict[str, Any]) -> list[str]:
    """The training-world curve in a sentence: its ends, and whether its last step still pays."""
    curve = result.get("training_curve")
    if not curve or len(curve["ks"]) < 2 or curve["steps"][-1]["se"] is None:
        return []
    first, last = (curve["rows"][str(k)]["single"]["f1"] for k in (curve["ks"][0], curve["ks"][-1]))
    step = curve["steps"][-1]
    if abs(step["mean"]) <= 2 * step["se"]:
        verdict = "within two standard errors of no change"
    else:
        verdict = "more training worlds still pay" if step["mean"] > 0 else "more training worlds cost F1"
    return [
        f"training worlds (held-out, with azimuth): F1 {fmt(first)} with K = {curve['ks'][0]} and "
        f"{fmt(last)} with K = {curve['ks'][-1]}; the last step (K = {step['from']} to {step['to']}) "
        f"moves it by {fmt(step)} paired over {step['worlds']} test worlds: {verdict}"
    ]


# -- report --------------------------------------------------------------------------------------------------

CURVE_CAPTION = (
    "Held-out F1 (with azimuth) against the number of training worlds K: each point is the mean over the "
    "test worlds and replicates (a fresh draw of K worlds and a training seed per replicate), the bar its "
    "standard error. Look at whether the curve still climbs at the right-hand end: if it does, the held-out "
    "figure is limited by the training worlds rendered so far, not by the detector."
)

RANGE_CAPTION = (
    "Detection rate against distance on held-out worlds: each point is the mean over the test worlds that "
    "have water in that bin (each world's rate averaged over the training replicates), the bar its standard "
    "error over worlds and replicates. Beside it the interleaved row, trained on the test world itself. "
    "Look at how far the two curves part, and at the width of the bars beyond 35 m."
)


def generalization_tables(result: dict[str, Any]) -> tuple[Any, ...]:
    """Table I by protocol, the range across worlds and the stress axes, as report tables.

    The stress table is left out when no axis splits the test worlds into two groups (too few
    worlds); the film-frame table is added when the study ran it.
    """
    from polarwater_experiments.tables import Column, Table

    size = result["size"]
    where = (
        f"{result['scenario']} scenario, {size['width']}x{size['height']} at {size['spp']} spp; "
        f"{len(result['test_worlds'])} test worlds, {len(result['train_worlds'])} training worlds, "
        f"{size['replicates']} replicates (K = {size['train_worlds']} training worlds, a training seed each)"
    )
    rows = []
    for protocol, label in (("interleaved", "interleaved, one world"), ("held_out", "held-out worlds")):
        for name, summary in result["rows"][protocol].items():
            for kind in ("single", "temporal"):
                rows.append((label, name.replace("_", " "), kind, *(fmt(summary[kind][m]) for m in METRICS)))
    stretch = result.get("stretch")
    if stretch:
        for name, summary in stretch["rows"].items():
            label = f"held-out stretch, gap {stretch['gap_m']:.0f} m (SE over seeds only)"
            rows.append(
                (label, name.replace("_", " "), "single", *(fmt(summary["single"][m]) for m in METRICS))
            )
    table1 = Table(
        f"Table I by protocol ({where}). Cells are mean +- standard error over test worlds and replicates, "
        "rounded to the error.",
        (Column("protocol"), Column("features"), Column("filter"), *(Column(m) for m in METRICS)),
        rows,
    )
    bins = result["rows"]["held_out"]["with_azimuth"]["single"]["per_distance"]
    range_rows = []
    for protocol in ("held_out", "interleaved"):
        for kind in ("single", "temporal"):
            cells = result["rows"][protocol]["with_azimuth"][kind]["per_distance"]
            range_rows.append(
                (protocol.replace("_", "-"), kind, *(f"{fmt(b)} ({b['worlds']})" for b in cells))
            )
    for kind in ("single", "temporal"):
        cells = result["rows"]["held_out"]["with_azimuth"][kind]["per_distance"]
        label = f"test worlds for SE <= {RANGE_TARGET_SE:g}"
        range_rows.append((label, kind, *(_worlds_cell(b, len(result["test_worlds"])) for b in cells)))
    ranges = Table(
        "Detection rate per distance bin, with azimuth: mean +- SE over test worlds "
        "(in brackets the worlds with water in the bin). The last rows: the held-out test worlds each bin "
        f"would need for its SE to reach {RANGE_TARGET_SE:g} at today's spread "
        f"(the part over worlds falls as 1/sqrt(n); the part over training replicates does not).",
        (
            Column("protocol"),
            Column("filter"),
            *(Column(f"{b['min_m']:g}-{b['max_m']:g}", unit="m") for b in bins),
        ),
        range_rows,
    )
    stress_rows = [
        (
            axis["axis"],
            f"{axis['a']} ({axis['f1']['n_a']})",
            f"{axis['b']} ({axis['f1']['n_b']})",
            axis["f1"]["mean_a"],
            axis["f1"]["mean_b"],
            fmt({"mean": axis["f1"]["difference"], "se": axis["f1"]["se"]}),
        )
        for axis in result["stress"]
    ]
    stress = Table(
        "Stress axes from the worlds' own draws (held-out, with azimuth): F1 of two groups of test worlds "
        "and their difference with its Welch standard error over worlds.",
        (
            Column("axis"),
            Column("group a (worlds)"),
            Column("group b (worlds)"),
            Column("F1 a", fmt="{:.2f}"),
            Column("F1 b", fmt="{:.2f}"),
            Column("F1 a - b"),
        ),
        stress_rows,
    )
    tables = (table1, ranges) + ((stress,) if stress_rows else ())  # no axis had two groups of worlds
    extra = (training_curve_table(result), film_frame_table(result))
    return (*tables, *(t for t in extra if t is not None))


def training_curve_table(result: dict[str, Any]) -> Any:
    """Held-out Table I against the number of training worlds, or None when the study has no curve."""
    from polarwater_experiments.tables import Column, Table

    curve = result.get("training_curve")
    if not curve or len(curve["ks"]) < 2:
        return None
    steps = {step["to"]: step for step in curve["steps"]}
    rows = []
    for k in curve["ks"]:
        row = curve["rows"][str(k)]
        single = [fmt(row["single"][m]) for m in ("precision", "recall", "f1")]
        rows.append((k, *single, fmt(row["temporal"]["f1"]), fmt(steps[k]) if k in steps else ""))
    return Table(
        "Held-out Table I (with azimuth) against the number of training worlds K: mean +- SE over test "
        "worlds and replicates (a fresh draw of K worlds per replicate); the last column the paired "
        "per-world move of single-frame F1 from the K before, with its SE over test worlds.",
        (
            Column("K (training worlds)", fmt="{:d}"),
            Column("precision"),
            Column("recall"),
            Column("f1 single"),
            Column("f1 temporal"),
            Column("f1 step from the K before"),
        ),
        rows,
    )


def _worlds_cell(b: dict[str, Any], test_worlds: int) -> str:
    """A bin's test worlds for the SE target, or why more worlds alone cannot reach it."""
    if b["se"] is None:
        return ""
    n = worlds_for_target(b["se"], test_worlds, se_replicates=b.get("se_replicates"))
    return "more replicates" if n is None else f"{n} worlds"


def film_frame_table(result: dict[str, Any]) -> Any:
    """The film-frame comparison under the held-out protocol, or None when the study did not run it."""
    from polarwater_experiments.tables import Column, Table

    film = result.get("film_frame")
    if not film:
        return None
    rows = [
        (name, kind, *(fmt(film["rows"][name][kind][m]) for m in METRICS))
        for name in film["films"]
        for kind in ("single", "temporal")
    ]
    a, b = film["films"]
    rows.append((f"{a} - {b} (paired over worlds)", "single", *(fmt(film["move"][m]) for m in METRICS)))
    return Table(
        "The film frame under the held-out protocol (with azimuth): every world recorded again from its "
        "Stokes truth through each film, the same training draws and seeds; mean +- SE over test worlds "
        "and replicates, and the paired per-world move with its SE over worlds.",
        (Column("film"), Column("filter"), *(Column(m) for m in METRICS)),
        rows,
    )


def plot_generalization_range(result: dict[str, Any], path: str | Path) -> Path:
    """Detection rate against distance, held-out worlds and interleaved, with error bars."""
    import matplotlib.pyplot as plt
    from matplotlib.ticker import NullFormatter
    from polarwater_experiments.figures import DISTANCE_TICKS_M, save_figure

    figure, axes = plt.subplots(1, 2, figsize=(10, 4), sharey=True)
    for ax, kind in zip(axes, ("single", "temporal"), strict=True):
        for protocol, style in (("held_out", "o-"), ("interleaved", "s--")):
            bins = [
                b
                for b in result["rows"][protocol]["with_azimuth"][kind]["per_distance"]
                if b["mean"] is not None
            ]
            x = [math.sqrt(b["min_m"] * b["max_m"]) for b in bins]
            ax.errorbar(
                x,
                [b["mean"] for b in bins],
                yerr=[b["se"] or 0.0 for b in bins],
                fmt=style,
                capsize=3,
                label=protocol.replace("_", "-"),
            )
        ax.set_xscale("log")
        ax.set_xticks(DISTANCE_TICKS_M, [f"{t:g}" for t in DISTANCE_TICKS_M])
        ax.xaxis.set_minor_formatter(NullFormatter())
        ax.set_xlabel("distance [m]")
        ax.set_title(f"{kind} frame" if kind == "single" else "temporal filter")
        ax.set_ylim(0, 1.05)
        ax.grid(alpha=0.3)
    axes[0].set_ylabel("detection rate")
    axes[0].legend()
    figure.suptitle(f"{result['scenario']}: {len(result['test_worlds'])} test worlds")
    return save_figure(figure, path)


def plot_training_curve(result: dict[str, Any], path: str | Path) -> Path | None:
    """Held-out F1 against the number of training worlds, single frame and temporal, with error bars."""
    import matplotlib.pyplot as plt
    from polarwater_experiments.figures import save_figure

    curve = result.get("training_curve")
    if not curve or len(curve["ks"]) < 2:
        return None
    figure, ax = plt.subplots(figsize=(5, 4))
    for kind, style in (("single", "o-"), ("temporal", "s--")):
        cells = [curve["rows"][str(k)][kind]["f1"] for k in curve["ks"]]
        ax.errorbar(
            curve["ks"],
            [c["mean"] if c["mean"] is not None else math.nan for c in cells],
            yerr=[c["se"] or 0.0 for c in cells],
            fmt=style,
            capsize=3,
            label="single frame" if kind == "single" else "temporal filter",
        )
    ax.set_xscale("log", base=2)
    ax.set_xticks(curve["ks"], [str(k) for k in curve["ks"]])
    ax.set_xlabel("training worlds K")
    ax.set_ylabel("held-out F1 (with azimuth)")
    ax.set_ylim(0, 1.05)
    ax.grid(alpha=0.3)
    ax.legend()
    ax.set_title(f"{result['scenario']}: {len(result['test_worlds'])} test worlds")
    return save_figure(figure, path)
