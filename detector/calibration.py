"""Stereo calibration: ZED ``SN*.conf`` files, the generator's ``calibration.json``, nominal values.

All pipelines work on rectified views; :class:`StereoCalibration` holds the
rectified pinhole model shared by both views and, for ZED files, the raw
per-camera parameters needed to rebuild the rectification maps.
"""

from __future__ import annotations

import configparser
import functools
import math
from dataclasses import asdict, dataclass, replace
from pathlib import Path
from typing import Any

import cv2
import numpy as np
from polarwater_detector import layout
from polarwater_detector.errors import CalibrationError, MissingFileError
from polarwater_detector.fileio import parse_json
from polarwater_detector.intrinsics import ZED_BASELINE_M, ZED_HEIGHT, ZED_WIDTH, Intrinsics

POLARIZER_TOLERANCE_DEG = 1.0


@dataclass(frozen=True)
class RawStereo:
    """Unrectified ZED stereo pair: both cameras and the left-to-right pose.

    Attributes
    ----------
    left, right : Intrinsics
        Raw camera models (with radial distortion).
    rotation : tuple of float
        Rodrigues vector ``(RX, CV, RZ)`` [rad] from left to right camera.
    translation_m : tuple of float
        Translation ``(-BaseLine, TY, TZ)`` [m], OpenCV ``stereoRectify`` convention.
    """

    left: Intrinsics
    right: Intrinsics
    rotation: tuple[float, float, float]
    translation_m: tuple[float, float, float]

    @property
    def is_rectified(self) -> bool:
        """Tell whether the rig is ideal: equal undistorted cameras, no rotation, a horizontal baseline."""
        return (
            self.left == self.right
            and self.left.is_ideal
            and not any(self.rotation)
            and not any(self.translation_m[1:])
        )


@dataclass(frozen=True)
class StereoCalibration:
    """Rectified stereo pinhole model shared by the left and right views.

    Attributes
    ----------
    fx, fy : float
        Rectified focal lengths [px].
    cx, cy : float
        Rectified principal point [px].
    baseline_m : float
        Stereo baseline [m].
    width, height : int
        Size of one view [px].
    camera_height_m : float or None
        True camera height above the ground [m] (synthetic data only).
    pitch_deg : float or None
        True downward pitch of the optical axis [deg], positive = looking down.
    roll_deg : float or None
        True roll about the optical axis [deg], positive = clockwise as seen
        from behind the camera (the horizon then tilts counter-clockwise).
    source : str
        Where the values came from: the file and, for a ZED file, its resolution section, or
        ``"nominal"`` (printed by ``train``, ``evaluate`` and ``predict``).
    raw : RawStereo or None
        Raw ZED parameters when the views must be rectified.
    left_polarizer_deg, right_polarizer_deg : float
        Polarizer axes [deg] from the image's horizontal towards image-up. The detector needs
        the paper's rig, left horizontal (0) and right vertical (90); others are refused.
    """

    fx: float
    fy: float
    cx: float
    cy: float
    baseline_m: float
    width: int
    height: int
    camera_height_m: float | None = None
    pitch_deg: float | None = None
    roll_deg: float | None = None
    source: str = "nominal"
    raw: RawStereo | None = None
    left_polarizer_deg: float = 0.0
    right_polarizer_deg: float = 90.0

    def __post_init__(self) -> None:
        for name in ("fx", "fy", "baseline_m"):
            value = getattr(self, name)
            if not (isinstance(value, int | float) and math.isfinite(value) and value > 0):
                raise CalibrationError(
                    f"calibration {self.source}: {name} must be a positive number, got {value!r}"
                )
        if int(self.width) <= 0 or int(self.height) <= 0:
            raise CalibrationError(
                f"calibration {self.source}: view size must be positive, got {self.width}x{self.height}"
            )
        for name, size in (("cx", self.width), ("cy", self.height)):
            value = getattr(self, name)
            if not (isinstance(value, int | float) and math.isfinite(value) and 0 <= value <= size - 1):
                raise CalibrationError(
                    f"calibration {self.source}: {name} must lie inside the {size} px view, got {value!r}"
                )
        for name in ("camera_height_m", "pitch_deg", "roll_deg", "left_polarizer_deg", "right_polarizer_deg"):
            value = getattr(self, name)
            if value is not None and not math.isfinite(float(value)):
                raise CalibrationError(f"calibration {self.source}: {name} must be finite, got {value!r}")
        for angle, wanted in ((self.left_polarizer_deg, 0.0), (self.right_polarizer_deg, 90.0)):
            off = (float(angle) - wanted + 90.0) % 180.0 - 90.0
            if abs(off) > POLARIZER_TOLERANCE_DEG:
                raise CalibrationError(
                    f"calibration {self.source}: polarizers left {self.left_polarizer_deg:g} deg, right "
                    f"{self.right_polarizer_deg:g} deg; the detector needs left horizontal (0) and right "
                    f"vertical (90)"
                )

    @classmethod
    def from_intrinsics(cls, intrinsics: Intrinsics, baseline_m: float, **kwargs: Any) -> StereoCalibration:
        """Build a rectified calibration whose views share ``intrinsics``; ``kwargs`` as the attributes."""
        return cls(
            fx=intrinsics.fx,
            fy=intrinsics.fy,
            cx=intrinsics.cx,
            cy=intrinsics.cy,
            baseline_m=baseline_m,
            width=intrinsics.width,
            height=intrinsics.height,
            **kwargs,
        )

    @property
    def intrinsics(self) -> Intrinsics:
        """The rectified views' pinhole model."""
        return Intrinsics(self.width, self.height, self.fx, self.fy, self.cx, self.cy)

    @property
    def view_size(self) -> tuple[int, int]:
        """``(width, height)`` of one view [px]."""
        return int(self.width), int(self.height)

    def matrix(self) -> np.ndarray:
        """Return the rectified 3x3 intrinsic matrix K [px]."""
        return self.intrinsics.matrix()

    def describe(self) -> str:
        """The views' numbers in one phrase, saying when they are the rectified ones (a ZED file's).

        A ZED ``SN*.conf`` gives raw cameras; the detector works on the rectified views that
        OpenCV's ``stereoRectify`` makes of them, whose fx and cx appear nowhere in the file,
        so the file's raw fx is given beside them.

        >>> nominal_calibration(1280, 720).describe()
        '1280x720, fx 720, cx 639.5, baseline 0.12 m'
        """
        numbers = f"fx {self.fx:.6g}, cx {self.cx:.6g}, baseline {self.baseline_m:.6g} m"
        if self.raw is None:
            return f"{self.width}x{self.height}, {numbers}"
        raw = self.raw.left
        raw_numbers = f"the file's raw left fx {raw.fx:.6g}, cx {raw.cx:.6g}"
        return f"{self.width}x{self.height}, rectified {numbers} ({raw_numbers})"

    def agrees_with(self, other: StereoCalibration, px: float = 1e-3, baseline_m: float = 1e-6) -> bool:
        """Tell whether both give the same views (intrinsics to ``px``, baseline to ``baseline_m``)."""
        return (
            self.intrinsics.close_to(other.intrinsics, px)
            and abs(self.baseline_m - other.baseline_m) <= baseline_m
        )

    def rectify(self, left: np.ndarray, right: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Rectify a raw view pair (identity when the calibration has no raw ZED data).

        Parameters
        ----------
        left, right : numpy.ndarray
            Raw views, ``(height, width, 3)`` uint8.

        Returns
        -------
        tuple of numpy.ndarray
            Rectified views of the same shape.
        """
        if self.raw is None:
            return left, right
        (lx, ly), (rx, ry) = _rectify_maps(self.raw, self.width, self.height)
        return (cv2.remap(left, lx, ly, cv2.INTER_LINEAR), cv2.remap(right, rx, ry, cv2.INTER_LINEAR))

    def left_map(self) -> tuple[np.ndarray, np.ndarray]:
        """The left view's rectification maps (H, W) float32: each rectified pixel's raw source [px].

        The identity grid without raw ZED data.
        """
        if self.raw is None:
            v, u = np.mgrid[0 : self.height, 0 : self.width].astype(np.float32)
            return u, v
        return _rectify_maps(self.raw, self.width, self.height)[0]

    def rectify_left(self, image: np.ndarray) -> np.ndarray:
        """Rectify one raw left-view plane (H, W) of any float or integer type, bilinearly, as the views."""
        if self.raw is None:
            return image
        lx, ly = self.left_map()
        return cv2.remap(image, lx, ly, cv2.INTER_LINEAR)

    def rectify_mask(self, mask: np.ndarray) -> np.ndarray:
        """Remap a raw left-view mask into the rectified left view (nearest neighbour), as the views.

        Parameters
        ----------
        mask : numpy.ndarray
            Boolean ``(height, width)`` mask in the raw left camera's pixel grid.

        Returns
        -------
        numpy.ndarray
            Boolean mask in rectified coordinates (identity without raw ZED data).
        """
        if self.raw is None:
            return mask
        return self.rectify_labels(mask.astype(np.uint8)) > 0

    def rectify_labels(self, labels: np.ndarray) -> np.ndarray:
        """Remap a raw left-view uint8 label image into the rectified left view (nearest neighbour).

        Pixels that fall outside the raw view are 0; without raw ZED data the labels are returned as given.
        """
        if labels.dtype != np.uint8 or labels.ndim != 2:
            raise ValueError(f"labels must be a (H, W) uint8 image, got {labels.dtype} {labels.shape}")
        if self.raw is None:
            return labels
        (lx, ly), _ = _rectify_maps(self.raw, self.width, self.height)
        return cv2.remap(labels, lx, ly, cv2.INTER_NEAREST, borderValue=0)

    def raw_mask(self, mask: np.ndarray) -> np.ndarray:
        """Map a rectified left-view mask back to the raw left camera's pixel grid (nearest neighbour).

        Each raw pixel takes the rectified pixel it lands on (``cv2.undistortPoints`` with the
        rectification rotation and projection); pixels that land outside the rectified view are 0.
        """
        return self.to_raw(mask.astype(np.uint8)) > 0

    def to_raw(self, image: np.ndarray) -> np.ndarray:
        """Map a rectified left-view image to the raw left camera's grid (nearest neighbour; 0 outside)."""
        if self.raw is None:
            return image
        mx, my = _raw_to_rectified_map(self.raw, self.width, self.height)
        return cv2.remap(image, mx, my, cv2.INTER_NEAREST, borderMode=cv2.BORDER_CONSTANT, borderValue=0)

    def to_dict(self) -> dict[str, Any]:
        """Return a JSON-serialisable dictionary (inverse of :func:`calibration_from_dict`)."""
        return asdict(self)


def calibration_from_dict(data: dict[str, Any]) -> StereoCalibration:
    """Rebuild a :class:`StereoCalibration` from :meth:`StereoCalibration.to_dict` output.

    Raises
    ------
    CalibrationError
        If keys are missing or of the wrong type.
    """
    if not isinstance(data, dict):
        raise CalibrationError(f"calibration must be a mapping, got {type(data).__name__}")
    try:
        raw = data.get("raw")
        raw_obj = None
        if raw is not None:
            size = {"width": int(data["width"]), "height": int(data["height"])}
            raw_obj = RawStereo(
                left=Intrinsics(**{**size, **raw["left"]}),
                right=Intrinsics(**{**size, **raw["right"]}),
                rotation=tuple(float(x) for x in raw["rotation"]),  # type: ignore[arg-type]
                translation_m=tuple(float(x) for x in raw["translation_m"]),  # type: ignore[arg-type]
            )
        fields = {k: v for k, v in data.items() if k != "raw"}
        return StereoCalibration(**fields, raw=raw_obj)
    except (KeyError, TypeError) as exc:
        raise CalibrationError(f"invalid calibration record: {exc}") from exc


def nominal_calibration(width: int = ZED_WIDTH, height: int = ZED_HEIGHT) -> StereoCalibration:
    """Return the paper's nominal ZED model: f = 720 px at 1280x720, centred, 0.12 m baseline.

    Parameters
    ----------
    width, height : int
        View size [px]; the focal length scales with ``width / 1280``.
    """
    return StereoCalibration.from_intrinsics(
        Intrinsics.zed(width, height),
        ZED_BASELINE_M,
        source=f"nominal ZED (f = 720 px at 1280 wide), {width}x{height}",
    )


def read_calibration_json(path: str | Path) -> StereoCalibration:
    """Read the generator's ``calibration.json``.

    Parameters
    ----------
    path : str or pathlib.Path
        JSON file with ``fx, fy, cx, cy`` [px], ``baseline_m`` [m], ``width, height``
        [px] per view, optionally ``camera_height_m`` [m], ``pitch_deg``, ``roll_deg`` and the
        polarizer angles ``left_polarizer_deg``, ``right_polarizer_deg`` [deg]
        (:func:`polarwater_detector.layout.calibration_record`).

    Raises
    ------
    MissingFileError
        If the file does not exist.
    CalibrationError
        If it is not JSON, a required key is missing or not a number, or the polarizers are not
        left horizontal and right vertical.
    """
    path = Path(path)
    if not path.is_file():
        raise MissingFileError(f"calibration file not found: {path}")
    try:
        text = path.read_text()
    except UnicodeDecodeError as exc:
        raise CalibrationError(f"calibration {path}: not valid JSON ({exc})") from None
    data = parse_json(text, path, "calibration", CalibrationError)
    if not isinstance(data, dict):
        raise CalibrationError(f"calibration {path}: expected a JSON object")
    missing = [k for k in layout.CALIBRATION_REQUIRED if k not in data]
    if missing:
        raise CalibrationError(f"calibration {path}: missing keys {', '.join(missing)}")
    values: dict[str, Any] = {
        key: _json_number(data[key], key, path)
        for key in layout.CALIBRATION_REQUIRED + layout.CALIBRATION_OPTIONAL
        if key in data and data[key] is not None
    }
    values["width"], values["height"] = (_view_pixels(values[key], key, path) for key in ("width", "height"))
    return StereoCalibration(**values, source=str(path))


MAX_VIEW_PX = 1 << 16
"""The largest view width or height a calibration may give [px]."""


def _json_number(value: Any, key: str, path: Path) -> float:
    """A calibration value as a float; a non-number or one beyond a float's range names the key."""
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise CalibrationError(f"calibration {path}: {key} must be a number, got {value!r}")
    try:
        return float(value)
    except OverflowError:
        raise CalibrationError(f"calibration {path}: {key} is too large for a number") from None


def _view_pixels(value: float, key: str, path: Path) -> int:
    """A view's width or height: a whole number of pixels, 1 to :data:`MAX_VIEW_PX`."""
    if not (math.isfinite(value) and value == int(value) and 1 <= value <= MAX_VIEW_PX):
        raise CalibrationError(
            f"calibration {path}: {key} must be a whole number of pixels, 1 to {MAX_VIEW_PX}, got {value!r}"
        )
    return int(value)


def zed_section(path: str | Path, size: tuple[int, int]) -> tuple[str, Intrinsics | None]:
    """Pick the ``SN*.conf`` resolution section for views of ``size`` [px].

    Returns the section name and None when a section has exactly that size (``2K`` 2208x1242,
    ``FHD`` 1920x1080, ``HD`` 1280x720, ``VGA`` 672x376), else ``"HD"`` and the size to scale
    it to, when the aspect ratio matches HD's within 1 %.

    Raises
    ------
    CalibrationError
        If no section fits.
    """
    name = layout.zed_resolution(size)
    if name is not None:
        return name, None
    hd = layout.ZED_RESOLUTIONS["HD"]
    if abs(size[0] / size[1] - hd[0] / hd[1]) > 0.01 * hd[0] / hd[1]:
        raise CalibrationError(
            f"calibration {path}: no resolution section for {size[0]}x{size[1]} views "
            f"(sections: {', '.join(f'{k} {w}x{h}' for k, (w, h) in layout.ZED_RESOLUTIONS.items())})"
        )
    return "HD", Intrinsics.zed(*size)


def read_zed_conf(path: str | Path, size: tuple[int, int] = (ZED_WIDTH, ZED_HEIGHT)) -> StereoCalibration:
    """Read a ZED ``SN*.conf`` file's section for ``size`` and rectify with OpenCV ``stereoRectify``.

    The section is picked by the view size (:func:`zed_section`); for another size of HD's
    aspect ratio the HD section is scaled (:meth:`Intrinsics.scaled`). An ideal rig (no
    distortion, no rotation, equal cameras) needs no rectification.

    Parameters
    ----------
    path : str or pathlib.Path
        INI file with ``[LEFT_CAM_<res>]``, ``[RIGHT_CAM_<res>]`` (``fx fy cx cy k1 k2`` [px], [-])
        and ``[STEREO]`` (``BaseLine`` [mm], ``TY_<res> TZ_<res>`` [mm] (or ``TY TZ``),
        ``RX_<res> CV_<res> RZ_<res>`` [rad]), ``<res>`` one of ``2K FHD HD VGA``.
    size : tuple of int
        View size ``(width, height)`` [px] of the frames.

    Returns
    -------
    StereoCalibration
        Rectified model (from ``P1``, ``P2``) carrying the raw parameters; its ``source``
        names the file and section.

    Raises
    ------
    MissingFileError, CalibrationError
    """
    path = Path(path)
    if not path.is_file():
        raise MissingFileError(f"calibration file not found: {path}")
    size = (int(size[0]), int(size[1]))
    name, scaled_to = zed_section(path, size)
    parser = layout.parse_zed_conf(path.read_text(errors="replace"), str(path))
    section_size = layout.ZED_RESOLUTIONS[name]
    left, right = (
        _zed_camera(parser, f"{side}_CAM_{name}", section_size, path) for side in ("LEFT", "RIGHT")
    )
    stereo = _conf_section(parser, "STEREO", path)
    baseline_mm = _conf_float(stereo, "BaseLine", path)
    translation = (
        -baseline_mm / 1000.0,
        _conf_float(stereo, (f"TY_{name}", "TY"), path, 0.0) / 1000.0,
        _conf_float(stereo, (f"TZ_{name}", "TZ"), path, 0.0) / 1000.0,
    )
    rotation = tuple(_conf_float(stereo, f"{k}_{name}", path, 0.0) for k in ("RX", "CV", "RZ"))
    if scaled_to is not None:
        left, right = left.scaled(*size), right.scaled(*size)
    raw = RawStereo(left=left, right=right, rotation=rotation, translation_m=translation)  # type: ignore[arg-type]
    source = f"{path} [{name}" + ("]" if scaled_to is None else f" section scaled to {size[0]}x{size[1]}]")
    if raw.is_rectified:
        return StereoCalibration.from_intrinsics(left, baseline_mm / 1000.0, source=source)
    p1, p2 = _rectify(raw, *size)[2:4]
    return StereoCalibration(
        fx=float(p1[0, 0]),
        fy=float(p1[1, 1]),
        cx=float(p1[0, 2]),
        cy=float(p1[1, 2]),
        baseline_m=float(-p2[0, 3] / p2[0, 0]),
        width=size[0],
        height=size[1],
        source=source,
        raw=raw,
    )


def load_calibration(data_dir: str | Path, view_size: tuple[int, int] | None = None) -> StereoCalibration:
    """Find and read a dataset's calibration.

    Reads ``calibration.json`` (generator) and a single ``SN*.conf`` (ZED, the section for the
    views' size); when both exist they must agree. Without either, the nominal ZED model.

    Parameters
    ----------
    data_dir : str or pathlib.Path
        Dataset folder, or a calibration file itself (``.json`` or ``SN*.conf``).
    view_size : tuple of int, optional
        ``(width, height)`` of one view [px]; by default the size of the first frame found in
        ``video_*/`` (HD when there is none). Picks the ``SN*.conf`` section.

    Raises
    ------
    MissingFileError
        If ``data_dir`` does not exist.
    CalibrationError
        If several ``SN*.conf`` files make the choice ambiguous, the files disagree (the message
        names both), or a file is invalid.
    """
    return _find_calibration(Path(data_dir), view_size)


def _find_calibration(data_dir: Path, view_size: tuple[int, int] | None) -> StereoCalibration:
    if data_dir.is_file():
        if data_dir.suffix == ".json":
            return read_calibration_json(data_dir)
        return read_zed_conf(data_dir, view_size or frame_view_size(data_dir.parent))
    if not data_dir.is_dir():
        raise MissingFileError(f"dataset folder not found: {data_dir}")
    json_path = data_dir / layout.CALIBRATION_FILE
    confs = sorted(data_dir.glob("SN*.conf"))
    if len(confs) > 1:
        names = ", ".join(p.name for p in confs)
        raise CalibrationError(
            f"{data_dir}: several ZED calibration files ({names}); choose one with --calib FILE"
        )
    from_json = read_calibration_json(json_path) if json_path.is_file() else None
    if not confs:
        if from_json is not None:
            return from_json
        return nominal_calibration(*(view_size or frame_view_size(data_dir)))
    size = view_size or (from_json.view_size if from_json is not None else frame_view_size(data_dir))
    from_conf = read_zed_conf(confs[0], size)
    if from_json is None:
        return from_conf
    if not from_json.agrees_with(from_conf):
        raise CalibrationError(
            f"{json_path} ({from_json.describe()}) and {from_conf.source} ({from_conf.describe()}) "
            "disagree; choose one with --calib"
        )
    return replace(from_json, source=f"{json_path} (agrees with {from_conf.source})")


def calibration_near(source: str | Path) -> Path | None:
    """Return the folder holding a calibration (``calibration.json`` or ``SN*.conf``) beside ``source``.

    Looks in the folder of frames (or of the video / frame file) and in its parent, the
    dataset folder of the layout's ``video_<seq>/``; None when neither has one.
    """
    source = Path(source)
    folder = source if source.is_dir() else source.parent
    for candidate in (folder, folder.parent):
        if (candidate / layout.CALIBRATION_FILE).is_file() or any(candidate.glob("SN*.conf")):
            return candidate
    return None


def frame_view_size(path: str | Path) -> tuple[int, int]:
    """Return the view size [px] of a side-by-side frame.

    The frame is ``path`` itself, or the first frame in the folder or its ``video_*/`` folders, else
    a DoFP rig's first left raw mosaic (one view) in the folder's ``gt/*/``; HD (1280x720) when there
    is none.
    """
    path = Path(path)
    if path.is_dir() and not any(path.glob(f"{layout.FRAME_FOLDERS}/*.p[pn][mg]")):
        raw = next(iter(sorted(path.glob("gt/*/dofp_raw_left_*.png"))), None)
        image = None if raw is None else cv2.imread(str(raw), cv2.IMREAD_UNCHANGED)
        if image is not None and image.ndim == 2:
            return image.shape[1], image.shape[0]
    if path.is_dir():
        folders = [
            path,
            *sorted(p for p in path.glob(layout.FRAME_FOLDERS) if p.is_dir()),
        ]  # not a file video_x
        frames = (
            f
            for folder in folders
            for f in sorted(folder.iterdir())
            if f.suffix.lower() in (".ppm", ".png") and f.is_file()
        )
        path = next(frames, path)
    if path.is_file():
        image = cv2.imread(str(path), cv2.IMREAD_UNCHANGED)
        if image is not None and image.ndim >= 2:
            return image.shape[1] // 2, image.shape[0]
    return ZED_WIDTH, ZED_HEIGHT


def _conf_section(
    parser: configparser.RawConfigParser, section: str, path: Path
) -> configparser.SectionProxy:
    """A section of an ``SN*.conf``; a missing one names the file and the section."""
    if not parser.has_section(section):
        raise CalibrationError(f"calibration {path}: invalid ZED file (no section [{section}])")
    return parser[section]


def _conf_float(
    section: configparser.SectionProxy, keys: str | tuple[str, ...], path: Path, default: float | None = None
) -> float:
    """The first of ``keys`` present in ``section`` as a finite float, else ``default``.

    A missing key (without a default), a value that is not a number, NaN or an infinity is a
    :class:`CalibrationError` naming the file, the section and the key: OpenCV's
    ``stereoRectify`` would raise on it, or frames would come out as if it were 0.
    """
    names = (keys,) if isinstance(keys, str) else keys
    key = next((k for k in names if k in section), None)
    if key is None:
        if default is None:
            raise CalibrationError(
                f"calibration {path}: invalid ZED file (no key [{section.name}] {names[0]})"
            )
        return default
    text = section[key]
    try:
        value = float(text)
    except ValueError:
        value = math.nan
    if not math.isfinite(value):
        raise CalibrationError(
            f"calibration {path}: [{section.name}] {key} must be a finite number, got {text!r}"
        )
    return value


def _zed_camera(
    parser: configparser.RawConfigParser, section: str, size: tuple[int, int], path: Path
) -> Intrinsics:
    sec = _conf_section(parser, section, path)
    return Intrinsics(
        width=size[0],
        height=size[1],
        fx=_conf_float(sec, "fx", path),
        fy=_conf_float(sec, "fy", path),
        cx=_conf_float(sec, "cx", path),
        cy=_conf_float(sec, "cy", path),
        k1=_conf_float(sec, "k1", path, 0.0),
        k2=_conf_float(sec, "k2", path, 0.0),
    )


def _rectify(raw: RawStereo, width: int, height: int) -> tuple[Any, ...]:
    rotation, _ = cv2.Rodrigues(np.asarray(raw.rotation, dtype=np.float64))
    return cv2.stereoRectify(
        raw.left.matrix(),
        raw.left.distortion(),
        raw.right.matrix(),
        raw.right.distortion(),
        (width, height),
        rotation,
        np.asarray(raw.translation_m, dtype=np.float64).reshape(3, 1),
        flags=cv2.CALIB_ZERO_DISPARITY,
        alpha=0,
    )


@functools.lru_cache(maxsize=4)
def _raw_to_rectified_map(raw: RawStereo, width: int, height: int) -> tuple[np.ndarray, np.ndarray]:
    """Where each raw left pixel lands in the rectified left view [px], as ``cv2.remap`` maps."""
    r1, _, p1 = _rectify(raw, width, height)[:3]
    v, u = np.mgrid[0:height, 0:width].astype(np.float64)
    points = np.stack([u.ravel(), v.ravel()], axis=1).reshape(-1, 1, 2)
    rect = cv2.undistortPoints(points, raw.left.matrix(), raw.left.distortion(), R=r1, P=p1).reshape(
        height, width, 2
    )
    return rect[..., 0].astype(np.float32), rect[..., 1].astype(np.float32)


@functools.lru_cache(maxsize=4)
def _rectify_maps(raw: RawStereo, width: int, height: int) -> tuple[tuple[np.ndarray, np.ndarray], ...]:
    r1, r2, p1, p2 = _rectify(raw, width, height)[:4]
    return tuple(
        cv2.initUndistortRectifyMap(cam.matrix(), cam.distortion(), r, p, (width, height), cv2.CV_32FC1)
        for cam, r, p in ((raw.left, r1, p1), (raw.right, r2, p2))
    )
