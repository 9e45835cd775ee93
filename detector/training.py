"""Training the detector on a dataset split: sample labelled ground pixels, fit the two mixtures."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np
from polarwater_detector.calibration import StereoCalibration, load_calibration
from polarwater_detector.config import DEFAULT_PIPELINE, PipelineConfig
from polarwater_detector.dataset import Names, dataset_rig
from polarwater_detector.errors import ConfigError, TrainingDataError
from polarwater_detector.features import DEFAULT_FEATURES, feature_rig, parse_features
from polarwater_detector.frames import GeometryCache, split_frames
from polarwater_detector.model import WaterModel, fit_water_model


def sample_pixels(
    features: np.ndarray, ground: np.ndarray, water: np.ndarray, per_class: int, rng: np.random.Generator
) -> tuple[np.ndarray, np.ndarray]:
    """Draw up to ``per_class`` water and not-water pixels below the horizon.

    Returns
    -------
    tuple of numpy.ndarray
        ``(M, F)`` features and ``(M,)`` boolean labels.
    """
    rows, labels = [], []
    for label in (True, False):
        index = np.flatnonzero(ground & (water == label))
        if index.size > per_class:
            index = rng.choice(index, per_class, replace=False)
        rows.append(features.reshape(-1, features.shape[-1])[index])
        labels.append(np.full(index.size, label))
    return np.concatenate(rows), np.concatenate(labels)


SEED_LIMIT = 2**32
"""Training seeds are validated to ``0 <= seed < 2**32``: scikit-learn's ``random_state`` width."""


def check_seed(seed: int, name: str = "seed") -> int:
    """Return ``seed`` if it is a training seed (``0 <= seed < 2**32``), else :class:`ConfigError`.

    >>> check_seed(7)
    7
    >>> check_seed(-1, "--seed")
    Traceback (most recent call last):
    polarwater_detector.errors.ConfigError: --seed must be an integer from 0 to 4294967295, got -1
    """
    if isinstance(seed, bool) or not isinstance(seed, int | np.integer) or not 0 <= seed < SEED_LIMIT:
        raise ConfigError(f"{name} must be an integer from 0 to {SEED_LIMIT - 1}, got {seed!r}")
    return int(seed)


def train(
    data_dir: str | Path,
    seq: Names,
    split: Names = "train",
    features: Sequence[str] | str = DEFAULT_FEATURES,
    seed: int = 0,
    n_components: int = 5,
    pixels_per_class: int = 3000,
    remap: tuple[str, str] | list[tuple[str, str]] | None = None,
    config: PipelineConfig = DEFAULT_PIPELINE,
    cache: GeometryCache | None = None,
    calib: StereoCalibration | None = None,
) -> WaterModel:
    """Train the detector on a dataset split.

    The views are rectified with the calibration and so is each mask (nearest neighbour, by
    the left map), so that features and labels share the rectified pixel grid.

    Parameters
    ----------
    data_dir : str or pathlib.Path
        Dataset folder (see :mod:`polarwater_detector.dataset`).
    seq, split : str
        Split list ``<seq>_<split>.txt``.
    features : sequence of str or str
        Feature set (names of :data:`polarwater_detector.features.FEATURE_NAMES`).
    seed : int
        Seed of pixel subsampling and of the mixtures.
    n_components : int
        Components per mixture.
    pixels_per_class : int
        Pixels sampled per class and frame.
    remap : tuple of str or list of tuple, optional
        Path-prefix remaps for the split list.
    config : PipelineConfig
        Pipeline settings, stored with the model (ignored when ``cache`` is given: the cache's).
    cache : GeometryCache, optional
        Geometry shared with other feature sets or models on the same frames.
    calib : StereoCalibration, optional
        Calibration to use (``--calib``) when no cache is given; by default the dataset's.

    Raises
    ------
    ConfigError
        If ``seed`` is not in ``[0, 2**32)`` (:func:`check_seed`), or the features need a DoFP rig's
        data and ``seq`` was recorded by the films rig. The model records the data's rig.
    TrainingDataError
        If the split has no water or no not-water pixels below the horizon, or every frame was flagged.
    """
    seed = check_seed(seed)
    names = parse_features(features)
    rig = dataset_rig(data_dir, seq)
    if feature_rig(names) not in (None, rig):
        raise ConfigError(
            f"{data_dir}: features {', '.join(names)} need a DoFP rig's data, but {seq} was recorded by "
            f"the {rig} rig (camera.polarizer.rig: dofp)"
        )
    if cache is None:
        cache = GeometryCache(load_calibration(data_dir) if calib is None else calib, config)
    rng = np.random.default_rng(seed)
    rows, labels = [], []
    water_pixels = ground_pixels = 0
    for item in split_frames(data_dir, seq, split, cache, remap):
        geometry = item.frame.geometry
        if geometry is None or item.truth is None:
            continue
        x, y = sample_pixels(geometry.features(names), geometry.ground, item.truth, pixels_per_class, rng)
        rows.append(x)
        labels.append(y)
        water_pixels += int(np.count_nonzero(item.truth & geometry.ground))
        ground_pixels += int(np.count_nonzero(geometry.ground))
    if not rows:
        raise TrainingDataError(f"{data_dir}: every frame of {seq}_{split} was flagged (no usable ground)")
    return fit_water_model(
        np.concatenate(rows),
        np.concatenate(labels),
        names,
        cache.calib,
        n_components,
        seed,
        cache.config,
        water_fraction=min(max(water_pixels / ground_pixels, 1e-6), 1 - 1e-6),
        rig=rig,
    )
