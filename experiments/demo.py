"""``polarwater demo``: the main job, small, end to end, on the built-in default.

Renders a few small frames, validates the energy model, trains and scores the
detector (Table I and the detection range, quick versions), runs the
ablations, and writes the report. About 10 minutes on a 2-core machine.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

from polarwater_detector.fileio import ensure_folder, write_json
from polarwater_experiments.ablations import run_ablations
from polarwater_experiments.examples import write_examples
from polarwater_experiments.range_study import run_range
from polarwater_experiments.report import write_report
from polarwater_experiments.sky_maps import render_sky_maps, write_sky_figure
from polarwater_experiments.table1 import run_table1
from polarwater_experiments.validation.cases import ValidationConfig
from polarwater_experiments.validation.runs import run_validation
from polarwater_simulator.sun import SunPosition

DEMO_SUN = SunPosition(40.0, 30.0)


def _timed(timings: dict[str, float], name: str, step: Callable[[], Any]) -> Any:
    start = time.perf_counter()
    result = step()
    timings[name] = round(time.perf_counter() - start, 2)
    return result


def run_demo(out: str | Path, mi: Any, progress: bool = True, steps: tuple[str, ...] | None = None) -> Path:
    """Run every quick experiment into ``out`` and write the report; returns the HTML path."""
    out = Path(out)
    ensure_folder(out)
    variant = mi.variant()
    timings: dict[str, float] = {}
    wanted = set(steps or ("validate", "sky", "table1", "examples", "range", "ablations"))
    if "validate" in wanted:
        _timed(
            timings,
            "validate",
            lambda: run_validation(ValidationConfig.create(quick=True), mi, out / "validate", progress),
        )
    if "sky" in wanted:
        _timed(
            timings,
            "sky",
            lambda: write_sky_figure(
                render_sky_maps(mi, DEMO_SUN, spp=32), DEMO_SUN, _folder(out / "sky") / "sky_polarization.png"
            ),
        )
    if "table1" in wanted:
        _timed(timings, "table1", lambda: run_table1(out / "table1", variant, quick=True, progress=progress))
    if "examples" in wanted:
        _timed(
            timings,
            "examples",
            lambda: write_examples(out / "table1" / "data" / "on_road", "on_road", out / "examples.png"),
        )
    if "range" in wanted:
        _timed(timings, "range", lambda: run_range(out / "range", variant, quick=True, progress=progress))
    if "ablations" in wanted:
        _timed(
            timings,
            "ablations",
            lambda: run_ablations(out / "ablations", variant, quick=True, progress=progress),
        )
    from polarwater_simulator.dataset import software_versions

    run = {
        "command": "polarwater demo",
        "variant": variant,
        "software": software_versions(),
        "timings_s": timings,
    }
    write_json(out / "run.json", run, sort_keys=False, allow_nan=True)
    return write_report(out)[0]


def _folder(path: Path) -> Path:
    return ensure_folder(path)
