"""The budget's tables, summary, text and figure."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
from polarwater_detector import fileio
from polarwater_experiments.render_budget.choice import _water_passes, gap_errors
from polarwater_experiments.render_budget.plan import (
    DETECTOR_METRICS,
    DETECTOR_TOLERANCE,
    WATER_DOLP_TOLERANCE,
    variant_name,
)
from polarwater_experiments.tables import Column, Measured, Table, round_to_uncertainty
from polarwater_simulator.scene_config import RenderConfig

BUDGET_CAPTION = (
    "Against samples per pixel, raw (solid) and OIDN-denoised (dashed), on log axes; the grey band "
    "marks the chosen budget. First: per-pixel error against the 1024-spp reference band (H image "
    "relative RMS on water and road; the films' contrast (H-V)/(H+V) on water, net of the "
    "reference's own noise, with its 0.02 tolerance dotted). Second: SGBM's disparity error on road "
    "pixels. Third: the detector's largest metric gap to the 256-spp reference, means over the training "
    "seeds with their standard error (dotted: 0.01). "
    "Fourth: seconds per stereo pair here (dotted: the 10 s target). Look for the cheapest budget "
    "under both dotted lines."
)


def budget_tables(result: dict[str, Any]) -> tuple[Table, Table]:
    """The budget rows as two captioned tables: image errors; stereo, detector and time."""
    f3, f2, f1 = "{:.3f}", "{:.2f}", "{:.1f}"
    key = (Column("spp", fmt="{:d}"), Column("OIDN"))
    image_columns = (
        *key,
        Column("water", unit="rel. RMS", fmt=f3, group="H image"),
        Column("road", unit="rel. RMS", fmt=f3, group="H image"),
        Column("water", unit="rel. RMS", fmt=f3, group="V image"),
        Column("road", unit="rel. RMS", fmt=f3, group="V image"),
        Column("water RMS", fmt=f3, group="(H-V)/(H+V)"),
        Column("water net RMS", fmt=f3, group="(H-V)/(H+V)"),
        Column("road RMS", fmt=f3, group="(H-V)/(H+V)"),
        Column("water mean", fmt=f3, group="(H-V)/(H+V)"),
        Column("DoLP water RMS", fmt=f3, group="raw Stokes"),
        Column("AoLP water RMS", unit="deg", fmt=f1, group="raw Stokes"),
    )
    use_columns = (
        *key,
        Column("pair", unit="s", fmt=f1),
        Column("road MAE", unit="px", fmt=f2, group="SGBM"),
        Column("road > 1 px", unit="fraction", fmt=f3, group="SGBM"),
        *(Column(metric, fmt=f3, group="detector") for metric in DETECTOR_METRICS),
    )
    image_rows, use_rows = [], []
    for r in result["budgets"]:
        d = r["detector"] or {}
        se = d.get("se") or {}
        head = (r["spp"], "yes" if r["denoise"] else "no")
        image_rows.append(
            (
                *head,
                r["h_rel_rms"]["water"],
                r["h_rel_rms"]["road"],
                r["v_rel_rms"]["water"],
                r["v_rel_rms"]["road"],
                r["contrast_rms"]["water"],
                r.get("contrast_rms_net", r["contrast_rms"])["water"],
                r["contrast_rms"]["road"],
                r["water_contrast_mean"],
                r["dolp_rms"]["water"],
                r["aolp_rms_deg"]["water"],
            )
        )
        use_rows.append(
            (
                *head,
                r["seconds_per_pair"],
                r["sgbm_road"]["mae_px"],
                r["sgbm_road"]["bad_fraction"],
                *(Measured(d.get(metric), se.get(metric)) for metric in DETECTOR_METRICS),
            )
        )
    plan = result["plan"]
    where = (
        f"at {plan['width']}x{plan['height']} on {len(result['frames_measured'])} of {plan['frames']} frames"
    )
    image = Table(
        f"Per-pixel error of the left view's polarizer images {where}, against a "
        f"{result['reference']['spp']}-spp reference on rows {result['band_rows'][0]}-"
        f"{result['band_rows'][1]} (relative RMS: RMS over the reference's mean).",
        image_columns,
        image_rows,
    )
    use = Table(
        f"Seconds per stereo pair, SGBM disparity error on road pixels against the ground truth, "
        f"and the detector trained and tested on each budget's own frames, {where}: the means over "
        f"{plan.get('detector_seeds', 1)} training seeds (pixel samples and mixture starts), each +- "
        "its standard error (rounded to it).",
        use_columns,
        use_rows,
    )
    return image, use


def budget_summary(result: dict[str, Any]) -> str:
    """The reference, the detector reference, the rule, the choice and the max_depth study, as lines."""
    ref = result["reference"]
    det = result["detector_reference"]
    choice = result["choice"]
    lines = [
        f"Reference water (H-V)/(H+V) mean: {_cell(ref['water_contrast_mean'])}.",
        *(
            f"Reference's own (H-V)/(H+V) noise on {region} [RMS]: "
            f"measured {_cell(n.get('measured_rms'), 4)} "
            f"(two independent renders on frames {n.get('measured_frames')}); cross-checks from the raw "
            f"budgets' 1/spp law: fitted floor {_cell(n.get('fitted_rms'), 4)}, a/spp_ref "
            f"{_cell(n.get('law_rms'), 4)}; subtracted: {_cell(n.get('floor_rms'), 4)}."
            for region, n in (ref.get("contrast_noise") or {}).items()
        ),
        "Detector reference: "
        + ("not scored yet" if det is None else f"{det['variant']} ({det['why']})")
        + ".",
        f"Rule: {choice['rule']}.",
        "Choice: " + (choice["variant"] or f"none ({choice.get('why')})") + ".",
        *_default_and_scatter(result),
    ]
    depth = result.get("max_depth")
    if depth:
        lines.append(
            f"max_depth (reference band of frame 0's left view, {depth['spp']} spp; against "
            f"{depth['reference_depth']}): "
            + "; ".join(
                f"{r['max_depth']}: energy lost road {100 * r['energy_lost']['road']:.2f} %, "
                f"water {100 * r['energy_lost']['water']:.2f} %, time saved {100 * r['time_saved']:.0f} %"
                + (f" (CPU {100 * r['cpu_saved']:.0f} %)" if "cpu_saved" in r else "")
                for r in depth["rows"][:-1]
            )
        )
    return "\n".join(lines)


def _default_and_scatter(result: dict[str, Any]) -> list[str]:
    """The shipped default against the choice, each budget's gap with its error, and the seeds' scatter."""
    default = RenderConfig()
    shipped = variant_name(default.spp, default.denoise)
    choice = result["choice"]
    lines = [
        f"Shipped default (RenderConfig): {shipped}, "
        + ("the choice." if shipped == choice["variant"] else f"not the choice ({choice['variant']}).")
    ]
    for checked in choice.get("checked", []):
        if checked["variant"] in (shipped, choice["variant"]):
            gap, se = checked["detector_gap"], checked.get("detector_gap_se") or {}
            worst = max(gap, key=lambda m: gap[m])
            lines.append(
                f"{checked['variant']}: largest detector gap {worst} "
                + (
                    f"{round_to_uncertainty(gap[worst], se[worst])} (standard error)"
                    if se.get(worst) is not None
                    else f"{gap[worst]:.4f}"
                )
                + f", water (H-V)/(H+V) error {_cell(checked['water_contrast_rms'], 4)}: "
                + ("passes." if checked["ok"] else "fails.")
            )
    scored = [
        (row["variant"], row["detector"]["precision"])
        for row in result["budgets"]
        if (row.get("detector") or {}).get("precision") is not None and _water_passes(row)
    ]
    if len(scored) >= 2:
        low, high = min(scored, key=lambda v: v[1]), max(scored, key=lambda v: v[1])
        lines.append(
            f"Detector precision over the {len(scored)} budgets whose water error passes: "
            f"{low[1]:.3f} ({low[0]}) to {high[1]:.3f} ({high[0]}), a spread of {high[1] - low[1]:.3f} "
            f"against the rule's {DETECTOR_TOLERANCE} tolerance."
        )
    reference = result.get("detector_reference") or {}
    se, seeds = (reference.get("se") or {}).get("precision"), reference.get("seeds") or 1
    if se is not None and seeds > 1:
        lines.append(
            f"One training seed's precision on {reference['variant']} scatters by {se * np.sqrt(seeds):.3f} "
            f"(SD over {seeds} seeds): the reason the metrics are seed means."
        )
    return lines


def _cell(value: float | None, digits: int = 3) -> str:
    return "-" if value is None else f"{value:.{digits}f}"


def format_budget(result: dict[str, Any]) -> str:
    """Format the budget table as Markdown, followed by the summary lines."""
    tables = "\n\n".join(t.to_markdown() for t in budget_tables(result))
    return tables + "\n\n" + budget_summary(result)


def plot_budget(result: dict[str, Any], path: Path) -> Path:
    """Figure: pixel error, stereo error, detector gap and time per pair against spp; the choice marked."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 4, figsize=(15, 4.4))
    reference = result.get("detector_reference") or {}
    chosen = (result.get("choice") or {}).get("spp")
    labels = {
        ("h_rel_rms", "water"): ("H image rel. RMS, water", "C0"),
        ("h_rel_rms", "road"): ("H image rel. RMS, road", "C1"),
        ("contrast_rms_net", "water"): ("(H-V)/(H+V) RMS, water (net of ref. noise)", "C2"),
    }
    for dn, style in ((False, "-o"), (True, "--s")):
        rows = [r for r in result["budgets"] if r["denoise"] == dn]
        spp = [r["spp"] for r in rows]
        tag = "OIDN" if dn else "raw"
        for (key, region), (label, colour) in labels.items():
            values = [r.get(key, r["contrast_rms"])[region] for r in rows]
            axes[0].plot(spp, values, style, color=colour, ms=4, label=f"{label}, {tag}")
        axes[1].plot(spp, [r["sgbm_road"]["mae_px"] for r in rows], style, color="C3", ms=4, label=tag)
        gaps = [
            max(abs(r["detector"][m] - reference[m]) for m in DETECTOR_METRICS)
            if r["detector"] and reference and all(r["detector"].get(m) is not None for m in DETECTOR_METRICS)
            else np.nan
            for r in rows
        ]
        bars = [
            max((gap_errors(r["detector"], reference).get(m) or 0.0) for m in DETECTOR_METRICS)
            if r["detector"] and reference
            else np.nan
            for r in rows
        ]
        axes[2].errorbar(spp, gaps, yerr=bars, fmt=style, color="C5", ms=4, capsize=2, label=tag)
        axes[3].plot(spp, [r["seconds_per_pair"] for r in rows], style, color="C4", ms=4, label=tag)
    axes[0].axhline(WATER_DOLP_TOLERANCE, color="C2", lw=0.8, ls=":")
    axes[2].axhline(DETECTOR_TOLERANCE, color="C5", lw=0.8, ls=":")
    axes[3].axhline(10.0, color="k", lw=0.8, ls=":")
    titles = (
        "pixel error vs reference",
        "SGBM error on road [px]",
        f"detector: max |metric - {reference.get('variant', 'reference')}|",
        "seconds per stereo pair",
    )
    for ax, title in zip(axes, titles, strict=True):
        ax.set_xscale("log", base=2)
        ax.set_xlabel("samples per pixel")
        ax.set_title(title, fontsize=10)
        if chosen:
            ax.axvline(chosen, color="0.6", lw=6, alpha=0.3)
        ax.legend(fontsize=7)
    for ax in (axes[0], axes[2], axes[3]):
        ax.set_yscale("log")
    axes[0].legend(fontsize=6.5, loc="upper center", bbox_to_anchor=(0.5, -0.16), ncol=1)
    fig.tight_layout()
    fileio.write_figure(path, fig, dpi=110)
    plt.close(fig)
    return path
