"""The validator's numpy quadrature: angle bins over the strip's pixels, and the sources' entering flux."""

from __future__ import annotations

from typing import Any

import numpy as np
from polarwater_experiments.validation.cases import (
    MAX_ANGLE_DEG,
    SOURCE_AXIS,
    SUPERSAMPLE,
    Source,
    ValidationConfig,
)
from polarwater_experiments.validation.scenes import strip_camera
from polarwater_simulator import physics
from polarwater_simulator import radiative_transfer as rt
from polarwater_simulator.sky import hemisphere_quadrature


def pixel_angles(config: ValidationConfig) -> tuple[np.ndarray, np.ndarray]:
    """Reflection angle at each pixel centre and at a supersampled grid [rad]."""
    camera = strip_camera(config)
    centre = np.arccos(np.clip(-camera.pixel_rays()[..., 2], -1, 1))
    sub = np.arccos(np.clip(-camera.pixel_rays(SUPERSAMPLE)[..., 2], -1, 1))
    return centre, sub


def bin_statistics(
    values: np.ndarray, theta: np.ndarray, angles_deg: tuple[float, ...], half_width_deg: float
) -> tuple[np.ndarray, np.ndarray]:
    """Mean and standard error of ``values`` over pixels within each angle bin.

    The standard error is that of the mean about a straight line in the angle,
    fitted to the bin's pixels: the signal's own change across the bin (steep
    near grazing angles) is not counted as noise.
    """
    deg = np.degrees(theta)
    means, ses = [], []
    for angle in angles_deg:
        inside = (np.abs(deg - angle) <= half_width_deg) & (deg <= MAX_ANGLE_DEG)
        sel, offset = values[inside], deg[inside] - angle
        if sel.size < 4:
            raise ValueError(f"no pixels near {angle} deg; raise the strip resolution")
        design = np.stack([np.ones_like(offset), offset - offset.mean()], axis=-1)
        residual = sel - design @ np.linalg.lstsq(design, sel, rcond=None)[0]
        means.append(sel.mean())
        ses.append(np.sqrt(np.sum(residual**2) / (sel.size - 2) / sel.size))
    return np.array(means), np.array(ses)


def binned_model(
    model: Any,
    theta_centre: np.ndarray,
    theta_sub: np.ndarray,
    angles_deg: tuple[float, ...],
    half_width_deg: float,
) -> tuple[np.ndarray, np.ndarray]:
    """Average a model ``theta -> (perp, par)`` over each bin's pixel footprints."""
    perp, par = model(theta_sub)
    perp_px, par_px = perp.mean(axis=-1), par.mean(axis=-1)
    return (
        bin_statistics(perp_px, theta_centre, angles_deg, half_width_deg)[0],
        bin_statistics(par_px, theta_centre, angles_deg, half_width_deg)[0],
    )


def _s_fraction(source: Source, to_sky: np.ndarray) -> np.ndarray:
    """Fraction of the source's radiance from ``to_sky`` polarized perpendicular to the incidence plane.

    The field rule of the ``polarized_source`` emitter, for a level water surface.
    """
    travel = -to_sky
    axis = np.asarray(SOURCE_AXIS)
    ref = axis - (travel @ axis)[..., None] * travel
    ref /= np.linalg.norm(ref, axis=-1, keepdims=True)
    a = np.radians(source.angle_deg)
    fld = np.cos(a) * ref + np.sin(a) * np.cross(travel, ref)
    s_dir = np.cross([0.0, 0.0, 1.0], travel)
    s_dir /= np.maximum(np.linalg.norm(s_dir, axis=-1, keepdims=True), 1e-12)
    return np.asarray((1 - source.dop) / 2 + source.dop * np.sum(fld * s_dir, -1) ** 2)


def _source_transmittance(source: Source, n: float, mu: np.ndarray, to_sky: np.ndarray) -> np.ndarray:
    frac_s = _s_fraction(source, to_sky)
    t_s, t_p = physics.fresnel_transmittance(np.arccos(mu), 1.0, n)
    return np.asarray(frac_s * t_s + (1 - frac_s) * t_p)


def entering_flux(source: Source, n: float, samples: int = 256) -> float:
    """Cosine-weighted flux entering the water from ``source``, over pi [radiance].

    Integrates the source's s and p parts over the sky hemisphere, with the
    field rule of the ``polarized_source`` emitter.
    """
    mu, to_sky, d_omega = hemisphere_quadrature(samples)
    entering = _source_transmittance(source, n, mu, to_sky)
    return float(np.sum(entering * mu * d_omega) / np.pi)


def source_transmittance(source: Source, n: float, azimuths: int = 128) -> rt.Transmittance:
    """``theta_air -> t``: the source's Fresnel transmittance averaged over azimuth [-]."""
    phi = (np.arange(azimuths) + 0.5) * (2 * np.pi / azimuths)

    def transmittance(theta: np.ndarray) -> np.ndarray:
        th = np.asarray(theta, dtype=float)[..., None]
        to_sky = np.stack(
            np.broadcast_arrays(np.sin(th) * np.cos(phi), np.sin(th) * np.sin(phi), np.cos(th)), -1
        )
        return _source_transmittance(source, n, np.cos(th), to_sky).mean(axis=-1)

    return transmittance
