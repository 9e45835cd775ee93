"""Figures: Fig. 4-style energy curves and the sky's polarization maps (Fig. 2)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

TITLES = {
    "unpolarized": "unpolarized source",
    "perp80": "80 % polarized perpendicular",
    "par80": "80 % polarized parallel",
    "specular": "specular only (black bottom)",
}


def plot_validation(report: dict[str, Any], path: Path) -> Path:
    """Model (lines), refined model (dashed) and render (points, 3 SE bars) per case."""
    angles = np.asarray(report["angles_deg"])
    fig, axes = plt.subplots(2, 2, figsize=(10, 7.5), sharex=True)
    for ax, (name, case) in zip(axes.flat, report["cases"].items()):
        for pol, colour in (("perp", "tab:blue"), ("par", "tab:red")):
            label = "\u22a5" if pol == "perp" else "\u2225"
            ax.plot(angles, case["model"][pol], "-", color=colour, label=f"paper E{label}")
            ax.plot(angles, case["refined"][pol], "--", color=colour, alpha=0.7, label=f"refined E{label}")
            ax.errorbar(angles, case["render"][pol], yerr=3 * np.asarray(case["render"][f"{pol}_se"]),
                        fmt="o", ms=3, color=colour, label=f"render E{label}")
        ax.set_title(TITLES.get(name, name))
        ax.set_ylabel("reflected energy [source = 1]")
        ax.grid(alpha=0.3)
    for ax in axes[-1]:
        ax.set_xlabel("reflection angle \u03b8 [deg]")
    axes[0, 0].legend(fontsize=7, ncol=2)
    fig.suptitle(f"Energy model vs Mitsuba render (n={report['parameters']['n']}, "
                 f"\u03bc_p={report['parameters']['mu_particles']}, \u03bc_b={report['parameters']['mu_bottom']})")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return Path(path)


def plot_sky_polarization(dop: np.ndarray, aop: np.ndarray, path: Path, title: str = "") -> Path:
    """Degree (viridis) and angle (cyclic twilight) of polarization maps, as in Fig. 2."""
    fig, axes = plt.subplots(1, 2, figsize=(10, 3.6))
    im0 = axes[0].imshow(dop, cmap="viridis", vmin=0, vmax=1)
    axes[0].set_title("degree of linear polarization")
    fig.colorbar(im0, ax=axes[0], fraction=0.046)
    im1 = axes[1].imshow(np.degrees(aop), cmap="twilight", vmin=-90, vmax=90)
    axes[1].set_title("angle of polarization [deg]")
    fig.colorbar(im1, ax=axes[1], fraction=0.046)
    for ax in axes:
        ax.set_xticks([])
        ax.set_yticks([])
    fig.suptitle(title)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return Path(path)
