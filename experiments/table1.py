"""The paper's Table I on synthetic on-road and off-road sequences.

Split sizes follow the paper (on-road 54 train / 65 test, off-road 71 / 80);
test frames are spread evenly over the drive, and the last stretch of each
drive has no puddles, so some test frames contain no water. The detector is
trained and scored without and with the azimuth feature.
"""

from __future__ import annotations

import json
import time
from pathlib import Path
from typing import Any

from polarwater_detector.fileio import ensure_folder, write_json
from polarwater_experiments.runs import (
    PRESETS,
    WITH_AZIMUTH,
    WITHOUT_AZIMUTH,
    Preset,
    describe,
    geometry_cache,
    render,
    scene,
    size_name,
    train_and_score,
)
from tqdm import tqdm

PAPER: dict[str, dict[str, Any]] = {
    "on_road": {
        "train": 54,
        "test": 65,
        "accuracy": (0.956, 0.970),
        "recall": (0.906, 0.860),
        "precision": (0.247, 0.378),
    },
    "off_road": {
        "train": 71,
        "test": 80,
        "accuracy": (0.933, 0.931),
        "recall": (0.824, 0.837),
        "precision": (0.223, 0.220),
    },
}
METRICS = ("accuracy", "recall", "precision")
MIN_FRAMES = 3
QUICK_SPOTS = (
    {"distance_m": 7.0, "lateral_m": 0.6, "diameter_m": 2.5},
    {"distance_m": 13.0, "lateral_m": -1.2, "diameter_m": 3.0},
)


def split_sizes(seq: str, frame_scale: float) -> tuple[int, int]:
    """Train and test frame counts: the paper's, scaled (at least 3 each)."""
    paper = PAPER[seq]
    return (
        max(MIN_FRAMES, round(paper["train"] * frame_scale)),
        max(MIN_FRAMES, round(paper["test"] * frame_scale)),
    )


def sequence_config(seq: str, preset_name: str | Preset) -> Any:
    """Return the scene of sequence ``seq`` at a preset's size (a name of ``PRESETS`` or a ``Preset``)."""
    preset = PRESETS[preset_name] if isinstance(preset_name, str) else preset_name
    n_train, n_test = split_sizes(seq, preset.frame_scale)
    frames = n_train + n_test
    base = scene(seq)
    travel = frames * base.drive.speed_mps / base.drive.fps
    overrides = preset.overrides()
    overrides["drive"] = {"frames": frames, "test_fraction": n_test / frames}
    reach = base.puddles.distance_m.max
    # the last ~12 % of a drive longer than the view range sees no puddle at all
    tail = reach + 0.12 * travel if travel > reach else 0.0
    overrides["puddles"] = {"free_tail_m": tail, "count": max(base.puddles.count, int(travel / 8))}
    if travel <= reach:  # a short drive: make sure the first frames see water close by
        overrides["puddles"]["spots"] = [dict(s) for s in QUICK_SPOTS]
    overrides["ground"] = {"length_m": base.drive.start_m + travel + 150.0}
    return scene(seq, overrides)


def run_table1(
    out: str | Path,
    variant: str,
    quick: bool = False,
    progress: bool = True,
    size: str | None = None,
    sequences: tuple[str, ...] = tuple(PAPER),
) -> dict[str, Any]:
    """Render both sequences, train and score both feature sets; write ``table1.json``.

    ``size`` names a preset of :data:`polarwater_experiments.runs.PRESETS` (``paper``: 1280x720 at
    the measured budget); without it ``quick`` picks ``quick`` or ``full``. Each row records its
    render and detector wall times [s]. ``sequences`` picks the rows (both by default).
    """
    out = Path(out)
    preset = size_name(size, quick)
    rows: dict[str, Any] = {}
    unknown = sorted(set(sequences) - set(PAPER))
    if unknown:
        raise ValueError(f"unknown Table I sequence(s) {', '.join(unknown)}; choose from {', '.join(PAPER)}")
    for seq in tqdm(sequences, desc="table1", unit="sequence", disable=not progress):
        config = sequence_config(seq, preset)
        start = time.perf_counter()
        data = render(config, out / "data" / seq, variant, progress)
        rendered = time.perf_counter()
        n_train, n_test = split_sizes(seq, PRESETS[preset].frame_scale)
        cache = geometry_cache(data)  # both feature sets score the same frames: geometry once
        rows[seq] = {
            "train": n_train,
            "test": n_test,
            "without_azimuth": train_and_score(data, seq, WITHOUT_AZIMUTH, temporal=True, cache=cache),
            "with_azimuth": train_and_score(data, seq, WITH_AZIMUTH, temporal=True, cache=cache),
            "seconds": {
                "render": rendered - start,  # this call's: 0 when every frame was already on disk
                "render_recorded": recorded_render_seconds(data),
                "detector": time.perf_counter() - rendered,
            },
        }
    result = {
        "preset": describe(PRESETS[preset]),
        "variant": variant,
        "quick": quick,
        "rows": rows,
        "paper": PAPER,
    }
    ensure_folder(out)
    write_json(out / "table1.json", result, sort_keys=False, allow_nan=True)
    return result


def recorded_render_seconds(data: Path) -> float | None:
    """Sum of the frames' total times in a dataset's ``timings.json`` [s] (None without one)."""
    path = data / "timings.json"
    if not path.is_file():
        return None
    timings = json.loads(path.read_text())
    totals = [t.get("total_s", 0.0) for t in timings.get("frames", {}).values()]
    return float(sum(totals)) if totals else None


def _pair(row: dict[str, Any], metric: str, temporal: bool = False) -> str:
    def fmt(report: dict[str, Any]) -> str:
        value = (report.get("temporal") or {}).get(metric) if temporal else report[metric]
        return "  n/a" if value is None else f"{value:.3f}"

    return f"{fmt(row['without_azimuth'])}/{fmt(row['with_azimuth'])}"


def format_table1(result: dict[str, Any]) -> str:
    """Table I layout: 'without/with azimuth' per cell, the paper's row under ours."""
    lines = [
        f"Table I (synthetic, {result['preset']['name']}: {result['preset']['width']}x"
        f"{result['preset']['height']}, {result['preset']['spp']} spp) - cells are without/with azimuth",
        f"{'Seq.':<18}{'Train':>6}{'Test':>6}  {'Accuracy':>13}  {'Recall':>13}  {'Precision':>13}",
    ]
    for seq, row in result["rows"].items():
        cells = "  ".join(f"{_pair(row, m):>13}" for m in METRICS)
        lines.append(f"{seq + ' (ours)':<18}{row['train']:>6}{row['test']:>6}  {cells}")
        if "temporal" in row["with_azimuth"]:
            cells = "  ".join(f"{_pair(row, m, temporal=True):>13}" for m in METRICS)
            lines.append(f"{seq + ' (temporal)':<18}{row['train']:>6}{row['test']:>6}  {cells}")
        paper = result["paper"][seq]
        cells = "  ".join(f"{paper[m][0]:.3f}/{paper[m][1]:.3f}".rjust(13) for m in METRICS)
        lines.append(f"{seq + ' (paper)':<18}{paper['train']:>6}{paper['test']:>6}  {cells}")
    for seq, row in result["rows"].items():
        check = row["with_azimuth"].get("ground_truth_check")
        if check:
            errs = ", ".join(f"{k} {v:.2f}" for k, v in check["mean_abs"].items())
            lines.append(
                f"{seq} ground truth check ({check['frames']} test frames, "
                f"{check['flagged']} flagged): {errs}"
            )
    return "\n".join(lines)
