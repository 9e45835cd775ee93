"""The paper's stereo-polarization water detector (Nguyen, Milford, Mahony, ICRA 2017).

Modules, one per pipeline concept: :mod:`~polarwater_detector.dataset` and :mod:`~polarwater_detector.images`
(I/O), :mod:`~polarwater_detector.calibration`, :mod:`~polarwater_detector.stereo` (SGBM),
:mod:`~polarwater_detector.ground` (plane and horizon), :mod:`~polarwater_detector.warp`,
:mod:`~polarwater_detector.angles` (theta, psi), :mod:`~polarwater_detector.features`,
:mod:`~polarwater_detector.model` (GMMs), :mod:`~polarwater_detector.training`,
:mod:`~polarwater_detector.config`, :mod:`~polarwater_detector.pipeline` (geometry, then classification),
:mod:`~polarwater_detector.frames` (processed frames of a split, geometry cache),
:mod:`~polarwater_detector.temporal`, :mod:`~polarwater_detector.evaluate`,
:mod:`~polarwater_detector.geometry`,
:mod:`~polarwater_detector.geometry_errors` (fitted pose and angles against ground truth),
:mod:`~polarwater_detector.layout` (the dataset contract) and :mod:`~polarwater_detector.intrinsics`;
:mod:`~polarwater_detector.testing` holds test support only.
"""

from polarwater_detector.calibration import StereoCalibration, load_calibration
from polarwater_detector.config import PipelineConfig
from polarwater_detector.dataset import FrameRecord, load_split
from polarwater_detector.evaluate import evaluate
from polarwater_detector.features import DEFAULT_FEATURES, FEATURE_NAMES
from polarwater_detector.frames import GeometryCache
from polarwater_detector.model import WaterModel, load_model
from polarwater_detector.pipeline import Detection, FrameGeometry, classify, process_geometry
from polarwater_detector.training import train

__all__ = [
    "DEFAULT_FEATURES",
    "FEATURE_NAMES",
    "Detection",
    "FrameGeometry",
    "FrameRecord",
    "GeometryCache",
    "PipelineConfig",
    "StereoCalibration",
    "WaterModel",
    "classify",
    "evaluate",
    "load_calibration",
    "load_model",
    "load_split",
    "process_geometry",
    "train",
]
