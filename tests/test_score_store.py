"""Kept scores: keyed by model, world files, code and temporal settings; anything else is scored again."""

from __future__ import annotations

import dataclasses
import json
import logging

import pytest
from polarwater_detector.calibration import nominal_calibration
from polarwater_detector.errors import DataError
from polarwater_detector.features import DEFAULT_FEATURES
from polarwater_detector.model import fit_water_model, load_model
from polarwater_detector.temporal import TemporalConfig
from polarwater_experiments import score_store as ss
from polarwater_experiments.generalization import METRICS
from test_detector_model import _data

WORLD = "w_aaa"


def _world(folder, world=WORLD):
    """A world's files as the layout places them (contents do not matter to the store)."""
    for relative, text in {
        f"video_{world}/img_000000000.ppm": "image",
        f"gt/{world}/depth_000000000.npz": "depth",
        f"masks/{world}/left_mask_000000000.png": "mask",
        f"meta/{world}/scene.json": "{}",
        f"{world}_test.txt": "list",
        "calibration.json": "{}",
    }.items():
        path = folder / relative
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(text)
    return folder


class Scorer:
    """A score computation that counts its calls."""

    def __init__(self, f1=0.5):
        self.calls, self.f1 = 0, f1

    def __call__(self):
        self.calls += 1
        return {
            **dict.fromkeys(METRICS, self.f1),
            "frames": 2,
            "per_distance": [{"rate": None}],
            "skipped": 0,
        }


def test_the_model_fingerprint_is_its_content_and_survives_its_file(tmp_path):
    x, y = _data()
    model = fit_water_model(x, y, DEFAULT_FEATURES, nominal_calibration(), n_components=2, seed=0)
    again = fit_water_model(x, y, DEFAULT_FEATURES, nominal_calibration(), n_components=2, seed=0)
    assert model.fingerprint() == again.fingerprint()
    assert load_model(model.save(tmp_path / "m.npz")).fingerprint() == model.fingerprint()
    other = fit_water_model(x, y, DEFAULT_FEATURES, nominal_calibration(), n_components=2, seed=1)
    assert other.fingerprint() != model.fingerprint()
    nudged = dataclasses.replace(model, water_fraction=model.water_fraction + 1e-12)
    assert nudged.fingerprint() != model.fingerprint()


def test_a_second_store_on_the_same_folder_reads_the_score_and_does_not_compute_it(tmp_path):
    data = _world(tmp_path / "data")
    first, scorer = ss.ScoreStore(tmp_path / "scores"), Scorer()
    score = first.score("model", data, WORLD, None, scorer)
    assert scorer.calls == 1 and (first.scored, first.reused) == (1, 0)
    second = ss.ScoreStore(tmp_path / "scores")
    assert second.score("model", data, WORLD, None, Scorer(f1=0.9)) == score  # the kept one, not 0.9
    assert (second.scored, second.reused) == (0, 1)
    # another model, and the temporal filter, are other keys
    assert second.score("other model", data, WORLD, None, Scorer(f1=0.9))["f1"] == 0.9
    assert second.score("model", data, WORLD, TemporalConfig(), Scorer(f1=0.8))["f1"] == 0.8
    faster = dataclasses.replace(TemporalConfig(), speed_mps=TemporalConfig().speed_mps + 1.0)
    assert second.score("model", data, WORLD, faster, Scorer(f1=0.7))["f1"] == 0.7


@pytest.mark.parametrize(
    "changed", [f"video_{WORLD}/img_000000000.ppm", f"gt/{WORLD}/depth_000000000.npz", "calibration.json"]
)
def test_a_changed_world_file_is_scored_again(tmp_path, changed):
    data = _world(tmp_path / "data")
    store = ss.ScoreStore(tmp_path / "scores")
    store.score("model", data, WORLD, None, Scorer())
    (data / changed).write_text("rendered again")
    scorer = Scorer(f1=0.1)
    assert ss.ScoreStore(tmp_path / "scores").score("model", data, WORLD, None, scorer)["f1"] == 0.1
    assert scorer.calls == 1


def test_another_worlds_files_do_not_change_the_key(tmp_path):
    data = _world(_world(tmp_path / "data"), "w_aab")
    before = ss.world_fingerprint(data, WORLD)
    (data / "video_w_aab" / "img_000000000.ppm").write_text("another world rendered again")
    assert ss.world_fingerprint(data, WORLD) == before
    assert ss.world_fingerprint(data, "w_aab") != before
    with pytest.raises(DataError, match="'w_zzz' has no files"):
        ss.world_fingerprint(data, "w_zzz")


@pytest.mark.parametrize(
    "damage",
    [
        lambda stored: "{not json",
        lambda stored: json.dumps({**stored, "key": "0" * 64}),
        lambda stored: json.dumps({**stored, "score": {"f1": 0.5}}),
    ],
    ids=["unreadable", "another key", "partial score"],
)
def test_a_damaged_stored_score_is_logged_and_scored_again(tmp_path, caplog, damage):
    data = _world(tmp_path / "data")
    store = ss.ScoreStore(tmp_path / "scores")
    store.score("model", data, WORLD, None, Scorer())
    (path,) = (tmp_path / "scores").rglob("*.json")
    path.write_text(damage(json.loads(path.read_text())))
    scorer = Scorer(f1=0.2)
    with caplog.at_level(logging.WARNING, logger=ss.__name__):
        assert ss.ScoreStore(tmp_path / "scores").score("model", data, WORLD, None, scorer)["f1"] == 0.2
    assert scorer.calls == 1 and "scoring again" in caplog.text
    # ... and the new score replaced it: a third store reads it
    assert ss.ScoreStore(tmp_path / "scores").score("model", data, WORLD, None, Scorer(f1=0.3))["f1"] == 0.2


def test_the_code_fingerprint_covers_the_detector_sources_and_library_versions(monkeypatch):
    before = ss.code_fingerprint()
    ss.code_fingerprint.cache_clear()
    monkeypatch.setattr(ss, "_version", lambda name: "0.0" if name == "numpy" else "1.0")
    try:
        assert ss.code_fingerprint() != before
    finally:
        ss.code_fingerprint.cache_clear()
