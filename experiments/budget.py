"""The render budget, chosen by measurement (a façade).

The code lives in :mod:`polarwater_experiments.render_budget`, one module per concern (plan,
render chain, metrics, reference noise, choice rule, detector scoring, resume bookkeeping,
presentation); this module re-exports its public names so that
``from polarwater_experiments.budget import ...`` and ``polarwater experiment budget`` keep working.
"""

from __future__ import annotations

from polarwater_experiments.render_budget.chain import BudgetRun, measure_depth
from polarwater_experiments.render_budget.choice import (
    choose_budget,
    detector_reference,
    gap_errors,
    summarize,
)
from polarwater_experiments.render_budget.metrics import contrast, dolp_aolp, luminance
from polarwater_experiments.render_budget.noise import (
    NOISE_FIT_MIN_SPP,
    NOISE_FRAMES,
    NOISE_SPLIT,
    fit_noise,
    net_rms,
    reference_noise,
)
from polarwater_experiments.render_budget.plan import (
    AOLP_MIN_DOLP,
    DENOISE_MARGIN_PX,
    DETECTOR_METRICS,
    DETECTOR_TOLERANCE,
    PLANS,
    REGIONS,
    SEQ,
    SGBM_BAD_PX,
    SPOTS,
    WATER_DOLP_TOLERANCE,
    BudgetPlan,
    band_rows,
    budget_scene,
    increments,
    variant_name,
)
from polarwater_experiments.render_budget.presentation import (
    BUDGET_CAPTION,
    budget_summary,
    budget_tables,
    format_budget,
    plot_budget,
)
from polarwater_experiments.render_budget.progress import complete_split_lists, frame_done
from polarwater_experiments.render_budget.run import run_budget
from polarwater_experiments.render_budget.scoring import score_detectors, scoring_order, seed_statistics

__all__ = [
    "AOLP_MIN_DOLP",
    "BUDGET_CAPTION",
    "DENOISE_MARGIN_PX",
    "DETECTOR_METRICS",
    "DETECTOR_TOLERANCE",
    "NOISE_FIT_MIN_SPP",
    "NOISE_FRAMES",
    "NOISE_SPLIT",
    "PLANS",
    "REGIONS",
    "SEQ",
    "SGBM_BAD_PX",
    "SPOTS",
    "WATER_DOLP_TOLERANCE",
    "BudgetPlan",
    "BudgetRun",
    "band_rows",
    "budget_scene",
    "budget_summary",
    "budget_tables",
    "choose_budget",
    "complete_split_lists",
    "contrast",
    "detector_reference",
    "dolp_aolp",
    "fit_noise",
    "format_budget",
    "frame_done",
    "gap_errors",
    "increments",
    "luminance",
    "measure_depth",
    "net_rms",
    "plot_budget",
    "reference_noise",
    "run_budget",
    "score_detectors",
    "scoring_order",
    "seed_statistics",
    "summarize",
    "variant_name",
]
