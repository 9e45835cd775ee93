"""Each report section's verdict: one sentence generated from the study's numbers.

Every number a verdict prints with an error is rounded to it
(:func:`~polarwater_experiments.tables.round_to_uncertainty`).
"""

from __future__ import annotations

import math
from typing import Any

from polarwater_experiments.tables import quantity, round_to_uncertainty


def _largest_error(report: dict[str, Any], model: str) -> tuple[float, float]:
    """Largest |model - render| / render over cases, polarizations and angles, with its render SE [-]."""
    worst = (0.0, 0.0)
    for case in report["cases"].values():
        for pol in ("perp", "par"):
            for m, r, se in zip(
                case[model][pol], case["render"][pol], case["render"][f"{pol}_se"], strict=True
            ):
                if r > 0 and abs(m - r) / r > worst[0]:
                    worst = (abs(m - r) / r, se / r)
    return worst


def validation_summary(report: dict[str, Any]) -> str:
    """The verdict on the energy model in one sentence, from the cases' numbers."""
    refined, printed = _largest_error(report, "refined"), _largest_error(report, "model")
    passed = sum(c["passed"] for c in report["checks"])
    return (
        f"The refined model stays within {round_to_uncertainty(100 * refined[0], 100 * refined[1])} % of "
        f"the render at every angle and source, the printed model within "
        f"{round_to_uncertainty(100 * printed[0], 100 * printed[1])} %; {passed} of "
        f"{len(report['checks'])} checks pass."
    )


def sweep_summary(sweep: dict[str, Any]) -> str:
    """The verdict over the sweep of puddles in one sentence."""

    def worst(model: str) -> str:
        rows = sweep["summary"][model]["per_puddle"]
        w = max(rows, key=lambda r: abs(r["rel_error"]))
        return round_to_uncertainty(100 * abs(w["rel_error"]), 100 * w["render_rel_se"])

    passed = sum(c["passed"] for c in sweep["checks"])
    return (
        f"Over {len(sweep['puddles'])} puddles the refined model's largest error is {worst('refined')} %, "
        f"the printed model's {worst('model')} %; {passed} of {len(sweep['checks'])} checks pass."
    )


def table1_summary(result: dict[str, Any]) -> str:
    """With ψ, our recall and precision next to the paper's, per sequence."""
    parts = []
    for seq, row in result["rows"].items():
        ours, paper = row["with_azimuth"], result["paper"][seq]
        parts.append(
            f"{seq} recall {ours['recall']:.2f} (paper {paper['recall'][1]:.2f}), "
            f"precision {ours['precision']:.2f} (paper {paper['precision'][1]:.2f})"
        )
    return "With the azimuth feature ψ, single frames: " + "; ".join(parts) + "."


def range_summary(result: dict[str, Any]) -> str:
    """How far the base condition detects at least half the water."""
    base = next((r for r in result["results"] if r["condition"]["vary"] == "base"), result["results"][0])
    bins = [b for b in base["per_distance"] if b["detection_rate"] is not None]
    held = [b for b in bins if b["detection_rate"] >= 0.5]
    if not held:
        return "The base condition detects less than half the water in every distance bin."
    far = held[-1]
    after = [b for b in bins if b["min_m"] >= far["max_m"]]
    tail = f", {after[0]['detection_rate']:.2f} beyond" if after else ""
    return (
        f"The base condition detects at least half the water out to the {far['min_m']:g}-{far['max_m']:g} m "
        f"bin ({far['detection_rate']:.2f}{tail})."
    )


def denoise_summary(result: dict[str, Any]) -> str:
    """The cheapest level against the most accurate, in one sentence."""
    levels = {k: v for k, v in result["levels"].items() if v["denoise_cpu_s_per_view"] is not None}
    best = min(levels, key=lambda k: levels[k]["water_error"])
    cheap = min(levels, key=lambda k: levels[k]["denoise_cpu_s_per_view"])
    b, c = levels[best], levels[cheap]
    return (
        f"{best} has the lowest water error ({b['water_error']:.4f} at {b['denoise_cpu_s_per_view']:.1f} "
        f"CPU-s a view); {cheap} is the cheapest ({c['water_error']:.4f} at "
        f"{c['denoise_cpu_s_per_view']:.1f} CPU-s)."
    )


def detector_bench_summary(result: dict[str, Any]) -> str:
    """The fastest setting and how far its accuracy moves from the exact pipeline's."""
    from polarwater_experiments.bench_detector import largest_gap

    settings = result["settings"]
    exact = settings.get("exact")
    fastest = min(settings, key=lambda k: settings[k]["frame_s"])
    text = f"The fastest setting, {fastest}, runs at {1 / settings[fastest]['frame_s']:.0f} fps"
    if exact is not None:
        text += f" (exact: {1 / exact['frame_s']:.0f} fps)"
        gap = largest_gap(settings[fastest], exact)
        if gap is not None:
            text += f"; its largest metric change from the exact pipeline is {gap:.3f}"
    return text + "."


def tracking_summary(rows: dict[str, Any]) -> str:
    """The range of the temporal filter's precision gains and recall losses over the rows."""

    def value(row: dict[str, Any], key: str) -> tuple[float, str]:
        se = (row.get("se") or {}).get(key)
        return row[key], round_to_uncertainty(row[key], se)

    scored = [r for r in rows.values() if r.get("precision_gain") is not None]
    if not scored:
        return "No row has a precision gain: the filter was not scored."
    gains = sorted(value(r, "precision_gain") for r in scored)
    losses = sorted(value(r, "recall_loss") for r in scored)
    return (
        f"Over {len(scored)} rows the temporal filter gains precision by {gains[0][1]} to {gains[-1][1]} "
        f"and loses recall by at most {losses[-1][1]}."
    )


def geometry_summary(result: dict[str, Any]) -> str:
    """The default fit against its targets, in one sentence."""
    summary, targets = result["summary"], result.get("targets", {})
    name = next((k for k in summary if k.startswith("default")), next(iter(summary)))
    row = summary[name]
    missed = [quantity(k)[0] for k, limit in targets.items() if row.get(k) is not None and row[k] > limit]
    verdict = (
        f"meets every target ({len(targets)})"
        if not missed
        else f"misses {len(missed)} of {len(targets)} targets ({', '.join(missed)})"
    )
    return (
        f"The default fit ({name}) {verdict}: horizon {row['horizon_median_px']:.1f} px median and "
        f"{row['horizon_p95_px']:.1f} px at the 95th percentile, ψ {row['psi_mae_deg']:.2f} deg "
        "mean absolute."
    )


def image_statistics_summary(result: dict[str, Any]) -> str:
    """Where the datasets' spectral slopes lie against natural images'."""
    mean, sd = (float(v) for v in result["reference"]["alpha"])
    alphas = [d["alpha"]["mean"] for d in result["datasets"].values()]
    above = sum(a > mean + sd for a in alphas)
    return (
        f"{above} of {len(alphas)} datasets have a steeper spectrum than natural images' range "
        f"(alpha {min(alphas):.2f} to {max(alphas):.2f} against {mean:.2f}, s.d. {sd:.2f})."
    )


def realism_summary(result: dict[str, Any]) -> str:
    """How many Table I cells each change moves beyond two standard errors, and the largest move."""
    from polarwater_experiments.realism import CHANGES

    moves = []
    for label, (a, b) in CHANGES.items():
        if a not in result["table1"] or b not in result["table1"]:
            continue
        for fs in ("without_azimuth", "with_azimuth"):
            x, y = result["table1"][a][fs], result["table1"][b][fs]
            for metric in ("accuracy", "recall", "precision"):
                se_x, se_y = ((row.get("se") or {}).get(metric) for row in (x, y))
                se = None if se_x is None or se_y is None else math.hypot(se_x, se_y)
                moves.append((label, f"{fs.replace('_', ' ')} {metric}", y[metric] - x[metric], se))
    if not moves:
        return ""
    beyond = sum(se is not None and abs(d) > 2 * se for _, _, d, se in moves)
    label, cell, diff, se = max(moves, key=lambda m: abs(m[2]))
    return (
        f"{beyond} of {len(moves)} Table I cells move by more than two standard errors; the largest move is "
        f"{cell} {round_to_uncertainty(diff, se, sign=True)} ({label})."
    )


def headline(lines: list[str], prefix: str) -> tuple[str, list[str]]:
    """The first line that starts with ``prefix`` (else the first line), and the others."""
    chosen = next((line for line in lines if line.startswith(prefix)), lines[0] if lines else "")
    return chosen, [line for line in lines if line is not chosen]
