"""The rig comparison study: films and DoFP captures of the same renders, scored per held-out world."""

from __future__ import annotations

import json

import cv2
import numpy as np
import pytest
from polarwater_detector import layout
from polarwater_detector.errors import DataError
from polarwater_experiments import rig_comparison
from polarwater_experiments.rig_comparison import SIZES, run_rig_comparison, summarize_row


def _cell(precision, recall, f1, rate):
    return {
        "precision": precision,
        "recall": recall,
        "f1": f1,
        "per_distance": [{"min_m": 3.0, "max_m": 5.0, "detection_rate": rate}],
    }


def test_summary_means_the_cells_and_takes_the_error_over_the_held_out_worlds():
    cells = {
        "world_a": [_cell(0.8, 0.6, 0.7, 0.5), _cell(0.6, 0.6, 0.5, 0.7)],  # world mean: p 0.7
        "world_b": [_cell(0.4, 0.2, 0.3, None), _cell(0.4, 0.4, 0.3, 0.1)],  # world mean: p 0.4
    }
    row = summarize_row(cells)
    assert row["precision"] == pytest.approx(0.55)
    assert row["se"]["precision"] == pytest.approx(np.std([0.7, 0.4], ddof=1) / np.sqrt(2))
    assert row["seed_se"]["precision"] == pytest.approx(np.mean([0.1, 0.0]))
    assert row["per_world"]["world_b"]["recall"] == pytest.approx(0.3)
    bin_ = row["per_distance"][0]
    assert bin_["detection_rate"] == pytest.approx((0.5 + 0.7 + 0.1) / 3)  # a bin without water is left out
    assert bin_["detection_rate_se"] == pytest.approx(np.std([0.6, 0.1], ddof=1) / np.sqrt(2))


def _world_row(f1_a, f1_b, **extra):
    worlds = {"world_a": f1_a, "world_b": f1_b}
    per_world = {w: {"precision": 0.5, "recall": 0.5, "f1": f} for w, f in worlds.items()}
    return {"per_world": per_world, "frames": 4, "skipped": 1, **extra}


def test_findings_pair_the_temporal_and_the_colour_rows_world_by_world():
    rows = {
        "films / paper features": _world_row(0.5, 0.6),
        "films / paper features, temporal": _world_row(0.6, 0.8, temporal=True),
        "dofp datasheet / dofp features": _world_row(0.6, 0.6),
        "dofp colour / dofp features": _world_row(0.7, 0.9),
    }
    notes = rig_comparison.findings({"rows": rows})
    temporal = next(n for n in notes if n.startswith("temporal filter - single frame (films"))
    assert "f1 +0.15 +- 0.05 (2 held-out worlds)" in temporal  # differences 0.1 and 0.2, rounded to the SE
    colour = next(n for n in notes if n.startswith("colour - mono DoFP"))
    assert "f1 +0.20 +- 0.10" in colour
    counts = next(n for n in notes if n.startswith("test frames scored"))
    assert "temporal" not in counts and "films / paper features 4/5" in counts  # the same frames, once


def test_temporal_cells_take_each_cells_filtered_scores():
    cells = {"world_a": [{"f1": 0.1, "temporal": {"f1": 0.3}}, {"f1": 0.2, "temporal": {"f1": 0.4}}]}
    assert rig_comparison.temporal_cells(cells) == {"world_a": [{"f1": 0.3}, {"f1": 0.4}]}


def test_the_sizes_and_the_command_line_size_check():
    from polarwater_experiments.studies import STUDIES

    assert set(SIZES) == set(STUDIES["rig_comparison"].settings.values()) == {"quick", "reduced"}
    quick = SIZES["quick"].preset
    assert quick.width * quick.height <= 320 * 180 and len(SIZES["quick"].worlds) >= 2
    assert set(SIZES["reduced"].sensors) == set(rig_comparison.SENSORS)
    assert rig_comparison.SENSORS["colour"]["colour"] and "colour" not in SIZES["quick"].sensors
    reduced = SIZES["reduced"].preset
    assert reduced.width % 4 == 0 and reduced.height % 4 == 0  # the colour mosaic's 4x4 period
    from polarwater_experiments.cli import main

    assert main(["experiment", "rig_comparison", "--size", "paper", "--out", "/nonexistent/x"]) == 2


def test_the_dofp_exposure_keeps_the_films_white_level():
    # a film of 0.42 max transmittance, efficiency 0.999, passes (k1 + k2) / 2 = 0.21 of unpolarized light;
    # a DoFP pixel of t = 1 passes 0.5: the DoFP needs 0.42 times the films' exposure scale
    assert rig_comparison.dofp_exposure(1.0, 0.42, 0.999, 1.0) == pytest.approx(0.21 / 0.5, rel=1e-3)


def test_quick_rig_comparison_captures_the_same_stokes_twice_and_scores_both_rigs(mi, variant, tmp_path):
    from polarwater_experiments.report import write_report

    out = tmp_path / "rig_comparison"
    result = run_rig_comparison(out, variant, "quick", progress=False)
    rows = result["rows"]
    assert set(rows) == {
        "films / paper features",
        "dofp datasheet / dofp features",
        "dofp datasheet / S0 only",
        "dofp ideal / dofp features",
        "films / paper features, temporal",  # the same cells through the paper's temporal filter
        "dofp datasheet / dofp features, temporal",
    }
    assert [n for n, r in rows.items() if r["temporal"]] == [n for n in rows if n.endswith(", temporal")]
    assert any("temporal filter - single frame (films" in f for f in result["findings"])
    for row in rows.values():
        for metric in ("precision", "recall", "f1"):
            assert row[metric] is None or 0.0 <= row[metric] <= 1.0
        assert set(row["per_world"]) == {"world_a", "world_b"}
        assert row["per_distance"] and all("detection_rate_se" in b for b in row["per_distance"])
    assert rows["films / paper features"]["recall"] is not None
    # the same renders: the films copy keeps the Stokes, the DoFP copies record them with their sensors
    films, ideal, datasheet = out / "films", out / "dofp_ideal", out / "dofp_datasheet"
    frame = 0
    truth = np.load(datasheet / layout.gt_path("world_a", "dofp_truth_left", frame))
    np.testing.assert_allclose(
        truth, np.load(ideal / layout.gt_path("world_a", "dofp_truth_left", frame)), rtol=1e-6
    )  # the noise-free truth is the sensor's axes, whatever its extinction
    assert (films / layout.gt_path("world_a", "stokes_float_left", frame)).is_file()
    measured = np.load(datasheet / layout.gt_path("world_a", "dofp_stokes_left", frame))[..., 0]
    weights = np.asarray((0.2126, 0.7152, 0.0722))  # the mono sensor's (dofp.MONO_WEIGHTS)
    s0_truth, s1_truth = ((truth[:, :, k] * weights).sum(axis=-1) for k in (0, 1))
    # S0 and S1 from the raw are the truth's up to noise and demosaicing: equal means, and within a few
    # per cent once both are averaged over 4x4 pixels (the demosaic interpolates over 2x2 super-pixels)
    assert measured[:, :, 0].mean() == pytest.approx(s0_truth.mean(), rel=0.02)
    assert measured[:, :, 1].mean() == pytest.approx(s1_truth.mean(), rel=0.05, abs=0.002)
    bright = s0_truth > np.percentile(s0_truth, 50)
    blurred, blurred_truth = (cv2.blur(x.astype(np.float32), (4, 4)) for x in (measured[:, :, 0], s0_truth))
    error = np.abs(blurred - blurred_truth)[bright] / blurred_truth[bright]
    assert np.median(error) < 0.05
    scene = json.loads((datasheet / layout.scene_path("world_a")).read_text())
    assert scene["camera"]["polarizer"]["rig"] == "dofp"
    assert "rig" not in json.loads((films / layout.scene_path("world_a")).read_text())["camera"]["polarizer"]
    for name in ("rig_comparison.json", "rig_comparison.md", "rig_comparison.png", "dofp_views.png"):
        assert (out / name).is_file()
    # resumable: a second run recomputes nothing and gives the same numbers
    stamp = (
        (out / "scores").stat().st_mtime_ns,
        sorted(p.stat().st_mtime_ns for p in (out / "scores").iterdir()),
    )
    again = run_rig_comparison(out, variant, "quick", progress=False)
    assert again["rows"] == result["rows"]
    assert stamp[1] == sorted(p.stat().st_mtime_ns for p in (out / "scores").iterdir())
    page, md = write_report(tmp_path)
    text = md.read_text()
    assert "## Rig comparison" in text and text.count("![Rig comparison") == 2
    assert "films / paper features" in text


def test_a_missing_key_in_the_result_is_one_line_naming_the_file(tmp_path):
    from polarwater_experiments.report import write_report

    (tmp_path / "rig_comparison").mkdir()
    (tmp_path / "rig_comparison" / "rig_comparison.json").write_text(json.dumps({"rows": {}}))
    with pytest.raises(DataError, match="rig_comparison.json: not a rig comparison result"):
        write_report(tmp_path)
