"""The registry of studies: every experiment, its sizes, how it runs, what it reports and what it ships.

One :class:`Study` per experiment. ``polarwater experiment NAME --size S`` runs ``STUDIES[NAME]``;
``polarwater report`` builds a section from each study's results (:attr:`Study.sections`, in the
order of :data:`STUDIES`); the ``docs/results`` copy list is the union of :attr:`Study.docs`; and
``make bench`` runs the studies marked :attr:`Study.benchmark`.

Every study speaks one size vocabulary, :data:`SIZES`: ``test`` (seconds to minutes, for the test
suite and the demo), ``reduced`` (a scaled-down run a 2-core machine finishes in hours) and
``paper`` (the paper's operating point: 1280x720 at the measured render budget). A study offers
those it has; :attr:`Study.settings` maps each onto the study's own setting (a key of its module's
presets, which keep their historical names: ``quick``, ``full``, ``full_resolution``, ...).

Adding a study is one module and one entry here: the module defines
``run(out, setting, **options) -> str`` (it writes its results under ``out`` and returns the lines
to print; a line starting with :data:`FAILED` is a failed check, and the command exits 1) and,
for the report, ``sections(out) -> list[Section]``; the entry names both as ``"module:function"``
strings, resolved when first called, so that the command line starts without importing Mitsuba
or any study.

>>> sorted(SIZES)
['paper', 'reduced', 'test']
>>> STUDIES["table1"].setting("reduced"), STUDIES["budget"].sizes
('full', ('test', 'paper'))
>>> STUDIES["table1"].size_from("full")  # an old name: the shared one, and that it was old
('reduced', True)
"""

from __future__ import annotations

import importlib
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from polarwater_detector.errors import ConfigError

SIZES = {
    "test": "seconds to minutes on 2 cores, 160-320 px and a few frames: the test suite and the demo",
    "reduced": "a scaled-down run (320-640 px, fewer frames or worlds): hours on a 2-core machine",
    "paper": "the paper's operating point: 1280x720 at the measured render budget",
}
"""The shared size vocabulary: name -> what it means."""

FAILED = "FAILED: "
"""How a study's printed line marks a failed check; ``polarwater experiment`` then exits 1."""

OPTIONS = {
    "data": "dataset folder(s) to measure instead of rendering one at the size",
    "seq": "the sequence of --data to use (default: its first)",
    "seeds": "training seeds (the metrics are means over them, with standard errors)",
    "scenario": "the scenario the worlds are drawn from",
    "sweep": "also render the sweep of puddles",
    "range_only": "the range curve alone (realism at --size paper)",
    "no_stretch": "leave out the held-out road stretch (one long world of its own, rendered at the size)",
    "worlds": "read only the first N worlds of --data (those a result was scored on, in a set grown since)",
    "families": "family scenarios drawing --scenario's worlds with one family changed (default: the shipped)",
    "range_data": "range scenarios' rendered worlds (polarwater render --scenario <scenario>_range, "
    "<scenario>_range_temporal): many short test worlds, one folder or more",
}
"""The options a study may take (``--data``, ``--seq``, ...), with their help."""


def resolve(target: str) -> Callable[..., Any]:
    """The function a ``"package.module:function"`` string names.

    >>> resolve("polarwater_experiments.studies:resolve") is resolve
    True
    """
    module, _, name = target.partition(":")
    return getattr(importlib.import_module(module), name)


@dataclass(frozen=True)
class Study:
    """One experiment: what it is called, the sizes it runs at, how it runs, reports and ships.

    Parameters
    ----------
    name : str
        ``polarwater experiment NAME``.
    summary : str
        One line for ``--help`` and the README.
    module : str
        The module or package that holds the study (what ``python -m`` runs, where it has a ``main``).
    settings : Mapping[str, str]
        Shared size (a key of :data:`SIZES`) -> the study's own setting.
    run : str
        ``"module:function"`` of ``run(out, setting, **options) -> str``.
    sections : str
        ``"module:function"`` of ``sections(out) -> list[Section]``, ``out`` the results folder.
    folder : str
        Where the study's results lie in a results folder (``"."``: at its top).
    docs : Mapping[str, str]
        ``docs/results`` file -> its path in a results folder.
    options : tuple[str, ...]
        The keys of :data:`OPTIONS` it takes.
    mitsuba : bool
        Whether it renders (the command line loads Mitsuba's variant first).
    benchmark : bool
        Whether ``make bench`` runs it.
    default_size : str
        The size it runs at without ``--size``; empty: its largest.
    """

    name: str
    summary: str
    module: str
    settings: Mapping[str, str]
    run: str
    sections: str
    folder: str
    docs: Mapping[str, str] = field(default_factory=dict)
    options: tuple[str, ...] = ()
    mitsuba: bool = True
    benchmark: bool = False
    default_size: str = ""

    def __post_init__(self) -> None:
        unknown = set(self.settings) - set(SIZES) or set(self.options) - set(OPTIONS)
        if self.default_size and self.default_size not in self.settings:
            unknown = {self.default_size}
        if unknown or not self.settings:
            raise ValueError(f"study {self.name}: unknown size or option {sorted(unknown)}")

    @property
    def sizes(self) -> tuple[str, ...]:
        """The shared sizes it runs at, smallest first."""
        return tuple(size for size in SIZES if size in self.settings)

    @property
    def default(self) -> str:
        """The size it runs at without ``--size``."""
        return self.default_size or self.sizes[-1]

    def setting(self, size: str) -> str:
        """The study's own setting for shared ``size``."""
        return self.settings[size]

    def size_from(self, text: str) -> tuple[str, bool]:
        """The shared size ``text`` names, and whether it was the study's old name for it.

        A name the study does not have is a one-line :class:`ConfigError` naming the valid ones.
        """
        if text in self.settings:
            return text, False
        old = [size for size, own in self.settings.items() if own == text and own not in SIZES]
        if old:
            return old[0], True
        raise ConfigError(f"--size {text}: study {self.name} has sizes {', '.join(self.sizes)}")

    def results(self, root: Path) -> Path:
        """The study's folder in results folder ``root``."""
        return root / self.folder

    def given(self, **options: Any) -> dict[str, Any]:
        """The options that are set (not None or False); refuses one the study does not take."""
        given = {key: value for key, value in options.items() if value is not None and value is not False}
        foreign = sorted(set(given) - set(self.options))
        if foreign:
            flags = ", ".join("--" + key.replace("_", "-") for key in foreign)
            raise ConfigError(f"{flags}: study {self.name} takes no such option")
        return given

    def execute(self, out: Path, size: str, **options: Any) -> str:
        """Run at shared ``size`` into ``out``; the lines to print (see :meth:`given` for ``options``)."""
        return resolve(self.run)(out, self.setting(size), **self.given(**options))

    def report(self, root: Path) -> list[Any]:
        """Its report sections from results folder ``root`` (none when it was not run)."""
        return [s for s in resolve(self.sections)(root) if s is not None]


RUNS = "polarwater_experiments.study_runs"
REPORT = "polarwater_experiments.report"
PRESET_SIZES = {"test": "quick", "reduced": "full", "paper": "paper"}
"""The sizes of :data:`polarwater_experiments.runs.PRESETS` (Table I, the range study, the datasets)."""
TEST_AND_PAPER = {"test": "test", "paper": "paper"}
"""A study whose own settings are the shared names ``test`` and ``paper``."""


def _study(name: str, summary: str, module: str, settings: Mapping[str, str], **kwargs: Any) -> Study:
    """A study whose run and sections are ``study_runs.run_<name>`` and ``report.<name>_sections``."""
    kwargs.setdefault("run", f"{RUNS}:run_{name}")
    kwargs.setdefault("sections", f"{REPORT}:{name}_sections")
    kwargs.setdefault("folder", name)
    return Study(name, summary, f"polarwater_experiments.{module}", settings, **kwargs)


_ALL = (
    _study(
        "validate",
        "the paper's energy model against Mitsuba renders (Fig. 4), optionally over a sweep of puddles",
        "validation",
        {"test": "quick", "paper": "full"},
        docs={
            "validation.json": "validate/validation.json",
            "validation_fig4.png": "validate/validation_fig4.png",
            "validation_sweep.png": "validate/validation_sweep.png",
        },
        options=("sweep",),
    ),
    _study(
        "sky",
        "the rendered sky's degree and angle of polarization against eq 1 (Fig. 2)",
        "sky_maps",
        TEST_AND_PAPER,
        docs={"sky_polarization.png": "sky/sky_polarization.png"},
    ),
    _study(
        "table1",
        "Table I on synthetic on-road and off-road sequences, without and with the azimuth feature",
        "table1",
        PRESET_SIZES,
        docs={"table1_paper.json": "table1/table1.json"},
    ),
    _study(
        "examples",
        "example frames: what the detector sees and decides, next to the truth",
        "examples",
        PRESET_SIZES,
        folder=".",
        docs={"examples.png": "examples.png"},
        options=("data", "seq"),
    ),
    _study(
        "range",
        "detection rate against distance (Fig. 9) and its stress axes",
        "range_study",
        PRESET_SIZES,
        docs={"range_paper.json": "range/range.json"},
    ),
    _study(
        "budget",
        "pixel, stereo and detector error and time against spp, raw and denoised (the render budget)",
        "render_budget",
        {"test": "quick", "paper": "full"},
        docs={"budget.json": "budget/budget.json"},
    ),
    _study(
        "denoise_quality",
        "OIDN's quality levels on the budget study's water error, with their CPU time",
        "denoise_quality",
        TEST_AND_PAPER,
        docs={"denoise_quality.json": "denoise_quality/denoise_quality.json"},
    ),
    _study(
        "detector_bench",
        "the detector's frame rate per stage on rendered sequences and, with --data, fast against exact",
        "bench_detector",
        TEST_AND_PAPER,
        docs={"bench_detector.json": "detector_bench/bench_detector.json"},
        options=("data", "seq", "seeds"),
        mitsuba=False,
        benchmark=True,
    ),
    _study(
        "dataset_bench",
        "the render pipeline's time per stereo pair, its overhead over bare renders, frames per hour",
        "bench_dataset",
        TEST_AND_PAPER,
        benchmark=True,
    ),
    _study(
        "scenario_bench",
        "frames per hour of a scenario's drawn worlds (the benchmark set's command), local and Ray",
        "bench_scenario",
        TEST_AND_PAPER,
        benchmark=True,
    ),
    _study(
        "family_bench",
        "what the rich worlds' families cost a 1280x720 pair and a scene load, against their base scenarios",
        "bench_families",
        TEST_AND_PAPER,
        benchmark=True,
    ),
    _study(
        "sky_bench",
        "the polarized sky emitter's render time against a constant emitter",
        "bench_sky",
        TEST_AND_PAPER,
        benchmark=True,
    ),
    _study(
        "temporal",
        "the temporal filter against single frames: precision gain, recall loss, homographies",
        "temporal_study",
        PRESET_SIZES,
        docs={"tracking_table1.json": "temporal/tracking.json"},
        options=("data", "seq", "seeds"),
    ),
    _study(
        "geometry",
        "the ground-plane fit against ground truth, one error source changed at a time",
        "geometry_study",
        PRESET_SIZES,
        docs={"geometry_table1.json": "geometry/geometry.json"},
        options=("data",),
    ),
    _study(
        "realism",
        "how Table I and the range curve move with the sky, polarization pattern, film frame and world",
        "realism",
        {"test": "quick", "reduced": "reduced", "paper": "paper"},
        docs={"realism.json": "realism/realism.json"},
        options=("range_only",),
    ),
    _study(
        "generalization",
        "the detector on worlds it has not seen (held out by world), the range across worlds, the card",
        "generalization",
        {"test": "quick", "reduced": "reduced", "paper": "paper"},
        docs={
            "generalization.json": "generalization/generalization.json",
            "dataset_card.png": "generalization/dataset_card.png",
            "generalization_off_road.json": "generalization_off_road/generalization.json",
            "dataset_card_off_road.png": "generalization_off_road/dataset_card.png",
            "generalization_paper.json": "generalization_paper/generalization.json",
            "dataset_card_paper.png": "generalization_paper/dataset_card.png",
        },
        options=("scenario", "data", "no_stretch", "worlds"),
        default_size="reduced",
    ),
    _study(
        "error_anatomy",
        "where a held-out model's F1 goes: ranking against threshold, the surfaces and distances of its "
        "false positives, the features that move between worlds",
        "error_anatomy",
        {"test": "test", "reduced": "reduced", "paper": "paper"},
        run="polarwater_experiments.error_anatomy:run",
        sections="polarwater_experiments.error_anatomy:sections",
        docs={
            "error_anatomy.json": "error_anatomy/error_anatomy.json",
            "error_anatomy.png": "error_anatomy/error_anatomy.png",
        },
        options=("scenario", "data", "worlds"),
        default_size="reduced",
    ),
    _study(
        "family_ablation",
        "one family at a time (cloudy skies; the rich families), held out by world: the same test worlds "
        "with and without it, three feature sets",
        "family_ablation",
        {"test": "test", "reduced": "reduced", "paper": "paper"},
        run="polarwater_experiments.family_ablation:run",
        sections="polarwater_experiments.family_ablation:sections",
        docs={
            "family_ablation.json": "family_ablation/family_ablation.json",
            "family_ablation.png": "family_ablation/family_ablation.png",
        },
        options=("scenario", "data", "families", "worlds"),
        default_size="reduced",
    ),
    _study(
        "range_worlds",
        "the range across many short test worlds (a range scenario's), held out by world, against the "
        "benchmark set's test worlds",
        "range_worlds",
        {"test": "test", "reduced": "reduced", "paper": "paper"},
        run="polarwater_experiments.range_worlds:run",
        sections="polarwater_experiments.range_worlds:sections",
        docs={
            "range_worlds.json": "range_worlds/range_worlds.json",
            "range_worlds.png": "range_worlds/range_worlds.png",
        },
        options=("scenario", "data", "range_data", "worlds", "seeds"),
        default_size="reduced",
    ),
    _study(
        "rig_comparison",
        "the paper's films rig against a DoFP rig on the same renders",
        "rig_comparison",
        {"test": "quick", "reduced": "reduced"},
        docs={
            "rig_comparison.json": "rig_comparison/rig_comparison.json",
            "dofp_views.png": "rig_comparison/dofp_views.png",
        },
    ),
    _study(
        "image_statistics",
        "power-spectrum slope and gradient kurtosis of the rendered images against natural images",
        "image_statistics",
        PRESET_SIZES,
        docs={"image_statistics.json": "image_statistics/image_statistics.json"},
        options=("data",),
    ),
    _study(
        "surface_classes",
        "DoLP, value and right/left contrast of each surface class (water, glass, paint, foliage, ...), "
        "today's worlds beside the cloudy and the rich ones",
        "surface_classes",
        {"test": "test", "reduced": "reduced", "paper": "paper"},
        run="polarwater_experiments.surface_classes:run",
        sections="polarwater_experiments.surface_classes:sections",
        docs={
            "surface_classes.json": "surface_classes/surface_classes.json",
            "surface_classes.png": "surface_classes/surface_classes.png",
        },
        default_size="reduced",
    ),
    _study(
        "gallery",
        "frames of the rich and cloudy scenarios: left, right, DoLP and the water mask, one world a row",
        "gallery",
        {"test": "test", "reduced": "reduced", "paper": "paper"},
        run="polarwater_experiments.gallery:run",
        docs={
            "gallery.json": "gallery/gallery.json",
            "gallery_on_road_rich.png": "gallery/gallery_on_road_rich.png",
            "gallery_off_road_rich.png": "gallery/gallery_off_road_rich.png",
            "gallery_on_road_cloudy.png": "gallery/gallery_on_road_cloudy.png",
        },
        default_size="reduced",
    ),
    _study(
        "ablations",
        "the on-road scene with one thing changed, scored with three feature sets",
        "ablations",
        {"test": "quick", "reduced": "full", "paper": "full_resolution"},
        docs={"ablations_1280x720.json": "ablations/ablations.json"},
    ),
)
STUDIES: dict[str, Study] = {study.name: study for study in _ALL}
"""Every study by name, in the report's reading order."""


def docs_results() -> dict[str, str]:
    """Every study's ``docs/results`` file -> its path in a results folder."""
    return {source: target for study in STUDIES.values() for source, target in study.docs.items()}


def benchmarks() -> list[Study]:
    """The studies ``make bench`` runs."""
    return [study for study in STUDIES.values() if study.benchmark]


def markdown_table() -> str:
    """The README's table of studies: name, sizes (default in bold), options, what it measures, docs files."""
    lines = ["| study | sizes | options | what it measures | `docs/results` |", "| --- " * 5 + "|"]
    for study in STUDIES.values():
        sizes = ", ".join(f"**{s}**" if s == study.default else s for s in study.sizes)
        options = " ".join(f"`--{key.replace('_', '-')}`" for key in study.options) or "-"
        docs = ", ".join(f"`{name}`" for name in study.docs) or "-"
        bench = " (`make bench`)" if study.benchmark else ""
        lines.append(f"| `{study.name}` | {sizes} | {options} | {study.summary}{bench} | {docs} |")
    return "\n".join(lines)
