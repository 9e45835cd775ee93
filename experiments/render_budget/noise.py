"""The reference's own noise: measured directly, cross-checked by fitting the raw budgets' errors."""

from __future__ import annotations

from typing import Any

import numpy as np

NOISE_SPLIT = 4  # the reference-noise renders take reference_spp / NOISE_SPLIT spp each
NOISE_FRAMES = 4  # frames whose reference noise is measured directly
NOISE_FIT_MIN_SPP = 32  # below this the raw contrast (a ratio) is not yet in its 1/spp regime (measured)


def fit_noise(spps: list[int], ms: list[float]) -> tuple[float, float]:
    """Fit ``ms = a / spp + c`` by least squares: per-sample variance ``a`` and floor ``c``.

    ``ms`` are mean squared errors of independent renders at ``spp`` against one reference; ``c``
    is the reference's own variance (what every measured error shares).

    >>> a, c = fit_noise([16, 64, 256], [0.5 / 16 + 0.001, 0.5 / 64 + 0.001, 0.5 / 256 + 0.001])
    >>> round(a, 6), round(c, 6)
    (0.5, 0.001)
    """
    design = np.stack([1.0 / np.asarray(spps, dtype=float), np.ones(len(spps))], axis=1)
    (a, c), *_ = np.linalg.lstsq(design, np.asarray(ms, dtype=float), rcond=None)
    return float(a), float(c)


def reference_noise(
    rows: list[dict[str, Any]], reference_spp: int, region: str, direct: list[dict[str, Any]] | None = None
) -> dict[str, Any]:
    """The band reference's own noise (RMS) in the films' contrast.

    The error of a budget against the reference is sqrt(var_budget + var_reference), since the two
    are rendered with independent seeds, so the reference's variance is subtracted
    (:func:`net_rms`). It is measured directly where ``direct`` holds
    :meth:`BudgetRun.measure_reference_noise` frames: ``measured_rms``, the floor used. Two
    cross-checks come from fitting the raw budgets' squared errors (spp >= :data:`NOISE_FIT_MIN_SPP`)
    to ``a / spp + c``: the fitted floor ``sqrt(c)`` and ``sqrt(a / reference_spp)``. Without a
    direct measurement the smaller of the two is the floor (it subtracts less).
    """
    raw = [
        (r["spp"], r["contrast_rms"][region] ** 2)
        for r in rows
        if not r["denoise"] and r["spp"] >= NOISE_FIT_MIN_SPP and r["contrast_rms"][region] is not None
    ]
    out: dict[str, Any] = {"fit_spps": [s for s, _ in raw], "fitted_rms": None, "law_rms": None}
    if len(raw) >= 3:
        a, c = fit_noise([s for s, _ in raw], [m for _, m in raw])
        out["fitted_rms"] = float(np.sqrt(max(c, 0.0)))
        out["law_rms"] = float(np.sqrt(max(a, 0.0) / reference_spp))
    out["measured_rms"] = None
    if direct:
        sse = sum(f["difference_sse"][region][0] for f in direct)
        count = sum(f["difference_sse"][region][1] for f in direct)
        spp = direct[0]["spp"]
        if count:
            out["measured_rms"] = float(np.sqrt(sse / count / 2.0 * spp / reference_spp))
            out["measured_frames"] = [f["frame"] for f in direct]
    candidates = [v for v in (out["fitted_rms"], out["law_rms"]) if v is not None]
    out["floor_rms"] = (
        out["measured_rms"] if out["measured_rms"] is not None else min(candidates, default=None)
    )
    return out


def net_rms(measured: float | None, noise: dict[str, Any]) -> float | None:
    """The error of a budget itself: ``sqrt(measured^2 - reference floor^2)`` (0 if negative).

    >>> net_rms(0.05, {"floor_rms": 0.03})
    0.04
    """
    if measured is None or noise.get("floor_rms") is None:
        return measured
    return round(float(np.sqrt(max(measured**2 - noise["floor_rms"] ** 2, 0.0))), 12)
