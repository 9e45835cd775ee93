"""Step 3b: warp the right view onto the left view through the ground-plane disparity."""

from __future__ import annotations

import cv2
import numpy as np
from polarwater_detector.ground import GroundPlane


def warp_right_to_left(right: np.ndarray, plane: GroundPlane, rows: slice | None = None) -> np.ndarray:
    """Resample the right view so that ground pixels line up with the left view.

    A left pixel ``(u, v)`` on the ground sees the same point as the right pixel
    ``(u - d(u, v), v)`` with ``d = a u + b v + c``. This map is affine, so it is
    applied as an inverse affine warp (the same sampling as ``cv2.remap`` with
    ``map_x = u - d``, ``map_y = v``, but without building the maps).

    Parameters
    ----------
    right : numpy.ndarray
        Rectified right view ``(H, W)`` or ``(H, W, C)``.
    plane : GroundPlane
        Ground disparity plane [px].
    rows : slice, optional
        Warp only these rows (the ground's); the others are 0.

    Returns
    -------
    numpy.ndarray
        Warped right view, same shape and dtype; pixels mapped off the image replicate the border.
    """
    if right.ndim not in (2, 3):
        raise ValueError(f"right view must be 2-D or 3-D, got shape {right.shape}")
    height, width = right.shape[:2]
    first, last = (0, height) if rows is None else (rows.start, rows.stop)
    # output row r of the band is image row first + r: shift the source row by -first
    inverse = np.array([[1.0 - plane.a, -plane.b, -plane.c - plane.b * first], [0.0, 1.0, first]])
    out = np.empty_like(right)
    out[:first] = 0
    out[last:] = 0
    band = out[first:last]  # contiguous rows: OpenCV writes the warp into it in place
    warped = cv2.warpAffine(
        right,
        inverse,
        (width, last - first),
        dst=band,
        flags=cv2.INTER_LINEAR | cv2.WARP_INVERSE_MAP,
        borderMode=cv2.BORDER_REPLICATE,
    )
    if warped is not band and not np.shares_memory(warped, band):  # OpenCV allocated anew
        band[...] = warped
    return out
