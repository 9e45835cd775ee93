"""The error anatomy: the histogram's AP and F1 against sklearn and the scorer, the tallies, the study."""

from __future__ import annotations

import json

import numpy as np
import pytest
import yaml
from polarwater_detector.evaluate import pixel_metrics
from polarwater_experiments import error_anatomy as ea
from test_generalization import PLAIN


def _histogram(llr: np.ndarray, truth: np.ndarray) -> ea.Histogram:
    hist = ea.Histogram()
    hist.add(llr, truth)
    return hist


def _random_frame(seed: int) -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    truth = rng.random((40, 60)) < 0.2
    llr = rng.normal(np.where(truth, 3.0, -3.0), 4.0).astype(np.float32)
    llr[:5] = -np.inf  # above the horizon
    return llr, truth


def test_average_precision_is_sklearns_on_the_binned_scores():
    from sklearn.metrics import average_precision_score

    for seed in range(3):
        llr, truth = _random_frame(seed)
        hist = _histogram(llr, truth)
        expected = average_precision_score(truth.ravel(), ea.score_bins(llr).ravel())
        assert ea.average_precision(hist.water, hist.dry) == pytest.approx(expected, abs=1e-12)


def test_the_f1_at_the_trained_decision_is_the_scorers():
    llr, truth = _random_frame(5)
    hist = _histogram(llr, truth)
    predicted = llr > 0
    tp, fp = int((predicted & truth).sum()), int((predicted & ~truth).sum())
    fn, tn = int((~predicted & truth).sum()), int((~predicted & ~truth).sum())
    assert ea.f1_at(hist.water, hist.dry, 0.0) == pytest.approx(pixel_metrics(tp, fp, fn, tn)["f1"])
    best, threshold = ea.best_threshold(hist.water, hist.dry)
    assert best >= ea.f1_at(hist.water, hist.dry, 0.0)
    assert best == pytest.approx(ea.f1_at(hist.water, hist.dry, threshold))


def test_a_shifted_ratio_is_found_by_the_best_threshold_and_keeps_its_ap():
    """The same ranking shifted by 6 nats: AP unchanged, F1 at 0 falls, the best threshold moves by 6."""
    llr, truth = _random_frame(8)
    plain, shifted = _histogram(llr, truth), _histogram(llr + 6.0, truth)
    assert ea.average_precision(shifted.water, shifted.dry) == pytest.approx(
        ea.average_precision(plain.water, plain.dry), abs=0.01
    )
    assert ea.f1_at(shifted.water, shifted.dry, 0.0) < ea.f1_at(plain.water, plain.dry, 0.0) - 0.05
    assert ea.best_threshold(shifted.water, shifted.dry)[1] == pytest.approx(
        ea.best_threshold(plain.water, plain.dry)[1] + 6.0, abs=0.5
    )


def test_a_tally_attributes_every_false_positive_once():
    llr, truth = _random_frame(9)
    labels = (np.arange(llr.size).reshape(llr.shape) % 4).astype(np.uint8)
    distance = np.linspace(1.0, 150.0, llr.size).reshape(llr.shape)
    distance[0, :10] = np.nan
    tally = ea.Tally(classes=4)
    tally.add(llr, truth, labels, distance)
    false = (llr > 0) & ~truth
    assert tally.class_fp.sum() == tally.distance_fp.sum() == false.sum()
    assert tally.class_pixels.sum() == llr.size
    assert tally.class_fp[2] == (false & (labels == 2)).sum()
    near = false & (distance < 3.0)
    assert tally.distance_fp[0] == near.sum()
    with pytest.raises(ValueError, match="shapes differ"):
        tally.add(llr, truth[:-1], labels, distance)


def test_the_ks_shift_sees_a_moved_feature_and_not_a_resampled_one():
    rng = np.random.default_rng(1)
    reference = rng.normal(size=(2000, 2))
    moved = np.column_stack([rng.normal(size=2000), rng.normal(1.5, 1.0, 2000)])
    shift = ea.ks_shift(moved, reference, ("same", "moved"))
    assert shift["same"] < 0.08 < 0.4 < shift["moved"]
    assert ea.ks_shift(moved[:0], reference, ("same", "moved")) == {"same": None, "moved": None}


@pytest.fixture(scope="module")
def anatomy(tmp_path_factory, variant):
    folder = tmp_path_factory.mktemp("anatomy")
    scenario = folder / "plain.yaml"
    scenario.write_text(yaml.safe_dump(PLAIN))
    return folder / "out", ea.run_anatomy(folder / "out", "test", str(scenario), progress=False)


def test_the_study_scores_each_test_world_with_the_evaluators_f1_and_ranks_above_chance(anatomy):
    from polarwater_detector.evaluate import evaluate
    from polarwater_detector.training import train
    from polarwater_experiments.runs import WITH_AZIMUTH, geometry_cache

    out, result = anatomy
    assert set(result["worlds"]) == set(result["test_worlds"]) and len(result["test_worlds"]) == 2
    data, world = out / "worlds" / "plain", result["test_worlds"][0]
    cache = geometry_cache(data)
    draw = result["training_draws"][0]
    model = train(data, draw, ("train", "test"), features=WITH_AZIMUTH, seed=0, cache=cache)
    expected = evaluate(model, data, world, "test", cache=cache)
    tally = result["worlds"][world]["rows"]["held_out"][0]
    assert tally["f1"] == pytest.approx(expected["f1"], abs=1e-9)
    assert tally["precision"] == pytest.approx(expected["precision"], abs=1e-9)
    for entry in result["worlds"].values():
        for row in ea.PROTOCOLS:
            hist = entry["rows"][row][0]["histogram"]
            prevalence = sum(hist["water"]) / (sum(hist["water"]) + sum(hist["dry"]))
            assert entry["rows"][row][0]["ap"] > 2 * prevalence  # a random ranking's AP is the prevalence
            fp = entry["rows"][row][0]["class_fp"]
            assert sum(fp.values()) == sum(entry["rows"][row][0]["distance_fp"].values())


def test_the_study_writes_its_files_and_the_report_section(anatomy):
    from polarwater_experiments.report import Section

    out, result = anatomy
    saved = json.loads((out / "error_anatomy.json").read_text())
    assert saved["test_worlds"] == result["test_worlds"]
    assert (out / "error_anatomy.png").stat().st_size > 10_000
    text = (out / "error_anatomy.md").read_text()
    for start in ("- ranking:", "- threshold:", "- surfaces:", "- distance:", "- features (water"):
        assert start in text
    folder = out.parent / "results"
    (folder / "error_anatomy").mkdir(parents=True)
    (folder / "error_anatomy" / "error_anatomy.json").write_text(json.dumps(saved))
    (section,) = ea.sections(folder)
    assert isinstance(section, Section) and len(section.tables) == 4 and section.figures


def test_worlds_reads_only_the_first_worlds_of_the_set(anatomy, tmp_path):
    from polarwater_detector.errors import DataError
    from polarwater_experiments import generalization as gen

    out, _ = anatomy
    scenario, data = str(out.parent / "plain.yaml"), out / "worlds" / "plain"
    held = gen.held_out_set(tmp_path, "quick", 1, scenario, data, progress=False, worlds=4)
    assert [w.name for w in held.tests] == ["plain_aab", "plain_aad"] and held.pool == [
        "plain_aaa",
        "plain_aac",
    ]
    with pytest.raises(DataError, match="two train and two test worlds"):  # 3 worlds: one test world
        gen.held_out_set(tmp_path, "quick", 1, scenario, data, progress=False, worlds=3)
