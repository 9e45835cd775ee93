"""The generalization study: held-out worlds against the interleaved row, leak checks, errors, report."""

from __future__ import annotations

import itertools
import json

import numpy as np
import pytest
import yaml
from polarwater_experiments import generalization as gen

PLAIN = {
    "name": "plain",
    "base": "on_road",
    "seed": 11,
    "test_worlds": 0.5,
    "scene": {
        "sky": {"sun": {"zenith_deg": {"min": 30.0, "max": 50.0}, "azimuth_deg": 30.0}},
        "objects": {"kerbs": False, "poles": 0, "cars": 0},
        # the former repeat tiles: with stochastic tiling (issue 21) the stretch row's few training
        # puddles fall to 47 water pixels below the fitted horizon, under the 50 the mixtures need
        "ground": {"tiling": "repeat"},
        "puddles": {
            "count": {"min": 4, "max": 8},
            "spots": [
                {"distance_m": 7.0, "lateral_m": 0.6, "diameter_m": 2.5},
                {"distance_m": 13.0, "lateral_m": -1.2, "diameter_m": 3.0},
            ],
        },
    },
}


def test_summary_errors_over_worlds_and_replicates():
    rng = np.random.default_rng(0)
    world_effect = rng.normal(0, 0.1, 20)
    matrix = [list(0.5 + world_effect + rng.normal(0, 0.01, 20)) for _ in range(4)]
    s = gen.summarize(matrix)
    assert s["worlds"] == 20 and s["replicates"] == 4
    # the world-to-world scatter dominates and is what the error reports
    assert s["se_worlds"] == pytest.approx(np.std(np.mean(matrix, axis=0), ddof=1) / np.sqrt(20))
    assert s["se_worlds"] > 5 * s["se_replicates"]
    assert s["se"] == pytest.approx(np.hypot(s["se_worlds"], s["se_replicates"]))
    holes = gen.summarize([[0.5, None], [None, None]])
    assert holes["mean"] == 0.5 and holes["se"] is None and holes["worlds"] == 1


def test_rounding_follows_the_error():
    assert gen.fmt({"mean": 0.8123, "se": 0.0041}) == "0.812 +- 0.004"
    assert gen.fmt({"mean": 0.8123, "se": 0.16}) == "0.81 +- 0.16"
    assert gen.fmt({"mean": 0.8123, "se": 0.3}) == "0.8 +- 0.3"


def test_the_worlds_a_range_bin_needs_follow_the_error_of_more_worlds():
    """The n (SE / target)^2 rule, against the SE of simulated worlds drawn with the same spread."""
    rng = np.random.default_rng(1)
    spread = 0.3  # world-to-world s.d. of a bin's detection rate
    few = rng.normal(0.5, spread, 12)
    se = float(np.std(few, ddof=1) / np.sqrt(few.size))
    needed = gen.worlds_for_target(se, few.size)
    assert needed > few.size
    ses = [np.std(x, ddof=1) / np.sqrt(needed) for x in rng.normal(0.5, spread, (400, needed))]
    # with that many worlds the SE lands at the target, up to the first sample's own scatter
    expected = gen.RANGE_TARGET_SE * spread / np.std(few, ddof=1)
    assert float(np.median(ses)) == pytest.approx(expected, rel=0.05)
    assert gen.worlds_for_target(0.04, 12) == 12 and gen.worlds_for_target(None, 12) is None
    bins = [
        {"min_m": lo, "max_m": hi, "se": e, "worlds": 10}
        for lo, hi, e in ((1.0, 3.0, 0.5), (3.0, 5.0, 0.04), (5.0, 60.0, 0.1), (60.0, 100.0, 0.3))
    ]
    target = gen.range_target(bins, 12)  # only the bins from 3 to 60 m count
    assert (target["bins"], target["met"], target["worst"]["se"], target["worlds_needed"]) == (2, 1, 0.1, 48)
    # water in one world only: its SE is the replicates' alone, and does not meet the target
    one = [{**b, "worlds": 1} if b["min_m"] == 3.0 else b for b in bins]
    assert gen.range_target(one, 12)["met"] == 0


def test_the_worlds_a_bin_needs_count_only_the_part_of_its_se_that_more_worlds_shrink():
    """A bin's SE has a part over training replicates that no number of test worlds removes."""
    rng = np.random.default_rng(3)

    def matrix(offsets, n):  # each replicate's model its own offset; worlds spread 0.3; a little noise
        values = 0.5 + np.asarray(offsets)[:, None] + rng.normal(0, 0.3, n)[None, :]
        return (values + rng.normal(0, 0.01, (len(offsets), n))).tolist()

    wide = [-0.15, -0.05, 0.05, 0.15]  # the replicates' part alone: 0.065, above the target
    few, many = gen.summarize(matrix(wide, 80)), gen.summarize(matrix(wide, 4000))
    assert many["se_worlds"] < 0.2 * few["se_worlds"] and many["se_replicates"] > 0.9 * few["se_replicates"]
    assert many["se"] > gen.RANGE_TARGET_SE  # 4000 worlds: still above
    assert gen.worlds_for_target(few["se"], 80, se_replicates=few["se_replicates"]) is None
    assert (
        gen.worlds_for_target(few["se"], 40) is not None
    )  # the rule that ignores the part would say a number
    more = gen.replicates_for_target(few["se_replicates"], 4, few["se_worlds"])
    assert more is not None and more > 4
    # a small replicates' part: the worlds the rule gives bring the whole SE to the target
    narrow = [-0.05, -0.0167, 0.0167, 0.05]
    start = gen.summarize(matrix(narrow, 12))
    needed = gen.worlds_for_target(start["se"], 12, se_replicates=start["se_replicates"])
    assert needed > 12
    ses = [gen.summarize(matrix(narrow, needed))["se"] for _ in range(200)]
    expected = np.sqrt(start["se_replicates"] ** 2 + (0.3 / np.sqrt(needed)) ** 2)  # at the true spread
    assert float(np.median(ses)) == pytest.approx(expected, rel=0.05)
    bins = [
        {"min_m": 3.0, "max_m": 5.0, "worlds": 10, **few},
        {"min_m": 5.0, "max_m": 10.0, "worlds": 10, **start},
    ]
    target = gen.range_target(bins, 80)
    assert target["worlds_needed"] is None and target["replicates_limited"] == 1
    assert "more test worlds alone cannot reach it: in 1 bin the training" in gen.target_needs(target)


def test_training_draws_vary_with_the_replicate_and_stay_in_the_pool():
    pool = [f"w_{c}" for c in "abcdefghij"]
    draws = [gen.training_draw(pool, 4, r) for r in range(5)]
    assert all(len(set(d)) == 4 and set(d) <= set(pool) for d in draws)
    assert len({tuple(d) for d in draws}) > 1 and draws[0] == gen.training_draw(pool, 4, 0)


@pytest.fixture(scope="module")
def study(tmp_path_factory, variant):
    folder = tmp_path_factory.mktemp("generalization")
    scenario = folder / "plain.yaml"
    scenario.write_text(yaml.safe_dump(PLAIN))
    result = gen.run_generalization(
        folder / "out", variant, size="quick", scenario=str(scenario), progress=False
    )
    return folder / "out", result


def test_held_out_worlds_share_nothing_with_training_and_the_check_sees_the_interleaved_leak(study):
    _, result = study
    assert result["splits"]["held_out"]["worlds"] == 0 and result["splits"]["held_out"]["puddles"] == 0
    assert result["splits"]["interleaved"]["worlds"] == len(result["test_worlds"]) == 2
    assert result["splits"]["interleaved"]["puddles"] > 0
    tests = set(result["test_worlds"])
    for draw in result["rows"]["held_out"]["with_azimuth"]["training_worlds"]:
        assert set(draw) <= set(result["train_worlds"]) and not set(draw) & tests
    assert result["stretch"]["leaks"]["puddles"] == 0 and result["stretch"]["gap_m"] > 200.0


def test_every_cell_carries_its_errors_and_beats_no_water(study):
    _, result = study
    for protocol in ("interleaved", "held_out"):
        for features in gen.FEATURE_SETS:
            single = result["rows"][protocol][features]["single"]
            assert single["f1"]["worlds"] == 2 and single["f1"]["replicates"] == 2
            # "no water anywhere" has recall 0; the detector finds some of the held-out water
            assert single["recall"]["mean"] > 0.05
            assert len(single["per_distance"]) == 6
    assert result["dataset_card"]["worlds"] == 4 and result["dataset_card"]["puddles_in_view"] > 0


def test_the_report_shows_the_study(study):
    from polarwater_experiments.report import sections

    out, result = study
    target = out.parent / "results" / "generalization"
    target.mkdir(parents=True)
    (target / "generalization.json").write_text(json.dumps(result))
    (target / "dataset_card.png").write_bytes((out / "dataset_card.png").read_bytes())
    section = next(s for s in sections(target.parent) if s.title.startswith("Generalization"))
    # Table I, the range, the training curve, the film frame; the stress axes only where an axis
    # splits the test worlds
    assert len(section.tables) == 4 + bool(result["stress"]) and all(
        f.path.is_file() for f in section.figures
    )
    assert any(t.caption.startswith("Held-out Table I (with azimuth) against") for t in section.tables)
    assert any(f.path.name == "training_curve.png" for f in section.figures)
    assert any(t.caption.startswith("The film frame") for t in section.tables)
    assert "film frame" in section.text
    assert "held-out" in section.text and "+-" in gen.format_generalization(result)


def test_the_training_curve_draws_k_worlds_per_replicate_and_reuses_the_study_row(study):
    _, result = study
    curve = result["training_curve"]
    assert curve["ks"] == [1, 2]  # quick: a pool of 2 training worlds, K = 1
    # K = 1 is the study's own held-out row with azimuth, not a second training
    assert curve["rows"]["1"]["single"] == {
        m: v for m, v in result["rows"]["held_out"]["with_azimuth"]["single"].items() if m in gen.METRICS
    }
    both = curve["rows"]["2"]["single"]
    assert both["f1"]["worlds"] == 2 and both["f1"]["replicates"] == 2 and both["recall"]["mean"] > 0.05
    step = curve["steps"][0]
    expected = np.mean(
        [curve["per_world"]["2"][w]["f1"] - curve["per_world"]["1"][w]["f1"] for w in result["test_worlds"]]
    )
    assert (step["from"], step["to"], step["worlds"]) == (1, 2, 2) and step["mean"] == pytest.approx(expected)


def _curve_result(f1_by_k: dict[int, list[float]]) -> dict:
    """A study result holding only a training curve, from per-world F1 values (one replicate)."""
    ks = sorted(f1_by_k)
    per_world = {str(k): {f"w{i}": {"f1": v} for i, v in enumerate(f1_by_k[k])} for k in ks}
    rows = {
        str(k): {
            kind: {m: gen.summarize([f1_by_k[k]]) for m in gen.METRICS} for kind in ("single", "temporal")
        }
        for k in ks
    }
    steps = [
        {"from": a, "to": b, **gen.paired_difference(per_world[str(b)], per_world[str(a)], "f1")}
        for a, b in itertools.pairwise(ks)
    ]
    return {"training_curve": {"ks": ks, "rows": rows, "per_world": per_world, "steps": steps}}


def test_the_curve_finding_says_whether_the_last_step_still_pays():
    rng = np.random.default_rng(3)
    base = rng.uniform(0.2, 0.6, 8)
    climbing = _curve_result(
        {1: list(base), 2: list(base + 0.1), 4: list(base + 0.2 + rng.normal(0, 0.01, 8))}
    )
    flat = _curve_result({1: list(base), 2: list(base + 0.1), 4: list(base + 0.1 + rng.normal(0, 0.05, 8))})
    assert "still pay" in gen.curve_findings(climbing)[0] and "K = 2 to 4" in gen.curve_findings(climbing)[0]
    assert "within two standard errors" in gen.curve_findings(flat)[0]
    table = gen.training_curve_table(climbing)
    assert [row[0] for row in table.rows] == [1, 2, 4] and table.rows[0][-1] == ""
    assert gen.training_curve_table({}) is None and gen.curve_findings({}) == []


def test_the_film_frame_row_records_every_world_again_through_each_film(study):
    import cv2

    out, result = study
    film = result["film_frame"]
    assert film["films"] == ["lens_plane", "per_ray"]
    source = out / "worlds" / "plain"
    changed = {}
    for name in film["films"]:
        record = json.loads((out / "film_frame" / name / "recapture.json").read_text())
        assert record["film"] == name and len(record["sequences"]) == 4
        assert film["rows"][name]["single"]["recall"]["mean"] > 0.05  # not "no water anywhere"
        diffs = [
            np.abs(
                cv2.imread(str(out / "film_frame" / name / image), cv2.IMREAD_UNCHANGED).astype(int)
                - cv2.imread(str(source / image), cv2.IMREAD_UNCHANGED).astype(int)
            )
            for image in record["images"]
        ]
        changed[name] = float(np.mean([(d > 1).mean() for d in diffs]))
    # the lens-plane copy is the generator's film again (from half floats: within a level);
    # the per-ray film moves the images
    assert changed["lens_plane"] < 1e-3 < changed["per_ray"]
    assert film["move"]["f1"]["worlds"] == 2 and film["move"]["f1"]["se"] is not None


def test_a_partly_rendered_set_is_scored_on_its_complete_worlds(study, tmp_path):
    import shutil

    from polarwater_detector.errors import DataError
    from polarwater_simulator.scenario import draw_worlds, load_scenario

    out, result = study
    scenario = load_scenario(out.parent / "plain.yaml")
    _, drawn = gen.draw(str(out.parent / "plain.yaml"), gen.SIZES["quick"])
    folder = out / "worlds" / scenario.name
    assert [w.name for w in gen.complete_worlds(folder, drawn)] == [w.name for w in drawn]
    partial = tmp_path / "partial"
    shutil.copytree(folder, partial)
    record = partial / "meta" / drawn[0].name / "scene.json"
    older = json.loads(record.read_text())
    del older["render"]["sky_spp"]  # a key added later, at its default: an older release's record
    record.write_text(json.dumps(older))
    assert [w.name for w in gen.complete_worlds(partial, drawn)] == [w.name for w in drawn]
    (partial / "meta" / drawn[3].name / "img_000000002.json").unlink()  # world 3 not finished
    with pytest.raises(DataError, match="3 complete world"):
        gen.complete_worlds(partial, drawn)
    other = draw_worlds(scenario, 4, seed=99, overrides=gen.SIZES["quick"].overrides())
    with pytest.raises(DataError, match="not the world this scenario and seed draw"):
        gen.complete_worlds(folder, other)
