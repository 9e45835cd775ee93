"""Reading a dataset in the layout of :mod:`polarwater_detector.layout`: split lists and ground truth.

Split lists name an image, its mask and, optionally, earlier frames (newest first). The
published lists name earlier frames that do not exist (the off-road test list's
``../Dataset/Dataset/images/...``); such a frame is replaced by the frame on disk with the
same number, next to the listed image, and one warning counts the lines affected.
"""

from __future__ import annotations

import logging
import zipfile
import zlib
from collections.abc import Sequence
from dataclasses import dataclass, replace
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
from polarwater_detector import layout
from polarwater_detector.dofp import (
    DofpFrame,
    DofpReadout,
    Pattern,
    check_pattern,
    frame_from_raws,
    pattern_text,
    polarization_from_raw,
    read_raw,
)
from polarwater_detector.errors import ConfigError, DataError, MissingFileError
from polarwater_detector.features import RIGS, Polarization
from polarwater_detector.fileio import npz_bytes, read_json, read_text, write_bytes, write_npy
from polarwater_detector.images import frame_index, shifted_frame_path

if TYPE_CHECKING:
    from polarwater_detector.calibration import StereoCalibration

logger = logging.getLogger(__name__)


@dataclass(frozen=True)
class FrameRecord:
    """One line of a split list.

    Attributes
    ----------
    image : pathlib.Path
        Side-by-side frame.
    mask : pathlib.Path
        Ground-truth mask of the left view.
    earlier : tuple of pathlib.Path
        Earlier frames on disk, in the list's order (newest first), for temporal filtering; may be empty.
    seq : str
        Sequence name.
    data_dir : pathlib.Path
        Dataset folder (root of ``gt/``).
    listed_earlier : int
        Number of earlier frames the line names; ``len(earlier)`` of them were found.
    """

    image: Path
    mask: Path
    earlier: tuple[Path, ...]
    seq: str
    data_dir: Path
    listed_earlier: int = 0

    @property
    def index(self) -> int | None:
        """Frame number parsed from the image name."""
        return frame_index(self.image)

    @property
    def full_history(self) -> bool:
        """True when the line names earlier frames and all of them are on disk."""
        return self.listed_earlier > 0 and len(self.earlier) == self.listed_earlier

    def gt_path(self, kind: str) -> Path | None:
        """Return ``gt/<seq>/<kind>_%09d.<ext>`` when it exists (kinds: ``layout.GT_FILES``)."""
        if kind not in layout.GT_FILES:
            raise ValueError(f"kind must be one of {', '.join(layout.GT_FILES)}, got {kind!r}")
        if self.index is None:
            return None
        path = self.data_dir / layout.gt_path(self.seq, kind, self.index)
        return path if path.is_file() else None

    def gt_stokes_path(self, view: str = "left") -> Path | None:
        """Return the frame's Stokes file of ``view``: float32 when stored, else quantized, else None."""
        if view not in VIEWS:
            raise ValueError(f"view must be one of {', '.join(VIEWS)}, got {view!r}")
        return self.gt_path(f"stokes_float_{view}") or self.gt_path(f"stokes_{view}")


def parse_remap(text: str) -> tuple[str, str]:
    """Parse a ``OLD=NEW`` path-prefix remap (``--remap``).

    Raises
    ------
    ConfigError
        If there is no ``=`` or ``OLD`` is empty.
    """
    old, sep, new = text.partition("=")
    if not sep or not old:
        raise ConfigError(f"--remap must look like OLD=NEW, got {text!r}")
    return old, new


Remap = tuple[str, str] | list[tuple[str, str]] | None


Names = str | Sequence[str]


def load_split(data_dir: str | Path, seq: Names, split: Names, remap: Remap = None) -> list[FrameRecord]:
    """Read the split list ``<data_dir>/<seq>_<split>.txt``, or several, one after another.

    Parameters
    ----------
    data_dir : str or pathlib.Path
        Dataset folder.
    seq : str or sequence of str
        Sequence name, e.g. ``"on_road"`` (``"both_road"`` for the lists of every sequence, a
        scenario's name for its worlds of one role); several names read each one's list in turn
        (a held-out protocol's training worlds).
    split : str or sequence of str
        ``"train"`` or ``"test"`` (any name with a matching file); several read each in turn.
    remap : tuple of str or list of tuple, optional
        ``(old, new)`` prefix replacements applied to every path before resolving
        it against the list's folder (published lists use another machine's prefix); the
        first that matches a path applies.

    Returns
    -------
    list of FrameRecord
        Earlier frames missing on disk are replaced by the frame with the same number next to
        the listed image when it exists; one warning counts the lines affected.

    Raises
    ------
    MissingFileError
        If the list, or an image or mask it names, does not exist (a DoFP frame's image may be
        missing when its raws exist: :func:`dofp_raw_path`).
    DataError
        If a line has fewer than two paths or the list is empty.
    """
    data_dir = Path(data_dir)
    if not isinstance(seq, str) or not isinstance(split, str):
        seqs = [seq] if isinstance(seq, str) else list(seq)
        splits = [split] if isinstance(split, str) else list(split)
        if not seqs or not splits:
            raise DataError(f"{data_dir}: no split list named (sequences {seqs}, splits {splits})")
        return [r for s in seqs for p in splits for r in load_split(data_dir, s, p, remap)]
    prefix = check_format(data_dir)
    list_path = data_dir / layout.list_name(seq, split)
    if not list_path.is_file():
        raise MissingFileError(f"split list not found: {list_path}")
    remaps = [remap] if isinstance(remap, tuple) else list(remap or [])
    if prefix:  # lists written with render --list-prefix name paths from another folder
        remaps.append((prefix, ""))
    records = []
    affected = still_short = 0
    for number, line in enumerate(read_text(list_path, "split list").splitlines(), start=1):
        fields = line.split()
        if not fields or fields[0].startswith("#"):
            continue
        if len(fields) < 2:
            raise DataError(f"{list_path}:{number}: expected 'image mask [earlier ...]'")
        image, mask, *listed = (_resolve(f, list_path.parent, remaps) for f in fields)
        for path in (image, mask):
            if not (frame_on_disk(path) if path is image else path.is_file()):
                raise MissingFileError(f"{list_path}:{number}: file not found: {path}")
        found = tuple(p for p in (_on_disk(path, image) for path in listed) if p is not None)
        affected += any(not frame_on_disk(path) for path in listed)
        still_short += len(found) < len(listed)
        records.append(FrameRecord(image, mask, found, _sequence(seq, mask), data_dir, len(listed)))
    if not records:
        raise DataError(f"split list is empty: {list_path}")
    if affected:
        logger.warning(
            "%s: %d of %d lines name earlier frames that are not on disk; used the frames of the same "
            "numbers next to each image, %d lines still lack some",
            list_path,
            affected,
            len(records),
            still_short,
        )
    return records


def check_format(data_dir: Path) -> str:
    """Refuse a polarwater dataset of another format version (``dataset.json``; real data has none).

    Returns the split lists' path prefix the record gives (``render --list-prefix``), else ''.
    """
    record = data_dir / layout.DATASET_FILE
    if record.is_file():
        data = layout.read_dataset_record(read_json(record, "dataset record"), str(record))
        return str(data.get("list_prefix", ""))
    return ""


def frame_on_disk(image: Path) -> bool:
    """Whether a frame is on disk: its image, or a DoFP rig's raws (:func:`dofp_raw_path`) without it."""
    return image.is_file() or dofp_raw_path(image) is not None


def _on_disk(listed: Path, image: Path) -> Path | None:
    """Find the listed earlier frame, else the frame of the same number next to ``image``, else None."""
    if frame_on_disk(listed):
        return listed
    number, current = frame_index(listed), frame_index(image)
    if number is None or current is None:
        return None
    candidate = shifted_frame_path(image, number - current)
    return candidate if candidate is not None and frame_on_disk(candidate) else None


def _sequence(seq: str, mask: Path) -> str:
    """Name the record's sequence: the mask's folder name under ``masks/``, else ``seq``.

    A combined list (``both_road``, or a scenario's worlds of one role) names several sequences.
    """
    return mask.parent.name if seq == layout.BOTH or mask.parent.parent.name == "masks" else seq


def load_gt_depth(path: Path, shape: tuple[int, int]) -> np.ndarray:
    """Load a ground-truth depth map [m]; sky (inf or 0) becomes NaN.

    Raises
    ------
    DataError
        If the array does not have shape ``shape``.
    """
    depth = load_gt_float(path, shape).astype(np.float32)
    depth[~np.isfinite(depth) | (depth <= 0)] = np.nan
    return depth


def load_gt_angles(path: Path, shape: tuple[int, int]) -> tuple[np.ndarray, np.ndarray]:
    """Load ground-truth reflection angle theta and azimuth psi [rad], each ``shape``."""
    angles = load_gt_float(path, (2, *shape))
    return angles[0].astype(np.float32), angles[1].astype(np.float32)


VIEWS = ("left", "right")
STOKES_PLANES = 3  # S0, S1, S2 (S3 is zero for everything in these scenes and is not stored)
HALF_MAX = float(np.finfo(np.float16).max)


def half_scale(peak: float) -> np.float32:
    """The power of two that brings ``peak`` [radiance] closest to float16's largest value, 65504.

    >>> float(half_scale(8.0)), float(half_scale(1e5)), float(half_scale(0.0))
    (4096.0, 0.5, 1.0)
    """
    if not np.isfinite(peak) or peak < 0:
        raise ValueError(f"peak must be finite and >= 0, got {peak}")
    return np.float32(1.0 if peak == 0 else 2.0 ** np.floor(np.log2(HALF_MAX / peak)))


def byte_planes(array: np.ndarray) -> np.ndarray:
    """Split an array's little-endian values into byte planes, ``(itemsize, *shape)`` uint8.

    The bytes of one significance lie together, so deflate finds the slowly varying high bytes'
    runs (a "shuffle" filter, as Blosc's and HDF5's); :func:`from_byte_planes` inverts it exactly.

    >>> byte_planes(np.array([1, 258], "<u2")).tolist()
    [[1, 2], [0, 1]]
    """
    array = np.ascontiguousarray(array, dtype=np.asarray(array).dtype.newbyteorder("<"))
    return np.ascontiguousarray(np.moveaxis(array.view(np.uint8).reshape(*array.shape, -1), -1, 0))


def from_byte_planes(planes: np.ndarray, dtype: np.dtype | type) -> np.ndarray:
    """Join the byte planes of :func:`byte_planes` back into values of ``dtype`` (little-endian)."""
    dtype = np.dtype(dtype).newbyteorder("<")
    if planes.dtype != np.uint8 or planes.ndim < 1 or planes.shape[0] != dtype.itemsize:
        raise ValueError(
            f"byte planes of {dtype} must be uint8 ({dtype.itemsize}, ...), got {planes.dtype} {planes.shape}"
        )
    values = np.ascontiguousarray(np.moveaxis(planes, 0, -1)).view(dtype)[..., 0]
    return values.astype(dtype.newbyteorder("="))


def _archive(path: Path, names: Sequence[str]) -> dict[str, np.ndarray]:
    """The arrays of a ground-truth ``.npz``, which must be exactly ``names``; DataError naming ``path``."""
    try:
        with np.load(path, allow_pickle=False) as archive:
            if not isinstance(archive, np.lib.npyio.NpzFile):
                raise DataError(f"{path}: expected an .npz archive, got one .npy array")
            found = sorted(archive.files)
            if found != sorted(names):
                raise DataError(f"{path}: expected the arrays {sorted(names)}, got {found}")
            return {name: archive[name] for name in names}
    except (OSError, ValueError, EOFError, zipfile.BadZipFile, zlib.error) as exc:
        raise DataError(f"unreadable ground-truth archive {path}: {exc}") from exc


def write_gt_float(path: Path, array: np.ndarray, delta: bool | None = None) -> str:
    """Write a float32 ground-truth layer (depth, angles) losslessly as a compressed ``.npz``; its SHA-256.

    The archive holds the values' byte planes (:func:`byte_planes`), with ``delta`` the float32
    bit patterns' differences along rows (modulo 2**32: smooth angles give small integers) taken
    first, and the shape; every value, inf and NaN included, reads back bit for bit
    (:func:`load_gt_float`). ``delta`` None takes the layer's
    (:data:`~polarwater_detector.layout.DELTA_LAYERS`).
    """
    path = Path(path)
    if path.suffix != ".npz":
        raise ValueError(f"{path}: a float ground-truth layer is an .npz")
    values = np.ascontiguousarray(array, dtype=np.float32)
    if values.ndim < 1:
        raise ValueError(f"{path}: expected an array of at least one axis, got a scalar")
    if delta is None:
        delta = any(path.name.startswith(f"{kind}_") for kind in layout.DELTA_LAYERS)
    bits = values.view(np.uint32)
    if delta:
        bits = np.diff(bits, axis=-1, prepend=np.uint32(0))  # wraps modulo 2**32
    arrays = {
        layout.FLOAT_BYTES: byte_planes(bits),
        layout.FLOAT_DELTA: np.asarray(bool(delta)),
    }
    return write_bytes(path, npz_bytes(arrays))


def load_gt_float(path: Path, shape: tuple[int, ...] | None = None) -> np.ndarray:
    """Load a float32 ground-truth layer written by :func:`write_gt_float` (float32, exact).

    Raises
    ------
    DataError
        If the file is unreadable, not the layer's format, or not of ``shape`` (any when None).
    """
    arrays = _archive(Path(path), (layout.FLOAT_BYTES, layout.FLOAT_DELTA))
    planes, delta = arrays[layout.FLOAT_BYTES], arrays[layout.FLOAT_DELTA]
    try:
        bits = from_byte_planes(planes, np.uint32)
    except ValueError as exc:
        raise DataError(f"{path}: {exc}") from None
    if delta.shape != () or delta.dtype != bool:
        raise DataError(f"{path}: the delta flag must be one bool, got {delta.dtype} {delta.shape}")
    if delta:
        bits = np.cumsum(bits, axis=-1, dtype=np.uint32)  # wraps modulo 2**32, as the writer's diff
    if shape is not None and bits.shape != tuple(shape):
        raise DataError(f"{path} has shape {bits.shape}, expected {tuple(shape)}")
    return bits.view(np.float32)


def write_gt_stokes(path: Path, stokes: np.ndarray) -> str:
    """Write one view's Stokes ground truth in its layer's format (by suffix); returns its SHA-256.

    ``.npz`` (:data:`~polarwater_detector.layout.STOKES_LAYERS`): a compressed archive, the same
    bytes for the same Stokes (:func:`~polarwater_detector.fileio.npz_bytes`), of each pixel and
    channel's S0, DoLP and AoLP (:data:`~polarwater_detector.layout.STOKES_ARRAYS`):

    * S0 as float16 times a power of two (``scale``), the largest that keeps the peak within
      float16's range: so the scaling is exact, and small values stay clear of float16's
      subnormals (11 significant bits);
    * DoLP = hypot(S1, S2) / S0 as uint16 multiples of :data:`~polarwater_detector.layout.DOLP_STEP`
      (2**-12: within 1.2e-4 of float32's; within one step where a DoLP below half a step is
      stored as one step, so that a polarized pixel keeps its AoLP);
    * AoLP = atan2(S2, S1) / 2 in [0, pi) as uint16 multiples of pi /
      :data:`~polarwater_detector.layout.AOLP_LEVELS` (8192: within 1.9e-4 rad, at any DoLP);
    * the pixels these cannot hold (S0 <= 0 or among float16's subnormals, DoLP beyond 65535 steps)
      exactly, as float32 S0, S1, S2 (``exact``) at their flat indices into (H, W, 3)
      (``exact_index``).

    Each uint16 or float16 array is stored as its byte planes (:func:`byte_planes`), channel
    first. So DoLP and AoLP computed from the stored Stokes are within 1e-3 of float32's in
    every pixel. ``.npy`` (:data:`~polarwater_detector.layout.FLOAT_STOKES_LAYERS`): float32.

    Parameters
    ----------
    path : pathlib.Path
        ``gt/<seq>/stokes_<view>_%09d.npz`` or ``stokes_float_<view>_%09d.npy``.
    stokes : numpy.ndarray
        (H, W, 3 or 4, 3): S0, S1, S2 [, S3] x RGB [radiance]; only S0..S2 are written.

    Raises
    ------
    ValueError
        If the shape is not (H, W, 3 or 4, 3) or a value is not finite.
    """
    stokes = np.asarray(stokes)
    if stokes.ndim != 4 or stokes.shape[2] not in (3, 4) or stokes.shape[3] != 3:
        raise ValueError(f"{path}: expected Stokes images of shape (H, W, 3 or 4, 3), got {stokes.shape}")
    planes = stokes[:, :, :STOKES_PLANES, :]
    if not np.all(np.isfinite(planes)):
        raise ValueError(f"{path}: Stokes images with non-finite values")
    if path.suffix == ".npz":
        return write_bytes(path, npz_bytes(encode_stokes(planes)))
    if path.suffix == ".npy":
        return write_npy(path, planes, dtype=np.float32)
    raise ValueError(f"{path}: a Stokes layer is .npz (quantized) or .npy (float)")


def encode_stokes(planes: np.ndarray) -> dict[str, np.ndarray]:
    """The arrays of a quantized Stokes layer (:func:`write_gt_stokes`) of finite (H, W, 3, 3) Stokes."""
    s = np.asarray(planes, dtype=np.float64)
    s0, s1, s2 = s[:, :, 0], s[:, :, 1], s[:, :, 2]  # (H, W, 3) each
    scale = half_scale(float(np.abs(s0).max(initial=0.0)))
    half = (s0 * scale).astype(np.float16)
    with np.errstate(divide="ignore", invalid="ignore"):
        dolp = np.hypot(s1, s2) / s0
    steps = np.round(dolp / layout.DOLP_STEP)
    steps[(steps == 0) & (dolp > 0)] = 1  # a faint polarization keeps its angle
    normal = half >= np.finfo(np.float16).tiny  # float16's 11 bits: no subnormal, no S0 <= 0
    exact = ~normal | ~(steps <= np.iinfo(np.uint16).max)  # and a DoLP of 65535 steps at most
    steps[exact], half[exact] = 0, 0
    levels = layout.AOLP_LEVELS
    aolp = np.round(np.mod(0.5 * np.arctan2(s2, s1), np.pi) * (levels / np.pi)).astype(np.int64) % levels
    aolp[exact] = 0
    index = np.flatnonzero(exact)
    return {
        layout.STOKES_S0: byte_planes(np.moveaxis(half, -1, 0)),
        layout.STOKES_SCALE: np.asarray(scale, dtype=np.float32),
        layout.STOKES_DOLP: byte_planes(np.moveaxis(steps.astype(np.uint16), -1, 0)),
        layout.STOKES_AOLP: byte_planes(np.moveaxis(aolp.astype(np.uint16), -1, 0)),
        layout.STOKES_EXACT_INDEX: index.astype(np.int64),
        layout.STOKES_EXACT: np.moveaxis(planes, 2, -1).reshape(-1, STOKES_PLANES)[index].astype(np.float32),
    }


def decode_stokes(arrays: dict[str, np.ndarray], source: str) -> np.ndarray:
    """The float32 (H, W, 3, 3) Stokes of a quantized layer's arrays (:func:`encode_stokes`)."""
    scale = arrays[layout.STOKES_SCALE]
    if scale.shape != () or not (np.isfinite(scale) and scale > 0):
        raise DataError(f"{source}: quantized Stokes layer with scale {scale!r}")
    try:
        half = from_byte_planes(arrays[layout.STOKES_S0], np.float16)
        steps = from_byte_planes(arrays[layout.STOKES_DOLP], np.uint16)
        aolp = from_byte_planes(arrays[layout.STOKES_AOLP], np.uint16)
    except ValueError as exc:
        raise DataError(f"{source}: {exc}") from None
    if half.ndim != 3 or half.shape[0] != 3 or steps.shape != half.shape or aolp.shape != half.shape:
        shapes = f"{half.shape}, {steps.shape}, {aolp.shape}"
        raise DataError(f"{source}: S0, DoLP and AoLP planes of shapes {shapes}, expected (3, H, W) each")
    s0 = np.moveaxis(half, 0, -1).astype(np.float32) / np.float32(scale)
    dolp = np.moveaxis(steps, 0, -1).astype(np.float32) * np.float32(layout.DOLP_STEP)
    angle = np.moveaxis(aolp, 0, -1).astype(np.float64) * (2.0 * np.pi / layout.AOLP_LEVELS)
    polarized = s0 * dolp
    cos, sin = np.cos(angle).astype(np.float32), np.sin(angle).astype(np.float32)
    stokes = np.stack([s0, polarized * cos, polarized * sin], axis=2)
    index, exact = arrays[layout.STOKES_EXACT_INDEX], arrays[layout.STOKES_EXACT]
    size = s0.size
    if index.ndim != 1 or exact.shape != (index.size, STOKES_PLANES) or np.any((index < 0) | (index >= size)):
        raise DataError(f"{source}: exact pixels of shapes {index.shape}, {exact.shape} out of {size}")
    flat = np.moveaxis(stokes, 2, -1).reshape(-1, STOKES_PLANES)  # (H W 3, S) view order
    flat[index] = exact
    return np.ascontiguousarray(np.moveaxis(flat.reshape(*s0.shape, STOKES_PLANES), -1, 2))


def load_gt_stokes(path: Path, shape: tuple[int, int] | None = None) -> np.ndarray:
    """Load one view's Stokes ground truth: quantized ``.npz`` or float32 ``.npy`` (:func:`write_gt_stokes`).

    Parameters
    ----------
    path : pathlib.Path
        A Stokes layer's file (:meth:`FrameRecord.gt_stokes_path`).
    shape : tuple of int, optional
        The expected (H, W) [px]; any when None.

    Returns
    -------
    numpy.ndarray
        float32 (H, W, 3, 3): S0, S1, S2 x RGB [radiance].

    Raises
    ------
    DataError
        If the file is unreadable, is not the layer's format, or has another shape.
    """
    path = Path(path)
    if path.suffix == ".npz":
        array = decode_stokes(_archive(path, layout.STOKES_ARRAYS), str(path))
    else:
        array = _load_array(path, None)
    expected = None if shape is None else (*shape, STOKES_PLANES, 3)
    if array.ndim != 4 or array.shape[2:] != (STOKES_PLANES, 3) or (expected and array.shape != expected):
        raise DataError(f"{path} has shape {array.shape}, expected {expected or '(H, W, 3, 3)'}")
    return array.astype(np.float32)


def _load_array(path: Path, shape: tuple[int, ...] | None) -> np.ndarray:
    try:
        array = np.load(path, allow_pickle=False)
    except (OSError, ValueError, EOFError) as exc:
        raise DataError(f"unreadable array {path}: {exc}") from exc
    if not isinstance(array, np.ndarray):
        raise DataError(f"{path}: expected one .npy array, got an archive of several")
    if shape is not None and array.shape != tuple(shape):
        raise DataError(f"{path} has shape {array.shape}, expected {tuple(shape)}")
    return array


def _resolve(field: str, base: Path, remaps: list[tuple[str, str]]) -> Path:
    for old, new in remaps:
        if field.startswith(old):
            field = new + field[len(old) :]
            break
    path = Path(field)
    return path if path.is_absolute() else base / path


DOFP_RAW = "dofp_raw_left"
"""The left view's raw mosaic (uint16 PNG, as the camera gives it); ``dofp_raw_right`` is the right's.

A DoFP rig's frame is its two raws: the detector demosaics both (:mod:`polarwater_detector.dofp`)
into the S0 stereo pair and the left view's polarization. The simulator's other DoFP layers (angle
images, Stokes and DoLP/AoLP from the raw, the truth) and the side-by-side S0 frame
``video_<seq>/img_*`` are outputs for checking and viewing; the detector reads none of them."""


def dofp_raw_location(image: str | Path, side: str = "left") -> Path | None:
    """Where the raw mosaic of view ``side`` of a frame ``<data>/video_<seq>/img_%09d.<ext>`` lies.

    ``gt/<seq>/dofp_raw_<side>_%09d.png`` beside the frame's folder (:mod:`~polarwater_detector.layout`),
    whether or not it exists; None when the path is not a frame of the layout.

    >>> dofp_raw_location("data/video_on_road/img_000000007.png", "right").as_posix()
    'data/gt/on_road/dofp_raw_right_000000007.png'
    """
    if side not in VIEWS:
        raise ValueError(f"side must be one of {', '.join(VIEWS)}, got {side!r}")
    image = Path(image)
    folder, number = image.parent.name, frame_index(image)
    if not folder.startswith("video_") or number is None:
        return None
    return image.parent.parent / layout.gt_path(folder.removeprefix("video_"), f"dofp_raw_{side}", number)


def dofp_raw_path(image: str | Path, side: str = "left") -> Path | None:
    """The raw mosaic of view ``side`` of a frame (:func:`dofp_raw_location`), or None when it has none.

    A frame is a DoFP rig's when its left raw exists; its image ``img_*`` need not.
    """
    path = dofp_raw_location(image, side)
    return path if path is not None and path.is_file() else None


def dofp_frame_names(folder: str | Path) -> list[tuple[str, Path]] | None:
    """A DoFP sequence's frames from its left raws: ``(img_%09d, <folder>/img_%09d.png)``, else None.

    ``folder`` is a sequence's frame folder ``<data>/video_<seq>`` (which need not exist: a DoFP
    dataset may ship only the raws); None when ``gt/<seq>/`` holds no ``dofp_raw_left_*.png``.
    """
    folder = Path(folder)
    if not folder.name.startswith("video_"):
        return None
    seq = folder.name.removeprefix("video_")
    raws = (folder.parent / layout.gt_path(seq, DOFP_RAW, 0)).parent.glob(f"{DOFP_RAW}_*.png")
    numbers = sorted(n for n in (frame_index(p) for p in raws) if n is not None)
    if not numbers:
        return None
    return [(f"img_{n:09d}", folder.parent / layout.image_path(seq, n, "png")) for n in numbers]


def _dofp_record(path: Path, read: Any) -> Any:
    """The ``dofp`` object ``read`` finds in the JSON file ``path``, or None without the file or key."""
    if not path.is_file():
        return None
    return read(read_json(path, "DoFP camera record"))


def _scene_dofp(scene: Any) -> Any:
    polarizer = scene.get("camera", {}).get("polarizer", {}) if isinstance(scene, dict) else {}
    return polarizer.get("dofp") if isinstance(polarizer, dict) else None


def _calibration_dofp(record: Any) -> Any:
    return record.get(layout.CALIBRATION_DOFP) if isinstance(record, dict) else None


def dofp_readout(data_dir: str | Path, seq: str, pattern: Pattern | None = None) -> DofpReadout:
    """The DoFP camera of sequence ``seq``: its record, with the pattern order ``pattern`` when given.

    The record is ``camera.polarizer.dofp`` of ``meta/<seq>/scene.json`` or, without one, ``dofp``
    of the dataset's ``calibration.json`` (the simulator writes both; a real dataset either), e.g.
    ``{"pattern": [[90, 45], [135, 0]], "adc_bits": 12, "extinction_ratio": 300}``
    (:meth:`~polarwater_detector.dofp.DofpReadout.from_record`). When both exist their pattern
    orders must agree. ``pattern`` (``--dofp-pattern``) overrides the recorded order (and settles
    such a disagreement), and without any record gives a readout of that order with the defaults
    (12 bits, no extinction correction).

    Raises
    ------
    MissingFileError, DataError
        One line naming the file(s): no record and no ``pattern``, a bad record, or two that disagree.
    """
    data_dir = Path(data_dir)
    scene_file, calib_file = data_dir / layout.scene_path(seq), data_dir / layout.CALIBRATION_FILE
    scene = _dofp_record(scene_file, _scene_dofp)
    calib = _dofp_record(calib_file, _calibration_dofp)
    readouts = [
        DofpReadout.from_record(record, str(path))
        for record, path in ((scene, scene_file), (calib, calib_file))
        if record is not None
    ]
    if len(readouts) == 2 and readouts[0].pattern != readouts[1].pattern and pattern is None:
        raise DataError(
            f"{scene_file} (camera.polarizer.dofp.pattern {pattern_text(readouts[0].pattern)}) and "
            f"{calib_file} ({layout.CALIBRATION_DOFP}.pattern {pattern_text(readouts[1].pattern)}) disagree; "
            "choose one with --dofp-pattern"
        )
    if readouts:
        return readouts[0] if pattern is None else replace(readouts[0], pattern=pattern)
    if pattern is not None:
        return DofpReadout(pattern=pattern)
    raise MissingFileError(
        f"{scene_file}: no record of the DoFP camera of {seq} (camera.polarizer.dofp here, or "
        f"{layout.CALIBRATION_DOFP} in {calib_file}); give its pattern order with --dofp-pattern"
    )


class DofpReadouts:
    """Each DoFP sequence's readout (:func:`dofp_readout`), read once, with one pattern override.

    Parameters
    ----------
    pattern : Pattern, optional
        The pattern order to read every raw with (``--dofp-pattern``); None: each sequence's record.

    Attributes
    ----------
    used : dict
        ``<data_dir>/<seq>`` -> the readout its raws were read with (recorded with the results).
    """

    def __init__(self, pattern: Pattern | None = None) -> None:
        self.pattern = None if pattern is None else _pattern(pattern)
        self.used: dict[str, DofpReadout] = {}

    def get(self, data_dir: Path, seq: str) -> DofpReadout:
        """The readout of sequence ``seq`` of ``data_dir``."""
        key = str(Path(data_dir) / seq)
        if key not in self.used:
            self.used[key] = dofp_readout(data_dir, seq, self.pattern)
        return self.used[key]

    def patterns(self) -> dict[str, str]:
        """The pattern order each sequence was read with, ``"a,b,c,d"`` row-major, for a report."""
        return {key: pattern_text(readout.pattern) for key, readout in self.used.items()}


def _pattern(pattern: Pattern) -> Pattern:
    tile = check_pattern(pattern)
    return ((float(tile[0, 0]), float(tile[0, 1])), (float(tile[1, 0]), float(tile[1, 1])))


def _view_raw(path: Path, readout: DofpReadout, shape: tuple[int, int]) -> np.ndarray:
    """A view's raw mosaic of the view size ``shape`` (H, W); DataError naming the file otherwise."""
    raw = read_raw(path, readout)
    if raw.shape != tuple(shape):
        raise DataError(f"{path} has shape {raw.shape}, expected the view's {tuple(shape)}")
    return raw


def load_dofp_frame(
    image: str | Path,
    shape: tuple[int, int],
    readouts: DofpReadouts | None = None,
    calib: StereoCalibration | None = None,
) -> DofpFrame | None:
    """A DoFP frame's S0 stereo pair and left polarization from its two raws (:class:`~.dofp.DofpFrame`).

    Parameters
    ----------
    image : str or pathlib.Path
        The frame ``<data>/video_<seq>/img_%09d.<ext>`` (which need not exist).
    shape : tuple of int
        The view size ``(H, W)`` [px].
    readouts : DofpReadouts, optional
        The sequences' readouts (and a pattern override); by default each record's.
    calib : StereoCalibration, optional
        With raw ZED data, the left raw's Stokes images are rectified as the views are.

    Returns
    -------
    DofpFrame or None
        None when the frame has no left raw (a films rig, or a video).

    Raises
    ------
    MissingFileError, DataError
        If the right raw is missing, a raw or the camera's record is unreadable, or a raw is not ``(H, W)``.
    """
    left = dofp_raw_path(image)
    if left is None:
        return None
    right = dofp_raw_location(image, "right")
    assert right is not None  # a frame of the layout, as its left raw
    if not right.is_file():
        raise MissingFileError(
            f"{right}: the right view's raw mosaic is missing (the S0 pair is read from both)"
        )
    readout = (DofpReadouts() if readouts is None else readouts).get(
        left.parent.parent.parent, left.parent.name
    )
    raws = (_view_raw(left, readout, shape), _view_raw(right, readout, shape))
    try:
        return frame_from_raws(*raws, readout, calib)
    except ValueError as exc:  # a colour mosaic whose sides are not multiples of 4
        raise DataError(f"{left}: {exc}") from exc


def load_dofp_polarization(
    image: str | Path,
    shape: tuple[int, int],
    readout: DofpReadout | None = None,
    calib: StereoCalibration | None = None,
) -> Polarization | None:
    """The left view's DoLP and AoLP from its raw mosaic alone (a :class:`~.features.Polarization`).

    :func:`load_dofp_frame` reads a whole frame; this reads the left raw only (for checks and figures).
    ``readout`` defaults to the dataset's record (:func:`dofp_readout`); None without a left raw.

    Raises
    ------
    MissingFileError, DataError
        If the raw or the camera's record is unreadable, or the raw is not ``(H, W)``.
    """
    path = dofp_raw_path(image)
    if path is None:
        return None
    if readout is None:
        readout = dofp_readout(path.parent.parent.parent, path.parent.name)
    raw = _view_raw(path, readout, shape)
    try:
        return polarization_from_raw(raw, readout, calib)
    except ValueError as exc:  # a colour mosaic whose sides are not multiples of 4
        raise DataError(f"{path}: {exc}") from exc


def dataset_rig(data_dir: str | Path, seq: Names) -> str:
    """The rig that recorded sequence(s) ``seq`` of ``data_dir``: ``films`` or ``dofp``.

    Read from each sequence's ``meta/<seq>/scene.json`` (``camera.polarizer.rig``; a films rig's
    record leaves it out); a sequence without one is a DoFP rig's when the folder's
    ``calibration.json`` records a DoFP readout (``dofp``), else (real data) the paper's films rig.
    ``both_road`` reads every sequence of the folder.

    Raises
    ------
    DataError
        If the sequences were recorded by different rigs, or a record names an unknown rig.
    """
    data_dir = Path(data_dir)
    if isinstance(seq, str):
        seqs = (
            sorted(p.name.removeprefix("video_") for p in data_dir.glob(layout.FRAME_FOLDERS))
            if seq == layout.BOTH
            else [seq]
        )
    else:
        seqs = list(seq)
    rigs = {}
    calib_file = data_dir / layout.CALIBRATION_FILE
    default = "dofp" if _dofp_record(calib_file, _calibration_dofp) is not None else "films"
    for name in seqs:
        record = data_dir / layout.scene_path(name)
        rig = default
        if record.is_file():
            scene = read_json(record, "scene record")
            polarizer = scene.get("camera", {}).get("polarizer", {}) if isinstance(scene, dict) else {}
            rig = polarizer.get("rig", default) if isinstance(polarizer, dict) else default
        if rig not in RIGS:
            raise DataError(f"{record}: camera.polarizer.rig {rig!r} is not one of {', '.join(RIGS)}")
        rigs[name] = rig
    if len(set(rigs.values())) > 1:
        raise DataError(
            f"{data_dir}: sequences of different rigs ({rigs}); train and score one rig at a time"
        )
    return next(iter(rigs.values()), "films")
