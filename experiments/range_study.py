"""Detection range: detection rate against distance, and what it depends on.

The range scene holds puddles of one size at 3, 5, 10, 20, 35, 60 and 100 m.
A model trained on a short on-road drive rendered under the same conditions
scores each range frame; the detection rate per distance bin is true
positives over ground-truth water pixels (the paper's Fig. 9). Beyond the
paper, the stress test varies the puddle size, the sun's zenith angle and the
polarizer efficiency, one at a time, with a matched training drive for the
two that change what the camera sees everywhere.
"""

from __future__ import annotations

import time
from pathlib import Path
from typing import Any

from polarwater_detector.fileio import ensure_folder, write_json
from polarwater_experiments.runs import (
    BUDGET_SPP,
    WITH_AZIMUTH,
    Preset,
    describe,
    render,
    scene,
    train_and_score,
)
from tqdm import tqdm

PRESETS = {
    "quick": Preset("quick", 320, 180, 4, 0.0),
    "full": Preset("full", 640, 360, 16, 0.0),
    "paper": Preset("paper", 1280, 720, BUDGET_SPP, 0.0, stokes=False),  # the measured budget
}
TRAIN_FRAMES = {"quick": 4, "full": 12, "paper": 6}  # paper: 6 (and 4 range frames), to fit the session
DIAMETERS_M = {"quick": (3.0,), "full": (1.5, 3.0, 4.5), "paper": (1.5, 3.0, 4.5)}
# every axis at every size but quick; each sun or polarizer look needs its own matched training drive
SUN_ZENITHS_DEG = {"quick": (40.0,), "full": (20.0, 40.0, 70.0), "paper": (20.0, 40.0, 70.0)}
EFFICIENCIES = {"quick": (0.999,), "full": (0.999, 0.9, 0.5), "paper": (0.999, 0.9, 0.5)}
BASE = {"diameter_m": 3.0, "sun_zenith_deg": 40.0, "efficiency": 0.999}
RANGE_FRAMES = {"quick": 1, "full": 6, "paper": 4}  # the car approaches 2 m per frame: more distances per bin

# The paper's Fig. 9 and Yan (2014), as the text describes them (approximate).
PAPER_CURVES = {
    "paper on-road": ([3, 5, 10, 20, 35, 60], [0.9, 0.9, 0.9, 0.6, 0.35, 0.35]),
    "paper off-road": ([3, 5, 10, 20, 35, 60], [0.8, 0.75, 0.7, 0.4, 0.2, 0.2]),
    "Yan 2014": ([3, 5, 8, 10, 20, 35], [0.9, 0.9, 0.9, 0.2, 0.2, 0.2]),
}


def _conditions(preset: str) -> list[dict[str, Any]]:
    out = [dict(BASE, vary="base")]
    out += [
        dict(BASE, diameter_m=d, vary="diameter_m") for d in DIAMETERS_M[preset] if d != BASE["diameter_m"]
    ]
    out += [
        dict(BASE, sun_zenith_deg=z, vary="sun_zenith_deg")
        for z in SUN_ZENITHS_DEG[preset]
        if z != BASE["sun_zenith_deg"]
    ]
    out += [
        dict(BASE, efficiency=e, vary="efficiency") for e in EFFICIENCIES[preset] if e != BASE["efficiency"]
    ]
    return out


def _look(preset: Preset, condition: dict[str, Any]) -> dict[str, Any]:
    overrides = preset.overrides()
    overrides["camera"]["polarizer"] = {"efficiency": condition["efficiency"]}
    overrides["sky"] = {"sun": {"zenith_deg": condition["sun_zenith_deg"], "azimuth_deg": 30.0}}
    return overrides


def range_scene(preset: Preset, condition: dict[str, Any], frames: int = 1) -> Any:
    """Return the range scene under one condition: its puddles at the condition's size."""
    base = scene("range")
    spots = [dict(s.model_dump(), diameter_m=condition["diameter_m"]) for s in base.puddles.spots]
    overrides = _look(preset, condition)
    overrides["puddles"] = {"spots": spots}
    overrides["drive"] = {"frames": frames, "speed_mps": 2.0, "fps": 1.0}
    return scene("range", overrides)


def training_scene(preset: Preset, condition: dict[str, Any], frames: int) -> Any:
    """Return the matched training drive for one condition (four near puddles, no test split).

    The detector's features include the reflection angle theta and the azimuth psi, so its water
    mixture only knows the directions its training water was seen in. The range scene's puddles lie
    2.8 to 3 m to either side, at azimuths of 20 to 40 degrees up close; two puddles ahead (azimuths
    within 12 degrees) left every near puddle outside the mixture (near detection rates 0.05 and
    0.15 in the quick study), so two of the training puddles lie to the sides as well.
    """
    overrides = _look(preset, condition)
    overrides["drive"] = {"frames": frames, "test_fraction": 0.0}
    overrides["puddles"] = {
        "spots": [
            {"distance_m": 6.0, "lateral_m": 0.5, "diameter_m": 2.0},
            {"distance_m": 14.0, "lateral_m": -1.0, "diameter_m": 2.5},
            {"distance_m": 4.0, "lateral_m": -2.6, "diameter_m": 2.0},
            {"distance_m": 8.0, "lateral_m": 2.8, "diameter_m": 2.5},
        ]
    }
    return scene("on_road", overrides)


def run_range(
    out: str | Path, variant: str, quick: bool = False, progress: bool = True, size: str | None = None
) -> dict[str, Any]:
    """Render, train and score every condition; write ``range.json``.

    ``size`` is a key of :data:`PRESETS` (``paper``: 1280x720 at the measured budget); without it
    ``quick`` picks ``quick`` or ``full``. The result records the wall time of each condition [s].
    """
    out = Path(out)
    name = size or ("quick" if quick else "full")
    if name not in PRESETS:
        from polarwater_detector.errors import ConfigError

        raise ConfigError(f"unknown range-study size {name!r}; choose one of {', '.join(PRESETS)}")
    preset = PRESETS[name]
    results = []
    for condition in tqdm(_conditions(name), desc="range", unit="condition", disable=not progress):
        start = time.perf_counter()
        look = f"sun{condition['sun_zenith_deg']:g}_eff{condition['efficiency']:g}"
        train_dir = render(
            training_scene(preset, condition, TRAIN_FRAMES[name]), out / "train" / look, variant, progress
        )
        test_dir = render(
            range_scene(preset, condition, RANGE_FRAMES[name]),
            out / "range" / f"{look}_d{condition['diameter_m']:g}",
            variant,
            progress,
        )
        report = train_and_score(
            train_dir, "on_road", WITH_AZIMUTH, temporal=True, test_data=test_dir, test_seq="range"
        )
        tracked = report.get("temporal", {})
        results.append(
            {
                "condition": condition,
                "frames": RANGE_FRAMES[name],
                "per_distance": report["per_distance"],
                "recall": report["recall"],
                "precision": report["precision"],
                # the temporal filter over the approach's earlier frames (the first has none)
                "temporal": {k: tracked.get(k) for k in ("per_distance", "recall", "precision")},
                "seconds": time.perf_counter() - start,
            }
        )
    result = {
        "preset": describe(preset),
        "variant": variant,
        "quick": quick,
        "results": results,
        "paper_curves": PAPER_CURVES,
    }
    ensure_folder(out)
    write_json(out / "range.json", result, sort_keys=False, allow_nan=True)
    return result


def key_points(result: dict[str, Any]) -> str:
    """One line per condition: detection rate per distance bin."""
    lines = []
    for item in result["results"]:
        c = item["condition"]
        bins = ", ".join(
            f"{b['min_m']:g}-{b['max_m']:g} m: "
            + ("n/a" if b["detection_rate"] is None else f"{b['detection_rate']:.2f} ({b['gt_pixels']} px)")
            for b in item["per_distance"]
        )
        lines.append(
            f"{c['vary']:<15} d={c['diameter_m']:g} m, sun zenith {c['sun_zenith_deg']:g}, "
            f"efficiency {c['efficiency']:g}: {bins}"
        )
    return "\n".join(lines)
