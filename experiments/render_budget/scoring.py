"""The detector on every budget's dataset: trainings over seeds, and their means and standard errors."""

from __future__ import annotations

import json
import logging
import time
from pathlib import Path
from typing import Any

from polarwater_detector.errors import TrainingDataError
from polarwater_experiments.render_budget.plan import (
    DETECTOR_METRICS,
    SEQ,
    BudgetPlan,
    budget_scene,
    variant_name,
)
from polarwater_experiments.render_budget.progress import complete_split_lists
from polarwater_experiments.runs import WITH_AZIMUTH, seed_means, train_and_score
from polarwater_simulator.dataset import write_json, write_sequence_files

log = logging.getLogger(__name__)


def scoring_order(spps: tuple[int, ...]) -> list[tuple[int, bool]]:
    """Budgets in the order the detector scores them: the largest first (the reference), then the rest.

    Denoised budgets come before raw ones, cheapest first, so that a run cut
    short has scored the candidates the choice needs.

    >>> scoring_order((1, 4, 16))
    [(16, True), (16, False), (1, True), (4, True), (1, False), (4, False)]
    """
    largest = max(spps)
    rest = [(s, True) for s in spps if s != largest] + [(s, False) for s in spps if s != largest]
    return [(largest, True), (largest, False), *rest]


def score_detectors(out: Path, plan: BudgetPlan) -> None:
    """Train and score the detector on every budget's dataset, once per training seed.

    Skips the budgets already scored on the same frames with as many seeds.
    """
    from polarwater_experiments.runs import geometry_cache

    for spp, dn in scoring_order(plan.spps):
        name = variant_name(spp, dn)
        target = out / "detector" / f"{name}.json"
        data = out / "data" / name
        write_sequence_files(budget_scene(plan, spp, dn), data)
        counts = complete_split_lists(data)
        if target.is_file():
            done = json.loads(target.read_text())
            if done.get("split_frames") == counts and done.get("seeds") == plan.detector_seeds:
                continue
        if not counts["train"] or not counts["test"]:
            log.warning("detector on %s: no complete train or test frame yet", name)
            continue
        log.info("detector on %s (%s), %d training seeds", name, counts, plan.detector_seeds)
        t0 = time.perf_counter()
        cache = geometry_cache(data)  # the frames' geometry, shared by the seeds
        try:
            reports = [
                train_and_score(data, SEQ, WITH_AZIMUTH, seed=seed, cache=cache, check=False)
                for seed in range(plan.detector_seeds)
            ]
        except TrainingDataError as exc:  # e.g. every training frame flagged at 1 spp: a result
            reports = [{"error": str(exc), "frames": 0}]
        summary = seed_statistics(reports)
        summary.update(split_frames=counts, seconds=time.perf_counter() - t0)
        write_json(target, summary)


def seed_statistics(reports: list[dict[str, Any]]) -> dict[str, Any]:
    """The detector's metrics over training seeds: their means and the means' standard errors.

    >>> stats = seed_statistics([{"accuracy": 0.9, "recall": 0.8, "precision": 0.5, "frames": 6},
    ...                          {"accuracy": 0.9, "recall": 0.6, "precision": 0.7, "frames": 6}])
    >>> round(stats["recall"], 9), round(stats["se"]["recall"], 9), stats["seeds"]
    (0.7, 0.1, 2)
    """
    first = reports[0]
    if first.get("error"):
        return {**{m: None for m in DETECTOR_METRICS}, "se": None, "seeds": 0, **first, "skipped": None}
    mean, se = seed_means([{m: r[m] for m in DETECTOR_METRICS} for r in reports])
    return {
        **mean,
        "se": se,
        "seeds": len(reports),
        "frames": first.get("frames"),
        "skipped": first.get("skipped"),
        "error": None,
    }
