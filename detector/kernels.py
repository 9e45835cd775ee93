"""Compiled per-pixel kernels of the hot stages: mixture log-densities and the horizon angles.

Both run in float32 in one pass over the pixels, with no BLAS call (a BLAS thread pool on a loaded
machine spins: with the earlier numpy version's 50 x 6 whitening products, the fast pipeline's
classification of the 1280x720 test frame took 1.6 s with OpenBLAS's threads and 0.06 s with one, at
a load average of 7 on 2 cores). Each kernel is compiled for its feature count
(a closure constant, so the compiler unrolls the small loops and vectorises the loop over pixels),
on first use (a few seconds) and cached on disk beside the module (numba's ``cache=True``; the
cache's key holds the closure's constants), so later processes load it in about 0.5 s. The
transcendental functions are written out as polynomials (Cody-Waite ``exp`` and Cephes ``atan``,
within a few float32 ulps) so that they vectorise too; the libm calls they replace are scalar. The
floating-point flags allow reassociation and contraction, not
the assumption that no value is NaN or infinite (pixels above a tilted horizon carry NaN angles).

References: W. J. Cody and W. Waite, *Software Manual for the Elementary Functions* (1980);
S. L. Moshier, *Cephes Math Library* (``expf.c``, ``atanf.c``).
"""

from __future__ import annotations

import functools
import math
from collections.abc import Callable
from typing import Any

import numba
import numpy as np
from llvmlite import ir
from numba.core import types
from numba.extending import intrinsic

_FLAGS = {"nsz", "arcp", "contract", "afn", "reassoc"}
_compiled = numba.njit(fastmath=_FLAGS, nogil=True, error_model="numpy", cache=True)
_inlined = numba.njit(fastmath=_FLAGS, nogil=True, error_model="numpy", inline="always")


@intrinsic
def _float_from_bits(typingctx: object, bits: types.Type) -> tuple[object, Callable[..., object]]:
    """The float32 whose IEEE 754 bits are the int32 ``bits`` (a register bitcast, for 2^k)."""

    def codegen(context: object, builder: ir.IRBuilder, signature: object, args: list[ir.Value]) -> ir.Value:
        return builder.bitcast(args[0], ir.FloatType())

    return types.float32(types.int32), codegen


@_inlined
def _exp_nonpositive(x: Any) -> Any:  # pragma: no cover - compiled
    """``exp(x)`` for ``x <= 0`` (Cody-Waite reduction, Cephes ``expf``; 0 below -87)."""
    x = max(x, np.float32(-87.0))
    k = math.floor(x * np.float32(1.4426950408889634) + np.float32(0.5))
    r = x - k * np.float32(0.693359375) - k * np.float32(-2.12194440e-4)
    m = (
        (
            (
                (
                    (
                        (np.float32(1.9875691500e-4) * r + np.float32(1.3981999507e-3)) * r
                        + np.float32(8.3334519073e-3)
                    )
                    * r
                    + np.float32(4.1665795894e-2)
                )
                * r
                + np.float32(1.6666665459e-1)
            )
            * r
            + np.float32(5.0000001201e-1)
        )
        * r
        * r
        + r
        + np.float32(1.0)
    )
    return m * _float_from_bits((np.int32(k) + np.int32(127)) << np.int32(23))  # type: ignore[call-arg]


@_inlined
def _atan(x: Any) -> Any:  # pragma: no cover - compiled
    """``arctan(x)`` [rad] (Cephes ``atanf``: reduced to ``|t| <= tan(pi/8)``, a degree-9 polynomial)."""
    a = abs(x)
    big = a > np.float32(2.414213562373095)
    mid = a > np.float32(0.4142135623730950)
    offset = np.float32(math.pi / 2) if big else (np.float32(math.pi / 4) if mid else np.float32(0.0))
    t = np.float32(-1.0) / a if big else ((a - np.float32(1.0)) / (a + np.float32(1.0)) if mid else a)
    z = t * t
    poly = (
        (np.float32(8.05374449538e-2) * z - np.float32(1.38776856032e-1)) * z + np.float32(1.99777106478e-1)
    ) * z
    y = offset + (poly - np.float32(3.33329491539e-1)) * z * t + t
    return y if x >= 0 else -y


@functools.cache
def _mixture_kernel(dims: int) -> Callable[..., None]:
    """The log-density kernel for ``dims`` features (compiled on its first call)."""

    @_compiled
    def kernel(
        x: np.ndarray,
        whiten: np.ndarray,
        bias: np.ndarray,
        log_norm: np.ndarray,
        bounds: np.ndarray,
        out: np.ndarray,
    ) -> None:  # pragma: no cover - compiled
        count = x.shape[1]
        components = log_norm.shape[0]
        per_component = np.empty((components, count), dtype=np.float32)
        for c in range(components):  # log pi_k N(x; a_k, S_k) = log_norm_k - |W_k x + b_k|^2
            row = per_component[c]
            for p in range(count):
                q = np.float32(0.0)
                for i in range(dims):  # W_k is lower-triangular
                    y = bias[c, i]
                    for j in range(i + 1):
                        y += whiten[c, i, j] * x[j, p]
                    q += y * y
                row[p] = log_norm[c] - q
        for m in range(bounds.shape[0] - 1):  # log-sum-exp over each mixture's components
            first, last = bounds[m], bounds[m + 1]
            top = out[m]
            top[:] = per_component[first]
            for c in range(first + 1, last):
                row = per_component[c]
                for p in range(count):
                    top[p] = max(top[p], row[p])
            total = per_component[first]  # its terms are added first, then it is free
            for p in range(count):
                total[p] = _exp_nonpositive(total[p] - top[p])
            for c in range(first + 1, last):
                row = per_component[c]
                for p in range(count):
                    total[p] += _exp_nonpositive(row[p] - top[p])
            for p in range(count):
                top[p] += math.log(total[p])

    return kernel


def mixture_log_densities(
    x: np.ndarray, whiten: np.ndarray, bias: np.ndarray, log_norm: np.ndarray, bounds: np.ndarray
) -> np.ndarray:
    """``log sum_k pi_k N(x; a_k, S_k)`` of several mixtures over the same F features, per column of ``x``.

    Parameters
    ----------
    x : numpy.ndarray
        ``(F, N)`` features, one row per feature (made contiguous float32).
    whiten : numpy.ndarray
        ``(C, F, F)`` lower-triangular ``sqrt(1/2) L_k^-1`` of every component of every mixture
        (``S_k = L_k L_k^T``), so that ``|W_k (x - a_k)|^2`` is half the Mahalanobis distance.
    bias : numpy.ndarray
        ``(C, F)`` ``-W_k a_k``.
    log_norm : numpy.ndarray
        ``(C,)`` ``log pi_k - (F log 2 pi + log |S_k|) / 2`` [nats].
    bounds : numpy.ndarray
        ``(M + 1,)`` integers: mixture ``m`` holds components ``bounds[m]:bounds[m + 1]``.

    Returns
    -------
    numpy.ndarray
        ``(M, N)`` float32 log-densities [nats]; NaN where a feature is NaN.

    Examples
    --------
    One standard normal component in one dimension: ``log N(0; 0, 1) = -log(2 pi) / 2``.

    >>> whiten = np.full((1, 1, 1), np.sqrt(0.5))
    >>> out = mixture_log_densities(np.zeros((1, 3)), whiten, np.zeros((1, 1)),
    ...                             np.array([-0.5 * np.log(2 * np.pi)]), np.array([0, 1]))
    >>> out.shape, bool(np.allclose(out, -0.9189385, atol=1e-6))
    ((1, 3), True)
    """
    columns = np.ascontiguousarray(x, dtype=np.float32)
    if columns.ndim != 2 or whiten.shape[1:] != (columns.shape[0],) * 2:
        raise ValueError(f"expected (F, N) features for {whiten.shape[1]} features, got {columns.shape}")
    out = np.empty((len(bounds) - 1, columns.shape[1]), dtype=np.float32)
    _mixture_kernel(columns.shape[0])(
        columns,
        np.ascontiguousarray(whiten, dtype=np.float32),
        np.ascontiguousarray(bias, dtype=np.float32),
        np.ascontiguousarray(log_norm, dtype=np.float32),
        np.ascontiguousarray(bounds, dtype=np.int64),
        out,
    )
    return out


@_compiled
def _angles_kernel(
    below: np.ndarray, first_row: int, coefficients: np.ndarray, theta: np.ndarray, psi: np.ndarray
) -> None:  # pragma: no cover - compiled
    cos_w, sin_w, a_n, b_n, c_n = (
        coefficients[0],
        coefficients[1],
        coefficients[2],
        coefficients[3],
        coefficients[4],
    )
    cx, cy, f2 = coefficients[5], coefficients[6], coefficients[7]
    t_h, t_h2, psi_scale = coefficients[8], coefficients[9], coefficients[10]
    nan = np.float32(np.nan)
    for r in range(theta.shape[0]):
        v = np.float32(first_row + r)
        s_row = (v - cy) * sin_w
        ri4_row = v * b_n + c_n
        mask = below[first_row + r]
        for u in range(theta.shape[1]):
            uf = np.float32(u)
            s = (uf - cx) * cos_w + s_row  # I2I4
            ri4 = uf * a_n + ri4_row  # RI4
            q = s * s + f2
            dot = ri4 * t_h + q + t_h2
            across = math.sqrt(q) * ri4
            angle = _atan(dot / across)  # atan2(dot, across), its quadrant restored below
            if across < 0:
                angle += np.float32(math.pi) if dot >= 0 else np.float32(-math.pi)
            theta[r, u] = angle if mask[u] else nan
            psi[r, u] = _atan(s * psi_scale) if mask[u] else nan


def horizon_angle_rows(
    below: np.ndarray, rows: slice, coefficients: tuple[float, ...]
) -> tuple[np.ndarray, np.ndarray]:
    """Theta and psi [rad] on the rows ``rows`` of a below-the-horizon mask, NaN where it is False.

    ``coefficients`` are ``(cos omega, sin omega, a/n, b/n, c/n, cx, cy, f^2, t_h, t_h^2,
    1/sqrt(f^2 + t_h^2))`` of :func:`~polarwater_detector.angles.horizon_angles`, whose closed
    forms this evaluates per pixel in float32.

    Returns
    -------
    tuple of numpy.ndarray
        ``(len(rows), W)`` float32 theta and psi.
    """
    shape = (rows.stop - rows.start, below.shape[1])
    theta, psi = np.empty(shape, dtype=np.float32), np.empty(shape, dtype=np.float32)
    _angles_kernel(
        np.ascontiguousarray(below), rows.start, np.asarray(coefficients, dtype=np.float32), theta, psi
    )
    return theta, psi
