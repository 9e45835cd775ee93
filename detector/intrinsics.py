"""Pinhole intrinsics: the one camera-model type shared by the simulator, the detector and the tests.

Pixel convention (OpenCV): pixel ``(i, j)`` has its centre at ``u = i, v = j``, so an
image-centred principal point is ``cx = (W - 1) / 2``. The ZED constants of the paper's rig
(Nguyen, Milford, Mahony, ICRA 2017) are written here once; :func:`zed_focal_px` is the only
place that scales the ZED's focal length to another image width.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np
from polarwater_detector.errors import CalibrationError

ZED_WIDTH, ZED_HEIGHT = 1280, 720
ZED_FOCAL_PX = 720.0
ZED_BASELINE_M = 0.12
ZED_HEIGHT_M = 1.77


def zed_focal_px(width: int) -> float:
    """Return the ZED's nominal focal length [px] at an image ``width`` [px]: 720 px at 1280.

    >>> zed_focal_px(320)
    180.0
    """
    return ZED_FOCAL_PX * width / ZED_WIDTH


@dataclass(frozen=True)
class Intrinsics:
    """A pinhole camera's intrinsics, with optional radial distortion.

    Attributes
    ----------
    width, height : int
        Image size [px].
    fx, fy : float
        Focal lengths [px].
    cx, cy : float
        Principal point [px, OpenCV convention: pixel centres at integers].
    k1, k2 : float
        Radial distortion coefficients [-] (OpenCV convention); 0 for an ideal camera.

    Examples
    --------
    >>> Intrinsics.centred(320, 180, 180.0).matrix().tolist()
    [[180.0, 0.0, 159.5], [0.0, 180.0, 89.5], [0.0, 0.0, 1.0]]
    """

    width: int
    height: int
    fx: float
    fy: float
    cx: float
    cy: float
    k1: float = 0.0
    k2: float = 0.0

    def __post_init__(self) -> None:
        if int(self.width) <= 0 or int(self.height) <= 0:
            raise CalibrationError(f"image size must be positive, got {self.width}x{self.height}")
        for name in ("fx", "fy"):
            value = getattr(self, name)
            if isinstance(value, bool) or not (math.isfinite(value) and value > 0):
                raise CalibrationError(f"{name} must be a positive number [px], got {value!r}")
        for name in ("cx", "cy", "k1", "k2"):
            if not math.isfinite(getattr(self, name)):
                raise CalibrationError(f"{name} must be finite, got {getattr(self, name)!r}")

    @classmethod
    def centred(
        cls, width: int, height: int, focal_px: float, cx: float | None = None, cy: float | None = None
    ) -> Intrinsics:
        """Square pixels of focal length ``focal_px`` [px]; the principal point at the centre unless given."""
        return cls(
            width=int(width),
            height=int(height),
            fx=float(focal_px),
            fy=float(focal_px),
            cx=(width - 1) / 2.0 if cx is None else float(cx),
            cy=(height - 1) / 2.0 if cy is None else float(cy),
        )

    @classmethod
    def zed(cls, width: int = ZED_WIDTH, height: int = ZED_HEIGHT) -> Intrinsics:
        """Return the paper's nominal ZED view: f = 720 px at 1280x720 (scaled with the width), centred."""
        return cls.centred(width, height, zed_focal_px(width))

    @property
    def size(self) -> tuple[int, int]:
        """``(width, height)`` [px]."""
        return int(self.width), int(self.height)

    @property
    def principal_point(self) -> tuple[float, float]:
        """``(cx, cy)`` [px]."""
        return float(self.cx), float(self.cy)

    @property
    def is_ideal(self) -> bool:
        """True without distortion."""
        return self.k1 == 0.0 and self.k2 == 0.0

    def matrix(self) -> np.ndarray:
        """Return the 3x3 calibration matrix K [px]."""
        return np.array([[self.fx, 0.0, self.cx], [0.0, self.fy, self.cy], [0.0, 0.0, 1.0]])

    def distortion(self) -> np.ndarray:
        """OpenCV distortion coefficients ``(k1, k2, p1, p2)`` [-]."""
        return np.array([self.k1, self.k2, 0.0, 0.0])

    def scaled(self, width: int, height: int) -> Intrinsics:
        """Return the same camera resampled to ``width x height`` [px], scaled by ``height / self.height``.

        The field of view is kept vertically and the image centred horizontally (a crop or a pad
        when the aspect ratio differs); pixel centres map as ``u' = (u + 0.5) s - 0.5 + offset``.

        >>> Intrinsics.zed().scaled(2208, 1242).fx
        1242.0
        """
        return self.resampled(height / self.height, width, height)

    def resampled(self, zoom: float, width: int, height: int) -> Intrinsics:
        """Return the same camera with its image zoomed by ``zoom``, then centred in ``width x height``.

        Focal lengths scale by ``zoom``; the zoomed image is cropped or padded symmetrically, so
        that pixel centres map as ``u' = (u + 0.5) zoom - 0.5 + (width - zoom W) / 2`` (and so for
        ``v``). This is how a ZED's resolutions relate: 2K and FHD are HD at twice the focal length,
        VGA at half (:data:`polarwater_detector.layout.ZED_SECTION_ZOOM`).

        >>> Intrinsics.zed().resampled(2.0, 2208, 1242).fx, Intrinsics.zed().resampled(2.0, 2208, 1242).cx
        (1440.0, 1103.5)
        """
        return replace(
            self,
            width=int(width),
            height=int(height),
            fx=self.fx * zoom,
            fy=self.fy * zoom,
            cx=(self.cx + 0.5) * zoom - 0.5 + (width - self.width * zoom) / 2.0,
            cy=(self.cy + 0.5) * zoom - 0.5 + (height - self.height * zoom) / 2.0,
        )

    def close_to(self, other: Intrinsics, px: float = 1e-3) -> bool:
        """Tell whether both describe the same image size and agree to ``px`` [px] (distortion to 1e-9)."""
        return (
            self.size == other.size
            and all(abs(getattr(self, k) - getattr(other, k)) <= px for k in ("fx", "fy", "cx", "cy"))
            and all(abs(getattr(self, k) - getattr(other, k)) <= 1e-9 for k in ("k1", "k2"))
        )
