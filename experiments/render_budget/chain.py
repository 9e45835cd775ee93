"""The render chain: each frame and view rendered once as 1, 1, 2, 4, ... spp, recorded raw and denoised."""

from __future__ import annotations

import time
from pathlib import Path
from typing import Any

import numpy as np
from polarwater_experiments.render_budget.metrics import (
    _mean,
    _sgbm_errors,
    _sse,
    _stokes_errors,
    contrast,
    dolp_aolp,
    luminance,
)
from polarwater_experiments.render_budget.noise import NOISE_SPLIT
from polarwater_experiments.render_budget.plan import (
    DENOISE_MARGIN_PX,
    SEQ,
    BudgetPlan,
    band_rows,
    budget_scene,
    increments,
    variant_name,
)
from polarwater_experiments.render_budget.progress import frame_done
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
from polarwater_simulator.world import stream


class BudgetRun:
    """One budget run in ``out``: the loaded scene, the plan and the per-frame measurements."""

    def __init__(self, out: Path, plan: BudgetPlan, mi: Any, variant: str) -> None:
        self.out, self.plan, self.mi, self.variant = out, plan, mi, variant
        self.config = budget_scene(plan)
        self.renderer = SequenceRenderer.create(self.config, mi)
        self.world, self.scene = self.renderer.world, self.renderer.scene
        self.ids = shape_ids(self.scene)
        self.settings = {
            dn: CaptureSettings.of(self.config.camera, dn, self.renderer.light) for dn in (False, True)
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
