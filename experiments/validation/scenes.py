"""The validator's Mitsuba scenes: the strip camera over the water slab, and the irradiance meters."""

from __future__ import annotations

from typing import Any

import numpy as np
from polarwater_experiments.validation.cases import (
    CAMERA_HEIGHT_M,
    METER_BATCHES,
    SOURCE_AXIS,
    STRIP_FOV_DEG,
    STRIP_PITCH_DEG,
    Source,
    ValidationConfig,
)
from polarwater_simulator.camera import PinholeCamera
from polarwater_simulator.render import perp_par, render_stokes, stokes_integrator
from polarwater_simulator.water_slab import WaterSlab


def strip_camera(config: ValidationConfig) -> PinholeCamera:
    """Build the level, downward-pitched strip camera whose rows span 0..90 deg."""
    focal = (config.rows / 2) / np.tan(np.radians(STRIP_FOV_DEG / 2))
    return PinholeCamera.from_size(
        width=config.columns,
        height=config.rows,
        focal_px=focal,
        position=(0.0, 0.0, CAMERA_HEIGHT_M),
        pitch_deg=STRIP_PITCH_DEG,
    )


def _source_entry(mi: Any, source: Source) -> dict[str, Any]:
    return {
        "type": "polarized_source",
        "dop": source.dop,
        "angle": source.angle_deg,
        "axis": mi.ScalarVector3f(*SOURCE_AXIS),
    }


def _scene_dict(
    mi: Any,
    config: ValidationConfig,
    camera: PinholeCamera,
    slab: WaterSlab | None,
    source: Source,
    lobe: str | None = None,
) -> dict[str, Any]:
    scene: dict[str, Any] = {
        "type": "scene",
        "integrator": stokes_integrator(max_depth=64, volumetric=True),
        "sensor": camera.to_mitsuba(spp=config.spp, seed=config.seed),
        "source": _source_entry(mi, source),
    }
    if slab is None:  # noise-free Fresnel mirror
        scene["mirror"] = {
            "type": "rectangle",
            "to_world": mi.ScalarTransform4f().scale([1e4, 1e4, 1]),
            "bsdf": {"type": "conductor", "eta": config.n, "k": 0.0},
        }
    else:
        scene.update(slab.to_mitsuba(lobe))
    return scene


def render_case(
    mi: Any,
    config: ValidationConfig,
    slab: WaterSlab | None,
    source: Source,
    spp: int,
    lobe: str | None = None,
    seed: int = 0,
) -> tuple[np.ndarray, np.ndarray]:
    """Render one case: normalized per-pixel E_perp and E_par images."""
    camera = strip_camera(config)
    scene = mi.load_dict(_scene_dict(mi, config, camera, slab, source, lobe))
    stokes = render_stokes(scene, spp=spp, seed=seed).mean(axis=-1)
    sky_rows = camera.pixel_rays()[..., 2] > 0.02
    norm = float(stokes[sky_rows][:, 0].mean())
    perp, par = perp_par(stokes)
    return perp / norm, par / norm


def _meter_scene(mi: Any, slab: WaterSlab | None, source: Source, upwelling: bool, spp: int) -> Any:
    scene: dict[str, Any] = {
        "type": "scene",
        "integrator": {"type": "volpath", "max_depth": 256},
        "source": _source_entry(mi, source),
    }
    if slab is None:  # the sky's irradiance, in air, on an upward-facing meter
        scene["meter"] = {
            "type": "rectangle",
            "to_world": mi.ScalarTransform4f().translate([0, 0, 1]).scale([0.01, 0.01, 1]),
            "bsdf": {"type": "null"},
            "sensor": {
                "type": "irradiancemeter",
                "film": {"type": "hdrfilm", "width": 1, "height": 1, "rfilter": {"type": "box"}},
                "sampler": {"type": "independent", "sample_count": spp},
            },
        }
    else:
        scene.update(slab.to_mitsuba())
        scene["meter"] = slab.irradiance_meter(upwelling, spp)
    return mi.load_dict(scene)


def render_irradiance(
    mi: Any, slab: WaterSlab | None, source: Source, upwelling: bool, spp: int, seed: int
) -> tuple[float, float]:
    """Mean and standard error of an irradiance-meter render (``METER_BATCHES`` seeds) [render units]."""
    batch = max(1, spp // METER_BATCHES)
    scene = _meter_scene(mi, slab, source, upwelling, batch)
    values = [
        float(np.mean(np.array(mi.render(scene, spp=batch, seed=seed + 7919 * k))))
        for k in range(METER_BATCHES)
    ]
    return float(np.mean(values)), float(np.std(values, ddof=1) / np.sqrt(len(values)))
