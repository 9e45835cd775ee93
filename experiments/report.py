"""``polarwater report DIR``: one self-contained HTML page and a Markdown summary.

It collects whatever the experiments left in ``DIR``: ``validate/``,
``sky/``, ``table1/``, ``range/``, ``budget/``, ``ablations/``, ``examples.png`` and
``run.json`` (configuration, software versions, timings). Missing parts are
listed as not run, never invented.

Every table is a :class:`~polarwater_experiments.tables.Table` built from the JSON numbers,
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
from polarwater_experiments.figures import plot_range
from polarwater_experiments.tables import Column, Table, quantity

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


def _claim_line(claim: dict[str, Any]) -> str:
    verdict = "holds" if claim["holds"] else "does not hold"
    return (
        f"- {claim['claim']} [{claim['side']}]: {verdict}; "
        f"holds at {claim['holds_at']} deg; fails at {claim['fails_at']} deg"
    )


def sweep_table(sweep: dict[str, Any]) -> Table:
    """One row per puddle: its optics, the measured mu and each model's largest error and where."""
    summary = sweep["summary"]
    worst_columns = tuple(
        c
        for label in ("printed", "refined")
        for c in (
            Column("largest error", unit="%", fmt="{:+.1f}", group=label),
            Column("source", group=label),
            Column("E", group=label),
            Column("θ", unit="deg", fmt="{:g}", group=label),
            Column("render SE", unit="%", fmt="{:.1f}", group=label),
        )
    )
    rows = []
    for i, entry in enumerate(sweep["puddles"]):
        slab = entry["slab"]
        cells: list[Any] = []
        for model in ("model", "refined"):
            w = summary[model]["per_puddle"][i]
            pol = "⊥" if w["pol"] == "perp" else "∥"
            cells += [100 * w["rel_error"], w["case"], pol, w["angle_deg"], 100 * w["render_rel_se"]]
        rows.append(
            (
                i,
                slab["optical_depth"],
                slab["albedo"],
                slab["g"],
                slab["bottom_reflectance"],
                100 * slab["depth_m"],
                slab["ior"],
                entry.get("spp", sweep["spp"]),
                entry["cases"]["unpolarized"]["mu"]["mu_total"],
                *cells,
            )
        )
    return Table(
        f"Sweep of puddles: optics, samples per pixel ({sweep.get('spp_rule', 'fixed')}), measured "
        "μ_p + μ_b (unpolarized source) and each model's largest relative error (model − render) / "
        "render over the three sources, both polarizations and every angle, with the render's "
        "standard error there.",
        (
            Column("puddle", fmt="{:d}"),
            Column("τ", fmt="{:g}"),
            Column("albedo", fmt="{:g}"),
            Column("g", fmt="{:g}"),
            Column("bottom", fmt="{:g}"),
            Column("depth", unit="cm", fmt="{:g}"),
            Column("n", fmt="{:g}"),
            Column("spp", fmt="{:d}"),
            Column("μ_p + μ_b", fmt="{:.4f}"),
            *worst_columns,
        ),
        rows,
    )


SWEEP_CAPTION = (
    "Relative error of each model against the render, against the reflection angle θ, one pair of "
    "panels per puddle: the printed model (left, its own scale) and the refined adding-doubling model "
    "(right, ±12 %). Colour: source (green unpolarized, blue 80 % ⊥, red 80 % ∥); solid E⊥, dashed "
    "E∥; grey band: the ±5 % target. Look at whether the refined curves stay inside the band."
)


def _sweep_section(sweep: dict[str, Any], out: Path) -> Section:
    passed = sum(c["passed"] for c in sweep["checks"])
    lines = [
        f"sweep {'passed' if sweep['passed'] else 'FAILED'}: {passed}/{len(sweep['checks'])} checks "
        f"({len(sweep['puddles'])} puddles x 3 sources, {len(sweep['angles_deg'])} angles)"
    ]
    lines += [f"- finding: {f}" for f in sweep["findings"]]
    return Section(
        "Energy model over a sweep of puddles",
        "\n".join(lines),
        tables=(sweep_table(sweep),),
        figures=(Figure(out / "validate" / "validation_sweep.png", SWEEP_CAPTION),),
    )


def _validation_text(report: dict[str, Any]) -> str:
    passed = sum(c["passed"] for c in report["checks"])
    lines = [
        f"validation {'passed' if report['passed'] else 'FAILED'}: {passed}/{len(report['checks'])} checks "
        f"({'quick' if report['quick'] else 'full'}, {len(report['angles_deg'])} angles)"
    ]
    lines += [_claim_line(c) for c in report["claims"]]
    lines += [f"- finding: {f}" for f in report["findings"]]
    return "\n".join(lines)


@dataclass(frozen=True)
class Figure:
    """A PNG of the results folder and its caption."""

    path: Path
    caption: str


@dataclass(frozen=True)
class Section:
    """One part of the report: text (``- `` lines become a list), tables and figures."""

    title: str
    text: str = ""
    tables: tuple[Table, ...] = ()
    figures: tuple[Figure, ...] = field(default=())


FRACTION = "fraction"
RATE = "{:.3f}"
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
        _validation_text(report),
        figures=(Figure(out / "validate" / "validation_fig4.png", FIG4_CAPTION),),
    )


def _metric_columns(metric: str) -> tuple[Column, Column]:
    return (
        Column("without ψ", unit=FRACTION, fmt=RATE, group=metric),
        Column("with ψ", unit=FRACTION, fmt=RATE, group=metric),
    )


def table1_tables(result: dict[str, Any]) -> tuple[Table, ...]:
    """Table I, ours next to the paper's, and the ground-truth check of the fitted geometry."""
    metrics = ("accuracy", "recall", "precision")
    preset = result["preset"]
    columns = (
        Column("sequence"),
        Column("source"),
        Column("train", unit="frames", fmt="{:d}"),
        Column("test", unit="frames", fmt="{:d}"),
        *(c for m in metrics for c in _metric_columns(m)),
    )
    rows = []
    for seq, row in result["rows"].items():
        ours = (row[f][m] for m in metrics for f in ("without_azimuth", "with_azimuth"))
        rows.append((seq, "ours", row["train"], row["test"], *ours))
        if all("temporal" in row[f] for f in ("without_azimuth", "with_azimuth")):
            tracked = (row[f]["temporal"][m] for m in metrics for f in ("without_azimuth", "with_azimuth"))
            rows.append((seq, "ours, temporal filter", row["train"], row["test"], *tracked))
        paper = result["paper"][seq]
        rows.append((seq, "paper", paper["train"], paper["test"], *(v for m in metrics for v in paper[m])))
    table = Table(
        f"Table I on synthetic sequences ({preset['name']} preset: {preset['width']}x{preset['height']} px, "
        f"{preset['spp']} spp) and the paper's values. Pixel fractions over the test frames, without "
        "and with the azimuth feature ψ; 'temporal filter' accumulates the evidence over the earlier "
        "frames in world-fixed ground coordinates (the paper's tracking).",
        columns,
        rows,
    )
    checks = {seq: row["with_azimuth"].get("ground_truth_check") for seq, row in result["rows"].items()}
    checks = {seq: c for seq, c in checks.items() if c}
    if not checks:
        return (table,)
    keys = sorted({k for c in checks.values() for k in c["mean_abs"]})
    gt = Table(
        "Fitted ground plane, horizon and angle maps against the generator's truth: mean absolute "
        "error over the test frames (flagged frames, without a usable ground fit, are left out).",
        (
            Column("sequence"),
            Column("test", unit="frames", fmt="{:d}"),
            Column("flagged", unit="frames", fmt="{:d}"),
            *(Column(*quantity(k), fmt="{:.2f}") for k in keys),
        ),
        [
            (seq, c["frames"], c["flagged"], *(c["mean_abs"].get(k) for k in keys))
            for seq, c in checks.items()
        ],
    )
    return table, gt


def range_tables(result: dict[str, Any]) -> tuple[Table, ...]:
    """Detection rate and ground-truth pixels per distance bin, one row per condition."""
    bins = [(b["min_m"], b["max_m"]) for b in result["results"][0]["per_distance"]]
    condition = (
        Column("varied"),
        Column("diameter", unit="m", fmt="{:g}"),
        Column("sun zenith", unit="deg", fmt="{:g}"),
        Column("polarizer efficiency", fmt="{:g}"),
    )

    def rows(key: str, temporal: bool = False) -> list[tuple[Any, ...]]:
        out = []
        for item in result["results"]:
            c = item["condition"]
            label = quantity(c["vary"])[0]
            runs = [("single frame", item["per_distance"])]
            if temporal and (item.get("temporal") or {}).get("per_distance"):
                runs.append(("temporal filter", item["temporal"]["per_distance"]))
            for name, per_distance in runs:
                values = {(b["min_m"], b["max_m"]): b[key] for b in per_distance}
                head = (label, name) if temporal else (label,)
                out.append(
                    (
                        *head,
                        c["diameter_m"],
                        c["sun_zenith_deg"],
                        c["efficiency"],
                        *(values.get(b) for b in bins),
                    )
                )
        return out

    def bin_columns(unit: str, fmt: str) -> tuple[Column, ...]:
        return tuple(Column(f"{lo:g}-{hi:g} m", unit=unit, fmt=fmt, group="distance") for lo, hi in bins)

    preset = result.get("preset", {})
    size = f" ({preset['width']}x{preset['height']} px, {preset['spp']} spp)" if preset else ""
    return (
        Table(
            f"Detection rate per distance bin{size}: detected / ground-truth water pixels "
            "(fraction); n/a where a bin holds no water. 'temporal filter' rows accumulate the "
            "evidence over the approach's earlier frames.",
            (condition[0], Column("detector"), *condition[1:], *bin_columns(FRACTION, "{:.2f}")),
            rows("detection_rate", temporal=True),
        ),
        Table(
            "Ground-truth water pixels per distance bin: how much water each rate above is measured on.",
            condition + bin_columns("px", "{:d}"),
            rows("gt_pixels"),
        ),
    )


def realism_tables(result: dict[str, Any]) -> tuple[Table, ...]:
    """The realism study: Table I cells (where run) and the range curve per (world, film)."""
    metrics = ("accuracy", "recall", "precision")
    t1 = result["table1_preset"]
    tables = []
    if t1 and result["table1"]:
        tables.append(_realism_table1(result, metrics))
    return (*tables, _realism_range(result))


def _realism_table1(result: dict[str, Any], metrics: tuple[str, ...]) -> Table:
    t1 = result["table1_preset"]
    return Table(
        f"Realism study, Table I on-road ({t1['width']}x{t1['height']} px, {t1['spp']} spp, "
        f"{result['table1_frames'][0]} train / {result['table1_frames'][1]} test frames) per world "
        "(sky model and polarization pattern, or another scene seed) and film frame"
        + _seeds_note(result)
        + ".",
        (Column("world"), Column("film"), *(c for m in metrics for c in _metric_columns(m))),
        [
            (
                *key.split("/"),
                *(row[f][m] for m in metrics for f in ("without_azimuth", "with_azimuth")),
            )
            for key, row in result["table1"].items()
        ],
    )


def _seeds_note(result: dict[str, Any]) -> str:
    seeds = result.get("seeds", 1)
    return (
        f"; means over {seeds} training seeds (their standard errors are in the findings)"
        if seeds > 1
        else ""
    )


def _realism_range(result: dict[str, Any]) -> Table:
    curves = result["range"]
    bins = [(b["min_m"], b["max_m"]) for b in next(iter(curves.values()))["per_distance"]]
    r = result["range_preset"]
    return Table(
        f"Realism study, range curve of the base condition ({r['width']}x{r['height']} px, "
        f"{r['spp']} spp, {result['range_frames']} frames): detection rate per distance bin"
        + _seeds_note(result)
        + ".",
        (
            Column("world"),
            Column("film"),
            *(Column(f"{lo:g}-{hi:g} m", unit=FRACTION, fmt="{:.2f}", group="distance") for lo, hi in bins),
        ),
        [
            (*key.split("/"), *(b["detection_rate"] for b in item["per_distance"]))
            for key, item in curves.items()
        ],
    )


def ablation_table(result: dict[str, Any]) -> Table:
    """One row per scene variant and feature set."""
    metrics = ("accuracy", "recall", "precision", "f1")
    preset = result.get("preset") or {}
    size = f" ({preset['width']}x{preset['height']} px, {preset['spp']} spp)" if preset else ""
    return Table(
        f"Ablations{size}: the on-road scene with one thing changed, scored with three feature sets. "
        "Pixel fractions over the test frames.",
        (Column("variant"), Column("features"), *(Column(m, unit=FRACTION, fmt=RATE) for m in metrics)),
        [
            (name, fs, *(m[k] for k in metrics))
            for name, row in result["rows"].items()
            for fs, m in row.items()
        ],
    )


def run_tables(run: dict[str, Any]) -> tuple[Table, ...]:
    """The command and variant, the software versions and the time of each step."""
    settings = {k: v for k, v in run.items() if not isinstance(v, dict)}
    tables = [
        Table(
            "How this report's results were made.",
            (Column("setting"), Column("value")),
            list(settings.items()),
        )
    ]
    software = run.get("software")
    if isinstance(software, dict):
        tables.append(
            Table(
                "Software versions.",
                (Column("package"), Column("version")),
                [(k, v) for k, v in software.items()],
            )
        )
    timings = run.get("timings_s")
    if isinstance(timings, dict):
        tables.append(
            Table(
                "Wall-clock time of each step.",
                (Column("step"), Column("time", unit="s", fmt="{:.1f}")),
                list(timings.items()),
            )
        )
    return tuple(tables)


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

GENERALIZATION_FOLDERS = ("generalization", "generalization_off_road")
"""The results folders of the generalization study, one per scenario (on_road first)."""


def sections(out: Path) -> list[Section]:
    """Every part present in ``out``, in reading order."""

    def range_section(ranges: dict[str, Any]) -> Section:
        tables = range_tables(ranges)
        figure = plot_range(ranges, out / "range" / "range.png")
        return Section(
            "Detection range (Fig. 9) and stress test",
            tables=tables,
            figures=(Figure(figure, RANGE_CAPTION),),
        )

    def budget_section(result: dict[str, Any]) -> Section:
        from polarwater_experiments.budget import BUDGET_CAPTION, budget_summary, budget_tables, plot_budget

        figure = plot_budget(result, out / "budget" / "budget.png")
        return Section(
            "Render budget: error, stereo, detector and time against spp",
            budget_summary(result),
            tables=budget_tables(result),
            figures=(Figure(figure, BUDGET_CAPTION),),
        )

    def detector_bench_section(result: dict[str, Any]) -> Section:
        from polarwater_experiments.bench_detector import BENCH_CAPTION, bench_tables, plot_bench

        figure = plot_bench(result, out / "detector_bench" / "bench_detector.png")
        return Section(
            "Detector speed and accuracy at 1280x720",
            tables=bench_tables(result),
            figures=(Figure(figure, BENCH_CAPTION),),
        )

    def tracking_section(rows: dict[str, Any]) -> Section:
        from polarwater_experiments.temporal_study import tracking_table

        return Section("Tracking: the temporal filter against single frames", tables=(tracking_table(rows),))

    def generalization_section(result: dict[str, Any], folder: str) -> Section:
        from polarwater_experiments.generalization import (
            RANGE_CAPTION,
            findings,
            generalization_tables,
            plot_generalization_range,
        )

        figure = plot_generalization_range(result, out / folder / "generalization_range.png")
        card = out / folder / "dataset_card.png"
        text = "\n".join(f"- {f}" for f in findings(result))
        return Section(
            f"Generalization ({result['scenario']}): held-out worlds, the range across worlds, "
            "and the dataset card",
            text,
            tables=generalization_tables(result),
            figures=(Figure(figure, RANGE_CAPTION), Figure(card, CARD_CAPTION)),
        )

    def rig_section(result: dict[str, Any]) -> Section:
        from polarwater_experiments.rig_comparison import (
            RIG_CAPTION,
            VIEWS_CAPTION,
            findings,
            plot_rig_comparison,
            rig_tables,
        )

        figure = plot_rig_comparison(result, out / "rig_comparison" / "rig_comparison.png")
        views = out / "rig_comparison" / "dofp_views.png"
        return Section(
            "Rig comparison: the paper's films against a DoFP camera on the same worlds",
            "\n".join(f"- {f}" for f in findings(result)),
            tables=rig_tables(result),
            figures=(Figure(views, VIEWS_CAPTION), Figure(figure, RIG_CAPTION)),
        )

    def ablation_section(ablations: dict[str, Any]) -> Section:
        findings = "\n".join(f"- {f}" for f in ablations["findings"])
        return Section("Ablations", findings, tables=(ablation_table(ablations),))

    sky = out / "sky" / "sky_polarization.png"
    examples = out / "examples.png"
    parts = [
        _from_file(
            out / "validate" / "validation.json",
            "validation report",
            lambda v: _validation_section(v, out),
        ),
        _from_file(
            out / "validate" / "validation.json",
            "validation report",
            lambda v: _sweep_section(v["sweep"], out) if "sweep" in v else None,
        ),
        Section("Sky polarization (Fig. 2)", figures=(Figure(sky, sky_caption()),))
        if sky.is_file()
        else None,
        _from_file(
            out / "table1" / "table1.json",
            "Table I result",
            lambda t: Section("Table I", tables=table1_tables(t)),
        ),
        Section("Example frames", figures=(Figure(examples, EXAMPLES_CAPTION),))
        if examples.is_file()
        else None,
        _from_file(out / "range" / "range.json", "range study result", range_section),
        _from_file(out / "budget" / "budget.json", "budget result", budget_section),
        _from_file(out / "detector_bench" / "bench_detector.json", "detector bench", detector_bench_section),
        _from_file(out / "temporal" / "tracking.json", "tracking study", tracking_section),
        _from_file(
            out / "realism" / "realism.json",
            "realism study result",
            lambda r: Section(
                "Realism: sky, polarization pattern, film frame and random world",
                "\n".join(f"- {f}" for f in r["findings"]),
                tables=realism_tables(r),
            ),
        ),
        *(
            _from_file(
                out / folder / "generalization.json",
                "generalization result",
                functools.partial(generalization_section, folder=folder),
            )
            for folder in GENERALIZATION_FOLDERS
        ),
        _from_file(out / "rig_comparison" / "rig_comparison.json", "rig comparison result", rig_section),
        _from_file(
            out / "image_statistics" / "image_statistics.json",
            "image statistics",
            lambda r: Section(
                "Image statistics against natural images",
                IMAGE_STATISTICS_TEXT,
                tables=(image_statistics.statistics_table(r),),
            ),
        ),
        _from_file(out / "ablations" / "ablations.json", "ablation result", ablation_section),
        _from_file(
            out / "run.json",
            "run record",
            lambda r: Section("Run configuration, versions and timings", tables=run_tables(r)),
        ),
    ]
    return [part for part in parts if part is not None]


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
figure{margin:1em 0}
figure img{max-width:100%;height:auto;display:block}
figcaption{font-size:14px;color:#333;margin-top:4px}
"""


def _section_html(section: Section) -> str:
    parts = [f"<section><h2>{html.escape(section.title)}</h2>", _text_html(section.text)]
    parts += [table.to_html() for table in section.tables]
    parts += [
        f"<figure>{_image(f.path, f.caption)}<figcaption>{html.escape(f.caption)}</figcaption></figure>"
        for f in section.figures
        if f.path.is_file()
    ]
    return "".join(parts) + "</section>"


def _section_markdown(section: Section, out: Path) -> list[str]:
    lines = [f"## {section.title}", ""]
    if section.text:
        lines += [section.text, ""]
    for table in section.tables:
        lines += [table.to_markdown(), ""]
    for f in section.figures:
        if f.path.is_file():
            lines += [f"![{section.title}]({f.path.relative_to(out)})", "", f"*{f.caption}*", ""]
    return lines


DOCS_RESULTS = {  # docs/results file -> where `polarwater report` looks for it in a results folder
    "validation.json": "validate/validation.json",
    "validation_fig4.png": "validate/validation_fig4.png",
    "validation_sweep.png": "validate/validation_sweep.png",
    "sky_polarization.png": "sky/sky_polarization.png",
    "table1_paper.json": "table1/table1.json",
    "examples.png": "examples.png",
    "range_paper.json": "range/range.json",
    "budget.json": "budget/budget.json",
    "bench_detector.json": "detector_bench/bench_detector.json",
    "tracking_table1.json": "temporal/tracking.json",
    "realism.json": "realism/realism.json",
    "ablations_1280x720.json": "ablations/ablations.json",
    "generalization.json": "generalization/generalization.json",
    "dataset_card.png": "generalization/dataset_card.png",
    "generalization_off_road.json": "generalization_off_road/generalization.json",
    "dataset_card_off_road.png": "generalization_off_road/dataset_card.png",
    "rig_comparison.json": "rig_comparison/rig_comparison.json",
    "dofp_views.png": "rig_comparison/dofp_views.png",
    "image_statistics.json": "image_statistics/image_statistics.json",
    "run.json": "run.json",
}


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
    missing = [
        name
        for name, present in (
            ("validate", "Energy model"),
            ("table1", "Table I"),
            ("range", "Detection range"),
            ("ablations", "Ablations"),
        )
        if not any(section.title.startswith(present) for section in parts)
    ]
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
