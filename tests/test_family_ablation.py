"""One family at a time: a null family moves nothing, a cloudy one is paired world by world, the report."""

from __future__ import annotations

import json

import pytest
import yaml
from polarwater_detector.errors import ConfigError
from polarwater_experiments import family_ablation as fa
from polarwater_simulator import scenario as sc
from test_generalization import PLAIN

OVERCAST = {"model": "cie_general", "cie_type": {"min": 1, "max": 3}, "cloud_diffuse": "kasten_czeplak1980"}


def _write(folder, name, data):
    path = folder / f"{name}.yaml"
    path.write_text(yaml.safe_dump(data))
    return str(path)


def test_a_family_world_is_the_base_world_with_the_familys_keys_changed(tmp_path):
    base = sc.load_scenario(_write(tmp_path, "plain", PLAIN))
    cloudy = sc.load_scenario(
        _write(tmp_path, "cloudy", {"name": "cloudy", "extends": "plain.yaml", "scene": {"sky": OVERCAST}})
    )
    assert fa.changed_keys(base, cloudy) == ["sky.cie_type", "sky.cloud_diffuse", "sky.model"]
    worlds = sc.draw_worlds(base, 4)
    family = fa.family_worlds(base, cloudy, worlds, {})
    assert [w.config.seed for w in family] == [w.config.seed for w in worlds]
    assert all(w.config.sky.model == "cie_general" for w in family)
    other = sc.load_scenario(_write(tmp_path, "other", {**PLAIN, "name": "other", "seed": 12}))
    with pytest.raises(ConfigError, match="does not extend plain"):
        fa.family_worlds(base, other, worlds, {})


@pytest.fixture(scope="module")
def ablation(tmp_path_factory, variant):
    folder = tmp_path_factory.mktemp("family")
    plain = _write(folder, "plain", PLAIN)
    null = _write(folder, "same", {"name": "same", "extends": "plain.yaml"})
    cloudy = _write(folder, "cloudy", {"name": "cloudy", "extends": "plain.yaml", "scene": {"sky": OVERCAST}})
    result = fa.run_family_ablation(folder / "out", "test", plain, [null, cloudy], progress=False)
    return folder / "out", result


def test_a_null_family_moves_nothing_and_an_overcast_one_moves_the_scores(ablation):
    _, result = ablation
    same, cloudy = result["families"]["same"], result["families"]["cloudy"]
    assert same["changed_keys"] == [] and len(result["test_worlds"]) == 2
    for features in result["feature_sets"]:
        for metric in fa.METRICS:
            m = fa.move(same, features, metric)
            assert m["mean"] == 0.0 and m["worlds"] == 2, (features, metric)  # the same frames, bytes and all
    moves = [fa.move(cloudy, f, m)["mean"] for f in result["feature_sets"] for m in fa.METRICS]
    assert any(abs(v) > 1e-3 for v in moves if v is not None)  # an overcast sky is another scene
    assert all(v["sky.cie_type"] in (1, 2, 3) for v in cloudy["world_values"].values())
    for metric in fa.METRICS:  # the move is the mean of the per-world differences
        row = cloudy["rows"]["with_azimuth"]
        worlds = [w for w in row["base"] if row["base"][w][metric] is not None]
        expected = sum(row["family"][w][metric] - row["base"][w][metric] for w in worlds) / len(worlds)
        assert fa.move(cloudy, "with_azimuth", metric)["mean"] == pytest.approx(expected)


def test_the_study_writes_its_files_and_the_report_section(ablation):
    from polarwater_experiments.report import Section

    out, result = ablation
    saved = json.loads((out / "family_ablation.json").read_text())
    assert set(saved["families"]) == {"same", "cloudy"}
    assert (out / "family_ablation.png").stat().st_size > 5_000
    assert "- cloudy (sky.cie_type, sky.cloud_diffuse, sky.model)" in (out / "family_ablation.md").read_text()
    folder = out.parent / "results" / "family_ablation"
    folder.mkdir(parents=True)
    (folder / "family_ablation.json").write_text(json.dumps(saved))
    (section,) = fa.sections(out.parent / "results")
    assert isinstance(section, Section) and len(section.tables[0].rows) == 2 * 3 and section.figures
