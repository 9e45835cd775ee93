"""How much Table I and the range curve move with each realism change of issue 14.

Each change is measured one at a time on the same scenes:

* *sky model*: the single-scattering Rayleigh sky (``sky.model: rayleigh``, the
  former default) against the CIE standard clear sky (``cie_clear``, the new
  default); each is rendered;
* *film frame*: the former film, applied at a fixed angle in the per-ray Stokes
  frame (``per_ray``), against the dichroic film in the lens plane
  (``lens_plane``, the new default). Both record the same rendered Stokes
  images (:func:`recapture`), so only the film differs.

* *sky polarization*: the paper's eq 1 against the Berry, Dennis & Lee
  pattern with its four neutral points (``sky.polarization: berry``), under
  the CIE sky;
* *random streams*: independent streams per family change which random
  world a seed gives, so there is no "before" on the same world. What the
  study measures instead is how far Table I and the range curve move from one
  random world to another (another scene seed, ``cie_clear_other_world``):
  the scale against which every other move is judged (the streams themselves
  are tested in ``tests/test_world.py``).

Table I is the on-road sequence; the range curve is the range study's base
condition (3 m puddles, sun zenith 40 deg). Sizes are set by :data:`SIZES`.
"""

from __future__ import annotations

import json
import logging
import math
import shutil
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from polarwater_detector.fileio import ensure_folder, sha256_file, write_figure, write_json
from polarwater_experiments import range_study, table1
from polarwater_experiments.runs import (
    BUDGET_SPP,
    WITH_AZIMUTH,
    WITHOUT_AZIMUTH,
    Preset,
    describe,
    geometry_cache,
    render,
    train_and_score_seeds,
)
from polarwater_experiments.tables import round_to_uncertainty
from polarwater_simulator.scene_config import merge
from tqdm import tqdm

logger = logging.getLogger(__name__)

FILMS = ("lens_plane", "per_ray")
SKY_MODELS = ("rayleigh", "cie_clear")
OTHER_WORLD_SEED = 1001
# the study's worlds by name, as scene overrides: the two radiance models with the paper's eq-1
# polarization (both films); the CIE sky with the Berry-Dennis-Lee pattern and its neutral points;
# and the CIE sky in another random world (another scene seed: the scale the other moves compare with)
VARIANTS: dict[str, dict[str, Any]] = {
    "rayleigh": {"sky": {"model": "rayleigh", "polarization": "rayleigh"}},
    "cie_clear": {"sky": {"model": "cie_clear", "polarization": "rayleigh"}},
    "cie_clear_berry": {"sky": {"model": "cie_clear", "polarization": "berry"}},
    "cie_clear_other_world": {
        "sky": {"model": "cie_clear", "polarization": "rayleigh"},
        "seed": OTHER_WORLD_SEED,
    },
}


@dataclass(frozen=True)
class Sizes:
    """Rendering sizes of the study: Table I frames and the range study's."""

    table1: Preset | None  # its frame_scale scales the paper's on-road split; None: range curve only
    range_preset: Preset
    range_train_frames: int
    range_frames: int
    seeds: int  # training seeds per score: the cells are their means, each with its standard error


PAPER_SEEDS = 16
PAPER_RANGE = Preset("paper_range", 1280, 720, BUDGET_SPP, 0.0)
"""The range curve at the paper's operating point, as the range study's paper size runs it (6 training
frames, 4 range frames); the Stokes and guide layers are kept, for recording the frames again through
the other film."""

SIZES = {
    "quick": Sizes(Preset("quick", 160, 90, 2, 0.06), Preset("quick", 160, 90, 2, 0.0), 3, 1, 2),
    "reduced": Sizes(Preset("reduced", 320, 180, 8, 0.25), Preset("reduced", 640, 360, 8, 0.0), 12, 6, 4),
    # the paper's operating point at the measured budget: Table I on a quarter of the on-road split
    # (14 / 16 frames per world: the whole split, four times, does not fit this machine's session)
    # and the range curve of paper_range (the same frames: a paper_range run's are reused); one training
    # seed's Table I precision scatters by about 0.02 (as the budget's), so each cell is a mean of 16
    "paper": Sizes(Preset("paper", 1280, 720, BUDGET_SPP, 0.25), PAPER_RANGE, 6, 4, PAPER_SEEDS),
    # the range curve alone
    "paper_range": Sizes(None, PAPER_RANGE, 6, 4, PAPER_SEEDS),
}


def recapture(data: Path, out: Path, film: str, seq: str | Sequence[str]) -> Path:
    """Copy dataset ``data`` to ``out`` with the images of ``seq`` recorded again from their Stokes truth.

    ``seq`` is one sequence or several (one copy of the folder for all of them).
    ``film="lens_plane"`` applies each view's dichroic film per pixel
    (:func:`polarwater_simulator.sensor_model.film_angles_deg`);
    ``film="per_ray"`` the former fixed angle in the per-ray Stokes frame.
    Everything else (response, exposure, noise stream, and OIDN with the
    render's albedo and normal guides, ``gt/<seq>/guides_*.npy``) is the
    generator's, so the two differ only by the film, and ``lens_plane``
    reproduces the generator's images byte for byte when the dataset keeps
    float32 Stokes and the guides (:data:`RECAPTURE_RENDER`). From quantized
    Stokes (the default) the images are recorded from those instead (logged),
    and a denoised dataset without the guides is denoised without them (logged).
    The copy leaves out the Stokes and guide layers: its images no longer come
    from them.
    """
    if film not in FILMS:
        raise ValueError(f"unknown film {film!r}; choose one of {', '.join(FILMS)}")
    seqs = [seq] if isinstance(seq, str) else list(seq)
    source: dict[str, Any] = {"film": film, "source_manifest": sha256_file(data / "manifest.json")}
    if len(seqs) > 1:
        source["sequences"] = seqs
    if _recaptured(out, source):
        logger.info("%s: recaptured already (%s film, every image verified)", out, film)
        return out
    if out.exists():
        shutil.rmtree(out)
    shutil.copytree(data, out, ignore=shutil.ignore_patterns("stokes_*", "guides_*"))
    (out / "manifest.json").unlink(missing_ok=True)  # the images change: the old manifest no longer holds
    images: dict[str, str] = {}
    for name in seqs:
        images |= _recapture_sequence(data, out, film, name)
    write_json(out / RECAPTURE_FILE, {**source, "images": images})  # last: the copy is complete
    return out


def _recapture_sequence(data: Path, out: Path, film: str, seq: str) -> dict[str, str]:
    """Record one sequence's images again through ``film`` into ``out``; each image's digest by path."""
    import cv2
    from polarwater_simulator import capture, sensor_model
    from polarwater_simulator.dataset import scene_path, write_png
    from polarwater_simulator.scene_config import SceneConfig
    from polarwater_simulator.world import build_world, stream

    config = SceneConfig.model_validate(json.loads((data / scene_path(seq)).read_text()))
    if config.render.stokes_precision != "float":
        logger.warning("%s, %s: quantized Stokes; the images recorded again may differ by a level", data, seq)
    world = build_world(config)  # the generator's cameras, frame by frame
    cam = config.camera
    images = {}
    for frame in config.sequence.rendered_frames:
        paths = config.sequence.paths(frame)
        meta = json.loads((data / paths["meta"]).read_text())
        settings = capture.CaptureSettings(
            cam.polarizer.max_transmittance,
            cam.polarizer.efficiency,
            cam.response,
            float(meta["exposure"]),
            config.render.denoise,
            cam.noise,
            denoise_quality=config.render.denoise_quality,
        )
        rng = stream(config.seed, "noise", frame)
        views = []
        films = (("left", sensor_model.LEFT_POLARIZER_DEG), ("right", sensor_model.RIGHT_POLARIZER_DEG))
        for (name, angle), camera in zip(films, world.cameras(frame), strict=True):
            stokes3 = _stored_stokes(data, paths, name)
            stokes = np.concatenate([stokes3, np.zeros_like(stokes3[:, :, :1])], axis=2)
            angles = sensor_model.film_angles_deg(camera, angle) if film == "lens_plane" else angle
            guides = _stored_guides(data, paths, name) if config.render.denoise else None
            views.append(capture.capture(stokes, angles, settings, rng, guides))
        write_png(out / paths["image"], cv2.cvtColor(np.concatenate(views, axis=1), cv2.COLOR_RGB2BGR))
        images[paths["image"]] = sha256_file(out / paths["image"])
    return images


RECAPTURE_FILE = "recapture.json"
"""A recaptured copy's record: the film, the source's manifest digest and every image's digest."""


def _recaptured(out: Path, source: dict[str, str]) -> bool:
    """Whether ``out`` is a complete recapture of this source through this film (every image re-hashed)."""
    record_path = out / RECAPTURE_FILE
    if not record_path.is_file():
        return False
    record = json.loads(record_path.read_text())
    if {k: record.get(k) for k in source} != source or not record.get("images"):
        return False
    return all(
        (out / name).is_file() and sha256_file(out / name) == digest
        for name, digest in record["images"].items()
    )


def _stored_stokes(data: Path, paths: dict[str, str], view: str) -> np.ndarray:
    """One view's stored Stokes truth (H, W, 3, 3), float32 when kept, else the quantized layer."""
    from polarwater_detector.dataset import load_gt_stokes

    exact = paths.get(f"stokes_float_{view}")
    return load_gt_stokes(data / (exact or paths[f"stokes_{view}"]))


def _stored_guides(data: Path, paths: dict[str, str], view: str) -> Any:
    """The render's OIDN guides of one view, or None (logged) when the dataset does not store them."""
    from polarwater_simulator.render import Guides

    path = data / paths[f"guides_{view}"]
    if not path.is_file():
        logger.warning("%s: no stored guides; OIDN runs without albedo and normal", path)
        return None
    stored = np.load(path).astype(np.float32)
    return Guides(stored[..., :3], stored[..., 3:])


def _table1_config(sizes: Sizes, name: str) -> Any:
    if sizes.table1 is None:
        raise ValueError("this size runs no Table I")
    return _with(table1.sequence_config("on_road", sizes.table1), _world(name))


def _score_table1(data: Path, seeds: int) -> dict[str, Any]:
    cache = geometry_cache(data)  # both feature sets, every seed
    return {
        name: _metrics(train_and_score_seeds(data, "on_road", features, seeds, temporal=True, cache=cache))
        for name, features in (("without_azimuth", WITHOUT_AZIMUTH), ("with_azimuth", WITH_AZIMUTH))
    }


METRICS = ("accuracy", "recall", "precision", "f1")


def _metrics(report: dict[str, Any]) -> dict[str, Any]:
    """The seed means of the metrics, single frame and temporal, each with its standard error (``se``)."""
    se = report["seed_se"]
    out: dict[str, Any] = {k: report[k] for k in METRICS}
    out["se"] = {k: se[k] for k in METRICS}
    if "temporal" in report:
        out["temporal"] = {k: report["temporal"][k] for k in METRICS}
        out["temporal"]["se"] = {k: se["temporal"][k] for k in METRICS}
    return out


def _range_curve(train_dir: Path, test_dir: Path, seeds: int) -> dict[str, Any]:
    report = train_and_score_seeds(
        train_dir, "on_road", WITH_AZIMUTH, seeds, test_data=test_dir, test_seq="range"
    )
    bins = [
        {**b, "detection_rate_se": e["detection_rate"]}
        for b, e in zip(report["per_distance"], report["seed_se"]["per_distance"], strict=True)
    ]
    return {
        "per_distance": bins,
        "recall": report["recall"],
        "precision": report["precision"],
        "seeds": seeds,
    }


def run_realism(
    out: str | Path, variant: str, size: str = "reduced", progress: bool = True
) -> dict[str, Any]:
    """Render both sky models, record both films, score Table I and the range curve (``realism.json``)."""
    if size not in SIZES:
        raise ValueError(f"unknown size {size!r}; choose one of {', '.join(SIZES)}")
    out = Path(out)
    sizes = SIZES[size]
    condition = dict(range_study.BASE, vary="base")
    rows: dict[str, Any] = {}
    curves: dict[str, Any] = {}
    for model in tqdm(VARIANTS, desc="realism", unit="world", disable=not progress):
        sky = _world(model)
        data = (
            None
            if sizes.table1 is None
            else render(_table1_config(sizes, model), out / model / "table1", variant, progress)
        )
        train_cfg = range_study.training_scene(sizes.range_preset, condition, sizes.range_train_frames)
        test_cfg = range_study.range_scene(sizes.range_preset, condition, sizes.range_frames)
        train_dir = render(_with(train_cfg, sky), out / model / "range_train", variant, progress)
        test_dir = render(_with(test_cfg, sky), out / model / "range", variant, progress)
        for film in FILMS if model in SKY_MODELS else FILMS[:1]:
            key = f"{model}/{film}"
            if film == "lens_plane":
                t1, tr, te = data, train_dir, test_dir
            else:
                t1 = (
                    None if data is None else recapture(data, out / model / "table1_per_ray", film, "on_road")
                )
                tr = recapture(train_dir, out / model / "range_train_per_ray", film, "on_road")
                te = recapture(test_dir, out / model / "range_per_ray", film, "range")
            if t1 is not None:
                rows[key] = _score_table1(t1, sizes.seeds)
            curves[key] = _range_curve(tr, te, sizes.seeds)
    result = {
        "size": size,
        "table1_preset": None if sizes.table1 is None else describe(sizes.table1),
        "table1_frames": None
        if sizes.table1 is None
        else list(table1.split_sizes("on_road", sizes.table1.frame_scale)),
        "range_preset": describe(sizes.range_preset),
        "range_frames": sizes.range_frames,
        "range_train_frames": sizes.range_train_frames,
        "seeds": sizes.seeds,
        "variant": variant,
        "table1": rows,
        "range": curves,
        "findings": findings(rows, curves),
    }
    ensure_folder(out)
    write_json(out / "realism.json", result, sort_keys=False, allow_nan=True)
    return result


RECAPTURE_RENDER = {"render": {"stokes_precision": "float", "guides": True}}
"""What :func:`recapture` reads to reproduce the generator's images: float32 Stokes and OIDN's guides."""


def _world(model: str) -> dict[str, Any]:
    """A world's scene overrides; those recorded through both films keep what recapture reads."""
    return merge(VARIANTS[model], RECAPTURE_RENDER) if model in SKY_MODELS else VARIANTS[model]


def _with(config: Any, overrides: dict[str, Any]) -> Any:
    from polarwater_simulator.scene_config import parse_scene

    return parse_scene(merge(config.model_dump(mode="json"), overrides))


def _diff(a: float | None, b: float | None, se_a: float | None = None, se_b: float | None = None) -> str:
    """``b - a``, with its standard error (both means' in quadrature) where both are known, rounded to it.

    >>> _diff(0.90, 0.93), _diff(0.90, 0.93, 0.003, 0.004), _diff(None, 0.9)
    ('+0.030', '+0.030 +- 0.005', 'n/a')
    """
    if a is None or b is None:
        return "n/a"
    if se_a is None or se_b is None:
        return f"{b - a:+.3f}"
    return round_to_uncertainty(b - a, math.hypot(se_a, se_b), sign=True)


CHANGES = {
    "sky rayleigh -> cie_clear (lens-plane film)": ("rayleigh/lens_plane", "cie_clear/lens_plane"),
    "film per_ray -> lens_plane (CIE sky)": ("cie_clear/per_ray", "cie_clear/lens_plane"),
    "film per_ray -> lens_plane (Rayleigh sky)": ("rayleigh/per_ray", "rayleigh/lens_plane"),
    "sky polarization eq 1 -> Berry (CIE sky)": ("cie_clear/lens_plane", "cie_clear_berry/lens_plane"),
    f"another random world (scene seed {OTHER_WORLD_SEED}; CIE sky)": (
        "cie_clear/lens_plane",
        "cie_clear_other_world/lens_plane",
    ),
}
"""Each change the findings measure: its label -> the (world/film) keys before and after."""


def findings(rows: dict[str, Any], curves: dict[str, Any]) -> list[str]:
    """List how Table I and the range curve move with the sky model and with the film frame.

    Each move is a difference of seed means with its standard error (the training seeds' scatter only:
    the worlds share their frames' randomness but for the change itself).
    """
    notes = []
    for label, (a, b) in CHANGES.items():
        if a in rows and b in rows:
            cells = []
            for fs in ("without_azimuth", "with_azimuth"):
                x, y = rows[a][fs], rows[b][fs]
                for metric in ("accuracy", "recall", "precision"):
                    errors = ((x.get("se") or {}).get(metric), (y.get("se") or {}).get(metric))
                    cells.append(f"{fs} {metric} {_diff(x[metric], y[metric], *errors)}")
            notes.append(f"Table I, {label}: " + ", ".join(cells))
        if a not in curves or b not in curves:
            continue
        bins = [
            f"{x['min_m']:g}-{x['max_m']:g} m "
            + _diff(
                x["detection_rate"],
                y["detection_rate"],
                x.get("detection_rate_se"),
                y.get("detection_rate_se"),
            )
            for x, y in zip(curves[a]["per_distance"], curves[b]["per_distance"], strict=True)
        ]
        notes.append(f"range curve, {label}: " + ", ".join(bins))
    return notes


def format_realism(result: dict[str, Any]) -> str:
    """Format Table I cells and the range curves per (sky, film), then the findings."""
    t1 = result["table1_preset"]
    lines = (
        [
            f"Table I on_road ({t1['width']}x{t1['height']}, {t1['spp']} spp, {result['table1_frames'][0]} "
            f"train / {result['table1_frames'][1]} test) - cells are without/with azimuth",
            f"{'world/film':<34}{'Accuracy':>14}{'Recall':>14}{'Precision':>14}",
        ]
        if t1
        else ["Table I: not run at this size"]
    )
    for key, row in result["table1"].items():
        cells = "".join(
            f"{_pair(row['without_azimuth'][m])}/{_pair(row['with_azimuth'][m])}".rjust(14)
            for m in ("accuracy", "recall", "precision")
        )
        lines.append(f"{key:<34}{cells}")
    p = result["range_preset"]
    lines += [
        "",
        f"Range curve, base condition ({p['width']}x{p['height']}, {p['spp']} spp) - detection rate",
    ]
    for key, curve in result["range"].items():
        bins = ", ".join(
            f"{b['min_m']:g}-{b['max_m']:g} m: {_pair(b['detection_rate'])}" for b in curve["per_distance"]
        )
        lines.append(f"{key:<34}{bins}")
    return "\n".join([*lines, "", *result["findings"]])


def _pair(value: float | None) -> str:
    return "n/a" if value is None else f"{value:.3f}"


def plot_sky_models(path: Path, sun_zenith_deg: float = 40.0) -> Path:
    """Figure: radiance against elevation for both sky models, and DoP maps of both polarization patterns."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from polarwater_simulator import sky, sky_polarization

    zs = np.radians(sun_zenith_deg)
    sun = np.array([np.sin(zs), 0.0, np.cos(zs)])
    elevation = np.linspace(0.5, 90.0, 300)
    fig, axes = plt.subplots(1, 3, figsize=(14, 4.2))
    for model, style in (("rayleigh", "--"), ("cie_clear", "-")):
        for azimuth, colour in ((90.0, "tab:blue"), (180.0, "tab:orange")):
            t, p = np.radians(90.0 - elevation), np.radians(azimuth)
            d = np.stack([np.sin(t) * np.cos(p), np.sin(t) * np.sin(p), np.cos(t)], -1)
            radiance = sky.sky_radiance(d[:, 2], d @ sun, sun[2], 550.0, model=model)
            axes[0].plot(
                elevation, radiance, style, color=colour, label=f"{model}, {azimuth:g} deg from the sun"
            )
    axes[0].axvspan(1.0, 3.0, color="grey", alpha=0.2, label="mirrored by puddles 35-100 m away")
    axes[0].set(xlabel="elevation [deg]", ylabel="radiance / zenith radiance (550 nm)", yscale="log")
    axes[0].set_title(f"sky radiance, sun zenith {sun_zenith_deg:g} deg")
    axes[0].legend(fontsize=7)
    x, y = np.meshgrid(np.linspace(-1, 1, 241), np.linspace(-1, 1, 241))
    inside = x**2 + y**2 < 1
    d = np.stack([x, y, np.sqrt(np.clip(1 - x**2 - y**2, 0, 1))], -1)  # orthographic view of the sky
    for ax, model in zip(axes[1:], sky_polarization.POLARIZATION_MODELS, strict=True):
        dop = sky_polarization.sky_polarization(d, sun, 0.8, model)[0]
        image = ax.imshow(
            np.where(inside, dop, np.nan), origin="lower", extent=(-1, 1, -1, 1), vmin=0, vmax=0.8
        )
        for name, p in sky_polarization.neutral_points(sun).items():
            if model == "berry" and p[2] > 0:
                ax.plot(p[0], p[1], "w+", ms=10)
                ax.annotate(
                    name, (p[0], p[1]), color="w", fontsize=8, xytext=(4, 4), textcoords="offset points"
                )
        ax.plot(sun[0], sun[1], "y*", ms=12)
        ax.set_title(f"DoP, '{model}' (zenith at the centre)", fontsize=10)
        ax.set_axis_off()
    fig.colorbar(image, ax=axes[1:], shrink=0.8, label="degree of linear polarization")
    write_figure(path, fig, dpi=110, bbox_inches="tight")
    plt.close(fig)
    return path


def surface_statistics(
    config: Any, frame: int, stokes_left: np.ndarray, image: np.ndarray, water: np.ndarray
) -> dict[str, dict[str, float]]:
    """What the detector's inputs look like on water, each confuser kind and the dry road, in one frame.

    ``stokes_left`` (H, W, 3, 3) is the left view's Stokes truth, ``image`` the
    recorded side-by-side RGB frame (H, 2W, 3), ``water`` the water mask (H, W).
    Confuser patches are found by projecting their outlines into the left view;
    the dry road is the road area below the horizon that is neither. Returns,
    per surface: pixel count, the DoLP of its mean Stokes vector, the mean left
    value and the mean right/left ratio (the polarization contrast the
    detector's right-view features carry).
    """
    import cv2
    from polarwater_simulator.world import build_world

    world = build_world(config)
    left_cam = world.cameras(frame)[0]
    h, w = water.shape
    labels = np.zeros((h, w), np.uint8)  # 0 unlabelled, 1 water, 2.. patch kinds, 9 road
    kinds = ("wet", "stain", "paint")
    for patch in world.patches:
        outline = np.column_stack([patch.outline + np.asarray(patch.centre), np.zeros(len(patch.outline))])
        uv, depth = left_cam.project(outline)
        if np.all(depth > 0.5):
            cv2.fillPoly(labels, [np.round(uv).astype(np.int32)], 2 + kinds.index(patch.kind))
    half = config.ground.road_width_m / 2
    rays = left_cam.pixel_rays()
    t = -left_cam.position[2] / np.minimum(rays[..., 2], -1e-9)
    ground = left_cam.position + t[..., None] * rays
    road = (rays[..., 2] < -0.01) & (np.abs(ground[..., 1]) < half - 0.3) & (labels == 0)
    labels[road] = 9
    labels[water > 0] = 1
    s = stokes_left.mean(axis=-1)
    grey = image.astype(float).mean(axis=-1)
    left, right = grey[:, :w], grey[:, w:]
    out = {}
    for name, value in (("water", 1), *((k, 2 + i) for i, k in enumerate(kinds)), ("dry road", 9)):
        region = labels == value
        if region.sum() < 20:
            continue
        mean = s[region].mean(axis=0)
        out[name] = {
            "pixels": int(region.sum()),
            "dolp": float(np.hypot(mean[1], mean[2]) / max(mean[0], 1e-12)),
            "left_value": float(left[region].mean()),
            "right_over_left": float(right[region].mean() / max(left[region].mean(), 1e-9)),
        }
    return out
