"""Experiments: Table I (quick), the demo in a reduced form, the range study, the report."""

import json

import pytest
from polarwater_experiments import ablations, range_study, table1
from polarwater_experiments.demo import run_demo
from polarwater_experiments.report import write_report


@pytest.fixture(scope="module")
def demo(mi, tmp_path_factory):
    out = tmp_path_factory.mktemp("demo")
    page = run_demo(out, mi, progress=False, steps=("validate", "sky", "table1", "examples"))
    return out, page


def test_table1_quick_has_the_paper_layout_and_sane_numbers(demo):
    out, _ = demo
    result = json.loads((out / "table1" / "table1.json").read_text())
    assert result["quick"] is True and set(result["rows"]) == {"on_road", "off_road"}
    for seq, row in result["rows"].items():
        assert (row["train"], row["test"]) == table1.split_sizes(seq, 0.06)
        for key in ("without_azimuth", "with_azimuth"):
            report = row[key]
            assert report["frames"] + report["skipped"] == row["test"]
            assert report["frames"] >= 1
            # Calling no pixel water scores an accuracy > 0.9 by itself, so accuracy tests nothing here.
            # Against that baseline (and random guessing), balanced accuracy is 0.5 and a random
            # detector's precision equals the water prevalence.
            prevalence = 1 - report["no_water_accuracy"]
            assert 0 < prevalence < 0.2
            numbers = {
                k: report[k] for k in ("balanced_accuracy", "recall", "precision", "no_water_accuracy")
            }
            assert report["balanced_accuracy"] > 0.6, (seq, key, numbers)
            assert report["precision"] > 2 * prevalence, (seq, key, numbers)
            assert report["recall"] > 0.3
            assert "temporal" in report
    text = table1.format_table1(result)
    assert "0.956/0.970" in text and "on_road (ours)" in text


def test_demo_writes_a_self_contained_report(demo):
    out, page = demo
    html = page.read_text()
    assert page.name == "report.html" and (out / "report.md").is_file()
    assert html.count("data:image/png;base64,") >= 3  # validator, sky, examples
    for title in ("Energy model", "Sky polarization", "Table I", "Example frames", "Run configuration"):
        assert title in html
    assert "Not run: range, ablations" in html
    run = json.loads((out / "run.json").read_text())
    assert set(run["timings_s"]) == {"validate", "sky", "table1", "examples"}


@pytest.fixture(scope="module")
def range_quick(mi, tmp_path_factory):
    out = tmp_path_factory.mktemp("range")
    return out, range_study.run_range(out, mi.variant(), quick=True, progress=False)


def test_range_quick_scores_every_distance_bin(range_quick):
    out, result = range_quick
    assert len(result["results"]) == 1
    bins = result["results"][0]["per_distance"]
    assert [b["min_m"] for b in bins][:3] == [3.0, 5.0, 10.0]
    assert all(b["gt_pixels"] > 0 for b in bins if b["max_m"] <= 10)  # the near puddles are in view
    assert "base" in range_study.key_points(result)
    from polarwater_experiments.figures import plot_range

    assert plot_range(result, out / "range.png").stat().st_size > 10_000


def test_range_quick_detects_the_near_puddles(range_quick):
    _, result = range_quick
    near = [b for b in result["results"][0]["per_distance"] if b["max_m"] <= 10]
    # doing nothing detects 0, a random detector its flagged-pixel fraction (a few %)
    assert all(b["detection_rate"] > 0.5 for b in near)


def test_ablation_findings_read_the_numbers():
    def metrics(p, r=0.5):
        return {"accuracy": 0.9, "recall": r, "precision": p, "f1": 2 * p * r / (p + r), "iou": 0.3}

    rows = {
        "open_sky": {
            "left_only": metrics(0.2),
            "without_azimuth": metrics(0.3),
            "with_azimuth": {**metrics(0.4), "temporal": metrics(0.45, 0.4)},
        },
        "trees": {"left_only": metrics(0.2), "without_azimuth": metrics(0.3), "with_azimuth": metrics(0.3)},
        "no_rim_no_objects": {
            "left_only": metrics(0.3),
            "without_azimuth": metrics(0.4),
            "with_azimuth": metrics(0.6),
        },
        "confusers": {
            "left_only": metrics(0.1),
            "without_azimuth": metrics(0.25),
            "with_azimuth": metrics(0.3),
        },
    }
    notes = ablations.findings(rows)
    assert "confusers: azimuth changes precision by +0.050" in notes
    assert "adding confusers changes left_only precision by -0.100" in notes
    assert any(
        n.startswith("confusers: polarization (right view's saturation) changes F1 by +") for n in notes
    )
    assert "open_sky: azimuth changes precision by +0.100" in notes
    assert "trees: azimuth changes precision by +0.000" in notes
    assert "removing wet rims and objects changes precision by +0.200" in notes
    assert any(
        n.startswith("temporal filtering changes precision by +0.050 and recall by -0.100") for n in notes
    )
    assert "no_rim_no_objects" in ablations.format_ablations({"rows": rows, "findings": notes})


def test_report_of_an_empty_folder_is_a_user_error(tmp_path):
    with pytest.raises(ValueError, match="no experiment results"):
        write_report(tmp_path)
    with pytest.raises(FileNotFoundError):
        write_report(tmp_path / "missing")
