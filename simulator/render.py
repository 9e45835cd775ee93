"""The render stage: a loaded Mitsuba scene and a camera pose in, Stokes images out.

A sequence loads its scene once; per view only sensor 0 moves
(:class:`SensorPose` keeps the scene's parameter table, so a move costs one
transform update), and :func:`render_stereo` returns the two views' Stokes
images as plain arrays for the sensor-model stage.

With an RGB film the ``stokes`` integrator returns 15 channels: the RGB image,
then S0, S1, S2 and S3, three (R, G, B) channels each. Its Stokes frame is the
frame of the scene's first sensor: x along ``cross(ray, camera up)`` (the
image's right), so S1 > 0 means horizontally polarized, S2 > 0 means the field
at +45 degrees from image-right towards image-up.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Any

import numpy as np
from polarwater_simulator.camera import PinholeCamera, look_at

STOKES_CHANNELS = 15
GUIDE_AOVS = "albedo:albedo,nn:sh_normal"
GUIDE_SPP = 2
SPECULAR_ALBEDO = 1e-3  # below: a delta BSDF (the water) or no surface (the sky)


def stokes_integrator(max_depth: int = 16, volumetric: bool = False) -> dict[str, Any]:
    """Describe a ``stokes`` integrator wrapping ``path`` or ``volpath``."""
    if max_depth < 1:
        raise ValueError(f"max_depth must be >= 1, got {max_depth}")
    inner = "volpath" if volumetric else "path"
    return {"type": "stokes", "integrator": {"type": inner, "max_depth": int(max_depth)}}


def split_stokes(image: np.ndarray) -> np.ndarray:
    """Split a 15-channel ``stokes`` render into an (H, W, 4, 3) array of S0..S3 x RGB."""
    image = np.asarray(image)
    if image.ndim != 3 or image.shape[2] != STOKES_CHANNELS:
        raise ValueError(f"expected an (H, W, 15) stokes image, got shape {image.shape}")
    return image[:, :, 3:].reshape(image.shape[0], image.shape[1], 4, 3)


def render_stokes(scene: Any, spp: int, seed: int = 0) -> np.ndarray:
    """Render sensor 0 of ``scene`` and return Stokes images (H, W, 4, 3) [radiance].

    Parameters
    ----------
    scene : mitsuba.Scene
        A scene whose integrator is ``stokes`` and whose first sensor is the camera.
    spp : int
        Samples per pixel (> 0).
    seed : int
        Sampler seed, for reproducible noise.
    """
    import mitsuba as mi

    if int(spp) <= 0:
        raise ValueError(f"spp must be > 0, got {spp}")
    image = mi.render(scene, spp=int(spp), seed=mi.UInt32(int(seed)), sensor=0)
    return split_stokes(np.array(image))


def perp_par(stokes: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Horizontal and vertical energy ``(S0 +- S1) / 2`` of a (..., 4) Stokes array.

    For a level water surface seen by a level camera these are E_perp and
    E_par of the paper (the reflection plane is vertical).

    >>> [float(x) for x in perp_par(np.array([1.0, 0.5, 0.0, 0.0]))]
    [0.75, 0.25]
    """
    s = np.asarray(stokes, dtype=float)
    if s.shape[-1] != 4:
        raise ValueError(f"expected a last axis of 4 Stokes components, got shape {s.shape}")
    return (s[..., 0] + s[..., 1]) / 2.0, (s[..., 0] - s[..., 1]) / 2.0


@dataclass(frozen=True)
class Guides:
    """Denoiser guides of one view: albedo [0, 1] and shading normal [-1, 1], (H, W, 3) each."""

    albedo: np.ndarray
    normal: np.ndarray


def render_guides(scene: Any, integrator: Any, spp: int = GUIDE_SPP, seed: int = 0) -> Guides:
    """Albedo and normal of sensor 0's first hits (Mitsuba's ``aov`` integrator).

    Mitsuba reports no albedo for a smooth dielectric or for the sky; OIDN
    asks for the albedo 1 on delta surfaces and emitters, which those pixels get.
    """
    import mitsuba as mi

    image = np.array(mi.render(scene, spp=int(spp), seed=mi.UInt32(int(seed)), integrator=integrator))
    albedo, normal = image[..., 0:3], image[..., 3:6]
    specular = albedo.max(axis=-1, keepdims=True) < SPECULAR_ALBEDO
    # rounded to float16, the precision a dataset stores them at, so that recording the frame again
    # from its files (experiments.realism.recapture) denoises exactly as the render did
    return Guides(
        *(
            np.asarray(g, dtype=np.float16).astype(np.float32)
            for g in (np.where(specular, 1.0, albedo), normal)
        )
    )


class SensorPose:
    """Moves sensor 0 of one loaded scene; the intrinsics stay as loaded."""

    def __init__(self, scene: Any) -> None:
        import mitsuba as mi

        self.scene = scene
        self.guide_integrator = mi.load_dict({"type": "aov", "aovs": GUIDE_AOVS})
        self._params = mi.traverse(scene)
        if "sensor.to_world" not in self._params:
            raise ValueError("the scene's first sensor must have the id 'sensor'")

    def move(self, camera: PinholeCamera) -> None:
        """Put sensor 0 at ``camera``'s pose."""
        position = np.asarray(camera.position, dtype=float)
        self._params["sensor.to_world"] = look_at(position, position + camera.forward(), camera.up())
        self._params.update()


@dataclass(frozen=True)
class StereoStokes:
    """Stokes images (H, W, 4, 3) of the left and right views [radiance], the render time [s].

    ``guides`` holds the denoiser guides of (left, right) when they were rendered.
    """

    left: np.ndarray
    right: np.ndarray
    seconds: float
    guides: tuple[Guides, Guides] | None = None


def render_stereo(
    pose: SensorPose,
    cameras: tuple[PinholeCamera, PinholeCamera],
    spp: int,
    seeds: tuple[int, int],
    guides: bool = False,
    sky_spp: int | None = None,
    max_depth: int = 8,
) -> StereoStokes:
    """Render the left and right cameras of a stereo pair with the scene's sensor 0 (and their guides).

    With ``sky_spp`` below ``spp``, the direct-sky pixels get ``sky_spp`` samples and the rest
    ``spp`` (:func:`polarwater_simulator.sample_split.render_stokes_split`; ``max_depth`` is the
    scene integrator's); else every pixel gets ``spp`` through ``mi.render``.
    """
    from polarwater_simulator.sample_split import render_stokes_split

    start = time.perf_counter()
    views, aux = [], []
    for camera, seed in zip(cameras, seeds, strict=True):
        pose.move(camera)
        if sky_spp is not None and sky_spp < spp:
            views.append(render_stokes_split(pose.scene, spp, sky_spp, seed, max_depth))
        else:
            views.append(render_stokes(pose.scene, spp=spp, seed=seed))
        if guides:
            aux.append(render_guides(pose.scene, pose.guide_integrator, seed=seed))
    pair = (aux[0], aux[1]) if guides else None
    return StereoStokes(views[0], views[1], time.perf_counter() - start, pair)
