"""The range across many short test worlds: detection rate against distance, held out by world.

The generalization study's range table gives the detection rate per distance bin as a mean +- SE
over the benchmark set's test worlds. Its spread from world to world is large (a standard
deviation of about 0.3 per bin at 1280x720), so the issue's target, an SE <= 0.05 in every bin from
3 to 60 m, needs some 30-90 test worlds, and a benchmark world costs 36 rendered frames (20 listed,
16 history). The frames of one world add little: its 20 frames move 4-8 m and see the same puddles.

A *range scenario* (``on_road_range``, ``off_road_range``: the base scenario's draws, key for key,
from another seed) makes every world a test world of 4 listed frames a few metres apart, in the
compact layout without history: a ninth of a benchmark world's frames. This study trains the
held-out models on the base set's training worlds (the generalization study's draws,
:func:`~polarwater_experiments.generalization.training_draw`: K worlds and a training seed per
replicate, with azimuth), scores every frame of each range world and the test split of each of the
base set's test worlds with the same models, single frame, and gives per distance bin the
detection rate, mean +- SE (each world a mean over the replicates; the SE over worlds and
replicates), for three rows:

- ``base``: the base set's test worlds (the generalization study's held-out range, single frame);
- ``range``: the range worlds;
- ``pooled``: both (they are draws of one distribution).

A bin's SE has a part over worlds and a part over training replicates
(:func:`~polarwater_experiments.generalization.summarize`): more test worlds shrink only the first,
more replicates (``--seeds N``; the size's are the generalization study's 4) only the second, and
the target's estimate says which is short (:func:`~polarwater_experiments.generalization.target_needs`).

With each row, the range target (:func:`~polarwater_experiments.generalization.range_target`), and
per bin the range row minus the base row with its Welch SE: both estimate the same curve, so a
difference beyond 2 SE would say that the short worlds measure something else.

The temporal rows: a *temporal range scenario* (``on_road_range_temporal``,
``off_road_range_temporal``) draws test worlds of 2 listed frames with only the 5 earlier frames
the temporal filter reads, at the base set's time offsets (7 rendered frames a world). The range
worlds with history frames (:func:`has_history`) are scored filtered too, beside the base set's
test worlds, and give the same three rows for the temporal filter.

The stress axes: the pooled worlds split by each drawn value the generalization study splits by
(:func:`~polarwater_experiments.generalization.axis_groups`: a number at its median, a choice by
value), each group's rate per bin as a mean +- SE over its worlds, and the move between groups
with its Welch SE (:func:`stress_ranges`).

Checks: no range world shares a name or a scene seed with a world of the base set (train or
test) or with another range world, and the range worlds are all test worlds.

Run: ``polarwater experiment range_worlds --size paper --data BENCHMARK_SET --range-data RANGE_SET
[TEMPORAL_SET] --out DIR``, each set rendered by ``polarwater render --scenario on_road_range
--worlds N --out RANGE_SET`` (``on_road_range_temporal`` for the temporal one; a folder's scenarios
are read from its ``dataset.json``); without ``--range-data`` the study renders the size's count
of the base scenario's range worlds into ``DIR/range_worlds``. The scores are kept in ``DIR/scores``
(:class:`~polarwater_experiments.score_store.ScoreStore`, keyed by model, world files and code), so
a rerun into the same ``DIR`` after more worlds are rendered scores only the new ones.
"""

from __future__ import annotations

import functools
import itertools
import logging
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from polarwater_experiments.generalization import METRICS, fmt, target_needs
from polarwater_experiments.score_store import ScoreStore
from tqdm import tqdm

logger = logging.getLogger(__name__)

SIZES = {"test": ("quick", 1, 3), "reduced": ("reduced", 2, 24), "paper": ("paper", 4, 100)}
"""Size -> the generalization world set, the training replicates, and the range worlds rendered
when no ``--range-data`` is given."""
ROWS = ("base", "range", "pooled")
"""The rows: the base set's test worlds, the range worlds, both."""
AGREEMENT_SE = 2.0
"""A bin's range-minus-base difference within this many standard errors counts as agreeing."""
CHANCE_BEYOND = 0.0455
"""The chance that a normal difference with no true move lies beyond :data:`AGREEMENT_SE` standard errors."""
SCORES_FOLDER = "scores"
"""The output's folder of kept scores (:class:`~polarwater_experiments.score_store.ScoreStore`)."""
FEW_WORLDS = 5
"""Below this many worlds a row's spread, and so its estimate of the worlds the target needs, is rough."""


def range_scenario_name(scenario: str) -> str:
    """The range scenario of a shipped scenario (``on_road`` -> ``on_road_range``).

    >>> range_scenario_name("off_road")
    'off_road_range'
    """
    return f"{scenario}_range"


def started_worlds(folder: Path, scenario: str) -> int:
    """How many of ``scenario``'s worlds a folder holds (complete or not): its ``meta/<world>`` folders.

    A world is named ``<scenario>_<three letters>``, so another scenario whose name starts with this
    one's (``on_road_range_temporal`` beside ``on_road_range``) is not counted.

    Raises
    ------
    DataError
        If the folder holds none.
    """
    from polarwater_detector.errors import DataError

    count = sum(1 for p in (Path(folder) / "meta").glob(f"{scenario}_[a-z][a-z][a-z]") if p.is_dir())
    if not count:
        raise DataError(f"{folder}: no world of scenario {scenario} (render it with --scenario {scenario})")
    return count


def read_range_record(folder: Path) -> dict[str, Any]:
    """A rendered folder's ``dataset.json``, checked (:func:`polarwater_detector.layout.read_dataset_record`).

    Raises
    ------
    DataError
        If the folder has none, or it is not one this polarwater reads.
    """
    from polarwater_detector.errors import DataError
    from polarwater_detector.fileio import read_json
    from polarwater_detector.layout import DATASET_FILE, read_dataset_record

    path = Path(folder) / DATASET_FILE
    if not path.is_file():
        raise DataError(f"{path}: missing (a range set is a folder rendered with --scenario)")
    return read_dataset_record(read_json(path, "dataset record"), str(path))


def recorded_scenarios(record: dict[str, Any], source: str) -> dict[str, Any]:
    """The scenarios a dataset record names (a folder of ``polarwater render --scenario``).

    Raises
    ------
    DataError
        If it records none (``source`` names the file).
    """
    from polarwater_detector.errors import DataError

    scenarios = record.get("scenarios")
    if not isinstance(scenarios, dict) or not scenarios:
        raise DataError(f"{source}: no scenario recorded (render the range set with --scenario)")
    return dict(scenarios)


def has_history(record: dict[str, Any], world: str) -> bool:
    """Whether frames were rendered before a world's first listed frame (the record's ``history_frames``).

    Those are the earlier frames the temporal filter reads: the ones its split lines name (the real
    layout), else the frames before each listed one (:func:`polarwater_detector.evaluate.temporal_history`).
    """
    return int(record["sequences"].get(world, {}).get("history_frames", 0)) > 0


RANGE_KEYS = frozenset(
    {
        "drive.earlier_step",
        "drive.fps",
        "drive.frames",
        "drive.history_frames",
        "drive.test_fraction",
        "render.layout",
    }
)
"""The draws a range scenario may give otherwise than its base: its drive and layout, nothing of the world."""


def check_extends(base: Any, scenario: Any, source: str) -> None:
    """A range scenario draws its base's distribution: it changes no draw outside :data:`RANGE_KEYS`.

    Raises
    ------
    DataError
        If it does (another scenario's worlds given as range worlds), naming ``source`` and the keys.
    """
    from polarwater_detector.errors import DataError
    from polarwater_experiments.family_ablation import changed_keys

    other = {k for k in changed_keys(base, scenario) if k not in RANGE_KEYS}
    other |= {k for k in base.draws if k not in scenario.draws and k not in RANGE_KEYS}
    if other:
        shown = ", ".join(sorted(other)[:4]) + (", ..." if len(other) > 4 else "")
        raise DataError(
            f"{source}: scenario {scenario.name} is not a range scenario of {base.name} (it draws {shown} "
            "otherwise)"
        )


@dataclass(frozen=True)
class RangeSet:
    """One range scenario's complete worlds in a folder; ``temporal``: all have history frames."""

    folder: Path
    scenario: Any
    worlds: list[Any]
    temporal: bool


def range_sets(
    folders: list[Path], world_set: Any, base: Any, only: list[str] | None = None
) -> list[RangeSet]:
    """Every scenario the folders record (``only``: those named), drawn again, cut to its complete worlds.

    A scenario is loaded from the file its record names when that file exists, else by its name
    (a shipped scenario); it must draw ``base``'s distribution (:func:`check_extends`), and each world
    on disk must be the one drawn (:func:`~polarwater_experiments.generalization.complete_worlds`).
    """
    from polarwater_detector.layout import DATASET_FILE
    from polarwater_experiments import generalization as gen

    out = []
    for folder in folders:
        record, source = read_range_record(folder), str(Path(folder) / DATASET_FILE)
        for name, entry in sorted(recorded_scenarios(record, source).items()):
            if only is not None and name not in only:
                continue
            file = str(entry.get("source") or "")
            scenario, drawn = gen.draw(
                file if Path(file).is_file() else name, world_set, started_worlds(folder, name)
            )
            check_extends(base, scenario, source)
            drawn = gen.complete_worlds(folder, drawn, roles=("test",))
            temporal = all(has_history(record, w.name) for w in drawn)
            out.append(RangeSet(Path(folder), scenario, drawn, temporal))
    return out


def check_disjoint(base_worlds: list[Any], range_worlds: list[Any]) -> dict[str, int]:
    """No range world is a base world or another range world: names and scene seeds disjoint, all test worlds.

    Raises
    ------
    DataError
        If a name or a seed is shared (or repeats among the range worlds), or a range world is a
        training world.
    """
    from polarwater_detector.errors import DataError

    names = {w.name for w in base_worlds} & {w.name for w in range_worlds}
    seeds = {w.config.seed for w in base_worlds} & {w.config.seed for w in range_worlds}
    training = [w.name for w in range_worlds if w.role != "test"]
    repeated_seeds = len(range_worlds) - len({w.config.seed for w in range_worlds})
    repeated_names = len(range_worlds) - len({w.name for w in range_worlds})
    if repeated_seeds or repeated_names:
        raise DataError(
            f"range worlds repeat a world: {repeated_seeds} repeated scene seed(s), "
            f"{repeated_names} repeated name(s) among the range sets"
        )
    if names or seeds or training:
        raise DataError(
            f"range worlds overlap the base set: {len(names)} shared name(s), {len(seeds)} shared scene "
            f"seed(s), {len(training)} training world(s) (give the range scenario its own seed and "
            "test_worlds: 1.0)"
        )
    return {
        "shared_names": 0,
        "shared_seeds": 0,
        "base_worlds": len(base_worlds),
        "range_worlds": len(range_worlds),
    }


def score_cells(
    models: list[Any],
    folder: Path,
    worlds: list[str],
    cache: Any,
    store: ScoreStore,
    temporal: bool = False,
    bar: Any = None,
) -> list[list[dict[str, Any]]]:
    """(replicate x world) reports of each world's test split by each model (``temporal``: filtered too).

    Each world is scored by every model in turn, so that its frames' geometry is computed once while
    ``cache`` holds it. ``store`` (a :class:`~polarwater_experiments.score_store.ScoreStore`) gives
    the scores it holds and keeps the new ones. ``bar`` (a tqdm bar, or None) advances by one a score.
    """
    from polarwater_experiments.generalization import score_world
    from polarwater_experiments.runs import temporal_settings

    fingerprints = [m.fingerprint() for m in models]
    by_world = []
    for world in worlds:
        settings = temporal_settings(folder, world) if temporal else None
        scores = []
        for model, fingerprint in zip(models, fingerprints, strict=True):
            compute = functools.partial(score_world, model, folder, world, cache, temporal=temporal)
            scores.append(store.score(fingerprint, folder, world, settings, compute))
            if bar is not None:
                bar.update(1)
        by_world.append(scores)
    return [[scores[r] for scores in by_world] for r in range(len(models))]


def row_summary(cells: list[list[dict[str, Any]]], worlds: int, temporal: bool = False) -> dict[str, Any]:
    """A row: the bins (:func:`~polarwater_experiments.generalization.range_bins`), target and metrics."""
    from polarwater_experiments.generalization import metric_matrix, range_bins, range_target, summarize

    bins = range_bins(cells, temporal)
    return {
        "worlds": worlds,
        "bins": bins,
        "target": range_target(bins, worlds),
        "metrics": {m: summarize(metric_matrix(cells, m, temporal)) for m in METRICS},
    }


def bin_differences(
    cells_a: list[list[dict[str, Any]]], cells_b: list[list[dict[str, Any]]], temporal: bool = False
) -> list[dict[str, Any]]:
    """Per bin: worlds ``a``'s mean rate minus worlds ``b``'s, its Welch SE, whether within 2 SE."""
    from polarwater_detector.evaluate import DISTANCE_EDGES_M
    from polarwater_experiments.generalization import group_difference, world_rates

    out = []
    for index, (low, high) in enumerate(itertools.pairwise(DISTANCE_EDGES_M)):
        a, b = world_rates(cells_a, index, temporal), world_rates(cells_b, index, temporal)
        d = group_difference(a, b) if len(a) >= 2 and len(b) >= 2 else {"difference": None, "se": None}
        diff, se = d.get("difference"), d.get("se")
        within = None if diff is None or se is None else bool(abs(diff) <= AGREEMENT_SE * se)
        out.append(
            {"min_m": float(low), "max_m": float(high), "difference": diff, "se": se, "agrees": within}
        )
    return out


def protocol_rows(
    base: list[list[dict[str, Any]]], short: list[list[dict[str, Any]]], temporal: bool = False
) -> dict[str, Any]:
    """Rows base, range and pooled of one filter, and the range-minus-base agreement per bin."""
    pooled = joined([base, short])
    return {
        "rows": {
            "base": row_summary(base, len(base[0]), temporal),
            "range": row_summary(short, len(short[0]), temporal),
            "pooled": row_summary(pooled, len(pooled[0]), temporal),
        },
        "agreement": bin_differences(short, base, temporal),
    }


def generalization_rows(base: list[list[dict[str, Any]]], replicates: int, temporal: bool) -> dict[str, Any]:
    """The base set's rows over the generalization study's first ``replicates`` alone, single and temporal.

    The same models on the same frames: these equal that study's held-out range and F1, to the bit.
    """
    first = base[:replicates]
    return {
        "replicates": len(first),
        "single": row_summary(first, len(first[0])),
        "temporal": row_summary(first, len(first[0]), temporal=True) if temporal else None,
    }


STRESS_FIGURE_AXES = ("sun zenith", "puddle size", "film efficiency", "sky turbidity")
"""The issue's stress axes, drawn in the figure (the table gives every axis the worlds span)."""


def stress_ranges(
    cells: list[list[dict[str, Any]]],
    names: list[str],
    values: dict[str, dict[str, Any]],
    temporal: bool = False,
) -> list[dict[str, Any]]:
    """The test worlds split by each stress axis (:func:`~polarwater_experiments.generalization.axis_groups`).

    Per axis and group: the detection rate per bin, mean +- SE over the group's worlds, with the
    range target; per bin the move (group a minus group b, Welch SE); and the F1 move. ``temporal``:
    the temporally filtered rates and F1 (the cells of worlds with history frames).
    """
    from polarwater_experiments import generalization as gen

    column = {name: i for i, name in enumerate(names)}
    f1 = {w: m["f1"] for w, m in gen.per_world_means(cells, names, temporal).items()}
    out = []
    for axis, group_a, group_b, label_a, label_b in gen.axis_groups(names, values):
        part_a, part_b = ([[row[column[w]] for w in group] for row in cells] for group in (group_a, group_b))
        out.append(
            {
                "axis": axis,
                "a": label_a,
                "b": label_b,
                "rows": {
                    "a": row_summary(part_a, len(group_a), temporal),
                    "b": row_summary(part_b, len(group_b), temporal),
                },
                "move": bin_differences(part_a, part_b, temporal),
                "f1": gen.group_difference([f1[w] for w in group_a], [f1[w] for w in group_b]),
            }
        )
    return out


def joined(cells_of_sets: list[list[list[dict[str, Any]]]]) -> list[list[dict[str, Any]]]:
    """Several sets' (replicate x world) cells as one: each replicate's worlds, set after set.

    >>> joined([[["a"], ["b"]], [["c", "d"], ["e", "f"]]])
    [['a', 'c', 'd'], ['b', 'e', 'f']]
    """
    return [list(itertools.chain.from_iterable(rows)) for rows in zip(*cells_of_sets, strict=True)]


def run_range_worlds(
    out: str | Path,
    size: str = "reduced",
    scenario: str = "on_road",
    data: str | Path | None = None,
    range_data: list[Path] | None = None,
    progress: bool = True,
    worlds: int | None = None,
    range_scenarios: list[str] | None = None,
    replicates: int | None = None,
) -> dict[str, Any]:
    """Train the held-out models on the base set, score the base and range worlds; write the result.

    ``data`` and ``worlds``: the base set, as :func:`~polarwater_experiments.generalization.held_out_set`;
    ``range_data``: rendered range sets (folders; every complete world of every scenario each
    records is scored), else ``range_scenarios`` (names or files; default: the base scenario's,
    :func:`range_scenario_name`) are rendered into ``out/range_worlds``. The temporal rows come from
    the range worlds with history frames (a ``*_range_temporal`` scenario's, :func:`has_history`).
    ``replicates``: the training replicates (default: the size's); replicate ``r`` is the
    generalization study's replicate ``r`` (the same draw and seed) whatever the count, and the
    result's ``generalization_rows`` give the base rows over that study's replicates alone.
    """
    from polarwater_detector.errors import ConfigError
    from polarwater_detector.fileio import ensure_folder, write_json, write_text
    from polarwater_detector.training import train
    from polarwater_experiments import generalization as gen
    from polarwater_experiments.runs import WITH_AZIMUTH, geometry_cache

    if size not in SIZES:
        raise ConfigError(f"unknown range_worlds size {size!r}; choose one of {', '.join(SIZES)}")
    set_name, size_replicates, default_count = SIZES[size]
    if replicates is not None and replicates < 1:
        raise ConfigError(f"range_worlds needs a training replicate at least, got {replicates}")
    replicates = replicates or size_replicates
    root = ensure_folder(out)
    start = time.perf_counter()
    held = gen.held_out_set(root, set_name, replicates, scenario, data, progress, worlds)
    folders = [Path(f) for f in range_data or ()]
    rendered_names = None  # folders given: every scenario each records
    if not folders:
        folders, rendered_names = [root / "range_worlds"], []
        for name in range_scenarios or [range_scenario_name(held.scenario.name)]:
            range_obj, drawn = gen.draw(name, held.world_set, default_count)
            gen.render_worlds(folders[0], held.variant, range_obj, drawn, progress)
            rendered_names.append(range_obj.name)
    sets = range_sets(folders, held.world_set, held.scenario, rendered_names)
    disjoint = check_disjoint(held.worlds, [w for s in sets for w in s.worlds])
    rendered = time.perf_counter()
    models = [
        train(held.folder, ws, ("train", "test"), features=WITH_AZIMUTH, seed=r, cache=held.cache)
        for r, ws in enumerate(held.draws)
    ]
    temporal = any(s.temporal for s in sets)
    base_names = [w.name for w in held.tests]
    total = replicates * (len(base_names) + sum(len(s.worlds) for s in sets))
    store = ScoreStore(root / SCORES_FOLDER)
    with tqdm(total=total, desc="range worlds", unit="score", disable=not progress) as bar:
        base_cells = score_cells(models, held.folder, base_names, held.cache, store, temporal, bar)
        caches = {folder: geometry_cache(folder) for folder in {s.folder for s in sets}}
        set_cells = [
            score_cells(
                models, s.folder, [w.name for w in s.worlds], caches[s.folder], store, s.temporal, bar
            )
            for s in sets
        ]
    logger.info("%d scores read from %s, %d scored", store.reused, store.root, store.scored)
    range_cells = joined(set_cells)
    range_names = [w.name for s in sets for w in s.worlds]
    filtered = [c for s, c in zip(sets, set_cells, strict=True) if s.temporal]
    names = [*base_names, *range_names]
    values = gen.world_values([*held.tests, *(w for s in sets for w in s.worlds)])
    result = {
        "size": size,
        "world_set": set_name,
        "worlds_read": worlds,
        "scenario": held.scenario.name,
        "data": str(held.folder),
        "range_sets": [
            {
                "folder": str(s.folder),
                "scenario": s.scenario.name,
                "worlds": len(s.worlds),
                "frames_per_world": len(s.worlds[0].config.sequence.test_frames()),
                "temporal": s.temporal,
                "render_rate": gen.render_rate(s.folder),
            }
            for s in sets
        ],
        "replicates": replicates,
        "features": "with_azimuth",
        "train_worlds": held.pool,
        "training_draws": held.draws,
        "test_worlds": base_names,
        "range_worlds": range_names,
        "base_frames_per_world": len(held.tests[0].config.sequence.test_frames()),
        "disjoint": disjoint,
        **protocol_rows(base_cells, range_cells),
        "generalization_rows": generalization_rows(base_cells, held.world_set.replicates, temporal),
        "temporal": None,
        "stress": stress_ranges(joined([base_cells, range_cells]), names, values),
    }
    if temporal:
        cells = joined(filtered)
        temporal_names = [w.name for s in sets if s.temporal for w in s.worlds]
        pooled_names = [*base_names, *temporal_names]
        result["temporal"] = {
            "range_worlds": temporal_names,
            **protocol_rows(base_cells, cells, temporal=True),
            "stress": stress_ranges(joined([base_cells, cells]), pooled_names, values, temporal=True),
        }
    result["seconds"] = {"render": rendered - start, "detector": time.perf_counter() - rendered}
    result["scores"] = {"folder": str(store.root), "read": store.reused, "scored": store.scored}
    write_json(root / "range_worlds.json", result, sort_keys=False, allow_nan=True)
    write_text(root / "range_worlds.md", markdown(result))
    plot_range_worlds(result, root / "range_worlds.png")
    return result


def run(
    out: Path,
    setting: str,
    scenario: str | None = None,
    data: list[Path] | None = None,
    range_data: list[Path] | None = None,
    worlds: int | None = None,
    seeds: int | None = None,
) -> str:
    """The study at ``setting``; prints its findings (``seeds``: the training replicates)."""
    from polarwater_experiments.study_runs import _progress, one_folder

    folder = one_folder(data, "range_worlds")
    result = run_range_worlds(
        out, setting, scenario or "on_road", folder, range_data, _progress(), worlds, replicates=seeds
    )
    return "\n".join(findings(result))


# -- summaries and presentation ----------------------------------------------------------------------------


def _target_text(row: dict[str, Any]) -> str:
    target = row["target"]
    worst = target["worst"]
    text = f"SE <= {target['target_se']:g} in {target['met']} of {target['bins']} bins from 3 to 60 m"
    if worst is not None:
        text += f" (widest {worst['se']:.3f} at {worst['min_m']:g}-{worst['max_m']:g} m)"
    if target["met"] < target["bins"]:
        text += "; " + target_needs(target, "worlds of this kind")
        if row["worlds"] < FEW_WORLDS:
            text += f" (a rough estimate from {row['worlds']} worlds)"
    return text


def _sets_text(result: dict[str, Any], temporal: bool = False) -> str:
    sets = [s for s in result["range_sets"] if s["temporal"] or not temporal]
    return ", ".join(f"{s['worlds']} {s['scenario']} of {s['frames_per_world']} frames" for s in sets)


def _tested(moves: list[dict[str, Any]]) -> tuple[list[dict[str, Any]], dict[str, Any] | None]:
    """The bins whose move has a verdict, and the largest of them in standard errors (None: none)."""
    checked = [m for m in moves if m["agrees"] is not None]
    return checked, max(checked, key=lambda m: abs(m["difference"]) / m["se"], default=None)


def _agreement_text(agreement: list[dict[str, Any]]) -> str | None:
    checked, largest = _tested(agreement)
    if largest is None:
        return None
    return (
        f"the short worlds' rate agrees with the base set's within {AGREEMENT_SE:g} SE in "
        f"{sum(a['agrees'] for a in checked)} of {len(checked)} bins (largest: {largest['difference']:+.2f} "
        f"+- {largest['se']:.2f} at {largest['min_m']:g}-{largest['max_m']:g} m)"
    )


def _protocol_findings(result: dict[str, Any], part: dict[str, Any], kind: str) -> list[str]:
    rows = part["rows"]
    base, short, pooled = rows["base"], rows["range"], rows["pooled"]
    lines = [
        f"{kind}: range worlds ({_sets_text(result, kind == 'temporal')}; held-out models, "
        f"{result['replicates']} replicates, with azimuth): "
        f"{_target_text(short)}",
        f"{kind}: pooled with the base set's {base['worlds']} test worlds ({pooled['worlds']} worlds): "
        f"{_target_text(pooled)}; the base set alone: {_target_text(base)}",
    ]
    agreement = _agreement_text(part["agreement"])
    lines += [f"{kind}: {agreement}"] if agreement else []
    lines.append(
        f"{kind}: held-out F1 {fmt(short['metrics']['f1'])} on the range worlds, "
        f"{fmt(base['metrics']['f1'])} on the base set's test worlds"
    )
    return lines


def _stress_text(axis: dict[str, Any]) -> str:
    moves, largest = _tested(axis["move"])
    beyond = [m for m in moves if not m["agrees"]]
    rows, f1 = axis["rows"], axis["f1"]
    text = (
        f"stress axis {axis['axis']} ({axis['a']}: {rows['a']['worlds']} worlds, {axis['b']}: "
        f"{rows['b']['worlds']}): F1 a - b {fmt({'mean': f1['difference'], 'se': f1['se']}, True)}; "
        f"the rate moves beyond {AGREEMENT_SE:g} SE in {len(beyond)} of {len(moves)} bins"
    )
    if largest is not None:
        text += (
            f" (largest {largest['difference']:+.2f} +- {largest['se']:.2f} at "
            f"{largest['min_m']:g}-{largest['max_m']:g} m)"
        )
    target = rows["a"]["target"]
    return text + (
        f"; SE <= {target['target_se']:g} in {target['met']} and {rows['b']['target']['met']} of "
        f"{target['bins']} bins"
    )


def _chance_text(stress: list[dict[str, Any]]) -> str:
    moves = [m for axis in stress for m in _tested(axis["move"])[0]]
    beyond = sum(not m["agrees"] for m in moves)
    return (
        f"stress axes: {beyond} of {len(moves)} bin moves lie beyond {AGREEMENT_SE:g} SE, where chance alone "
        f"would put about {CHANCE_BEYOND * len(moves):.0f} (the axes split the same worlds, so the moves are "
        "not independent)"
    )


def findings(result: dict[str, Any]) -> list[str]:
    """Per filter the target, the agreement of short and base worlds and the F1s; each stress axis's move."""
    lines = _protocol_findings(result, result, "single frame")
    if result.get("temporal"):
        lines += _protocol_findings(result, result["temporal"], "temporal")
    else:
        lines.append("temporal: no range world has history frames (render a *_range_temporal scenario)")
    for kind, stress in _stress_parts(result):
        prefix = "temporal: " if kind == "temporal" else ""
        lines += [prefix + _stress_text(axis) for axis in stress] + [prefix + _chance_text(stress)]
    return lines


def _stress_parts(result: dict[str, Any]) -> list[tuple[str, list[dict[str, Any]]]]:
    """The stress axes of each filter the result holds (:func:`_filters`), those with any."""
    return [(kind, part["stress"]) for kind, part in _filters(result) if part.get("stress")]


def _filters(result: dict[str, Any]) -> list[tuple[str, dict[str, Any]]]:
    """The filters a result holds rows for: ("single", the result) and, when scored, ("temporal", ...)."""
    return [("single", result), *([("temporal", result["temporal"])] if result.get("temporal") else [])]


def _bin_cells(bins: list[dict[str, Any]]) -> list[str]:
    return [f"{fmt(b)} ({b.get('worlds', 0)})" if b.get("mean") is not None else "n/a" for b in bins]


def _move_cells(moves: list[dict[str, Any]]) -> list[str]:
    return [
        fmt({"mean": m["difference"], "se": m["se"]}, sign=True) if m["difference"] is not None else "n/a"
        for m in moves
    ]


def _bin_columns(result: dict[str, Any]) -> tuple[Any, ...]:
    from polarwater_experiments.tables import Column

    return tuple(Column(f"{b['min_m']:g}-{b['max_m']:g} [m]") for b in result["rows"]["base"]["bins"])


def range_table(result: dict[str, Any]) -> Any:
    """Per filter rows base, range, pooled and range minus base: the rate per bin, mean +- SE."""
    from polarwater_experiments.tables import Column, Table

    rows = []
    for kind, part in _filters(result):
        for name in ROWS:
            row = part["rows"][name]
            target = f"{row['target']['met']} of {row['target']['bins']}"
            rows.append((name, kind, int(row["worlds"]), *_bin_cells(row["bins"]), target))
        rows.append(("range - base", kind, None, *_move_cells(part["agreement"]), ""))
    return Table(
        f"Detection rate per distance bin across worlds ({result['scenario']}; held-out models, each trained "
        f"on {len(result['training_draws'][0])} of the {len(result['train_worlds'])} training worlds, "
        f"{result['replicates']} replicate(s), with azimuth): mean +- SE over test worlds and replicates (in "
        "brackets the "
        f"worlds with water in the bin); base: the base set's test worlds ({result['base_frames_per_world']} "
        f"test frames each); range: {_sets_text(result)} (temporal: those with history "
        "frames); the range - base rows: the difference with its Welch SE over worlds; the last column: the "
        "bins from 3 to 60 m whose SE is <= 0.05 (with water in two worlds at least).",
        (
            Column("row"),
            Column("filter"),
            Column("test worlds", fmt="{:d}"),
            *_bin_columns(result),
            Column("bins at target"),
        ),
        rows,
    )


def stress_table(result: dict[str, Any]) -> Any:
    """Per stress axis and filter, the two groups' rates per bin and the move, over the pooled worlds."""
    from polarwater_experiments.tables import Column, Table

    rows = []
    for kind, stress in _stress_parts(result):
        for axis in stress:
            for group in ("a", "b"):
                row = axis["rows"][group]
                cells = (int(row["worlds"]), *_bin_cells(row["bins"]), fmt(row["metrics"]["f1"]))
                rows.append((axis["axis"], kind, axis[group], *cells))
            f1 = fmt({"mean": axis["f1"]["difference"], "se": axis["f1"]["se"]}, sign=True)
            rows.append((axis["axis"], kind, "a - b", None, *_move_cells(axis["move"]), f1))
    return Table(
        "Stress axes across worlds: the pooled test worlds (the base set's and the range worlds; temporal: "
        "those with history frames) split at the median of a drawn number, or by a drawn choice; per group "
        "the held-out detection rate per distance bin (with azimuth), mean +- SE (over the group's worlds "
        "and the replicates), "
        "and F1; the a - b rows: the move with its Welch SE over worlds (of each world's mean over the "
        "replicates).",
        (
            Column("axis"),
            Column("filter"),
            Column("group"),
            Column("test worlds", fmt="{:d}"),
            *_bin_columns(result),
            Column("F1"),
        ),
        rows,
    )


def markdown(result: dict[str, Any]) -> str:
    """The findings and the tables."""
    from polarwater_experiments.tables import study_markdown

    heading = f"The range across many short test worlds: {result['scenario']} ({result['size']})"
    return study_markdown(heading, findings(result), list(tables(result)))


def tables(result: dict[str, Any]) -> tuple[Any, ...]:
    """The range table, and the stress table when some axis splits the worlds."""
    return (range_table(result),) + ((stress_table(result),) if result["stress"] else ())


FIGURE_CAPTION = (
    "Top left: the held-out detection rate against distance (with azimuth), mean +- SE over test worlds, "
    "for the base set's test worlds, the short range worlds and both pooled (solid: single frame; "
    "dashed: temporal, over the range worlds with history frames). Top right: each row's SE per bin against "
    "the 0.05 target (dotted grey). Below: the pooled worlds split by the four stress axes of the issue "
    "(sun zenith, puddle size, film efficiency, sky turbidity) at their median, single frame (the table "
    "gives every axis). "
    "Look at whether the short worlds follow the benchmark worlds' curve, which bins still miss the "
    "target, and which axes move the curve by more than its error bars."
)


def _log_distance_axis(ax: Any, bins: list[dict[str, Any]]) -> None:
    edges = [bins[0]["min_m"], *(b["max_m"] for b in bins)]
    ax.set_xscale("log")
    ax.set_xticks(edges, [f"{e:g}" for e in edges])
    ax.minorticks_off()
    ax.set_xlabel("distance [m], the bins' edges")


def _bin_arrays(bins: list[dict[str, Any]]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Each bin's geometric centre [m], mean and SE (NaN where undefined)."""
    centres = np.array([np.sqrt(b["min_m"] * b["max_m"]) for b in bins])
    means = np.array([np.nan if b["mean"] is None else b["mean"] for b in bins])
    ses = np.array([np.nan if b.get("se") is None else b["se"] for b in bins])
    return centres, means, ses


def _curve(ax: Any, bins: list[dict[str, Any]], offset: float, **style: Any) -> Any:
    centres, means, ses = _bin_arrays(bins)
    return ax.errorbar(centres * (1 + offset), means, yerr=ses, marker="o", ms=3.5, capsize=3, **style)


def plot_range_worlds(result: dict[str, Any], path: str | Path) -> Path:
    """The figure of :data:`FIGURE_CAPTION`."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from polarwater_detector.fileio import write_figure
    from polarwater_experiments.generalization import RANGE_TARGET_SE

    axes_shown = [a for a in result["stress"] if a["axis"] in STRESS_FIGURE_AXES]
    fig = plt.figure(figsize=(12.0, 7.2 if axes_shown else 3.8))
    grid = fig.add_gridspec(2 if axes_shown else 1, 4, height_ratios=[1.15, 1.0] if axes_shown else None)
    left, right = fig.add_subplot(grid[0, :2]), fig.add_subplot(grid[0, 2:])
    for kind, part in _filters(result):
        ls = "--" if kind == "temporal" else "-"
        for offset, name, colour in zip((-0.04, 0.0, 0.04), ROWS, ("C0", "C1", "C2"), strict=True):
            bins = part["rows"][name]["bins"]
            label = f"{name}, {kind} ({part['rows'][name]['worlds']} worlds)"
            _curve(
                left, bins, offset + (0.015 if kind == "temporal" else 0.0), ls=ls, color=colour, label=label
            )
            centres, _, ses = _bin_arrays(bins)
            right.plot(
                centres,
                ses,
                ls=ls,
                color=colour,
                marker="o",
                ms=3.5,
                label=f"{name}, {kind}",
            )
    right.axhline(RANGE_TARGET_SE, color="0.5", ls=":", lw=1.2)
    bins = result["rows"]["base"]["bins"]
    for ax in (left, right):
        _log_distance_axis(ax, bins)
    left.set(ylabel="detection rate", ylim=(0.0, 1.05))
    right.set(ylabel="SE (worlds and replicates)", ylim=(0.0, None))
    left.legend(fontsize=7, ncol=2)
    right.legend(fontsize=7, ncol=2)
    for column, axis in enumerate(axes_shown[:4]):
        ax = fig.add_subplot(grid[1, column])
        for offset, group, colour in ((-0.03, "a", "C3"), (0.03, "b", "C4")):
            row = axis["rows"][group]
            _curve(ax, row["bins"], offset, color=colour, label=f"{axis[group]} ({row['worlds']})")
        _log_distance_axis(ax, bins)
        ax.set(title=axis["axis"], ylim=(0.0, 1.05), ylabel="detection rate" if column == 0 else None)
        ax.legend(fontsize=7)
    fig.tight_layout()
    write_figure(path, fig, dpi=110, bbox_inches="tight")
    plt.close(fig)
    return Path(path)


def sections(out: Path) -> list[Any]:
    """The report's section, from ``range_worlds/range_worlds.json``."""
    from polarwater_experiments.report import StudyPage

    page = StudyPage(
        "range_worlds",
        "The range across many short test worlds",
        "range worlds",
        findings,
        tables,
        plot_range_worlds,
        FIGURE_CAPTION,
    )
    return page.sections(out)
