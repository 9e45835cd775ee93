"""Shared fixtures: one Mitsuba variant per test process, detected, and the ``slow`` lane.

The variant is ``POLARWATER_VARIANT`` when set, else the machine's vectorized one:
``cuda_ad_spectral_polarized`` with a CUDA device, else ``llvm_ad_spectral_polarized``
with libLLVM >= 16. Without either, every test that renders is skipped with that reason
(the scalar variant would take hours). Tests that take the ``mi`` fixture render, so they
are marked ``slow``; ``make test-fast`` (``-m "not slow"``) leaves them out.
"""

import copy
import os

import pytest

NO_VARIANT = (
    "no vectorized Mitsuba variant here: no CUDA device and no libLLVM >= 16 "
    "(apt-get install libllvm19, or set POLARWATER_VARIANT)"
)


def pytest_collection_modifyitems(config, items):
    for item in items:
        if "mi" in getattr(item, "fixturenames", ()):
            item.add_marker(pytest.mark.slow)


TINY_SCENE = {
    "name": "tiny",
    "seed": 3,
    "camera": {"width": 32, "height": 18, "focal_px": 18.0},
    "ground": {"length_m": 60.0},
    "puddles": {"count": 1, "spots": [{"distance_m": 4.0, "diameter_m": 2.0}]},
    "drive": {"frames": 3, "speed_mps": 1.0, "fps": 1.0, "earlier_step": 1},
    "render": {"spp": 1, "max_depth": 3, "denoise": False, "layout": "compact"},
}
"""The tests' tiny scene: 32x18 px, 1 spp, three frames, one puddle 4 m ahead (a render takes seconds)."""


@pytest.fixture(scope="session")
def tiny_scene():
    """Make the tiny scene dict: ``tiny_scene(drive={"frames": 2})`` merges changes into a fresh copy."""
    from polarwater_simulator.scene_config import merge

    def make(**changes):
        return merge(copy.deepcopy(TINY_SCENE), changes)

    return make


@pytest.fixture(scope="session")
def variant():
    """The Mitsuba variant the rendering tests use; skips them where none is usable."""
    from polarwater_simulator.backend import accelerated_variant, validate_variant

    requested = os.environ.get("POLARWATER_VARIANT")
    chosen = validate_variant(requested) if requested else accelerated_variant()
    if chosen is None:
        pytest.skip(NO_VARIANT)
    os.environ["POLARWATER_VARIANT"] = chosen  # subprocesses render with the same variant
    return chosen


@pytest.fixture(scope="session")
def mi(variant):
    from polarwater_simulator.backend import load_mitsuba

    return load_mitsuba(variant)


def _docs_results_folder(tmp_path):
    """A results folder holding the measured full runs of docs/results, and their run record."""
    import json
    from pathlib import Path

    from polarwater_experiments.report import results_folder_from_docs

    docs = Path(__file__).resolve().parents[1] / "docs" / "results"
    out = results_folder_from_docs(docs, tmp_path / "results")
    if (out / "run.json").is_file():
        return out
    run = {  # what the docs/results runs recorded (their report of 2026-12-12)
        "command": "polarwater experiment table1|range|ablations, validate, sky (full presets)",
        "software": {
            "polarwater": "0.1.0",
            "mitsuba": "3.9.1",
            "drjit": "1.5.0",
            "numpy": "2.4.6",
            "opencv": "5.1.0",
            "python": "3.11.7",
        },
        "timings_s": {"table1_full": 1351, "range_full": 470, "ablations_full": 300},
    }
    (out / "run.json").write_text(json.dumps(run))
    return out


@pytest.fixture
def results_folder(tmp_path):
    """A results folder holding the measured full runs of docs/results, and their run record."""
    return _docs_results_folder(tmp_path)


@pytest.fixture(scope="session")
def docs_report(tmp_path_factory):
    """The report of :func:`results_folder`, written once: (folder, report.html text, report.md text)."""
    from polarwater_experiments.report import write_report

    out = _docs_results_folder(tmp_path_factory.mktemp("docs_report"))
    page, md = write_report(out)
    return out, page.read_text(), md.read_text()
