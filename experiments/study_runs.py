"""How the registry runs each study that predates it: ``run_<name>(out, setting, **options) -> str``.

Each function calls its study module's own entry point with the study's setting (the key of that
module's presets that :attr:`~polarwater_experiments.studies.Study.settings` maps the shared size
onto), writes the results under ``out`` and returns the lines to print. Studies that measure rendered
datasets (``--data``) render the on-road Table I sequence at the setting's preset when given none.
A new study needs none of this: its module's ``run`` is the entry.
"""

from __future__ import annotations

import contextlib
import logging
import os
import sys
from collections.abc import Iterator
from pathlib import Path
from typing import Any

from polarwater_detector.errors import ConfigError
from polarwater_detector.fileio import ensure_folder, write_json
from polarwater_experiments.studies import FAILED

logger = logging.getLogger(__name__)


def _variant() -> str:
    from polarwater_simulator.backend import active_variant

    return active_variant()


def _set_variant() -> str | None:
    """The variant the command line set (``--variant``), or None when Mitsuba is not loaded yet.

    Mitsuba is not imported here: imported before :func:`~polarwater_simulator.backend.load_mitsuba`
    configures libLLVM, it would find no LLVM backend.
    """
    if "mitsuba" not in sys.modules:
        return None
    try:
        return _variant()
    except RuntimeError:  # imported, no variant set
        return None


def _mitsuba() -> Any:
    """Mitsuba at the variant already set (the command line's ``--variant``), else the automatic one."""
    from polarwater_simulator.backend import load_mitsuba

    return load_mitsuba(_set_variant())


@contextlib.contextmanager
def _same_variant() -> Iterator[None]:
    """Run a module that loads Mitsuba itself (``load_mitsuba()``) at the variant already set.

    ``load_mitsuba()`` without a variant reads ``POLARWATER_VARIANT``; it is set to the active
    variant for the call and restored after.
    """
    variant, before = _set_variant(), os.environ.get("POLARWATER_VARIANT")
    if variant is not None:
        os.environ["POLARWATER_VARIANT"] = variant
    try:
        yield
    finally:
        if before is None:
            os.environ.pop("POLARWATER_VARIANT", None)
        else:
            os.environ["POLARWATER_VARIANT"] = before


def _progress() -> bool:
    return logging.getLogger().isEnabledFor(logging.INFO)


def one_folder(data: list[Path] | None, study: str) -> Path | None:
    """The one ``--data`` folder of a study that reads one set of worlds (None without ``--data``)."""
    if data and len(data) > 1:
        raise ConfigError(f"--data: {study} reads one folder of worlds")
    return data[0] if data else None


def study_dataset(out: Path, preset: str) -> Path:
    """The on-road Table I sequence at ``preset`` (a key of ``runs.PRESETS``), rendered into ``out/data``."""
    from polarwater_experiments.runs import render
    from polarwater_experiments.table1 import sequence_config

    return render(sequence_config("on_road", preset), out / "data" / "on_road", _variant(), _progress())


def _datasets(out: Path, setting: str, data: list[Path] | None) -> list[Path]:
    """The ``--data`` folders (each must exist), else the study's own rendered dataset."""
    if not data:
        return [study_dataset(out, setting)]
    for folder in data:
        if not Path(folder).is_dir():
            raise ConfigError(f"--data: no such dataset folder: {folder}")
    return [Path(folder) for folder in data]


def first_sequence(data: Path, seq: str | None = None) -> str:
    """``seq``, or the first sequence of dataset ``data`` (its first folder under ``masks/``)."""
    if seq is not None:
        return seq
    masks = data / "masks"
    found = sorted(p.name for p in masks.iterdir() if p.is_dir()) if masks.is_dir() else []
    if not found:
        raise ConfigError(f"--data: {data} holds no sequence (no folder under masks/); give --seq")
    return found[0]


def run_validate(out: Path, setting: str, sweep: bool = False) -> str:
    """Fig. 4's cases (``quick``: fewer angles, a smaller strip) and, with ``sweep``, the puddle sweep."""
    from polarwater_experiments.validation.cases import ValidationConfig
    from polarwater_experiments.validation.claims import failed_checks
    from polarwater_experiments.validation.runs import run_sweep, run_validation

    config = ValidationConfig.create(quick=setting == "quick")
    mi = _mitsuba()
    report = run_validation(config, mi, out, _progress())
    if sweep:
        report = run_sweep(config, mi, out)
    lines = [f"finding: {line}" for line in report["findings"] + report.get("sweep", {}).get("findings", [])]
    lines += [f"{FAILED}{line}" for line in failed_checks(report)]
    return "\n".join(lines)


SKY_SPP = {"test": 16, "paper": 64}
"""Samples per pixel of the sky maps per setting (``paper``: ``polarwater sky``'s default)."""


def run_sky(out: Path, setting: str) -> str:
    """The sky's DoP and AoP maps at :data:`SKY_SPP`, checked against eq 1."""
    from polarwater_experiments.sky_maps import check_against_eq1, render_sky_maps, write_sky_figure
    from polarwater_simulator.sun import SunPosition

    sun = SunPosition(30.0, 0.0)
    maps = render_sky_maps(_mitsuba(), sun, spp=SKY_SPP[setting])
    write_sky_figure(maps, sun, ensure_folder(out) / "sky_polarization.png")
    err, beyond = check_against_eq1(maps)
    return f"max |DoP - eq 1| = {err:.2e}; {beyond} pixels beyond their footprint's allowance"


def run_table1(out: Path, setting: str) -> str:
    """Table I at a ``runs.PRESETS`` size."""
    from polarwater_experiments.table1 import format_table1, run_table1

    return format_table1(run_table1(out, _variant(), size=setting, progress=_progress()))


def run_examples(out: Path, setting: str, data: list[Path] | None = None, seq: str | None = None) -> str:
    """The example-frames figure of ``data`` (or of the on-road sequence rendered at the size)."""
    from polarwater_experiments.examples import write_examples

    folder = _datasets(out, setting, data)[0]
    return (
        f"figure {write_examples(folder, first_sequence(folder, seq), ensure_folder(out) / 'examples.png')}"
    )


def run_range(out: Path, setting: str) -> str:
    """The range study at a ``range_study.PRESETS`` size."""
    from polarwater_experiments.range_study import key_points, run_range

    return key_points(run_range(out, _variant(), size=setting, progress=_progress()))


def run_budget(out: Path, setting: str) -> str:
    """The render budget (``quick`` or ``full``) and its figure."""
    from polarwater_experiments.render_budget.presentation import format_budget, plot_budget
    from polarwater_experiments.render_budget.run import run_budget

    result = run_budget(out, _variant(), quick=setting == "quick")
    return f"{format_budget(result)}\nfigure {plot_budget(result, out / 'budget.png')}"


def run_denoise_quality(out: Path, setting: str) -> str:
    """OIDN's levels at a ``denoise_quality.SIZES`` size."""
    from polarwater_experiments.denoise_quality import SIZES, format_denoise_quality, run_denoise_quality

    with _same_variant():
        return format_denoise_quality(run_denoise_quality(ensure_folder(out), *SIZES[setting]))


DETECTOR_BENCH_FRAMES = {"test": 2, "paper": 15}
"""Frames timed per detector setting (``paper``: the benchmark's default)."""
DETECTOR_BENCH_SEQUENCES = {
    "test": ["--render-size", "320x180", "--render-frames", "2", "--passes", "1"],
    "paper": [],
}
"""The rendered sequences timed without ``--data`` (``paper``: both scenes at 1280x720, the default)."""


def run_detector_bench(
    out: Path, setting: str, data: list[Path] | None = None, seq: str | None = None, seeds: int | None = None
) -> str:
    """The detector benchmark on rendered sequences (speed; with ``data``, also fast against exact).

    Without ``data`` both shipped scenes are rendered (:data:`DETECTOR_BENCH_SEQUENCES`); with it, the
    dataset's sequences are timed and scored (``--score``, means over ``seeds`` trainings). Writes
    ``bench_detector.json``.
    """
    from polarwater_experiments.bench_detector import main

    argv = [
        *DETECTOR_BENCH_SEQUENCES[setting],
        "--frames",
        str(DETECTOR_BENCH_FRAMES[setting]),
        "--json",
        str(ensure_folder(out) / "bench_detector.json"),
    ]
    if data:
        folder = _datasets(out, setting, data)[0]
        argv += [
            "--data",
            str(folder),
            "--seq",
            first_sequence(folder, seq),
            "--seeds",
            str(seeds or 1),
            "--score",
        ]
    main(argv)
    return ""


DATASET_BENCH_ARGS = {
    "test": [
        "--width",
        "320",
        "--height",
        "180",
        "--spp",
        "2",
        "--frames",
        "1",
        "--sequence",
        "4",
        "--no-ray",
    ],
    "paper": [],
}
"""``bench_dataset``'s arguments per setting (``paper``: its defaults, 1280x720 at the budget)."""


def run_dataset_bench(out: Path, setting: str) -> str:
    """The render pipeline benchmark; its figures in ``bench_dataset.json``."""
    from polarwater_experiments.bench_dataset import main

    with _same_variant():
        figures = main(list(DATASET_BENCH_ARGS[setting]))
    write_json(ensure_folder(out) / "bench_dataset.json", figures)
    return ""


SCENARIO_BENCH_ARGS = {
    "test": "--worlds 2 --resolution 96x54 --frames 4 --history 10 --spp 1 --no-ray".split(),
    "paper": "--worlds 2 --frames 4".split(),
}
"""``bench_scenario``'s arguments per setting (``paper``: 2 of the benchmark set's worlds, 4 listed frames
each and their history frames, at 1280x720)."""


def run_scenario_bench(out: Path, setting: str) -> str:
    """Frames per hour of a scenario's worlds; its figures in ``bench_scenario.json``."""
    from polarwater_experiments.bench_scenario import main

    with _same_variant():
        figures = main(list(SCENARIO_BENCH_ARGS[setting]))
    write_json(ensure_folder(out) / "bench_scenario.json", figures)
    return ""


FAMILY_BENCH_ARGS = {
    "test": "--worlds 1 --frames 2 --resolution 64x36 --spp 1".split(),
    "paper": "--worlds 2 --frames 3".split(),
}
"""``bench_families``' arguments per setting (``paper``: 2 worlds of each scenario at 1280x720, 3 frames)."""


def run_family_bench(out: Path, setting: str) -> str:
    """What the rich worlds' families cost a pair and a scene load; ``bench_families.json`` (it prints)."""
    from polarwater_experiments.bench_families import main

    with _same_variant():
        main([*FAMILY_BENCH_ARGS[setting], "--out", str(ensure_folder(out) / "bench_families.json")])
    return ""


SKY_BENCH_ARGS = {"test": ["--spp", "2", "--repeats", "1"], "paper": []}
"""``bench_sky``'s arguments per setting (``paper``: its defaults)."""


def run_sky_bench(out: Path, setting: str) -> str:
    """The sky emitter benchmark; its figures in ``bench_sky.json``."""
    from polarwater_experiments.bench_sky import main

    with _same_variant():
        figures = main(list(SKY_BENCH_ARGS[setting]))
    write_json(ensure_folder(out) / "bench_sky.json", figures)
    return ""


def run_temporal(
    out: Path, setting: str, data: list[Path] | None = None, seq: str | None = None, seeds: int | None = None
) -> str:
    """The temporal filter against single frames on each dataset; ``tracking.json``."""
    from polarwater_experiments.temporal_study import format_rows, run_tracking

    pairs = [(folder, first_sequence(folder, seq)) for folder in _datasets(out, setting, data)]
    rows = run_tracking(pairs, seeds or 1)
    write_json(ensure_folder(out) / "tracking.json", rows, allow_nan=True)
    return format_rows(rows)


def run_geometry(out: Path, setting: str, data: list[Path] | None = None) -> str:
    """The ground-plane error sources on each dataset; ``geometry.json``."""
    from polarwater_experiments.geometry_study import format_summary, run_geometry

    result = run_geometry(_datasets(out, setting, data))
    write_json(ensure_folder(out) / "geometry.json", result, allow_nan=True)
    return format_summary(result["summary"], "; ".join(result["datasets"]))


def run_realism(out: Path, setting: str, range_only: bool = False) -> str:
    """The realism study (``range_only``: the paper-size range curve alone)."""
    from polarwater_experiments.realism import format_realism, run_realism

    if range_only and setting != "paper":
        raise ConfigError("--range-only: the range curve alone is a paper-size run (--size paper)")
    size = "paper_range" if range_only else setting
    return format_realism(run_realism(out, _variant(), size=size, progress=_progress()))


def run_generalization(
    out: Path,
    setting: str,
    scenario: str | None = None,
    data: list[Path] | None = None,
    no_stretch: bool = False,
    worlds: int | None = None,
) -> str:
    """The generalization study on ``scenario``'s worlds (``data``: a rendered set, its first ``worlds``)."""
    from polarwater_experiments.generalization import findings, format_generalization, run_generalization

    folder = one_folder(data, "generalization")
    result = run_generalization(
        out,
        _variant(),
        size=setting,
        scenario=scenario or "on_road",
        data=folder,
        worlds=worlds,
        stretch=not no_stretch,
    )
    return format_generalization(result) + "".join(f"\nfinding: {line}" for line in findings(result))


def run_rig_comparison(out: Path, setting: str) -> str:
    """The films rig against the DoFP rig."""
    from polarwater_experiments.rig_comparison import format_rig_comparison, run_rig_comparison

    return format_rig_comparison(run_rig_comparison(out, _variant(), size=setting, progress=_progress()))


def run_image_statistics(out: Path, setting: str, data: list[Path] | None = None) -> str:
    """Image statistics of each dataset against natural images."""
    from polarwater_detector.fileio import write_text
    from polarwater_experiments import image_statistics

    datasets = {folder.name: folder for folder in _datasets(out, setting, data)}
    result = image_statistics.run(datasets)
    folder = ensure_folder(out)
    write_json(folder / "image_statistics.json", result)
    write_text(folder / "image_statistics.md", image_statistics.markdown(result))
    return image_statistics.markdown(result)


def run_ablations(out: Path, setting: str) -> str:
    """The ablations at an ``ablations.ABLATION_PRESETS`` size."""
    from polarwater_experiments.ablations import format_ablations, run_ablations

    return format_ablations(run_ablations(out, _variant(), preset=setting, progress=_progress()))
