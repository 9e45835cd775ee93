"""The dataset card: what a scenario dataset holds, as the distributions a reader checks first.

From a rendered folder it gathers, over the listed frames of every world a scenario drew
(``dataset.json``'s ``scenarios``):

- the puddles in view (``meta/<seq>/img_*.json``, ``visible_pixels > 0``): distance [m],
  diameter [m] and depth [m];
- each world's sun zenith [deg], sky radiance model (a CIE general sky by its group) and polarization pattern;
- the water fraction of each frame (``masks/``);
- the degree of linear polarization of water and of the road. With the Stokes layers it is
  the ground truth, ``sqrt(S1^2 + S2^2) / S0`` of the luminance; without them it is
  ``|H - V| / (H + V)`` of the decoded films' luminance, the right view warped onto the left by
  the true disparity: a lower bound of the DoLP, which the ``dolp_source`` field names.

:func:`plot_dataset_card` draws them as histograms.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import cv2
import numpy as np
from polarwater_detector import layout
from polarwater_detector.dataset import load_gt_float, load_gt_stokes, load_split
from polarwater_detector.errors import DataError
from polarwater_detector.fileio import read_json

PIXELS_PER_FRAME = 2000
"""Water and road pixels sampled per frame for the DoLP histograms."""
LUMINANCE = np.array([0.2126, 0.7152, 0.0722])  # Rec. 709 weights of linear RGB


def _decode(image: np.ndarray) -> np.ndarray:
    """sRGB-encoded 8-bit RGB to linear luminance (IEC 61966-2-1's inverse)."""
    v = image.astype(np.float64) / 255.0
    linear = np.where(v <= 0.04045, v / 12.92, ((v + 0.055) / 1.055) ** 2.4)
    return linear @ LUMINANCE


def _dolp_from_films(frame_path: Path, disparity_path: Path) -> np.ndarray:
    """``|H - V| / (H + V)`` per left pixel, the right view warped by the true disparity."""
    image = cv2.imread(str(frame_path), cv2.IMREAD_COLOR)
    if image is None:
        raise DataError(f"unreadable frame {frame_path}")
    disparity = cv2.imread(str(disparity_path), cv2.IMREAD_UNCHANGED)
    if disparity is None:
        raise DataError(f"unreadable disparity {disparity_path}")
    width = image.shape[1] // 2
    left, right = _decode(image[:, :width, ::-1]), _decode(image[:, width:, ::-1])
    d = disparity.astype(np.float32) / 256.0
    xs = np.arange(width, dtype=np.float32)[None, :] - d
    ys = np.repeat(np.arange(d.shape[0], dtype=np.float32)[:, None], width, axis=1)
    warped = cv2.remap(right.astype(np.float32), xs.astype(np.float32), ys, cv2.INTER_LINEAR)
    total = left + warped
    with np.errstate(invalid="ignore", divide="ignore"):
        dolp = np.abs(left - warped) / total
    dolp[(disparity == 0) | ~(total > 1e-4)] = np.nan
    return dolp


def _dolp_from_stokes(path: Path) -> np.ndarray:
    stokes = load_gt_stokes(path)  # (H, W, 3 Stokes, 3 RGB)
    s = stokes @ LUMINANCE
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.hypot(s[..., 1], s[..., 2]) / s[..., 0]


def _sample(values: np.ndarray, rng: np.random.Generator) -> list[float]:
    values = values[np.isfinite(values)]
    if values.size > PIXELS_PER_FRAME:
        values = rng.choice(values, PIXELS_PER_FRAME, replace=False)
    return values.astype(float).tolist()


def dataset_card(data: str | Path, worlds: list[str] | None = None) -> dict[str, Any]:
    """Gather the card's distributions from a scenario dataset folder (``worlds`` only, when given).

    A set rendered in part names its complete worlds in ``worlds``.

    Raises
    ------
    DataError
        The folder's ``dataset.json`` records no scenario.
    """
    data = Path(data)
    record = read_json(data / layout.DATASET_FILE, "dataset record")
    scenarios = record.get("scenarios") or {}
    if not scenarios:
        raise DataError(f"{data / layout.DATASET_FILE}: no scenario recorded (render with --scenario)")
    rng = np.random.default_rng(0)
    card: dict[str, Any] = {
        "scenarios": {name: {k: v for k, v in s.items() if k != "worlds"} for name, s in scenarios.items()},
        "worlds": 0,
        "frames": 0,
        "puddle_distance_m": [],
        "puddle_diameter_m": [],
        "puddle_depth_m": [],
        "sun_zenith_deg": [],
        "sky_model": {},
        "sky_polarization": {},
        "water_fraction": [],
        "water_dolp": [],
        "road_dolp": [],
        "dolp_source": None,
    }
    for scenario in scenarios.values():
        for world in scenario["worlds"]:
            if world not in record["sequences"] or (worlds is not None and world not in worlds):
                continue
            _add_world(card, data, world, rng)
    return card


def sky_label(sky: dict[str, Any]) -> str:
    """A frame record's sky for the card: its model, a CIE general sky by its group.

    >>> sky_label({"model": "rayleigh"}), sky_label({"model": "cie_general", "cie_type": 4})
    ('rayleigh', 'CIE overcast')
    """
    from polarwater_simulator.sky import cie_group

    if sky.get("model") == "cie_general":
        return f"CIE {cie_group(int(sky['cie_type']))}"
    return str(sky.get("model"))


def _add_world(card: dict[str, Any], data: Path, world: str, rng: np.random.Generator) -> None:
    records = load_split(data, world, ("train", "test"))
    first = True
    for rec in records:
        meta = read_json(data / layout.meta_path(world, rec.index or 0), "frame metadata")
        if first:
            card["worlds"] += 1
            card["sun_zenith_deg"].append(float(meta["sun"]["zenith_deg"]))
            for key, value in (
                ("sky_model", sky_label(meta["sky"])),
                ("sky_polarization", meta["sky"].get("polarization")),
            ):
                card[key][str(value)] = card[key].get(str(value), 0) + 1
            first = False
        card["frames"] += 1
        for puddle in meta["puddles"]:
            if puddle.get("visible_pixels", 0) > 0:
                card["puddle_distance_m"].append(float(puddle["distance_m"]))
                card["puddle_diameter_m"].append(float(puddle["diameter_m"]))
                card["puddle_depth_m"].append(float(puddle["depth_m"]))
        image = cv2.imread(str(rec.mask), cv2.IMREAD_GRAYSCALE)
        if image is None:
            raise DataError(f"unreadable mask {rec.mask}")
        mask = np.asarray(image > 0)
        card["water_fraction"].append(float(mask.mean()))
        stokes, disparity, angles = (
            rec.gt_stokes_path("left"),
            rec.gt_path("disparity"),
            rec.gt_path("angles"),
        )
        if stokes is not None:
            dolp, source = _dolp_from_stokes(stokes), "stokes ground truth"
        elif disparity is not None:
            dolp, source = _dolp_from_films(rec.image, disparity), "|H - V| / (H + V) of the films"
        else:
            continue
        card["dolp_source"] = card["dolp_source"] or source
        ground = np.isfinite(load_gt_float(angles)[0]) if angles is not None else np.ones_like(mask)
        card["water_dolp"] += _sample(dolp[mask], rng)
        card["road_dolp"] += _sample(dolp[ground & ~mask], rng)


def summary(card: dict[str, Any]) -> dict[str, Any]:
    """Medians and counts of the card, for ``dataset_card.json`` and the report's text."""

    def median(key: str) -> float | None:
        values = card[key]
        return float(np.median(values)) if values else None

    keys = (
        "puddle_distance_m",
        "puddle_diameter_m",
        "puddle_depth_m",
        "sun_zenith_deg",
        "water_fraction",
        "water_dolp",
        "road_dolp",
    )
    return {
        "worlds": card["worlds"],
        "frames": card["frames"],
        "puddles_in_view": len(card["puddle_distance_m"]),
        "medians": {k: median(k) for k in keys},
        "sky_model": card["sky_model"],
        "sky_polarization": card["sky_polarization"],
        "dolp_source": card["dolp_source"],
    }


def plot_dataset_card(card: dict[str, Any], path: str | Path) -> Path:
    """Histograms of the card: puddles, sun, sky, water fraction and DoLP; written atomically."""
    import matplotlib.pyplot as plt
    from polarwater_experiments.figures import save_figure

    panels = [
        ("puddle_distance_m", "puddle distance in view [m]"),
        ("puddle_diameter_m", "puddle diameter [m]"),
        ("puddle_depth_m", "puddle depth [m]"),
        ("sun_zenith_deg", "sun zenith per world [deg]"),
        ("water_fraction", "water fraction per frame"),
        ("dolp", f"DoLP ({card['dolp_source'] or 'n/a'})"),
    ]
    figure, axes = plt.subplots(2, 4, figsize=(15, 6.5))
    flat = axes.ravel()
    for ax, (key, title) in zip(flat, panels, strict=False):
        if key == "dolp":
            for name, colour in (("water_dolp", "tab:blue"), ("road_dolp", "tab:grey")):
                if card[name]:
                    ax.hist(
                        card[name],
                        bins=40,
                        range=(0, 1),
                        alpha=0.6,
                        color=colour,
                        density=True,
                        label=name.split("_")[0],
                    )
            ax.legend()
        elif card[key]:
            ax.hist(card[key], bins=min(30, max(5, int(math.sqrt(len(card[key]))))), color="tab:blue")
        ax.set_title(title, fontsize=10)
    for ax, key, title in (
        (flat[6], "sky_model", "sky radiance model"),
        (flat[7], "sky_polarization", "sky polarization"),
    ):
        counts = card[key]
        ax.bar(list(counts), list(counts.values()), color="tab:orange")
        ax.set_title(f"{title} (worlds)", fontsize=10)
    names = ", ".join(card["scenarios"])
    figure.suptitle(f"dataset card: {names}; {card['worlds']} worlds, {card['frames']} listed frames")
    return save_figure(figure, path)
