"""Reading a dataset in the layout of :mod:`polarwater_detector.layout`: split lists and ground truth.

Split lists name an image, its mask and, optionally, earlier frames (newest first). The
published lists name earlier frames that do not exist (the off-road test list's
``../Dataset/Dataset/images/...``); such a frame is replaced by the frame on disk with the
same number, next to the listed image, and one warning counts the lines affected.
"""

from __future__ import annotations

import logging
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from polarwater_detector import layout
from polarwater_detector.errors import ConfigError, DataError, MissingFileError
from polarwater_detector.fileio import npz_bytes, read_json, read_text, write_bytes, write_npy
from polarwater_detector.images import frame_index, shifted_frame_path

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
        """Return the frame's Stokes file of ``view``: float32 when stored, else half-float, else None."""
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
        If the list, or an image or mask it names, does not exist.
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
            if not path.is_file():
                raise MissingFileError(f"{list_path}:{number}: file not found: {path}")
        found = tuple(p for p in (_on_disk(path, image) for path in listed) if p is not None)
        affected += any(not path.is_file() for path in listed)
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


def _on_disk(listed: Path, image: Path) -> Path | None:
    """Find the listed earlier frame, else the frame of the same number next to ``image``, else None."""
    if listed.is_file():
        return listed
    number, current = frame_index(listed), frame_index(image)
    if number is None or current is None:
        return None
    candidate = shifted_frame_path(image, number - current)
    return candidate if candidate is not None and candidate.is_file() else None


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
    depth = _load_array(path, shape).astype(np.float32)
    depth[~np.isfinite(depth) | (depth <= 0)] = np.nan
    return depth


def load_gt_angles(path: Path, shape: tuple[int, int]) -> tuple[np.ndarray, np.ndarray]:
    """Load ground-truth reflection angle theta and azimuth psi [rad], each ``shape``."""
    angles = _load_array(path, (2, *shape))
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


def write_gt_stokes(path: Path, stokes: np.ndarray) -> str:
    """Write one view's Stokes ground truth in its layer's format (by suffix); returns its SHA-256.

    ``.npz`` (:data:`~polarwater_detector.layout.STOKES_LAYERS`): a compressed archive, the same
    bytes for the same Stokes (:func:`~polarwater_detector.fileio.npz_bytes`), of the float16
    Stokes times a power of two (:data:`~polarwater_detector.layout.STOKES_ARRAY`) and that power
    (:data:`~polarwater_detector.layout.STOKES_SCALE`), the largest that keeps the peak within
    float16's range: so the scaling is exact, and small values stay clear of float16's subnormals.
    float16 keeps 11 significant bits, so DoLP and AoLP are within about 1e-3 of float32's. ``.npy``
    (:data:`~polarwater_detector.layout.FLOAT_STOKES_LAYERS`): float32.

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
        scale = half_scale(float(np.abs(planes).max(initial=0.0)))
        arrays: dict[str, np.ndarray] = {
            layout.STOKES_ARRAY: (planes * scale).astype(np.float16),
            layout.STOKES_SCALE: np.asarray(scale),
        }
        return write_bytes(path, npz_bytes(arrays))
    if path.suffix == ".npy":
        return write_npy(path, planes, dtype=np.float32)
    raise ValueError(f"{path}: a Stokes layer is .npz (half) or .npy (float)")


def load_gt_stokes(path: Path, shape: tuple[int, int] | None = None) -> np.ndarray:
    """Load one view's Stokes ground truth: half-float ``.npz`` or float32 ``.npy`` (:func:`write_gt_stokes`).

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
        try:
            with np.load(path, allow_pickle=False) as archive:
                names, expected_names = (
                    sorted(archive.files),
                    sorted((layout.STOKES_ARRAY, layout.STOKES_SCALE)),
                )
                if names != expected_names:
                    raise DataError(f"{path}: expected the arrays {expected_names}, got {names}")
                array, scale = archive[layout.STOKES_ARRAY], archive[layout.STOKES_SCALE]
        except (OSError, ValueError, EOFError) as exc:
            raise DataError(f"unreadable Stokes archive {path}: {exc}") from exc
        if array.dtype != np.float16 or scale.shape != () or not (np.isfinite(scale) and scale > 0):
            raise DataError(f"{path}: half-float Stokes layer holds {array.dtype} and scale {scale!r}")
        array = array.astype(np.float32) / np.float32(scale)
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
