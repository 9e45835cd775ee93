"""The range across many short test worlds: disjoint from the base set, the evaluator's scores, reported."""

from __future__ import annotations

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


def _range(folder, seed=77):
    data = {"name": "plain_range", "extends": "plain.yaml", "test_worlds": 1.0, "scene": SHORT}
    return _write(folder, "plain_range", data | ({"seed": seed} if seed is not None else {}))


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
        assert full.history_frames >= 5 * base_drive.earlier_step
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
    with pytest.raises(DataError, match="no world of scenario plain_range"):
        rw.started_worlds(tmp_path, "plain_range")


def test_world_rates_average_replicates_per_world_and_leave_out_worlds_without_water():
    from polarwater_experiments.generalization import world_rates

    def cell(*rates):
        return {"per_distance": [{"detection_rate": r} for r in rates]}

    cells = [[cell(0.2, None), cell(0.6, 0.5)], [cell(0.4, None), cell(1.0, 0.7)]]
    assert world_rates(cells, 0) == pytest.approx([0.3, 0.8])
    assert world_rates(cells, 1) == pytest.approx([0.6])


@pytest.fixture(scope="module")
def study(tmp_path_factory, variant):
    folder = tmp_path_factory.mktemp("range_worlds")
    plain = _write(folder, "plain", PLAIN)
    short = _range(folder)
    result = rw.run_range_worlds(folder / "out", "test", plain, progress=False, range_scenario=short)
    return folder / "out", result


def test_the_range_rows_are_the_evaluators_scores_of_disjoint_worlds(study):
    from polarwater_detector.evaluate import evaluate
    from polarwater_detector.training import train
    from polarwater_experiments.runs import WITH_AZIMUTH, geometry_cache

    out, result = study
    assert len(result["range_worlds"]) == 3 and result["range_frames_per_world"] == 3
    assert result["disjoint"]["shared_seeds"] == 0 and not set(result["range_worlds"]) & set(
        result["train_worlds"]
    )
    rows = result["rows"]
    assert rows["pooled"]["worlds"] == rows["base"]["worlds"] + rows["range"]["worlds"] == 5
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


def test_the_study_writes_its_files_and_the_report_section(study):
    from polarwater_experiments.report import Section

    out, result = study
    saved = json.loads((out / "range_worlds.json").read_text())
    assert saved["rows"]["range"]["worlds"] == 3 and len(saved["agreement"]) == 6
    assert (out / "range_worlds.png").stat().st_size > 5_000
    text = (out / "range_worlds.md").read_text()
    assert "range worlds (3 test worlds of 3 frames" in text and "| range - base |" in text
    folder = out.parent / "results" / "range_worlds"
    folder.mkdir(parents=True)
    (folder / "range_worlds.json").write_text(json.dumps(saved))
    (section,) = rw.sections(out.parent / "results")
    assert isinstance(section, Section) and len(section.tables[0].rows) == 4 and section.figures
