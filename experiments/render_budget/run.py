"""The whole budget experiment, run or resumed in one folder."""

from __future__ import annotations

import logging
import time
from pathlib import Path
from typing import Any

from polarwater_experiments.render_budget.chain import BudgetRun, measure_depth
from polarwater_experiments.render_budget.choice import summarize
from polarwater_experiments.render_budget.noise import NOISE_FRAMES
from polarwater_experiments.render_budget.plan import PLANS
from polarwater_experiments.render_budget.scoring import score_detectors
from polarwater_simulator.dataset import write_json

log = logging.getLogger(__name__)


def run_budget(out: str | Path, variant: str, quick: bool = False, detector: bool = True) -> dict[str, Any]:
    """Run (or resume) the whole budget experiment in ``out``; returns ``budget.json``'s content."""
    from polarwater_simulator.backend import load_mitsuba

    out = Path(out)
    plan = PLANS["quick" if quick else "full"]
    run = BudgetRun(out, plan, load_mitsuba(variant), variant)
    for frame in range(plan.frames):
        if not run.frame_complete(frame):
            t0 = time.perf_counter()
            run.measure_frame(frame)
            log.info("frame %d/%d measured in %.0f s", frame + 1, plan.frames, time.perf_counter() - t0)
            summarize(out, plan)
        if not (out / "depth.json").is_file():
            log.info("max_depth study on frame 0")
            write_json(out / "depth.json", measure_depth(run))
    noise_file = out / "reference_noise.json"
    if not noise_file.is_file():
        log.info("reference noise, measured directly on %d frames", NOISE_FRAMES)
        frames = range(0, plan.frames, max(1, plan.frames // NOISE_FRAMES))[:NOISE_FRAMES]
        write_json(noise_file, [run.measure_reference_noise(f) for f in frames])
        summarize(out, plan)
    if detector:
        score_detectors(out, plan)
    return summarize(out, plan)
