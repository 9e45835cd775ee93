"""What the detector's inputs look like on each surface class, in today's worlds, cloudy and rich ones.

For each scenario of :data:`SCENARIOS` (the shipped scenes' scenarios, their cloudy and their rich
versions, side by side), the first test frame of each of the first ``worlds`` worlds is rendered as
a stereo pair (the Stokes truth of both views, no denoiser) and each view's pixels are labelled by the shape
their centre ray hits first (:mod:`polarwater_simulator.surface_classes`). Per class and world:

* ``share``: the class's share of the left view's pixels;
* ``dolp``: the degree of linear polarization of the class's mean Stokes vector (left view,
  mean over the colour bands), as the realism study's surface statistics give it;
* ``dolp_median``: the median of the per-pixel DoLP;
* ``value``: the mean radiance through the left (horizontal) film, ``(S0 + S1) / 2``, over the
  class, relative to the same frame's dry road;
* ``right_over_left``: the class's mean radiance through the right (vertical) film over its
  pixels in the right view, divided by its left-film mean in the left view: the polarization
  contrast the detector's right-view features carry (1: none; water reflecting the sky, below 1).

A class counts in a world where it covers at least :data:`MIN_PIXELS` left pixels. Each figure is
the mean over the worlds that hold the class, with its standard error over those worlds.

Run: ``polarwater experiment surface_classes --size reduced --out DIR``.
"""

from __future__ import annotations

import logging
import math
from pathlib import Path
from typing import Any

import numpy as np

LOG = logging.getLogger(__name__)

SCENARIOS = ("on_road", "on_road_cloudy", "on_road_rich", "off_road", "off_road_cloudy", "off_road_rich")
"""Today's worlds, the same worlds under cloudy skies, and the rich worlds, each scene kind side by side."""
PANELS_PER_ROW = 3
"""The figure's panels per row: one scene kind's three versions."""
SIZES = {
    "test": (1, 160, 90, 4),
    "reduced": (4, 640, 360, 16),
    "paper": (4, 1280, 720, 16),
}
"""Worlds per scenario, width [px], height [px] and spp at each size."""
MIN_PIXELS = 20
"""The left pixels a class needs in a world to count there."""
STATISTICS = ("share", "dolp", "dolp_median", "value", "right_over_left")
"""The per-class statistics, in table order."""
REFERENCE = "dry road"
"""The class the ``value`` column is relative to."""


def _dolp(stokes: np.ndarray) -> np.ndarray:
    """DoLP of (..., 4) Stokes vectors (0 where S0 is 0)."""
    return np.hypot(stokes[..., 1], stokes[..., 2]) / np.maximum(stokes[..., 0], 1e-12)


def class_statistics(
    left: np.ndarray,
    right: np.ndarray,
    left_labels: np.ndarray,
    right_labels: np.ndarray,
    min_pixels: int = MIN_PIXELS,
) -> dict[str, dict[str, float]]:
    """Per-class statistics of one stereo pair (see the module docstring).

    ``left`` and ``right`` are each view's Stokes truth (H, W, 4), already averaged over the
    colour bands; the labels are class indices (:data:`polarwater_simulator.surface_classes.CLASSES`);
    a class counts with at least ``min_pixels`` left pixels and one right pixel.

    >>> s = np.zeros((2, 2, 4)); s[..., 0] = 1.0; s[0, :, 1] = 0.5  # row 0 half polarized
    >>> labels = np.array([[1, 1], [4, 4]], np.uint8)  # water above dry road
    >>> stats = class_statistics(s, s, labels, labels, min_pixels=1)
    >>> round(stats["water"]["dolp"], 3), round(stats["water"]["right_over_left"], 3)
    (0.5, 0.333)
    """
    from polarwater_simulator.render import perp_par
    from polarwater_simulator.surface_classes import CLASSES

    h_film, v_film = perp_par(left)[0], perp_par(right)[1]
    means: dict[str, dict[str, float]] = {}
    for index, name in enumerate(CLASSES):
        here, there = left_labels == index, right_labels == index
        count = int(here.sum())
        if index == 0 or count < min_pixels or not there.any():
            continue
        value = float(h_film[here].mean())
        means[name] = {
            "pixels": count,
            "share": count / left_labels.size,
            "dolp": float(_dolp(left[here].mean(axis=0))),
            "dolp_median": float(np.median(_dolp(left[here]))),
            "value": value,
            "right_over_left": float(v_film[there].mean() / max(value, 1e-12)),
        }
    road = means.get(REFERENCE, {}).get("value")
    for entry in means.values():
        entry["value"] = entry["value"] / road if road else math.nan
    return means


def frame_statistics(mi: Any, config: Any) -> dict[str, dict[str, float]]:
    """Render the first test frame of ``config``'s world and return :func:`class_statistics`."""
    from polarwater_simulator import builder
    from polarwater_simulator.pipeline import illumination, view_seeds
    from polarwater_simulator.render import SensorPose, render_stereo
    from polarwater_simulator.surface_classes import class_labels, label_scene
    from polarwater_simulator.world import build_world

    world = build_world(config)
    frame = config.sequence.test_frames()[0]
    cameras = world.cameras(frame)
    light = illumination(world)
    scene = builder.load_scene(mi, world, cameras[0], light)
    stokes = render_stereo(SensorPose(scene), cameras, config.render.spp, view_seeds(config.seed, frame))
    labelled = label_scene(mi, world, cameras[0], light)
    left, right = (np.moveaxis(s, 2, -1).mean(axis=-2) for s in (stokes.left, stokes.right))
    left_labels, right_labels = (class_labels(labelled, camera) for camera in cameras)
    return class_statistics(left, right, left_labels, right_labels)


def summarize(per_world: list[dict[str, dict[str, float]]]) -> dict[str, dict[str, Any]]:
    """Per class: the worlds that hold it, and each statistic's mean and standard error over them."""
    from polarwater_simulator.surface_classes import CLASSES

    out: dict[str, dict[str, Any]] = {}
    for name in CLASSES:
        rows = [world[name] for world in per_world if name in world]
        if not rows:
            continue
        entry: dict[str, Any] = {"worlds": len(rows)}
        for key in STATISTICS:
            values = np.array([row[key] for row in rows], float)
            values = values[np.isfinite(values)]
            se = float(values.std(ddof=1) / math.sqrt(values.size)) if values.size > 1 else None
            entry[key] = {"mean": float(values.mean()) if values.size else None, "se": se}
        out[name] = entry
    return out


def scenario_statistics(
    mi: Any, scenario: str, worlds: int, size: tuple[int, int], spp: int
) -> dict[str, Any]:
    """:func:`summarize` over the first ``worlds`` worlds of ``scenario``, with the per-world figures."""
    from polarwater_simulator import scenario as scenarios

    loaded = scenarios.load_scenario(scenario)
    drawn = scenarios.draw_worlds(loaded, worlds, overrides=scenarios.scaled_overrides(size, spp))
    per_world, names = [], []
    for index, world in enumerate(drawn):
        LOG.info("surface classes: %s, world %d of %d", scenario, index + 1, worlds)
        per_world.append(frame_statistics(mi, world.config))
        names.append(world.config.name)
    return {"worlds": names, "classes": summarize(per_world), "per_world": per_world}


def run(out: Path, setting: str) -> str:
    """The study at ``SIZES[setting]``: ``surface_classes.json``, ``.md`` and the figure, under ``out``."""
    from polarwater_detector.fileio import ensure_folder, write_json, write_text
    from polarwater_simulator.backend import choose_variant, load_mitsuba

    worlds, width, height, spp = SIZES[setting]
    mi = load_mitsuba(choose_variant())
    folder = ensure_folder(out)
    result = {
        "size": {"worlds": worlds, "width": width, "height": height, "spp": spp},
        "min_pixels": MIN_PIXELS,
        "scenarios": {s: scenario_statistics(mi, s, worlds, (width, height), spp) for s in SCENARIOS},
    }
    write_json(folder / "surface_classes.json", result, allow_nan=True)
    write_text(folder / "surface_classes.md", markdown(result))
    plot_surface_classes(result, folder / "surface_classes.png")
    return "\n".join(findings(result))


# -- presentation --------------------------------------------------------------------------------------------


def _measured(entry: dict[str, Any], key: str, scale: float = 1.0) -> Any:
    """``entry[key]`` (a mean and its SE) as a table cell, both times ``scale``."""
    from polarwater_experiments.tables import Measured

    mean, se = entry[key]["mean"], entry[key]["se"]
    return Measured(None if mean is None else scale * mean, None if se is None else scale * se)


def ordered(result: dict[str, Any]) -> list[str]:
    """The result's scenarios, those of :data:`SCENARIOS` first in that order (a JSON file sorts them)."""
    names = result["scenarios"]
    return sorted(names, key=lambda n: (SCENARIOS.index(n) if n in SCENARIOS else len(SCENARIOS), n))


def class_table(result: dict[str, Any], scenario: str) -> Any:
    """One scenario's classes: worlds, share of the view, DoLP, median pixel DoLP, value, right/left."""
    from polarwater_experiments.tables import Column, Table

    size = result["size"]
    entry = result["scenarios"][scenario]
    rows = []
    for name, stats in entry["classes"].items():
        cells = (_measured(stats, key) for key in STATISTICS[1:])
        rows.append((name, stats["worlds"], _measured(stats, "share", 100.0), *cells))
    return Table(
        f"Surface classes of {scenario} (first test frame of {len(entry['worlds'])} worlds at "
        f"{size['width']}x{size['height']}, {size['spp']} spp, Stokes truth): mean +- SE over the worlds "
        f"that hold the class (at least {result['min_pixels']} left pixels). DoLP of the class's mean Stokes "
        "vector and the median pixel DoLP (left view); value: left-film radiance relative to the dry road; "
        "right/left: right-film over left-film radiance (1: no polarization contrast).",
        (
            Column("class"),
            Column("worlds", fmt="{:d}"),
            Column("share", unit="%", fmt="{:.2f}"),
            Column("DoLP", fmt="{:.3f}"),
            Column("median pixel DoLP", fmt="{:.3f}"),
            Column("value / dry road", fmt="{:.2f}"),
            Column("right / left", fmt="{:.3f}"),
        ),
        rows,
    )


def tables(result: dict[str, Any]) -> tuple[Any, ...]:
    """A :func:`class_table` per scenario of the result."""
    return tuple(class_table(result, scenario) for scenario in ordered(result))


def _text(mean: float, se: float | None) -> str:
    from polarwater_experiments.tables import round_to_uncertainty

    return round_to_uncertainty(mean, se) if se else f"{mean:.3f}"


def findings(result: dict[str, Any]) -> list[str]:
    """Per scenario: the classes whose right/left contrast water's cannot be told from, and the reversed ones.

    A class whose right/left ratio is within two standard errors of water's, or below it, looks
    like water to the polarization features: those are the polarization confusers of that
    scenario. A class more than two standard errors above 1 is polarized the other way
    (vertically, as vertical glass reflects), which a feature that keeps the sign of the contrast
    tells from water.
    """
    lines = []
    for scenario in ordered(result):
        classes = result["scenarios"][scenario]["classes"]
        water = classes.get("water", {}).get("right_over_left", {})
        if water.get("mean") is None:
            lines.append(f"{scenario}: no water in view, no comparison")
            continue
        w_mean, w_se = water["mean"], water["se"] or 0.0
        close, reversed_ = [], []
        for name, stats in classes.items():
            ratio = stats["right_over_left"]
            if name == "water" or ratio["mean"] is None:
                continue
            se = ratio["se"] or 0.0
            if ratio["mean"] <= w_mean + 2 * math.hypot(w_se, se):
                close.append((ratio["mean"], name, ratio["se"]))
            elif ratio["se"] is not None and ratio["mean"] - 2 * se > 1.0:
                reversed_.append((ratio["mean"], name, ratio["se"]))
        line = f"{scenario}: water's right/left is {_text(w_mean, w_se)}"
        named = ", ".join(f"{name} {_text(mean, se)}" for mean, name, se in sorted(close))
        line += f"; not told from it or lower (within two SE): {named}" if close else "; none within two SE"
        if reversed_:
            named = ", ".join(f"{name} {_text(mean, se)}" for mean, name, se in sorted(reversed_))
            line += f"; polarized the other way (above 1 by two SE): {named}"
        lines.append(line)
    return lines


def markdown(result: dict[str, Any]) -> str:
    """The result as Markdown: the findings, then a table per scenario."""
    from polarwater_experiments.tables import study_markdown

    heading = "Surface classes: today's worlds, under cloud, and the rich ones"
    return study_markdown(heading, findings(result), tables(result))


FIGURE_CAPTION = (
    "Right-film over left-film radiance (the polarization contrast the detector's right-view features "
    "carry) against the DoLP of each surface class, one panel per scenario; bars are standard errors "
    "over worlds. Look at the classes that sit near water (low right/left, high DoLP): glass and wet "
    "surfaces there are the polarization detector's confusers; classes near (1, 0) carry no contrast."
)


def plot_surface_classes(result: dict[str, Any], path: str | Path) -> Path:
    """The figure of :data:`FIGURE_CAPTION`."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from polarwater_detector.fileio import write_figure

    scenarios = ordered(result)
    columns = min(len(scenarios), PANELS_PER_ROW)
    rows = math.ceil(len(scenarios) / columns)
    fig, axes = plt.subplots(
        rows, columns, figsize=(4.2 * columns, 4.2 * rows), sharex=True, sharey=True, squeeze=False
    )
    for ax in axes.flat[len(scenarios) :]:
        ax.set_visible(False)
    for ax, scenario in zip(axes.flat, scenarios, strict=False):
        for name, stats in result["scenarios"][scenario]["classes"].items():
            x, y = stats["dolp"], stats["right_over_left"]
            if x["mean"] is None or y["mean"] is None:
                continue
            colour = "tab:blue" if name == "water" else "tab:red" if "glass" in name else "0.35"
            errors = {"xerr": x["se"] or 0, "yerr": y["se"] or 0}
            ax.errorbar(x["mean"], y["mean"], **errors, fmt="o", color=colour, ms=4)
            ax.annotate(name, (x["mean"], y["mean"]), fontsize=7, xytext=(3, 3), textcoords="offset points")
        ax.axhline(1.0, color="0.7", lw=0.8)
        ax.set(title=scenario, xlabel="DoLP of the class's mean Stokes vector")
    for ax in axes[:, 0]:
        ax.set_ylabel("right film / left film")
    write_figure(path, fig, dpi=110, bbox_inches="tight")
    plt.close(fig)
    return Path(path)


def sections(out: Path) -> list[Any]:
    """The report's section, from ``surface_classes/surface_classes.json``."""
    from polarwater_experiments.report import StudyPage

    page = StudyPage(
        "surface_classes",
        "Surface classes: what each surface looks like to the detector",
        "surface-class statistics",
        findings,
        tables,
        plot_surface_classes,
        FIGURE_CAPTION,
    )
    return page.sections(out)
