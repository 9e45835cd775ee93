"""Shared steps of the experiments: render a dataset, train and score the detector on it.

Experiment sizes are named presets so that a run records exactly what it
rendered: ``quick`` for the test suite and the demo, ``full`` (320x180, the
first generation's numbers) and ``paper``, the paper's operating point:
1280x720 at the measured render budget (``render.spp``'s default, chosen by
:mod:`polarwater_experiments.render_budget`), denoised. Every preset renders the
compact layout (PNG, no history frames before the first listed frame; see
:mod:`polarwater_detector.layout`), which the detector reads as it reads the
real one.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

from polarwater_detector.features import DOFP_FEATURES
from polarwater_detector.intrinsics import zed_focal_px
from polarwater_scenes import path as scene_path
from polarwater_simulator.generate import generate
from polarwater_simulator.scene_config import RenderConfig, SceneConfig, load_scene

WITH_AZIMUTH = ("sat_l", "sat_r", "val_l", "theta", "psi")
WITHOUT_AZIMUTH = ("sat_l", "sat_r", "val_l", "theta")
LEFT_ONLY = ("sat_l", "val_l", "theta")
DOFP = DOFP_FEATURES
"""The DoFP rig's feature set (S0's saturation and value, DoLP, AoLP against water's, theta, psi)."""
S0_ONLY = ("sat_l", "val_l", "theta", "psi")
"""A DoFP rig's S0 image and the geometry alone: the baseline the polarization features are judged by."""


@dataclass(frozen=True)
class Preset:
    """Rendering size of an experiment."""

    name: str
    width: int
    height: int
    spp: int
    frame_scale: float  # fraction of the paper's split sizes
    stokes: bool = True  # write the Stokes layers (66 MB a frame at 1280x720); only recapture needs them

    def overrides(self) -> dict[str, Any]:
        """Scene overrides for this size: camera resolution and focal length, samples per pixel."""
        return {
            "camera": {
                "width": self.width,
                "height": self.height,
                "focal_px": zed_focal_px(self.width),
            },
            "render": {"spp": self.spp, "layout": "compact", "stokes_layers": self.stokes},
        }


BUDGET_SPP: int = RenderConfig.model_fields["spp"].default  # the measured budget
PRESETS = {
    "quick": Preset("quick", 320, 180, 4, 0.06),
    "full": Preset("full", 320, 180, 16, 1.0),
    "paper": Preset("paper", 1280, 720, BUDGET_SPP, 1.0, stokes=False),
}
SIZES = tuple(PRESETS)


def size_name(size: str | None, quick: bool) -> str:
    """The preset a run uses: ``size`` when given, else ``quick`` or ``full``; refuses an unknown one."""
    name = size or ("quick" if quick else "full")
    if name not in PRESETS:
        from polarwater_detector.errors import ConfigError

        raise ConfigError(f"unknown experiment size {name!r}; choose one of {', '.join(PRESETS)}")
    return name


def scene(name: str, overrides: dict[str, Any] | None = None) -> SceneConfig:
    """Load a shipped scene with overrides."""
    return load_scene(scene_path(name), overrides or {})


def render(config: SceneConfig, out: Path, variant: str, progress: bool = True) -> Path:
    """Render (or finish rendering) ``config`` into ``out``; returns ``out``."""
    generate(config, out, variant, progress=progress)
    return out


def geometry_cache(data: Path) -> Any:
    """Make a geometry cache for a dataset with the default pipeline settings (the CLI's).

    Every feature set trained and scored on the dataset shares it.
    """
    from polarwater_detector.config import PipelineConfig
    from polarwater_detector.frames import GeometryCache

    return GeometryCache.for_dataset(data, PipelineConfig())


def temporal_settings(data: Path, seq: str) -> Any:
    """Temporal settings with a rendered dataset's expected motion (the car's speedometer and clock).

    The speed is the scene's ``drive.speed_mps``; the interval between consecutive history frames is
    ``earlier_step / fps`` from ``dataset.json`` when the lists name earlier frames, else ``1 / fps``.
    """
    import json

    from polarwater_detector.layout import DATASET_FILE, scene_path
    from polarwater_detector.temporal import TemporalConfig

    scene_file = next((p for p in (data / scene_path(seq), data / "scene.json") if p.is_file()), None)
    if scene_file is None:
        return TemporalConfig()
    drive = json.loads(scene_file.read_text())["drive"]
    fps, step = float(drive["fps"]), 1
    record_file = data / DATASET_FILE
    if record_file.is_file():
        sequence = json.loads(record_file.read_text()).get("sequences", {}).get(seq, {})
        fps = float(sequence.get("fps", fps))
        # lists that name earlier frames name them earlier_step apart; else the history is consecutive
        step = int(sequence.get("earlier_step", 1)) if sequence.get("earlier_frames", 0) else 1
    return TemporalConfig(speed_mps=float(drive["speed_mps"]), frame_interval_s=step / fps)


def train_and_score(
    data: Path,
    seq: str,
    features: tuple[str, ...],
    temporal: bool = False,
    seed: int = 0,
    cache: Any = None,
    test_data: Path | None = None,
    test_seq: str | None = None,
    test_cache: Any = None,
    check: bool = True,
) -> dict[str, Any]:
    """Train on ``<seq>_train`` and score on ``<seq>_test`` (or another dataset's test split).

    ``cache`` holds the geometry of ``data``'s frames (shared between feature sets); another test
    dataset gets its own (``test_cache``, made when not given). With ``check`` the report carries the
    test frames' :func:`ground_truth_check`, which depends on the geometry only (not on the model).
    """
    from polarwater_detector.evaluate import evaluate
    from polarwater_detector.training import train

    cache = geometry_cache(data) if cache is None else cache
    if test_data is None:
        test_cache = cache
    elif test_cache is None:
        test_cache = geometry_cache(test_data)
    test_data, test_seq = test_data or data, test_seq or seq
    model = train(data, seq, "train", features=features, seed=seed, cache=cache)
    report = evaluate(
        model,
        test_data,
        test_seq,
        "test",
        temporal=temporal,
        cache=test_cache,
        temporal_config=temporal_settings(test_data, test_seq),
    )
    report["features"] = list(features)
    if check:
        report["ground_truth_check"] = ground_truth_check(test_data, test_seq, test_cache)
    return report


def ground_truth_check(data: Path, seq: str, cache: Any) -> dict[str, Any]:
    """Mean |error| of the fitted plane, horizon and angle maps against the generator's truth."""
    from polarwater_detector.geometry_errors import split_errors

    report = split_errors(data, seq, "test", cache=cache)
    flagged = sum(1 for frame in report["frames"] if "flagged" in frame)
    return {"mean_abs": report["mean_abs"], "frames": len(report["frames"]), "flagged": flagged}


def describe(preset: Preset) -> dict[str, Any]:
    """The preset as a plain dict, for an experiment's JSON."""
    return asdict(preset)


def seed_means(reports: list[Any]) -> tuple[Any, Any]:
    """The mean and the standard error of the mean of same-shaped reports, leaf by leaf.

    Numbers (not booleans) are averaged over the reports where they are finite (``None`` where none is);
    dicts and equally long lists are walked; any other leaf is the first report's, its error ``None``.
    Used for the detector's metrics over training seeds, whose scatter is the training's own noise.

    >>> mean, se = seed_means([{"recall": 0.8, "bins": [{"rate": 0.5}], "name": "a"},
    ...                        {"recall": 0.6, "bins": [{"rate": None}], "name": "a"}])
    >>> round(mean["recall"], 6), round(se["recall"], 6), mean["bins"], mean["name"]
    (0.7, 0.1, [{'rate': 0.5}], 'a')
    """
    import numpy as np

    first = reports[0]
    if isinstance(first, dict) and all(isinstance(r, dict) for r in reports):
        pairs = {key: seed_means([r.get(key) for r in reports]) for key in first}
        return {k: v[0] for k, v in pairs.items()}, {k: v[1] for k, v in pairs.items()}
    if isinstance(first, list) and all(isinstance(r, list) and len(r) == len(first) for r in reports):
        pairs_list = [seed_means([r[i] for r in reports]) for i in range(len(first))]
        return [m for m, _ in pairs_list], [s for _, s in pairs_list]
    numeric = [r for r in reports if isinstance(r, int | float) and not isinstance(r, bool)]
    if len(numeric) < sum(r is not None for r in reports):
        return first, None  # not a number
    finite = [r for r in numeric if math.isfinite(r)]
    if not finite:
        return None, None  # no report has a finite value (e.g. the precision of no detections)
    if len(finite) == len(reports) and all(r == finite[0] for r in finite):
        return finite[0], 0.0 if len(finite) > 1 else None  # a constant (a count) keeps its type
    values = np.array(finite, dtype=float)
    se = float(values.std(ddof=1) / np.sqrt(values.size)) if values.size > 1 else None
    return float(values.mean()), se


def train_and_score_seeds(
    data: Path, seq: str, features: tuple[str, ...], seeds: int, **kwargs: Any
) -> dict[str, Any]:
    """:func:`train_and_score` once per training seed ``0 .. seeds - 1``, averaged (:func:`seed_means`).

    The report is the means', with ``seed_se`` (the same shape: each number's standard error) and
    ``seeds``. The frames' geometry is computed once (``cache``, and the test dataset's when another),
    and so is the ground-truth check (the first seed's: it does not depend on the model).
    """
    if kwargs.get("cache") is None:
        kwargs["cache"] = geometry_cache(data)
    if kwargs.get("test_data") is not None and kwargs.get("test_cache") is None:
        kwargs["test_cache"] = geometry_cache(kwargs["test_data"])
    reports = [
        train_and_score(data, seq, features, seed=seed, check=seed == 0, **kwargs) for seed in range(seeds)
    ]
    mean, se = seed_means(reports)
    return {**mean, "seed_se": se, "seeds": seeds}
