"""Benchmark: frames per second of ``predict`` at 1280x720 on rendered sequences, per stage; and a unit bench.

The main figure times rendered video as :func:`~polarwater_detector.predict.predict` runs it
(:func:`~polarwater_detector.predict.detect_frames`, the loop it shares): every frame of a sequence's
folder decoded, its plane tracked from the previous frame's, the first frame (and any frame the
tracking gives up on) seeded by SGBM, and classified by a model trained with the fast settings
(:data:`~polarwater_detector.config.FAST_PIPELINE`) on the sequence's train split. Without ``--data``
short sequences of both shipped scenes are rendered first, at 1280x720 and the scenes' measured budget
(16 spp + OIDN), into ``--out`` (a temporary folder by default; a rerun reuses its frames).
Reported per scene: the median frame time (wall clock and process CPU, all threads, the frame's
decode included), the main thread's CPU time, per-stage medians (each stage's CPU time is that of
the thread that ran it: the reader thread for ``decode``), the bound those CPU times put on the frame
rate of two idle cores, the share of ground pixels scored again near the decision, and the frames
seeded by SGBM. The compiled kernels are compiled (or loaded) once before timing.

``--settings`` adds the unit benchmark: each setting of :data:`SETTINGS` (the exact pipeline, then
approximations added one at a time up to the fast settings) on one analytic test frame
(:mod:`polarwater_detector.testing`), with the tracked start moved by a fixed offset; with
``--data DIR --seq S`` every setting is also trained and scored on that dataset's splits, which gives
the speed/accuracy curve: each metric against the exact pipeline's (target: within 0.005), as means
over ``--seeds`` trainings, and the test frames' planes against the generator's truth.

Run ``python -m polarwater_experiments.bench_detector [--data DIR ...] [--render-frames N] [--render-size WxH]
[--out DIR] [--passes P] [--settings [--frames N] [--seq S] [--seeds K] [--only TEXT ...]] [--json FILE]``.
"""

from __future__ import annotations

import argparse
import dataclasses
import itertools
import logging
import os
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np
from polarwater_detector.config import FAST_PIPELINE, PipelineConfig
from polarwater_detector.fileio import write_figure, write_json
from polarwater_detector.ground import GroundPlane, PlaneFitConfig
from polarwater_detector.intrinsics import Intrinsics, zed_focal_px
from polarwater_detector.pipeline import classify, process_geometry
from polarwater_detector.plane_refinement import PlaneRefineConfig
from polarwater_detector.stereo import StereoConfig
from polarwater_detector.testing import EllipticalPuddle, SyntheticCamera, render, write_dataset
from polarwater_detector.training import train
from polarwater_experiments.tables import Column, Measured, Table

TARGET_FPS = 30.0
TRACKED_START_OFF_PX = 2.0
"""With plane tracking, each timed frame starts from the last plane with its horizon this far off,
alternately up and down [px]: the bench frame stands still, a car's does not (0.16 deg of pitch at
f = 720 px, more than the frame-to-frame change of a car's pitch at 30 fps)."""
ACCURACY_TOLERANCE = 0.005
METRICS = ("accuracy", "recall", "precision", "f1")
UNREFINED = PlaneRefineConfig(method="none")
SETTINGS: dict[str, PipelineConfig] = {
    "exact": PipelineConfig(),
    "exact without plane refinement (format 2)": PipelineConfig(refine=UNREFINED),
    "SGBM 1/4 size": PipelineConfig(stereo=StereoConfig(scale=0.25)),
    "SGBM 1/4 size, triangle rows": PipelineConfig(
        stereo=StereoConfig(scale=0.25), disparity_region="triangle"
    ),
    "+ 2x2 scoring": PipelineConfig(
        stereo=StereoConfig(scale=0.25), disparity_region="triangle", classify_step=2
    ),
    "+ 2x2 scoring, exact near the decision": dataclasses.replace(FAST_PIPELINE, track_plane=0),
    "+ plane tracked from the previous frame, refined as the exact (two rounds, every 2nd row)": (
        dataclasses.replace(FAST_PIPELINE, track_refine=None)
    ),
    "+ plane tracked, refined once on every 4th row (fast)": FAST_PIPELINE,
    "fast, seed plane from 1000 points in 10 steps": dataclasses.replace(
        FAST_PIPELINE, plane=PlaneFitConfig(max_points=1000, grid_step=4, max_iterations=10)
    ),
    "fast without plane refinement (format 2)": dataclasses.replace(FAST_PIPELINE, refine=UNREFINED),
}


def time_setting(
    frame: np.ndarray, camera: SyntheticCamera, config: PipelineConfig, frames: int
) -> dict[str, Any]:
    """Median seconds per frame and per stage of one setting on one synthetic frame."""
    with tempfile.TemporaryDirectory() as tmp:
        model = train(write_dataset(tmp, camera, frames=4), "synth", pixels_per_class=2000, config=config)
    calib = camera.calibration()
    previous = process_geometry(frame, calib, config)
    classify(previous, model)  # warm-up
    stages: dict[str, list[float]] = {}
    totals: list[float] = []
    cpu: list[float] = []
    for index in range(frames):
        seed = _moved(previous.plane, (-1) ** index * TRACKED_START_OFF_PX) if config.track_plane else None
        start, start_cpu = time.perf_counter(), time.process_time()
        geometry = process_geometry(frame, calib, config, start=seed)
        detection = classify(geometry, model)
        totals.append(time.perf_counter() - start)
        cpu.append(time.process_time() - start_cpu)
        for stage, seconds in {**geometry.timings, **detection.timings}.items():
            stages.setdefault(stage, []).append(seconds)
    return {
        "frame_s": float(np.median(totals)),
        "frame_cpu_s": float(np.median(cpu)),
        "stages_s": {stage: float(np.median(times)) for stage, times in stages.items()},
    }


def _moved(plane: GroundPlane, horizon_px: float) -> GroundPlane:
    """``plane`` with its horizon moved down by ``horizon_px`` rows (the slope kept) [px]."""
    return GroundPlane(plane.a, plane.b, plane.c - plane.b * horizon_px)


def score_setting(data: Path, seq: str, config: PipelineConfig, seeds: int = 1) -> dict[str, Any]:
    """Train on ``<seq>_train`` and score ``<seq>_test`` of a dataset with one setting, and check its planes.

    With ``seeds`` > 1 the model is trained once per seed (pixel samples and mixture starts) and the
    scores are the means (one training's precision scatters by about 0.02, more than the tolerance),
    with their standard errors in ``scores_se``. ``geometry`` holds the test frames' horizon row error
    (median and 95th percentile of its absolute value [px]) and psi's mean absolute error [deg].
    """
    from polarwater_detector.evaluate import evaluate
    from polarwater_detector.frames import GeometryCache
    from polarwater_detector.geometry_errors import split_errors
    from polarwater_experiments.runs import seed_means

    cache = GeometryCache.for_dataset(data, config)
    reports = []
    for seed in range(seeds):
        model = train(data, seq, "train", seed=seed, cache=cache)
        report = evaluate(model, data, seq, "test", cache=cache)
        reports.append({key: report[key] for key in (*METRICS, "frames", "skipped")})
    scores, errors = seed_means(reports)
    frames = split_errors(data, seq, "test", cache=cache)["frames"]
    horizon = np.abs([f["horizon_row_error_px"] for f in frames if "horizon_row_error_px" in f])
    psi = [f["psi_mean_abs_deg"] for f in frames if f.get("psi_mean_abs_deg") is not None]
    return {
        "scores": scores,
        "scores_se": {m: errors[m] for m in METRICS},
        "seeds": seeds,
        "geometry": {
            "horizon_median_px": float(np.median(horizon)) if horizon.size else None,
            "horizon_p95_px": float(np.percentile(horizon, 95)) if horizon.size else None,
            "psi_mae_deg": float(np.mean(psi)) if psi else None,
        },
    }


SEQUENCE_SCENES = ("on_road", "off_road")
"""The shipped scenes whose rendered sequences are timed when no ``--data`` is given."""
RENDER_FRAMES = 6
"""Frames rendered per scene by default: the first (seeded by SGBM) and five tracked ones."""


def render_sequences(
    out: Path, frames: int = RENDER_FRAMES, size: tuple[int, int] | None = None
) -> list[tuple[Path, str]]:
    """Render short sequences of the shipped scenes at 1280x720 (or ``size``) and their measured budget.

    Compact layout without history frames and without the Stokes layers (the detector reads the
    frames and masks only), its frames written as binary PPM, the real dataset's format that
    ``predict`` decodes on the real data (a lossless PNG of the same pixels costs about 25 CPU-ms more
    a frame to decode); consecutive frames, as a video. A rerun reuses the frames on disk.

    Returns
    -------
    list of (pathlib.Path, str)
        ``(dataset folder, sequence)`` per scene.
    """
    from polarwater_experiments.runs import render as render_scene
    from polarwater_experiments.runs import scene
    from polarwater_simulator.backend import active_variant, load_mitsuba

    load_mitsuba()
    overrides: dict[str, Any] = {
        "drive": {"frames": frames, "history_frames": 0},
        "render": {"layout": "compact", "stokes_layers": False, "image_format": "ppm"},
    }
    if size is not None:
        overrides["camera"] = {"width": size[0], "height": size[1], "focal_px": zed_focal_px(size[0])}
    datasets = []
    for name in SEQUENCE_SCENES:
        config = scene(name, overrides)
        datasets.append((render_scene(config, Path(out) / name, active_variant()), config.name))
    return datasets


def dataset_sequences(data: Path) -> list[tuple[Path, str]]:
    """``(data, sequence)`` for every sequence of a dataset with a train split list.

    Raises
    ------
    DataError
        If the folder holds no ``<seq>_train.txt``.
    """
    from polarwater_detector.errors import DataError

    names = sorted(p.name[: -len("_train.txt")] for p in Path(data).glob("*_train.txt"))
    if not names:
        raise DataError(f"{data}: no <seq>_train.txt split list; not a rendered dataset")
    return [(Path(data), name) for name in names]


def time_sequence(model: Any, data: Path, seq: str, passes: int = 3) -> dict[str, Any]:
    """Median seconds per frame and per stage of ``predict``'s loop over a sequence's frame folder.

    Each pass runs :func:`~polarwater_detector.predict.detect_frames` over every frame of
    ``video_<seq>`` in order, from an untracked start (so every pass counts an SGBM-seeded first
    frame). A frame's wall time is its wait for the decode plus its stages; its CPU time is the
    process's over that interval (all threads: the next frame's decode in the reader thread runs
    meanwhile). The stages' CPU times are the main thread's, ``decode``'s the reader thread's; on two
    idle cores a frame takes at least the largest of the main thread's, the reader's and half the
    process's CPU time (``two_core_s``). The kernels are compiled before timing.
    """
    from polarwater_detector.calibration import load_calibration
    from polarwater_detector.images import iter_frames
    from polarwater_detector.predict import detect_frames

    calib = load_calibration(data)
    folder = Path(data) / f"video_{seq}"
    for _ in detect_frames(model, itertools.islice(iter_frames(folder), 1), calib):
        pass  # compile (or load) the kernels, outside the timing
    totals: list[float] = []
    cpu: list[float] = []
    main_thread: list[float] = []
    stages: dict[str, list[float]] = {}
    stages_cpu: dict[str, list[float]] = {}
    rescored: list[float] = []
    seeded = flagged = 0
    for _ in range(passes):
        for frame in detect_frames(model, iter_frames(folder), calib):
            wall, thread = frame.stage_seconds(), frame.stage_seconds(cpu=True)
            totals.append(sum(wall.values()))
            cpu.append(frame.cpu_s)
            main_thread.append(sum(seconds for stage, seconds in thread.items() if stage != "decode"))
            for stage in wall:
                stages.setdefault(stage, []).append(wall[stage])
                stages_cpu.setdefault(stage, []).append(thread[stage])
            if frame.detection is None:
                flagged += 1
                continue
            rescored.append(frame.detection.rescored_fraction)
            seeded += not frame.tracked
    median_cpu = {stage: float(np.median(times)) for stage, times in stages_cpu.items()}
    main_cpu, frame_cpu = float(np.median(main_thread)), float(np.median(cpu))
    return {
        "frames": len(totals),
        "view": f"{calib.width}x{calib.height}",
        "passes": passes,
        "frame_s": float(np.median(totals)),
        "frame_cpu_s": frame_cpu,
        "frame_mean_s": float(np.mean(totals)),
        "main_cpu_s": main_cpu,
        "two_core_s": max(main_cpu, median_cpu["decode"], frame_cpu / 2),
        "stages_s": {stage: float(np.median(times)) for stage, times in stages.items()},
        "stages_cpu_s": median_cpu,
        "rescored_fraction": float(np.median(rescored)) if rescored else None,
        "seeded": seeded,
        "flagged": flagged,
    }


def bench_sequences(
    datasets: list[tuple[Path, str]], passes: int = 3, score: bool = False, seeds: int = 1
) -> dict[str, Any]:
    """Train a fast model on each sequence's train split and time :func:`time_sequence` on it.

    With ``score`` the fast settings are also scored against the exact ones on the sequence's test
    split (:func:`score_setting`; ``largest_change`` is the largest metric change, target 0.005).
    """
    results: dict[str, Any] = {}
    for data, seq in datasets:
        model = train(data, seq, "train", config=FAST_PIPELINE)
        entry = time_sequence(model, data, seq, passes)
        entry["data"] = str(data)
        if score:
            exact, fast = (
                score_setting(data, seq, config, seeds) for config in (PipelineConfig(), FAST_PIPELINE)
            )
            entry.update(exact=exact, fast=fast, largest_change=largest_gap(fast, exact))
        results[seq] = entry
    return results


def main(argv: list[str] | None = None) -> dict[str, Any]:
    """Print the frame rate and stage times on rendered sequences and, with ``--settings``, the unit bench."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument(
        "--data",
        type=Path,
        nargs="+",
        default=None,
        help="rendered datasets to time (default: render both scenes)",
    )
    parser.add_argument("--render-frames", type=int, default=RENDER_FRAMES, help="frames per rendered scene")
    parser.add_argument(
        "--render-size",
        type=_size,
        default=None,
        metavar="WxH",
        help="view size of the rendered sequences (default: 1280x720, the scenes' own)",
    )
    parser.add_argument(
        "--out", type=Path, default=None, help="where to render (default: a temporary folder)"
    )
    parser.add_argument("--passes", type=int, default=3, help="passes over each sequence (medians over all)")
    parser.add_argument("--score", action="store_true", help="score fast against exact on each sequence")
    parser.add_argument("--settings", action="store_true", help="also the unit bench of every setting")
    parser.add_argument("--frames", type=int, default=15, help="test frames timed per setting (--settings)")
    parser.add_argument("--seq", default=None, help="sequence of the first --data scoring the settings")
    parser.add_argument("--json", type=Path, default=None, help="write the results as JSON")
    parser.add_argument("--seeds", type=int, default=1, help="training seeds per scored setting (means)")
    parser.add_argument(
        "--only", nargs="+", default=None, metavar="TEXT", help="run only the settings whose name holds TEXT"
    )
    args = parser.parse_args(argv)
    logging.captureWarnings(True)  # a library's warnings (a mixture that did not converge) as log lines
    load_before = os.getloadavg()[0]
    results: dict[str, Any] = {"cpus": os.cpu_count()}
    with tempfile.TemporaryDirectory() as tmp:
        if args.data is None:
            datasets = render_sequences(args.out or Path(tmp), args.render_frames, args.render_size)
        else:
            datasets = [pair for data in args.data for pair in dataset_sequences(data)]
        results["sequences"] = bench_sequences(datasets, args.passes, args.score, args.seeds)
    if args.settings:
        results["settings"] = bench_settings(args)
    results["load_average_1min"] = (load_before, os.getloadavg()[0])
    if args.settings and args.data is not None and args.seq is not None:
        results["data"] = f"{args.data[0].name} ({args.seq})"
    print(format_bench(results))
    if args.json is not None:
        write_json(args.json, results, allow_nan=True)
    return results


def _size(text: str) -> tuple[int, int]:
    """``WxH`` [px] as ``(W, H)``; argparse reports a bad value in one line."""
    try:
        width, height = (int(part) for part in text.lower().split("x"))
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected WxH, e.g. 320x180, got {text!r}") from None
    if width < 16 or height < 9:
        raise argparse.ArgumentTypeError(f"a view of at least 16x9 px, got {text!r}")
    return width, height


def bench_settings(args: argparse.Namespace) -> dict[str, Any]:
    """The unit bench: every chosen setting timed on the test frame and, with ``--data --seq``, scored."""
    chosen = {
        name: config
        for name, config in SETTINGS.items()
        if name == "exact" or args.only is None or any(text in name for text in args.only)
    }
    camera = SyntheticCamera(Intrinsics.zed())
    frame = render(
        camera, (EllipticalPuddle(0.5, 8.0, 1.0, 2.0), EllipticalPuddle(-2.0, 15.0, 1.5, 3.0))
    ).side_by_side()
    settings: dict[str, Any] = {}
    for name, config in chosen.items():
        entry: dict[str, Any] = {"config": dataclasses.asdict(config)}
        entry.update(time_setting(frame, camera, config, args.frames))
        if args.data is not None and args.seq is not None:
            entry.update(score_setting(args.data[0], args.seq, config, args.seeds))
        settings[name] = entry
    return settings


BENCH_CAPTION = (
    "Frames per second of predict at 1280x720 (wall-clock median; hollow: from the process CPU time, "
    "the rate an idle machine reaches at least) against the largest change of accuracy, recall, "
    "precision or F1 from the exact pipeline on the dataset named in the table. Dotted: the 30 fps "
    "target and the 0.005 tolerance. Look for settings to the right of the fps line and below the "
    "tolerance line."
)


def largest_gap(entry: dict[str, Any], exact: dict[str, Any]) -> float | None:
    """Largest absolute metric difference of a scored setting from the exact pipeline's [-]."""
    gap = _largest(entry, exact)
    return None if gap is None else gap[1]


def largest_gap_error(entry: dict[str, Any], exact: dict[str, Any]) -> float | None:
    """Standard error of :func:`largest_gap` (both settings' seed errors in quadrature); None: one seed."""
    gap = _largest(entry, exact)
    if gap is None or entry is exact:
        return None
    mine, theirs = ((e.get("scores_se") or {}).get(gap[0]) for e in (entry, exact))
    return None if mine is None or theirs is None else float(np.hypot(mine, theirs))


def _largest(entry: dict[str, Any], exact: dict[str, Any]) -> tuple[str, float] | None:
    scores = entry.get("scores")
    if scores is None or exact.get("scores") is None:
        return None
    gaps = {
        m: abs(scores[m] - exact["scores"][m]) for m in METRICS if None not in (scores[m], exact["scores"][m])
    }
    return max(gaps.items(), key=lambda item: item[1]) if gaps else None


STAGES = ("rectify", "disparity", "plane", "refine", "warp", "angles", "features", "classify")
"""The pipeline's stages in the order they run (tables list them so)."""


def _ordered(results: dict[str, Any]) -> dict[str, Any]:
    """The settings exact first, then from the slowest to the fastest (JSON files sort their keys)."""
    settings = results["settings"]
    rest = sorted((n for n in settings if n != "exact"), key=lambda n: settings[n]["frame_s"], reverse=True)
    return {name: settings[name] for name in ["exact", *rest] if name in settings}


def bench_tables(results: dict[str, Any]) -> tuple[Table, ...]:
    """The rendered sequences' speed (wall clock and CPU), then the unit bench's settings when run."""
    tables = sequence_tables(results) if results.get("sequences") else ()
    return tables + (settings_tables(results) if results.get("settings") else ())


def sequence_tables(results: dict[str, Any]) -> tuple[Table, Table]:
    """Per rendered sequence: fps, the gap to the target, rescored share, stage medians in wall and CPU ms."""
    sequences = results["sequences"]
    timed = {stage for entry in sequences.values() for stage in entry["stages_s"]}
    stages = [s for s in ("decode", *STAGES) if s in timed] + sorted(timed - {"decode", *STAGES})
    load = results["load_average_1min"]
    scored = any("largest_change" in entry for entry in sequences.values())
    views = sorted({entry.get("view", "1280x720") for entry in sequences.values()})
    wall = Table(
        f"predict on rendered {' and '.join(views)} sequences (fast model trained on each sequence's train "
        "split; every "
        f"frame decoded, the plane tracked from the previous frame), medians per frame on {results['cpus']} "
        f"CPUs (1-min load average {load[0]:.1f} before, {load[1]:.1f} after); target {TARGET_FPS:.0f} fps. "
        "Stages in wall-clock ms.",
        (
            Column("sequence"),
            Column("frames timed"),
            Column("SGBM-seeded"),
            Column("fps", unit="1/s", fmt="{:.1f}"),
            Column("fps from CPU time", unit="1/s", fmt="{:.1f}"),
            Column("fps bound on 2 cores", unit="1/s", fmt="{:.1f}"),
            Column("speed-up to target", unit="x", fmt="{:.2f}"),
            Column("rescored", unit="% of ground", fmt="{:.1f}"),
            *((Column("largest change from exact", unit="fraction", fmt="{:.3f}"),) if scored else ()),
            *(Column(stage, unit="ms", fmt="{:.1f}", group="stage") for stage in stages),
        ),
        [
            (
                seq,
                entry["frames"],
                entry["seeded"],
                1.0 / entry["frame_s"],
                1.0 / entry["frame_cpu_s"],
                1.0 / entry["two_core_s"] if "two_core_s" in entry else None,
                TARGET_FPS * entry["frame_s"],
                None if entry["rescored_fraction"] is None else 100.0 * entry["rescored_fraction"],
                *((entry.get("largest_change"),) if scored else ()),
                *(1e3 * entry["stages_s"].get(stage, 0.0) for stage in stages),
            )
            for seq, entry in sequences.items()
        ],
    )
    cpu = Table(
        "The same frames in CPU ms, medians: the process's per frame (all threads), the main thread's "
        "(its stages), and per stage the CPU of the thread that ran it (decode: the reader thread, which "
        "decodes the next frame while the main thread works). 'fps bound on 2 cores' above is 1 / the "
        "largest of the main thread's, the reader's and half the process's CPU time: the rate two idle "
        "cores reach at most at these CPU times.",
        (
            Column("sequence"),
            Column("frame", unit="ms", fmt="{:.1f}"),
            Column("main thread", unit="ms", fmt="{:.1f}"),
            *(Column(stage, unit="ms", fmt="{:.1f}", group="stage") for stage in stages),
        ),
        [
            (
                seq,
                1e3 * entry["frame_cpu_s"],
                1e3 * entry["main_cpu_s"] if "main_cpu_s" in entry else None,
                *(1e3 * entry["stages_cpu_s"].get(stage, 0.0) for stage in stages),
            )
            for seq, entry in sequences.items()
        ],
    )
    return wall, cpu


def settings_tables(results: dict[str, Any]) -> tuple[Table, ...]:
    """Speed per stage of every setting, and, when scored, its metrics against the exact pipeline's."""
    settings = _ordered(results)
    timed = {stage for entry in settings.values() for stage in entry["stages_s"]}
    stages = [s for s in STAGES if s in timed] + sorted(timed - set(STAGES))
    load = results["load_average_1min"]
    speed = Table(
        f"predict at 1280x720, medians per frame on {results['cpus']} CPUs (1-min load average "
        f"{load[0]:.1f} before, {load[1]:.1f} after); target {TARGET_FPS:.0f} fps.",
        (
            Column("setting"),
            Column("fps", unit="1/s", fmt="{:.1f}"),
            Column("fps from CPU time", unit="1/s", fmt="{:.1f}"),
            *(Column(stage, unit="ms", fmt="{:.1f}", group="stage") for stage in stages),
        ),
        [
            (
                name,
                1.0 / entry["frame_s"],
                1.0 / entry["frame_cpu_s"],
                *(1e3 * entry["stages_s"].get(stage, 0.0) for stage in stages),
            )
            for name, entry in settings.items()
        ],
    )
    exact = settings["exact"]
    if exact.get("scores") is None:
        return (speed,)
    gaps = {name: largest_gap(entry, exact) for name, entry in settings.items()}
    seeds = exact.get("seeds", 1)
    scored = Table(
        f"Accuracy of each setting on {results.get('data', 'the dataset')} (trained on its train split, "
        f"scored on its test split"
        + (f"; means over {seeds} training seeds" if seeds > 1 else "")
        + f"), the largest change from the exact pipeline (tolerance {ACCURACY_TOLERANCE}), each +- its "
        "standard error (rounded to it), and the test frames' planes against the ground truth (horizon row "
        "error, psi).",
        (
            Column("setting"),
            *(Column(m, unit="fraction", fmt="{:.3f}") for m in METRICS),
            Column("largest change", unit="fraction", fmt="{:.3f}"),
            Column("within tolerance"),
            Column("median", unit="px", fmt="{:.2f}", group="horizon error"),
            Column("p95", unit="px", fmt="{:.2f}", group="horizon error"),
            Column("psi MAE", unit="deg", fmt="{:.2f}"),
        ),
        [
            (
                name,
                *(Measured(entry["scores"][m], (entry.get("scores_se") or {}).get(m)) for m in METRICS),
                Measured(gaps[name], largest_gap_error(entry, exact)),
                _verdict(gaps[name]),
                *(
                    (entry.get("geometry") or {}).get(k)
                    for k in ("horizon_median_px", "horizon_p95_px", "psi_mae_deg")
                ),
            )
            for name, entry in settings.items()
        ],
    )
    return speed, scored


def _verdict(gap: float | None) -> str | None:
    return None if gap is None else ("yes" if gap <= ACCURACY_TOLERANCE else "no")


def plot_bench(results: dict[str, Any], path: Path) -> Path:
    """Figure: fps against the largest metric change from the exact pipeline (the speed/accuracy curve)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(7.5, 4.5))
    if not results.get("settings"):  # rendered sequences only: their fps against the target
        names = list(results["sequences"])
        ax.barh(
            names, [1.0 / results["sequences"][n]["frame_s"] for n in names], color="C0", label="wall clock"
        )
        ax.plot(
            [1.0 / results["sequences"][n]["frame_cpu_s"] for n in names],
            names,
            "o",
            mfc="none",
            color="k",
            label="from CPU time",
        )
        ax.axvline(TARGET_FPS, ls=":", color="k")
        ax.set_xlabel("frames per second at 1280x720 [1/s]")
        ax.legend(fontsize=7)
        fig.tight_layout()
        write_figure(path, fig, dpi=100)
        plt.close(fig)
        return Path(path)
    settings = _ordered(results)
    exact = settings["exact"]
    for index, (name, entry) in enumerate(settings.items()):
        gap = largest_gap(entry, exact)
        if gap is None:
            continue
        colour = f"C{index % 10}"
        ax.plot(1.0 / entry["frame_s"], gap, "o", color=colour, label=name)
        ax.plot(1.0 / entry["frame_cpu_s"], gap, "o", mfc="none", color=colour)
    ax.axvline(TARGET_FPS, ls=":", color="k")
    ax.axhline(ACCURACY_TOLERANCE, ls=":", color="k")
    ax.set_xscale("log")
    ax.set_xlabel("frames per second at 1280x720 [1/s]")
    ax.set_ylabel("largest metric change from exact [-]")
    ax.legend(fontsize=7, loc="upper left")
    fig.tight_layout()
    write_figure(path, fig, dpi=100)
    plt.close(fig)
    return Path(path)


def format_bench(results: dict[str, Any]) -> str:
    """:func:`bench_tables` as text (Markdown): fps and stage times [ms] and, when scored, metric changes."""
    return "\n\n".join(table.to_markdown() for table in bench_tables(results))


if __name__ == "__main__":
    main()
