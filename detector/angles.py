"""Step 4: per-pixel reflection angle theta and azimuth psi from the horizon line (Section IV-B).

The construction (Fig. 4): O camera centre, C principal point, R the pixel,
I3 the horizon point above R, I4 the foot of the perpendicular from R to the
horizon, I1 / I2 the same for C; omega is the horizon's angle to the rows.
The water surface is assumed parallel to the plane through O and the horizon.
"""

from __future__ import annotations

import numpy as np

from detector.ground import Horizon


def _grid(shape: tuple[int, int]) -> tuple[np.ndarray, np.ndarray]:
    if len(shape) != 2 or min(shape) <= 0:
        raise ValueError(f"shape must be a positive (H, W), got {shape}")
    v, u = np.mgrid[0 : shape[0], 0 : shape[1]].astype(np.float64)
    return u, v


def reflection_angle(
    horizon: Horizon, shape: tuple[int, int], focal_px: float, cx: float, cy: float
) -> np.ndarray:
    """Reflection (incidence) angle ``theta = pi/2 - alpha`` per pixel (eqs. RI4, OR, OI4, uI4, gamma).

    ``alpha`` is the angle R-O-I4 from the cosine rule
    ``alpha = arccos((OR^2 + OI4^2 - RI4^2) / (2 OR OI4))``.

    Parameters
    ----------
    horizon : Horizon
        Horizon line in the view [px].
    shape : tuple of int
        View size ``(H, W)`` [px].
    focal_px : float
        Focal length f = OC [px].
    cx, cy : float
        Principal point C [px].

    Returns
    -------
    numpy.ndarray
        ``(H, W)`` float32 theta [rad]: pi/2 at the horizon, smaller towards the car;
        NaN on and above the horizon.
    """
    if focal_px <= 0:
        raise ValueError(f"focal_px must be positive, got {focal_px}")
    u, v = _grid(shape)
    omega = horizon.omega
    ri4 = (v - horizon.v_at(u)) * np.cos(omega)  # RI4
    o_r = np.sqrt(focal_px**2 + (cx - u) ** 2 + (cy - v) ** 2)  # OR
    u_i4 = u + ri4 * np.sin(omega)  # uI4
    v_i4 = v - ri4 * np.cos(omega)
    o_i4 = np.sqrt(focal_px**2 + (cx - u_i4) ** 2 + (cy - v_i4) ** 2)  # OI4
    cos_alpha = (o_r**2 + o_i4**2 - ri4**2) / (2.0 * o_r * o_i4)
    theta = np.pi / 2 - np.arccos(np.clip(cos_alpha, -1.0, 1.0))
    return np.where(ri4 > 0, theta, np.nan).astype(np.float32)


def azimuth_angle(horizon: Horizon, shape: tuple[int, int], focal_px: float, cx: float, cy: float) -> np.ndarray:
    """Azimuth ``psi = arctan(I2I4 / OI2)`` relative to the camera's forward direction (eqs. phi, uI2).

    ``I2I4 = CR cos(eta - omega)`` is the signed projection of CR on the horizon
    direction and ``OI2 = sqrt(OC^2 + CI2^2)`` with ``CI2 = (v_C - v_I1) cos(omega)``.

    Parameters
    ----------
    horizon, shape, focal_px, cx, cy
        As in :func:`reflection_angle`.

    Returns
    -------
    numpy.ndarray
        ``(H, W)`` float32 psi [rad], positive towards +u (right); NaN on and above the horizon.
    """
    if focal_px <= 0:
        raise ValueError(f"focal_px must be positive, got {focal_px}")
    u, v = _grid(shape)
    omega = horizon.omega
    ci2 = (cy - horizon.v_at(cx)) * np.cos(omega)  # CI2 from uI2
    o_i2 = np.sqrt(focal_px**2 + ci2**2)
    i2_i4 = (u - cx) * np.cos(omega) + (v - cy) * np.sin(omega)  # CR cos(eta - omega)
    psi = np.arctan(i2_i4 / o_i2)  # phi
    return np.where(horizon.below(shape), psi, np.nan).astype(np.float32)
