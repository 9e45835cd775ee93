"""The sRGB transfer function: how a linear intensity becomes an 8-bit image.

One implementation for the simulator's recorded frames (:mod:`polarwater_simulator.sensor_model`
re-exports it) and the detector's S0 views of a DoFP camera's raw mosaics
(:func:`polarwater_detector.dofp.s0_view`), so that both give the same bytes.

Reference: IEC 61966-2-1:1999, Multimedia systems and equipment - Colour measurement and management -
Part 2-1: Default RGB colour space - sRGB.
"""

from __future__ import annotations

import numpy as np

SRGB_LINEAR_LIMIT = 0.0031308  # IEC 61966-2-1: the linear segment's end [-]


def srgb_encode(linear: np.ndarray) -> np.ndarray:
    """The sRGB transfer function (IEC 61966-2-1:1999) of linear values [-], clipped to [0, 1] first.

    The same float64 operations as ``colour.cctf_encoding(..., function="sRGB")`` on [0, 1]
    (there ``sign(x) |x|^p`` is ``x^p`` exactly), without its domain handling.

    >>> srgb_encode(np.array([0.0, 0.001, 0.18, 1.0, 2.0])).round(6).tolist()
    [0.0, 0.01292, 0.461356, 1.0, 1.0]
    """
    x = np.clip(np.asarray(linear, dtype=np.float64), 0.0, 1.0)
    return np.where(x <= SRGB_LINEAR_LIMIT, x * 12.92, 1.055 * x ** (1 / 2.4) - 0.055)


def encode_8bit(linear: np.ndarray) -> np.ndarray:
    """Linear values [-] through the sRGB transfer function, rounded to uint8 [DN].

    >>> encode_8bit(np.array([0.0, 0.18, 1.0])).tolist()
    [0, 118, 255]
    """
    return np.round(srgb_encode(linear) * 255.0).astype(np.uint8)
