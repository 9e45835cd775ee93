"""Rendering helpers around Mitsuba's ``stokes`` integrator.

With an RGB film the ``stokes`` integrator returns 15 channels: the RGB image,
then S0, S1, S2 and S3, three (R, G, B) channels each. Its Stokes frame is the
frame of the scene's first sensor: x along ``cross(ray, camera up)`` (the
image's right), so S1 > 0 means horizontally polarized, S2 > 0 means the field
at +45 degrees from image-right towards image-up.
"""

from __future__ import annotations

from typing import Any

import numpy as np

STOKES_CHANNELS = 15


def stokes_integrator(max_depth: int = 16, volumetric: bool = False) -> dict[str, Any]:
    """A ``stokes`` integrator dict wrapping ``path`` or ``volpath``."""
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
    image = mi.render(scene, spp=int(spp), seed=int(seed), sensor=0)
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
