"""The choice rule: the cheapest budget within tolerance of the detector's reference (``budget.json``)."""

from __future__ import annotations

import json
from dataclasses import asdict
from pathlib import Path
from typing import Any

import numpy as np
from polarwater_experiments.render_budget.metrics import _rms
from polarwater_experiments.render_budget.noise import net_rms, reference_noise
from polarwater_experiments.render_budget.plan import (
    DETECTOR_METRICS,
    DETECTOR_TOLERANCE,
    REGIONS,
    WATER_DOLP_TOLERANCE,
    BudgetPlan,
    band_rows,
    variant_name,
)
from polarwater_simulator.dataset import write_json


def summarize(out: Path, plan: BudgetPlan) -> dict[str, Any]:
    """Combine the per-frame files, timings and detector scores into ``budget.json``."""
    frames = [json.loads(p.read_text()) for p in sorted((out / "frames").glob("*.json"))]
    if not frames:
        raise ValueError(f"{out}: no measured frames yet")
    fit = _render_fit(frames)
    stage = {
        k: float(np.median([t for f in frames for t in f["timing"][k]]))
        for k in ("guides", "denoise", "record", "ground_truth", "write")
    }
    rows = []
    for spp in plan.spps:
        for dn in (False, True):
            name = variant_name(spp, dn)
            row: dict[str, Any] = {"variant": name, "spp": spp, "denoise": dn}
            for key, label in (("h_sse", "h"), ("v_sse", "v"), ("contrast_sse", "contrast")):
                row[f"{label}_rms"] = {r: _rms(frames, key, name, r) for r in REGIONS}
            for label, ref_key in (("h", "ref_h_sum"), ("v", "ref_v_sum")):
                for r in REGIONS:
                    total = sum(f["pixels"][name][ref_key][r] for f in frames)
                    count = sum(f["pixels"][name][f"{label}_sse"][r][1] for f in frames)
                    rms = row[f"{label}_rms"][r]
                    row.setdefault(f"{label}_rel_rms", {})[r] = (
                        rms / (total / count) if rms and count else None
                    )
            raw = variant_name(spp, False)
            row["dolp_rms"] = {r: _rms(frames, "dolp_sse", raw, r) for r in REGIONS}
            row["aolp_rms_deg"] = {r: _rms(frames, "aolp_sse", raw, r) for r in REGIONS}
            water = [f["pixels"][name]["water_contrast_mean"] for f in frames]
            row["water_contrast_mean"] = _nanmean(water)
            s = [f["sgbm"][name] for f in frames]
            matched = sum(x["matched"] for x in s)
            row["sgbm_road"] = {
                "mae_px": sum(x["abs_sum"] for x in s) / matched if matched else None,
                "bad_fraction": sum(x["bad"] for x in s) / matched if matched else None,
                "matched_fraction": matched / max(sum(x["road_px"] for x in s), 1),
            }
            render = 2 * (fit["intercept_s"] + fit["per_spp_s"] * spp)
            extra = 2 * (stage["guides"] + stage["denoise"]) if dn else 0.0
            row["seconds_per_pair"] = (
                render + extra + 2 * stage["record"] + stage["ground_truth"] + stage["write"]
            )
            detector = out / "detector" / f"{name}.json"
            row["detector"] = json.loads(detector.read_text()) if detector.is_file() else None
            rows.append(row)
    measured = out / "reference_noise.json"
    direct = json.loads(measured.read_text()) if measured.is_file() else []
    noise = {r: reference_noise(rows, plan.reference_spp, r, direct) for r in REGIONS}
    for row in rows:
        row["contrast_rms_net"] = {r: net_rms(row["contrast_rms"][r], noise[r]) for r in REGIONS}
    reference_water = _nanmean([f["reference"]["water_contrast_mean"] for f in frames])
    result: dict[str, Any] = {
        "plan": asdict(plan),
        "frames_measured": [f["frame"] for f in frames],
        "band_rows": list(band_rows(plan)),
        "render_fit": fit,
        "stage_medians_s": stage,
        "reference": {
            "spp": plan.reference_spp,
            "water_contrast_mean": reference_water,
            "contrast_noise": noise,
        },
        "budgets": rows,
    }
    depth = out / "depth.json"
    result["max_depth"] = json.loads(depth.read_text()) if depth.is_file() else None
    result["detector_reference"] = detector_reference(rows)
    result["choice"] = choose_budget(rows, result["detector_reference"])
    write_json(out / "budget.json", result)
    return result


def _nanmean(values: list[float | None]) -> float | None:
    present = [v for v in values if v is not None]
    return float(np.mean(present)) if present else None


def _render_fit(frames: list[dict[str, Any]]) -> dict[str, float]:
    """Least-squares ``seconds = a + b spp`` over every render of the chain (one view each)."""
    spp = np.array([s for f in frames for s in f["timing"]["render_spp"]], dtype=float)
    seconds = np.array([t for f in frames for t in f["timing"]["render"]], dtype=float)
    if np.unique(spp).size < 2:  # one chain step size: no intercept to fit
        return {
            "intercept_s": 0.0,
            "per_spp_s": float(np.sum(seconds) / np.sum(spp)),
            "renders": int(spp.size),
        }
    b, a = np.polyfit(spp, seconds, 1)
    return {"intercept_s": float(a), "per_spp_s": float(b), "renders": int(spp.size)}


def detector_reference(rows: list[dict[str, Any]]) -> dict[str, Any] | None:
    """Pick the detector's reference: the largest budget, raw or denoised, closest to the band reference."""
    largest = max(r["spp"] for r in rows)
    scored = [r for r in rows if r["spp"] == largest and r["detector"]]
    if not scored:
        return None

    def error(r: dict[str, Any]) -> float:
        return sum(r[f"{k}_rel_rms"][reg] or 0.0 for k in ("h", "v") for reg in REGIONS)

    best = min(scored, key=error)
    return {
        "variant": best["variant"],
        "why": f"{best['variant']} is the largest budget (full frame), raw or denoised, closest "
        "to the band reference",
        **{m: best["detector"][m] for m in DETECTOR_METRICS},
        "se": best["detector"].get("se"),
        "seeds": best["detector"].get("seeds", 1),
    }


def _water_error(row: dict[str, Any]) -> float | None:
    """A budget's water (H-V)/(H+V) RMS error, net of the reference's own noise where measured."""
    error: float | None = row.get("contrast_rms_net", row["contrast_rms"])["water"]
    return error


def _water_passes(row: dict[str, Any]) -> bool:
    water = _water_error(row)
    return water is not None and water <= WATER_DOLP_TOLERANCE


def gap_errors(scores: dict[str, Any], reference: dict[str, Any]) -> dict[str, float | None]:
    """Standard error of each metric's gap to the reference, from both means' standard errors.

    (The budgets share the test frames, so this counts the training seeds' scatter only.)

    >>> gap_errors({"se": {"accuracy": 0.003, "recall": None, "precision": 0.004}},
    ...            {"se": {"accuracy": 0.004, "recall": 0.001, "precision": 0.003}})
    {'accuracy': 0.005, 'recall': None, 'precision': 0.005}
    """
    mine, theirs = scores.get("se") or {}, reference.get("se") or {}
    out: dict[str, float | None] = {}
    for m in DETECTOR_METRICS:
        a, b = mine.get(m), theirs.get(m)
        out[m] = None if a is None or b is None else round(float(np.hypot(a, b)), 12)
    return out


def choose_budget(rows: list[dict[str, Any]], reference: dict[str, Any] | None) -> dict[str, Any]:
    """Pick the cheapest budget within the detector and water-contrast tolerances."""
    rule = (
        "cheapest seconds per pair with |detector metric - reference| <= "
        f"{DETECTOR_TOLERANCE} (each the mean over the plan's training seeds) "
        f"for {', '.join(DETECTOR_METRICS)} and water (H-V)/(H+V) RMS error <= {WATER_DOLP_TOLERANCE} "
        "(net of the band reference's own noise)"
    )
    if reference is None:
        return {"rule": rule, "variant": None, "why": "detector not scored yet"}
    candidates = []
    for row in sorted(rows, key=lambda r: r["seconds_per_pair"]):
        if not row["detector"]:
            continue
        gaps = {m: abs((row["detector"][m] or 0.0) - (reference[m] or 0.0)) for m in DETECTOR_METRICS}
        water = _water_error(row)
        ok = max(gaps.values()) <= DETECTOR_TOLERANCE and _water_passes(row)
        candidates.append(
            {
                "variant": row["variant"],
                "detector_gap": gaps,
                "detector_gap_se": gap_errors(row["detector"], reference),
                "water_contrast_rms": water,
                "ok": ok,
            }
        )
        if ok:
            return {
                "rule": rule,
                "variant": row["variant"],
                "spp": row["spp"],
                "denoise": row["denoise"],
                "seconds_per_pair": row["seconds_per_pair"],
                "checked": candidates,
            }
    return {"rule": rule, "variant": None, "why": "no scored budget meets the rule", "checked": candidates}
