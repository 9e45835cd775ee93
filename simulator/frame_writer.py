"""The writer stage: one frame's layers in, the dataset's files out.

Each layer has its own writer (``LAYER_WRITERS``), keyed by the layer names of
:func:`polarwater_simulator.dataset.frame_paths`. The frame's metadata JSON is
written last; :mod:`polarwater_simulator.manifest` then records the frame's digests
(:func:`polarwater_simulator.manifest.frame_done`).
"""

from __future__ import annotations

import time
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any

import cv2
import numpy as np
from polarwater_detector import fileio
from polarwater_detector.dataset import write_gt_float, write_gt_stokes
from polarwater_detector.layout import (
    DOFP_LAYERS,
    FLOAT_STOKES_LAYERS,
    GUIDE_LAYERS,
    STOKES_LAYERS,
    ImageFormat,
)
from polarwater_simulator.dataset import frame_paths, write_json, write_npy, write_png
from polarwater_simulator.groundtruth import GroundTruth, kitti_disparity
from polarwater_simulator.render import StereoStokes


def _rgb_image(path: Path, rgb: np.ndarray) -> None:
    write_png(path, cv2.cvtColor(rgb, cv2.COLOR_RGB2BGR))


def _guides_npy(path: Path, guides: np.ndarray) -> None:
    fileio.write_npy(path, guides, dtype=np.float16)  # the render's guides are float16 already: exact


def _kitti_png(path: Path, disparity: np.ndarray) -> None:
    write_png(path, kitti_disparity(disparity))


LAYER_WRITERS: dict[str, Callable[[Path, np.ndarray], object]] = {
    **{kind: write_gt_stokes for kind in STOKES_LAYERS + FLOAT_STOKES_LAYERS},  # S0, S1, S2 (S3 is zero)
    **{kind: _guides_npy for kind in GUIDE_LAYERS},
    "image": _rgb_image,
    "mask": write_png,
    "depth": write_gt_float,  # lossless compressed .npz
    "disparity": _kitti_png,
    "instance": write_png,
    "angles": write_gt_float,
    **{f"dofp_raw_{side}": write_png for side in ("left", "right")},  # uint16 PNG
    **{kind: write_npy for kind in DOFP_LAYERS if not kind.startswith("dofp_raw_")},
}


def frame_layers(
    image: np.ndarray,
    stokes: StereoStokes | None,
    gt: GroundTruth,
    dofp: Mapping[str, np.ndarray] | None = None,
    stokes_layers: tuple[str, ...] = STOKES_LAYERS,
    guides: bool = True,
) -> dict[str, np.ndarray]:
    """Collect the arrays of one frame, by layer name.

    Without the Stokes layers if ``stokes`` is None; else with them as ``stokes_layers`` (left,
    right: :data:`~polarwater_detector.layout.STOKES_LAYERS` or ``FLOAT_STOKES_LAYERS``), and with
    the denoiser's guides (albedo and normal, (H, W, 6)) when ``guides`` and ``stokes`` holds them;
    with a DoFP rig's layers ``dofp`` (:attr:`polarwater_simulator.capture.StereoFrame.layers`)
    when given.
    """
    if stokes_layers not in (STOKES_LAYERS, FLOAT_STOKES_LAYERS):
        raise ValueError(f"Stokes layers {stokes_layers}: use {STOKES_LAYERS} or {FLOAT_STOKES_LAYERS}")
    views = {} if stokes is None else dict(zip(stokes_layers, (stokes.left, stokes.right), strict=True))
    if stokes is not None and stokes.guides is not None and guides:
        for name, guide in zip(GUIDE_LAYERS, stokes.guides, strict=True):
            views[name] = np.concatenate([guide.albedo, guide.normal], axis=-1)
    return {
        **views,
        "image": image,
        "mask": gt.mask,
        "depth": gt.depth,
        "disparity": gt.disparity,
        "instance": gt.instance,
        "angles": gt.angles,
        **(dofp or {}),
    }


def write_frame(
    out: Path,
    seq: str,
    frame: int,
    layers: dict[str, np.ndarray],
    meta: dict[str, Any],
    image_format: ImageFormat = "ppm",
) -> float:
    """Write the layers of ``frame`` (the image as ``image_format``), then its metadata; return [s].

    The metadata's ``files`` names exactly the layers written: every layer
    in ``layers`` and nothing else (a dataset may leave out, say, the Stokes
    images, and then its metadata does not list them).
    """
    start = time.perf_counter()
    paths = frame_paths(seq, frame, image_format)  # every layer's path; ``layers`` picks
    named = set(meta.get("files", {}))
    if named != set(layers) or not named <= set(LAYER_WRITERS):
        missing, extra = sorted(named - set(layers)), sorted(set(layers) - named)
        raise ValueError(f"frame {frame}: layers without data {missing}, data for unlisted layers {extra}")
    for name, writer in LAYER_WRITERS.items():
        if name in layers:
            writer(out / paths[name], layers[name])
    write_json(out / paths["meta"], meta)
    return time.perf_counter() - start
