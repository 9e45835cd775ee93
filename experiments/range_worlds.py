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
detection rate, mean +- SE over worlds (each world a mean over the replicates), for three rows:

- ``base``: the base set's test worlds (the generalization study's held-out range, single frame);
- ``range``: the range worlds;
- ``pooled``: both (they are draws of one distribution).

With each row, the range target (:func:`~polarwater_experiments.generalization.range_target`), and
per bin the range row minus the base row with its Welch SE: both estimate the same curve, so a
difference beyond 2 SE would say that the short worlds measure something else.

Checks: no range world shares a name or a scene seed with a world of the base set (train or
test), and the range worlds are all test worlds.

Run: ``polarwater experiment range_worlds --size paper --data BENCHMARK_SET --range-data RANGE_SET
--out DIR``, the range set rendered by ``polarwater render --scenario on_road_range --worlds N --out
RANGE_SET`` (without ``--range-data`` the study renders ``RANGE_WORLDS`` of them into ``DIR``).
"""

from __future__ import annotations

import itertools
import logging
import time
from pathlib import Path
from typing import Any

import numpy as np
from polarwater_experiments.generalization import METRICS, fmt

logger = logging.getLogger(__name__)

SIZES = {"test": ("quick", 1, 3), "reduced": ("reduced", 2, 24), "paper": ("paper", 4, 100)}
"""Size -> the generalization world set, the training replicates, and the range worlds rendered
when no ``--range-data`` is given."""
ROWS = ("base", "range", "pooled")
"""The rows: the base set's test worlds, the range worlds, both."""
AGREEMENT_SE = 2.0
"""A bin's range-minus-base difference within this many standard errors counts as agreeing."""


def range_scenario_name(scenario: str) -> str:
    """The range scenario of a shipped scenario (``on_road`` -> ``on_road_range``).

    >>> range_scenario_name("off_road")
    'off_road_range'
    """
    return f"{scenario}_range"


def started_worlds(folder: Path, scenario: str) -> int:
    """How many of ``scenario``'s worlds a folder holds (complete or not): its ``meta/<world>`` folders.

    Raises
    ------
    DataError
        If the folder holds none.
    """
    from polarwater_detector.errors import DataError

    count = sum(1 for p in (Path(folder) / "meta").glob(f"{scenario}_*") if p.is_dir())
    if not count:
        raise DataError(f"{folder}: no world of scenario {scenario} (render it with --scenario {scenario})")
    return count


def check_disjoint(base_worlds: list[Any], range_worlds: list[Any]) -> dict[str, int]:
    """No range world is a base world: names and scene seeds disjoint, every range world a test world.

    Raises
    ------
    DataError
        If a name or a seed is shared, or a range world is a training world.
    """
    from polarwater_detector.errors import DataError

    names = {w.name for w in base_worlds} & {w.name for w in range_worlds}
    seeds = {w.config.seed for w in base_worlds} & {w.config.seed for w in range_worlds}
    training = [w.name for w in range_worlds if w.role != "test"]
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


def score_cells(models: list[Any], folder: Path, worlds: list[str], cache: Any) -> list[list[dict[str, Any]]]:
    """(replicate x world) single-frame reports of each world's test split by each model."""
    from polarwater_experiments.generalization import score_world

    return [[score_world(m, folder, w, cache, temporal=False) for w in worlds] for m in models]


def row_summary(cells: list[list[dict[str, Any]]], worlds: int) -> dict[str, Any]:
    """A row: the bins (:func:`~polarwater_experiments.generalization.range_bins`), target and metrics."""
    from polarwater_experiments.generalization import metric_matrix, range_bins, range_target, summarize

    bins = range_bins(cells)
    return {
        "worlds": worlds,
        "bins": bins,
        "target": range_target(bins, worlds),
        "metrics": {m: summarize(metric_matrix(cells, m)) for m in METRICS},
    }


def agreement(base: list[list[dict[str, Any]]], other: list[list[dict[str, Any]]]) -> list[dict[str, Any]]:
    """Per bin: the range worlds' mean rate minus the base worlds', its Welch SE, whether within 2 SE."""
    from polarwater_detector.evaluate import DISTANCE_EDGES_M
    from polarwater_experiments.generalization import group_difference, world_rates

    out = []
    for index, (low, high) in enumerate(itertools.pairwise(DISTANCE_EDGES_M)):
        a, b = world_rates(other, index), world_rates(base, index)
        d = group_difference(a, b) if len(a) >= 2 and len(b) >= 2 else {"difference": None, "se": None}
        diff, se = d.get("difference"), d.get("se")
        agrees = None if diff is None or not se else bool(abs(diff) <= AGREEMENT_SE * se)
        out.append(
            {"min_m": float(low), "max_m": float(high), "difference": diff, "se": se, "agrees": agrees}
        )
    return out


def run_range_worlds(
    out: str | Path,
    size: str = "reduced",
    scenario: str = "on_road",
    data: str | Path | None = None,
    range_data: str | Path | None = None,
    progress: bool = True,
    worlds: int | None = None,
    range_scenario: str | None = None,
) -> dict[str, Any]:
    """Train the held-out models on the base set, score the base and range worlds; write the result.

    ``data`` and ``worlds``: the base set, as :func:`~polarwater_experiments.generalization.held_out_set`;
    ``range_data``: the rendered range set (every complete world is scored), else rendered into ``out``;
    ``range_scenario``: a name or file (default: the base scenario's, :func:`range_scenario_name`).
    """
    from polarwater_detector.errors import ConfigError
    from polarwater_detector.fileio import ensure_folder, write_json, write_text
    from polarwater_detector.training import train
    from polarwater_experiments import generalization as gen
    from polarwater_experiments.runs import WITH_AZIMUTH, geometry_cache

    if size not in SIZES:
        raise ConfigError(f"unknown range_worlds size {size!r}; choose one of {', '.join(SIZES)}")
    set_name, replicates, default_count = SIZES[size]
    out = ensure_folder(out)
    start = time.perf_counter()
    held = gen.held_out_set(out, set_name, replicates, scenario, data, progress, worlds)
    range_name = range_scenario or range_scenario_name(held.scenario.name)
    range_folder = Path(range_data) if range_data is not None else out / "range_worlds"
    if range_data is None:
        range_obj, drawn = gen.draw(range_name, held.world_set, default_count)
        gen.render_worlds(range_folder, held.variant, range_obj, drawn, progress)
    else:
        from polarwater_simulator.scenario import load_scenario

        count = started_worlds(range_folder, load_scenario(range_name).name)
        range_obj, drawn = gen.draw(range_name, held.world_set, count)
    drawn = gen.complete_worlds(range_folder, drawn, roles=("test",))
    disjoint = check_disjoint(held.worlds, drawn)
    rendered = time.perf_counter()
    models = [
        train(held.folder, ws, ("train", "test"), features=WITH_AZIMUTH, seed=r, cache=held.cache)
        for r, ws in enumerate(held.draws)
    ]
    base_names, range_names = [w.name for w in held.tests], [w.name for w in drawn]
    base_cells = score_cells(models, held.folder, base_names, held.cache)
    range_cells = score_cells(models, range_folder, range_names, geometry_cache(range_folder))
    pooled = [b + r for b, r in zip(base_cells, range_cells, strict=True)]
    rows = {
        "base": row_summary(base_cells, len(base_names)),
        "range": row_summary(range_cells, len(range_names)),
        "pooled": row_summary(pooled, len(base_names) + len(range_names)),
    }
    result = {
        "size": size,
        "world_set": set_name,
        "worlds_read": worlds,
        "scenario": held.scenario.name,
        "range_scenario": range_obj.name,
        "data": str(held.folder),
        "range_data": str(range_folder),
        "replicates": replicates,
        "features": "with_azimuth",
        "train_worlds": held.pool,
        "training_draws": held.draws,
        "test_worlds": base_names,
        "range_worlds": range_names,
        "range_frames_per_world": len(drawn[0].config.sequence.test_frames()),
        "base_frames_per_world": len(held.tests[0].config.sequence.test_frames()),
        "disjoint": disjoint,
        "rows": rows,
        "agreement": agreement(base_cells, range_cells),
        "render_rate": gen.render_rate(range_folder),
        "seconds": {"render": rendered - start, "detector": time.perf_counter() - rendered},
    }
    write_json(out / "range_worlds.json", result, sort_keys=False, allow_nan=True)
    write_text(out / "range_worlds.md", markdown(result))
    plot_range_worlds(result, out / "range_worlds.png")
    return result


def run(
    out: Path,
    setting: str,
    scenario: str | None = None,
    data: list[Path] | None = None,
    range_data: Path | None = None,
    worlds: int | None = None,
) -> str:
    """The study at ``setting``; prints its findings."""
    from polarwater_experiments.study_runs import _progress, one_folder

    folder = one_folder(data, "range_worlds")
    result = run_range_worlds(out, setting, scenario or "on_road", folder, range_data, _progress(), worlds)
    return "\n".join(findings(result))


# -- summaries and presentation ----------------------------------------------------------------------------


def _target_text(row: dict[str, Any]) -> str:
    target = row["target"]
    worst = target["worst"]
    text = f"SE <= {target['target_se']:g} in {target['met']} of {target['bins']} bins from 3 to 60 m"
    if worst is not None:
        text += f" (widest {worst['se']:.3f} at {worst['min_m']:g}-{worst['max_m']:g} m)"
    if target["met"] < target["bins"] and target["worlds_needed"] is not None:
        text += f"; about {target['worlds_needed']} worlds of this kind would reach it at this spread"
    return text


def findings(result: dict[str, Any]) -> list[str]:
    """The target on the range and pooled rows, the agreement of short and benchmark worlds, the F1s."""
    rows = result["rows"]
    base, short, pooled = rows["base"], rows["range"], rows["pooled"]
    checked = [a for a in result["agreement"] if a["agrees"] is not None]
    agree = sum(a["agrees"] for a in checked)
    largest = max(checked, key=lambda a: abs(a["difference"]) / a["se"], default=None)
    lines = [
        f"range worlds ({short['worlds']} test worlds of {result['range_frames_per_world']} frames, held-out "
        f"models, single frame, with azimuth): {_target_text(short)}",
        f"pooled with the base set's {base['worlds']} test worlds ({pooled['worlds']} worlds): "
        f"{_target_text(pooled)}; the base set alone: {_target_text(base)}",
    ]
    if largest is not None:
        lines.append(
            f"the short worlds' rate agrees with the base set's within {AGREEMENT_SE:g} SE in {agree} of "
            f"{len(checked)} bins (largest: {largest['difference']:+.2f} +- {largest['se']:.2f} at "
            f"{largest['min_m']:g}-{largest['max_m']:g} m)"
        )
    lines.append(
        f"held-out F1 (single frame): {fmt(short['metrics']['f1'])} on the range worlds, "
        f"{fmt(base['metrics']['f1'])} on the base set's test worlds"
    )
    return lines


def range_table(result: dict[str, Any]) -> Any:
    """Rows base, range, pooled and range minus base: the rate per bin, mean +- SE (worlds with water)."""
    from polarwater_experiments.tables import Column, Table

    bins = result["rows"]["base"]["bins"]
    rows = []
    for name in ROWS:
        row = result["rows"][name]
        cells = [
            f"{fmt(b)} ({b.get('worlds', 0)})" if b.get("mean") is not None else "n/a" for b in row["bins"]
        ]
        rows.append((name, int(row["worlds"]), *cells, f"{row['target']['met']} of {row['target']['bins']}"))
    diffs = [
        fmt({"mean": a["difference"], "se": a["se"]}, sign=True) if a["difference"] is not None else "n/a"
        for a in result["agreement"]
    ]
    rows.append(("range - base", None, *diffs, ""))
    return Table(
        f"Detection rate per distance bin across worlds ({result['scenario']}; held-out models, each trained "
        f"on {len(result['training_draws'][0])} of the {len(result['train_worlds'])} training worlds, "
        f"{result['replicates']} replicate(s), with azimuth, "
        f"single frame): mean +- SE over test worlds (in brackets the worlds with water in the bin); "
        f"base: the base set's test worlds ({result['base_frames_per_world']} test frames each); range: the "
        f"{result['range_scenario']} worlds ({result['range_frames_per_world']} frames each); the last "
        "column: the bins from 3 to 60 m whose SE is <= 0.05.",
        (
            Column("worlds"),
            Column("test worlds", fmt="{:d}"),
            *(Column(f"{b['min_m']:g}-{b['max_m']:g} [m]") for b in bins),
            Column("bins at target"),
        ),
        rows,
    )


def markdown(result: dict[str, Any]) -> str:
    """The findings and the table."""
    from polarwater_experiments.tables import study_markdown

    heading = f"The range across many short test worlds: {result['scenario']} ({result['size']})"
    return study_markdown(heading, findings(result), [range_table(result)])


FIGURE_CAPTION = (
    "Left: the held-out detection rate against distance (single frame, with azimuth), mean +- SE over "
    "test worlds, for the base set's test worlds, the short range worlds and both pooled. Right: each "
    "row's SE per bin against the 0.05 target (dashed). Look at whether the short worlds follow the "
    "benchmark worlds' curve, and which bins still miss the target."
)


def plot_range_worlds(result: dict[str, Any], path: str | Path) -> Path:
    """The figure of :data:`FIGURE_CAPTION`."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from polarwater_detector.fileio import write_figure
    from polarwater_experiments.generalization import RANGE_TARGET_SE

    fig, (left, right) = plt.subplots(1, 2, figsize=(9.5, 3.6))
    for offset, name in zip((-0.04, 0.0, 0.04), ROWS, strict=True):
        bins = result["rows"][name]["bins"]
        centres = np.array([np.sqrt(b["min_m"] * b["max_m"]) for b in bins])
        means = np.array([np.nan if b["mean"] is None else b["mean"] for b in bins])
        ses = np.array([np.nan if b.get("se") is None else b["se"] for b in bins])
        label = f"{name} ({result['rows'][name]['worlds']} worlds)"
        left.errorbar(centres * (1 + offset), means, yerr=ses, marker="o", ms=4, capsize=3, label=label)
        right.plot(centres, ses, marker="o", ms=4, label=name)
    right.axhline(RANGE_TARGET_SE, color="0.3", ls="--", lw=1.0)
    edges = [bins[0]["min_m"], *(b["max_m"] for b in bins)]
    for ax in (left, right):
        ax.set_xscale("log")
        ax.set_xticks(edges, [f"{e:g}" for e in edges])
        ax.minorticks_off()
        ax.set_xlabel("distance [m], the bins' edges")
    left.set(ylabel="detection rate", ylim=(0.0, 1.05))
    right.set(ylabel="SE over worlds", ylim=(0.0, None))
    left.legend(fontsize=8)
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
        lambda result: (range_table(result),),
        plot_range_worlds,
        FIGURE_CAPTION,
    )
    return page.sections(out)
