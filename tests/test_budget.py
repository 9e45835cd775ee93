"""``polarwater experiment budget --quick``: the measurement behind the default render budget."""

import json

import numpy as np
import pytest
from polarwater_experiments.render_budget.choice import choose_budget, gap_errors
from polarwater_experiments.render_budget.metrics import contrast, dolp_aolp
from polarwater_experiments.render_budget.noise import reference_noise
from polarwater_experiments.render_budget.plan import (
    DETECTOR_METRICS,
    PLANS,
    WATER_DOLP_TOLERANCE,
    increments,
    variant_name,
)
from polarwater_experiments.render_budget.scoring import seed_statistics


def test_chain_increments_and_names():
    assert increments((1, 2, 4, 8, 16, 32, 64)) == [1, 1, 2, 4, 8, 16, 32]
    assert sum(increments((1, 2, 4, 8, 16, 32, 64))) == 64
    with pytest.raises(ValueError, match="increase"):
        increments((2, 2))
    assert variant_name(64, False) == "spp064_raw"


def test_contrast_of_horizontal_light_is_its_dolp():
    """Behind ideal H and V films, (H - V) / (H + V) of partially horizontal light is its DoLP."""
    s0, dolp = 2.0, 0.3
    h, v = s0 * (1 + dolp) / 2, s0 * (1 - dolp) / 2
    assert contrast(np.array([h]), np.array([v]))[0] == pytest.approx(dolp)
    stokes = np.zeros((1, 1, 4, 3))
    stokes[..., 0, :], stokes[..., 2, :] = s0, s0 * dolp  # +45 degrees
    d, a = dolp_aolp(stokes)
    assert d[0, 0] == pytest.approx(dolp) and np.degrees(a[0, 0]) == pytest.approx(45.0)


def test_choice_takes_the_cheapest_budget_within_tolerance():
    def row(name, seconds, acc, water):
        return {
            "variant": name,
            "spp": int(name[3:6]),
            "denoise": name.endswith("oidn"),
            "seconds_per_pair": seconds,
            "detector": {"accuracy": acc, "recall": 0.8, "precision": 0.5},
            "contrast_rms": {"water": water},
        }

    rows = [
        row("spp001_raw", 1.0, 0.90, 0.01),
        row("spp004_raw", 3.0, 0.945, 0.03),
        row("spp004_oidn", 5.0, 0.955, 0.01),
    ]
    reference = {"accuracy": 0.95, "recall": 0.8, "precision": 0.5}
    choice = choose_budget(rows, reference)
    assert choice["variant"] == "spp004_oidn"  # spp001: detector off by 0.05; spp004_raw: water 0.03
    assert [c["ok"] for c in choice["checked"]] == [False, False, True]
    assert choose_budget(rows[:2], reference)["variant"] is None


@pytest.mark.slow
def test_quick_budget_run(mi, tmp_path):
    from polarwater_experiments.cli import main

    assert main(["experiment", "budget", "--quick", "--out", str(tmp_path)]) == 0
    result = json.loads((tmp_path / "budget.json").read_text())
    plan = PLANS["quick"]
    assert result["frames_measured"] == list(range(plan.frames))
    rows = {r["variant"]: r for r in result["budgets"]}
    raw1, raw2, dn1 = rows["spp001_raw"], rows["spp004_raw"], rows["spp001_oidn"]
    # Monte-Carlo error falls with spp, and OIDN removes most of it on the road
    assert raw2["h_rel_rms"]["road"] < raw1["h_rel_rms"]["road"]
    assert dn1["h_rel_rms"]["road"] < 0.7 * raw1["h_rel_rms"]["road"]
    # every budget is scored; denoised ones keep every test frame usable
    assert all(
        r["detector"] and r["detector"]["split_frames"] == {"train": 2, "test": 2} for r in rows.values()
    )
    assert all(r["detector"]["accuracy"] is not None for r in rows.values() if r["denoise"])
    # each budget's metrics are the means over the plan's training seeds, which do differ
    for r in (r for r in rows.values() if r["denoise"]):
        scores = r["detector"]
        assert scores["seeds"] == plan.detector_seeds and scores["se"]["precision"] is not None
    # a path cut after 3 bounces keeps a prefix of the same paths: it never gains energy
    shallow = result["max_depth"]["rows"][0]
    assert shallow["max_depth"] == 3 and min(shallow["energy_lost"].values()) >= -1e-6
    assert (tmp_path / "budget.png").is_file()
    choice = result["choice"]
    if choice["variant"] is not None:
        chosen = rows[choice["variant"]]
        assert chosen["contrast_rms_net"]["water"] <= WATER_DOLP_TOLERANCE
    # the reference's own noise is measured directly, and net errors never exceed the measured ones
    noise = result["reference"]["contrast_noise"]["road"]
    assert noise["measured_rms"] is not None and noise["floor_rms"] == noise["measured_rms"]
    assert all(r["contrast_rms_net"]["road"] <= r["contrast_rms"]["road"] for r in rows.values())


def test_reference_noise_is_measured_from_two_independent_renders():
    # two renders at 64 spp whose contrasts differ by 0.02 RMS: variance 0.0002 each, 0.00005 at 256
    direct = [{"frame": 0, "spp": 64, "difference_sse": {"water": [0.02**2 * 100, 100]}}]
    rows = [
        {"spp": s, "denoise": False, "contrast_rms": {"water": float(np.sqrt(0.0128 / s + 5e-5))}}
        for s in (32, 64, 256)
    ]
    noise = reference_noise(rows, 256, "water", direct)
    assert noise["measured_rms"] == pytest.approx(np.sqrt(0.0002 / 4))
    assert noise["fitted_rms"] == pytest.approx(np.sqrt(5e-5)) and noise["law_rms"] == pytest.approx(
        np.sqrt(5e-5)
    )
    assert reference_noise(rows, 256, "water")["floor_rms"] == pytest.approx(np.sqrt(5e-5))


def test_seed_statistics_are_means_and_standard_errors():
    rng = np.random.default_rng(3)
    values = rng.uniform(0.8, 1.0, size=(7, 3))
    reports = [dict(zip(DETECTOR_METRICS, v, strict=True), frames=6) for v in values]
    stats = seed_statistics(reports)
    assert stats["seeds"] == 7
    for k, m in enumerate(DETECTOR_METRICS):
        assert stats[m] == pytest.approx(values[:, k].mean())
        assert stats["se"][m] == pytest.approx(values[:, k].std(ddof=1) / np.sqrt(7))
    failed = seed_statistics([{"error": "every frame flagged", "frames": 0}])
    assert failed["precision"] is None and failed["error"] == "every frame flagged"
    # the gap's error adds both means' errors in quadrature
    gap = gap_errors(stats, {"se": {m: 0.0 for m in DETECTOR_METRICS}})
    assert gap == pytest.approx(stats["se"])
