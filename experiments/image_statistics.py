"""Image statistics of rendered frames against natural images (issue 21).

Two statistics of the left view's luminance, per frame, then mean and standard error over the
frames of each dataset folder:

* the slope ``alpha`` of the radially averaged power spectrum, ``P(f) ~ f^-alpha``
  (eq ``power_spectrum_slope``): natural images give 1.88 +- 0.43 (mean +- s.d. over 276
  calibrated images, van der Schaaf & van Hateren [1]_); white noise gives 0;
* the kurtosis ``E[(g - mean)^4] / var^2`` of the horizontal and vertical luminance
  differences (eq ``gradient_kurtosis``): 3 for Gaussian data, well above for natural images,
  whose gradients are sparse and heavy-tailed (e.g. Huang & Mumford [2]_, Simoncelli &
  Olshausen [3]_).

The luminance is linear: the 8-bit sRGB frame decoded by the sRGB transfer function, then
``Y = 0.2126 R + 0.7152 G + 0.0722 B``. Before the FFT each view loses its mean and is
multiplied by a 2D Hann window, so the frame's edges add no spurious ``1/f^2`` power. The
slope is the least-squares line through ``log P`` against ``log f`` over
:data:`FIT_BAND` cycles per pixel, in logarithmically spaced radial bins.

Run: ``python -m polarwater_experiments.image_statistics NAME=FOLDER ... --out DIR`` writes
``DIR/image_statistics.json`` and ``.md``.

References
----------
.. [1] A. van der Schaaf, J. H. van Hateren, "Modelling the power spectra of natural images:
   statistics and information", Vision Research 36(17), 2759-2770 (1996).
.. [2] J. Huang, D. Mumford, "Statistics of natural images and models", CVPR 1999.
.. [3] E. P. Simoncelli, B. A. Olshausen, "Natural image statistics and neural
   representation", Annu. Rev. Neurosci. 24, 1193-1216 (2001).
"""

from __future__ import annotations

import argparse
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from polarwater_experiments.tables import round_to_uncertainty

NATURAL_ALPHA = (1.88, 0.43)  # mean, s.d. over images (van der Schaaf & van Hateren 1996)
FIT_BAND = (8.0 / 360.0, 0.25)  # [cycles/px]: 8 cycles per 360 px view height to half the Nyquist 0.5
RADIAL_BINS = 24
GAUSSIAN_KURTOSIS = 3.0


def srgb_luminance(image: np.ndarray) -> np.ndarray:
    """Linear relative luminance [-] of an 8-bit sRGB image (H, W, 3), channels in RGB order.

    >>> float(srgb_luminance(np.full((1, 1, 3), 255, np.uint8))[0, 0])
    1.0
    """
    rgb = np.asarray(image, dtype=np.float64) / 255.0
    linear = np.where(rgb <= 0.04045, rgb / 12.92, ((rgb + 0.055) / 1.055) ** 2.4)
    return linear @ np.array([0.2126, 0.7152, 0.0722])


def radial_power_spectrum(luminance: np.ndarray, bins: int = RADIAL_BINS) -> tuple[np.ndarray, np.ndarray]:
    """Radially averaged power spectrum of a windowed, mean-free image.

    Returns the bin centres [cycles/px] (log-spaced between 1/min(H, W) and 0.5) and the mean
    power in each bin [luminance^2 px^2].
    """
    lum = np.asarray(luminance, dtype=np.float64)
    height, width = lum.shape
    window = np.outer(np.hanning(height), np.hanning(width))
    power = np.abs(np.fft.fft2((lum - lum.mean()) * window)) ** 2
    fy = np.fft.fftfreq(height)[:, None]
    fx = np.fft.fftfreq(width)[None, :]
    radius = np.hypot(fx, fy).ravel()
    edges = np.geomspace(1.0 / min(height, width), 0.5, bins + 1)
    index = np.digitize(radius, edges) - 1
    valid = (index >= 0) & (index < bins)
    total = np.bincount(index[valid], power.ravel()[valid], minlength=bins)
    count = np.bincount(index[valid], minlength=bins)
    centres = np.sqrt(edges[:-1] * edges[1:])
    keep = count > 0
    return centres[keep], total[keep] / count[keep]


def power_spectrum_slope(luminance: np.ndarray, band: tuple[float, float] = FIT_BAND) -> tuple[float, float]:
    """``alpha`` of ``P(f) ~ f^-alpha`` (eq ``power_spectrum_slope``) and its fit's standard error.

    Examples
    --------
    White noise has a flat spectrum:

    >>> alpha, _ = power_spectrum_slope(np.random.default_rng(0).normal(size=(360, 640)))
    >>> abs(alpha) < 0.1
    True
    """
    frequency, power = radial_power_spectrum(luminance)
    low, high = band
    keep = (frequency >= low) & (frequency <= high) & (power > 0)
    if keep.sum() < 3:
        raise ValueError(f"fewer than 3 radial bins in the fit band {band} cycles/px")
    x, y = np.log(frequency[keep]), np.log(power[keep])
    design = np.stack([x, np.ones_like(x)], axis=-1)
    coefficients, residual, _, _ = np.linalg.lstsq(design, y, rcond=None)
    dof = max(len(x) - 2, 1)
    sigma2 = float(residual[0]) / dof if residual.size else 0.0
    se = math.sqrt(sigma2 / float(np.sum((x - x.mean()) ** 2)))
    return float(-coefficients[0]), se


def gradient_kurtosis(luminance: np.ndarray) -> float:
    """Kurtosis of the pooled horizontal and vertical luminance differences (eq ``gradient_kurtosis``) [-].

    >>> round(gradient_kurtosis(np.random.default_rng(1).normal(size=(400, 400))), 1)
    3.0
    """
    lum = np.asarray(luminance, dtype=np.float64)
    g = np.concatenate([np.diff(lum, axis=1).ravel(), np.diff(lum, axis=0).ravel()])
    g = g - g.mean()
    variance = float(np.mean(g * g))
    if variance == 0.0:
        raise ValueError("the image is uniform: its gradients have no kurtosis")
    return float(np.mean(g**4) / variance**2)


def power_law_noise(shape: tuple[int, int], alpha: float, seed: int = 0) -> np.ndarray:
    """Gaussian noise with power spectrum ``f^-alpha`` (random phases), for tests.

    >>> power_law_noise((64, 96), 2.0).shape
    (64, 96)
    """
    rng = np.random.default_rng(seed)
    fy = np.fft.fftfreq(shape[0])[:, None]
    fx = np.fft.fftfreq(shape[1])[None, :]
    radius = np.hypot(fx, fy)
    radius[0, 0] = np.inf
    spectrum = np.fft.fft2(rng.normal(size=shape)) * radius ** (-alpha / 2.0)
    return np.real(np.fft.ifft2(spectrum))


@dataclass(frozen=True)
class FrameStatistics:
    """One frame's left-view statistics."""

    frame: str
    alpha: float
    alpha_fit_se: float
    kurtosis: float


def frame_statistics(path: Path) -> FrameStatistics:
    """The statistics of the left view of one side-by-side frame file."""
    import cv2
    from polarwater_detector.images import read_stereo_frame

    left, _ = read_stereo_frame(path)
    luminance = srgb_luminance(cv2.cvtColor(left, cv2.COLOR_BGR2RGB))
    alpha, se = power_spectrum_slope(luminance)
    return FrameStatistics(path.name, alpha, se, gradient_kurtosis(luminance))


def frames_of(folder: Path) -> list[Path]:
    """The side-by-side frames of a dataset folder (``video_*/img_*.png`` or ``.ppm``)."""
    frames = sorted(p for p in folder.glob("video_*/img_*") if p.suffix in (".png", ".ppm"))
    if not frames:
        raise FileNotFoundError(f"no video_*/img_* frames in {folder}")
    return frames


def _mean_se(values: list[float]) -> dict[str, float | None]:
    """Mean, standard error and s.d. over frames (None for one frame)."""
    a = np.asarray(values, dtype=float)
    if a.size < 2:
        return {"mean": float(a.mean()), "se": None, "sd": None}
    sd = float(a.std(ddof=1))
    return {"mean": float(a.mean()), "se": sd / math.sqrt(a.size), "sd": sd}


def dataset_statistics(folder: Path) -> dict[str, Any]:
    """Per-frame statistics of a dataset folder and their means +- standard errors over frames."""
    rows = [frame_statistics(p) for p in frames_of(folder)]
    return {
        "folder": str(folder),
        "frames": len(rows),
        "alpha": _mean_se([r.alpha for r in rows]),
        "alpha_fit_se": float(np.mean([r.alpha_fit_se for r in rows])),
        "kurtosis": _mean_se([r.kurtosis for r in rows]),
        "per_frame": [vars(r) for r in rows],
    }


def statistics_rows(result: dict[str, Any]) -> list[tuple[str, int | str, str, str]]:
    """(dataset, frames, alpha, kurtosis) rows, the natural-image reference first, rounded to the errors.

    alpha's uncertainty is the larger of its standard error over frames and the per-frame fit's.
    """
    mean, sd = result["reference"]["alpha"]
    rows: list[tuple[str, int | str, str, str]] = [
        ("natural images (van der Schaaf & van Hateren 1996)", 276, f"{mean} (s.d. {sd})", ">> 3")
    ]
    for name, row in result["datasets"].items():
        spread = max(row["alpha"]["se"] or 0.0, row["alpha_fit_se"])
        alpha = round_to_uncertainty(row["alpha"]["mean"], spread)
        kurtosis = round_to_uncertainty(row["kurtosis"]["mean"], row["kurtosis"]["se"])
        rows.append((name, row["frames"], alpha, kurtosis))
    return rows


def statistics_table(result: dict[str, Any]) -> Any:
    """The report's table of :func:`statistics_rows`."""
    from polarwater_experiments.tables import Column, Table

    return Table(
        "Image statistics of the left view's linear luminance against natural images: alpha, the slope "
        "of the radially averaged power spectrum, and the kurtosis of the luminance differences "
        "(Gaussian: 3); means over frames, rounded to their uncertainty.",
        (Column("dataset"), Column("frames", fmt="{:d}"), Column("alpha"), Column("gradient kurtosis")),
        statistics_rows(result),
    )


def markdown(result: dict[str, Any]) -> str:
    """The results as a Markdown table, rounded to their uncertainties."""
    lines = [
        "# Image statistics of rendered frames against natural images",
        "",
        f"Left view's linear luminance. alpha: slope of the radially averaged power spectrum over "
        f"{result['fit_band_cycles_per_px'][0]:.3g}-{result['fit_band_cycles_per_px'][1]:g} cycles/px "
        "(Hann window); kurtosis of the horizontal and vertical luminance differences (Gaussian: 3). "
        "Mean over frames; alpha's uncertainty is the larger of its standard error over frames and "
        "the mean standard error of the per-frame line fit (the spectrum's departure from a power "
        "law), the kurtosis's its standard error over frames.",
        "",
        "| dataset | frames | alpha | gradient kurtosis |",
        "|---|---|---|---|",
    ]
    lines += [f"| {n} | {f} | {a} | {k} |" for n, f, a, k in statistics_rows(result)]
    notes = result.get("notes")
    if notes:
        lines += ["", *notes]
    return "\n".join(lines) + "\n"


def run(datasets: dict[str, Path], notes: list[str] | None = None) -> dict[str, Any]:
    """The statistics of each named dataset folder, with the natural-image reference."""
    return {
        "reference": {
            "alpha": list(NATURAL_ALPHA),
            "alpha_source": "van der Schaaf & van Hateren 1996, mean and s.d. over 276 images",
            "kurtosis": "natural-image gradients are heavy-tailed (kurtosis >> 3; Gaussian 3)",
        },
        "fit_band_cycles_per_px": list(FIT_BAND),
        "datasets": {name: dataset_statistics(folder) for name, folder in datasets.items()},
        "notes": notes or [],
    }


def _named_folder(text: str) -> tuple[str, Path]:
    name, sep, folder = text.rpartition("=")  # the name may hold "=", the folder seldom does
    if not sep or not name or not folder:
        raise argparse.ArgumentTypeError(f"expected NAME=FOLDER, got {text!r}")
    return name, Path(folder)


def main(argv: list[str] | None = None) -> dict[str, Any]:
    """``python -m polarwater_experiments.image_statistics NAME=FOLDER ... --out DIR``."""
    from polarwater_detector.fileio import ensure_folder, write_json, write_text

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("datasets", nargs="+", type=_named_folder, help="NAME=FOLDER of a rendered dataset")
    parser.add_argument("--out", required=True, help="folder for image_statistics.json and .md")
    parser.add_argument("--note", action="append", default=[], help="a line for the Markdown's notes")
    args = parser.parse_args(argv)
    result = run(dict(args.datasets), args.note)
    out = ensure_folder(Path(args.out))
    write_json(out / "image_statistics.json", result)
    write_text(out / "image_statistics.md", markdown(result))
    print(markdown(result))
    return result


if __name__ == "__main__":
    main()
