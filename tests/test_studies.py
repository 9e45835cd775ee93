"""The study registry: every study is registered, reachable from the CLI, reported and shipped to docs."""

from __future__ import annotations

import ast
import inspect
import logging
import pkgutil
from pathlib import Path

import numpy as np
import polarwater_experiments
import pytest
from polarwater_experiments import studies, study_runs
from polarwater_experiments.cli import build_parser, main
from polarwater_experiments.studies import SIZES, STUDIES, Study, resolve

DOCS = Path(__file__).resolve().parents[1] / "docs" / "results"

NOT_STUDIES = {
    "__main__": "runs the command line",
    "bench": "make bench: runs the registry's benchmarks",
    "cli": "the command line",
    "cli_detector": "the command line",
    "cli_simulator": "the command line",
    "demo": "polarwater demo: runs several studies at test size and the report",
    "report": "polarwater report: reads the studies' results",
    "report_tables": "the report's tables (run_tables: those of the run record)",
    "runs": "shared steps of the studies",
    "studies": "the registry",
    "study_runs": "the registry's adapters",
}
"""Top-level modules with a ``main`` or ``run*`` function that are not studies, and why."""

NOT_IN_THE_REPORT = {
    "ablations.json": "the 320x180 ablations, superseded by ablations_1280x720.json",
    "budget_reference_noise.json": "the budget's reference-noise measurement, summarised in budget.json",
    "collisions.json": "tools/count_collisions.py's count of overlapping objects, shown in collisions.md",
    "film_frame_1280x720.json": "the first film-frame measurement, superseded by realism.json",
    "geometry_table1_off_road.json": "geometry_table1.json per sequence",
    "geometry_table1_on_road.json": "geometry_table1.json per sequence",
    "range.json": "the 320x180 range study, superseded by range_paper.json",
    "realism_reduced.json": "the reduced realism run, superseded by realism.json",
    "rig_comparison.png": "drawn again by the report from rig_comparison.json",
    "range.png": "drawn again by the report from range.json",
    "range_paper.png": "drawn again by the report from range_paper.json",
    "budget.png": "drawn again by the report from budget.json",
    "sky_models.png": "a README figure",
    "table1_denoised.json": "an earlier Table I run, superseded by table1_paper.json",
    "table1_paper_timed_run.json": "table1_paper.json's timed run from scratch",
    "table1_raw_16spp.json": "an earlier Table I run, superseded by table1_paper.json",
}
"""``docs/results`` JSON and PNG files that no study's report section reads, and why."""


def _entry_points(module: str) -> list[str]:
    """The ``main`` and ``run*`` functions a module's source defines at top level."""
    spec = pkgutil.resolve_name(f"polarwater_experiments.{module}")
    tree = ast.parse(inspect.getsource(spec))
    return [
        node.name
        for node in tree.body
        if isinstance(node, ast.FunctionDef) and (node.name == "main" or node.name.startswith("run"))
    ]


def test_every_module_with_an_entry_point_is_a_registered_study():
    registered = {study.module.rsplit(".", 1)[1] for study in STUDIES.values()}
    found = {}
    for info in pkgutil.iter_modules(polarwater_experiments.__path__):
        if info.ispkg or info.name in NOT_STUDIES:
            continue
        entries = _entry_points(info.name)
        if entries:
            found[info.name] = entries
    unregistered = set(found) - registered
    assert not unregistered, f"modules with an entry point but no Study: {unregistered}"
    assert {"geometry_study", "temporal_study", "bench_detector", "bench_dataset", "denoise_quality"} <= set(
        found
    )
    assert {"image_statistics", "rig_comparison", "generalization"} <= set(found)


def test_the_command_line_offers_exactly_the_registry():
    parser = build_parser()
    experiment = parser._subparsers._group_actions[0].choices["experiment"]
    name = next(a for a in experiment._actions if a.dest == "name")
    assert tuple(name.choices) == tuple(STUDIES)


def test_every_study_resolves_its_run_and_sections_and_takes_its_options():
    for study in STUDIES.values():
        run = resolve(study.run)
        parameters = inspect.signature(run).parameters
        assert list(parameters)[:2] == ["out", "setting"], study.name
        assert set(parameters) - {"out", "setting"} == set(study.options), study.name
        assert callable(resolve(study.sections)), study.name
        pkgutil.resolve_name(study.module)
        assert set(study.sizes) <= set(SIZES) and study.default in study.sizes


def test_each_setting_is_a_key_of_its_module_presets():
    from polarwater_experiments import (
        ablations,
        denoise_quality,
        error_anatomy,
        family_ablation,
        gallery,
        generalization,
        range_study,
        range_worlds,
        realism,
        rig_comparison,
        runs,
        surface_classes,
    )
    from polarwater_experiments.render_budget.plan import PLANS

    presets = {
        "table1": runs.PRESETS,
        "examples": runs.PRESETS,
        "temporal": runs.PRESETS,
        "geometry": runs.PRESETS,
        "image_statistics": runs.PRESETS,
        "range": range_study.PRESETS,
        "realism": realism.SIZES,
        "generalization": generalization.SIZES,
        "error_anatomy": error_anatomy.SIZES,
        "family_ablation": family_ablation.SIZES,
        "range_worlds": range_worlds.SIZES,
        "rig_comparison": rig_comparison.SIZES,
        "ablations": ablations.ABLATION_PRESETS,
        "budget": PLANS,
        "denoise_quality": denoise_quality.SIZES,
        "gallery": gallery.SIZES,
        "surface_classes": surface_classes.SIZES,
        "sky": study_runs.SKY_SPP,
        "detector_bench": study_runs.DETECTOR_BENCH_FRAMES,
        "dataset_bench": study_runs.DATASET_BENCH_ARGS,
        "sky_bench": study_runs.SKY_BENCH_ARGS,
        "scenario_bench": study_runs.SCENARIO_BENCH_ARGS,
        "family_bench": study_runs.FAMILY_BENCH_ARGS,
        "validate": {"quick": True, "full": False},
    }
    assert set(presets) == set(STUDIES)
    for name, table in presets.items():
        missing = set(STUDIES[name].settings.values()) - set(table)
        assert not missing, (name, missing)


def test_every_studys_docs_files_exist_are_copied_and_reported(docs_report):
    from polarwater_experiments.report import DOCS_RESULTS

    shipped = {p.name for p in DOCS.iterdir() if p.suffix in (".json", ".png")}
    listed = set(DOCS_RESULTS)
    assert listed <= shipped, listed - shipped
    assert shipped - listed == set(NOT_IN_THE_REPORT), "a docs/results file no study lists"
    _, page, _ = docs_report
    for study in STUDIES.values():
        assert set(study.docs) <= listed
        if study.docs:  # its files in a results folder give it a section of the report
            assert f'<section data-study="{study.name}">' in page, study.name


def test_a_study_not_run_has_no_section(tmp_path):
    assert all(study.report(tmp_path) == [] for study in STUDIES.values())


def test_old_size_names_warn_and_unknown_ones_are_refused(caplog, capsys, monkeypatch, tmp_path):
    ran = []
    monkeypatch.setattr(Study, "execute", lambda self, out, size, **o: ran.append((self.name, size, o)) or "")
    with caplog.at_level(logging.WARNING):
        assert main(["experiment", "ablations", "--size", "full_resolution", "--out", str(tmp_path)]) == 0
    assert ran[-1] == ("ablations", "paper", {})
    assert "--size full_resolution is deprecated: it is --size paper of ablations" in caplog.text
    assert main(["experiment", "budget", "--size", "full", "--out", str(tmp_path)]) == 0
    assert ran[-1][1] == "paper"
    assert main(["experiment", "table1", "--quick", "--out", str(tmp_path)]) == 0
    assert ran[-1][1] == "test"
    assert main(["experiment", "generalization", "--out", str(tmp_path)]) == 0
    assert ran[-1][1] == "reduced"  # its default
    capsys.readouterr()
    assert main(["experiment", "budget", "--size", "reduced", "--out", str(tmp_path)]) == 2
    assert (
        capsys.readouterr().err.strip()
        == "polarwater: error: --size reduced: study budget has sizes test, paper"
    )
    assert main(["experiment", "range", "--seeds", "3", "--out", str(tmp_path)]) == 2
    assert "--seeds: study range takes no such option" in capsys.readouterr().err


def test_make_bench_runs_the_benchmark_studies(monkeypatch, tmp_path):
    from polarwater_experiments import bench

    ran = []
    monkeypatch.setattr(
        Study, "execute", lambda self, out, size, **o: ran.append((self.name, out, size)) or ""
    )
    bench.main(["--size", "test", "--out", str(tmp_path)])
    assert [name for name, _, _ in ran] == [s.name for s in studies.benchmarks()]
    expected = {"detector_bench", "dataset_bench", "sky_bench", "scenario_bench", "family_bench"}
    assert expected == {name for name, _, _ in ran}
    assert all(out == tmp_path / STUDIES[name].folder and size == "test" for name, out, size in ran)


def test_image_statistics_runs_from_the_command_line_on_a_dataset(tmp_path, capsys):
    import cv2
    from polarwater_experiments import image_statistics as stats

    data = tmp_path / "noise"
    (data / "video_a").mkdir(parents=True)
    for k in range(2):
        left = stats.power_law_noise((90, 160), 2.0, k)
        left = np.clip(128 + 40 * left / left.std(), 0, 255).astype(np.uint8)
        frame = np.concatenate([left, np.zeros_like(left)], axis=1)
        cv2.imwrite(str(data / "video_a" / f"img_{k:09d}.png"), np.repeat(frame[..., None], 3, axis=2))
    out = tmp_path / "results" / "image_statistics"
    assert (
        main(["experiment", "image_statistics", "--size", "test", "--data", str(data), "--out", str(out)])
        == 0
    )
    assert "| noise | 2 |" in capsys.readouterr().out
    sections = STUDIES["image_statistics"].report(tmp_path / "results")
    assert [s.title for s in sections] == ["Image statistics against natural images"]
    assert "of 1 datasets" in sections[0].summary


def test_a_new_study_is_one_module_and_one_entry(monkeypatch, tmp_path, capsys):
    """What the README's "Adding a study" shows, end to end: registered, run, reported, shipped."""
    module = tmp_path / "tiny_study.py"
    module.write_text(
        "from pathlib import Path\n"
        "from polarwater_experiments.report import Section\n"
        "SIZES = {'test': 2, 'paper': 20}\n"
        "def run(out, setting):\n"
        "    Path(out).mkdir(parents=True, exist_ok=True)\n"
        "    (Path(out) / 'tiny.txt').write_text(str(SIZES[setting]))\n"
        "    return f'counted {SIZES[setting]}'\n"
        "def sections(out):\n"
        "    path = Path(out) / 'tiny' / 'tiny.txt'\n"
        "    return [Section('Tiny', summary=f'It counted {path.read_text()}.')] if path.is_file() else []\n"
    )
    monkeypatch.syspath_prepend(str(tmp_path))
    entry = Study(
        "tiny",
        "a study that counts",
        "tiny_study",
        {"test": "test", "paper": "paper"},
        run="tiny_study:run",
        sections="tiny_study:sections",
        folder="tiny",
        docs={"tiny.txt": "tiny/tiny.txt"},
        mitsuba=False,
    )
    monkeypatch.setitem(STUDIES, "tiny", entry)
    assert main(["experiment", "tiny", "--size", "test", "--out", str(tmp_path / "results" / "tiny")]) == 0
    assert "counted 2" in capsys.readouterr().out
    from polarwater_experiments.report import sections

    assert [s.title for s in sections(tmp_path / "results")] == ["Tiny"]
    assert studies.docs_results()["tiny.txt"] == "tiny/tiny.txt"
    failing = module.read_text().replace("return f'counted", "return 'FAILED: a check\\n' + f'counted")
    module.write_text(failing)
    import importlib
    import sys

    importlib.reload(sys.modules["tiny_study"])
    assert main(["experiment", "tiny", "--size", "test", "--out", str(tmp_path / "again")]) == 1
    assert "1 check(s) FAILED" in capsys.readouterr().out


def test_a_study_refuses_an_unknown_size_in_its_entry():
    with pytest.raises(ValueError, match="unknown size"):
        Study("x", "", "m", {"huge": "huge"}, run="m:run", sections="m:s", folder="x")


def test_the_readme_lists_every_study_as_the_registry_has_it():
    readme = (Path(__file__).resolve().parents[1] / "README.md").read_text()
    assert studies.markdown_table() in readme, "regenerate the README's table of studies"


def test_a_module_that_loads_mitsuba_itself_renders_at_the_variant_set(monkeypatch):
    import os

    monkeypatch.delenv("POLARWATER_VARIANT", raising=False)
    monkeypatch.setattr(study_runs, "_set_variant", lambda: "cuda_ad_spectral_polarized")
    with study_runs._same_variant():  # bench_dataset, bench_sky, denoise_quality call load_mitsuba()
        assert os.environ["POLARWATER_VARIANT"] == "cuda_ad_spectral_polarized"
    assert "POLARWATER_VARIANT" not in os.environ
