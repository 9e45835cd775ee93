"""Turn a :class:`~polarwater_simulator.world.World` into a Mitsuba scene.

The world is static; per frame and view only the (single) sensor moves, so
one loaded scene renders a whole sequence and each stereo camera is rendered
as the scene's sensor 0, which the ``stokes`` integrator takes its frame from
(:class:`polarwater_simulator.render.SensorPose` moves it). The light levels
come in as an :class:`~polarwater_simulator.illumination.Illumination` value.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from polarwater_simulator import confusers, materials, shapes, sky
from polarwater_simulator.camera import PinholeCamera
from polarwater_simulator.illumination import Illumination
from polarwater_simulator.render import stokes_integrator
from polarwater_simulator.scene_config import ROAD_BEHIND_START_M
from polarwater_simulator.world import Puddle, Solid, World, stream

WAVELENGTHS_NM = np.arange(360.0, 831.0, 10.0)
VERGE_HEIGHT_M = 0.002
FAR_FIELD_M = (5000.0, -0.01)  # half size and height of the ground beyond the modelled area


def _emitters(mi: Any, world: World, light: Illumination) -> dict[str, Any]:
    """The sky and the sun; no sun where cloud hides it (zero irradiance: Mitsuba refuses a zero spectrum)."""
    cfg = world.config.sky
    sun = world.sun_direction
    spectrum = (
        sky.sun_transmittance(float(sun[2]), WAVELENGTHS_NM, cfg.tau_550, cfg.spectrum)
        * light.sun_normal_irradiance
    )
    emitters: dict[str, Any] = {
        "sky": {
            "type": "polarized_sky",
            "sun_direction": mi.ScalarVector3f(*map(float, sun)),
            "model": cfg.model,
            "polarization": cfg.polarization,
            "neutral_point_separation_deg": cfg.neutral_point_separation_deg,
            "eta_max": cfg.eta_max,
            "spectrum": cfg.spectrum,
            "scale": 1.0,
            "tau_550": cfg.tau_550,
            "cie_type": cfg.cie_type,
            "turbidity": cfg.turbidity,
            "colour": cfg.colour,
            "cloud_polarization": cfg.cloud_polarization,
        },
        "sun": {
            "type": "directional",
            "direction": mi.ScalarVector3f(*map(float, -sun)),
            "irradiance": {
                "type": "regular",
                "wavelength_min": float(WAVELENGTHS_NM[0]),
                "wavelength_max": float(WAVELENGTHS_NM[-1]),
                "values": ", ".join(f"{v:.6g}" for v in spectrum),
            },
        },
    }
    if light.sun_normal_irradiance <= 0.0:
        del emitters["sun"]
    return emitters


def make_mesh(
    mi: Any, name: str, mesh: shapes.Mesh, bsdf: Any, interior: Any = None, exterior: Any = None
) -> Any:
    """Build a Mitsuba mesh from numpy arrays; texture coordinates are world (x, y) [m]."""
    vertices, faces = mesh
    props = mi.Properties()
    props["bsdf"] = bsdf if not isinstance(bsdf, dict) else mi.load_dict(bsdf)
    if interior is not None:
        props["interior"] = interior
    if exterior is not None:
        props["exterior"] = exterior
    out = mi.Mesh(
        name, len(vertices), len(faces), props=props, has_vertex_normals=False, has_vertex_texcoords=True
    )
    params = mi.traverse(out)
    params["vertex_positions"] = mi.Float(vertices.ravel().astype(np.float32))
    params["faces"] = mi.UInt32(faces.ravel().astype(np.uint32))
    params["vertex_texcoords"] = mi.Float(vertices[:, :2].ravel().astype(np.float32))
    params.update()
    return out


def _solid(mi: Any, solid: Solid) -> dict[str, Any]:
    T = mi.ScalarTransform4f
    bsdf = materials.solid(solid.material)
    x, y, z = solid.centre
    if solid.kind == "box":
        sx, sy, sz = solid.size
        to_world = T().translate([x, y, z]).rotate([0, 0, 1], solid.yaw_deg).scale([sx / 2, sy / 2, sz / 2])
        return {"type": "cube", "to_world": to_world, "bsdf": bsdf}
    if solid.kind == "cylinder":
        radius, height = solid.size
        return {"type": "cylinder", "p0": [x, y, z], "p1": [x, y, z + height], "radius": radius, "bsdf": bsdf}
    if solid.kind == "sphere":
        return {"type": "sphere", "center": [x, y, z], "radius": solid.size[0], "bsdf": bsdf}
    raise ValueError(f"unknown solid kind {solid.kind!r}")


def _puddle_shapes(
    mi: Any, puddle: Puddle, world: World, medium: Any, rng: np.random.Generator
) -> dict[str, Any]:
    pc = world.config.puddles
    centre = np.asarray(puddle.centre)
    surface = shapes.water_surface(
        puddle.outline,
        centre,
        pc.ripple_amplitude_m,
        pc.ripple_wavelength_m,
        phase=float(rng.uniform(0, 2 * np.pi)),
    )
    kind = world.config.ground.kind
    entries = {
        f"water_{puddle.instance}": make_mesh(
            mi, f"water_{puddle.instance}", surface, materials.water(), interior=medium
        ),
        f"bowl_{puddle.instance}": make_mesh(
            mi,
            f"bowl_{puddle.instance}",
            shapes.bowl(puddle.outline, centre, puddle.depth_m),
            materials.ground(kind, seeds=world.textures),
            exterior=medium,
        ),
    }
    if puddle.rim_m > 0:
        rim = shapes.ring(puddle.outline, puddle.rim_outline(), centre)
        entries[f"rim_{puddle.instance}"] = make_mesh(
            mi, f"rim_{puddle.instance}", rim, materials.ground(kind, wet=True, seeds=world.textures)
        )
    return entries


def _ground(mi: Any, world: World) -> dict[str, Any]:
    g = world.config.ground
    half = g.road_width_m / 2
    holes = [p.rim_outline() + np.asarray(p.centre) for p in world.puddles]
    holes += [rut.outline() for rut in world.ruts]
    textures = world.textures
    road_bsdf = (
        materials.lane_markings(g.road_width_m, seeds=textures, fade=g.wear.marking_fade)
        if g.markings
        else materials.ground(g.kind, seeds=textures)
    )
    x_range = (world.config.drive.start_m - ROAD_BEHIND_START_M, g.length_m)
    size, height = FAR_FIELD_M
    far = materials.grass(textures) if g.verges else materials.ground(g.kind, seeds=textures)
    entries = {
        "road": make_mesh(mi, "road", shapes.holed_rectangle(x_range, (-half, half), holes), road_bsdf),
        "far_field": {
            "type": "rectangle",
            "bsdf": far,
            "to_world": mi.ScalarTransform4f().translate([0, 0, height]).scale([size, size, 1]),
        },
    }
    for i, rut in enumerate(world.ruts):  # the troughs that fill the ruts' holes in the road
        entries[f"rut_{i}"] = make_mesh(mi, f"rut_{i}", rut.mesh(), materials.ground(g.kind, seeds=textures))
    if g.verges and g.verge_width_m > 0:
        T = mi.ScalarTransform4f
        cx, length = (x_range[0] + x_range[1]) / 2, x_range[1] - x_range[0]
        for side, name in ((1, "verge_left"), (-1, "verge_right")):
            y = side * (half + g.verge_width_m / 2)
            entries[name] = {
                "type": "rectangle",
                "bsdf": materials.grass(textures),
                "to_world": T()
                .translate([cx, y, VERGE_HEIGHT_M])
                .scale([length / 2, g.verge_width_m / 2, 1]),
            }
    return entries


def puddle_media(mi: Any, world: World) -> dict[str | None, Any]:
    """The loaded media of the puddles' water, by sediment (None: the grey ``particle_albedo`` particles)."""
    from polarwater_simulator import sediments

    pc = world.config.puddles
    media: dict[str | None, Any] = {
        None: mi.load_dict(materials.particles(pc.sigma_t_per_m, pc.particle_albedo))
    }
    for name in sorted({p.sediment for p in world.puddles if p.sediment is not None}):
        media[name] = mi.load_dict(sediments.medium(name, pc.sigma_t_per_m))
    return media


def scene_dict(mi: Any, world: World, camera: PinholeCamera, light: Illumination) -> dict[str, Any]:
    """Describe ``world`` as a Mitsuba scene dict, seen by ``camera`` and lit at the levels of ``light``."""
    cfg = world.config
    media = puddle_media(mi, world)
    rng = stream(cfg.seed, "ripples")
    entries: dict[str, Any] = {
        "type": "scene",
        "integrator": stokes_integrator(cfg.render.max_depth, volumetric=True),
        "sensor": camera.to_mitsuba(spp=cfg.render.spp, seed=cfg.seed),
        **_emitters(mi, world, light),
        **_ground(mi, world),
    }
    for puddle in world.puddles:
        entries.update(_puddle_shapes(mi, puddle, world, media[puddle.sediment], rng))
    for i, solid in enumerate(world.solids):
        entries[f"solid_{i}_{solid.material}"] = _solid(mi, solid)
    for i, patch in enumerate(world.patches):
        mesh = shapes.flat_polygon(patch.outline, np.asarray(patch.centre), confusers.PATCH_HEIGHT_M)
        bsdf = confusers.material(patch.kind, cfg.ground.kind, world.textures)
        entries[f"confuser_{i}_{patch.kind}"] = make_mesh(mi, f"confuser_{i}_{patch.kind}", mesh, bsdf)
    from polarwater_simulator import families

    entries.update(families.scene_entries(mi, world))
    return entries


def load_scene(mi: Any, world: World, camera: PinholeCamera, light: Illumination) -> Any:
    """Load the Mitsuba scene of :func:`scene_dict`."""
    return mi.load_dict(scene_dict(mi, world, camera, light))
