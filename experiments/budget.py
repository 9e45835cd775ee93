"""The render budget, chosen by measurement: error, stereo and detector quality, and time against spp.

One fixed on-road drive (puddles near and far) is rendered once per frame
and view as a chain of independent renders of 1, 1, 2, 4, ... spp, whose
running means are the 1, 2, 4, ..., 64 spp images (an average of
independent estimates is an estimate at the summed sample count). Each
budget is then recorded twice, raw and denoised by OIDN with its albedo and
normal guides (denoising is post-processing, so nothing is rendered twice),
and written as its own dataset. Against a reference rendered at
``reference_spp`` on a band of rows (the road from about 5 to 25 m ahead):

* per-pixel RMS error of the images behind the horizontal and the vertical
  polarizer (relative to the reference's mean), and of the polarizers'
  contrast ``(H - V) / (H + V)``, on water and on road pixels;
* RMS error of DoLP and AoLP from the raw Stokes images;
* the mean water contrast with and without denoising (does OIDN wash out the
  H/V difference?);
* SGBM's disparity error against the ground truth on road pixels;
* the detector's metrics (train and test split of the drive), against the
  reference's: each the mean over ``detector_seeds`` trainings that differ in
  their pixel samples and mixture starts, with its standard error (one
  training's precision scatters by 0.02-0.03 on these 6 test frames, more than
  the tolerance);
* seconds per stereo pair (render time fitted as ``a + b spp`` per view over
  every render of the chain, plus the measured guides, denoiser, sensor
  model, ground-truth and write times).

The detector's reference is the chain's largest budget (256 spp over the
whole frame in the full plan), raw or denoised, whichever is closer to the
band reference; ``budget.json`` says which.

The default budget is the cheapest whose detector metrics are all within
``DETECTOR_TOLERANCE`` of the reference's and whose water contrast error is
at most ``WATER_DOLP_TOLERANCE``. ``max_depth`` is measured on the reference
band of the first frame's left view: energy reaching the camera at 3, 4, 6
and 8 bounces against 16, and the render time.

Every stage writes its results as it goes, so an interrupted run resumes and
a partial run can be reported.
"""

from __future__ import annotations

import json
import logging
import time
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import cv2
import numpy as np
from polarwater_detector import fileio, layout
from polarwater_detector.errors import TrainingDataError
from polarwater_detector.intrinsics import zed_focal_px
from polarwater_experiments.runs import WITH_AZIMUTH, scene, seed_means, train_and_score
from polarwater_experiments.tables import Column, Table
from polarwater_simulator import sensor_model
from polarwater_simulator.camera import PinholeCamera, look_at
from polarwater_simulator.capture import CaptureSettings, polarizer_image, record
from polarwater_simulator.dataset import write_json, write_sequence_files
from polarwater_simulator.frame_writer import frame_layers, write_frame
from polarwater_simulator.groundtruth import first_hits, ground_truth, shape_ids
from polarwater_simulator.pipeline import SequenceRenderer, frame_meta, view_seeds
from polarwater_simulator.ray_cache import film_angles
from polarwater_simulator.render import (
    Guides,
    render_guides,
    render_stokes,
    split_stokes,
    stokes_integrator,
)
from polarwater_simulator.scene_config import RenderConfig, SceneConfig
from polarwater_simulator.world import stream

log = logging.getLogger(__name__)

DETECTOR_TOLERANCE = 0.01
WATER_DOLP_TOLERANCE = 0.02
DETECTOR_METRICS = ("accuracy", "recall", "precision")
REGIONS = ("water", "road")
AOLP_MIN_DOLP = 0.05  # AoLP errors only where the reference's DoLP is at least this
SGBM_BAD_PX = 1.0
DENOISE_MARGIN_PX = 24  # rows around the band denoised with it, for the left view's V image
SEQ = "budget"
SPOTS = (  # near and far puddles, on and beside the car's path
    {"distance_m": 7.0, "lateral_m": 0.4, "diameter_m": 2.5},
    {"distance_m": 13.0, "lateral_m": -1.3, "diameter_m": 3.0},
    {"distance_m": 21.0, "lateral_m": 1.0, "diameter_m": 3.5},
    {"distance_m": 34.0, "lateral_m": -0.5, "diameter_m": 4.0},
)


@dataclass(frozen=True)
class BudgetPlan:
    """Size of a budget run."""

    name: str
    width: int
    height: int
    frames: int
    spps: tuple[int, ...]
    reference_spp: int
    band: tuple[float, float]  # rows [top, bottom) of the reference, as fractions of the height
    depths: tuple[int, ...]  # max_depth values; the last is the reference
    depth_spp: int
    detector_seeds: int  # training seeds per budget: the detector's metrics are their means


PLANS = {
    "quick": BudgetPlan("quick", 320, 180, 4, (1, 4), 8, (0.47, 0.70), (3, 8), 1, 2),
    # The chain ends at 256 spp over the whole frame: the detector's reference. The pixel errors are
    # measured against an independent 1024-spp band, whose own noise is then 1/4 of the 256-spp
    # chain's and 1/16 of its variance, so it inflates a 64-spp error by about 3 %.
    # One training seed's precision scatters by 0.018-0.03 (SD over 8 seeds, measured on the 16, 64
    # and 256-spp budgets), so the detector is trained 32 times per budget: the mean's standard error
    # is then about 0.005, and a gap's about 0.007, under the 0.01 tolerance.
    "full": BudgetPlan(
        "full", 1280, 720, 12, (1, 2, 4, 8, 16, 32, 64, 256), 1024, (0.47, 0.70), (3, 4, 6, 8, 16), 8, 32
    ),
}


def budget_scene(plan: BudgetPlan, spp: int | None = None, denoise: bool = True) -> SceneConfig:
    """Describe the fixed on-road drive of the experiment, at ``spp`` (the largest budget by default)."""
    return scene(
        "on_road",
        {
            "name": SEQ,
            "camera": {
                "width": plan.width,
                "height": plan.height,
                "focal_px": zed_focal_px(plan.width),
            },
            "drive": {"frames": plan.frames, "test_fraction": 0.5},
            "puddles": {"spots": [dict(s) for s in SPOTS]},
            # compact layout: frames 0..N-1 listed, no loader history (no temporal filter here)
            "render": {"spp": spp or max(plan.spps), "denoise": denoise, "layout": "compact"},
        },
    )


def variant_name(spp: int, denoise: bool) -> str:
    """Folder name of one budget's dataset.

    >>> variant_name(8, True)
    'spp008_oidn'
    """
    return f"spp{spp:03d}_{'oidn' if denoise else 'raw'}"


def increments(spps: tuple[int, ...]) -> list[int]:
    """Sample counts of the chain of renders whose running sums are ``spps``.

    >>> increments((1, 2, 4, 8))
    [1, 1, 2, 4]
    """
    counts, total = [], 0
    for spp in spps:
        if spp <= total:
            raise ValueError(f"budgets must increase, got {spps}")
        counts.append(spp - total)
        total = spp
    return counts


def band_rows(plan: BudgetPlan) -> tuple[int, int]:
    """First and last-plus-one row of the reference band."""
    top, bottom = (int(round(f * plan.height)) for f in plan.band)
    return top, bottom


def luminance(image: np.ndarray) -> np.ndarray:
    """Mean over the last (RGB) axis."""
    return np.asarray(image, dtype=np.float64).mean(axis=-1)


def contrast(h: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Return the films' contrast ``(H - V) / (H + V)`` of luminance images: the DoLP of horizontal light.

    >>> float(contrast(np.array([3.0]), np.array([1.0]))[0])
    0.5
    """
    total = h + v
    return np.where(total > 0, (h - v) / np.where(total > 0, total, 1.0), 0.0)


def dolp_aolp(stokes: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """DoLP [-] and AoLP [rad] of the luminance of Stokes images (..., 4, 3)."""
    s0, s1, s2 = (luminance(stokes[..., k, :]) for k in range(3))
    dolp = np.hypot(s1, s2) / np.where(s0 > 0, s0, 1.0)
    return dolp, 0.5 * np.arctan2(s2, s1)


def _sse(error: np.ndarray, masks: dict[str, np.ndarray]) -> dict[str, list[float]]:
    """Sum of squares and count of ``error`` in each region."""
    return {name: [float(np.sum(error[m] ** 2)), int(m.sum())] for name, m in masks.items()}


class BudgetRun:
    """One budget run in ``out``: the loaded scene, the plan and the per-frame measurements."""

    def __init__(self, out: Path, plan: BudgetPlan, mi: Any, variant: str) -> None:
        self.out, self.plan, self.mi, self.variant = out, plan, mi, variant
        self.config = budget_scene(plan)
        self.renderer = SequenceRenderer.create(self.config, mi)
        self.world, self.scene = self.renderer.world, self.renderer.scene
        self.ids = shape_ids(self.scene)
        cam, quality = self.config.camera, self.config.render.denoise_quality
        self.settings = {
            dn: CaptureSettings.of(cam, dn, self.renderer.light, quality) for dn in (False, True)
        }
        top, bottom = band_rows(plan)
        camera = self.world.cameras(0)[0]
        entries = _band_scene(mi, self.renderer, camera, top, bottom)
        self.reference_scene = mi.load_dict(entries)
        self.reference_params = mi.traverse(self.reference_scene)
        for spp in plan.spps:
            for dn in (False, True):
                data = self.data_dir(spp, dn)
                data.mkdir(parents=True, exist_ok=True)
                write_sequence_files(budget_scene(plan, spp, dn), data)

    def data_dir(self, spp: int, denoise: bool) -> Path:
        """Dataset folder of one budget."""
        return self.out / "data" / variant_name(spp, denoise)

    def frame_file(self, frame: int) -> Path:
        """Measurements of one frame."""
        return self.out / "frames" / f"{frame:03d}.json"

    def frame_complete(self, frame: int) -> bool:
        """Whether the frame's measurements and every budget's files exist."""
        return self.frame_file(frame).is_file() and all(
            frame_done(self.data_dir(spp, dn), SEQ, frame) for spp in self.plan.spps for dn in (False, True)
        )

    def move_reference(self, camera: PinholeCamera) -> None:
        """Put the band scene's sensor at ``camera``'s pose."""
        position = np.asarray(camera.position, dtype=float)
        self.reference_params["sensor.to_world"] = look_at(position, position + camera.forward(), camera.up())
        self.reference_params.update()

    def reference_band(
        self, camera: PinholeCamera, frame: int, spp: int | None = None, seed: int = 0
    ) -> np.ndarray:
        """Stokes images of the left view's band at the reference spp (independent seeds)."""
        self.move_reference(camera)
        return render_stokes(
            self.reference_scene, spp=spp or self.plan.reference_spp, seed=7_000_003 + frame + seed
        )

    def band_contrast(self, stokes: np.ndarray, camera: PinholeCamera) -> np.ndarray:
        """The films' contrast (H - V) / (H + V) of the left view's band, as the detector's images hold it."""
        top, bottom = band_rows(self.plan)
        h, v = (
            luminance(polarizer_image(stokes, film_angles(camera, angle)[top:bottom], self.settings[False]))
            for angle in (sensor_model.LEFT_POLARIZER_DEG, sensor_model.RIGHT_POLARIZER_DEG)
        )
        return contrast(h, v)

    def measure_reference_noise(self, frame: int) -> dict[str, Any]:
        """The band reference's own noise in one frame, measured directly.

        Two more band renders at ``reference_spp / NOISE_SPLIT`` spp with seeds of their own: the mean
        squared difference of their contrasts is twice the variance at that spp, and the 1/spp law
        (which holds from 64 spp on: ``budget.json`` shows it) scales it to the reference's.
        """
        camera = self.world.cameras(frame)[0]
        gt = ground_truth(self.scene, camera, self.config.camera.baseline_m, self.renderer.water_ids)
        ids, _ = first_hits(self.scene, camera)
        top, bottom = band_rows(self.plan)
        road = (ids == self.ids["road"]) & (gt.instance == 0)
        masks = {"water": gt.instance[top:bottom] > 0, "road": road[top:bottom]}
        spp = max(1, self.plan.reference_spp // NOISE_SPLIT)
        a, b = (
            self.band_contrast(self.reference_band(camera, frame, spp, seed=1_000 * (k + 1)), camera)
            for k in range(2)
        )
        return {"frame": frame, "spp": spp, "difference_sse": _sse(a - b, masks)}

    def measure_frame(self, frame: int) -> dict[str, Any]:
        """Render, record, write and score every budget of one frame."""
        plan, mi = self.plan, self.mi
        cameras = self.world.cameras(frame)
        timing: dict[str, list[float]] = {"render": [], "render_spp": [], "guides": [], "denoise": []}
        timing.update(record=[], ground_truth=[], write=[], reference=[], sgbm=[])
        top, bottom = band_rows(plan)
        start = time.perf_counter()
        reference = self.reference_band(cameras[0], frame)
        timing["reference"].append(time.perf_counter() - start)
        start = time.perf_counter()
        gt = ground_truth(self.scene, cameras[0], self.config.camera.baseline_m, self.renderer.water_ids)
        timing["ground_truth"].append(time.perf_counter() - start)
        ids, _ = first_hits(self.scene, cameras[0])
        road = (ids == self.ids["road"]) & (gt.instance == 0)
        masks = {"water": gt.instance[top:bottom] > 0, "road": road[top:bottom]}
        films = {  # (camera, film): per-pixel film angles [deg]
            (view, film): film_angles(cameras[view], angle)
            for view in (0, 1)
            for film, angle in (
                ("h", sensor_model.LEFT_POLARIZER_DEG),
                ("v", sensor_model.RIGHT_POLARIZER_DEG),
            )
        }
        ref_h, ref_v = (
            luminance(polarizer_image(reference, films[0, f][top:bottom], self.settings[False]))
            for f in ("h", "v")
        )
        ref_contrast = contrast(ref_h, ref_v)
        ref_dolp, ref_aolp = dolp_aolp(reference)
        recorded: dict[tuple[int, bool], list[np.ndarray]] = {}
        pixel: dict[str, Any] = {}
        seeds = view_seeds(self.config.seed, frame)
        for view, (camera, seed) in enumerate(zip(cameras, seeds, strict=True)):
            self.renderer.pose.move(camera)
            t0 = time.perf_counter()
            guides = render_guides(self.scene, self.renderer.pose.guide_integrator, seed=seed)
            timing["guides"].append(time.perf_counter() - t0)
            total = None
            for k, (spp, step) in enumerate(zip(plan.spps, increments(plan.spps), strict=True)):
                t0 = time.perf_counter()
                image = np.array(mi.render(self.scene, spp=step, seed=mi.UInt32(seed * 64 + k)))
                timing["render"].append(time.perf_counter() - t0)
                timing["render_spp"].append(step)
                part = split_stokes(image).astype(np.float64) * step
                total = part if total is None else total + part
                stokes = total / spp
                angle = films[view, "h" if view == 0 else "v"]
                for dn in (False, True):
                    t0 = time.perf_counter()
                    linear = polarizer_image(stokes, angle, self.settings[dn], guides)
                    if dn:
                        timing["denoise"].append(time.perf_counter() - t0)
                    t0 = time.perf_counter()
                    rgb = record(linear, self.settings[dn], stream(self.config.seed, "noise", frame))
                    timing["record"].append(time.perf_counter() - t0)
                    recorded.setdefault((spp, dn), []).append(rgb)
                    if view == 0:
                        key = variant_name(spp, dn)
                        pixel[key] = self._pixel_errors(
                            stokes, linear, films[0, "v"], guides, dn, masks, (ref_h, ref_v, ref_contrast)
                        )
                        if not dn:
                            pixel[key].update(_stokes_errors(stokes[top:bottom], ref_dolp, ref_aolp, masks))
        frame_json: dict[str, Any] = {"frame": frame, "pixels": pixel, "sgbm": {}}
        frame_json["reference"] = {"water_contrast_mean": _mean(ref_contrast, masks["water"])}
        for (spp, dn), views in recorded.items():
            config = budget_scene(plan, spp, dn)
            layers = frame_layers(np.concatenate(views, axis=1), None, gt)  # Stokes: 66 MB a frame
            exposure = self.settings[dn].exposure
            light = self.renderer.light
            meta = frame_meta(
                config, self.world, frame, gt.instance, light, exposure, self.variant, set(layers)
            )
            out = self.data_dir(spp, dn)
            timing["write"].append(write_frame(out, SEQ, frame, layers, meta, config.sequence.image_format))
            t0 = time.perf_counter()
            frame_json["sgbm"][variant_name(spp, dn)] = _sgbm_errors(views, gt.disparity, road)
            timing["sgbm"].append(time.perf_counter() - t0)
        frame_json["timing"] = timing
        write_json(self.frame_file(frame), frame_json)
        return frame_json

    def _pixel_errors(
        self,
        stokes: np.ndarray,
        linear_h: np.ndarray,
        v_film: np.ndarray,
        guides: Guides,
        denoise: bool,
        masks: dict[str, np.ndarray],
        reference: tuple[np.ndarray, np.ndarray, np.ndarray],
    ) -> dict[str, Any]:
        """Errors of the left view's H and V images and their contrast on the band."""
        top, bottom = band_rows(self.plan)
        lo, hi = max(0, top - DENOISE_MARGIN_PX), min(self.plan.height, bottom + DENOISE_MARGIN_PX)
        crop = Guides(guides.albedo[lo:hi], guides.normal[lo:hi])
        v = polarizer_image(stokes[lo:hi], v_film[lo:hi], self.settings[denoise], crop)
        h_band, v_band = luminance(linear_h[top:bottom]), luminance(v[top - lo : bottom - lo])
        ref_h, ref_v, ref_contrast = reference
        c = contrast(h_band, v_band)
        out: dict[str, Any] = {
            "h_sse": _sse(h_band - ref_h, masks),
            "v_sse": _sse(v_band - ref_v, masks),
            "contrast_sse": _sse(c - ref_contrast, masks),
            "ref_h_sum": {k: float(ref_h[m].sum()) for k, m in masks.items()},
            "ref_v_sum": {k: float(ref_v[m].sum()) for k, m in masks.items()},
            "water_contrast_mean": _mean(c, masks["water"]),
        }
        return out


def _mean(values: np.ndarray, mask: np.ndarray) -> float | None:
    return float(values[mask].mean()) if mask.any() else None


def _stokes_errors(
    stokes: np.ndarray, ref_dolp: np.ndarray, ref_aolp: np.ndarray, masks: dict[str, np.ndarray]
) -> dict[str, Any]:
    dolp, aolp = dolp_aolp(stokes)
    wrapped = (aolp - ref_aolp + np.pi / 2) % np.pi - np.pi / 2
    polarized = {k: m & (ref_dolp >= AOLP_MIN_DOLP) for k, m in masks.items()}
    return {"dolp_sse": _sse(dolp - ref_dolp, masks), "aolp_sse": _sse(np.degrees(wrapped), polarized)}


def _sgbm_errors(views: list[np.ndarray], truth: np.ndarray, road: np.ndarray) -> dict[str, float]:
    from polarwater_detector.stereo import StereoConfig, compute_disparity

    left, right = (cv2.cvtColor(v, cv2.COLOR_RGB2BGR) for v in views)
    disparity = compute_disparity(left, right, StereoConfig())  # the detector's own SGBM settings
    valid = road & (truth > 0)
    matched = valid & np.isfinite(disparity)
    error = np.abs(disparity[matched] - truth[matched])
    return {
        "road_px": int(valid.sum()),
        "matched": int(matched.sum()),
        "abs_sum": float(error.sum()),
        "bad": int((error > SGBM_BAD_PX).sum()),
    }


def _band_scene(mi: Any, renderer: SequenceRenderer, camera: PinholeCamera, top: int, bottom: int) -> Any:
    from polarwater_simulator import builder

    entries = builder.scene_dict(mi, renderer.world, camera, renderer.light)
    film = entries["sensor"]["film"]
    film.update(crop_offset_x=0, crop_offset_y=top, crop_width=film["width"], crop_height=bottom - top)
    return entries


def measure_depth(run: BudgetRun) -> dict[str, Any]:
    """Energy reaching the camera and render time at each ``max_depth`` (band of frame 0's left view)."""
    plan, mi = run.plan, run.mi
    camera = run.world.cameras(0)[0]
    run.move_reference(camera)
    gt = ground_truth(run.scene, camera, run.config.camera.baseline_m, run.renderer.water_ids)
    ids, _ = first_hits(run.scene, camera)
    top, bottom = band_rows(plan)
    road = (ids == run.ids["road"]) & (gt.instance == 0)
    masks = {"water": gt.instance[top:bottom] > 0, "road": road[top:bottom]}
    measured: list[tuple[int, float, float, dict[str, float]]] = []
    for depth in plan.depths:
        integrator = mi.load_dict(stokes_integrator(depth, volumetric=True))
        np.array(mi.render(run.reference_scene, spp=1, integrator=integrator))  # compile
        t0, cpu0 = time.perf_counter(), time.process_time()
        image = split_stokes(
            np.array(mi.render(run.reference_scene, spp=plan.depth_spp, seed=11, integrator=integrator))
        )
        seconds, cpu = time.perf_counter() - t0, time.process_time() - cpu0
        s0 = luminance(image[:, :, 0])
        means = {"all": float(s0.mean()), **{k: float(s0[m].mean()) for k, m in masks.items()}}
        measured.append((depth, seconds, cpu, means))
    _, deepest_s, deepest_cpu, deepest = measured[-1]
    rows = [
        {
            "max_depth": depth,
            "seconds": seconds,
            "cpu_s": cpu,
            "mean_s0": means,
            "energy_lost": {k: 1.0 - means[k] / deepest[k] for k in deepest},
            "time_saved": 1.0 - seconds / deepest_s,
            "cpu_saved": 1.0 - cpu / deepest_cpu,  # CPU time: less sensitive to the machine's load
        }
        for depth, seconds, cpu, means in measured
    ]
    return {"spp": plan.depth_spp, "reference_depth": plan.depths[-1], "rows": rows}


def _rms(frames: list[dict[str, Any]], key: str, variant: str, region: str) -> float | None:
    sse = sum(f["pixels"][variant][key][region][0] for f in frames if key in f["pixels"][variant])
    count = sum(f["pixels"][variant][key][region][1] for f in frames if key in f["pixels"][variant])
    return float(np.sqrt(sse / count)) if count else None


def summarize(out: Path, plan: BudgetPlan) -> dict[str, Any]:
    """Combine the per-frame files, timings and detector scores into ``budget.json``."""
    frames = [json.loads(p.read_text()) for p in sorted((out / "frames").glob("*.json"))]
    if not frames:
        raise ValueError(f"{out}: no measured frames yet")
    fit = _render_fit(frames)
    stage = {
        k: float(np.median([t for f in frames for t in f["timing"][k]]))
        for k in ("guides", "denoise", "record", "ground_truth", "write")
    }
    rows = []
    for spp in plan.spps:
        for dn in (False, True):
            name = variant_name(spp, dn)
            row: dict[str, Any] = {"variant": name, "spp": spp, "denoise": dn}
            for key, label in (("h_sse", "h"), ("v_sse", "v"), ("contrast_sse", "contrast")):
                row[f"{label}_rms"] = {r: _rms(frames, key, name, r) for r in REGIONS}
            for label, ref_key in (("h", "ref_h_sum"), ("v", "ref_v_sum")):
                for r in REGIONS:
                    total = sum(f["pixels"][name][ref_key][r] for f in frames)
                    count = sum(f["pixels"][name][f"{label}_sse"][r][1] for f in frames)
                    rms = row[f"{label}_rms"][r]
                    row.setdefault(f"{label}_rel_rms", {})[r] = (
                        rms / (total / count) if rms and count else None
                    )
            raw = variant_name(spp, False)
            row["dolp_rms"] = {r: _rms(frames, "dolp_sse", raw, r) for r in REGIONS}
            row["aolp_rms_deg"] = {r: _rms(frames, "aolp_sse", raw, r) for r in REGIONS}
            water = [f["pixels"][name]["water_contrast_mean"] for f in frames]
            row["water_contrast_mean"] = _nanmean(water)
            s = [f["sgbm"][name] for f in frames]
            matched = sum(x["matched"] for x in s)
            row["sgbm_road"] = {
                "mae_px": sum(x["abs_sum"] for x in s) / matched if matched else None,
                "bad_fraction": sum(x["bad"] for x in s) / matched if matched else None,
                "matched_fraction": matched / max(sum(x["road_px"] for x in s), 1),
            }
            render = 2 * (fit["intercept_s"] + fit["per_spp_s"] * spp)
            extra = 2 * (stage["guides"] + stage["denoise"]) if dn else 0.0
            row["seconds_per_pair"] = (
                render + extra + 2 * stage["record"] + stage["ground_truth"] + stage["write"]
            )
            detector = out / "detector" / f"{name}.json"
            row["detector"] = json.loads(detector.read_text()) if detector.is_file() else None
            rows.append(row)
    measured = out / "reference_noise.json"
    direct = json.loads(measured.read_text()) if measured.is_file() else []
    noise = {r: reference_noise(rows, plan.reference_spp, r, direct) for r in REGIONS}
    for row in rows:
        row["contrast_rms_net"] = {r: net_rms(row["contrast_rms"][r], noise[r]) for r in REGIONS}
    reference_water = _nanmean([f["reference"]["water_contrast_mean"] for f in frames])
    result: dict[str, Any] = {
        "plan": asdict(plan),
        "frames_measured": [f["frame"] for f in frames],
        "band_rows": list(band_rows(plan)),
        "render_fit": fit,
        "stage_medians_s": stage,
        "reference": {
            "spp": plan.reference_spp,
            "water_contrast_mean": reference_water,
            "contrast_noise": noise,
        },
        "budgets": rows,
    }
    depth = out / "depth.json"
    result["max_depth"] = json.loads(depth.read_text()) if depth.is_file() else None
    result["detector_reference"] = detector_reference(rows)
    result["choice"] = choose_budget(rows, result["detector_reference"])
    write_json(out / "budget.json", result)
    return result


NOISE_SPLIT = 4  # the reference-noise renders take reference_spp / NOISE_SPLIT spp each
NOISE_FRAMES = 4  # frames whose reference noise is measured directly
NOISE_FIT_MIN_SPP = 32  # below this the raw contrast (a ratio) is not yet in its 1/spp regime (measured)


def fit_noise(spps: list[int], ms: list[float]) -> tuple[float, float]:
    """Fit ``ms = a / spp + c`` by least squares: per-sample variance ``a`` and floor ``c``.

    ``ms`` are mean squared errors of independent renders at ``spp`` against one reference; ``c``
    is the reference's own variance (what every measured error shares).

    >>> a, c = fit_noise([16, 64, 256], [0.5 / 16 + 0.001, 0.5 / 64 + 0.001, 0.5 / 256 + 0.001])
    >>> round(a, 6), round(c, 6)
    (0.5, 0.001)
    """
    design = np.stack([1.0 / np.asarray(spps, dtype=float), np.ones(len(spps))], axis=1)
    (a, c), *_ = np.linalg.lstsq(design, np.asarray(ms, dtype=float), rcond=None)
    return float(a), float(c)


def reference_noise(
    rows: list[dict[str, Any]], reference_spp: int, region: str, direct: list[dict[str, Any]] | None = None
) -> dict[str, Any]:
    """The band reference's own noise (RMS) in the films' contrast.

    The error of a budget against the reference is sqrt(var_budget + var_reference), since the two
    are rendered with independent seeds, so the reference's variance is subtracted
    (:func:`net_rms`). It is measured directly where ``direct`` holds
    :meth:`BudgetRun.measure_reference_noise` frames: ``measured_rms``, the floor used. Two
    cross-checks come from fitting the raw budgets' squared errors (spp >= :data:`NOISE_FIT_MIN_SPP`)
    to ``a / spp + c``: the fitted floor ``sqrt(c)`` and ``sqrt(a / reference_spp)``. Without a
    direct measurement the smaller of the two is the floor (it subtracts less).
    """
    raw = [
        (r["spp"], r["contrast_rms"][region] ** 2)
        for r in rows
        if not r["denoise"] and r["spp"] >= NOISE_FIT_MIN_SPP and r["contrast_rms"][region] is not None
    ]
    out: dict[str, Any] = {"fit_spps": [s for s, _ in raw], "fitted_rms": None, "law_rms": None}
    if len(raw) >= 3:
        a, c = fit_noise([s for s, _ in raw], [m for _, m in raw])
        out["fitted_rms"] = float(np.sqrt(max(c, 0.0)))
        out["law_rms"] = float(np.sqrt(max(a, 0.0) / reference_spp))
    out["measured_rms"] = None
    if direct:
        sse = sum(f["difference_sse"][region][0] for f in direct)
        count = sum(f["difference_sse"][region][1] for f in direct)
        spp = direct[0]["spp"]
        if count:
            out["measured_rms"] = float(np.sqrt(sse / count / 2.0 * spp / reference_spp))
            out["measured_frames"] = [f["frame"] for f in direct]
    candidates = [v for v in (out["fitted_rms"], out["law_rms"]) if v is not None]
    out["floor_rms"] = (
        out["measured_rms"] if out["measured_rms"] is not None else min(candidates, default=None)
    )
    return out


def net_rms(measured: float | None, noise: dict[str, Any]) -> float | None:
    """The error of a budget itself: ``sqrt(measured^2 - reference floor^2)`` (0 if negative).

    >>> net_rms(0.05, {"floor_rms": 0.03})
    0.04
    """
    if measured is None or noise.get("floor_rms") is None:
        return measured
    return round(float(np.sqrt(max(measured**2 - noise["floor_rms"] ** 2, 0.0))), 12)


def _nanmean(values: list[float | None]) -> float | None:
    present = [v for v in values if v is not None]
    return float(np.mean(present)) if present else None


def _render_fit(frames: list[dict[str, Any]]) -> dict[str, float]:
    """Least-squares ``seconds = a + b spp`` over every render of the chain (one view each)."""
    spp = np.array([s for f in frames for s in f["timing"]["render_spp"]], dtype=float)
    seconds = np.array([t for f in frames for t in f["timing"]["render"]], dtype=float)
    if np.unique(spp).size < 2:  # one chain step size: no intercept to fit
        return {
            "intercept_s": 0.0,
            "per_spp_s": float(np.sum(seconds) / np.sum(spp)),
            "renders": int(spp.size),
        }
    b, a = np.polyfit(spp, seconds, 1)
    return {"intercept_s": float(a), "per_spp_s": float(b), "renders": int(spp.size)}


def detector_reference(rows: list[dict[str, Any]]) -> dict[str, Any] | None:
    """Pick the detector's reference: the largest budget, raw or denoised, closest to the band reference."""
    largest = max(r["spp"] for r in rows)
    scored = [r for r in rows if r["spp"] == largest and r["detector"]]
    if not scored:
        return None

    def error(r: dict[str, Any]) -> float:
        return sum(r[f"{k}_rel_rms"][reg] or 0.0 for k in ("h", "v") for reg in REGIONS)

    best = min(scored, key=error)
    return {
        "variant": best["variant"],
        "why": f"{best['variant']} is the largest budget (full frame), raw or denoised, closest "
        "to the band reference",
        **{m: best["detector"][m] for m in DETECTOR_METRICS},
        "se": best["detector"].get("se"),
        "seeds": best["detector"].get("seeds", 1),
    }


def _water_error(row: dict[str, Any]) -> float | None:
    """A budget's water (H-V)/(H+V) RMS error, net of the reference's own noise where measured."""
    error: float | None = row.get("contrast_rms_net", row["contrast_rms"])["water"]
    return error


def _water_passes(row: dict[str, Any]) -> bool:
    water = _water_error(row)
    return water is not None and water <= WATER_DOLP_TOLERANCE


def gap_errors(scores: dict[str, Any], reference: dict[str, Any]) -> dict[str, float | None]:
    """Standard error of each metric's gap to the reference, from both means' standard errors.

    (The budgets share the test frames, so this counts the training seeds' scatter only.)

    >>> gap_errors({"se": {"accuracy": 0.003, "recall": None, "precision": 0.004}},
    ...            {"se": {"accuracy": 0.004, "recall": 0.001, "precision": 0.003}})
    {'accuracy': 0.005, 'recall': None, 'precision': 0.005}
    """
    mine, theirs = scores.get("se") or {}, reference.get("se") or {}
    out: dict[str, float | None] = {}
    for m in DETECTOR_METRICS:
        a, b = mine.get(m), theirs.get(m)
        out[m] = None if a is None or b is None else round(float(np.hypot(a, b)), 12)
    return out


def choose_budget(rows: list[dict[str, Any]], reference: dict[str, Any] | None) -> dict[str, Any]:
    """Pick the cheapest budget within the detector and water-contrast tolerances."""
    rule = (
        "cheapest seconds per pair with |detector metric - reference| <= "
        f"{DETECTOR_TOLERANCE} (each the mean over the plan's training seeds) "
        f"for {', '.join(DETECTOR_METRICS)} and water (H-V)/(H+V) RMS error <= {WATER_DOLP_TOLERANCE} "
        "(net of the band reference's own noise)"
    )
    if reference is None:
        return {"rule": rule, "variant": None, "why": "detector not scored yet"}
    candidates = []
    for row in sorted(rows, key=lambda r: r["seconds_per_pair"]):
        if not row["detector"]:
            continue
        gaps = {m: abs((row["detector"][m] or 0.0) - (reference[m] or 0.0)) for m in DETECTOR_METRICS}
        water = _water_error(row)
        ok = max(gaps.values()) <= DETECTOR_TOLERANCE and _water_passes(row)
        candidates.append(
            {
                "variant": row["variant"],
                "detector_gap": gaps,
                "detector_gap_se": gap_errors(row["detector"], reference),
                "water_contrast_rms": water,
                "ok": ok,
            }
        )
        if ok:
            return {
                "rule": rule,
                "variant": row["variant"],
                "spp": row["spp"],
                "denoise": row["denoise"],
                "seconds_per_pair": row["seconds_per_pair"],
                "checked": candidates,
            }
    return {"rule": rule, "variant": None, "why": "no scored budget meets the rule", "checked": candidates}


def frame_done(data: Path, seq: str, frame: int) -> bool:
    """Whether a frame of a budget dataset is complete: its metadata and every file it names exist.

    (The budget datasets keep no manifest; the metadata is written last.)
    """
    meta = data / layout.meta_path(seq, frame)
    if not meta.is_file():
        return False
    files = fileio.read_json(meta, "frame metadata").get("files", {})
    return all((data / f).is_file() for f in files.values())


def _frame_of(line: str) -> int:
    """Frame number of a split-list line (its image is ``.../img_%09d.<format>``)."""
    return int(Path(line.split()[0]).stem.rsplit("_", 1)[1])


def complete_split_lists(data: Path) -> dict[str, int]:
    """Rewrite ``budget_{train,test}.txt`` to the frames written so far; returns their counts.

    A partial run scores the detector on the frames it has; a finished run's
    lists are complete again.
    """
    counts = {}
    for split in ("train", "test"):
        path = data / layout.list_name(SEQ, split)
        lines = [line for line in path.read_text().splitlines() if frame_done(data, SEQ, _frame_of(line))]
        fileio.write_text(path, layout.list_text(lines))
        counts[split] = len(lines)
    return counts


def scoring_order(spps: tuple[int, ...]) -> list[tuple[int, bool]]:
    """Budgets in the order the detector scores them: the largest first (the reference), then the rest.

    Denoised budgets come before raw ones, cheapest first, so that a run cut
    short has scored the candidates the choice needs.

    >>> scoring_order((1, 4, 16))
    [(16, True), (16, False), (1, True), (4, True), (1, False), (4, False)]
    """
    largest = max(spps)
    rest = [(s, True) for s in spps if s != largest] + [(s, False) for s in spps if s != largest]
    return [(largest, True), (largest, False), *rest]


def score_detectors(out: Path, plan: BudgetPlan) -> None:
    """Train and score the detector on every budget's dataset, once per training seed.

    Skips the budgets already scored on the same frames with as many seeds.
    """
    from polarwater_experiments.runs import geometry_cache

    for spp, dn in scoring_order(plan.spps):
        name = variant_name(spp, dn)
        target = out / "detector" / f"{name}.json"
        data = out / "data" / name
        write_sequence_files(budget_scene(plan, spp, dn), data)
        counts = complete_split_lists(data)
        if target.is_file():
            done = json.loads(target.read_text())
            if done.get("split_frames") == counts and done.get("seeds") == plan.detector_seeds:
                continue
        if not counts["train"] or not counts["test"]:
            log.warning("detector on %s: no complete train or test frame yet", name)
            continue
        log.info("detector on %s (%s), %d training seeds", name, counts, plan.detector_seeds)
        t0 = time.perf_counter()
        cache = geometry_cache(data)  # the frames' geometry, shared by the seeds
        try:
            reports = [
                train_and_score(data, SEQ, WITH_AZIMUTH, seed=seed, cache=cache, check=False)
                for seed in range(plan.detector_seeds)
            ]
        except TrainingDataError as exc:  # e.g. every training frame flagged at 1 spp: a result
            reports = [{"error": str(exc), "frames": 0}]
        summary = seed_statistics(reports)
        summary.update(split_frames=counts, seconds=time.perf_counter() - t0)
        write_json(target, summary)


def seed_statistics(reports: list[dict[str, Any]]) -> dict[str, Any]:
    """The detector's metrics over training seeds: their means and the means' standard errors.

    >>> stats = seed_statistics([{"accuracy": 0.9, "recall": 0.8, "precision": 0.5, "frames": 6},
    ...                          {"accuracy": 0.9, "recall": 0.6, "precision": 0.7, "frames": 6}])
    >>> round(stats["recall"], 9), round(stats["se"]["recall"], 9), stats["seeds"]
    (0.7, 0.1, 2)
    """
    first = reports[0]
    if first.get("error"):
        return {**{m: None for m in DETECTOR_METRICS}, "se": None, "seeds": 0, **first, "skipped": None}
    mean, se = seed_means([{m: r[m] for m in DETECTOR_METRICS} for r in reports])
    return {
        **mean,
        "se": se,
        "seeds": len(reports),
        "frames": first.get("frames"),
        "skipped": first.get("skipped"),
        "error": None,
    }


def run_budget(out: str | Path, variant: str, quick: bool = False, detector: bool = True) -> dict[str, Any]:
    """Run (or resume) the whole budget experiment in ``out``; returns ``budget.json``'s content."""
    from polarwater_simulator.backend import load_mitsuba

    out = Path(out)
    plan = PLANS["quick" if quick else "full"]
    run = BudgetRun(out, plan, load_mitsuba(variant), variant)
    for frame in range(plan.frames):
        if not run.frame_complete(frame):
            t0 = time.perf_counter()
            run.measure_frame(frame)
            log.info("frame %d/%d measured in %.0f s", frame + 1, plan.frames, time.perf_counter() - t0)
            summarize(out, plan)
        if not (out / "depth.json").is_file():
            log.info("max_depth study on frame 0")
            write_json(out / "depth.json", measure_depth(run))
    noise_file = out / "reference_noise.json"
    if not noise_file.is_file():
        log.info("reference noise, measured directly on %d frames", NOISE_FRAMES)
        frames = range(0, plan.frames, max(1, plan.frames // NOISE_FRAMES))[:NOISE_FRAMES]
        write_json(noise_file, [run.measure_reference_noise(f) for f in frames])
        summarize(out, plan)
    if detector:
        score_detectors(out, plan)
    return summarize(out, plan)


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
        Column("accuracy", fmt=f3, group="detector"),
        Column("recall", fmt=f3, group="detector"),
        Column("precision", fmt=f3, group="detector"),
        Column("precision SE", fmt=f3, group="detector"),
    )
    image_rows, use_rows = [], []
    for r in result["budgets"]:
        d = r["detector"] or {}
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
                d.get("accuracy"),
                d.get("recall"),
                d.get("precision"),
                (d.get("se") or {}).get("precision"),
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
        f"{plan.get('detector_seeds', 1)} training seeds (pixel samples and mixture starts), and the "
        "precision mean's standard error.",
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
                f"{checked['variant']}: largest detector gap {worst} {gap[worst]:.4f}"
                + (f" +- {se[worst]:.4f} (standard error)" if se.get(worst) is not None else "")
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
