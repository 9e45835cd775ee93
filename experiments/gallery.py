"""A gallery of rich and cloudy worlds: left (H film), right (V film), DoLP and the water mask, captioned.

``python -m polarwater_experiments.gallery --scenario on_road_rich --worlds 3 --size 400x225
--spp 16 --out docs/results/gallery_rich.png`` renders the first listed frame of each world
(its left and right views as the polarizer films see them, ``(S0 +- S1) / 2``, the left view's
degree of linear polarization of the green band, and the exact water mask over the left view
in blue), one world a row, and writes the PNG and a ``.md`` with each row's caption (what was
drawn: sun, sky, cars, trees, buildings, wear marks, water share). What to look at: glass (car and
house windows) is bright in the DoLP column, like the water; leaves and paint are not. The cloudy
scenario's rows are its first overcast, partly cloudy and clear worlds: under overcast the DoLP of
the water falls and no sun glints.
"""

from __future__ import annotations

import argparse
import logging
from collections import Counter
from pathlib import Path
from typing import Any

import numpy as np

LOG = logging.getLogger(__name__)

SCENARIOS = ("on_road_rich", "off_road_rich", "on_road_cloudy")
"""The scenarios the study's gallery shows, one figure each."""
BY_SKY = ("on_road_cloudy",)
"""Scenarios whose rows are the first world of each CIE sky group (overcast, partly cloudy, clear)."""
SEARCHED = 60
"""Worlds drawn to find the first of each sky group."""
SIZES = {
    "test": (1, 160, 90, 4),
    "reduced": (3, 400, 225, 16),
    "paper": (3, 1280, 720, 16),
}
"""Worlds, width [px], height [px] and spp of the gallery at each size of the study registry."""
SHOWN = {"paper": 0.5}
"""The scale each size's figure is written at (1 where absent): the 1280x720 rows are written at half
size (640x360 a tile, a PNG of about 3 MB instead of 20 MB); the renders are the full size."""
COLUMNS = (
    "Columns: left view (horizontal film), right view (vertical film), DoLP of the left view "
    "(green band, black 0 to white 1), the exact water mask in blue over the left view. "
    "Look at the DoLP column: window glass of cars and houses is bright there, as water is "
    "(a polarization detector's false positive); leaves, paint and the verges are not."
)


def _tonemap(linear: np.ndarray, white: float) -> np.ndarray:
    """8-bit sRGB-ish (gamma 2.2) of a linear RGB image scaled so that ``white`` maps to 1."""
    return (np.clip(linear / max(white, 1e-12), 0.0, 1.0) ** (1 / 2.2) * 255).astype(np.uint8)


def sky_text(config: Any) -> str:
    """The sky of a world in a caption: its model, and a general sky's CIE type and group."""
    sky = config.sky
    if sky.model != "cie_general":
        return f"sky {sky.model}"
    from polarwater_simulator.sky import cie_group

    return f"sky CIE type {sky.cie_type} ({cie_group(sky.cie_type)})"


def by_sky_group(worlds: list[Any], count: int) -> list[Any]:
    """The first world of each CIE group (overcast, partly cloudy, clear), at most ``count``."""
    from polarwater_simulator.sky import CIE_GROUPS

    picked = []
    for low, high, _ in CIE_GROUPS:
        first = next((w for w in worlds if low <= w.config.sky.cie_type <= high), None)
        if first is not None:
            picked.append(first)
    return picked[:count]


def caption(index: int, world, water_share: float) -> str:
    """One row's caption: world name, sun and sky, how many of each family, water share of the view.

    A world without the rich families (a plain scenario's) names its simple trees, box cars and poles.
    """
    families = Counter(p.asset.split(":")[0] for p in world.placements)
    sun = world.sun.zenith_deg
    objects = world.config.objects
    if world.placements or world.marks:
        what = (
            f"cars {families['car']}, trees {families['wood']}, buildings {families['building']}, "
            f"signs {families['sign']}, wear marks {len(world.marks)}"
        )
    else:
        what = f"plain objects: {objects.trees} sphere trees, {objects.cars} box cars, {objects.poles} poles"
    return (
        f"row {index + 1}: {world.config.name}, sun zenith {sun:.0f} deg, {sky_text(world.config)}; "
        f"{what}; water {100 * water_share:.1f} % of the view"
    )


def render_row(mi, config) -> tuple[np.ndarray, float, object]:
    """Row (left | right | DoLP | mask over left) of the first listed frame, its water share and world."""
    from polarwater_simulator import builder
    from polarwater_simulator.groundtruth import ground_truth, shape_ids
    from polarwater_simulator.pipeline import illumination, view_seeds
    from polarwater_simulator.render import SensorPose, perp_par, render_stereo
    from polarwater_simulator.world import build_world

    world = build_world(config)
    frame = config.sequence.history_frames
    cameras = world.cameras(frame)
    scene = builder.load_scene(mi, world, cameras[0], illumination(world))
    pose = SensorPose(scene)
    stokes = render_stereo(pose, cameras, config.render.spp, view_seeds(config.seed, frame))
    pose.move(cameras[0])
    ids = shape_ids(scene)
    truth = ground_truth(
        scene,
        cameras[0],
        config.camera.baseline_m,
        {ids[f"water_{p.instance}"]: p.instance for p in world.puddles},
    )
    left = perp_par(np.moveaxis(stokes.left, 2, -1))[0]
    right = perp_par(np.moveaxis(stokes.right, 2, -1))[1]
    white = float(np.percentile(left, 99.5))
    s = stokes.left[..., 1]
    dolp = np.clip(np.hypot(s[..., 1], s[..., 2]) / np.maximum(s[..., 0], 1e-12), 0.0, 1.0)
    mask = _tonemap(left, white).copy()
    water = truth.mask > 0
    mask[water] = (0.4 * mask[water] + 0.6 * np.array([40, 90, 255])).astype(np.uint8)
    tiles = [
        _tonemap(left, white),
        _tonemap(right, white),
        np.repeat((dolp * 255).astype(np.uint8)[..., None], 3, 2),
        mask,
    ]
    return np.concatenate(tiles, axis=1), float(water.mean()), world


def gallery(
    scenario: str, worlds: int, size: tuple[int, int], spp: int, out: Path, shown: float = 1.0
) -> list[str]:
    """Render ``worlds`` rows of ``scenario`` at ``size`` (width, height); write ``out`` and its ``.md``.

    The figure is written at ``shown`` times the rendered size (OpenCV's area interpolation).
    """
    import cv2
    from polarwater_detector.fileio import write_image, write_text
    from polarwater_simulator import scenario as scenarios
    from polarwater_simulator.backend import choose_variant, load_mitsuba

    mi = load_mitsuba(choose_variant())
    loaded = scenarios.load_scenario(scenario)
    width, height = size
    rows, captions = [], []
    overrides = scenarios.scaled_overrides((width, height), spp)
    if scenario in BY_SKY:
        drawn = by_sky_group(scenarios.draw_worlds(loaded, SEARCHED, overrides=overrides), worlds)
    else:
        drawn = scenarios.draw_worlds(loaded, worlds, overrides=overrides)
    for index, config in enumerate(w.config for w in drawn):
        LOG.info("gallery: world %d of %d", index + 1, len(drawn))
        row, share, world = render_row(mi, config)
        rows.append(row)
        captions.append(caption(index, world, share))
    image = np.concatenate(rows, axis=0)
    if shown != 1.0:
        target = (round(image.shape[1] * shown), round(image.shape[0] * shown))
        image = cv2.resize(image, target, interpolation=cv2.INTER_AREA)
    smallest = (cv2.IMWRITE_PNG_COMPRESSION, 9)  # the smallest lossless PNG: it ships in docs/results
    write_image(out, np.ascontiguousarray(image[..., ::-1]), smallest)  # OpenCV writes BGR
    where = "" if shown == 1.0 else f" (shown at {shown:g}x)"
    lines = [
        f"# Gallery: {scenario}, {len(drawn)} worlds at {width}x{height}{where}, {spp} spp",
        "",
        COLUMNS,
        "",
        *[f"- {c}" for c in captions],
        "",
    ]
    write_text(out.with_suffix(".md"), "\n".join(lines))
    return captions


def run(out: Path, setting: str) -> str:
    """The study: a gallery of each of :data:`SCENARIOS` at ``SIZES[setting]``, and ``gallery.json``.

    ``gallery.json`` records, per scenario, the figure's file, its size and each row's caption
    (the report's caption is built from it).
    """
    from polarwater_detector.fileio import ensure_folder, write_json

    worlds, width, height, spp = SIZES[setting]
    folder = ensure_folder(out)
    record: dict[str, dict[str, Any]] = {}
    lines: list[str] = []
    for scenario in SCENARIOS:
        png = folder / f"gallery_{scenario}.png"
        shown = SHOWN.get(setting, 1.0)
        rows = gallery(scenario, worlds, (width, height), spp, png, shown)
        record[scenario] = {
            "figure": png.name,
            "width": width,
            "height": height,
            "spp": spp,
            "shown": shown,
            "rows": rows,
        }
        lines += [f"{scenario}: {row}" for row in rows]
    write_json(folder / "gallery.json", record)
    return "\n".join(lines)


def figure_caption(scenario: str, entry: dict[str, Any]) -> str:
    """The report's caption of one scenario's gallery, from its ``gallery.json`` entry.

    >>> figure_caption("on_road_rich", {"width": 400, "height": 225, "spp": 16, "rows": ["row 1: a"]})[:45]
    'on_road_rich at 400x225, 16 spp, one world a '
    """
    rows = "; ".join(entry["rows"])
    where = f"{scenario} at {entry['width']}x{entry['height']}, {entry['spp']} spp"
    if entry.get("shown", 1.0) != 1.0:
        where += f" (shown at {entry['shown']:g}x)"
    return f"{where}, one world a row. {COLUMNS} {rows}."


def main(argv: list[str] | None = None) -> int:
    """Command line: see the module docstring."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenario", default="on_road_rich")
    parser.add_argument("--worlds", type=int, default=3)
    parser.add_argument("--size", default="400x225")
    parser.add_argument("--spp", type=int, default=16)
    parser.add_argument("--out", type=Path, required=True)
    args = parser.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(message)s")
    width, height = (int(v) for v in args.size.lower().split("x"))
    for line in gallery(args.scenario, args.worlds, (width, height), args.spp, args.out):
        print(line)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
