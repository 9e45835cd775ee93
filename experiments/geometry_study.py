"""Where the ground-plane error comes from: one cause at a time, against the generator's ground truth.

For every frame of one or more rendered datasets (``gt/`` disparity and angles, ``meta/`` pose), the
ground plane is fitted several ways that each remove or change one possible error source:

- ``gt disparity``: the generator's own disparity map in the triangle (the fit and the pose
  conversions alone);
- ``sgbm``: the pipeline's SGBM disparity (the default, and at other SGBM scales);
- ``sgbm, road points only``: SGBM, but only where the truth is on the road plane and dry (removes
  puddles, cars, kerbs and verges inside the triangle);
- ``sgbm, all points``: no subsampling to ``max_points`` (too few points?);
- ``sgbm, loss scale X``: another Cauchy scale;
- ``sgbm, triangle ...``: another triangle;
- ``sgbm, pose prior``: the named prior option (:data:`~polarwater_detector.ground.PlaneFitConfig.prior`);
- ``sgbm, no pre-smoothing``: SGBM without its Gaussian pre-smoothing (which erases the road's fine grain);
- ``... + refinement``: the plane refined by direct block alignment of the views
  (:mod:`~polarwater_detector.plane_refinement`), the pipeline's default step 2b; every other row
  is the SGBM fit alone, to measure one cause at a time.

Each row reports the horizon row error at the principal point's column (median and 95th
percentile of its absolute value), the roll error (median absolute), theta and psi (mean absolute
over the ground pixels) and the camera height (median absolute relative error), and the SGBM
disparity error on true-road pixels (median and MAD) that explains them.
Run ``python -m polarwater_experiments.geometry_study DATA [DATA ...] [--splits test] [--only TEXT ...]
[--json FILE]``.
"""

from __future__ import annotations

import argparse
import dataclasses
import math
from collections.abc import Callable
from pathlib import Path
from typing import Any

import cv2
import numpy as np
from polarwater_detector.angles import horizon_angles
from polarwater_detector.calibration import StereoCalibration, load_calibration
from polarwater_detector.config import FAR_ROAD
from polarwater_detector.dataset import load_gt_angles, load_split
from polarwater_detector.errors import NoGroundError
from polarwater_detector.fileio import write_json
from polarwater_detector.geometry_errors import pose_errors, true_plane
from polarwater_detector.ground import PlaneFitConfig, fit_ground_plane, ground_triangle, horizon_line
from polarwater_detector.images import read_mask, read_stereo_frame
from polarwater_detector.plane_refinement import PlaneRefineConfig, refine_or_reseed
from polarwater_detector.stereo import StereoConfig, compute_disparity

TARGETS = {
    "horizon_median_px": 2.0,
    "horizon_p95_px": 6.0,
    "roll_median_deg": 0.5,
    "theta_mae_deg": 0.5,
    "psi_mae_deg": 0.5,
    "height_median_pct": 5.0,
}
ROAD_TOLERANCE_PX = 0.25  # a pixel is on the road plane when its true disparity is this close to it


@dataclasses.dataclass(frozen=True)
class Variant:
    """One way of fitting the plane: which disparity map, which points, which fit settings."""

    name: str
    stereo_scale: float | None  # None: the generator's disparity
    plane: PlaneFitConfig = dataclasses.field(default_factory=PlaneFitConfig)
    road_only: bool = False
    refine: PlaneRefineConfig = dataclasses.field(default_factory=lambda: PlaneRefineConfig(method="none"))
    smooth_sigma_px: float = StereoConfig().smooth_sigma_px
    fallback: PlaneFitConfig | None = None  # refit region when the refinement declines the fit

    @property
    def stereo(self) -> StereoConfig | None:
        """SGBM settings of the variant (None: the generator's disparity)."""
        if self.stereo_scale is None:
            return None
        return StereoConfig(scale=self.stereo_scale, smooth_sigma_px=self.smooth_sigma_px)


REFINED = PlaneRefineConfig()
VARIANTS = (
    Variant("gt disparity", None),
    Variant("sgbm (default scale)", 0.625),
    Variant("sgbm 1/4 size", 0.25),
    Variant("sgbm full size", 1.0),
    Variant("sgbm, no pre-smoothing", 0.625, smooth_sigma_px=0.0),
    Variant("sgbm, road points only", 0.625, road_only=True),
    Variant("sgbm, all points", 0.625, PlaneFitConfig(max_points=10**7)),
    Variant("sgbm, loss scale 0.3 px", 0.625, PlaneFitConfig(cauchy_scale_px=0.3)),
    Variant("sgbm, loss scale 3 px", 0.625, PlaneFitConfig(cauchy_scale_px=3.0)),
    Variant("sgbm, triangle narrow low", 0.625, PlaneFitConfig(apex=(0.5, 0.7), base=(0.25, 0.75))),
    Variant("sgbm, triangle wide", 0.625, PlaneFitConfig(apex=(0.5, 0.5), base=(0.0, 1.0), bottom=1.0)),
    Variant("sgbm, pose prior", 0.625, PlaneFitConfig(prior="pose")),
    Variant("default: sgbm + refinement", 0.625, refine=REFINED, fallback=FAR_ROAD),
    Variant("fast: sgbm 1/4 + refinement", 0.25, refine=REFINED, fallback=FAR_ROAD),
    Variant("sgbm + refinement, no far-road fallback", 0.625, refine=REFINED),
    Variant("sgbm + refinement, no coarse", 0.625, refine=PlaneRefineConfig(coarse_iterations=0)),
    Variant("sgbm + refinement, 2 iterations", 0.625, refine=PlaneRefineConfig(iterations=2)),
    Variant("sgbm + refinement, one round", 0.625, refine=PlaneRefineConfig(rounds=1)),
    Variant("fast: sgbm 1/4 + refinement, one round", 0.25, refine=PlaneRefineConfig(rounds=1)),
    Variant(
        "sgbm + refinement, no ncc pass",
        0.625,
        refine=PlaneRefineConfig(min_correlation=-1.0),
    ),
    Variant(
        "sgbm + refinement, road blocks only",
        0.625,
        road_only=True,
        refine=REFINED,
    ),
)


def _gt_disparity(record: Any, shape: tuple[int, int]) -> np.ndarray:
    path = record.data_dir / "gt" / record.seq / f"disparity_{record.index:09d}.png"
    raw = cv2.imread(str(path), cv2.IMREAD_UNCHANGED)
    if raw is None or raw.shape != shape:
        raise FileNotFoundError(f"{path}: no ground-truth disparity of shape {shape}")
    disparity = raw.astype(np.float32) / 256.0
    disparity[raw == 0] = np.nan
    return disparity


def frame_rows(
    record: Any, calib: StereoCalibration, variants: tuple[Variant, ...] = VARIANTS
) -> list[dict[str, Any]]:
    """Per-variant errors of one frame (and the SGBM disparity error on its true-road pixels)."""
    shape = (calib.height, calib.width)
    left, right = calib.rectify(*read_stereo_frame(record.image, (calib.width, calib.height)))
    truth_disparity = _gt_disparity(record, shape)
    road = (np.abs(truth_disparity - true_plane(calib).disparity(shape)) < ROAD_TOLERANCE_PX) & ~read_mask(
        record.mask, shape
    )
    gt_angles = load_gt_angles(record.gt_path("angles"), shape) if record.gt_path("angles") else None
    maps: dict[StereoConfig | None, np.ndarray] = {None: truth_disparity}
    rows = []
    for variant in variants:
        stereo = variant.stereo
        if stereo not in maps and stereo is not None:
            maps[stereo] = compute_disparity(left, right, stereo)
        disparity = maps[stereo]
        if variant.road_only:
            disparity = np.where(road, disparity, np.nan)
        row: dict[str, Any] = {"image": str(record.image), "variant": variant.name}
        triangle = ground_triangle(shape, variant.plane)
        if variant.stereo_scale is not None:
            error = (disparity - truth_disparity)[triangle & road & np.isfinite(disparity)]
            row["sgbm_median_px"] = float(np.median(error)) if error.size else None
            row["sgbm_mad_px"] = float(np.median(np.abs(error - np.median(error)))) if error.size else None
        row["road_fraction"] = float(road[triangle].mean())
        try:
            fitted = fit_ground_plane(disparity, variant.plane, calib=calib)
            plane = refine_or_reseed(
                left,
                right,
                disparity,
                fitted,
                variant.refine,
                variant.plane,
                variant.fallback,
                calib,
                allowed=road if variant.road_only else None,
            )
            horizon = horizon_line(plane, shape)
        except NoGroundError as exc:
            row["flagged"] = str(exc)
            rows.append(row)
            continue
        errors = pose_errors(plane, calib)
        row.update(
            horizon_px=errors["horizon_row_error_px"],
            roll_deg=errors["roll_deg_error"],
            height_pct=100.0 * errors["height_m_error"] / float(calib.camera_height_m or math.nan),
            pitch_deg=errors["pitch_deg_error"],
            inliers=plane.inlier_fraction,
        )
        if gt_angles is not None:
            below = horizon.below(shape)
            theta, psi = horizon_angles(horizon, below, calib.fx, calib.cx, calib.cy)
            for name, est, ref in (("theta", theta, gt_angles[0]), ("psi", psi, gt_angles[1])):
                valid = np.isfinite(est) & np.isfinite(ref)
                row[f"{name}_mae_deg"] = float(np.degrees(np.abs(est - ref)[valid]).mean())
        rows.append(row)
    return rows


def summarise(
    rows: list[dict[str, Any]], variants: tuple[Variant, ...] = VARIANTS
) -> dict[str, dict[str, Any]]:
    """Per variant: the target statistics over its frames (flagged frames counted apart)."""
    out: dict[str, dict[str, Any]] = {}
    for variant in variants:
        mine = [r for r in rows if r["variant"] == variant.name]
        fitted = [r for r in mine if "flagged" not in r]

        def stat(key: str, how: Callable[[np.ndarray], float], rows_: list[dict[str, Any]] = fitted) -> Any:
            values = np.array([abs(r[key]) for r in rows_ if r.get(key) is not None], dtype=float)
            return float(how(values)) if values.size else None

        out[variant.name] = {
            "frames": len(mine),
            "flagged": len(mine) - len(fitted),
            "horizon_median_px": stat("horizon_px", np.median),
            "horizon_p95_px": stat("horizon_px", lambda v: np.percentile(v, 95)),
            "roll_median_deg": stat("roll_deg", np.median),
            "theta_mae_deg": stat("theta_mae_deg", np.mean),
            "psi_mae_deg": stat("psi_mae_deg", np.mean),
            "height_median_pct": stat("height_pct", np.median),
            "sgbm_median_px": (
                None
                if variant.stereo_scale is None
                else float(
                    np.median([r["sgbm_median_px"] for r in mine if r.get("sgbm_median_px") is not None])
                )
            ),
            "sgbm_mad_px": (
                None
                if variant.stereo_scale is None
                else float(np.median([r["sgbm_mad_px"] for r in mine if r.get("sgbm_mad_px") is not None]))
            ),
            "road_fraction": stat("road_fraction", np.median, mine),
        }
    return out


def format_summary(summary: dict[str, dict[str, Any]], frames: str) -> str:
    """Plain-text table of :func:`summarise`, with the targets and whether each is met."""
    keys = list(TARGETS)
    head = f"{'variant':<34}{'n':>4}" + "".join(f"{k.replace('_', ' '):>17}" for k in keys)
    head += f"{'sgbm med/MAD px':>17}{'road':>6}"
    lines = [
        f"ground-plane error by cause on {frames}",
        "targets: " + ", ".join(f"{k} <= {v}" for k, v in TARGETS.items()),
        head,
    ]

    def cell(value: Any, target: float | None = None) -> str:
        if value is None:
            return f"{'n/a':>17}"
        mark = "" if target is None else (" ok" if value <= target else " MISS")
        return f"{value:.2f}{mark}".rjust(17)

    for name, row in summary.items():
        sgbm = (
            "" if row["sgbm_median_px"] is None else f"{row['sgbm_median_px']:+.2f}/{row['sgbm_mad_px']:.2f}"
        )
        lines.append(
            f"{name:<34}{row['frames'] - row['flagged']:>4}"
            + "".join(cell(row[k], TARGETS[k]) for k in keys)
            + f"{sgbm:>17}{row['road_fraction'] or 0:6.2f}"
        )
    return "\n".join(lines)


def run_geometry(
    datasets: list[Path], splits: tuple[str, ...] = ("train", "test"), only: tuple[str, ...] | None = None
) -> dict[str, Any]:
    """Fit every variant (those whose name holds a text of ``only``) on the datasets' split frames."""
    variants = tuple(v for v in VARIANTS if only is None or any(text in v.name for text in only))
    rows: list[dict[str, Any]] = []
    names = []
    for data in datasets:
        calib = load_calibration(data)
        seq = next(p.name for p in (data / "masks").iterdir() if p.is_dir())
        records = [r for split in splits for r in load_split(data, seq, split)]
        names.append(f"{data.name} ({seq}, {len(records)} frames, {calib.width}x{calib.height})")
        for record in records:
            rows.extend(frame_rows(record, calib, variants))
    summary = summarise(rows, variants)
    return {"datasets": names, "summary": summary, "frames": rows, "targets": TARGETS}


def main(argv: list[str] | None = None) -> dict[str, Any]:
    """Fit every variant on every frame of the datasets' train and test splits; print the table."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("data", type=Path, nargs="+", help="rendered dataset folders (with gt/ and meta/)")
    parser.add_argument("--json", type=Path, default=None, help="write per-frame rows and the summary")
    parser.add_argument(
        "--splits", nargs="+", default=["train", "test"], help="split lists to read (default: train test)"
    )
    parser.add_argument(
        "--only", nargs="+", default=None, metavar="TEXT", help="only the variants whose name holds TEXT"
    )
    args = parser.parse_args(argv)
    result = run_geometry(args.data, tuple(args.splits), None if args.only is None else tuple(args.only))
    print(format_summary(result["summary"], "; ".join(result["datasets"])))
    if args.json is not None:
        write_json(args.json, result, allow_nan=True)
    return result


if __name__ == "__main__":
    main()
