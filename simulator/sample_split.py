"""Samples where they matter: the direct sky at a few samples per pixel, the rest at the budget.

A pixel whose every ray leaves the scene sees only the sky emitter, which is smooth and
analytic: a few samples converge it. Everything else (the ground, the objects, the water that
mirrors the sky) keeps the full budget. Each pixel's estimate stays unbiased whatever its
sample count, so the split only moves noise, and only in the direct-sky pixels.

:func:`direct_sky_mask` finds those pixels conservatively: a shadow-ray test at a regular
sub-pixel grid of each pixel, then every pixel within ``margin`` pixels of a hit is taken
out (trees and objects that cross the horizon keep the budget, and so do their edges).
:func:`render_stokes_counts` renders the scene's sensor 0 with a sample count per pixel:
the wavefront of Mitsuba's ``SamplingIntegrator.render`` (pixel-major, a pixel's samples
adjacent, the same sampler draws), with the ``stokes`` integrator's last step (the Stokes
vector turned to the sensor's x axis and taken to sRGB, Mitsuba's ``stokes.cpp``) done here,
since Mitsuba refuses ``sample()`` on ``stokes`` outside ``render()``. With every count equal
to ``spp`` it gives :func:`polarwater_simulator.render.render_stokes`'s image up to float
summation order (the box filter puts each sample in its own pixel).
"""

from __future__ import annotations

from functools import cache
from typing import Any

import numpy as np
from scipy import ndimage

SKY_GRID = 2  # sub-pixel rays per side of the direct-sky test (2x2 a pixel)
SKY_MARGIN_PX = 2  # pixels within this distance of a hit keep the full budget


@cache
def path_integrator(max_depth: int) -> Any:
    """The ``volpath`` integrator that the scene's ``stokes`` integrator wraps (builder's)."""
    import mitsuba as mi
    from polarwater_simulator.render import stokes_integrator

    return mi.load_dict(stokes_integrator(max_depth, volumetric=True)["integrator"])


def direct_sky_mask(scene: Any, grid: int = SKY_GRID, margin: int = SKY_MARGIN_PX) -> np.ndarray:
    """Pixels (H, W) of sensor 0 that see only the sky: no hit at any of ``grid`` x ``grid`` rays.

    Parameters
    ----------
    scene : mitsuba.Scene
        The loaded scene; its sensor 0 at the view's pose.
    grid : int
        Rays per side of each pixel, at the centres of a regular sub-pixel grid (>= 1).
    margin : int
        Pixels within this Chebyshev distance [px] of a pixel with a hit are not direct sky
        (>= 0), so that geometry thinner than the grid's spacing still keeps the budget near it.
    """
    import drjit as dr
    import mitsuba as mi

    if grid < 1 or margin < 0:
        raise ValueError(f"grid must be >= 1 and margin >= 0, got {grid} and {margin}")
    sensor = scene.sensors()[0]
    width, height = (int(v) for v in sensor.film().crop_size())
    offsets = (np.arange(grid) + 0.5) / grid
    oy, ox = np.meshgrid(offsets, offsets, indexing="ij")
    yy, xx = np.meshgrid(np.arange(height), np.arange(width), indexing="ij")
    px = (xx[..., None] + ox.ravel()).ravel() / width
    py = (yy[..., None] + oy.ravel()).ravel() / height
    ray, _ = sensor.sample_ray(
        sensor.shutter_open(),
        mi.Float(0.5),
        mi.Point2f(px.astype(np.float32), py.astype(np.float32)),
        mi.Point2f(0.5),
    )
    hit = np.array(scene.ray_test(ray)).reshape(height, width, grid * grid).any(axis=-1)
    dr.sync_thread()
    if margin:
        hit = ndimage.binary_dilation(hit, structure=np.ones((3, 3), bool), iterations=margin)
    return np.logical_not(hit)


def sample_counts(sky: np.ndarray, spp: int, sky_spp: int) -> np.ndarray:
    """Samples per pixel (H, W) uint32: ``sky_spp`` on the direct-sky mask ``sky``, ``spp`` elsewhere.

    >>> sample_counts(np.array([[True, False]]), 16, 2).tolist()
    [[2, 16]]
    """
    if not 1 <= sky_spp <= spp:
        raise ValueError(f"sky_spp must lie in [1, spp={spp}], got {sky_spp}")
    return np.where(np.asarray(sky, dtype=bool), sky_spp, spp).astype(np.uint32)


def render_stokes_counts(scene: Any, counts: np.ndarray, seed: int, max_depth: int) -> np.ndarray:
    """Render sensor 0 of ``scene`` with ``counts`` (H, W) samples per pixel: Stokes (H, W, 4, 3).

    Parameters
    ----------
    scene : mitsuba.Scene
        A scene of :mod:`polarwater_simulator.builder` (a ``stokes`` integrator around
        ``volpath`` of ``max_depth``; a box-filtered film; an ``independent`` sampler).
    counts : numpy.ndarray
        Samples of each pixel (H, W), each >= 1; the film's size.
    seed : int
        Sampler seed.
    max_depth : int
        The scene integrator's ``max_depth`` (``render.max_depth``).
    """
    import drjit as dr
    import mitsuba as mi

    sensor = scene.sensors()[0]
    film = sensor.film()
    width, height = (int(v) for v in film.crop_size())
    counts = np.asarray(counts)
    if counts.shape != (height, width) or counts.min() < 1:
        raise ValueError(f"counts must be (H, W) = ({height}, {width}) with every value >= 1")
    if not film.rfilter().is_box_filter():
        raise ValueError("render_stokes_counts needs a box-filtered film (each sample in its pixel)")
    flat = counts.ravel().astype(np.uint32)
    total = int(flat.sum(dtype=np.uint64))
    if total >= 2**32:
        raise ValueError(f"{total} samples exceed Mitsuba's wavefront limit of 2**32")
    index = mi.UInt32(np.repeat(np.arange(height * width, dtype=np.uint32), flat))
    sampler = sensor.sampler().clone()
    sampler.seed(mi.UInt32(int(seed)), total)
    pixel = mi.Vector2f(mi.Vector2u(index % width, index // width))
    position = (pixel + sampler.next_2d()) * mi.ScalarVector2f(1.0 / width, 1.0 / height)
    ray, _ = sensor.sample_ray_differential(
        sensor.shutter_open(), sampler.next_1d(), position, mi.Point2f(0.5)
    )
    ray.scale_differential(float(1.0 / np.sqrt(flat.max())))
    spec, _, _ = path_integrator(max_depth).sample(scene, sampler, ray, None, mi.Bool(True))
    # stokes.cpp: turn the Stokes vector into the frame of the sensor's x axis, then to sRGB
    current = mi.mueller.stokes_basis(-ray.d)
    target = dr.cross(ray.d, sensor.world_transform() @ mi.Vector3f(0, 1, 0))
    spec = mi.mueller.rotate_stokes_basis(-ray.d, current, target) @ spec
    pdf = mi.pdf_rgb_spectrum(ray.wavelengths)
    inverse = dr.select(pdf != 0, dr.rcp(pdf), 0)
    sums = dr.zeros(mi.Float, height * width * 12)
    for component in range(4):
        rgb = mi.spectrum_to_srgb(spec[component, 0] * inverse, ray.wavelengths)
        for channel in range(3):
            dr.scatter_reduce(dr.ReduceOp.Add, sums, rgb[channel], index * 12 + 3 * component + channel)
    image = np.array(sums).reshape(height * width, 12) / flat[:, None]
    return image.reshape(height, width, 4, 3)


def render_stokes_split(scene: Any, spp: int, sky_spp: int, seed: int, max_depth: int) -> np.ndarray:
    """Sensor 0's Stokes (H, W, 4, 3) with the direct sky at ``sky_spp`` and the rest at ``spp``."""
    counts = sample_counts(direct_sky_mask(scene), spp, sky_spp)
    return render_stokes_counts(scene, counts, seed, max_depth)
