"""Errors of the fitted geometry against synthetic ground truth (true camera pose, GT angle maps)."""

from __future__ import annotations

import math
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np
from polarwater_detector.calibration import StereoCalibration
from polarwater_detector.config import DEFAULT_PIPELINE, PipelineConfig
from polarwater_detector.dataset import load_gt_angles
from polarwater_detector.errors import DataError
from polarwater_detector.fileio import read_json
from polarwater_detector.frames import GeometryCache, ProcessedFrame, split_frames
from polarwater_detector.geometry import plane_from_pose, pose_from_plane
from polarwater_detector.ground import GroundPlane, Horizon
from polarwater_detector.layout import scene_path


def true_plane(calib: StereoCalibration) -> GroundPlane:
    """Ground disparity plane [px] of the calibration's true pose.

    Raises
    ------
    ValueError
        If the calibration lacks ``camera_height_m`` or ``pitch_deg``.
    """
    if calib.camera_height_m is None or calib.pitch_deg is None:
        raise ValueError(f"calibration {calib.source} has no camera_height_m / pitch_deg ground truth")
    return plane_from_pose(calib, calib.camera_height_m, calib.pitch_deg, calib.roll_deg or 0.0)


def pose_errors(plane: GroundPlane, calib: StereoCalibration) -> dict[str, float]:
    """Fitted-plane errors against the true pose.

    Returns
    -------
    dict
        ``height_m, pitch_deg, roll_deg`` (fitted), their ``*_error`` (fitted - true),
        ``horizon_row_error_px`` at the principal point's column and
        ``horizon_angle_error_deg``.
    """
    truth = true_plane(calib)
    assert calib.camera_height_m is not None and calib.pitch_deg is not None  # checked by true_plane
    height, pitch, roll = pose_from_plane(plane, calib)
    fitted_h, true_h = Horizon(plane.a, plane.b, plane.c), Horizon(truth.a, truth.b, truth.c)
    return {
        "height_m": height,
        "pitch_deg": pitch,
        "roll_deg": roll,
        "height_m_error": height - calib.camera_height_m,
        "pitch_deg_error": pitch - calib.pitch_deg,
        "roll_deg_error": roll - (calib.roll_deg or 0.0),
        "horizon_row_error_px": float(fitted_h.v_at(calib.cx) - true_h.v_at(calib.cx)),
        "horizon_angle_error_deg": math.degrees(fitted_h.omega - true_h.omega),
    }


def angle_errors(
    theta: np.ndarray, psi: np.ndarray, gt_theta: np.ndarray, gt_psi: np.ndarray
) -> dict[str, float | None]:
    """Mean and 95th-percentile absolute errors [deg] of theta and psi where both maps are finite."""
    out: dict[str, float | None] = {}
    for name, est, ref in (("theta", theta, gt_theta), ("psi", psi, gt_psi)):
        if est.shape != ref.shape:
            raise ValueError(f"{name}: estimate {est.shape} and ground truth {ref.shape} differ")
        err = np.degrees(np.abs(est - ref))[np.isfinite(est) & np.isfinite(ref)]
        out[f"{name}_mean_abs_deg"] = float(err.mean()) if err.size else None
        out[f"{name}_p95_abs_deg"] = float(np.percentile(err, 95)) if err.size else None
    return out


def frame_errors(
    frame: ProcessedFrame, calib: StereoCalibration, gt_angles_path: Path | None = None
) -> dict[str, Any]:
    """Return :func:`pose_errors` and, given ``gt/<seq>/angles_%09d.npy``, :func:`angle_errors` of a frame."""
    geometry = frame.geometry
    if geometry is None:
        return {"flagged": frame.flagged}
    errors: dict[str, Any] = pose_errors(geometry.plane, calib)
    if gt_angles_path is not None:
        errors.update(
            angle_errors(geometry.theta, geometry.psi, *load_gt_angles(gt_angles_path, geometry.shape))
        )
    return errors


def sequence_pose(calib: StereoCalibration, data_dir: str | Path, seq: str) -> StereoCalibration:
    """``calib`` with the true pose of sequence ``seq``: its ``meta/<seq>/scene.json`` camera when present.

    The sequences of one folder share the camera but may differ in pose (a scenario's worlds draw the
    rig's height, pitch and roll), so ``calibration.json`` leaves a differing pose out.
    """
    path = Path(data_dir) / scene_path(seq)
    if not path.is_file():
        return calib
    camera = read_json(path, "scene record").get("camera", {})
    try:
        pose = {k: float(camera[k]) for k in ("height_m", "pitch_deg", "roll_deg")}
    except (KeyError, TypeError, ValueError):
        raise DataError(f"{path}: camera.height_m, pitch_deg and roll_deg must be numbers") from None
    return replace(
        calib, camera_height_m=pose["height_m"], pitch_deg=pose["pitch_deg"], roll_deg=pose["roll_deg"]
    )


def split_errors(
    data_dir: str | Path,
    seq: str,
    split: str = "test",
    config: PipelineConfig = DEFAULT_PIPELINE,
    cache: GeometryCache | None = None,
) -> dict[str, Any]:
    """Per-frame :func:`frame_errors` over a split and their mean absolute values.

    Parameters
    ----------
    data_dir, seq, split
        Split list ``<seq>_<split>.txt`` of a synthetic dataset.
    config : PipelineConfig
        Pipeline settings (ignored when ``cache`` is given: the cache's).
    cache : GeometryCache, optional
        Geometry already computed for these frames (by training or evaluation).

    Returns
    -------
    dict
        ``frames`` (list of per-frame dicts with ``image``) and ``mean_abs`` (key -> mean |error|).
    """
    cache = GeometryCache.for_dataset(data_dir, config) if cache is None else cache
    poses: dict[str, StereoCalibration] = {}
    frames = []
    for item in split_frames(data_dir, seq, split, cache):
        record = item.record
        if record.seq not in poses:
            poses[record.seq] = sequence_pose(cache.calib, record.data_dir, record.seq)
        errors = frame_errors(item.frame, poses[record.seq], record.gt_path("angles"))
        frames.append({"image": str(record.image), **errors})
    keys = sorted(
        {
            k
            for f in frames
            for k, v in f.items()
            if k.endswith(("_error", "_error_px", "_error_deg", "_abs_deg")) and v is not None
        }
    )
    mean_abs = {k: float(np.mean([abs(f[k]) for f in frames if f.get(k) is not None])) for k in keys}
    return {"frames": frames, "mean_abs": mean_abs}
