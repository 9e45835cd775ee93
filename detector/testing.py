"""Test support (not part of the detector): ray-cast polarized stereo frames of a puddled road.

Like ``numpy.testing``, this module exists for the test suite and the detector benchmark; the
detector never imports it. A ray-cast renderer independent of the detector: each pixel's ray from the left
(or right, offset by the baseline) camera is intersected with the ground
``Y = h`` in a world frame (X right, Y down, Z forward). Ground texture is the
same in both views (diffuse, unpolarized); puddles are bright and grey through
the left (horizontal) polarizer, which passes the sky reflection, and dark and
saturated through the right (vertical) one, which blocks it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

import cv2
import numpy as np
from polarwater_detector import fileio, layout
from polarwater_detector.calibration import StereoCalibration
from polarwater_detector.intrinsics import ZED_BASELINE_M, ZED_HEIGHT_M, Intrinsics

_TEXTURE_EXTENT_M = (40.0, 160.0)  # lateral [-20, 20] m, forward [-10, 150] m
_TEXTURE_ORIGIN_M = (-20.0, -10.0)
_TEXEL_M = 0.04
WATER_LEFT_BGR = (205.0, 195.0, 185.0)
WATER_RIGHT_BGR = (110.0, 70.0, 40.0)
SKY_BGR = (235.0, 210.0, 180.0)


@dataclass(frozen=True)
class SyntheticCamera:
    """Stereo rig on a car.

    Attributes
    ----------
    intrinsics : Intrinsics
        Both views' pinhole model (default 320x180, f = 180 px, centred).
    baseline_m : float
        Baseline [m].
    height_m : float
        Camera height above the road [m].
    pitch_deg, roll_deg : float
        Pitch (positive down) and roll [deg], see :mod:`polarwater_detector.geometry`.
    """

    intrinsics: Intrinsics = field(default_factory=lambda: Intrinsics.zed(320, 180))
    baseline_m: float = ZED_BASELINE_M
    height_m: float = ZED_HEIGHT_M
    pitch_deg: float = 5.0
    roll_deg: float = 0.0

    def calibration(self) -> StereoCalibration:
        """Rectified calibration with the true pose."""
        return StereoCalibration.from_intrinsics(
            self.intrinsics,
            self.baseline_m,
            camera_height_m=self.height_m,
            pitch_deg=self.pitch_deg,
            roll_deg=self.roll_deg,
            source="synthetic",
        )

    def rays(self) -> np.ndarray:
        """``(H, W, 3)`` camera-frame ray directions ``((u - cx) / fx, (v - cy) / fy, 1)`` per pixel."""
        k = self.intrinsics
        v, u = np.mgrid[0 : k.height, 0 : k.width].astype(np.float64)
        return np.stack([(u - k.cx) / k.fx, (v - k.cy) / k.fy, np.ones_like(u)], axis=-1)

    def rotation(self) -> np.ndarray:
        """Camera-to-world rotation (columns = camera axes in the world frame)."""
        p, r = math.radians(self.pitch_deg), math.radians(self.roll_deg)
        pitch = np.array([[1, 0, 0], [0, math.cos(p), math.sin(p)], [0, -math.sin(p), math.cos(p)]])
        roll = np.array([[math.cos(r), -math.sin(r), 0], [math.sin(r), math.cos(r), 0], [0, 0, 1]])
        return pitch @ roll


@dataclass(frozen=True)
class EllipticalPuddle:
    """Elliptical puddle on the road; centre ``(x_m, z_m)`` and semi-axes [m] in the world frame."""

    x_m: float
    z_m: float
    half_width_m: float
    half_length_m: float


@dataclass(frozen=True)
class SyntheticFrame:
    """One rendered stereo frame: views, left water mask and left depth [m] (inf in the sky)."""

    left: np.ndarray
    right: np.ndarray
    water: np.ndarray
    depth: np.ndarray

    def side_by_side(self) -> np.ndarray:
        """Return the ``(H, 2W, 3)`` left|right frame."""
        return np.concatenate([self.left, self.right], axis=1)


def road_texture(seed: int = 0) -> np.ndarray:
    """Multi-scale noise texture of the road, ``(rows = forward, cols = lateral, 3)`` float32 BGR."""
    rng = np.random.default_rng(seed)
    shape = (int(_TEXTURE_EXTENT_M[1] / _TEXEL_M), int(_TEXTURE_EXTENT_M[0] / _TEXEL_M))
    noise = np.zeros(shape, np.float32)
    for cell, weight in ((1, 0.5), (4, 0.3), (16, 0.2)):
        coarse = rng.random((shape[0] // cell + 1, shape[1] // cell + 1)).astype(np.float32)
        noise += weight * cv2.resize(coarse, (shape[1], shape[0]), interpolation=cv2.INTER_LINEAR)
    base = np.array([95.0, 105.0, 115.0], np.float32)
    return base * (0.45 + 1.1 * noise[..., None])


def render(
    camera: SyntheticCamera,
    puddles: tuple[EllipticalPuddle, ...] = (),
    forward_m: float = 0.0,
    texture: np.ndarray | None = None,
    noise_sigma: float = 2.0,
    seed: int = 0,
) -> SyntheticFrame:
    """Render the left and right views after the car has driven ``forward_m`` [m].

    Parameters
    ----------
    camera : SyntheticCamera
        Rig and pose.
    puddles : tuple of EllipticalPuddle
        Puddles in road coordinates (fixed to the road, so they approach as the car drives).
    forward_m : float
        Distance driven [m].
    texture : numpy.ndarray, optional
        :func:`road_texture` output (made from ``seed`` when None).
    noise_sigma : float
        Std of additive image noise [grey levels].
    seed : int
        Seed of texture and noise.
    """
    texture = road_texture(seed) if texture is None else texture
    rng = np.random.default_rng(seed + 1)
    rot = camera.rotation()
    views, masks, depths = [], [], []
    for offset in (0.0, camera.baseline_m):
        centre = rot @ np.array([offset, 0.0, 0.0])
        ray = camera.rays() @ rot.T
        with np.errstate(divide="ignore", invalid="ignore"):
            t = np.where(ray[..., 1] > 1e-9, (camera.height_m - centre[1]) / ray[..., 1], np.inf)
        x = centre[0] + t * ray[..., 0]
        z = centre[2] + t * ray[..., 2] + forward_m
        ground = np.isfinite(t)
        map_x = np.where(ground, (x - _TEXTURE_ORIGIN_M[0]) / _TEXEL_M, -1).astype(np.float32)
        map_y = np.where(ground, (z - _TEXTURE_ORIGIN_M[1]) / _TEXEL_M, -1).astype(np.float32)
        image = cv2.remap(
            texture, map_x, map_y, cv2.INTER_LINEAR, borderMode=cv2.BORDER_CONSTANT, borderValue=SKY_BGR
        )
        image[~ground] = SKY_BGR
        water = np.zeros(ground.shape, bool)
        for puddle in puddles:
            water |= ground & (
                ((x - puddle.x_m) / puddle.half_width_m) ** 2 + ((z - puddle.z_m) / puddle.half_length_m) ** 2
                <= 1
            )
        colour = np.array(WATER_LEFT_BGR if offset == 0.0 else WATER_RIGHT_BGR, np.float32)
        shade = rng.random((int(water.sum()), 1), dtype=np.float32)
        image[water] = colour * (0.9 + 0.2 * shade)
        image += np.asarray(rng.normal(0.0, noise_sigma, image.shape), dtype=np.float32)
        views.append(np.clip(image, 0, 255).astype(np.uint8))
        masks.append(water)
        depths.append(np.where(ground, t, np.inf).astype(np.float32))
    return SyntheticFrame(left=views[0], right=views[1], water=masks[0], depth=depths[0])


def true_angles(camera: SyntheticCamera) -> tuple[np.ndarray, np.ndarray]:
    """Exact reflection angle theta and azimuth psi [rad] of the ground seen by the left camera.

    theta is the angle between each pixel ray and the ground normal; psi the signed
    angle, in the ground plane, from the optical axis' ground projection to the ray's
    (positive towards +u). NaN where the ray misses the ground.
    """
    normal = camera.rotation().T @ np.array([0.0, 1.0, 0.0])
    ray = camera.rays()
    ray /= np.linalg.norm(ray, axis=-1, keepdims=True)
    cos_theta = ray @ normal
    forward = np.array([0.0, 0.0, 1.0]) - normal[2] * normal
    forward /= np.linalg.norm(forward)
    right = np.cross(normal, forward)
    in_plane = ray - cos_theta[..., None] * normal
    psi = np.arctan2(in_plane @ right, in_plane @ forward)
    hit = cos_theta > 0
    return np.where(hit, np.arccos(np.clip(cos_theta, -1, 1)), np.nan), np.where(hit, psi, np.nan)


def write_dataset(
    out_dir: str | Path,
    camera: SyntheticCamera | None = None,
    seq: str = "synth",
    frames: int = 8,
    step_m: float = 0.4,
    seed: int = 0,
) -> Path:
    """Write a drive over a puddled road in the compact layout of :mod:`polarwater_detector.layout`.

    Even frames go to ``<seq>_train.txt``, odd ones to ``<seq>_test.txt``, as 2-column lines;
    also ``calibration.json``, ``dataset.json`` and ``gt/<seq>/depth|angles``.

    Parameters
    ----------
    out_dir : str or pathlib.Path
        Dataset folder (created).
    camera : SyntheticCamera, optional
        Rig and pose (default :class:`SyntheticCamera`).
    seq : str
        Sequence name.
    frames : int
        Number of frames.
    step_m : float
        Distance driven between frames [m].
    seed : int
        Seed of texture, puddle layout and noise.
    """
    camera = SyntheticCamera() if camera is None else camera
    out = Path(out_dir)
    sequence = layout.SequenceLayout(
        seq, layout="compact", image_format="png", history_frames=0, frames=frames, test_fraction=0.0
    )
    rng = np.random.default_rng(seed)
    puddles = tuple(
        EllipticalPuddle(
            float(rng.uniform(-3, 3)), float(z), float(rng.uniform(0.5, 1.2)), float(rng.uniform(1.0, 2.5))
        )
        for z in np.arange(6.0, 6.0 + frames * step_m + 40.0, 5.0)
    )
    texture = road_texture(seed)
    theta, psi = true_angles(camera)
    for i in sequence.rendered_frames:
        paths = {key: out / value for key, value in sequence.paths(i).items()}
        frame = render(camera, puddles, forward_m=i * step_m, texture=texture, seed=seed + i)
        fileio.write_image(paths["image"], frame.side_by_side())
        fileio.write_image(paths["mask"], frame.water.astype(np.uint8) * 255)
        fileio.write_npy(paths["depth"], frame.depth)
        fileio.write_npy(paths["angles"], np.stack([theta, psi]).astype(np.float32))
    for split, parity in (("train", 0), ("test", 1)):
        lines = [sequence.split_line(i) for i in sequence.listed_frames if i % 2 == parity]
        fileio.write_text(out / layout.list_name(seq, split), layout.list_text(lines))
    record = layout.calibration_record(
        camera.intrinsics,
        camera.baseline_m,
        camera_height_m=camera.height_m,
        pitch_deg=camera.pitch_deg,
        roll_deg=camera.roll_deg,
    )
    fileio.write_json(out / layout.CALIBRATION_FILE, record, sort_keys=False)
    fileio.write_json(
        out / layout.DATASET_FILE, layout.dataset_record({seq: sequence.describe()}), sort_keys=False
    )
    return out
