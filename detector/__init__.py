"""The paper's stereo-polarization water detector (Nguyen, Milford, Mahony, ICRA 2017).

Modules, one per pipeline concept: :mod:`~detector.dataset` and :mod:`~detector.images`
(I/O), :mod:`~detector.calibration`, :mod:`~detector.stereo` (SGBM),
:mod:`~detector.ground` (plane and horizon), :mod:`~detector.warp`,
:mod:`~detector.angles` (theta, psi), :mod:`~detector.features`,
:mod:`~detector.model` (GMMs), :mod:`~detector.pipeline`,
:mod:`~detector.temporal`, :mod:`~detector.evaluate`, :mod:`~detector.geometry` and
:mod:`~detector.groundtruth` (pose ground truth), :mod:`~detector.synthetic` (test scenes).
"""

from detector.calibration import StereoCalibration, load_calibration
from detector.dataset import FrameRecord, load_split
from detector.evaluate import evaluate
from detector.features import DEFAULT_FEATURES, FEATURE_NAMES
from detector.model import WaterModel, load_model, train
from detector.pipeline import FrameResult, PipelineConfig, process_frame

__all__ = [
    "DEFAULT_FEATURES", "FEATURE_NAMES", "FrameRecord", "FrameResult", "PipelineConfig", "StereoCalibration",
    "WaterModel", "evaluate", "load_calibration", "load_model", "load_split", "process_frame", "train",
]
