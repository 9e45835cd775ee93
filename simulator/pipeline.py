"""One frame, one way: config -> world -> Mitsuba scene -> render -> sensor model -> writer.

:class:`SequenceRenderer` builds the world and loads its Mitsuba scene once
per sequence; each frame then only moves the sensor, and hands plain values
from stage to stage:

1. :mod:`~polarwater_simulator.world`: cameras of the frame (poses);
2. :mod:`~polarwater_simulator.render`: Stokes images of both views;
3. :mod:`~polarwater_simulator.capture`: the 8-bit frame behind the polarizers (a DoFP
   rig: its raw mosaics and what they give back, :mod:`~polarwater_simulator.dofp`);
4. :mod:`~polarwater_simulator.groundtruth`: masks, depth, disparity, angles
   (one ray per pixel on the loaded scene);
5. :mod:`~polarwater_simulator.frame_writer`: every file, metadata last.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from polarwater_detector.layout import STOKES_PRECISIONS
from polarwater_simulator import builder
from polarwater_simulator.capture import CaptureSettings, capture_stereo, dofp_angle_maps
from polarwater_simulator.dataset import FORMAT_VERSION, calibration, software_versions
from polarwater_simulator.frame_writer import frame_layers, write_frame
from polarwater_simulator.groundtruth import ground_truth, shape_ids
from polarwater_simulator.illumination import Illumination
from polarwater_simulator.render import SensorPose, render_stereo
from polarwater_simulator.scene_config import SceneConfig
from polarwater_simulator.world import World, build_world, stream


def illumination(world: World) -> Illumination:
    """Compute the light levels of ``world``'s sun and sky."""
    sky = world.config.sky
    return Illumination.of(
        world.sun_direction, sky.tau_550, sky.spectrum, sky.diffuse_share(), sky.model, sky.options()
    )


SAMPLER_SEEDS = 2**32
"""Mitsuba's sampler seed is an unsigned 32-bit integer."""


def view_seeds(seed: int, frame: int) -> tuple[int, int]:
    """Sampler seeds of the left and right view of ``frame``: distinct for every view of a sequence.

    ``seed * 100003 + 2 frame (+ 1)``, taken modulo 2**32 (the sampler's width): unchanged for
    the seeds that fit (scene seeds below 42949 with their frames), and for every scene seed
    (``0 <= seed < 2**32``, the schema's range) a 32-bit seed. As 100003 is odd, distinct scene
    seeds start at distinct sampler seeds, and the views of one sequence stay distinct for up to
    2**31 frames.

    >>> view_seeds(1, 2)
    (100007, 100008)
    >>> view_seeds(2**32 - 1, 0)
    (4294867293, 4294867294)
    """
    first = (seed * 100003 + frame * 2) % SAMPLER_SEEDS
    return first, (first + 1) % SAMPLER_SEEDS


@dataclass
class SequenceRenderer:
    """The loaded scene of one sequence, and the values each stage takes."""

    config: SceneConfig
    world: World
    pose: SensorPose
    light: Illumination
    capture: CaptureSettings
    water_ids: dict[int, int]
    dofp_angles: tuple[np.ndarray, np.ndarray] | None = None  # a DoFP rig's micro-polarizer angles [deg]

    @classmethod
    def create(cls, config: SceneConfig, mi: Any) -> SequenceRenderer:
        """Build the world of ``config`` and load its Mitsuba scene (once per sequence)."""
        world = build_world(config)
        light = illumination(world)
        scene = builder.load_scene(mi, world, world.cameras(0)[0], light)
        ids = shape_ids(scene)
        water = {ids[f"water_{p.instance}"]: p.instance for p in world.puddles}
        render = config.render
        settings = CaptureSettings.of(config.camera, render.denoise, light, render.denoise_quality)
        angles = None
        if settings.dofp is not None:
            angles = dofp_angle_maps(settings.dofp, (config.camera.height, config.camera.width), config.seed)
        return cls(config, world, SensorPose(scene), light, settings, water, angles)

    @property
    def scene(self) -> Any:
        """The loaded Mitsuba scene."""
        return self.pose.scene

    def render_frame(self, frame: int, out: Path, variant: str) -> dict[str, float]:
        """Render and write every file of ``frame``; returns its timings [s]."""
        start, cpu_start = time.perf_counter(), time.process_time()
        cfg = self.config
        cameras = self.world.cameras(frame)
        seeds = view_seeds(cfg.seed, frame)
        budget = cfg.render
        stokes = render_stereo(
            self.pose, cameras, budget.spp, seeds, budget.denoise, budget.sky_spp, budget.max_depth
        )
        noise = stream(cfg.seed, "noise", frame)
        recorded = capture_stereo(stokes, cameras, self.capture, noise, self.dofp_angles)
        truth_start = time.perf_counter()
        gt = ground_truth(self.scene, cameras[0], cfg.camera.baseline_m, self.water_ids)
        truth_s = time.perf_counter() - truth_start
        meta = frame_meta(cfg, self.world, frame, gt.instance, self.light, self.capture.exposure, variant)
        write_s = write_frame(
            out,
            cfg.name,
            frame,
            frame_layers(
                recorded.image,
                stokes if cfg.render.stokes_layers else None,
                gt,
                recorded.layers,
                STOKES_PRECISIONS[cfg.render.stokes_precision],
                cfg.render.guides,
            ),
            meta,
            cfg.sequence.image_format,
        )
        return {
            "render_s": stokes.seconds,
            "sensor_model_s": recorded.seconds,
            "ground_truth_s": truth_s,
            "write_s": write_s,
            "total_s": time.perf_counter() - start,
            "cpu_s": time.process_time() - cpu_start,  # all threads: the wall time on an idle machine
        }


def frame_meta(
    config: SceneConfig,
    world: World,
    frame: int,
    instance: np.ndarray,
    light: Illumination,
    exposure: float,
    variant: str,
    layers: set[str] | None = None,
) -> dict[str, Any]:
    """Describe one frame for its metadata JSON: cameras, sun, sky, puddles, seed, spp, versions.

    ``files`` lists every layer, or only ``layers`` when given.
    """
    left, right = world.cameras(frame)
    visible = np.bincount(instance.ravel(), minlength=len(world.puddles) + 1)
    puddles = []
    for p in world.puddles:
        item = p.describe()
        item["distance_m"] = float(p.centre[0] - world.rig_x(frame))
        item["visible_pixels"] = int(visible[p.instance])
        puddles.append(item)
    described = world.describe()
    return {
        "format_version": FORMAT_VERSION,
        "frame": frame,
        "sequence": config.name,
        "files": {
            k: v
            for k, v in config.sequence.paths(frame).items()
            if k != "meta" and (layers is None or k in layers)
        },
        "intrinsics": calibration(config),
        "extrinsics": {
            "left": left.describe(),
            "right": right.describe(),
            "world_frame": "x along the road, y left, z up [m]",
        },
        "sun": described["sun"],
        "sky": {
            **config.sky.model_dump(mode="json"),
            "model_description": f"{config.sky.model} radiance, {config.sky.polarization} polarization "
            "(polarwater_simulator.sky, polarwater_simulator.sky_polarization)",
            "sun_normal_irradiance_550": light.sun_normal_irradiance,
            "global_horizontal_550": light.global_horizontal,
            **(
                {"diffuse_share": config.sky.diffuse_share()}
                if config.sky.model == "cie_general" and config.sky.cloud_diffuse != "none"
                else {}
            ),
        },
        "puddles": puddles,
        "objects": described["objects"],
        "seed": config.seed,
        "spp": config.render.spp,
        **({"sky_spp": config.render.sky_spp} if config.render.sky_spp is not None else {}),
        "variant": variant,
        "exposure": exposure,
        "software": software_versions(),
        **({"dofp": dofp_record(config)} if config.camera.polarizer.rig == "dofp" else {}),
    }


def dofp_record(config: SceneConfig) -> dict[str, Any]:
    """A DoFP rig's sensor for a frame's metadata: pattern order, extinction, defects, noise, ADC, pitch."""
    block = config.camera.polarizer.dofp
    return block.sensor().metadata() | {"pixel_pitch_um": block.pixel_pitch_um}
