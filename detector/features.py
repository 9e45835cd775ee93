"""Step 5: per-pixel features from the left view, the warped right view and the angles (Section IV-C).

Names: ``sat_l`` / ``sat_r`` (HSV saturation of the left / warped right view),
``val_l`` (HSV value of the left view), all in [0, 1], and ``theta`` / ``psi``
(reflection / azimuth angle [rad]).

A DoFP rig (issue 22) adds the left view's polarization, which the detector demosaics from its
raw mosaic (:class:`Polarization`, :mod:`polarwater_detector.dofp`): ``dolp``, the degree of
linear polarization [-] clipped to [0, 1],
and ``aolp_rel``, how well the angle of linear polarization matches that of a horizontal
specular reflector at the pixel (eq ``aolp_expected``)::

    n = (a, b, (c + a cx + b cy) / f)          the ground's normal, from the horizon a u + b v + c = 0
    d = (u - cx, v - cy, f)                    the pixel's view ray (camera frame: x right, y down)
    E = n x d                                  s-polarization: normal to the plane of incidence (n, d)
    phi_s = atan2(E_y, E_x) mod pi             the expected AoLP [rad], in the sensor plane   (aolp_expected)
    aolp_rel = cos 2 (AoLP - phi_s)            [-], 1 where the light is polarized as water's reflection

The plane of incidence is the one through the ray and the normal, at the reflection angle
``theta`` from the normal; its azimuth ``psi`` turns it about the normal, so ``phi_s`` is the
horizon's angle ``omega`` at ``psi = 0`` and leaves it with ``psi`` and ``theta`` elsewhere.
A surface reflection is polarized across that plane (Fresnel: ``R_s > R_p``). The horizon is
the fitted ground plane's (from the S0 stereo pair), so ``phi_s`` needs no more than ``theta``
and ``psi`` do.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING

import cv2
import numpy as np
from polarwater_detector.errors import ConfigError, DataError

if TYPE_CHECKING:
    from polarwater_detector.ground import Horizon

POLARIZATION_FEATURES = ("dolp", "aolp_rel")
"""Features of a DoFP rig's Stokes images (:class:`Polarization`); a films rig has none."""
FEATURE_NAMES = ("sat_l", "sat_r", "val_l", "theta", "psi", *POLARIZATION_FEATURES)
DEFAULT_FEATURES = ("sat_l", "sat_r", "val_l", "theta", "psi")
DOFP_FEATURES = ("sat_l", "val_l", "dolp", "aolp_rel", "theta", "psi")
"""The DoFP rig's feature set: S0's saturation and value, DoLP, AoLP against the ground's, theta, psi."""
RIGS = ("films", "dofp")
"""The rigs a model can be trained on: the paper's ZED with H/V films, or a DoFP stereo pair."""


def feature_rig(names: Sequence[str]) -> str | None:
    """The rig a feature set needs: ``dofp`` when it reads the Stokes images, else None (either).

    >>> feature_rig(DOFP_FEATURES), feature_rig(DEFAULT_FEATURES)
    ('dofp', None)
    """
    return "dofp" if set(POLARIZATION_FEATURES) & set(names) else None


@dataclass(frozen=True)
class Polarization:
    """The left view's linear polarization from a DoFP raw mosaic, camera frame (x right, y down).

    Attributes
    ----------
    dolp : numpy.ndarray
        ``(H, W)`` float32 degree of linear polarization [-] (0 where S0 <= 0).
    aolp : numpy.ndarray
        ``(H, W)`` float32 angle of linear polarization [rad, 0..pi), from x towards y.
    """

    dolp: np.ndarray
    aolp: np.ndarray

    @classmethod
    def from_stokes(cls, stokes: np.ndarray) -> Polarization:
        """From Stokes images ``(H, W, 3, C)`` (C channels summed: a colour sensor's bands together).

        >>> p = Polarization.from_stokes(np.array([1.0, 0.0, 0.5]).reshape(1, 1, 3, 1))
        >>> round(float(p.dolp[0, 0]), 6), round(float(np.degrees(p.aolp[0, 0])), 6)
        (0.5, 45.0)
        """
        stokes = np.asarray(stokes, dtype=np.float64)
        if stokes.ndim != 4 or stokes.shape[2] < 3:
            raise ValueError(f"expected Stokes images (H, W, 3, C), got shape {stokes.shape}")
        s0, s1, s2 = (stokes[:, :, k].sum(axis=-1) for k in range(3))
        with np.errstate(divide="ignore", invalid="ignore"):
            dolp = np.where(s0 > 0, np.hypot(s1, s2) / s0, 0.0)
        aolp = np.mod(0.5 * np.arctan2(s2, s1), np.pi)
        return cls(dolp.astype(np.float32), aolp.astype(np.float32))

    @property
    def shape(self) -> tuple[int, int]:
        """View size ``(H, W)`` [px]."""
        height, width = self.dolp.shape
        return height, width

    def nbytes(self) -> int:
        """Memory held by the arrays [bytes]."""
        return self.dolp.nbytes + self.aolp.nbytes


def expected_aolp(
    horizon: Horizon, shape: tuple[int, int], focal_px: float, cx: float, cy: float
) -> np.ndarray:
    """AoLP of a horizontal specular reflector's s-polarization per pixel, eq ``aolp_expected``.

    Parameters
    ----------
    horizon : Horizon
        The fitted ground plane's horizon ``a u + b v + c = 0`` [px].
    shape : tuple of int
        View size ``(H, W)`` [px].
    focal_px : float
        Focal length [px].
    cx, cy : float
        Principal point [px].

    Returns
    -------
    numpy.ndarray
        ``(H, W)`` float32 angle [rad, 0..pi) in the camera frame (x right, y down, from x towards y).

    >>> from polarwater_detector.ground import Horizon
    >>> phi = expected_aolp(Horizon(0.0, 1.0, -50.0), (100, 101), 100.0, 50.0, 60.0)  # pitched down
    >>> round(float(phi[90, 50]), 6)  # straight ahead under a level horizon: horizontal
    0.0
    >>> 0.0 < float(phi[90, 100]) < 0.1  # to the right it turns towards image-down
    True
    """
    if focal_px <= 0:
        raise ValueError(f"focal_px must be positive, got {focal_px}")
    normal = np.array([horizon.a, horizon.b, (horizon.c + horizon.a * cx + horizon.b * cy) / focal_px])
    u = np.arange(shape[1], dtype=np.float64)[None, :] - cx
    v = np.arange(shape[0], dtype=np.float64)[:, None] - cy
    # E = n x d with d = (u, v, f): only its x and y components set the angle in the sensor plane
    ex = normal[1] * focal_px - normal[2] * v
    ey = normal[2] * u - normal[0] * focal_px
    ex, ey = np.broadcast_arrays(ex, ey)
    return np.mod(np.arctan2(ey, ex), np.pi).astype(np.float32)


def aolp_match(aolp: np.ndarray, expected: np.ndarray) -> np.ndarray:
    """``cos 2 (aolp - expected)`` [-]: 1 where the angles agree, -1 where they are crossed.

    >>> match = aolp_match(np.array([0.0, np.pi / 4, np.pi / 2, np.pi]), np.zeros(4))
    >>> [round(float(x), 6) + 0.0 for x in match]
    [1.0, 0.0, -1.0, 1.0]
    """
    return np.cos(2.0 * (np.asarray(aolp, dtype=np.float32) - np.asarray(expected, dtype=np.float32)))


def parse_features(features: str | Sequence[str]) -> tuple[str, ...]:
    """Validate a feature set given as names or a comma-separated string.

    Raises
    ------
    TypeError
        If ``features`` is neither a string nor a sequence of strings.
    ConfigError
        If it is empty, repeats a name or names an unknown feature.
    """
    if isinstance(features, str):
        names = tuple(n.strip() for n in features.split(",") if n.strip())
    elif isinstance(features, Sequence) and all(isinstance(n, str) for n in features):
        names = tuple(features)
    else:
        raise TypeError(f"features must be a string or a sequence of strings, got {features!r}")
    unknown = [n for n in names if n not in FEATURE_NAMES]
    if unknown:
        raise ConfigError(f"unknown feature(s) {', '.join(unknown)}; choose from {', '.join(FEATURE_NAMES)}")
    if not names or len(set(names)) != len(names):
        raise ConfigError(
            f"features must be a non-empty list without repeats, got {', '.join(names) or 'none'}"
        )
    return names


def extract_features(
    left: np.ndarray,
    warped_right: np.ndarray,
    theta: np.ndarray,
    psi: np.ndarray,
    features: Sequence[str] = DEFAULT_FEATURES,
    rows: slice | None = None,
    polarization: Polarization | None = None,
    expected: np.ndarray | None = None,
) -> np.ndarray:
    """Stack the requested features per pixel.

    Parameters
    ----------
    left, warped_right : numpy.ndarray
        ``(H, W, 3)`` BGR uint8 views, pixel-aligned on the ground.
    theta, psi : numpy.ndarray
        ``(H, W)`` reflection and azimuth angles [rad].
    features : sequence of str
        Names from :data:`FEATURE_NAMES`, in output order.
    rows : slice, optional
        Compute only these rows (those below the horizon); the others are 0.
    polarization : Polarization, optional
        The left view's DoLP and AoLP from a DoFP raw; needed by ``dolp`` and ``aolp_rel``.
    expected : numpy.ndarray, optional
        ``(H, W)`` expected AoLP of water [rad] (:func:`expected_aolp`); needed by ``aolp_rel``.

    Returns
    -------
    numpy.ndarray
        ``(H, W, F)`` float32, a view of a feature-major ``(F, H, W)`` C-contiguous array
        (``np.moveaxis(features, -1, 0)`` is contiguous: one plane per feature, as the mixtures read it).

    Raises
    ------
    DataError
        A polarization feature is asked for without the DoFP rig's Stokes images.
    """
    names = parse_features(features)
    if not (left.shape == warped_right.shape and left.shape[:2] == theta.shape == psi.shape):
        raise ValueError(
            f"inconsistent shapes {left.shape}, {warped_right.shape}, {theta.shape}, {psi.shape}"
        )
    band = slice(0, theta.shape[0]) if rows is None else rows
    # uint8 HSV channels or float angles, on the rows of the band
    channels: dict[str, np.ndarray] = {"theta": theta[band], "psi": psi[band]}
    if {"sat_l", "val_l"} & set(names):
        hsv = _hsv(left[band])
        channels["sat_l"], channels["val_l"] = hsv[..., 1], hsv[..., 2]
    if "sat_r" in names:
        channels["sat_r"] = _hsv(warped_right[band])[..., 1]
    wanted = [n for n in POLARIZATION_FEATURES if n in names]
    if wanted and polarization is None:
        raise DataError(
            f"features {', '.join(wanted)} need a DoFP rig's raw mosaic "
            "(gt/<seq>/dofp_raw_left_*.png); this frame has none"
        )
    if polarization is not None and wanted:
        if polarization.shape != theta.shape:
            raise ValueError(f"polarization {polarization.shape} does not match the view {theta.shape}")
        channels["dolp"] = np.clip(polarization.dolp[band], 0.0, 1.0)
        if "aolp_rel" in names:
            if expected is None:
                raise ValueError("aolp_rel needs the expected AoLP of water (expected_aolp)")
            channels["aolp_rel"] = aolp_match(polarization.aolp[band], expected[band])
    planes = np.empty((len(names), *theta.shape), dtype=np.float32)
    planes[:, : band.start] = 0.0  # only the rows outside the band: zeroing all would double the writes
    planes[:, band.stop :] = 0.0
    for plane, name in zip(planes, names, strict=True):
        if channels[name].dtype == np.uint8:
            _unit(channels[name], out=plane[band])
        else:
            plane[band] = channels[name]
    return np.moveaxis(planes, 0, -1)


def _hsv(image: np.ndarray) -> np.ndarray:
    if image.ndim != 3 or image.shape[2] != 3 or image.dtype != np.uint8:
        raise ValueError(f"expected an HxWx3 uint8 BGR image, got {image.shape} {image.dtype}")
    return cv2.cvtColor(image, cv2.COLOR_BGR2HSV)


def _unit(channel: np.ndarray, out: np.ndarray | None = None) -> np.ndarray:
    """uint8 channel scaled to float32 [0, 1] (the same rounding as ``channel.astype(float32) / 255``)."""
    return np.divide(channel, np.float32(255.0), out=out, dtype=np.float32)
