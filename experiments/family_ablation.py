"""One family at a time, held out by world: a base set's test worlds again with a family added.

A *family scenario* draws the base scenario's worlds key for key (it ``extends`` the base, or
mirrors it as the rich scenarios do) and adds or replaces the keys of one family: cloudy skies
(``on_road_cloudy``), or the rich scenarios' vehicles, vegetation, structures and road wear
(``on_road_rich``). World ``i`` of both has the same scene seed, so the same puddles, sun, rig and
drive; only the family's keys differ (checked: :func:`family_worlds` refuses a world whose other
draws differ, and the result records the keys that do).

The study renders the family's version of each of the base set's test worlds (every listed
frame, compact layout, at the base set's size), trains held-out models on the base set's training
worlds (the generalization study's draws, :func:`~polarwater_experiments.generalization.training_draw`:
a fresh draw of K worlds and a training seed per replicate) with three feature sets (left only,
without azimuth, with azimuth), and scores every listed frame (both splits: the models never saw
these worlds) of each test world in both versions with the same models. Per family and feature
set: precision, recall and F1 in the family's worlds and the paired move from the base worlds,
mean +- SE over test worlds (each a mean over replicates); and what polarization pays (with
azimuth minus left only) in either version. Single-frame only: the compact layout has no history.

Run: ``polarwater experiment family_ablation --size paper --data BENCHMARK_SET --out DIR``
(``--families``: the family scenarios; by default the base's cloudy and rich ones).
"""

from __future__ import annotations

import logging
import time
from pathlib import Path
from typing import Any

from polarwater_experiments.generalization import fmt, paired_difference, world_mean

logger = logging.getLogger(__name__)

SIZES = {"test": ("quick", 1), "reduced": ("reduced", 2), "paper": ("paper", 2)}
"""Size -> the generalization world set of the base worlds and the training replicates."""
FAMILIES = {"on_road": ("on_road_cloudy", "on_road_rich"), "off_road": ("off_road_cloudy", "off_road_rich")}
"""The shipped family scenarios of each base scenario."""
METRICS = ("precision", "recall", "f1")
SPLITS = ("train", "test")
"""Every listed frame of a test world is scored (no model trained on it)."""


def changed_keys(base: Any, family: Any) -> list[str]:
    """The draws ``family`` gives that ``base`` does not, or gives otherwise (the family's keys)."""
    return sorted(k for k, d in family.draws.items() if k not in base.draws or base.draws[k] != d)


def family_worlds(base: Any, family: Any, worlds: list[Any], overrides: dict[str, Any]) -> list[Any]:
    """``family``'s worlds of the same indices as ``worlds`` (the base's), with the base's other draws.

    Raises
    ------
    ConfigError
        A family world's scene seed, or a draw outside the family's keys, differs from the base world's.
    """
    from polarwater_detector.errors import ConfigError
    from polarwater_simulator.scenario import draw_world

    own = set(changed_keys(base, family))
    out = []
    for world in worlds:
        drawn = draw_world(family, world.index, overrides=overrides)
        shared = {k: v for k, v in world.drawn.items() if k not in own and k in drawn.drawn}
        if drawn.config.seed != world.config.seed or any(drawn.drawn[k] != v for k, v in shared.items()):
            raise ConfigError(
                f"{family.source}: world {world.index} is not {base.name}'s world {world.index} with the "
                f"family's keys changed (another seed or other draws): it does not extend {base.name}"
            )
        out.append(drawn)
    return out


def _family_overrides(world_set: Any) -> dict[str, Any]:
    """The family worlds' overrides: the base set's size, compact (no history: single-frame scoring)."""
    from polarwater_simulator.scene_config import merge

    return merge(world_set.overrides(), {"render": {"layout": "compact"}})


def score_worlds(models: list[Any], data: Path, worlds: list[str], cache: Any) -> dict[str, dict[str, Any]]:
    """Each world's metrics over both splits, the mean over the models (replicates)."""
    from polarwater_detector.evaluate import evaluate

    out = {}
    for world in worlds:
        reports = [evaluate(m, data, world, SPLITS, cache=cache) for m in models]
        out[world] = {k: world_mean([r.get(k) for r in reports])["mean"] for k in METRICS}
    return out


def run_family_ablation(
    out: str | Path,
    size: str = "reduced",
    scenario: str = "on_road",
    families: list[str] | None = None,
    data: str | Path | None = None,
    progress: bool = True,
    worlds: int | None = None,
) -> dict[str, Any]:
    """Render the families' test worlds, train the held-out models, score both versions; write the result.

    ``data`` and ``worlds``: the base set, as :func:`~polarwater_experiments.generalization.held_out_set`.
    """
    from polarwater_detector.errors import ConfigError
    from polarwater_detector.fileio import ensure_folder, write_json, write_text
    from polarwater_detector.training import train
    from polarwater_experiments import generalization as gen
    from polarwater_experiments.ablations import FEATURE_SETS
    from polarwater_experiments.runs import geometry_cache
    from polarwater_simulator.scenario import load_scenario

    if size not in SIZES:
        raise ConfigError(f"unknown family_ablation size {size!r}; choose one of {', '.join(SIZES)}")
    set_name, replicates = SIZES[size]
    out = ensure_folder(out)
    names = list(families) if families else list(FAMILIES.get(scenario, ()))
    if not names:
        raise ConfigError(f"--families: no shipped family scenario of {scenario}; name one or more")
    start = time.perf_counter()
    held_set = gen.held_out_set(out, set_name, replicates, scenario, data, progress, worlds)
    base, folder, cache, tests, draws = (
        held_set.scenario,
        held_set.folder,
        held_set.cache,
        held_set.tests,
        held_set.draws,
    )
    models = {
        name: [train(folder, ws, SPLITS, features=f, seed=r, cache=cache) for r, ws in enumerate(draws)]
        for name, f in FEATURE_SETS.items()
    }
    base_scores = {
        name: score_worlds(ms, folder, [w.name for w in tests], cache) for name, ms in models.items()
    }
    result_families: dict[str, Any] = {}
    for family_name in names:
        family = load_scenario(family_name)
        own = changed_keys(base, family)
        versions = family_worlds(base, family, tests, _family_overrides(held_set.world_set))
        family_folder = out / "families" / family.name
        gen.render_worlds(family_folder, held_set.variant, family, versions, progress)
        family_cache = geometry_cache(family_folder)
        pairs = dict(zip([w.name for w in versions], [w.name for w in tests], strict=True))
        rows = {}
        for name, ms in models.items():
            scores = score_worlds(ms, family_folder, list(pairs), family_cache)
            rows[name] = {"family": {pairs[w]: v for w, v in scores.items()}, "base": base_scores[name]}
        result_families[family.name] = {
            "source": family.source,
            "changed_keys": own,
            "worlds": list(pairs),
            "world_values": {w.name: {k: w.drawn.get(k) for k in own} for w in versions},
            "rows": rows,
        }
        logger.info("family %s scored on %d test worlds", family.name, len(versions))
    result = {
        "size": size,
        "world_set": set_name,
        "worlds_read": worlds,
        "scenario": base.name,
        "data": str(folder),
        "replicates": replicates,
        "train_worlds": held_set.pool,
        "training_draws": draws,
        "test_worlds": [w.name for w in tests],
        "feature_sets": {name: list(f) for name, f in FEATURE_SETS.items()},
        "families": result_families,
        "seconds": time.perf_counter() - start,
    }
    write_json(out / "family_ablation.json", result, sort_keys=False, allow_nan=True)
    write_text(out / "family_ablation.md", markdown(result))
    plot_family_ablation(result, out / "family_ablation.png")
    return result


def run(
    out: Path,
    setting: str,
    scenario: str | None = None,
    data: list[Path] | None = None,
    families: list[str] | None = None,
    worlds: int | None = None,
) -> str:
    """The study at ``setting``; prints its findings."""
    from polarwater_experiments.study_runs import _progress, one_folder

    folder = one_folder(data, "family_ablation")
    result = run_family_ablation(out, setting, scenario or "on_road", families, folder, _progress(), worlds)
    return "\n".join(findings(result))


# -- summaries and presentation ----------------------------------------------------------------------------


def move(entry: dict[str, Any], features: str, metric: str) -> dict[str, Any]:
    """The family's worlds minus the base worlds: ``metric`` of ``features``, paired world by world."""
    row = entry["rows"][features]
    return paired_difference(row["family"], row["base"], metric)


def level(entry: dict[str, Any], features: str, metric: str, version: str = "family") -> dict[str, Any]:
    """``metric`` of ``features`` in ``version`` (``family`` or ``base``): mean +- SE over test worlds."""
    return world_mean([v[metric] for v in entry["rows"][features][version].values()])


def polarization_pays(entry: dict[str, Any], version: str) -> dict[str, Any]:
    """With azimuth minus left only, F1, in ``version``'s worlds, paired world by world."""
    rows = entry["rows"]
    return paired_difference(rows["with_azimuth"][version], rows["left_only"][version], "f1")


def findings(result: dict[str, Any]) -> list[str]:
    """Per family: its F1 and precision move with azimuth, what polarization pays; the costliest family."""
    lines = []
    for name, entry in result["families"].items():
        f1, precision = move(entry, "with_azimuth", "f1"), move(entry, "with_azimuth", "precision")
        pays_f, pays_b = polarization_pays(entry, "family"), polarization_pays(entry, "base")
        lines.append(
            f"{name} ({', '.join(entry['changed_keys'])}): with azimuth, F1 moves by {fmt(f1, sign=True)} "
            f"and precision by {fmt(precision, sign=True)} from the base worlds (paired over "
            f"{f1['worlds']} test worlds, held-out models); polarization (with azimuth minus left only) "
            f"pays {fmt(pays_f, sign=True)} F1 in the family's worlds against {fmt(pays_b, sign=True)} "
            "in the base worlds"
        )
    costs = [(move(e, "with_azimuth", "precision")["mean"], n) for n, e in result["families"].items()]
    costs = [(c, n) for c, n in costs if c is not None]
    if len(costs) > 1:
        cost, name = min(costs)
        lines.append(f"the family costing the most precision (with azimuth) is {name}: {cost:+.3f}")
    return lines


def family_table(result: dict[str, Any]) -> Any:
    """Rows family x feature set: precision, recall, F1 in the family's worlds; the F1 and precision moves."""
    from polarwater_experiments.tables import Column, Measured, Table

    def cell(summary: dict[str, Any]) -> Measured:
        return Measured(summary["mean"], summary["se"])

    rows = []
    for name, entry in result["families"].items():
        for features in entry["rows"]:
            rows.append(
                (
                    name,
                    features.replace("_", " "),
                    *(cell(level(entry, features, m)) for m in METRICS),
                    cell(move(entry, features, "f1")),
                    cell(move(entry, features, "precision")),
                )
            )
    return Table(
        f"One family at a time ({result['scenario']}'s {len(result['test_worlds'])} test worlds, each again "
        f"with the family; held-out models, each trained on {len(result['training_draws'][0])} of the "
        f"{len(result['train_worlds'])} training worlds, "
        f"{result['replicates']} replicate(s); every listed frame scored, single frame): the family's "
        "worlds' metrics and their paired moves from the base worlds, mean +- SE over test worlds.",
        (
            Column("family"),
            Column("features"),
            *(Column(m, fmt="{:.3f}") for m in METRICS),
            Column("F1 move", fmt="{:+.3f}"),
            Column("precision move", fmt="{:+.3f}"),
        ),
        rows,
    )


def markdown(result: dict[str, Any]) -> str:
    """The findings and the table."""
    from polarwater_experiments.tables import study_markdown

    heading = f"One family at a time: {result['scenario']} ({result['size']})"
    return study_markdown(heading, findings(result), [family_table(result)])


FIGURE_CAPTION = (
    "The F1 move from the base worlds to the same worlds with one family added, per family and feature "
    "set (bars: SE over test worlds, paired), scored by models trained on other worlds. Look at which "
    "family pulls F1 down most, and whether the polarization features (with azimuth) lose less than "
    "the left image alone."
)


def plot_family_ablation(result: dict[str, Any], path: str | Path) -> Path:
    """The figure of :data:`FIGURE_CAPTION`."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np
    from polarwater_detector.fileio import write_figure

    names = list(result["families"])
    features = list(result["feature_sets"])
    fig, ax = plt.subplots(figsize=(2.2 + 1.6 * len(names), 3.6))
    width = 0.8 / len(features)
    for j, feature in enumerate(features):
        moves = [move(result["families"][n], feature, "f1") for n in names]
        x = np.arange(len(names)) + (j - (len(features) - 1) / 2) * width
        ax.bar(
            x, [m["mean"] or 0.0 for m in moves], width, yerr=[m["se"] or 0.0 for m in moves], label=feature
        )
    ax.axhline(0.0, color="0.3", lw=0.8)
    ax.set(xticks=np.arange(len(names)), xticklabels=names, ylabel="F1 move from the base worlds")
    ax.legend(fontsize=8)
    write_figure(path, fig, dpi=110, bbox_inches="tight")
    plt.close(fig)
    return Path(path)


def sections(out: Path) -> list[Any]:
    """The report's section, from ``family_ablation/family_ablation.json``."""
    from polarwater_experiments.report import StudyPage

    page = StudyPage(
        "family_ablation",
        "One family at a time, held out by world",
        "family ablation",
        findings,
        lambda result: (family_table(result),),
        plot_family_ablation,
        FIGURE_CAPTION,
    )
    return page.sections(out)
