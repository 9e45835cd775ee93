"""``polarwater report DIR``: one self-contained HTML page and a Markdown summary.

It collects whatever the studies of :data:`~polarwater_experiments.studies.STUDIES` left in
``DIR`` (each in its folder: ``validate/``, ``sky/``, ``table1/``, ...; each study names the
function that builds its sections) and ``run.json`` (configuration, software versions, timings).
Each section opens with its verdict in one sentence, generated from its numbers, and its figure.
Missing parts are listed as not run, never invented.

Every table is a :class:`~polarwater_experiments.tables.Table` built from the JSON numbers
(:mod:`polarwater_experiments.report_tables`), every verdict a sentence generated from them
(:mod:`polarwater_experiments.report_verdicts`),
with a caption and units, written as an HTML table and as a Markdown pipe table; every
figure has a caption that says what to look at.
"""

from __future__ import annotations

import base64
import dataclasses
import functools
import html
import logging
import os
import stat
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from polarwater_detector.errors import DataError, MissingFileError, PolarwaterError
from polarwater_detector.fileio import read_json, write_text
from polarwater_experiments import image_statistics
from polarwater_experiments.figures import plot_range, plot_validation
from polarwater_experiments.report_tables import (
    ablation_table,
    claims_table,
    denoise_table,
    figures_table,
    geometry_table,
    range_tables,
    realism_tables,
    run_tables,
    sweep_table,
    table1_tables,
)
from polarwater_experiments.report_verdicts import (
    denoise_summary,
    detector_bench_summary,
    geometry_summary,
    headline,
    image_statistics_summary,
    range_summary,
    realism_summary,
    sweep_summary,
    table1_summary,
    tracking_summary,
    validation_summary,
)
from polarwater_experiments.studies import STUDIES, docs_results
from polarwater_experiments.tables import Table

logger = logging.getLogger(__name__)


def _from_file(path: Path, what: str, build: Callable[[Any], Section | None]) -> Section | None:
    """Build a report section from a results JSON, or None when the file is absent.

    A file that is not JSON, or lacks what the section needs, is a one-line
    :class:`~polarwater_detector.errors.DataError` naming the file (and the missing key).
    """
    if not path.is_file():
        return None
    data = read_json(path, what)
    try:
        return build(data)
    except (KeyError, TypeError, IndexError, AttributeError, ValueError) as exc:
        if isinstance(exc, PolarwaterError):
            raise
        detail = f"no key {exc}" if isinstance(exc, KeyError) else f"{type(exc).__name__}: {exc}"
        raise DataError(f"{path}: not a {what} as polarwater writes it ({detail})") from exc


def _image(path: Path, alt: str) -> str:
    data = base64.b64encode(path.read_bytes()).decode()
    return f'<img src="data:image/png;base64,{data}" alt="{html.escape(alt)}">'


SWEEP_CAPTION = (
    "Relative error of each model against the render, against the reflection angle θ, one pair of "
    "panels per puddle: the printed model (left, its own scale) and the refined adding-doubling model "
    "(right, ±12 %). Colour: source (green unpolarized, blue 80 % ⊥, red 80 % ∥); solid E⊥, dashed "
    "E∥; grey band: the ±5 % target. Look at whether the refined curves stay inside the band."
)


def _sweep_section(sweep: dict[str, Any], out: Path) -> Section:
    return Section(
        "Energy model over a sweep of puddles",
        _findings_text(sweep["findings"]),
        tables=(sweep_table(sweep),),
        figures=(Figure(out / "validate" / "validation_sweep.png", SWEEP_CAPTION),),
        summary=sweep_summary(sweep),
    )


@dataclass(frozen=True)
class Figure:
    """A PNG of the results folder and its caption."""

    path: Path
    caption: str


@dataclass(frozen=True)
class Section:
    """One part of the report: its verdict in one sentence, figures, text (``- `` lines: a list), tables.

    The page shows them in that order: the summary and the figure first, the details after.
    """

    title: str
    text: str = ""
    tables: tuple[Table, ...] = ()
    figures: tuple[Figure, ...] = field(default=())
    summary: str = ""
    study: str = ""  # the registry's name of the study it reports, set by :func:`sections`


FIG4_CAPTION = (
    "Reflected energy against the reflection angle θ for four sources, relative to the source. "
    "Solid lines: the paper's model with measured μ; dashed: the refined adding-doubling model; "
    "points: the Mitsuba render with 3-standard-error bars; blue ⊥, red ∥. Look at how far the "
    "points sit from each line near normal incidence, and at where the ⊥ and ∥ curves separate "
    "toward grazing angles."
)
SKY_CAPTION = (
    "The rendered rayleigh_sky seen from below, {top} up and {left} on the left (the letters mark "
    "the compass points). Left: degree of linear polarization; right: angle of polarization on a "
    "cyclic colour map. Look for the unpolarized spot at the sun, the band of strongest "
    "polarization 90° away from it (eq 1), and the angle turning around the sun."
)
COMPASS_NAMES = {"N": "north", "E": "east", "S": "south", "W": "west"}


def sky_caption() -> str:
    """:data:`SKY_CAPTION` with the orientation of the camera that renders the sky maps."""
    from polarwater_experiments.sky_maps import compass_labels, sky_camera

    labels = compass_labels(sky_camera())
    return SKY_CAPTION.format(top=COMPASS_NAMES[labels["top"]], left=COMPASS_NAMES[labels["left"]])


EXAMPLES_CAPTION = (
    "One test frame per row. Columns: the left image; the log10 likelihood ratio of water against "
    "ground (red water, blue ground); the predicted water mask; the ground-truth mask; the degree "
    "of linear polarization of the left view. Look at whether the red areas and the predicted "
    "mask cover the true puddles, and where they mark water that is not there. A frame whose "
    "ground fit failed is not classified: its panels say why."
)
RANGE_CAPTION = (
    "Detection rate (detected / ground-truth water pixels) against distance, on a log axis. "
    "Left: our base condition with the paper's curves (dashed); then one stress axis per panel "
    "(puddle diameter, sun zenith, polarizer efficiency, where run), each with the base condition; "
    "dotted squares: the temporal filter. Look at the distance where each curve drops below one "
    "half, at which stress moves it, and at what the temporal filter does to the far bins."
)


def _validation_section(report: dict[str, Any], out: Path) -> Section:
    return Section(
        "Energy model against the render (Fig. 4)",
        _findings_text(report["findings"]),
        tables=(claims_table(report),),
        figures=(Figure(plot_validation(report, out / "validate" / "validation_fig4.png"), FIG4_CAPTION),),
        summary=validation_summary(report),
    )


CARD_CAPTION = (
    "The dataset card: the distributions of the worlds the generalization study drew (puddles in view, "
    "sun, sky, water per frame, and the DoLP of water and road). Look at whether the puddle distances "
    "reach the far bins and where the water and road DoLP overlap: there the detector has to work."
)


IMAGE_STATISTICS_TEXT = (
    "Natural images have a power spectrum falling as 1/f^1.88 (s.d. 0.43) and heavy-tailed gradients. "
    "An alpha above that range means too little fine detail; "
    "`python -m polarwater_experiments.image_statistics NAME=FOLDER ... --out DIR` measures a dataset."
)


def _one_file(relative: str, what: str, build: Callable[[Any], Section | None]) -> Callable[[Path], list]:
    """A study's ``sections(out)`` that builds one section from one results file (:func:`_from_file`)."""
    return lambda out: [_from_file(out / relative, what, build)]


def _findings_text(lines: list[str]) -> str:
    return "\n".join(f"- {line}" for line in lines)


@dataclass(frozen=True)
class StudyPage:
    """How a study's one JSON result becomes its report section: the verdict first, the figure, the tables.

    ``stem`` names both the folder and the files (``<stem>/<stem>.json``, ``<stem>/<stem>.png``).
    """

    stem: str
    title: str
    what: str
    findings: Callable[[Any], list[str]]
    tables: Callable[[Any], tuple[Table, ...]]
    plot: Callable[[Any, Path], Path]
    caption: str

    def sections(self, out: Path) -> list[Section | None]:
        """The section from ``out/<stem>/<stem>.json`` (none when the study was not run)."""
        folder = out / self.stem

        def build(result: Any) -> Section:
            figure = self.plot(result, folder / f"{self.stem}.png")
            lines = self.findings(result)
            return Section(
                self.title,
                _findings_text(lines),
                tables=self.tables(result),
                figures=(Figure(figure, self.caption),),
                summary=lines[0] if lines else "",
            )

        return [_from_file(folder / f"{self.stem}.json", self.what, build)]


def validate_sections(out: Path) -> list[Section | None]:
    """The energy model against the render (Fig. 4) and, where run, over the sweep of puddles."""
    path = out / "validate" / "validation.json"
    return [
        _from_file(path, "validation report", lambda v: _validation_section(v, out)),
        _from_file(
            path, "validation report", lambda v: _sweep_section(v["sweep"], out) if "sweep" in v else None
        ),
    ]


def sky_sections(out: Path) -> list[Section | None]:
    """The rendered sky's DoP and AoP maps (Fig. 2), where drawn."""
    sky = out / "sky" / "sky_polarization.png"
    return [
        Section("Sky polarization (Fig. 2)", figures=(Figure(sky, sky_caption()),)) if sky.is_file() else None
    ]


table1_sections = _one_file(
    "table1/table1.json",
    "Table I result",
    lambda t: Section("Table I", tables=table1_tables(t), summary=table1_summary(t)),
)
"""Table I and the ground-truth check of the fitted geometry."""


def gallery_sections(out: Path) -> list[Section | None]:
    """The rich and cloudy scenarios' gallery, one figure per scenario, captioned from ``gallery.json``."""
    from polarwater_experiments.gallery import SCENARIOS, figure_caption

    def build(record: dict[str, Any]) -> Section:
        order = sorted(
            record, key=lambda name: (SCENARIOS.index(name) if name in SCENARIOS else len(SCENARIOS), name)
        )
        figures = tuple(
            Figure(out / "gallery" / record[name]["figure"], figure_caption(name, record[name]))
            for name in order
            if (out / "gallery" / record[name]["figure"]).is_file()
        )
        return Section("Gallery of the rich and cloudy scenarios", figures=figures)

    return [_from_file(out / "gallery" / "gallery.json", "gallery record", build)]


def examples_sections(out: Path) -> list[Section | None]:
    """The example frames, where drawn."""
    examples = out / "examples.png"
    return [
        Section("Example frames", figures=(Figure(examples, EXAMPLES_CAPTION),))
        if examples.is_file()
        else None
    ]


def range_sections(out: Path) -> list[Section | None]:
    """The detection range (Fig. 9) and its stress axes; the figure is drawn from the JSON."""

    def build(ranges: dict[str, Any]) -> Section:
        tables = range_tables(ranges)
        figure = plot_range(ranges, out / "range" / "range.png")
        return Section(
            "Detection range (Fig. 9) and stress test",
            tables=tables,
            figures=(Figure(figure, RANGE_CAPTION),),
            summary=range_summary(ranges),
        )

    return [_from_file(out / "range" / "range.json", "range study result", build)]


def budget_sections(out: Path) -> list[Section | None]:
    """The render budget: error, stereo, detector and time against spp."""

    def build(result: dict[str, Any]) -> Section:
        from polarwater_experiments.render_budget.presentation import (
            BUDGET_CAPTION,
            budget_summary,
            budget_tables,
            plot_budget,
        )

        figure = plot_budget(result, out / "budget" / "budget.png")
        choice = result["choice"]
        verdict = (
            f"The rule chooses {choice['variant']}."
            if choice["variant"]
            else f"No variant passes: {choice.get('why')}."
        )
        return Section(
            "Render budget: error, stereo, detector and time against spp",
            budget_summary(result),
            tables=budget_tables(result),
            figures=(Figure(figure, BUDGET_CAPTION),),
            summary=verdict,
        )

    return [_from_file(out / "budget" / "budget.json", "budget result", build)]


denoise_quality_sections = _one_file(
    "denoise_quality/denoise_quality.json",
    "denoise quality result",
    lambda r: Section("Denoiser quality levels", tables=(denoise_table(r),), summary=denoise_summary(r)),
)
"""OIDN's quality levels on the budget's water error, with their CPU cost."""


def detector_bench_sections(out: Path) -> list[Section | None]:
    """The detector's frame rate and accuracy per setting."""

    def build(result: dict[str, Any]) -> Section:
        from polarwater_experiments.bench_detector import BENCH_CAPTION, bench_tables, plot_bench

        figure = plot_bench(result, out / "detector_bench" / "bench_detector.png")
        return Section(
            "Detector speed and accuracy at 1280x720",
            tables=bench_tables(result),
            figures=(Figure(figure, BENCH_CAPTION),),
            summary=detector_bench_summary(result),
        )

    return [_from_file(out / "detector_bench" / "bench_detector.json", "detector bench", build)]


dataset_bench_sections = _one_file(
    "dataset_bench/bench_dataset.json",
    "dataset benchmark",
    lambda r: Section("Render pipeline benchmark", tables=(figures_table("Render pipeline benchmark", r),)),
)
"""The render pipeline's figures, where the benchmark ran."""


scenario_bench_sections = _one_file(
    "scenario_bench/bench_scenario.json",
    "scenario benchmark",
    lambda r: Section("Scenario render benchmark", tables=(figures_table("Scenario render benchmark", r),)),
)
"""Frames per hour of a scenario's worlds, local and Ray, where the benchmark ran."""


def _family_bench_section(result: dict[str, Any]) -> Section:
    from polarwater_experiments.bench_families import cost_table, summary_lines

    return Section(
        "Family cost benchmark", _findings_text(summary_lines(result)), tables=(cost_table(result),)
    )


family_bench_sections = _one_file(
    "family_bench/bench_families.json", "family benchmark", _family_bench_section
)
"""What the rich worlds' families cost a pair and a scene load, where the benchmark ran."""


sky_bench_sections = _one_file(
    "sky_bench/bench_sky.json",
    "sky benchmark",
    lambda r: Section("Sky emitter benchmark", tables=(figures_table("Sky emitter benchmark", r),)),
)
"""The sky emitter's figures, where the benchmark ran."""


def temporal_sections(out: Path) -> list[Section | None]:
    """The temporal filter against single frames."""

    def build(rows: dict[str, Any]) -> Section:
        from polarwater_experiments.temporal_study import tracking_table

        return Section(
            "Tracking: the temporal filter against single frames",
            tables=(tracking_table(rows),),
            summary=tracking_summary(rows),
        )

    return [_from_file(out / "temporal" / "tracking.json", "tracking study", build)]


geometry_sections = _one_file(
    "geometry/geometry.json",
    "geometry study",
    lambda r: Section(
        "Ground-plane geometry against ground truth", tables=(geometry_table(r),), summary=geometry_summary(r)
    ),
)
"""The ground-plane fit against ground truth, one error source at a time."""


def realism_sections(out: Path) -> list[Section | None]:
    """How Table I and the range curve move with the world."""
    from polarwater_experiments.realism import findings

    return [
        _from_file(
            out / "realism" / "realism.json",
            "realism study result",
            lambda r: Section(
                "Realism: sky, polarization pattern, film frame and random world",
                _findings_text(findings(r["table1"], r["range"])),
                tables=realism_tables(r),
                summary=realism_summary(r),
            ),
        )
    ]


GENERALIZATION_FOLDERS = ("generalization", "generalization_off_road", "generalization_paper")
"""The results folders of the generalization study: one per scenario at the reduced size (on_road
first), then the benchmark set's worlds at 1280x720."""


def generalization_sections(out: Path) -> list[Section | None]:
    """The generalization study, one section per scenario's results folder."""

    def build(result: dict[str, Any], folder: str) -> Section:
        from polarwater_experiments.generalization import (
            CURVE_CAPTION,
            RANGE_CAPTION,
            data_notes,
            findings,
            generalization_tables,
            plot_generalization_range,
            plot_training_curve,
        )

        figure = plot_generalization_range(result, out / folder / "generalization_range.png")
        curve = plot_training_curve(result, out / folder / "training_curve.png")
        card = out / folder / "dataset_card.png"
        summary, lines = headline(findings(result), "with azimuth: held-out f1")
        return Section(
            f"Generalization ({result['scenario']}, {result['size']['width']}x{result['size']['height']}): "
            "held-out worlds, the range across worlds, and the dataset card",
            _findings_text([*data_notes(result), *lines]),
            tables=generalization_tables(result),
            figures=(
                Figure(figure, RANGE_CAPTION),
                *(() if curve is None else (Figure(curve, CURVE_CAPTION),)),
                Figure(card, CARD_CAPTION),
            ),
            summary=summary,
        )

    return [
        _from_file(
            out / folder / "generalization.json",
            "generalization result",
            functools.partial(build, folder=folder),
        )
        for folder in GENERALIZATION_FOLDERS
    ]


def rig_comparison_sections(out: Path) -> list[Section | None]:
    """The films rig against the DoFP rig."""

    def build(result: dict[str, Any]) -> Section:
        from polarwater_experiments.rig_comparison import (
            RIG_CAPTION,
            VIEWS_CAPTION,
            findings,
            plot_rig_comparison,
            rig_tables,
        )

        figure = plot_rig_comparison(result, out / "rig_comparison" / "rig_comparison.png")
        views = out / "rig_comparison" / "dofp_views.png"
        summary, lines = headline(findings(result), "DoFP (datasheet")
        return Section(
            "Rig comparison: the paper's films against a DoFP camera on the same worlds",
            _findings_text(lines),
            tables=rig_tables(result),
            figures=(Figure(views, VIEWS_CAPTION), Figure(figure, RIG_CAPTION)),
            summary=summary,
        )

    return [_from_file(out / "rig_comparison" / "rig_comparison.json", "rig comparison result", build)]


image_statistics_sections = _one_file(
    "image_statistics/image_statistics.json",
    "image statistics",
    lambda r: Section(
        "Image statistics against natural images",
        IMAGE_STATISTICS_TEXT,
        tables=(image_statistics.statistics_table(r),),
        summary=image_statistics_summary(r),
    ),
)
"""The rendered images' statistics against natural images."""


def ablations_sections(out: Path) -> list[Section | None]:
    """The ablations: one thing changed at a time."""

    def build(ablations: dict[str, Any]) -> Section:
        summary, lines = headline(ablations["findings"], "adding confusers changes with_azimuth f1")
        return Section(
            "Ablations",
            _findings_text(lines),
            tables=(ablation_table(ablations),),
            summary=summary,
        )

    return [_from_file(out / "ablations" / "ablations.json", "ablation result", build)]


CORE_STUDIES = ("validate", "table1", "range", "ablations")
"""The studies the report names as not run when their results are absent."""

RUN_RECORD = {"run.json": "run.json"}
"""The run record (configuration, versions, timings) that ``polarwater demo`` writes: no study's."""


def sections(out: Path) -> list[Section]:
    """Every part present in ``out``: each study's (the registry's order), then the run record."""
    parts = [
        dataclasses.replace(section, study=study.name)
        for study in STUDIES.values()
        for section in study.report(out)
    ]
    run = _from_file(
        out / "run.json",
        "run record",
        lambda r: Section("Run configuration, versions and timings", tables=run_tables(r)),
    )
    return parts + ([run] if run is not None else [])


def _text_html(text: str) -> str:
    """Paragraphs, with consecutive ``- `` lines as one bulleted list."""
    blocks: list[str] = []
    items: list[str] = []
    for line in text.splitlines():
        if line.startswith("- "):
            items.append(f"<li>{html.escape(line[2:])}</li>")
            continue
        if items:
            blocks.append(f"<ul>{''.join(items)}</ul>")
            items = []
        if line.strip():
            blocks.append(f"<p>{html.escape(line)}</p>")
    if items:
        blocks.append(f"<ul>{''.join(items)}</ul>")
    return "".join(blocks)


STYLE = """
body{font-family:system-ui,sans-serif;max-width:1200px;margin:auto;padding:0 16px;line-height:1.4;color:#222}
h2{border-bottom:1px solid #ccc;padding-bottom:4px;margin-top:2em}
li,p{overflow-wrap:anywhere}
table{border-collapse:collapse;margin:1em 0;font-size:14px}
caption{caption-side:top;text-align:left;font-weight:600;padding:4px 0;max-width:1150px}
th,td{border:1px solid #ccc;padding:3px 8px;vertical-align:top}
th{background:#f0f0f0}
td.num{text-align:right;font-variant-numeric:tabular-nums;white-space:nowrap}
th.num{text-align:right}
td{overflow-wrap:break-word}
tbody tr:nth-child(even){background:#fafafa}
p.note{font-size:13px;color:#555}
p.summary{font-size:17px;font-weight:600}
figure{margin:1em 0}
figure img{max-width:100%;height:auto;display:block}
figcaption{font-size:14px;color:#333;margin-top:4px}
"""


def _section_html(section: Section) -> str:
    study = f' data-study="{html.escape(section.study)}"' if section.study else ""
    parts = [f"<section{study}><h2>{html.escape(section.title)}</h2>"]
    if section.summary:
        parts.append(f"<p class=summary>{html.escape(section.summary)}</p>")
    parts += [
        f"<figure>{_image(f.path, f.caption)}<figcaption>{html.escape(f.caption)}</figcaption></figure>"
        for f in section.figures
        if f.path.is_file()
    ]
    parts.append(_text_html(section.text))
    parts += [table.to_html() for table in section.tables]
    return "".join(parts) + "</section>"


def _section_markdown(section: Section, out: Path) -> list[str]:
    lines = [f"## {section.title}", ""]
    if section.summary:
        lines += [f"**{section.summary}**", ""]
    for f in section.figures:
        if f.path.is_file():
            lines += [f"![{section.title}]({f.path.relative_to(out)})", "", f"*{f.caption}*", ""]
    if section.text:
        lines += [section.text, ""]
    for table in section.tables:
        lines += [table.to_markdown(), ""]
    return lines


DOCS_RESULTS = {**docs_results(), **RUN_RECORD}
"""``docs/results`` file -> where ``polarwater report`` looks for it in a results folder (the registry's)."""


def results_folder_from_docs(docs: str | Path, out: str | Path) -> Path:
    """Lay the files of ``docs/results`` (:data:`DOCS_RESULTS`, those present) out as a results folder."""
    import shutil

    docs, out = Path(docs), Path(out)
    for source, target in DOCS_RESULTS.items():
        if (docs / source).is_file():
            (out / target).parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(docs / source, out / target)
    return out


def embeddable(path: Path, root: Path) -> bool:
    """Whether the report may embed ``path``: a regular file, not a link, inside the results folder.

    A figure that is a symbolic link, or that lies outside ``root`` once its folders' links are
    followed, is skipped with a warning naming it: a shared report must not carry a file from
    elsewhere. An absent figure is skipped without a word (that part was not run).

    Parameters
    ----------
    path : pathlib.Path
        The figure.
    root : pathlib.Path
        The results folder.
    """
    try:
        mode = os.lstat(path).st_mode
    except OSError:
        return False
    if not stat.S_ISREG(mode):
        kind = "a symbolic link" if stat.S_ISLNK(mode) else "not a regular file"
        logger.warning("%s: not embedded in the report, it is %s (only regular files are)", path, kind)
        return False
    if not path.resolve().is_relative_to(root.resolve()):
        logger.warning("%s: not embedded in the report, it lies outside the results folder %s", path, root)
        return False
    return True


def _own_figures(section: Section, root: Path) -> Section:
    """``section`` with only the figures :func:`embeddable` allows."""
    figures = tuple(figure for figure in section.figures if embeddable(figure.path, root))
    return dataclasses.replace(section, figures=figures)


def write_report(out: str | Path) -> tuple[Path, Path]:
    """Write ``report.html`` and ``report.md`` in ``out``; returns their paths."""
    out = Path(out)
    if not out.is_dir():
        raise MissingFileError(f"no such results folder: {out}")
    parts = [_own_figures(section, out) for section in sections(out)]
    if not parts:
        raise DataError(f"{out} holds no experiment results (validate/, table1/, range/, ablations/)")
    missing = [name for name in CORE_STUDIES if not STUDIES[name].report(out)]
    body = [_section_html(section) for section in parts]
    md = ["# polarwater report", ""]
    for section in parts:
        md += _section_markdown(section, out)
    if missing:
        body.append(f"<p>Not run: {', '.join(missing)}</p>")
        md.append(f"Not run: {', '.join(missing)}")
    page = (
        "<!doctype html><html lang=en><head><meta charset='utf-8'>"
        "<meta name=viewport content='width=device-width, initial-scale=1'><title>polarwater report</title>"
        f"<style>{STYLE}</style></head><body><h1>polarwater report</h1>" + "".join(body) + "</body></html>"
    )
    write_text(out / "report.html", encodable(page, out))
    write_text(out / "report.md", encodable("\n".join(md) + "\n", out))
    return out / "report.html", out / "report.md"


def encodable(text: str, out: Path) -> str:
    r"""Return ``text`` as UTF-8 can hold it, a lone surrogate escape as its ``\u`` escape.

    A results JSON may hold ``"\ud800"`` (valid JSON, not encodable text); it is written
    escaped, with a warning, rather than ending the report in a traceback.

    >>> encodable("ok \ud800", Path("results"))
    'ok \\ud800'
    """
    try:
        text.encode("utf-8")
    except UnicodeEncodeError as exc:
        logger.warning(
            "%s: the results hold a character UTF-8 cannot encode (%r, a lone surrogate escape); "
            "written as its \\u escape",
            out,
            exc.object[exc.start : exc.end],
        )
        return text.encode("utf-8", "backslashreplace").decode("utf-8")
    return text
