"""Image I/O: side-by-side stereo frames, ground-truth masks, videos and frame folders (OpenCV)."""

from __future__ import annotations

import contextlib
import logging
import os
import re
import sys
import tempfile
from collections.abc import Iterator
from pathlib import Path

import cv2
import numpy as np
from polarwater_detector.errors import DataError, MissingFileError

IMAGE_SUFFIXES = (".ppm", ".png", ".jpg", ".jpeg", ".bmp")
VIDEO_SUFFIXES = (".mp4", ".avi", ".mov", ".mkv")
VIEW_ASPECT = 16.0 / 9.0
_INDEX = re.compile(r"(\d+)(?=\.[^.]+$)")
logger = logging.getLogger(__name__)


def read_image(path: str | Path) -> np.ndarray:
    """Read a colour image as BGR uint8.

    Grey (one-channel) images are refused rather than silently expanded to three equal
    channels: the detector's saturation features would be zero on them. A grey picture
    already stored as three equal channels is read with a logged warning.

    Raises
    ------
    MissingFileError
        If the file does not exist.
    DataError
        If OpenCV cannot decode it, it is empty, not 8-bit, or grey (one channel).
    """
    image = _decode_colour_png(path)
    if image is not None:  # an 8-bit RGB(A) PNG, decoded by libpng with a faster inflate
        check_colour(image, str(path))
        return image
    image = _imread(path, cv2.IMREAD_UNCHANGED, "image")
    if image.dtype != np.uint8:
        raise DataError(f"{path}: a {image.dtype} image; frames must be 8-bit colour")
    if image.ndim == 2 or image.shape[2] == 1:
        raise DataError(f"{path}: a grey (one-channel) image; the detector needs colour frames")
    if image.shape[2] == 4:
        image = cv2.cvtColor(image, cv2.COLOR_BGRA2BGR)
    if image.shape[2] != 3:
        raise DataError(f"{path}: {image.shape[2]} channels; frames must be 3-channel colour")
    check_colour(image, str(path))
    return image


_PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"
_PNG_COLOUR_TYPES = {2: cv2.COLOR_RGB2BGR, 6: cv2.COLOR_RGBA2BGR}
"""IHDR colour types read by :func:`_decode_colour_png` (8-bit RGB and RGBA) and their conversion to BGR."""


def _decode_colour_png(path: str | Path) -> np.ndarray | None:
    """An 8-bit RGB or RGBA PNG as BGR uint8 by ``imagecodecs.png_decode``; None for any other file.

    ``imagecodecs``' libpng build decodes a rendered 2560x720 frame in about 25 CPU-ms against
    OpenCV's 35-37 (measured on a 2-core machine; most of it is the inflate),
    to the same pixels bit for bit (the tests check it). Anything else (other formats, grey, palette
    or 16-bit PNGs, a file it cannot decode, or no ``imagecodecs``) is left to OpenCV, whose messages
    name what is wrong with a file.
    """
    try:
        with open(path, "rb") as file:
            data = file.read(33)  # the signature and IHDR first: a PPM frame is not read twice
            if len(data) < 33 or not data.startswith(_PNG_SIGNATURE) or data[12:16] != b"IHDR":
                return None
            data += file.read()
    except OSError:
        return None
    bit_depth, colour_type = data[24], data[25]
    if bit_depth != 8 or colour_type not in _PNG_COLOUR_TYPES:
        return None
    try:
        import imagecodecs
    except ImportError:
        return None
    try:
        decoded = imagecodecs.png_decode(data)
    except Exception as exc:  # its errors vary with the damage; OpenCV reads the file again and says why
        logger.debug("%s: imagecodecs cannot decode it (%s); read by OpenCV", path, exc)
        return None
    channels = 3 if colour_type == 2 else 4
    if decoded.dtype != np.uint8 or decoded.ndim != 3 or decoded.shape[2] != channels:
        return None
    image: np.ndarray = cv2.cvtColor(decoded, _PNG_COLOUR_TYPES[colour_type])
    return image


_WARNED_GREY_FOLDERS: set[Path] = set()


def check_colour(image: np.ndarray, name: str, key: Path | None = None) -> bool:
    """Warn (log) about a grey picture stored as colour: B = G = R everywhere on a non-uniform image.

    Such a frame is read, and the warning is right rather than noise: the detector's default
    features include the views' saturation (``sat_l``, ``sat_r``), which is exactly 0 on it, so
    a model trained on colour frames scores it as nothing it has seen, and the masks would be
    wrong without a word. (A one-channel grey image is refused for the same reason; three
    equal channels are read, since a converted grey picture may be all a user has.) The
    warning is given once per ``key`` (default: the file's folder), not once per frame.
    Returns whether the frame looked grey.
    """
    middle = image[image.shape[0] // 2]  # one row decides a colour frame without a pass over all of it
    grey = bool(np.array_equal(middle[:, 0], middle[:, 1]) and np.array_equal(middle[:, 1], middle[:, 2]))
    if grey:
        b, g, r = image[..., 0], image[..., 1], image[..., 2]
        grey = bool(np.array_equal(b, g) and np.array_equal(g, r) and b.min() != b.max())
    key = Path(name).parent if key is None else key
    if grey and key not in _WARNED_GREY_FOLDERS:
        _WARNED_GREY_FOLDERS.add(key)
        logger.warning(
            "%s: B = G = R everywhere, a grey image stored as colour; the saturation features are 0, "
            "so the detector's scores are not those of a colour frame (said once per folder or video)",
            name,
        )
    return grey


def read_unchanged(path: str | Path, what: str) -> np.ndarray:
    """An image file as stored (any depth and channels: a 16-bit raw mosaic); errors name it as ``what``."""
    return _imread(path, cv2.IMREAD_UNCHANGED, what)


def _imread(path: str | Path, flags: int, what: str) -> np.ndarray:
    """``cv2.imread`` with one-line errors naming the file.

    What the image codecs print on stderr themselves (``libpng error: Read Error``) is
    captured: it ends the error message of an unreadable file, or is logged as a warning.
    """
    path = Path(path)
    if path.is_dir():
        raise DataError(f"{path}: a folder, not an {what} file")
    if not path.is_file():
        raise MissingFileError(f"{what} not found: {path}")
    with _codec_messages() as messages:
        image = cv2.imread(str(path), flags)
    if image is None or image.size == 0:
        detail = f" ({'; '.join(messages)})" if messages else ""
        raise DataError(f"unreadable or empty {what}: {path}{detail}")
    for message in messages:
        logger.warning("%s: %s", path, message)
    return image


@contextlib.contextmanager
def _codec_messages() -> Iterator[list[str]]:
    """Collect what C code writes to file descriptor 2 during the block, as lines."""
    lines: list[str] = []
    sys.stderr.flush()
    saved = os.dup(2)
    try:
        with tempfile.TemporaryFile() as sink:
            os.dup2(sink.fileno(), 2)
            try:
                yield lines
            finally:
                os.dup2(saved, 2)
                sink.seek(0)
                lines.extend(
                    line.strip() for line in sink.read().decode(errors="replace").splitlines() if line.strip()
                )
    finally:
        os.close(saved)


def split_side_by_side(
    frame: np.ndarray, view_size: tuple[int, int] | None = None, name: str = "frame"
) -> tuple[np.ndarray, np.ndarray]:
    """Split a side-by-side stereo frame into its left and right views.

    Parameters
    ----------
    frame : numpy.ndarray
        ``(H, 2W, 3)`` uint8 image, left view first.
    view_size : tuple of int, optional
        Expected ``(W, H)`` of one view [px]; without it the views must be 16:9 (ZED HD layout).
    name : str
        File name used in error messages.

    Raises
    ------
    DataError
        If the frame is not a colour uint8 image of the side-by-side layout.
    """
    if not isinstance(frame, np.ndarray) or frame.ndim != 3 or frame.shape[2] != 3 or frame.dtype != np.uint8:
        raise DataError(f"{name}: expected an HxWx3 uint8 colour image")
    height, width = frame.shape[:2]
    if view_size is not None:
        ok = (width, height) == (2 * view_size[0], view_size[1])
        expected = f"{2 * view_size[0]}x{view_size[1]}"
    else:
        ok = width % 2 == 0 and abs(width / 2 - VIEW_ASPECT * height) <= 1.0
        expected = "two 16:9 views side by side (e.g. 2560x720)"
    if not ok:
        raise DataError(f"{name}: {width}x{height} is not a side-by-side stereo frame, expected {expected}")
    half = width // 2
    return frame[:, :half], frame[:, half:]


def read_stereo_frame(
    path: str | Path, view_size: tuple[int, int] | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """Read ``img_%09d.ppm`` (or ``.png``) and split it into its views (:func:`split_side_by_side`)."""
    return split_side_by_side(read_image(path), view_size, name=str(path))


def read_mask(path: str | Path, shape: tuple[int, int]) -> np.ndarray:
    """Read a ground-truth mask (0 = not water, 255 = water) of the left view.

    A mask stored as 0 / 1, or with other grey levels, is read with a warning
    (:func:`mask_threshold`).

    Parameters
    ----------
    path : str or pathlib.Path
        ``left_mask_%09d.png``.
    shape : tuple of int
        Expected ``(H, W)`` of the left view [px].

    Returns
    -------
    numpy.ndarray
        Boolean ``(H, W)`` water mask.

    Raises
    ------
    MissingFileError, DataError
        Missing, unreadable, or of a size different from ``shape``.
    """
    mask = _imread(path, cv2.IMREAD_GRAYSCALE, "mask")
    if mask.shape != tuple(shape):
        raise DataError(f"mask {path} is {mask.shape[1]}x{mask.shape[0]}, left view is {shape[1]}x{shape[0]}")
    return mask >= mask_threshold(mask, Path(path))


_WARNED_MASK_FOLDERS: set[tuple[Path, str]] = set()


def mask_threshold(mask: np.ndarray, path: Path) -> int:
    """The grey level from which a mask's pixel is water, saying so when the mask is not 0 / 255.

    A mask of 0 and 255 (the layout's) is read silently, water from 128. A mask of 0 and 1 only
    (a common way to store labels) is read with 1 as water, and a mask with other grey levels
    from 128, each with one warning per folder: neither is scored as if it were a 0 / 255 mask
    without a word (a 0 / 1 mask read from 128 would hold no water at all).

    Parameters
    ----------
    mask : numpy.ndarray
        The mask's grey levels (uint8).
    path : pathlib.Path
        Its file, for the warning.

    Returns
    -------
    int
        1 for a 0 / 1 mask, else 128.
    """
    levels = np.unique(mask)
    if np.isin(levels, (0, 255)).all():
        return 128
    binary = bool(np.isin(levels, (0, 1)).all())
    key = (path.parent, "binary" if binary else "grey")
    if key not in _WARNED_MASK_FOLDERS:
        _WARNED_MASK_FOLDERS.add(key)
        if binary:
            logger.warning(
                "%s: mask stored as 0 / 1, not 0 / 255; 1 is read as water (and in this folder)", path
            )
        else:
            shown = ", ".join(str(int(v)) for v in levels[:6]) + (", ..." if levels.size > 6 else "")
            logger.warning(
                "%s: mask has grey levels other than 0 and 255 (%s); 128 and above are read as water "
                "(and in this folder)",
                path,
                shown,
            )
    return 1 if binary else 128


def frame_index(path: str | Path) -> int | None:
    """Return the frame number in a name like ``img_000001234.ppm``, or None."""
    match = _INDEX.search(Path(path).name)
    return int(match.group(1)) if match else None


def shifted_frame_path(path: str | Path, offset: int) -> Path | None:
    """Return the frame ``offset`` numbers away (``img_000000010.ppm``, -2: ``..._000000008.ppm``) or None."""
    path = Path(path)
    match = _INDEX.search(path.name)
    if match is None or int(match.group(1)) + offset < 0:
        return None
    number = f"{int(match.group(1)) + offset:0{len(match.group(1))}d}"
    return path.with_name(path.name[: match.start(1)] + number + path.name[match.end(1) :])


def folder_frames(folder: Path) -> list[tuple[str, Path]]:
    """Name the frames of a folder: ``img_%09d`` from the file's number, else the running count.

    Every name is checked to be given once, before any frame is read, so that no two inputs
    write the same output (``left_cam_000000001.png`` and ``right_cam_000000001.png``, or
    ``frame.png``, the first without a number, beside ``img_000000000.png``).

    Parameters
    ----------
    folder : pathlib.Path
        A folder of side-by-side frames.

    Returns
    -------
    list of (str, pathlib.Path)
        The frames' names and files, sorted by file name.

    Raises
    ------
    DataError
        No frames in the folder, or two files that would get the same name (both named).
    """
    files = sorted(p for p in folder.iterdir() if p.suffix.lower() in IMAGE_SUFFIXES)
    folders = [p for p in files if p.is_dir()]
    if folders:
        raise DataError(
            f"{folders[0]}: a folder named like a frame, not an image file; move it out of {folder}"
        )
    if not files:
        raise DataError(f"no frames ({', '.join(IMAGE_SUFFIXES)}) in folder {folder}")
    named: dict[str, Path] = {}
    for count, path in enumerate(files):
        index = frame_index(path)
        name = f"img_{count if index is None else index:09d}"
        if name in named:
            raise DataError(
                f"{folder}: {named[name].name} and {path.name} would both be written as frame {name}; "
                "give each frame its own number, or predict them separately"
            )
        named[name] = path
    return list(named.items())


def iter_frames(source: str | Path) -> Iterator[tuple[str, str, np.ndarray]]:
    """Yield ``(name, origin, side_by_side_frame)`` from a video file, a folder of frames or one image.

    Names are ``img_%09d`` taken from the file name when it holds a number, else the running count,
    each given once (:func:`folder_frames`); ``origin`` names the file (and frame, for videos) for
    messages.

    Raises
    ------
    MissingFileError, DataError
        For a folder, when called (no frames, or two files with one name); else while iterating.
    """
    source = Path(source)
    if source.is_dir():
        named = folder_frames(source)  # now, not at the first frame: before any output is written
        return ((name, str(path), read_image(path)) for name, path in named)
    return _iter_file(source)


def _iter_file(source: Path) -> Iterator[tuple[str, str, np.ndarray]]:
    """:func:`iter_frames` of a video or of one image."""
    if source.suffix.lower() in VIDEO_SUFFIXES:
        if not source.is_file():
            raise MissingFileError(f"video not found: {source}")
        if source.is_dir():
            raise DataError(f"{source}: a folder, not a video file")
        capture = _open_video(source)
        if capture is None:
            raise DataError(f"unreadable video: {source}")
        try:
            count, warned = 0, False
            while True:
                with _codec_messages() as messages:
                    ok, frame = capture.read()
                for message in messages:
                    logger.debug("%s frame %d: %s", source, count, message)
                if not ok:
                    break
                if not warned:  # once per video, not once per frame
                    warned = check_colour(frame, f"{source} frame {count}", key=source)
                yield f"img_{count:09d}", f"{source} frame {count}", frame
                count += 1
            if count == 0:
                raise DataError(f"video has no frames: {source}")
        finally:
            capture.release()
    else:
        index = frame_index(source)
        yield f"img_{0 if index is None else index:09d}", str(source), read_image(source)


def count_frames(source: str | Path) -> int | None:
    """Return the number of frames :func:`iter_frames` will yield, when cheap to know."""
    source = Path(source)
    if source.is_dir():
        return sum(1 for p in source.iterdir() if p.suffix.lower() in IMAGE_SUFFIXES)
    if source.suffix.lower() in VIDEO_SUFFIXES:
        capture = _open_video(source) if source.is_file() else None
        if capture is None:
            return None
        total = int(capture.get(cv2.CAP_PROP_FRAME_COUNT))
        capture.release()
        return total or None
    return 1


def _open_video(source: Path) -> cv2.VideoCapture | None:
    """Open a video with what ffmpeg and OpenCV print on stderr captured (logged at debug level).

    A corrupt file makes ffmpeg print its own lines (``moov atom not found``) before ours; they
    go to the debug log, and the caller's one line names the file. Returns None if unreadable.
    """
    with _codec_messages() as messages:
        capture = cv2.VideoCapture(str(source))
        opened = capture.isOpened()
    for message in messages:
        logger.debug("%s: %s", source, message)
    if not opened:
        capture.release()
        return None
    return capture
