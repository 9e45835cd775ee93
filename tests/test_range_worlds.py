"""The range across many short test worlds: disjoint from the base set, the evaluator's scores, reported."""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest
import yaml
from polarwater_detector.errors import DataError
from polarwater_experiments import range_worlds as rw
from polarwater_experiments.family_ablation import changed_keys
from polarwater_simulator import scenario as sc
from test_generalization import PLAIN

SHORT = {"render": {"layout": "compact"}, "drive": {"frames": 2, "fps": 3.0, "test_fraction": 1.0}}


def _write(folder, name, data):
    path = folder / f"{name}.yaml"
    path.write_text(yaml.safe_dump(data))
    return str(path)


HISTORY = {"drive": {"frames": 2, "fps": 15.0, "earlier_step": 1, "history_frames": 5, "test_fraction": 1.0}}


def _range(folder, seed=77, name="plain_range", scene=None):
    data = {"name": name, "extends": "plain.yaml", "test_worlds": 1.0, "scene": scene or SHORT}
    return _write(folder, name, data | ({"seed": seed} if seed is not None else {}))


def test_the_shipped_range_scenarios_draw_their_bases_distribution_as_short_test_worlds():
    for name in ("on_road", "off_road"):
        base, short = sc.load_scenario(name), sc.load_scenario(rw.range_scenario_name(name))
        worlds = sc.draw_worlds(short, 4)
        assert {w.role for w in worlds} == {"test"} and short.config.seed != base.config.seed
        seq = worlds[0].config.sequence
        assert list(seq.rendered_frames) == seq.test_frames() == [0, 1, 2, 3] and seq.history_frames == 0
        assert rw.check_disjoint(sc.draw_worlds(base, 8), worlds)["shared_seeds"] == 0
        # the distribution is the base's: only the drive and the layout are the range scenario's own
        assert changed_keys(base, short) == [
            "drive.fps",
            "drive.frames",
            "drive.test_fraction",
            "render.layout",
        ]


def test_the_temporal_range_scenarios_render_only_the_earlier_frames_the_filter_reads():
    for name in ("on_road", "off_road"):
        base = sc.load_scenario(name)
        short = sc.load_scenario(f"{rw.range_scenario_name(name)}_temporal")
        worlds = sc.draw_worlds(short, 4)
        assert {w.role for w in worlds} == {"test"}
        others = {s.config.seed for s in (base, sc.load_scenario(rw.range_scenario_name(name)))}
        assert short.config.seed not in others
        seq, full = worlds[0].config.sequence, sc.draw_worlds(base, 1)[0].config.sequence
        # the 5 earlier frames of each listed frame, and nothing else, are rendered
        assert list(seq.rendered_frames) == list(range(7)) and seq.test_frames() == [5, 6]
        # ... standing as far back in time as the base set's (the filter's frame interval is the same)
        drive, base_drive = worlds[0].config.drive, sc.draw_worlds(base, 1)[0].config.drive
        assert drive.earlier_step / drive.fps == pytest.approx(base_drive.earlier_step / base_drive.fps)
        assert full.history_frames >= seq.history_frames  # the base set renders the earlier frames too
        changed = changed_keys(base, short)
        assert set(changed) <= {
            "drive.earlier_step",
            "drive.fps",
            "drive.frames",
            "drive.history_frames",
            "drive.test_fraction",
        }


def test_a_range_scenario_without_its_own_seed_or_with_training_worlds_is_refused(tmp_path):
    _write(tmp_path, "plain", PLAIN)
    base = sc.draw_worlds(sc.load_scenario(str(tmp_path / "plain.yaml")), 4)
    same_seed = sc.draw_worlds(sc.load_scenario(_range(tmp_path, seed=None)), 2)
    with pytest.raises(DataError, match="2 shared scene seed"):
        rw.check_disjoint(base, same_seed)
    data = {"name": "mixed", "extends": "plain.yaml", "seed": 78, "scene": SHORT}
    mixed = sc.draw_worlds(sc.load_scenario(_write(tmp_path, "mixed", data)), 2)
    with pytest.raises(DataError, match="1 training world"):
        rw.check_disjoint(base, mixed)
    short = sc.draw_worlds(sc.load_scenario(_range(tmp_path)), 2)
    with pytest.raises(DataError, match="2 repeated scene seed"):
        rw.check_disjoint(base, short + short)  # a range set given twice
    other = sc.draw_worlds(sc.load_scenario(_range(tmp_path, seed=79, name="other")), 2)
    twin = other[1].config.model_copy(update={"name": short[0].name})  # another seed, a taken name
    renamed = [other[0], dataclasses.replace(other[1], config=twin)]
    with pytest.raises(DataError, match="0 repeated scene seed.*1 repeated name"):
        rw.check_disjoint(base, short[:1] + renamed)


def test_a_folder_of_another_scenario_is_not_taken_as_range_worlds(tmp_path):
    plain = sc.load_scenario(_write(tmp_path, "plain", PLAIN))
    rw.check_extends(plain, sc.load_scenario(_range(tmp_path)), "x")  # drive and layout only: taken
    rw.check_extends(plain, sc.load_scenario(_range(tmp_path, name="t", scene=HISTORY)), "x")
    for name in ("off_road_range", "on_road"):  # another distribution; the base scenario itself differs too
        with pytest.raises(DataError, match=f"x: scenario {name} is not a range scenario of plain"):
            rw.check_extends(plain, sc.load_scenario(name), "x")
    with pytest.raises(DataError, match="dataset.json: missing"):
        rw.read_range_record(tmp_path)
    with pytest.raises(DataError, match="f: no scenario recorded"):
        rw.recorded_scenarios({"sequences": {}}, "f")
    with pytest.raises(DataError, match="no world of scenario plain_range"):
        rw.started_worlds(tmp_path, "plain_range")


def test_world_rates_average_replicates_per_world_and_leave_out_worlds_without_water():
    from polarwater_experiments.generalization import world_rates

    def cell(*rates):
        return {"per_distance": [{"detection_rate": r} for r in rates]}

    cells = [[cell(0.2, None), cell(0.6, 0.5)], [cell(0.4, None), cell(1.0, 0.7)]]
    assert world_rates(cells, 0) == pytest.approx([0.3, 0.8])
    assert world_rates(cells, 1) == pytest.approx([0.6])
    filtered = [[{"temporal": c} for c in row] for row in cells]  # the same rates, as the filter's
    assert world_rates(filtered, 0, temporal=True) == pytest.approx([0.3, 0.8])
    assert world_rates(filtered, 0) == []  # single frame: these reports hold none


@pytest.fixture(scope="module")
def study(tmp_path_factory, variant):
    folder = tmp_path_factory.mktemp("range_worlds")
    plain = _write(folder, "plain", PLAIN)
    short = _range(folder)
    temporal = _range(folder, seed=78, name="plain_range_temporal", scene=HISTORY)
    result = rw.run_range_worlds(
        folder / "out", "test", plain, progress=False, range_scenarios=[short, temporal]
    )
    return folder / "out", result


def test_the_range_rows_are_the_evaluators_scores_of_disjoint_worlds(study):
    from polarwater_detector.evaluate import evaluate
    from polarwater_detector.training import train
    from polarwater_experiments.runs import WITH_AZIMUTH, geometry_cache, temporal_settings

    out, result = study
    assert [(s["scenario"], s["worlds"], s["temporal"]) for s in result["range_sets"]] == [
        ("plain_range", 3, False),
        ("plain_range_temporal", 3, True),
    ]
    assert len(result["range_worlds"]) == 6 and result["range_sets"][0]["frames_per_world"] == 3
    # one folder holds both scenarios; a scenario's count is not the longer name's worlds too
    assert rw.started_worlds(out / "range_worlds", "plain_range") == 3
    assert result["disjoint"]["shared_seeds"] == 0 and not set(result["range_worlds"]) & set(
        result["train_worlds"]
    )
    rows = result["rows"]
    assert rows["pooled"]["worlds"] == rows["base"]["worlds"] + rows["range"]["worlds"] == 8
    for b, r, p in zip(rows["base"]["bins"], rows["range"]["bins"], rows["pooled"]["bins"], strict=True):
        assert p.get("worlds", 0) == b.get("worlds", 0) + r.get("worlds", 0)
    (draw,) = result["training_draws"]  # one replicate at the test size: the study's model, again
    base_folder = out / "worlds" / "plain"
    model = train(
        base_folder, draw, ("train", "test"), features=WITH_AZIMUTH, seed=0, cache=geometry_cache(base_folder)
    )
    range_folder = out / "range_worlds"
    f1 = [evaluate(model, range_folder, w, "test")["f1"] for w in result["range_worlds"]]
    assert rows["range"]["metrics"]["f1"]["mean"] == pytest.approx(np.mean(f1), abs=1e-9)
    # against a detector that finds nothing (rate 0 in every bin): the held-out model finds water
    rates = [b["mean"] for b in rows["range"]["bins"] if b["mean"] is not None]
    assert rates and max(rates) > 0.2
    # the temporal rows: the filtered scores of the worlds with history, as `evaluate` gives them
    temporal = result["temporal"]
    assert temporal["range_worlds"] == result["range_worlds"][3:]
    filtered = [
        evaluate(
            model, range_folder, w, "test", temporal=True, temporal_config=temporal_settings(range_folder, w)
        )
        for w in temporal["range_worlds"]
    ]
    assert all(r["full_history"] == r["frames"] for r in filtered)  # every frame had its 5 earlier frames
    f1 = np.mean([r["temporal"]["f1"] for r in filtered])
    assert temporal["rows"]["range"]["metrics"]["f1"]["mean"] == pytest.approx(f1, abs=1e-9)
    assert temporal["rows"]["pooled"]["worlds"] == rows["base"]["worlds"] + 3
    base = [
        evaluate(
            model, base_folder, w, "test", temporal=True, temporal_config=temporal_settings(base_folder, w)
        )
        for w in result["test_worlds"]
    ]
    base_f1 = np.mean([r["temporal"]["f1"] for r in base])
    assert temporal["rows"]["base"]["metrics"]["f1"]["mean"] == pytest.approx(base_f1, abs=1e-9)


@pytest.mark.parametrize("kind", ["single", "temporal"])
def test_the_stress_axes_split_the_pooled_worlds_into_two_groups(study, kind):
    _, result = study
    part = result if kind == "single" else result["temporal"]
    pooled = part["rows"]["pooled"]
    assert part["stress"]  # the pooled worlds span the numeric axes at least
    for axis in part["stress"]:
        a, b = axis["rows"]["a"], axis["rows"]["b"]
        if axis["axis"] in ("sun zenith", "puddle size", "film efficiency", "sky turbidity"):
            assert a["worlds"] + b["worlds"] == pooled["worlds"]  # a median split covers every world
        for ba, bb, bp in zip(a["bins"], b["bins"], pooled["bins"], strict=True):
            assert ba.get("worlds", 0) + bb.get("worlds", 0) <= bp.get("worlds", 0)
        for move, ba, bb in zip(axis["move"], a["bins"], b["bins"], strict=True):
            if move["difference"] is not None:
                assert move["difference"] == pytest.approx(ba["mean"] - bb["mean"], abs=1e-12)


def test_the_study_writes_its_files_and_the_report_section(study):
    from polarwater_experiments.report import Section

    out, result = study
    saved = json.loads((out / "range_worlds.json").read_text())
    assert saved["rows"]["range"]["worlds"] == 6 and len(saved["agreement"]) == 6
    assert (out / "range_worlds.png").stat().st_size > 5_000
    text = (out / "range_worlds.md").read_text()
    assert "single frame: range worlds (3 plain_range of 3 frames, 3 plain_range_temporal of 3 frames" in text
    assert "temporal: range worlds (3 plain_range_temporal of 3 frames" in text and "| range - base |" in text
    folder = out.parent / "results" / "range_worlds"
    folder.mkdir(parents=True)
    (folder / "range_worlds.json").write_text(json.dumps(saved))
    (section,) = rw.sections(out.parent / "results")
    assert isinstance(section, Section) and len(section.tables[0].rows) == 8 and section.figures
    axes = len(saved["stress"]) + len(saved["temporal"]["stress"])
    assert len(section.tables) == 2 and len(section.tables[1].rows) == 3 * axes
    assert "temporal: stress axis" in text


def test_the_shipped_range_result_has_the_generalization_studys_held_out_base_rows():
    """docs/results: the same models on the same benchmark test worlds give the same bins, to the bit."""
    from pathlib import Path

    docs = Path(__file__).resolve().parents[1] / "docs" / "results"
    shipped = json.loads((docs / "range_worlds.json").read_text())
    general = json.loads((docs / "generalization_paper.json").read_text())
    assert shipped["test_worlds"] == general["test_worlds"]
    draws = general["rows"]["held_out"]["with_azimuth"]["training_worlds"]
    assert shipped["training_draws"][: len(draws)] == draws  # replicate r is the study's replicate r
    rows = shipped["generalization_rows"]  # the base rows over the study's replicates alone
    assert rows["replicates"] == len(draws)
    for kind in ("single", "temporal"):
        held = general["rows"]["held_out"]["with_azimuth"][kind]
        assert [b["mean"] for b in rows[kind]["bins"]] == [b["mean"] for b in held["per_distance"]]
        assert [b["se"] for b in rows[kind]["bins"]] == [b["se"] for b in held["per_distance"]]
        assert rows[kind]["metrics"]["f1"]["mean"] == held["f1"]["mean"]


def _rerun(out, replicates=None):
    """The study fixture's run again, into its folder."""
    folder = out.parent
    scenarios = [str(folder / "plain_range.yaml"), str(folder / "plain_range_temporal.yaml")]
    plain = str(folder / "plain.yaml")
    return rw.run_range_worlds(
        out, "test", plain, progress=False, range_scenarios=scenarios, replicates=replicates
    )


def test_a_rerun_into_the_same_folder_reads_every_score_and_gives_the_same_rows(study):
    out, result = study
    assert result["scores"]["read"] == 0 and result["scores"]["scored"] == 1 * (2 + 6)
    again = _rerun(out)
    assert again["scores"] == {**result["scores"], "read": result["scores"]["scored"], "scored": 0}
    for key in ("rows", "agreement", "temporal", "stress", "generalization_rows"):
        assert json.dumps(again[key], allow_nan=True) == json.dumps(result[key], allow_nan=True)
    # another replicate: the first is read, the second scored; the first replicate's rows stay
    two = _rerun(out, replicates=2)
    assert (two["replicates"], two["scores"]["read"], two["scores"]["scored"]) == (2, 8, 8)
    assert two["training_draws"][0] == result["training_draws"][0]
    assert two["rows"]["base"]["bins"][0]["replicates"] in (0, 2)
    assert two["generalization_rows"]["replicates"] == 2  # the quick generalization study's 2 replicates
    assert json.dumps(two["generalization_rows"]["single"], allow_nan=True) == json.dumps(
        two["rows"]["base"], allow_nan=True
    )
