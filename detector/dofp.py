"""A DoFP camera's raw mosaic as the detector reads it: its readout, the demosaic, Stokes, DoLP and AoLP.

A division-of-focal-plane camera (Sony IMX250MZR mono, IMX250MYR colour) gives one raw mosaic per
view: a wire-grid micro-polarizer at 0, 45, 90 or 135 deg on every pixel in a 2x2 super-pixel
whose order :attr:`DofpReadout.pattern` names (sources disagree on Sony's; polanalyser's
``((90, 45), (135, 0))`` is :data:`IMX250_PATTERN`), and on the colour sensor one Bayer colour
(RGGB) per super-pixel, a 4x4 period. The detector demosaics the raw itself, as it would a real
camera's (:func:`polarization_from_raw`): polanalyser's bilinear demosaicing into the four angle
images ``I_k`` [DN], then its ``calcStokes`` and the readout's nominal transmittance ``t`` and
diattenuation ``e``::

    I_k = t/2 [S0 + e (S1 cos 2 phi_k + S2 sin 2 phi_k)],  phi_k = 0, 45, 90, 135 deg   (dofp_readout)
    e   = (ER - 1) / (ER + 1)
    DoLP = sqrt(S1^2 + S2^2) / S0,   AoLP = 1/2 atan2(S2, S1) mod pi

in the camera frame: x image-right, y image-down, angles from x towards y. ``t`` and the full
scale ``2^adc_bits - 1`` cancel in DoLP and AoLP; ``e`` scales DoLP by ``1/e`` (no correction
when the extinction ratio is not known). The readout comes from the dataset's record of the camera
(:func:`polarwater_detector.dataset.dofp_readout`: ``camera.polarizer.dofp`` of
``meta/<seq>/scene.json`` or ``dofp`` of ``calibration.json``, which the simulator writes and a real
dataset can write likewise), its pattern order optionally given by hand (``--dofp-pattern``,
:func:`parse_pattern`).

A DoFP rig's stereo frame is its two raws (:func:`frame_from_raws`): each view's S0 image, the
mean of its four angle images ``t/2 S0`` sRGB-encoded to 8 bits (:func:`s0_view`), makes the stereo
pair the ground plane is fitted on, and the left raw's Stokes images its polarization.

A raw mosaic in a raw (unrectified) camera's grid, a ZED-style calibration with rectification
maps, is demosaiced first and its Stokes images rectified after (:func:`rectify_stokes`): a mosaic
cannot be remapped, its neighbours are other analyzers.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import ArrayLike
from polarwater_detector.errors import DataError
from polarwater_detector.features import Polarization

if TYPE_CHECKING:
    from polarwater_detector.calibration import StereoCalibration

Pattern = tuple[tuple[float, float], tuple[float, float]]

IMX250_PATTERN: Pattern = ((90.0, 45.0), (135.0, 0.0))
"""Sony IMX250MZR/MYR's 2x2 order as polanalyser documents it (row 0: 90, 45; row 1: 135, 0) [deg]."""

ANGLES_DEG = (0.0, 45.0, 90.0, 135.0)
"""The four micro-polarizer angles, in the order :func:`demosaic` returns them [deg]."""


def extinction_efficiency(extinction_ratio: ArrayLike) -> np.ndarray:
    """Diattenuation ``e = (ER - 1) / (ER + 1)`` of a polarizer of extinction ratio ``ER`` [-] (inf: 1).

    >>> float(extinction_efficiency(300.0).round(6)), float(extinction_efficiency(math.inf))
    (0.993355, 1.0)
    """
    ratio = np.asarray(extinction_ratio, dtype=float)
    if np.any(np.isnan(ratio)) or np.any(ratio < 1.0):
        raise ValueError(f"extinction ratio must be >= 1 (inf: an ideal analyzer), got {ratio.tolist()}")
    return 1.0 - 2.0 / (ratio + 1.0)


def check_pattern(pattern: Any) -> np.ndarray:
    """The 2x2 pattern as an array [deg]; ValueError unless it holds the four :data:`ANGLES_DEG` once each.

    >>> check_pattern(IMX250_PATTERN).tolist()
    [[90.0, 45.0], [135.0, 0.0]]
    """
    try:
        tile = np.asarray(pattern, dtype=float)
    except (TypeError, ValueError):
        tile = np.zeros(0)
    if tile.shape != (2, 2) or sorted(tile.ravel().tolist()) != list(ANGLES_DEG):
        raise ValueError(f"a pattern is the four angles {ANGLES_DEG} as [[a, b], [c, d]], not {pattern!r}")
    return tile


def parse_pattern(text: str) -> Pattern:
    """The 2x2 pattern of ``"a,b,c,d"``, row-major (row 0: a, b; row 1: c, d) [deg] (``--dofp-pattern``).

    Raises
    ------
    ValueError
        Unless the text is four numbers, the four :data:`ANGLES_DEG` once each.

    >>> parse_pattern("90,45,135,0") == IMX250_PATTERN
    True
    """
    try:
        values = [float(field) for field in text.split(",")]
    except ValueError:
        values = []
    if len(values) != 4 or sorted(values) != list(ANGLES_DEG):
        raise ValueError(
            f"expected the four angles 0, 45, 90, 135 once each as a,b,c,d (row-major), got {text!r}"
        )
    return ((values[0], values[1]), (values[2], values[3]))


def pattern_text(pattern: Pattern) -> str:
    """The pattern as :func:`parse_pattern` reads it.

    >>> pattern_text(IMX250_PATTERN)
    '90,45,135,0'
    """
    return ",".join(f"{angle:g}" for row in pattern for angle in row)


@dataclass(frozen=True)
class DofpReadout:
    """What reading a DoFP camera's raw needs: its pattern order, colour filter, ADC and nominal analyzer.

    Attributes
    ----------
    pattern : Pattern
        The analyzers' angles [deg] of the super-pixel's row 0, then row 1.
    colour : bool
        IMX250MYR-like colour sensor (RGGB over the 2x2 super-pixels, a 4x4 period) or mono.
    adc_bits : int
        ADC resolution [bit]: a full well reads ``2^adc_bits - 1`` DN.
    transmittance : float
        ``t``, the sum of the analyzers' principal transmittances [-], in (0, 1].
    extinction_ratio : tuple of float
        ER [-], one, or one per R, G, B band (colour); inf: not corrected for.
    """

    pattern: Pattern = IMX250_PATTERN
    colour: bool = False
    adc_bits: int = 12
    transmittance: float = 1.0
    extinction_ratio: tuple[float, ...] = (math.inf,)

    def __post_init__(self) -> None:
        check_pattern(self.pattern)
        if not 1 <= self.adc_bits <= 16:
            raise ValueError(f"adc_bits must lie in [1, 16], got {self.adc_bits}")
        if not 0.0 < self.transmittance <= 1.0:
            raise ValueError(f"transmittance must lie in (0, 1], got {self.transmittance}")
        if len(self.extinction_ratio) not in ((1, 3) if self.colour else (1,)):
            raise ValueError("extinction_ratio: one value, or three (R, G, B) for the colour sensor")
        extinction_efficiency(self.extinction_ratio)

    @property
    def full_scale(self) -> int:
        """The DN of a full well."""
        return 2**self.adc_bits - 1

    @property
    def efficiency(self) -> np.ndarray:
        """``e`` per channel (1 or 3,) [-]."""
        return np.atleast_1d(extinction_efficiency(self.extinction_ratio))

    @classmethod
    def from_record(cls, record: Any, source: str) -> DofpReadout:
        """From a ``camera.polarizer.dofp`` record (a JSON object); ``pattern`` is required, the rest default.

        Raises
        ------
        DataError
            One line naming ``source`` and the key, if the record is not an object, lacks the pattern
            or holds a bad value.

        >>> DofpReadout.from_record({"pattern": [[0, 45], [135, 90]], "extinction_ratio": 300}, "x").pattern
        ((0.0, 45.0), (135.0, 90.0))
        """
        if not isinstance(record, Mapping):
            raise DataError(f"{source}: camera.polarizer.dofp must be an object, got {type(record).__name__}")
        if "pattern" not in record:
            raise DataError(f"{source}: camera.polarizer.dofp.pattern is missing (the 2x2 angle order [deg])")
        key = "pattern"
        try:
            tile = check_pattern(record["pattern"])
            key = "extinction_ratio"
            ratio = tuple(
                math.inf if r is None else float(r)
                for r in np.atleast_1d(np.asarray(record.get("extinction_ratio", math.inf), dtype=object))
            )
            key = "colour, adc_bits or transmittance"
            return cls(
                pattern=((float(tile[0, 0]), float(tile[0, 1])), (float(tile[1, 0]), float(tile[1, 1]))),
                colour=_boolean(record.get("colour", False)),
                adc_bits=_integer(record.get("adc_bits", 12)),
                transmittance=float(record.get("transmittance", 1.0)),
                extinction_ratio=ratio,
            )
        except (TypeError, ValueError) as exc:
            raise DataError(f"{source}: camera.polarizer.dofp.{key}: {exc}") from exc

    def to_record(self) -> dict[str, Any]:
        """The readout as a JSON object, :meth:`from_record`'s input (``calibration.json``'s ``dofp``).

        >>> record = DofpReadout(extinction_ratio=(300.0,)).to_record()
        >>> record["pattern"], DofpReadout.from_record(record, "x") == DofpReadout(extinction_ratio=(300.0,))
        ([[90.0, 45.0], [135.0, 0.0]], True)
        """
        ratios = [r if math.isfinite(r) else None for r in self.extinction_ratio]  # JSON has no inf
        return {
            "pattern": [list(row) for row in self.pattern],
            "colour": self.colour,
            "adc_bits": self.adc_bits,
            "transmittance": self.transmittance,
            "extinction_ratio": ratios[0] if len(ratios) == 1 else ratios,
        }


def _boolean(value: Any) -> bool:
    if not isinstance(value, bool):
        raise ValueError(f"expected true or false, got {value!r}")
    return value


def _integer(value: Any) -> int:
    if isinstance(value, bool) or not isinstance(value, int):
        raise ValueError(f"expected an integer, got {value!r}")
    return value


def read_raw(path: str | Path, readout: DofpReadout) -> np.ndarray:
    """A raw mosaic (H, W) uint16 [DN] from its PNG, as the camera gives it.

    Raises
    ------
    MissingFileError, DataError
        One line naming the file: missing, unreadable, not one channel of 8 or 16 bits, or holding
        values above the readout's full scale (another ADC than the record says).
    """
    from polarwater_detector.images import read_unchanged

    path = Path(path)
    raw = read_unchanged(path, "raw mosaic")
    if raw.ndim != 2 or raw.dtype not in (np.uint8, np.uint16):
        raise DataError(f"{path}: a raw mosaic is one channel of 8 or 16 bits, got {raw.shape} {raw.dtype}")
    top = int(raw.max()) if raw.size else 0
    if top > readout.full_scale:
        raise DataError(
            f"{path}: values up to {top} DN above the {readout.adc_bits}-bit full scale {readout.full_scale} "
            "(camera.polarizer.dofp.adc_bits)"
        )
    return raw.astype(np.uint16)


def demosaic(raw: np.ndarray, pattern: Pattern = IMX250_PATTERN, colour: bool = False) -> np.ndarray:
    """The four angle images (4, H, W) or (4, H, W, 3) RGB, in :data:`ANGLES_DEG` order, by polanalyser.

    polanalyser's bilinear demosaicing (``COLOR_PolarMono``, ``COLOR_PolarRGB``) assumes
    :data:`IMX250_PATTERN`; the images of another order of the same four angles are its
    outputs relabelled by position. Values stay in DN (float).
    """
    import polanalyser as pa

    raw = np.asarray(raw)
    if raw.ndim != 2 or raw.dtype not in (np.uint8, np.uint16):
        raise ValueError(f"expected a raw mosaic (H, W) of uint8 or uint16, got {raw.shape} {raw.dtype}")
    if raw.shape[0] % (4 if colour else 2) or raw.shape[1] % (4 if colour else 2):
        raise ValueError(
            f"a {'colour' if colour else 'mono'} mosaic's sides must be even (x4 colour), got {raw.shape}"
        )
    ours = check_pattern(pattern)
    images = pa.demosaicing(raw, pa.COLOR_PolarRGB if colour else pa.COLOR_PolarMono)
    theirs = np.asarray(IMX250_PATTERN)  # images[k] interpolates the positions of ANGLES_DEG[k] there
    relabelled = {
        float(ours[i, j]): images[ANGLES_DEG.index(float(theirs[i, j]))] for i in range(2) for j in range(2)
    }
    stack = np.stack([relabelled[a] for a in ANGLES_DEG]).astype(float)
    return stack[..., ::-1] if colour else stack  # polanalyser's colour images are BGR


def stokes_from_angle_images(images: np.ndarray, readout: DofpReadout) -> np.ndarray:
    """Stokes images (H, W, 3, C) in full wells from the four angle images of :func:`demosaic` [DN].

    Solved by polanalyser's ``calcStokes`` and corrected for the readout's nominal ``t`` and ``e``,
    eq ``dofp_readout`` (not for angle defects or crosstalk, which a camera's pipeline does not know).
    C is 3 (colour) or 1 (mono).
    """
    import polanalyser as pa

    images = np.asarray(images, dtype=float)
    if images.shape[0] != len(ANGLES_DEG) or images.ndim != (4 if readout.colour else 3):
        raise ValueError(f"expected the four angle images (4, H, W[, 3]), got shape {images.shape}")
    images = images / readout.full_scale
    if not readout.colour:
        images = images[..., None]
    stokes = pa.calcStokes(images, np.radians(ANGLES_DEG))  # (H, W, C, 3)
    stokes = np.moveaxis(stokes, -1, 2) / readout.transmittance
    stokes[:, :, 1:] /= readout.efficiency
    return stokes


def stokes_from_raw(raw: np.ndarray, readout: DofpReadout) -> np.ndarray:
    """Stokes images (H, W, 3, C) in the camera frame [full wells] from a raw mosaic (H, W) [DN]."""
    return stokes_from_angle_images(demosaic(raw, readout.pattern, readout.colour), readout)


def rectify_stokes(stokes: np.ndarray, calib: StereoCalibration) -> np.ndarray:
    """The left view's Stokes images (H, W, 3, C) from the raw camera's grid into the rectified one.

    Each plane is remapped bilinearly with the views' left map (identity without raw ZED data), and
    S1, S2 are turned by the local angle ``gamma`` of the raw image's x axis in the rectified view
    (from the map's Jacobian ``J``: ``gamma = atan2((J^-1)_yx, (J^-1)_xx)``), since AoLP is counted
    from the image's x axis: ``S1' = S1 cos 2 gamma - S2 sin 2 gamma``, ``S2' = S1 sin 2 gamma + S2 cos
    2 gamma``. That treats the analyzers' plane as the image plane (to first order in the
    rectification's rotation, a fraction of a degree for a ZED).
    """
    stokes = np.asarray(stokes, dtype=np.float32)
    if stokes.ndim != 4 or stokes.shape[2] != 3 or stokes.shape[:2] != (calib.height, calib.width):
        raise ValueError(f"expected Stokes images ({calib.height}, {calib.width}, 3, C), got {stokes.shape}")
    if calib.raw is None:
        return stokes
    height, width, _, channels = stokes.shape
    planes = stokes.reshape(height, width, 3 * channels)
    rectified = np.stack([calib.rectify_left(planes[..., k]) for k in range(planes.shape[-1])], axis=-1)
    rectified = rectified.reshape(height, width, 3, channels)
    gamma = raw_axis_angle(*calib.left_map())[..., None]
    s1, s2 = rectified[:, :, 1].copy(), rectified[:, :, 2].copy()
    rectified[:, :, 1] = s1 * np.cos(2 * gamma) - s2 * np.sin(2 * gamma)
    rectified[:, :, 2] = s1 * np.sin(2 * gamma) + s2 * np.cos(2 * gamma)
    return rectified


def raw_axis_angle(map_x: np.ndarray, map_y: np.ndarray) -> np.ndarray:
    """Angle (H, W) [rad] of the raw image's x axis in the view made by ``cv2.remap`` maps (map_x, map_y).

    The maps give, for each output pixel, its source pixel; their Jacobian's inverse takes a source
    direction to an output direction (x right, y down, angles from x towards y).

    >>> v, u = np.mgrid[0:5, 0:5].astype(float)
    >>> g = np.radians(10.0)  # output = source turned by 10 deg: the source is the output turned back
    >>> gamma = raw_axis_angle(np.cos(g) * u + np.sin(g) * v, -np.sin(g) * u + np.cos(g) * v)
    >>> round(float(np.degrees(gamma[2, 2])), 6)
    10.0
    """
    dxdv, dxdu = np.gradient(np.asarray(map_x, dtype=float))
    dydv, dydu = np.gradient(np.asarray(map_y, dtype=float))
    det = dxdu * dydv - dxdv * dydu
    # J^-1 = [[dydv, -dxdv], [-dydu, dxdu]] / det; its first column is the source x axis in the output
    return np.arctan2(-dydu / det, dydv / det)


def polarization_from_raw(
    raw: np.ndarray, readout: DofpReadout, calib: StereoCalibration | None = None
) -> Polarization:
    """The view's DoLP and AoLP from its raw mosaic (:class:`~polarwater_detector.features.Polarization`).

    Demosaiced and solved for Stokes by :func:`stokes_from_raw`, rectified with ``calib``'s raw ZED
    data when it has them (:func:`rectify_stokes`), colour bands summed.
    """
    stokes = stokes_from_raw(raw, readout)
    if calib is not None:
        stokes = rectify_stokes(stokes, calib)
    return Polarization.from_stokes(stokes)


def s0_view(images: np.ndarray, readout: DofpReadout) -> np.ndarray:
    """A view's S0 image (H, W, 3) uint8 RGB (mono: grey) from its four angle images [DN].

    Their mean is ``t/2 S0`` (eq ``dofp_readout``: the cosines cancel over 0, 45, 90, 135 deg),
    taken in full wells through the sRGB transfer function to 8 bits
    (:func:`~polarwater_detector.srgb.encode_8bit`): the image of the view a DoFP camera shows, which
    the stereo matching and the S0 features (value, saturation) read. The simulator's recorded frame
    of a DoFP rig is this image of each view.

    >>> s0_view(np.full((4, 2, 2), 4095.0), DofpReadout())[0, 0].tolist()
    [255, 255, 255]
    """
    from polarwater_detector.srgb import encode_8bit

    images = np.asarray(images, dtype=float)
    if images.shape[0] != len(ANGLES_DEG) or images.ndim != (4 if readout.colour else 3):
        raise ValueError(f"expected the four angle images (4, H, W[, 3]), got shape {images.shape}")
    intensity = images.mean(axis=0) / readout.full_scale
    return encode_8bit(intensity if readout.colour else np.repeat(intensity[..., None], 3, axis=-1))


@dataclass(frozen=True)
class DofpFrame:
    """A DoFP rig's stereo frame as the detector reads it from its two raw mosaics.

    Attributes
    ----------
    views : tuple of numpy.ndarray
        The left and right S0 views (H, W, 3) uint8 BGR (:func:`s0_view`), in the raw cameras' grid
        (rectified by the pipeline as a films rig's views are).
    polarization : Polarization
        The left view's DoLP and AoLP, rectified with the calibration's raw ZED data when it has them.
    readout : DofpReadout
        The readout the raws were read with (its pattern order is recorded with the results).
    """

    views: tuple[np.ndarray, np.ndarray]
    polarization: Polarization
    readout: DofpReadout


def frame_from_raws(
    left: np.ndarray, right: np.ndarray, readout: DofpReadout, calib: StereoCalibration | None = None
) -> DofpFrame:
    """Both S0 views and the left view's polarization from the two raw mosaics (H, W) [DN].

    Each raw is demosaiced once (:func:`demosaic`); the left's angle images give its S0 view and its
    Stokes images (:func:`stokes_from_angle_images`, rectified by :func:`rectify_stokes` with
    ``calib``), the right's its S0 view.
    """
    left_images = demosaic(left, readout.pattern, readout.colour)
    right_images = demosaic(right, readout.pattern, readout.colour)
    stokes = stokes_from_angle_images(left_images, readout)
    if calib is not None:
        stokes = rectify_stokes(stokes, calib)
    views = (s0_view(left_images, readout)[..., ::-1], s0_view(right_images, readout)[..., ::-1])
    return DofpFrame(
        tuple(np.ascontiguousarray(v) for v in views),  # type: ignore[arg-type]
        Polarization.from_stokes(stokes),
        readout,
    )
