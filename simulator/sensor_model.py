"""From rendered Stokes images to the 8-bit frames a polarized ZED camera records.

0. *Monte-Carlo denoising* (optional, on by default): Intel Open Image
   Denoise on the radiance behind each polarizer, so that render noise does
   not stand in for sensor noise (a real camera's ISP delivers clean images
   at these exposures). The Stokes ground truth is stored undenoised.
1. *Polarizer film*: a dichroic sheet in the lens plane, a partial linear
   polarizer with Mueller matrix (Collett, *Field Guide to Polarization*,
   2005, eq. 2.26) with principal transmittances ``k1`` (along its pass
   axis) and ``k2``, where ``k1`` is the film's maximum transmittance and
   ``efficiency = (k1 - k2) / (k1 + k2)``. The film absorbs the field along
   its absorption axis ``a`` (in the lens plane, at right angles to the pass
   axis); for a ray ``d`` the transmitted field is ``t = d x a`` (eq
   ``film_transmitted_field``), perpendicular to the ray and to ``a``. Each
   pixel's Stokes vector, rendered in Mitsuba's per-ray frame
   (``x = d x up``, ``y = -d x x``), is compared with ``t`` in that frame
   (:func:`film_angle_deg`); the recorded intensity is the first row of the
   Mueller matrix at that angle applied to (S0, S1, S2). On the optical axis
   ``t`` is the pass axis; off axis the vertical film's ``t`` leaves the
   per-ray y axis by ``atan(x y / sqrt(1 + x^2 + y^2))`` for normalized image
   coordinates (x, y): 17.3 deg at the ZED's corners.
2. *Camera response*: linear sRGB (Mitsuba's spectral film) to the white
   balanced RGB of a real camera (the Nikon D5100 sensitivities shipped with
   colour-science, through its ACES input transform), then exposure.
3. *Noise* (optional): shot noise (Poisson in electrons) and read noise, and
   the ZED's row stripes in dark areas that the paper reports.
4. *Encoding*: the sRGB transfer function and 8-bit quantization.
"""

from __future__ import annotations

from functools import cache
from typing import Any

import numpy as np
from polarwater_detector.srgb import (  # the one sRGB encoding, the detector's, re-exported
    SRGB_LINEAR_LIMIT,  # noqa: F401 (callers encode through this module)
    encode_8bit,  # noqa: F401
    srgb_encode,  # noqa: F401
)

CAMERA_MODEL = "Nikon 5100 (NPL)"
LEFT_POLARIZER_DEG = 0.0  # horizontal
RIGHT_POLARIZER_DEG = 90.0  # vertical


def polarizer_transmittances(max_transmittance: float, efficiency: float) -> tuple[float, float]:
    """Principal transmittances ``(k1, k2)`` of a partial polarizer [-].

    >>> k1, k2 = polarizer_transmittances(0.42, 0.999)
    >>> round(k1, 3), round(k2, 6)
    (0.42, 0.00021)
    """
    if not 0 < max_transmittance <= 1 or not 0 <= efficiency <= 1:
        raise ValueError("max_transmittance must lie in (0, 1] and efficiency in [0, 1]")
    return max_transmittance, max_transmittance * (1 - efficiency) / (1 + efficiency)


def polarizer_mueller(
    angle_deg: float, max_transmittance: float = 0.42, efficiency: float = 0.999
) -> np.ndarray:
    """4x4 Mueller matrix of a partial linear polarizer with its axis at ``angle_deg``.

    Angles count from the image's horizontal towards image-up, the frame of
    the ``stokes`` integrator.

    >>> m = polarizer_mueller(0.0, 1.0, 1.0)
    >>> (m @ [1.0, 1.0, 0.0, 0.0]).round(6).tolist()
    [1.0, 1.0, 0.0, 0.0]
    """
    k1, k2 = polarizer_transmittances(max_transmittance, efficiency)
    a, b, c = (k1 + k2) / 2, (k1 - k2) / 2, np.sqrt(k1 * k2)
    c2, s2 = np.cos(2 * np.radians(angle_deg)), np.sin(2 * np.radians(angle_deg))
    return np.array(
        [
            [a, b * c2, b * s2, 0.0],
            [b * c2, a * c2**2 + c * s2**2, (a - c) * c2 * s2, 0.0],
            [b * s2, (a - c) * c2 * s2, a * s2**2 + c * c2**2, 0.0],
            [0.0, 0.0, 0.0, c],
        ]
    )


def film_axes(camera: Any, pass_angle_deg: float) -> tuple[np.ndarray, np.ndarray]:
    """World pass and absorption axes of a film in ``camera``'s lens plane.

    ``pass_angle_deg`` counts from image-right towards image-up; the
    absorption axis is the pass axis turned by +90 deg in the lens plane.

    >>> from polarwater_simulator.camera import PinholeCamera
    >>> p, a = film_axes(PinholeCamera(), 90.0)  # vertical film, car looking along +x
    >>> (p.round(6) + 0.0).tolist(), (a.round(6) + 0.0).tolist()
    ([0.0, 0.0, 1.0], [0.0, 1.0, 0.0])
    """
    rotation = camera.rotation()
    right, up = rotation[:, 0], -rotation[:, 1]
    alpha = np.radians(pass_angle_deg)
    along = np.cos(alpha) * right + np.sin(alpha) * up
    across = -np.sin(alpha) * right + np.cos(alpha) * up
    return along, across


def film_angle_deg(rays: np.ndarray, camera_up: np.ndarray, absorption_axis: np.ndarray) -> np.ndarray:
    """Angle of a dichroic film's transmitted field in the per-ray Stokes frame [deg].

    The transmitted field is ``t = d x a`` (eq ``film_transmitted_field``) for
    ray direction ``d`` (..., 3) and absorption axis ``a``; the angle counts
    from the per-ray ``x = d x up`` towards ``y = -d x x``, the frame of
    Mitsuba's ``stokes`` integrator (``camera_up`` is the sensor's up axis).

    >>> d = np.array([[0.0, 0.0, 1.0]])
    >>> film_angle_deg(d, np.array([0.0, 1.0, 0.0]), np.array([1.0, 0.0, 0.0])).round(6).tolist()
    [90.0]
    """
    rays = np.asarray(rays, dtype=float)
    if rays.shape[-1] != 3:
        raise ValueError(f"expected ray directions (..., 3), got shape {rays.shape}")
    x = np.cross(rays, np.asarray(camera_up, dtype=float))
    y = np.cross(-rays, x)
    t = np.cross(rays, np.asarray(absorption_axis, dtype=float))
    angle = np.degrees(
        np.arctan2(
            np.sum(t * y, -1) / np.linalg.norm(y, axis=-1), np.sum(t * x, -1) / np.linalg.norm(x, axis=-1)
        )
    )
    return np.mod(angle, 180.0)  # a field axis, not a direction


def film_angles_deg(camera: Any, pass_angle_deg: float) -> np.ndarray:
    """Per-pixel film angle (H, W) [deg] of a film with pass axis ``pass_angle_deg`` on ``camera``."""
    _, absorption = film_axes(camera, pass_angle_deg)
    return film_angle_deg(camera.pixel_rays(), camera.up(), absorption)


def filtered_intensity(
    stokes: np.ndarray,
    angle_deg: float | np.ndarray,
    max_transmittance: float = 0.42,
    efficiency: float = 0.999,
) -> np.ndarray:
    """Intensity behind the polarizer for Stokes images (H, W, 4, C) -> (H, W, C).

    ``angle_deg`` is the film's angle in the Stokes frame, one for the image
    or one per pixel (H, W) (see :func:`film_angles_deg`).
    """
    stokes = np.asarray(stokes)
    if stokes.ndim != 4 or stokes.shape[2] != 4:
        raise ValueError(f"expected Stokes images of shape (H, W, 4, C), got {stokes.shape}")
    angle = np.broadcast_to(np.radians(np.asarray(angle_deg, dtype=float)), stokes.shape[:2])
    k1, k2 = polarizer_transmittances(max_transmittance, efficiency)
    mean, half = (k1 + k2) / 2, (k1 - k2) / 2
    c2, s2 = (half * np.cos(2 * angle))[..., None], (half * np.sin(2 * angle))[..., None]
    return mean * stokes[:, :, 0] + c2 * stokes[:, :, 1] + s2 * stokes[:, :, 2]


def film_intensity(
    stokes: np.ndarray,
    camera: Any,
    pass_angle_deg: float,
    max_transmittance: float = 0.42,
    efficiency: float = 0.999,
) -> np.ndarray:
    """Intensity behind a dichroic film in ``camera``'s lens plane, (H, W, 4, C) -> (H, W, C)."""
    angles = film_angles_deg(camera, pass_angle_deg)
    if angles.shape != np.shape(stokes)[:2]:
        raise ValueError(f"Stokes images {np.shape(stokes)[:2]} do not match the camera's {angles.shape}")
    return filtered_intensity(stokes, angles, max_transmittance, efficiency)


DENOISE_QUALITIES = ("high", "balanced", "fast")
"""OIDN's filter qualities (``render.denoise_quality``), slowest and best first."""


def denoise(
    linear: np.ndarray,
    albedo: np.ndarray | None = None,
    normal: np.ndarray | None = None,
    quality: str = "high",
) -> np.ndarray:
    """Intel Open Image Denoise (HDR mode, filter ``quality``) on an (H, W, 3) linear radiance image.

    ``albedo`` [0, 1] and ``normal`` [-1, 1], (H, W, 3) each, are OIDN's
    auxiliary guides: with them it keeps texture and edges that the noise
    would otherwise hide (it prefilters them, so a few samples suffice).
    """
    import pyoidn

    if quality not in DENOISE_QUALITIES:
        raise ValueError(f"denoise quality must be one of {', '.join(DENOISE_QUALITIES)}, got {quality!r}")
    image = np.ascontiguousarray(np.clip(linear, 0.0, None), dtype=np.float32)
    scale = float(np.percentile(image, 99)) or 1.0  # OIDN's HDR mode expects values around 1
    guides = [albedo, normal]
    if (albedo is None) != (normal is None):
        raise ValueError("give both albedo and normal guides, or neither")
    if albedo is not None and normal is not None:
        if albedo.shape != image.shape or normal.shape != image.shape:
            raise ValueError(f"guides must have the image's shape {image.shape}")
        guides = [np.ascontiguousarray(g, dtype=np.float32) for g in (np.clip(albedo, 0, 1), normal)]
    denoised = pyoidn.denoise(image / scale, guides[0], guides[1], hdr=True, quality=quality)
    return denoised.astype(np.float64) * scale


@cache
def srgb_to_camera_matrix(camera: str = CAMERA_MODEL) -> np.ndarray:
    """3x3 matrix from linear sRGB to the white-balanced RGB of ``camera``."""
    import colour
    from colour.characterisation import MSDS_CAMERA_SENSITIVITIES

    if camera not in MSDS_CAMERA_SENSITIVITIES:
        raise ValueError(f"unknown camera {camera!r}; choose one of {', '.join(MSDS_CAMERA_SENSITIVITIES)}")
    idt = colour.matrix_idt(MSDS_CAMERA_SENSITIVITIES[camera], colour.SDS_ILLUMINANTS["D65"])[0]
    srgb_to_aces = colour.matrix_RGB_to_RGB(
        colour.RGB_COLOURSPACES["sRGB"],
        colour.RGB_COLOURSPACES["ACES2065-1"],
        chromatic_adaptation_transform="CAT02",
    )
    matrix = np.linalg.inv(idt) @ srgb_to_aces
    return matrix / matrix.sum(axis=1, keepdims=True)  # keep white white


def camera_response(linear_srgb: np.ndarray, response: str = "camera", exposure: float = 1.0) -> np.ndarray:
    """Exposed linear camera RGB (H, W, 3), unclipped."""
    if response not in ("camera", "srgb"):
        raise ValueError(f"unknown response {response!r}; choose camera or srgb")
    rgb = np.asarray(linear_srgb, dtype=np.float64) * exposure
    return rgb @ srgb_to_camera_matrix().T if response == "camera" else rgb


def add_sensor_noise(
    linear: np.ndarray,
    rng: np.random.Generator,
    full_well_e: float = 8000.0,
    read_noise_e: float = 4.0,
    stripes: bool = False,
    stripe_amplitude: float = 0.02,
) -> np.ndarray:
    """Shot, read and optional dark-area row-stripe noise on linear values (1.0 = full well)."""
    electrons = np.clip(linear, 0.0, None) * full_well_e
    noisy = rng.poisson(electrons).astype(np.float64) + rng.normal(0.0, read_noise_e, linear.shape)
    out = noisy / full_well_e
    if stripes:
        rows = rng.normal(0.0, stripe_amplitude, (linear.shape[0], 1, 1))
        darkness = np.clip(1.0 - 4.0 * linear.mean(axis=-1, keepdims=True), 0.0, 1.0)
        out = out + rows * darkness
    return out
