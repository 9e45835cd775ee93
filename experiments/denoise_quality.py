"""OIDN's filter qualities (``render.denoise_quality``) on the budget study's image metric.

For each frame of the budget's fixed on-road drive, the left view is rendered at the default
budget (16 spp, with its guides), and its H and V film images are denoised at each quality
(``high``, ``balanced``, ``fast``), full frame. The metric is the budget study's
(:mod:`polarwater_experiments.render_budget.metrics`): the RMS error of the films' contrast
``(H - V) / (H + V)`` on the water pixels of the reference band (rows 0.47-0.70 of the height), against an
independent render of the band at ``--reference-spp``, net of that reference's own noise
(measured as the budget does, from two renders at a quarter of its spp). The denoiser's cost is
the process CPU seconds (all threads) of one 1280x720 denoise, the median over every call.

Also measured, ``pair``: both film images denoised in one OIDN call, side by side (one
(H, 2W, 3) image with the guides repeated). OIDN's RT filter takes a 3-channel colour image,
so the two images cannot be one image's channels; side by side is the one-call form its API
allows.

``python -m polarwater_experiments.denoise_quality [--frames N] [--reference-spp N] [--out DIR]``
writes ``denoise_quality.json`` in ``--out`` and prints a table.
"""

from __future__ import annotations

import argparse
import dataclasses
import logging
import statistics
import time
from pathlib import Path
from typing import Any

import numpy as np
from polarwater_experiments.render_budget.chain import BudgetRun
from polarwater_experiments.render_budget.metrics import contrast, luminance
from polarwater_experiments.render_budget.plan import PLANS, WATER_DOLP_TOLERANCE, BudgetPlan, band_rows
from polarwater_simulator import sensor_model
from polarwater_simulator.backend import active_variant, load_mitsuba
from polarwater_simulator.dataset import write_json
from polarwater_simulator.groundtruth import ground_truth
from polarwater_simulator.pipeline import view_seeds
from polarwater_simulator.ray_cache import film_angles
from polarwater_simulator.render import render_guides, render_stokes
from polarwater_simulator.scene_config import RenderConfig

logger = logging.getLogger(__name__)

LEVELS = (*sensor_model.DENOISE_QUALITIES, "pair")  # "pair": high, both films in one call


def plan(frames: int, reference_spp: int, width: int = 1280, height: int = 720) -> BudgetPlan:
    """The budget plan of this study: the default spp only, the full plan's band."""
    full = PLANS["full"]
    return dataclasses.replace(
        full,
        name="denoise_quality",
        width=width,
        height=height,
        frames=frames,
        spps=(RenderConfig().spp,),
        reference_spp=reference_spp,
        detector_seeds=1,
    )


def _denoised(linear: np.ndarray, guides: Any, quality: str, cpu: list[float]) -> np.ndarray:
    start = time.process_time()
    out = sensor_model.denoise(linear, guides.albedo, guides.normal, quality=quality)
    cpu.append(time.process_time() - start)
    return out


def _pair(h: np.ndarray, v: np.ndarray, guides: Any, cpu: list[float]) -> tuple[np.ndarray, np.ndarray]:
    """H and V denoised in one call (side by side); its CPU seconds are split over the two images."""
    width = h.shape[1]
    start = time.process_time()
    both = sensor_model.denoise(
        np.concatenate([h, v], axis=1),
        np.concatenate([guides.albedo] * 2, axis=1),
        np.concatenate([guides.normal] * 2, axis=1),
    )
    cpu.extend([(time.process_time() - start) / 2] * 2)
    return both[:, :width], both[:, width:]


def measure_frame(run: BudgetRun, frame: int, cpu: dict[str, list[float]]) -> dict[str, Any]:
    """Water contrast errors (sum of squares, count) of each level and the reference's noise, one frame."""
    top, bottom = band_rows(run.plan)
    camera = run.world.cameras(frame)[0]
    gt = ground_truth(run.scene, camera, run.config.camera.baseline_m, run.renderer.water_ids)
    water = gt.instance[top:bottom] > 0
    reference = run.band_contrast(run.reference_band(camera, frame), camera)
    noise = run.measure_reference_noise(frame)
    seed = view_seeds(run.config.seed, frame)[0]
    run.renderer.pose.move(camera)
    guides = render_guides(run.scene, run.renderer.pose.guide_integrator, seed=seed)
    stokes = render_stokes(run.scene, run.plan.spps[0], seed)
    raw = run.settings[False]
    h, v = (
        sensor_model.filtered_intensity(stokes, film_angles(camera, a), raw.max_transmittance, raw.efficiency)
        for a in (sensor_model.LEFT_POLARIZER_DEG, sensor_model.RIGHT_POLARIZER_DEG)
    )
    images: dict[str, tuple[np.ndarray, np.ndarray]] = {"raw": (h, v)}
    for level in sensor_model.DENOISE_QUALITIES:
        images[level] = (_denoised(h, guides, level, cpu[level]), _denoised(v, guides, level, cpu[level]))
    images["pair"] = _pair(h, v, guides, cpu["pair"])
    errors = {}
    for level, (hh, vv) in images.items():
        c = contrast(luminance(hh[top:bottom]), luminance(vv[top:bottom]))
        errors[level] = [float(np.sum((c - reference)[water] ** 2)), int(water.sum())]
    return {"frame": frame, "water_sse": errors, "reference_noise": noise}


def summarize(frames: list[dict[str, Any]], cpu: dict[str, list[float]], reference_spp: int) -> dict:
    """Per level: the water error net of the reference's noise (all frames, and per frame), CPU s per view."""
    rows: dict[str, Any] = {}
    variance = []  # the reference's contrast variance on water, per frame
    for f in frames:
        sse, count = f["reference_noise"]["difference_sse"]["water"]
        variance.append(sse / (2 * count) * f["reference_noise"]["spp"] / reference_spp)
    for level in ("raw", *LEVELS):
        per_frame = []
        for f, var in zip(frames, variance, strict=True):
            sse, count = f["water_sse"][level]
            per_frame.append(float(np.sqrt(max(sse / count - var, 0.0))))
        sse = sum(f["water_sse"][level][0] for f in frames)
        count = sum(f["water_sse"][level][1] for f in frames)
        mean_var = sum(v * f["water_sse"][level][1] for v, f in zip(variance, frames, strict=True)) / count
        calls = cpu.get(level, [])
        rows[level] = {
            "water_rms_measured": float(np.sqrt(sse / count)),  # before the reference's noise is taken off
            "water_error": float(np.sqrt(max(sse / count - mean_var, 0.0))),
            "water_error_per_frame": per_frame,
            "passes": bool(np.sqrt(max(sse / count - mean_var, 0.0)) <= WATER_DOLP_TOLERANCE),
            "denoise_cpu_s_per_view": statistics.median(calls) if calls else None,
            "denoise_cpu_s_range": [min(calls), max(calls)] if calls else None,
            "calls": len(calls),
        }
    return {"reference_water_rms_noise": float(np.sqrt(np.mean(variance))), "levels": rows}


SIZES = {"test": (1, 16, 160, 90), "paper": (2, 256, 1280, 720)}
"""Study size -> (frames, reference spp, width, height): ``paper`` is the docs/results run."""


def run_denoise_quality(
    out: Path, frames: int, reference_spp: int, width: int = 1280, height: int = 720
) -> dict[str, Any]:
    """Every level on ``frames`` frames against a ``reference_spp`` render; ``denoise_quality.json``."""
    mi = load_mitsuba()
    the_plan = plan(frames, reference_spp, width, height)
    run = BudgetRun(out, the_plan, mi, active_variant())
    cpu: dict[str, list[float]] = {level: [] for level in LEVELS}
    measured = []
    for frame in range(frames):
        measured.append(measure_frame(run, frame, cpu))
        logger.info("denoise quality: frame %d of %d done", frame + 1, frames)
    summary = {
        "plan": dataclasses.asdict(the_plan),
        "variant": active_variant(),
        "frames": measured,
        "cpu_s": cpu,
        **summarize(measured, cpu, reference_spp),
    }
    write_json(out / "denoise_quality.json", summary)
    return summary


def format_denoise_quality(summary: dict[str, Any]) -> str:
    """The reference noise and one line per level: water error, per frame, CPU cost."""
    lines = [f"reference water RMS noise {summary['reference_water_rms_noise']:.4f}"]
    for level, row in summary["levels"].items():
        seconds = row["denoise_cpu_s_per_view"]
        cost = "-" if seconds is None else f"{seconds:.2f} CPU-s/view"
        per_frame = ", ".join(f"{e:.4f}" for e in row["water_error_per_frame"])
        measured = row["water_rms_measured"]
        lines.append(
            f"{level:9s} water error {row['water_error']:.4f} ({per_frame}; gross {measured:.4f}) {cost}"
        )
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> dict[str, Any]:
    """Run the study and print its table; returns the summary."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--frames", type=int, default=2)
    parser.add_argument("--reference-spp", type=int, default=256)
    parser.add_argument("--width", type=int, default=1280)
    parser.add_argument("--height", type=int, default=720)
    parser.add_argument("--out", type=Path, default=Path("out/denoise_quality"))
    args = parser.parse_args(argv)
    summary = run_denoise_quality(args.out, args.frames, args.reference_spp, args.width, args.height)
    print(format_denoise_quality(summary))
    return summary


if __name__ == "__main__":
    main()
