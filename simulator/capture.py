"""The sensor-model stage: a view's Stokes images in, the 8-bit frame the camera records out.

It applies, in order, the polarizer film, the optional Monte-Carlo denoiser,
the camera response and exposure, optional sensor noise and the 8-bit
encoding (the physics lives in :mod:`polarwater_simulator.sensor_model`). It
takes a :class:`CaptureSettings` value, not the scene configuration.

A DoFP rig (``camera.polarizer.rig: dofp``) instead records each view with the
division-of-focal-plane sensor of :mod:`polarwater_simulator.dofp`
(:func:`capture_dofp`): the raw mosaic, its demosaiced angle images and Stokes
images, and the noise-free Stokes images in the sensor's axes (x right, y down).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Literal

import numpy as np
from polarwater_simulator import dofp, sensor_model
from polarwater_simulator.camera import PinholeCamera
from polarwater_simulator.dofp import DofpSensor
from polarwater_simulator.illumination import Illumination
from polarwater_simulator.ray_cache import film_angles
from polarwater_simulator.render import Guides, StereoStokes
from polarwater_simulator.scene_config import CameraConfig, NoiseConfig
from polarwater_simulator.world import stream

DenoiseQuality = Literal["high", "balanced", "fast"]  # sensor_model.DENOISE_QUALITIES


def exposure_scale(
    exposure: float, max_transmittance: float, efficiency: float, global_horizontal: float
) -> float:
    """Factor that maps a white diffuser under ``global_horizontal``, seen through the film, to ``exposure``.

    A white Lambertian diffuser has radiance ``E / pi``; an unpolarized beam
    passes the film with the mean principal transmittance ``(k1 + k2) / 2``.

    >>> round(exposure_scale(1.0, 1.0, 0.0, np.pi), 6)
    1.0
    """
    k1, k2 = sensor_model.polarizer_transmittances(max_transmittance, efficiency)
    return diffuser_exposure(exposure, (k1 + k2) / 2, global_horizontal)


def diffuser_exposure(exposure: float, mean_transmittance: float, global_horizontal: float) -> float:
    """Factor that maps a white diffuser under ``global_horizontal`` to ``exposure`` through a polarizer.

    ``mean_transmittance`` is the polarizer's for unpolarized light [-]: ``(k1 + k2) / 2`` for
    a film, ``t / 2`` for a DoFP pixel (:mod:`polarwater_simulator.dofp`).

    >>> round(diffuser_exposure(1.0, 0.5, np.pi), 6)
    2.0
    """
    if not global_horizontal > 0:
        raise ValueError(f"global_horizontal must be > 0, got {global_horizontal}")
    return exposure * np.pi / (global_horizontal * mean_transmittance)


@dataclass(frozen=True)
class CaptureSettings:
    """Everything the sensor model needs, as values."""

    max_transmittance: float
    efficiency: float
    response: str
    exposure: float  # the scale applied to linear radiance, see :func:`exposure_scale`
    denoise: bool
    noise: NoiseConfig
    dofp: DofpSensor | None = None  # a DoFP rig's sensor (its own noise and ADC); None: the films rig
    denoise_quality: DenoiseQuality = "high"  # OIDN's filter quality (render.denoise_quality)

    @classmethod
    def of(
        cls,
        camera: CameraConfig,
        denoise: bool,
        light: Illumination,
        denoise_quality: DenoiseQuality = "high",
    ) -> CaptureSettings:
        """Collect the settings from the camera, the denoiser's switch and quality, and the light."""
        pol = camera.polarizer
        sensor = pol.dofp.sensor() if pol.rig == "dofp" else None
        if sensor is not None:
            scale = diffuser_exposure(camera.exposure, sensor.transmittance / 2, light.global_horizontal)
        else:
            scale = exposure_scale(
                camera.exposure, pol.max_transmittance, pol.efficiency, light.global_horizontal
            )
        return cls(
            pol.max_transmittance,
            pol.efficiency,
            camera.response,
            scale,
            denoise,
            camera.noise,
            sensor,
            denoise_quality,
        )


def polarizer_image(
    stokes: np.ndarray,
    angle_deg: float | np.ndarray,
    settings: CaptureSettings,
    guides: Guides | None = None,
) -> np.ndarray:
    """Linear radiance (H, W, 3) behind the film, denoised (with ``guides``) if the settings say so.

    ``angle_deg`` is the film's angle in the Stokes frame, one or per pixel (H, W)
    (:func:`polarwater_simulator.sensor_model.film_angles_deg`).
    """
    s = settings
    linear = sensor_model.filtered_intensity(stokes, angle_deg, s.max_transmittance, s.efficiency)
    if s.denoise:
        albedo, normal = (guides.albedo, guides.normal) if guides else (None, None)
        linear = sensor_model.denoise(linear, albedo, normal, quality=s.denoise_quality)
    return linear


def record(linear: np.ndarray, settings: CaptureSettings, rng: np.random.Generator) -> np.ndarray:
    """Camera response, exposure, optional sensor noise and 8-bit encoding of a linear image."""
    exposed = sensor_model.camera_response(linear, settings.response, settings.exposure)
    noise = settings.noise
    if noise.enabled:
        exposed = sensor_model.add_sensor_noise(
            exposed, rng, noise.full_well_e, noise.read_noise_e, noise.stripes, noise.stripe_amplitude
        )
    return sensor_model.encode_8bit(exposed)


def capture(
    stokes: np.ndarray,
    angle_deg: float | np.ndarray,
    settings: CaptureSettings,
    rng: np.random.Generator,
    guides: Guides | None = None,
) -> np.ndarray:
    """Record Stokes images (H, W, 4, 3) behind the film: 8-bit RGB (H, W, 3)."""
    return record(polarizer_image(stokes, angle_deg, settings, guides), settings, rng)


def dofp_angle_maps(sensor: DofpSensor, shape: tuple[int, int], seed: int) -> tuple[np.ndarray, np.ndarray]:
    """The micro-polarizer angles (H, W) [deg] of the left and right DoFP camera, defects included.

    The defects are the cameras' own: drawn from the scene seed's ``dofp_defects`` stream, view
    0 (left) and 1 (right), the same for every frame.
    """
    left, right = (
        dofp.pixel_angles(shape, sensor.pattern, sensor.angle_sigma_deg, stream(seed, "dofp_defects", view))
        for view in (0, 1)
    )
    return left, right


def dofp_ray_angles(camera: PinholeCamera) -> np.ndarray:
    """The nominal 0, 45, 90, 135 deg micro-polarizers' angles (4, H, W) [deg] in the per-ray frame.

    Camera sign (towards image-down); each is a dichroic sheet in the sensor plane, so its
    angle is a film's (:func:`polarwater_simulator.sensor_model.film_angle_deg`) with the
    sign of y turned.
    """
    return np.stack([np.mod(-film_angles(camera, -angle), 180.0) for angle in dofp.ANGLES_DEG])


def capture_dofp(
    stokes: np.ndarray,
    angles_deg: np.ndarray,
    settings: CaptureSettings,
    rng: np.random.Generator | None,
    ray_angles_deg: np.ndarray | None = None,
) -> dict[str, np.ndarray]:
    """One DoFP view: rendered Stokes (H, W, 3 or 4, 3), stored frame, to the raw and what it gives back.

    The Stokes images pass the camera response and exposure (linear, so each Stokes
    component alike) and turn to the camera's sign of y. The sensor model
    (:func:`polarwater_simulator.dofp.raw_mosaic`) records them at the pixels' angles
    ``angles_deg`` (sensor axes, :func:`dofp_angle_maps`) taken to the per-ray frame by
    ``ray_angles_deg`` (:func:`dofp_ray_angles`; None: the sensor's axes, paraxial) and gives
    the ``raw`` mosaic; polanalyser demosaics it into the four ``angles`` images, the
    ``stokes`` and ``polarization`` (DoLP, AoLP) from the raw. ``truth`` is the noise-free
    Stokes in the sensor's axes (:func:`polarwater_simulator.dofp.sensor_frame_stokes`).
    ``image`` is the mean of the angle images (``t/2 S0``), 8-bit sRGB (mono: grey), as the
    detector makes it from the raw (:func:`polarwater_detector.dofp.s0_view`). The Monte-Carlo
    denoiser is not applied.
    """
    sensor = settings.dofp
    if sensor is None:
        raise ValueError("capture_dofp needs settings of a DoFP rig")
    exposed = sensor_model.camera_response(np.asarray(stokes)[:, :, :3], settings.response, settings.exposure)
    per_ray = dofp.stokes_to_camera_frame(exposed)
    if ray_angles_deg is None:
        ray_angles_deg = np.broadcast_to(np.reshape(dofp.ANGLES_DEG, (4, 1, 1)), (4, *per_ray.shape[:2]))
    analyzers = dofp.ray_frame_angles(angles_deg, ray_angles_deg, sensor.pattern)
    truth = dofp.sensor_frame_stokes(per_ray, ray_angles_deg)
    raw = dofp.raw_mosaic(per_ray, sensor, analyzers, rng)
    images = dofp.demosaic(raw, sensor.pattern, sensor.colour)
    from_raw = dofp.stokes_from_angle_images(images, sensor)
    return {
        "image": dofp.s0_view(images, sensor.readout),
        "raw": raw,
        "angles": images,
        "stokes": from_raw,
        "polarization": np.stack(dofp.polarization_products(from_raw)),
        "truth": truth,
    }


@dataclass(frozen=True)
class StereoFrame:
    """The recorded side-by-side frame (H, 2W, 3) RGB uint8, left | right, and the stage's time [s].

    ``layers`` are a DoFP rig's per-view layers (``dofp_<kind>_<side>``,
    :data:`polarwater_detector.layout.DOFP_LAYERS`); none for the films rig.
    """

    image: np.ndarray
    seconds: float
    layers: dict[str, np.ndarray] = field(default_factory=dict)


def capture_stereo(
    stokes: StereoStokes,
    cameras: tuple[PinholeCamera, PinholeCamera],
    settings: CaptureSettings,
    rng: np.random.Generator,
    dofp_angles: tuple[np.ndarray, np.ndarray] | None = None,
) -> StereoFrame:
    """Both views through their films in the lens plane (left horizontal, right vertical), side by side.

    A DoFP rig (``settings.dofp``) records both views with its sensor instead, at the
    micro-polarizer angles ``dofp_angles`` (:func:`dofp_angle_maps`).
    """
    start = time.perf_counter()
    if settings.dofp is not None:
        if dofp_angles is None:
            raise ValueError("a DoFP rig needs its cameras' angle maps (dofp_angle_maps)")
        views = {
            side: capture_dofp(view, angles, settings, rng, dofp_ray_angles(camera))
            for side, view, angles, camera in zip(
                ("left", "right"), (stokes.left, stokes.right), dofp_angles, cameras, strict=True
            )
        }
        image = np.concatenate([views["left"].pop("image"), views["right"].pop("image")], axis=1)
        layers = {
            f"dofp_{kind}_{side}": array for side, view in views.items() for kind, array in view.items()
        }
        return StereoFrame(image, time.perf_counter() - start, layers)
    guides = stokes.guides or (None, None)
    left_angles = film_angles(cameras[0], sensor_model.LEFT_POLARIZER_DEG)
    right_angles = film_angles(cameras[1], sensor_model.RIGHT_POLARIZER_DEG)
    left = capture(stokes.left, left_angles, settings, rng, guides[0])
    right = capture(stokes.right, right_angles, settings, rng, guides[1])
    return StereoFrame(np.concatenate([left, right], axis=1), time.perf_counter() - start)
