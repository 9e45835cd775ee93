"""Processed frames of a dataset: each frame's geometry computed once, then read by every consumer.

:class:`GeometryCache` holds :class:`~polarwater_detector.pipeline.FrameGeometry` per image path for one
calibration and one :class:`~polarwater_detector.config.PipelineConfig`; :func:`processed_frames`
and :func:`split_frames` are the one loop over frames that training, evaluation, the temporal
history, the ground-truth report and the example figures share. Several feature sets or models scoring
the same frames (Table I, the ablations) share one cache, so no frame's geometry is computed twice.
"""

from __future__ import annotations

import logging
from collections import OrderedDict
from collections.abc import Iterable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from polarwater_detector.calibration import StereoCalibration, load_calibration
from polarwater_detector.config import PipelineConfig
from polarwater_detector.dataset import DofpReadouts, FrameRecord, Names, load_dofp_frame, load_split
from polarwater_detector.errors import NoGroundError
from polarwater_detector.ground import GroundPlane
from polarwater_detector.images import frame_index, read_mask, read_stereo_frame
from polarwater_detector.pipeline import FrameGeometry, process_geometry

logger = logging.getLogger(__name__)

DEFAULT_CACHE_BYTES = 2 << 30
"""Geometry kept in memory by default [bytes]; the least recently used frames are dropped beyond it."""


@dataclass(frozen=True)
class ProcessedFrame:
    """One frame after :func:`~polarwater_detector.pipeline.process_geometry`.

    Attributes
    ----------
    path : pathlib.Path
        Side-by-side image.
    geometry : FrameGeometry or None
        None when the frame is flagged.
    flagged : str or None
        Why the frame has no usable ground, else None.
    """

    path: Path
    geometry: FrameGeometry | None
    flagged: str | None = None


class GeometryCache:
    """Frame geometry by image path, for one calibration and pipeline configuration.

    Parameters
    ----------
    calib : StereoCalibration
        Calibration of every frame read through the cache.
    config : PipelineConfig
        Pipeline settings of every frame.
    max_bytes : int
        Memory bound [bytes]; beyond it the least recently used frames are evicted (and would be
        recomputed if asked for again). 0 keeps nothing.
    readouts : DofpReadouts, optional
        How a DoFP rig's raws are read (each sequence's record, or a pattern order for all,
        ``--dofp-pattern``); the readouts used are kept there.

    Attributes
    ----------
    computed : int
        Frames whose geometry was computed (a test that nothing is computed twice reads it).
    homographies : dict
        Ground homographies between frames, aligned once for every model that scores them
        (:class:`~polarwater_detector.temporal.TemporalFilter`'s ``homographies``; kept with the planes).

    With ``config.track_plane`` > 0, a frame's plane refinement starts from the plane of the nearest
    frame already computed in the same folder, at most ``track_plane`` frame numbers away
    (:attr:`~polarwater_detector.config.PipelineConfig.track_plane`); the planes are kept when the
    geometry is evicted.
    """

    def __init__(
        self,
        calib: StereoCalibration,
        config: PipelineConfig,
        max_bytes: int = DEFAULT_CACHE_BYTES,
        readouts: DofpReadouts | None = None,
    ) -> None:
        if not isinstance(config, PipelineConfig):
            raise TypeError(f"config must be a PipelineConfig, got {type(config).__name__}")
        self.calib, self.config, self.max_bytes = calib, config, max_bytes
        self.readouts = DofpReadouts() if readouts is None else readouts
        self.computed = 0
        self._frames: OrderedDict[Path, ProcessedFrame] = OrderedDict()
        self._bytes = 0
        self._planes: dict[Path, dict[int, GroundPlane]] = {}  # folder -> frame number -> plane
        self.homographies: dict[Any, Any] = {}  # the temporal filter's alignments (TemporalFilter)

    @classmethod
    def for_dataset(
        cls,
        data_dir: str | Path,
        config: PipelineConfig,
        max_bytes: int = DEFAULT_CACHE_BYTES,
        readouts: DofpReadouts | None = None,
    ) -> GeometryCache:
        """Make a cache for the frames of the dataset ``data_dir`` (with its calibration file)."""
        return cls(load_calibration(data_dir), config, max_bytes, readouts)

    def get(self, path: str | Path) -> ProcessedFrame:
        """Return the processed frame at ``path``, computed on first use.

        Raises
        ------
        MissingFileError, DataError
            If the image is missing or unreadable or does not match the calibration.
        """
        key = Path(path).resolve()
        if key in self._frames:
            self._frames.move_to_end(key)
            return self._frames[key]
        # a DoFP rig's frame is its two raw mosaics: S0 pair and polarization (rectified as the views are)
        dofp = load_dofp_frame(key, (self.calib.height, self.calib.width), self.readouts, self.calib)
        if dofp is None:
            frame, polarization = read_stereo_frame(key, (self.calib.width, self.calib.height)), None
        else:
            frame, polarization = dofp.views, dofp.polarization
        self.computed += 1
        number = frame_index(key)
        try:
            geometry = process_geometry(
                frame, self.calib, self.config, str(path), self._start(key, number), polarization
            )
            processed = ProcessedFrame(Path(path), geometry)
            if number is not None:
                self._planes.setdefault(key.parent, {})[number] = geometry.plane
        except NoGroundError as exc:
            processed = ProcessedFrame(Path(path), None, str(exc))
        self._store(key, processed)
        return processed

    def _start(self, key: Path, number: int | None) -> GroundPlane | None:
        """The plane of the nearest computed frame within ``config.track_plane`` of frame ``number``."""
        reach = self.config.track_plane
        planes = self._planes.get(key.parent, {})
        if not reach or number is None or not planes:
            return None
        nearest = min(planes, key=lambda n: (abs(n - number), -n))
        return planes[nearest] if abs(nearest - number) <= reach else None

    def _store(self, key: Path, processed: ProcessedFrame) -> None:
        size = processed.geometry.nbytes() if processed.geometry is not None else 0
        if size > self.max_bytes:
            return
        self._frames[key] = processed
        self._bytes += size
        while self._bytes > self.max_bytes:
            _, dropped = self._frames.popitem(last=False)
            self._bytes -= dropped.geometry.nbytes() if dropped.geometry is not None else 0

    def check(self, calib: StereoCalibration, config: PipelineConfig) -> None:
        """Raise ValueError unless the cache was built for ``calib`` and ``config``."""
        if config != self.config:
            raise ValueError("the geometry cache was built with other pipeline settings than the model's")
        if calib != self.calib:
            raise ValueError(
                f"the geometry cache was built for calibration {self.calib.source}, not {calib.source}"
            )


def processed_frames(paths: Iterable[str | Path], cache: GeometryCache) -> Iterator[ProcessedFrame]:
    """Yield the processed frames of ``paths`` in order; a flagged one is logged as a warning."""
    for path in paths:
        processed = cache.get(path)
        if processed.flagged:
            logger.warning("%s: skipped, %s", path, processed.flagged)
        yield processed


@dataclass(frozen=True)
class SplitFrame:
    """A split-list record with its processed frame and, when not flagged, its water mask.

    Attributes
    ----------
    record : FrameRecord
        The split line.
    frame : ProcessedFrame
        Its geometry (or why it is flagged).
    truth : numpy.ndarray or None
        Boolean ``(H, W)`` ground-truth water mask of the left view, rectified with the views (nearest
        neighbour, by the left map) so that it shares their pixel grid; None for flagged frames.
    """

    record: FrameRecord
    frame: ProcessedFrame
    truth: np.ndarray | None


def split_frames(
    data_dir: str | Path,
    seq: Names,
    split: Names,
    cache: GeometryCache,
    remap: tuple[str, str] | list[tuple[str, str]] | None = None,
) -> Iterator[SplitFrame]:
    """Every line of ``<seq>_<split>.txt`` with its processed frame and mask (the loop all consumers share).

    Raises
    ------
    MissingFileError, DataError
        As :func:`~polarwater_detector.dataset.load_split` and :func:`~polarwater_detector.images.read_mask`.
    """
    records = load_split(data_dir, seq, split, remap)
    for record, frame in zip(records, processed_frames((r.image for r in records), cache), strict=True):
        truth = (
            None
            if frame.geometry is None
            else cache.calib.rectify_mask(read_mask(record.mask, frame.geometry.shape))
        )
        yield SplitFrame(record, frame, truth)
