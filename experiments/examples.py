"""Example frames for the report: what the detector sees and decides, next to the truth."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
from polarwater_experiments.figures import plot_examples
from polarwater_experiments.runs import WITH_AZIMUTH, geometry_cache


def example_rows(data: Path, seq: str, count: int = 3) -> list[dict[str, Any]]:
    """Train on the train split, run on ``count`` test frames; panels for :func:`plot_examples`."""
    from polarwater_detector.dataset import load_gt_stokes
    from polarwater_detector.frames import split_frames
    from polarwater_detector.images import read_mask, read_stereo_frame
    from polarwater_detector.pipeline import classify
    from polarwater_detector.training import train

    cache = geometry_cache(data)
    calib = cache.calib
    model = train(data, seq, "train", features=WITH_AZIMUTH, cache=cache)
    items = list(split_frames(data, seq, "test", cache))
    rows = []
    for item in items[:: max(1, len(items) // count)][:count]:
        geometry = item.frame.geometry
        shape = (calib.height, calib.width)
        stokes_path = item.record.gt_stokes_path("left")
        stokes = None if stokes_path is None else load_gt_stokes(stokes_path).mean(-1)
        dolp = (
            np.zeros(shape)
            if stokes is None
            else np.hypot(stokes[..., 1], stokes[..., 2]) / np.maximum(stokes[..., 0], 1e-9)
        )
        if geometry is None:  # flagged: the rectified left view, nothing classified
            left = calib.rectify(*read_stereo_frame(item.record.image, (calib.width, calib.height)))[0]
            ratio, mask = np.ones(shape), np.zeros(shape, bool)
            truth = calib.rectify_mask(read_mask(item.record.mask, shape))
        else:
            detection = classify(geometry, model)
            left, ratio, mask = geometry.left, detection.likelihood_ratio, detection.mask
            truth = item.truth
        rows.append(
            {
                "left": left,
                "ratio": ratio,
                "mask": mask.astype(float),
                "truth": truth.astype(float),
                "dolp": dolp,
                "flagged": item.frame.flagged or "",  # why the frame was not classified, if it was not
            }
        )
    return rows


def write_examples(data: Path, seq: str, path: Path, count: int = 3) -> Path:
    """Plot :func:`example_rows` of ``data`` into ``path`` (PNG); returns the path."""
    return plot_examples(example_rows(data, seq, count), path)
