"""The budget's plans and its scene: sizes, spp chain, band, tolerances and the fixed drive."""

from __future__ import annotations

from dataclasses import dataclass

from polarwater_detector.intrinsics import zed_focal_px
from polarwater_experiments.runs import scene
from polarwater_simulator.scene_config import SceneConfig

DETECTOR_TOLERANCE = 0.01
WATER_DOLP_TOLERANCE = 0.02
DETECTOR_METRICS = ("accuracy", "recall", "precision")
REGIONS = ("water", "road")
AOLP_MIN_DOLP = 0.05  # AoLP errors only where the reference's DoLP is at least this
SGBM_BAD_PX = 1.0
DENOISE_MARGIN_PX = 24  # rows around the band denoised with it, for the left view's V image
SEQ = "budget"
SPOTS = (  # near and far puddles, on and beside the car's path
    {"distance_m": 7.0, "lateral_m": 0.4, "diameter_m": 2.5},
    {"distance_m": 13.0, "lateral_m": -1.3, "diameter_m": 3.0},
    {"distance_m": 21.0, "lateral_m": 1.0, "diameter_m": 3.5},
    {"distance_m": 34.0, "lateral_m": -0.5, "diameter_m": 4.0},
)


@dataclass(frozen=True)
class BudgetPlan:
    """Size of a budget run."""

    name: str
    width: int
    height: int
    frames: int
    spps: tuple[int, ...]
    reference_spp: int
    band: tuple[float, float]  # rows [top, bottom) of the reference, as fractions of the height
    depths: tuple[int, ...]  # max_depth values; the last is the reference
    depth_spp: int
    detector_seeds: int  # training seeds per budget: the detector's metrics are their means


PLANS = {
    "quick": BudgetPlan("quick", 320, 180, 4, (1, 4), 8, (0.47, 0.70), (3, 8), 1, 2),
    # The chain ends at 256 spp over the whole frame: the detector's reference. The pixel errors are
    # measured against an independent 1024-spp band, whose own noise is then 1/4 of the 256-spp
    # chain's and 1/16 of its variance, so it inflates a 64-spp error by about 3 %.
    # One training seed's precision scatters by 0.018-0.03 (SD over 8 seeds, measured on the 16, 64
    # and 256-spp budgets), so the detector is trained 32 times per budget: the mean's standard error
    # is then about 0.005, and a gap's about 0.007, under the 0.01 tolerance.
    "full": BudgetPlan(
        "full", 1280, 720, 12, (1, 2, 4, 8, 16, 32, 64, 256), 1024, (0.47, 0.70), (3, 4, 6, 8, 16), 8, 32
    ),
}


def budget_scene(plan: BudgetPlan, spp: int | None = None, denoise: bool = True) -> SceneConfig:
    """Describe the fixed on-road drive of the experiment, at ``spp`` (the largest budget by default)."""
    return scene(
        "on_road",
        {
            "name": SEQ,
            "camera": {
                "width": plan.width,
                "height": plan.height,
                "focal_px": zed_focal_px(plan.width),
            },
            "drive": {"frames": plan.frames, "test_fraction": 0.5},
            "puddles": {"spots": [dict(s) for s in SPOTS]},
            # compact layout: frames 0..N-1 listed, no loader history (no temporal filter here)
            "render": {"spp": spp or max(plan.spps), "denoise": denoise, "layout": "compact"},
        },
    )


def variant_name(spp: int, denoise: bool) -> str:
    """Folder name of one budget's dataset.

    >>> variant_name(8, True)
    'spp008_oidn'
    """
    return f"spp{spp:03d}_{'oidn' if denoise else 'raw'}"


def increments(spps: tuple[int, ...]) -> list[int]:
    """Sample counts of the chain of renders whose running sums are ``spps``.

    >>> increments((1, 2, 4, 8))
    [1, 1, 2, 4]
    """
    counts, total = [], 0
    for spp in spps:
        if spp <= total:
            raise ValueError(f"budgets must increase, got {spps}")
        counts.append(spp - total)
        total = spp
    return counts


def band_rows(plan: BudgetPlan) -> tuple[int, int]:
    """First and last-plus-one row of the reference band."""
    top, bottom = (int(round(f * plan.height)) for f in plan.band)
    return top, bottom
