"""Figures: Fig. 4-style energy curves and the sky's polarization maps (Fig. 2)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
from polarwater_detector.fileio import write_figure

DISTANCE_TICKS_M = (3, 5, 10, 20, 35, 60, 100)
TITLES = {
    "unpolarized": "unpolarized source",
    "perp80": "80 % polarized perpendicular",
    "par80": "80 % polarized parallel",
    "specular": "specular only (black bottom)",
}


def save_figure(figure: Any, path: str | Path, dpi: int = 110) -> Path:
    """Lay out ``figure``, write it atomically to ``path`` and close it; returns the path."""
    figure.tight_layout()
    out = Path(path)
    write_figure(out, figure, dpi=dpi)
    plt.close(figure)
    return out


def validation_parameters(report: dict[str, Any]) -> str:
    """``n``, ``mu_p`` and ``mu_b`` of a validation report, each rounded to its standard error.

    Measured mu carry the unpolarized source's standard errors (``mu_bottom``'s is ``mu_total``'s,
    their difference having no error of its own beyond it); given ones are written as given.

    >>> parameters = {"n": 1.333, "parameters": "measured", "mu_particles": 0.13153, "mu_bottom": 0.23041}
    >>> errors = {"mu_particles_se": 0.00012, "mu_total_se": 0.00033}
    >>> validation_parameters({"parameters": parameters, "mu": {"unpolarized": errors}})
    'n=1.333, μ_p=0.13153 +- 0.00012, μ_b=0.2304 +- 0.0003'
    """
    from polarwater_experiments.tables import round_to_uncertainty

    parameters = report["parameters"]
    measured = parameters.get("parameters") == "measured"
    errors = report.get("mu", {}).get("unpolarized", {}) if measured else {}
    mu_p = round_to_uncertainty(parameters["mu_particles"], errors.get("mu_particles_se"))
    mu_b = round_to_uncertainty(parameters["mu_bottom"], errors.get("mu_total_se"))
    return f"n={parameters['n']:g}, \u03bc_p={mu_p}, \u03bc_b={mu_b}"


def plot_validation(report: dict[str, Any], path: Path) -> Path:
    """Model (lines), refined model (dashed) and render (points, 3 SE bars) per case."""
    angles = np.asarray(report["angles_deg"])
    fig, axes = plt.subplots(2, 2, figsize=(10, 7.5), sharex=True)
    for ax, (name, case) in zip(axes.flat, report["cases"].items(), strict=False):
        for pol, colour in (("perp", "tab:blue"), ("par", "tab:red")):
            label = "\u22a5" if pol == "perp" else "\u2225"
            ax.plot(angles, case["model"][pol], "-", color=colour, label=f"paper E{label}")
            ax.plot(angles, case["refined"][pol], "--", color=colour, alpha=0.7, label=f"refined E{label}")
            ax.errorbar(
                angles,
                case["render"][pol],
                yerr=3 * np.asarray(case["render"][f"{pol}_se"]),
                fmt="o",
                ms=3,
                color=colour,
                label=f"render E{label}",
            )
        ax.set_title(TITLES.get(name, name))
        ax.set_ylabel("reflected energy [source = 1]")
        ax.grid(alpha=0.3)
    for ax in axes[-1]:
        ax.set_xlabel("reflection angle \u03b8 [deg]")
    axes[0, 0].legend(fontsize=7, ncol=2)
    fig.suptitle(f"Energy model vs Mitsuba render ({validation_parameters(report)})")
    fig.tight_layout()
    write_figure(path, fig, dpi=110)
    plt.close(fig)
    return Path(path)


SOURCE_COLOURS = {"unpolarized": "tab:green", "perp80": "tab:blue", "par80": "tab:red"}


def plot_sweep(sweep: dict[str, Any], path: Path, target: float = 0.05) -> Path:
    """Relative error against angle for each puddle: printed model and refined model side by side.

    One pair of panels per puddle (printed left, refined right); one colour per
    source, solid E_perp, dashed E_par; the grey band is the +-``target`` goal.
    """
    angles = np.asarray(sweep["angles_deg"])
    puddles = sweep["puddles"]
    cols = 3
    rows = int(np.ceil(len(puddles) / cols))
    fig, axes = plt.subplots(rows, 2 * cols, figsize=(4.2 * cols, 2.3 * rows), sharex=True, squeeze=False)
    for k, entry in enumerate(puddles):
        r, c = divmod(k, cols)
        slab = entry["slab"]
        for j, model in enumerate(("model", "refined")):
            ax = axes[r, 2 * c + j]
            ax.axhspan(-100 * target, 100 * target, color="0.85", lw=0)
            for name, case in entry["cases"].items():
                for pol, style in (("perp", "-"), ("par", "--")):
                    err = 100 * np.asarray(case[model][f"rel_error_{pol}"])
                    ax.plot(
                        angles, err, style, color=SOURCE_COLOURS.get(name, "k"), lw=1, label=f"{name} E_{pol}"
                    )
            if model == "refined":
                ax.set_ylim(-12, 12)
            ax.set_title(
                f"#{k} {'printed' if model == 'model' else 'refined'}: \u03c4={slab['optical_depth']:g} "
                f"\u03c9={slab['albedo']:g} \u03c1={slab['bottom_reflectance']:g} g={slab['g']:g}",
                fontsize=7,
            )
            ax.tick_params(labelsize=6)
            ax.grid(alpha=0.3)
    for ax in axes[-1]:
        ax.set_xlabel("\u03b8 [deg]", fontsize=7)
    for ax in axes[:, 0]:
        ax.set_ylabel("error [%]", fontsize=7)
    for ax in axes.flat[len(puddles) * 2 :]:
        ax.set_visible(False)
    axes[0, 1].legend(fontsize=5, ncol=2)
    fig.suptitle("Model - render, relative to the render, per puddle (printed | refined)", fontsize=9)
    fig.tight_layout()
    write_figure(path, fig, dpi=110)
    plt.close(fig)
    return Path(path)


def plot_sky_polarization(
    dop: np.ndarray, aop: np.ndarray, path: Path, title: str = "", compass: dict[str, str] | None = None
) -> Path:
    """Degree (viridis) and angle (cyclic twilight) of polarization maps, as in Fig. 2.

    ``compass`` names the compass point at each image edge (``top``, ``bottom``, ``left``,
    ``right``); it is written just outside that edge of both maps.
    """
    fig, axes = plt.subplots(1, 2, figsize=(10, 3.9))
    pad = 16 if compass else 6  # room for the compass letters above the maps
    im0 = axes[0].imshow(dop, cmap="viridis", vmin=0, vmax=1)
    axes[0].set_title("degree of linear polarization", pad=pad)
    fig.colorbar(im0, ax=axes[0], fraction=0.046, pad=0.07)
    im1 = axes[1].imshow(np.degrees(aop), cmap="twilight", vmin=-90, vmax=90)
    axes[1].set_title("angle of polarization [deg]", pad=pad)
    fig.colorbar(im1, ax=axes[1], fraction=0.046, pad=0.07)
    places = {"top": (0.5, 1.01, "center", "bottom"), "bottom": (0.5, -0.01, "center", "top")}
    places |= {"left": (-0.01, 0.5, "right", "center"), "right": (1.01, 0.5, "left", "center")}
    for ax in axes:
        ax.set_xticks([])
        ax.set_yticks([])
        for edge, label in (compass or {}).items():
            x, y, ha, va = places[edge]
            ax.text(x, y, label, transform=ax.transAxes, ha=ha, va=va, fontsize=11, fontweight="bold")
    fig.suptitle(title)
    fig.tight_layout()
    write_figure(path, fig, dpi=110)
    plt.close(fig)
    return Path(path)


def plot_range(result: dict[str, Any], path: Path) -> Path:
    """Detection rate against distance: base condition with the paper's curves, then each stress axis."""

    def centres(bins: list[dict[str, Any]]) -> tuple[list[float], list[float]]:
        pts = [
            ((b["min_m"] * b["max_m"]) ** 0.5, b["detection_rate"])
            for b in bins
            if b["detection_rate"] is not None
        ]
        return [p[0] for p in pts], [p[1] for p in pts]

    varied = {r["condition"]["vary"] for r in result["results"]}
    axes_keys = [k for k in ("base", "diameter_m", "sun_zenith_deg", "efficiency") if k in varied]
    fig, axes = plt.subplots(1, len(axes_keys), figsize=(4 * len(axes_keys), 3.8), sharey=True, squeeze=False)
    axes = axes[0]
    base = [r for r in result["results"] if r["condition"]["vary"] == "base"]
    for ax, key in zip(axes, axes_keys, strict=False):
        items = base + (
            [] if key == "base" else [r for r in result["results"] if r["condition"]["vary"] == key]
        )
        if key == "base":
            for label, (x, y) in result["paper_curves"].items():
                ax.plot(x, y, "--", alpha=0.7, label=label)
        for item in items:
            x, y = centres(item["per_distance"])
            label = "ours" if key == "base" else f"{key} = {item['condition'][key]:g}"
            line = ax.plot(x, y, "o-", label=label)[0]
            tracked = (item.get("temporal") or {}).get("per_distance")
            if tracked:
                tx, ty = centres(tracked)
                ax.plot(tx, ty, "s:", color=line.get_color(), alpha=0.8, label=f"{label}, temporal")
        ax.set_xscale("log")
        ax.minorticks_off()
        ax.set_xticks(DISTANCE_TICKS_M, [f"{t:g}" for t in DISTANCE_TICKS_M])
        ax.set_xlabel("distance [m]")
        ax.set_title("detection range" if key == "base" else f"vary {key}")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7)
    axes[0].set_ylabel("detection rate (TP / GT)")
    axes[0].set_ylim(0, 1.05)
    fig.tight_layout()
    write_figure(path, fig, dpi=100)
    plt.close(fig)
    return Path(path)


def plot_examples(rows: list[dict[str, Any]], path: Path) -> Path:
    """Per example frame: left image, likelihood ratio, predicted mask, ground-truth mask, DoLP map.

    A row whose ``flagged`` text is set (the frame had no usable ground fit, so it was not
    classified) shows that reason in its likelihood and prediction panels instead of a blank map.
    """
    titles = ("left image", "likelihood ratio (log10)", "predicted water", "ground truth", "DoLP (left view)")
    fig, axes = plt.subplots(len(rows), 5, figsize=(17, 2.3 * len(rows)), squeeze=False)
    for r, row in enumerate(rows):
        if row.get("flagged"):
            _plot_unclassified(fig, axes[r], row, titles if r == 0 else None)
            continue
        panels = (
            row["left"][..., ::-1],
            np.log10(np.clip(row["ratio"], 1e-3, 1e3)),
            row["mask"],
            row["truth"],
            row["dolp"],
        )
        cmaps = (None, "coolwarm", "gray", "gray", "magma")
        limits = ((None, None), (-3, 3), (0, 1), (0, 1), (0, 1))
        for c, (panel, cmap, (lo, hi)) in enumerate(zip(panels, cmaps, limits, strict=False)):
            im = axes[r, c].imshow(panel, cmap=cmap, vmin=lo, vmax=hi)
            axes[r, c].set_xticks([])
            axes[r, c].set_yticks([])
            if r == 0:
                axes[r, c].set_title(titles[c], fontsize=9)
            if c in (1, 4):
                fig.colorbar(im, ax=axes[r, c], fraction=0.03)
    fig.tight_layout()
    write_figure(path, fig, dpi=90)
    plt.close(fig)
    return Path(path)


def _plot_unclassified(fig: Any, axes: Any, row: dict[str, Any], titles: tuple[str, ...] | None) -> None:
    """One example row whose frame was not classified: the reason where the classifier's output would be."""
    import textwrap

    reason = "\n".join(textwrap.wrap(f"not classified: ground fit failed ({row['flagged']})", 34))
    axes[0].imshow(row["left"][..., ::-1])
    axes[3].imshow(row["truth"], cmap="gray", vmin=0, vmax=1)
    im = axes[4].imshow(row["dolp"], cmap="magma", vmin=0, vmax=1)
    fig.colorbar(im, ax=axes[4], fraction=0.03)
    for ax in axes[1:3]:
        ax.imshow(np.full(row["truth"].shape, 0.93), cmap="gray", vmin=0, vmax=1)  # same size as the others
        ax.text(
            0.5, 0.5, reason, transform=ax.transAxes, ha="center", va="center", fontsize=8, color="#a00000"
        )
    for c, ax in enumerate(axes):
        ax.set_xticks([])
        ax.set_yticks([])
        if titles is not None:
            ax.set_title(titles[c], fontsize=9)
