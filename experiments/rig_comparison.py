"""The paper's film rig against a DoFP rig on the same worlds: rendered once, captured twice (issue 22).

Each world (the on-road scene with its own seed and sun zenith) is rendered once with its Stokes
images kept (float32, ``render.stokes_layers``); the renderer's own images are the *films* capture
(the ZED with H/V films in the lens plane). :func:`recapture_dofp` records the same Stokes images
again with a DoFP sensor (:mod:`polarwater_simulator.dofp`: mosaic, polanalyser demosaic, Stokes from
the raw), so only the sensor differs; the Monte-Carlo denoiser is off for both (the DoFP capture has
none) and each records with its own sensor's shot and read noise (:data:`RENDER`). Sensors
(:data:`SENSORS`) separate what the extinction ratio and the angle defects cost, and what colour adds
(the IMX250MYR-like sensor: a Bayer colour per polarizer super-pixel, so S0's saturation is a feature).
The detector reads each DoFP capture as it would a real camera's, from the raw mosaic
(:mod:`polarwater_detector.dofp`).

Table I is scored under the held-out-world protocol: for each world, train on the other worlds'
training frames and score its test frames, for each training seed; every cell is one (held-out world,
seed). Means are over the cells; ``se`` is the standard error over the held-out worlds of their seed
means (the world-to-world scatter), ``seed_se`` the training seeds' (mean over worlds). The range
curve is the same cells' detection rate per distance bin, and the sun-zenith axis the held-out
worlds' scores against their sun's zenith. Each cell is scored single-frame and with the paper's temporal
filter (each test frame after its earlier frames on disk, :data:`TEMPORAL_ROWS`), from one model.
"""

from __future__ import annotations

import json
import logging
import math
import shutil
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np
from polarwater_detector import layout
from polarwater_detector.fileio import ensure_folder, sha256_file, write_json, write_npy, write_text
from polarwater_experiments.runs import DOFP, S0_ONLY, WITH_AZIMUTH, Preset, geometry_cache, render
from polarwater_experiments.tables import round_to_uncertainty
from polarwater_simulator.scene_config import merge

logger = logging.getLogger(__name__)

SENSORS: dict[str, dict[str, Any]] = {
    # an ideal analyzer: no leak (ER 1e6, the largest the scene accepts), no defects
    "ideal": {"extinction_ratio": 1.0e6, "angle_sigma_deg": 0.0, "crosstalk": 0.0},
    # DofpConfig's defaults: ER 300 (datasheet-like at 525 nm, dofp.DEFAULT_EXTINCTION_RATIO), no defects
    "datasheet": {"extinction_ratio": 300.0, "angle_sigma_deg": 0.0, "crosstalk": 0.0},
    # a pessimistic sensor (assumed values, not a measured one): ER 300, 2 deg angle defects, 5 % crosstalk
    "defects": {"extinction_ratio": 300.0, "angle_sigma_deg": 2.0, "crosstalk": 0.05},
    # the datasheet sensor in colour (IMX250MYR-like: RGGB Bayer over the 2x2 super-pixels, a 4x4 period)
    "colour": {"extinction_ratio": 300.0, "angle_sigma_deg": 0.0, "crosstalk": 0.0, "colour": True},
}
"""The DoFP sensors the same Stokes are recorded with (``camera.polarizer.dofp`` overrides)."""

CAPTURES = ("films", *(f"dofp_{s}" for s in SENSORS))
ROWS: dict[str, tuple[str, tuple[str, ...]]] = {  # row -> (capture, features)
    "films / paper features": ("films", WITH_AZIMUTH),
    "dofp datasheet / dofp features": ("dofp_datasheet", DOFP),
    "dofp datasheet / S0 only": ("dofp_datasheet", S0_ONLY),
    "dofp ideal / dofp features": ("dofp_ideal", DOFP),
    "dofp defects / dofp features": ("dofp_defects", DOFP),
    "dofp colour / dofp features": ("dofp_colour", DOFP),
}
"""Table I rows: a capture and the feature set trained on it (single-frame scores)."""
TEMPORAL = "temporal"
TEMPORAL_ROWS = ("films / paper features", "dofp datasheet / dofp features", "dofp colour / dofp features")
"""Rows also scored with the paper's temporal filter (:mod:`polarwater_detector.temporal`, each held-out
world's earlier frames and its expected motion, :func:`~polarwater_experiments.runs.temporal_settings`),
shown as ``<row>, temporal``."""
SCORES_VERSION = 2
"""Kept scores of another version (before the temporal scores) are recomputed."""
METRICS = ("precision", "recall", "f1")


@dataclass(frozen=True)
class StudySize:
    """How big the study runs.

    Attributes
    ----------
    preset : Preset
        View size [px], samples per pixel, and the share of the paper's on-road split per world.
    worlds : tuple of tuple
        ``(scene seed, sun zenith [deg])`` of each world.
    seeds : int
        Training seeds per held-out world.
    sensors : tuple of str
        The DoFP sensors of :data:`SENSORS` recorded.
    """

    preset: Preset
    worlds: tuple[tuple[int, float], ...]
    seeds: int
    sensors: tuple[str, ...]


SIZES = {
    # the slow test's: 160x90, 2 spp, 3 + 4 frames per world, two worlds (no colour: 90 rows, not 4x4 periods)
    "quick": StudySize(Preset("quick", 160, 90, 2, 0.06), ((1, 30.0), (2, 55.0)), 2, ("datasheet", "ideal")),
    # the docs/results figure: 320x180, 4 spp, 5 + 6 frames per world, six worlds, every sensor
    "reduced": StudySize(
        Preset("reduced", 320, 180, 4, 0.1),
        ((1, 25.0), (2, 45.0), (3, 65.0), (4, 35.0), (5, 55.0), (6, 70.0)),
        3,
        tuple(SENSORS),
    ),
}

RENDER = {
    "render": {"stokes_layers": True, "stokes_precision": "float", "denoise": False},
    "camera": {"noise": {"enabled": True, "stripes": False}},
}
"""What the study renders: float32 Stokes for the recapture, no denoiser (the DoFP capture has none), and
the films camera's shot and read noise on (ZED-like, :class:`~polarwater_simulator.scene_config.NoiseConfig`),
as the DoFP sensor's are (its own well and read noise): each rig records with its own sensor's noise."""


def world_names(size: StudySize) -> list[str]:
    """Sequence names of the worlds: ``world_a``, ``world_b``, ... (letters only: the layout's rule)."""
    return [f"world_{chr(ord('a') + i)}" for i in range(len(size.worlds))]


def world_scene(size: StudySize, index: int) -> Any:
    """The on-road scene of world ``index``: its seed and sun zenith, at the study's size."""
    from polarwater_experiments import table1
    from polarwater_simulator.scene_config import parse_scene

    seed, zenith = size.worlds[index]
    base = table1.sequence_config("on_road", size.preset).model_dump(mode="json")
    sun = {"zenith_deg": zenith, "azimuth_deg": 30.0}
    return parse_scene(
        merge(base, merge({"name": world_names(size)[index], "seed": seed, "sky": {"sun": sun}}, RENDER))
    )


def dofp_exposure(films_exposure: float, max_transmittance: float, efficiency: float, t: float) -> float:
    """The DoFP capture's exposure scale from the films capture's (same light, other polarizer).

    Both map a white diffuser under the same light to the scene's exposure, through their own mean
    transmittance for unpolarized light: ``(k1 + k2) / 2`` for the film, ``t / 2`` for a DoFP pixel
    (:func:`polarwater_simulator.capture.diffuser_exposure`), so the ratio is theirs.

    >>> round(dofp_exposure(2.0, 1.0, 0.0, 1.0), 6)  # a film passing all of unpolarized light (k1 = k2 = 1)
    4.0
    """
    from polarwater_simulator import sensor_model

    k1, k2 = sensor_model.polarizer_transmittances(max_transmittance, efficiency)
    return films_exposure * ((k1 + k2) / 2) / (t / 2)


RECAPTURE_FILE = "recapture_dofp.json"
"""A DoFP copy's record: its sensor, the source manifest's digest and every image's digest."""


def recapture_dofp(data: Path, out: Path, seqs: list[str], sensor: dict[str, Any]) -> Path:
    """Copy dataset ``data`` to ``out`` with every frame of ``seqs`` recorded again by a DoFP rig.

    The stored float32 Stokes of each view (``gt/<seq>/stokes_float_*``) pass
    :func:`polarwater_simulator.capture.capture_dofp` with the scene's camera under
    ``camera.polarizer: {rig: dofp, dofp: sensor}``: the generator's angle defects (the scene seed's
    ``dofp_defects`` stream), noise stream (``noise``, per frame) and per-ray analyzer angles. The copy
    holds the DoFP frame (the S0 pair, grey), ``dofp_raw_*`` (uint16 PNG), ``dofp_stokes_*`` (from the
    raw), the left view's ``dofp_polarization_left`` and ``dofp_truth_left``, and the scene record of the
    DoFP camera (so the detector reads its rig) and its readout in ``calibration.json`` (the pattern
    order). The detector reads the raws only: the S0 pair too is demosaiced from them. A complete copy
    of the same source and sensor is kept.
    """
    import cv2
    from polarwater_detector.dataset import load_gt_stokes
    from polarwater_simulator import capture
    from polarwater_simulator.dataset import write_png
    from polarwater_simulator.scene_config import SceneConfig, parse_scene
    from polarwater_simulator.world import build_world, stream

    source = {"sensor": sensor, "source_manifest": sha256_file(data / "manifest.json")}
    if _recaptured(out, source):
        logger.info("%s: DoFP recapture complete already", out)
        return out
    if out.exists():
        shutil.rmtree(out)
    shutil.copytree(data, out, ignore=shutil.ignore_patterns("stokes_*", "guides_*", "manifest.json"))
    images: dict[str, str] = {}
    for seq in seqs:
        films = SceneConfig.model_validate(json.loads((data / layout.scene_path(seq)).read_text()))
        record = films.model_dump(mode="json")
        config = parse_scene(merge(record, {"camera": {"polarizer": {"rig": "dofp", "dofp": sensor}}}))
        pol, cam = config.camera.polarizer, config.camera
        dofp_sensor = pol.dofp.sensor()
        world = build_world(films)
        shape = (cam.height, cam.width)
        angle_maps = capture.dofp_angle_maps(dofp_sensor, shape, config.seed)
        for frame in config.sequence.rendered_frames:
            paths = config.sequence.paths(frame)
            meta = json.loads((data / paths["meta"]).read_text())
            scale = dofp_exposure(
                float(meta["exposure"]), pol.max_transmittance, pol.efficiency, dofp_sensor.transmittance
            )
            settings = capture.CaptureSettings(
                pol.max_transmittance, pol.efficiency, cam.response, scale, False, cam.noise, dofp_sensor
            )
            rng = stream(config.seed, "noise", frame)
            views = {}
            for side, camera, angles in zip(("left", "right"), world.cameras(frame), angle_maps, strict=True):
                stokes = load_gt_stokes(data / paths[f"stokes_float_{side}"])
                views[side] = capture.capture_dofp(
                    stokes, angles, settings, rng, capture.dofp_ray_angles(camera)
                )
            image = np.concatenate([views["left"]["image"], views["right"]["image"]], axis=1)
            write_png(out / paths["image"], cv2.cvtColor(image, cv2.COLOR_RGB2BGR))
            images[paths["image"]] = sha256_file(out / paths["image"])
            for side, view in views.items():
                write_png(out / layout.gt_path(seq, f"dofp_raw_{side}", frame), view["raw"])
                write_npy(out / layout.gt_path(seq, f"dofp_stokes_{side}", frame), view["stokes"])
            write_npy(
                out / layout.gt_path(seq, "dofp_polarization_left", frame), views["left"]["polarization"]
            )
            write_npy(out / layout.gt_path(seq, "dofp_truth_left", frame), views["left"]["truth"])
        write_json(out / layout.scene_path(seq), config.model_dump(mode="json"))
        calibration = json.loads((out / layout.CALIBRATION_FILE).read_text())
        calibration[layout.CALIBRATION_DOFP] = dofp_sensor.readout.to_record()  # the pattern order too
        write_json(out / layout.CALIBRATION_FILE, calibration, sort_keys=False)
    write_json(out / RECAPTURE_FILE, {**source, "images": images})  # last: the copy is complete
    return out


def _recaptured(out: Path, source: dict[str, Any]) -> bool:
    """Whether ``out`` is a complete DoFP copy of this source with this sensor (every image re-hashed)."""
    path = out / RECAPTURE_FILE
    if not path.is_file():
        return False
    record = json.loads(path.read_text())
    if {k: record.get(k) for k in source} != json.loads(json.dumps(source)) or not record.get("images"):
        return False
    return all((out / n).is_file() and sha256_file(out / n) == d for n, d in record["images"].items())


COMMON_SPLIT = "common"
"""The split list ``<world>_common.txt`` of the test frames every capture keeps (:func:`common_frames`)."""


def common_frames(
    folders: dict[str, Path], worlds: list[str], caches: dict[str, Any]
) -> dict[str, list[str]]:
    """Each world's test frames that no capture flags, written as ``<world>_common.txt`` in every folder.

    A frame is flagged where its capture's stereo pair gives no usable ground plane; the rigs' pairs
    differ (H/V films, two S0 views), so each row's own test frames differ. Returns the common
    frames' image paths (relative to the dataset) per world.
    """
    common: dict[str, list[str]] = {}
    for world in worlds:
        text = (next(iter(folders.values())) / layout.list_name(world, "test")).read_text()
        lines = [line for line in text.splitlines() if line.strip() and not line.startswith("#")]
        keep = []
        for line in lines:
            image = line.split()[0]
            if all(caches[c].get(folder / image).flagged is None for c, folder in folders.items()):
                keep.append(line)
        common[world] = [line.split()[0] for line in keep]
        for folder in folders.values():
            write_text(folder / layout.list_name(world, COMMON_SPLIT), layout.list_text(keep))
    return common


def _cell(model: Any, folder: Path, world: str, cache: Any, split: str = "test") -> dict[str, Any]:
    """One (held-out world, seed) score: single-frame, and with the temporal filter as ``temporal``."""
    from polarwater_detector.evaluate import evaluate
    from polarwater_experiments.runs import temporal_settings

    report = evaluate(
        model,
        folder,
        world,
        split,
        temporal=True,
        cache=cache,
        temporal_config=temporal_settings(folder, world),
    )

    def scores(part: dict[str, Any]) -> dict[str, Any]:
        return {
            **{m: part[m] for m in METRICS},
            "per_distance": [
                {k: b[k] for k in ("min_m", "max_m", "detection_rate", "water_pixels") if k in b}
                for b in part["per_distance"]
            ],
        }

    temporal = scores(report[TEMPORAL]) | {"frames": report["frames"], "skipped": report["skipped"]}
    return scores(report) | {"frames": report["frames"], "skipped": report["skipped"], TEMPORAL: temporal}


def temporal_cells(cells: dict[str, list[dict[str, Any]]]) -> dict[str, list[dict[str, Any]]]:
    """The temporally filtered scores of each (held-out world, seed) cell, in :func:`summarize_row`'s form."""
    return {world: [c[TEMPORAL] for c in seeds] for world, seeds in cells.items()}


def _mean_se(values: list[float | None]) -> tuple[float | None, float | None]:
    """Mean and standard error of the finite values (None where none; SE None for one value).

    >>> _mean_se([0.5, 0.7, None])
    (0.6, 0.1)
    """
    finite = np.array([v for v in values if v is not None and math.isfinite(v)], dtype=float)
    if finite.size == 0:
        return None, None
    se = float(finite.std(ddof=1) / np.sqrt(finite.size)) if finite.size > 1 else None
    return round(float(finite.mean()), 12), None if se is None else round(se, 12)


def summarize_row(cells: dict[str, list[dict[str, Any]]]) -> dict[str, Any]:
    """A row's means over its (held-out world, seed) cells, SE over the worlds' seed means.

    ``cells`` maps each held-out world to its seeds' cells.
    """
    out: dict[str, Any] = {"se": {}, "seed_se": {}}
    for metric in METRICS:
        world_means = [_mean_se([c[metric] for c in seeds])[0] for seeds in cells.values()]
        seed_ses = [_mean_se([c[metric] for c in seeds])[1] for seeds in cells.values()]
        out[metric] = _mean_se([c[metric] for seeds in cells.values() for c in seeds])[0]
        out["se"][metric] = _mean_se(world_means)[1]
        finite = [s for s in seed_ses if s is not None]
        out["seed_se"][metric] = float(np.mean(finite)) if finite else None
    first = next(iter(cells.values()))[0]["per_distance"]
    bins = []
    for i, b in enumerate(first):
        rates = [[c["per_distance"][i]["detection_rate"] for c in seeds] for seeds in cells.values()]
        mean = _mean_se([r for seeds in rates for r in seeds])[0]
        se = _mean_se([_mean_se(seeds)[0] for seeds in rates])[1]
        bins.append(
            {"min_m": b["min_m"], "max_m": b["max_m"], "detection_rate": mean, "detection_rate_se": se}
        )
    out["per_distance"] = bins
    out["per_world"] = {
        world: {m: _mean_se([c[m] for c in seeds])[0] for m in METRICS} for world, seeds in cells.items()
    }
    # the test frames scored and those flagged (no usable ground plane): the rig's stereo decides them
    out["frames"] = sum(seeds[0].get("frames", 0) for seeds in cells.values())
    out["skipped"] = sum(seeds[0].get("skipped", 0) for seeds in cells.values())
    return out


def run_rig_comparison(
    out: str | Path, variant: str, size: str = "quick", progress: bool = True
) -> dict[str, Any]:
    """Render the worlds, capture them twice (films, DoFP per sensor), score Table I; ``rig_comparison.json``.

    Each row is scored on its world's test frames (those its own stereo keeps) and, as ``common``, on
    the test frames that every capture keeps (:func:`common_frames`), so that the rows' pixel metrics
    compare the same frames. Resumable: the renders and the recaptures keep what is complete
    (:func:`render`, :func:`recapture_dofp`), and the scores of each row are kept in
    ``scores/<row>.json``.
    """
    from polarwater_detector.training import train

    if size not in SIZES:
        raise ValueError(f"unknown size {size!r}; choose one of {', '.join(SIZES)}")
    study = SIZES[size]
    out = ensure_folder(out)
    films = out / "films"
    names = world_names(study)
    for i in range(len(names)):
        render(world_scene(study, i), films, variant, progress)
    folders = {"films": films}
    for sensor in study.sensors:
        folders[f"dofp_{sensor}"] = recapture_dofp(films, out / f"dofp_{sensor}", names, SENSORS[sensor])
    caches = {capture: geometry_cache(folder) for capture, folder in folders.items()}
    common = common_frames(folders, names, caches)
    rows: dict[str, Any] = {}
    for row, (capture, features) in ROWS.items():
        if capture not in folders:
            continue
        scores = out / "scores" / f"{_slug(row)}.json"
        digest = sha256_file(folders[capture] / (RECAPTURE_FILE if capture != "films" else "manifest.json"))
        record = json.loads(scores.read_text()) if scores.is_file() else {}
        kept = {"source": digest, "common": common, "version": SCORES_VERSION}
        if any(record.get(k) != v for k, v in kept.items()):
            cache = caches[capture]
            record = {**kept, "cells": {}, "common_cells": {}}
            for held_out in names:
                training = [n for n in names if n != held_out]
                record["cells"][held_out], shared = [], []
                for seed in range(study.seeds):
                    model = train(
                        folders[capture], training, "train", features=features, seed=seed, cache=cache
                    )
                    record["cells"][held_out].append(_cell(model, folders[capture], held_out, cache))
                    if common[held_out]:
                        shared.append(_cell(model, folders[capture], held_out, cache, COMMON_SPLIT))
                if shared:
                    record["common_cells"][held_out] = shared
            write_json(scores, record, sort_keys=False, allow_nan=True)
        kinds = {row: False} | ({f"{row}, {TEMPORAL}": True} if row in TEMPORAL_ROWS else {})
        for name, temporal in kinds.items():
            row_cells, row_common = (
                (temporal_cells(record["cells"]), temporal_cells(record["common_cells"]))
                if temporal
                else (record["cells"], record["common_cells"])
            )
            rows[name] = {
                "capture": capture,
                "features": list(features),
                TEMPORAL: temporal,
                **summarize_row(row_cells),
            }
            if row_common:
                rows[name]["common"] = summarize_row(row_common)
    result = {
        "size": size,
        "study": {**asdict(study), "preset": asdict(study.preset)},
        "worlds": {
            n: {"seed": s, "sun_zenith_deg": z} for n, (s, z) in zip(names, study.worlds, strict=True)
        },
        "sensors": {s: SENSORS[s] for s in study.sensors},
        "variant": variant,
        "protocol": "held-out world: train on the other worlds' training frames, score its test frames "
        "(single frames; the rows marked temporal with the paper's temporal filter over the earlier frames)",
        "rows": rows,
        "findings": [],
    }
    result["findings"] = findings(result)
    write_json(out / "rig_comparison.json", result, sort_keys=False, allow_nan=True)
    write_text(out / "rig_comparison.md", format_rig_comparison(result) + "\n")
    plot_rig_comparison(result, out / "rig_comparison.png")
    plot_dofp_views(
        folders[f"dofp_{'datasheet' if 'datasheet' in study.sensors else study.sensors[0]}"],
        names[0],
        out / "dofp_views.png",
    )
    return result


def _slug(row: str) -> str:
    return "".join(c if c.isalnum() else "_" for c in row).strip("_")


def _pm(value: float | None, se: float | None) -> str:
    """``0.81 +- 0.03`` (rounded to the error), or n/a.

    >>> _pm(0.8123, 0.0312), _pm(0.5, None), _pm(None, None)
    ('0.81 +- 0.03', '0.500', 'n/a')
    """
    if value is None:
        return "n/a"
    return f"{value:.3f}" if se is None else round_to_uncertainty(value, se)


def findings(result: dict[str, Any]) -> list[str]:
    """The paired moves between rows (same worlds, same seeds): DoFP vs films, the S0 baseline, the sensors.

    Each move is the mean of the per-world differences of seed means, with its standard error over the
    held-out worlds.
    """
    rows = result["rows"]
    pairs = {
        "DoFP (datasheet, DoFP features) - films (paper features)": (
            "films / paper features",
            "dofp datasheet / dofp features",
        ),
        "DoFP features - S0 only (datasheet sensor)": (
            "dofp datasheet / S0 only",
            "dofp datasheet / dofp features",
        ),
        "datasheet - ideal sensor (extinction ratio 300 vs 1e6)": (
            "dofp ideal / dofp features",
            "dofp datasheet / dofp features",
        ),
        "defects - datasheet sensor (2 deg angle defects, 5 % crosstalk)": (
            "dofp datasheet / dofp features",
            "dofp defects / dofp features",
        ),
        "colour - mono DoFP (datasheet sensor, DoFP features)": (
            "dofp datasheet / dofp features",
            "dofp colour / dofp features",
        ),
        "DoFP - films, both with the temporal filter": (
            "films / paper features, temporal",
            "dofp datasheet / dofp features, temporal",
        ),
        "temporal filter - single frame (films, paper features)": (
            "films / paper features",
            "films / paper features, temporal",
        ),
        "temporal filter - single frame (DoFP datasheet, DoFP features)": (
            "dofp datasheet / dofp features",
            "dofp datasheet / dofp features, temporal",
        ),
    }
    notes = []
    films, dofp = "films / paper features", "dofp datasheet / dofp features"
    views = {label: (rows[a], rows[b]) for label, (a, b) in pairs.items() if a in rows and b in rows}
    if films in rows and dofp in rows and "common" in rows[films] and "common" in rows[dofp]:
        views["DoFP - films on the test frames both keep"] = (rows[films]["common"], rows[dofp]["common"])
    for label, (x_row, y_row) in views.items():
        cells = []
        for metric in METRICS:
            worlds = [w for w in x_row["per_world"] if w in y_row["per_world"]]
            diffs = [
                y_row["per_world"][w][metric] - x_row["per_world"][w][metric]
                for w in worlds
                if x_row["per_world"][w][metric] is not None and y_row["per_world"][w][metric] is not None
            ]
            mean, se = _mean_se(diffs)
            shown = "n/a" if mean is None else round_to_uncertainty(mean, se, sign=True)
            cells.append(f"{metric} {shown}")
        notes.append(f"{label}: " + ", ".join(cells) + f" ({len(worlds)} held-out worlds)")
    counts = [
        f"{name} {row['frames']}/{row['frames'] + row['skipped']}"
        for name, row in rows.items()
        if "frames" in row and not row.get(TEMPORAL)
    ]
    if counts:
        notes.append(
            "test frames scored (the others flagged: no usable ground plane from the row's own stereo pair, "
            "so the rows' pixel metrics are over somewhat different frames): " + ", ".join(counts)
        )
    return notes


def format_rig_comparison(result: dict[str, Any]) -> str:
    """A Markdown table of Table I per row (mean +- SE over held-out worlds), the range bins and findings."""
    p = result["study"]["preset"]
    worlds = ", ".join(f"{n} (sun zenith {w['sun_zenith_deg']:g} deg)" for n, w in result["worlds"].items())
    lines = [
        f"Rig comparison ({result['size']}: {p['width']}x{p['height']}, {p['spp']} spp; {worlds}; "
        f"{result['study']['seeds']} training seeds; held-out worlds)",
        "",
        "| row | test frames scored / flagged | precision | recall | F1 |",
        "| :--- | ---: | ---: | ---: | ---: |",
    ]
    for name, row in result["rows"].items():
        counts = f"{row.get('frames', 'n/a')} / {row.get('skipped', 'n/a')}"
        lines.append(
            f"| {name} | {counts} | " + " | ".join(_pm(row[m], row["se"][m]) for m in METRICS) + " |"
        )
    if any("common" in row for row in result["rows"].values()):
        lines += ["", "The same on the test frames every capture keeps", ""]
        lines += ["| row | test frames | precision | recall | F1 |", "| :--- | ---: | ---: | ---: | ---: |"]
        for name, row in result["rows"].items():
            if "common" in row:
                c = row["common"]
                lines.append(
                    f"| {name} | {c['frames']} | " + " | ".join(_pm(c[m], c["se"][m]) for m in METRICS) + " |"
                )
    lines += ["", "Detection rate per distance (mean +- SE over held-out worlds)", ""]
    first = next(iter(result["rows"].values()))["per_distance"]
    lines.append("| row | " + " | ".join(f"{b['min_m']:g}-{b['max_m']:g} m" for b in first) + " |")
    lines.append("| :--- |" + " ---: |" * len(first))
    for name, row in result["rows"].items():
        lines.append(
            f"| {name} | "
            + " | ".join(_pm(b["detection_rate"], b["detection_rate_se"]) for b in row["per_distance"])
            + " |"
        )
    return "\n".join([*lines, "", *(f"- {f}" for f in result["findings"])])


RIG_CAPTION = (
    "The films rig and the DoFP rig on the same rendered worlds (held-out world protocol). Left: precision, "
    "recall and F1 per row (single frame; rows ending in 'temporal': the same models through the paper's "
    "temporal filter), error bars one standard error over the held-out worlds. Middle: detection rate "
    "against distance. Right: F1 of each held-out world against its sun zenith. Look at whether the DoFP "
    "features' bars clear the films rig's and the S0-only baseline's by more than their error bars."
)
VIEWS_CAPTION = (
    "One DoFP frame (left view, datasheet sensor): a crop of the raw mosaic (2x2 super-pixels of 90/45/135/0 "
    "deg analyzers), DoLP and AoLP from the demosaiced raw beside the noise-free ground truth. Look at the "
    "puddles: high DoLP at a uniform AoLP near horizontal, and at how much the raw's noise spreads the "
    "road's AoLP."
)


def plot_rig_comparison(result: dict[str, Any], path: str | Path) -> Path:
    """Figure: Table I bars with errors, the range curves, and F1 against the held-out world's sun zenith."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from polarwater_experiments.figures import save_figure

    rows = result["rows"]
    fig, axes = plt.subplots(1, 3, figsize=(19, 4.6))
    width = 0.8 / max(len(rows), 1)
    for i, (name, row) in enumerate(rows.items()):
        x = np.arange(len(METRICS)) + (i - (len(rows) - 1) / 2) * width
        values = [np.nan if row[m] is None else row[m] for m in METRICS]
        errors = [0.0 if row["se"][m] is None else row["se"][m] for m in METRICS]
        axes[0].bar(x, values, width, yerr=errors, capsize=3, label=name)
        bins = row["per_distance"]
        centres = [(b["min_m"] + b["max_m"]) / 2 for b in bins]
        rates = [np.nan if b["detection_rate"] is None else b["detection_rate"] for b in bins]
        errs = [0.0 if b["detection_rate_se"] is None else b["detection_rate_se"] for b in bins]
        axes[1].errorbar(centres, rates, yerr=errs, marker="o", capsize=3, label=name)
        by_zenith = sorted(  # in the sun's order, not the worlds' (their zeniths are not monotonic)
            (result["worlds"][w]["sun_zenith_deg"], np.nan if v["f1"] is None else v["f1"])
            for w, v in row["per_world"].items()
        )
        axes[2].plot(*zip(*by_zenith, strict=True), marker="o", label=name)
    axes[0].set(xticks=range(len(METRICS)), xticklabels=METRICS, ylim=(0, 1), ylabel="fraction")
    axes[0].set_title("Table I, held-out worlds")
    axes[1].set(xscale="log", xlabel="distance [m]", ylabel="detection rate [fraction]", ylim=(0, 1.05))
    axes[1].set_title("detection rate against distance")
    axes[2].set(xlabel="held-out world's sun zenith [deg]", ylabel="F1 [fraction]", ylim=(0, 1.05))
    axes[2].set_title("sun-zenith axis (seed means)")
    if rows:  # one legend for the three panels, beside them (the bars would hide behind it)
        axes[2].legend(fontsize=7, loc="center left", bbox_to_anchor=(1.02, 0.5))
    path = save_figure(fig, path)
    plt.close(fig)
    return path


def plot_dofp_views(folder: Path, seq: str, path: str | Path, crop: int = 16) -> Path:
    """Figure: a raw-mosaic crop, DoLP and AoLP from the raw, and the noise-free truth (left view)."""
    import cv2
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from polarwater_detector.errors import DataError, MissingFileError
    from polarwater_detector.images import read_mask
    from polarwater_experiments.figures import save_figure
    from polarwater_simulator import dofp

    config = json.loads((folder / layout.scene_path(seq)).read_text())
    frames = sorted((folder / "gt" / seq).glob("dofp_raw_left_*.png"))
    if not frames:
        raise MissingFileError(f"{folder}: no DoFP raw mosaic of {seq} (gt/{seq}/dofp_raw_left_*.png)")
    number = int(frames[len(frames) // 2].stem.rsplit("_", 1)[1])
    raw = cv2.imread(str(frames[len(frames) // 2]), cv2.IMREAD_UNCHANGED)
    if raw is None or raw.ndim != 2:
        raise DataError(f"{frames[len(frames) // 2]}: not a raw mosaic (uint16 PNG, one channel)")
    measured = np.load(folder / layout.gt_path(seq, "dofp_polarization_left", number))
    truth_stokes = np.load(folder / layout.gt_path(seq, "dofp_truth_left", number))
    truth_dolp, truth_aolp = dofp.polarization_products(truth_stokes)
    height, width = raw.shape
    mask = read_mask(folder / layout.mask_path(seq, number), (height, width))
    rows, cols = np.nonzero(mask)
    r0 = int(rows.mean()) - crop // 2 if rows.size else height * 3 // 4
    c0 = int(cols.mean()) - crop // 2 if cols.size else width // 2
    r0, c0 = (max(0, min(r0, height - crop)) // 2) * 2, (max(0, min(c0, width - crop)) // 2) * 2
    fig, axes = plt.subplots(1, 5, figsize=(20, 3.8))
    axes[0].imshow(raw[r0 : r0 + crop, c0 : c0 + crop], cmap="gray", interpolation="nearest")
    axes[0].set_title(f"raw mosaic, {crop}x{crop} crop at ({c0}, {r0}) [DN]", fontsize=9)
    weights = np.asarray(dofp.MONO_WEIGHTS)
    panels = (
        (measured[0].mean(axis=-1), "DoLP from the raw", "viridis", (0, 1)),
        (
            (truth_dolp * weights).sum(axis=-1) if truth_dolp.shape[-1] == 3 else truth_dolp[..., 0],
            "DoLP, noise-free truth",
            "viridis",
            (0, 1),
        ),
        (np.degrees(measured[1][..., 0]), "AoLP from the raw [deg]", "twilight", (0, 180)),
        (
            np.degrees(truth_aolp[..., 1] if truth_aolp.shape[-1] == 3 else truth_aolp[..., 0]),
            "AoLP, noise-free truth (G) [deg]",
            "twilight",
            (0, 180),
        ),
    )
    for ax, (image, title, cmap, limits) in zip(axes[1:], panels, strict=True):
        shown = ax.imshow(image, cmap=cmap, vmin=limits[0], vmax=limits[1])
        ax.contour(mask, levels=[0.5], colors="w", linewidths=0.6)
        ax.set_title(title, fontsize=9)
        ax.set_axis_off()
        fig.colorbar(shown, ax=ax, shrink=0.7)
    axes[0].set_axis_off()
    sensor = config["camera"]["polarizer"]["dofp"]
    fig.suptitle(
        f"{seq} frame {number}: DoFP, ER {sensor['extinction_ratio']}, "
        f"angle defects {sensor['angle_sigma_deg']} deg (white: water)",
        fontsize=10,
    )
    path = save_figure(fig, path)
    plt.close(fig)
    return path


def _metric_columns() -> tuple[Any, ...]:
    """One column per metric: its mean +- standard error (pixel fractions)."""
    from polarwater_experiments.tables import Column

    return tuple(Column(m, unit="fraction", fmt="{:.3f}") for m in METRICS)


def _metric_cells(row: dict[str, Any]) -> tuple[Any, ...]:
    """A row's metrics as table cells: each mean with its standard error over the worlds."""
    from polarwater_experiments.tables import Measured

    return tuple(Measured(row[m], row["se"][m]) for m in METRICS)


def rig_tables(result: dict[str, Any]) -> tuple[Any, ...]:
    """The report's tables: Table I per row and the detection rate per distance, each mean +- SE."""
    from polarwater_experiments.tables import Column, Table

    p = result["study"]["preset"]
    size = f"{p['width']}x{p['height']} px, {p['spp']} spp"
    n = len(result["worlds"])
    rows = result["rows"]
    table = Table(
        f"Table I, films rig against DoFP rig on the same worlds ({size}; {n} held-out worlds, "
        f"{result['study']['seeds']} training seeds each): pixel fractions, mean +- standard error over the "
        "held-out worlds, rounded to the error.",
        (
            Column("row"),
            Column("scored", unit="frames", fmt="{:d}"),
            Column("flagged", unit="frames", fmt="{:d}"),
            *_metric_columns(),
        ),
        [
            (
                name,
                row.get("frames"),
                row.get("skipped"),
                *_metric_cells(row),
            )
            for name, row in rows.items()
        ],
    )
    shared = Table(
        f"Table I as above on the test frames that every capture keeps (its stereo pair gives a ground plane "
        f"in all of them; {size}): mean +- standard error over the held-out worlds.",
        (
            Column("row"),
            Column("scored", unit="frames", fmt="{:d}"),
            *_metric_columns(),
        ),
        [
            (
                name,
                row["common"]["frames"],
                *_metric_cells(row["common"]),
            )
            for name, row in rows.items()
            if "common" in row
        ],
    )
    first = next(iter(rows.values()))["per_distance"]
    bins = Table(
        f"Detection rate per distance bin, films against DoFP ({size}): mean over held-out worlds and seeds.",
        (
            Column("row"),
            *(
                Column(f"{b['min_m']:g}-{b['max_m']:g} m", unit="fraction", fmt="{:.2f}", group="distance")
                for b in first
            ),
        ),
        [(name, *(b["detection_rate"] for b in row["per_distance"])) for name, row in rows.items()],
    )
    return (table, shared, bins) if any("common" in row for row in rows.values()) else (table, bins)
