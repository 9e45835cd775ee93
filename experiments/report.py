"""``polarwater report DIR``: one self-contained HTML page and a Markdown summary.

It collects whatever the studies of :data:`~polarwater_experiments.studies.STUDIES` left in
``DIR`` (each in its folder: ``validate/``, ``sky/``, ``table1/``, ...; each study names the
function that builds its sections) and ``run.json`` (configuration, software versions, timings).
Each section opens with its verdict in one sentence, generated from its numbers, and its figure.
Missing parts are listed as not run, never invented.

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
import math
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
from polarwater_experiments.studies import STUDIES, docs_results
from polarwater_experiments.tables import Column, Table, quantity, round_to_uncertainty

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
        _findings_text(report["findings"]),
        tables=(claims_table(report),),
        figures=(Figure(plot_validation(report, out / "validate" / "validation_fig4.png"), FIG4_CAPTION),),
        summary=validation_summary(report),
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


def angle_runs(angles: list[float], grid: list[float]) -> str:
    """``angles`` as runs of neighbours on ``grid``: ``"5-60, 80, 89"``; ``"none"`` when empty.

    >>> angle_runs([5.0, 10.0, 15.0, 80.0], [5.0, 10.0, 15.0, 70.0, 80.0]), angle_runs([], [5.0])
    ('5-15, 80', 'none')
    """
    where = sorted(grid.index(a) for a in angles)
    runs: list[list[int]] = []
    for i in where:
        if runs and i == runs[-1][-1] + 1:
            runs[-1].append(i)
        else:
            runs.append([i])
    return ", ".join(f"{grid[r[0]]:g}" + (f"-{grid[r[-1]]:g}" if len(r) > 1 else "") for r in runs) or "none"


def claims_table(report: dict[str, Any]) -> Table:
    """The paper's qualitative claims: which side (model or render), whether each holds, and where not."""
    grid = list(report["angles_deg"])
    return Table(
        "The paper's claims about the reflected energy, checked on the printed model and on the render "
        "at every angle θ: where each holds and where it fails.",
        (
            Column("claim"),
            Column("checked on"),
            Column("holds"),
            Column("holds at θ", unit="deg"),
            Column("fails at θ", unit="deg"),
        ),
        [
            (
                c["claim"],
                c["side"],
                "yes" if c["holds"] else "no",
                angle_runs(c["holds_at"], grid),
                angle_runs(c["fails_at"], grid),
            )
            for c in report["claims"]
        ],
    )


def _largest_error(report: dict[str, Any], model: str) -> tuple[float, float]:
    """Largest |model - render| / render over cases, polarizations and angles, with its render SE [-]."""
    worst = (0.0, 0.0)
    for case in report["cases"].values():
        for pol in ("perp", "par"):
            for m, r, se in zip(
                case[model][pol], case["render"][pol], case["render"][f"{pol}_se"], strict=True
            ):
                if r > 0 and abs(m - r) / r > worst[0]:
                    worst = (abs(m - r) / r, se / r)
    return worst


def validation_summary(report: dict[str, Any]) -> str:
    """The verdict on the energy model in one sentence, from the cases' numbers."""
    refined, printed = _largest_error(report, "refined"), _largest_error(report, "model")
    passed = sum(c["passed"] for c in report["checks"])
    return (
        f"The refined model stays within {round_to_uncertainty(100 * refined[0], 100 * refined[1])} % of "
        f"the render at every angle and source, the printed model within "
        f"{round_to_uncertainty(100 * printed[0], 100 * printed[1])} %; {passed} of "
        f"{len(report['checks'])} checks pass."
    )


def sweep_summary(sweep: dict[str, Any]) -> str:
    """The verdict over the sweep of puddles in one sentence."""

    def worst(model: str) -> str:
        rows = sweep["summary"][model]["per_puddle"]
        w = max(rows, key=lambda r: abs(r["rel_error"]))
        return round_to_uncertainty(100 * abs(w["rel_error"]), 100 * w["render_rel_se"])

    passed = sum(c["passed"] for c in sweep["checks"])
    return (
        f"Over {len(sweep['puddles'])} puddles the refined model's largest error is {worst('refined')} %, "
        f"the printed model's {worst('model')} %; {passed} of {len(sweep['checks'])} checks pass."
    )


def table1_summary(result: dict[str, Any]) -> str:
    """With ψ, our recall and precision next to the paper's, per sequence."""
    parts = []
    for seq, row in result["rows"].items():
        ours, paper = row["with_azimuth"], result["paper"][seq]
        parts.append(
            f"{seq} recall {ours['recall']:.2f} (paper {paper['recall'][1]:.2f}), "
            f"precision {ours['precision']:.2f} (paper {paper['precision'][1]:.2f})"
        )
    return "With the azimuth feature ψ, single frames: " + "; ".join(parts) + "."


def range_summary(result: dict[str, Any]) -> str:
    """How far the base condition detects at least half the water."""
    base = next((r for r in result["results"] if r["condition"]["vary"] == "base"), result["results"][0])
    bins = [b for b in base["per_distance"] if b["detection_rate"] is not None]
    held = [b for b in bins if b["detection_rate"] >= 0.5]
    if not held:
        return "The base condition detects less than half the water in every distance bin."
    far = held[-1]
    after = [b for b in bins if b["min_m"] >= far["max_m"]]
    tail = f", {after[0]['detection_rate']:.2f} beyond" if after else ""
    return (
        f"The base condition detects at least half the water out to the {far['min_m']:g}-{far['max_m']:g} m "
        f"bin ({far['detection_rate']:.2f}{tail})."
    )


def denoise_table(result: dict[str, Any]) -> Table:
    """OIDN's levels: the water error net of the reference's noise, gross, and the CPU cost."""
    return Table(
        f"OIDN's quality levels on the budget study's water (H-V)/(H+V) error (RMS, net of the reference's "
        f"own noise {result['reference_water_rms_noise']:.4f}); 'pair': both film images in one call.",
        (
            Column("level"),
            Column("water error", unit="RMS", fmt="{:.4f}"),
            Column("gross", unit="RMS", fmt="{:.4f}"),
            Column("denoise", unit="CPU-s per view", fmt="{:.1f}"),
            Column("passes"),
        ),
        [
            (
                level,
                row["water_error"],
                row["water_rms_measured"],
                row["denoise_cpu_s_per_view"],
                "yes" if row["passes"] else "no",
            )
            for level, row in result["levels"].items()
        ],
    )


def denoise_summary(result: dict[str, Any]) -> str:
    """The cheapest level against the most accurate, in one sentence."""
    levels = {k: v for k, v in result["levels"].items() if v["denoise_cpu_s_per_view"] is not None}
    best = min(levels, key=lambda k: levels[k]["water_error"])
    cheap = min(levels, key=lambda k: levels[k]["denoise_cpu_s_per_view"])
    b, c = levels[best], levels[cheap]
    return (
        f"{best} has the lowest water error ({b['water_error']:.4f} at {b['denoise_cpu_s_per_view']:.1f} "
        f"CPU-s a view); {cheap} is the cheapest ({c['water_error']:.4f} at "
        f"{c['denoise_cpu_s_per_view']:.1f} CPU-s)."
    )


def detector_bench_summary(result: dict[str, Any]) -> str:
    """The fastest setting and how far its accuracy moves from the exact pipeline's."""
    from polarwater_experiments.bench_detector import largest_gap

    settings = result["settings"]
    exact = settings.get("exact")
    fastest = min(settings, key=lambda k: settings[k]["frame_s"])
    text = f"The fastest setting, {fastest}, runs at {1 / settings[fastest]['frame_s']:.0f} fps"
    if exact is not None:
        text += f" (exact: {1 / exact['frame_s']:.0f} fps)"
        gap = largest_gap(settings[fastest], exact)
        if gap is not None:
            text += f"; its largest metric change from the exact pipeline is {gap:.3f}"
    return text + "."


def tracking_summary(rows: dict[str, Any]) -> str:
    """The range of the temporal filter's precision gains and recall losses over the rows."""

    def value(row: dict[str, Any], key: str) -> tuple[float, str]:
        se = (row.get("se") or {}).get(key)
        return row[key], round_to_uncertainty(row[key], se)

    scored = [r for r in rows.values() if r.get("precision_gain") is not None]
    if not scored:
        return "No row has a precision gain: the filter was not scored."
    gains = sorted(value(r, "precision_gain") for r in scored)
    losses = sorted(value(r, "recall_loss") for r in scored)
    return (
        f"Over {len(scored)} rows the temporal filter gains precision by {gains[0][1]} to {gains[-1][1]} "
        f"and loses recall by at most {losses[-1][1]}."
    )


GEOMETRY_COLUMNS = (
    ("horizon_median_px", Column("horizon median", unit="px", fmt="{:.2f}")),
    ("horizon_p95_px", Column("horizon p95", unit="px", fmt="{:.2f}")),
    ("roll_median_deg", Column("roll median", unit="deg", fmt="{:.3f}")),
    ("theta_mae_deg", Column("θ mean abs", unit="deg", fmt="{:.3f}")),
    ("psi_mae_deg", Column("ψ mean abs", unit="deg", fmt="{:.3f}")),
    ("height_median_pct", Column("height median", unit="%", fmt="{:.2f}")),
    ("sgbm_median_px", Column("SGBM road median", unit="px", fmt="{:.3f}")),
    ("sgbm_mad_px", Column("SGBM road MAD", unit="px", fmt="{:.3f}")),
)
"""The geometry study's summary keys and how the report shows them."""


def geometry_table(result: dict[str, Any]) -> Table:
    """One row per fit variant: the plane, horizon and angle errors against ground truth."""
    targets = result.get("targets", {})
    target_text = ", ".join(f"{quantity(k)[0]} {v:g}" for k, v in targets.items())
    return Table(
        "The ground plane fitted several ways against the generator's truth on "
        f"{'; '.join(result['datasets'])}: absolute errors (targets: {target_text}).",
        (Column("variant"), Column("frames", fmt="{:d}"), *(c for _, c in GEOMETRY_COLUMNS)),
        [
            (name, row["frames"] - row["flagged"], *(row.get(k) for k, _ in GEOMETRY_COLUMNS))
            for name, row in result["summary"].items()
        ],
    )


def geometry_summary(result: dict[str, Any]) -> str:
    """The default fit against its targets, in one sentence."""
    summary, targets = result["summary"], result.get("targets", {})
    name = next((k for k in summary if k.startswith("default")), next(iter(summary)))
    row = summary[name]
    missed = [quantity(k)[0] for k, limit in targets.items() if row.get(k) is not None and row[k] > limit]
    verdict = "meets every target" if not missed else f"misses the {', '.join(missed)} target"
    return (
        f"The default fit ({name}) {verdict}: horizon {row['horizon_median_px']:.1f} px median and "
        f"{row['horizon_p95_px']:.1f} px at the 95th percentile, ψ {row['psi_mae_deg']:.2f} deg "
        "mean absolute."
    )


def image_statistics_summary(result: dict[str, Any]) -> str:
    """Where the datasets' spectral slopes lie against natural images'."""
    mean, sd = (float(v) for v in result["reference"]["alpha"])
    alphas = [d["alpha"]["mean"] for d in result["datasets"].values()]
    above = sum(a > mean + sd for a in alphas)
    return (
        f"{above} of {len(alphas)} datasets have a steeper spectrum than natural images' range "
        f"(alpha {min(alphas):.2f} to {max(alphas):.2f} against {mean:.2f}, s.d. {sd:.2f})."
    )


def figures_table(title: str, figures: dict[str, Any]) -> Table:
    """A benchmark's figures (name, value) as measured."""
    return Table(
        f"{title}: the figures as measured on the machine that ran it.",
        (Column("figure"), Column("value", fmt="{:.4g}")),
        [(k, float(v)) for k, v in figures.items() if isinstance(v, int | float) and not isinstance(v, bool)],
    )


def _one_file(relative: str, what: str, build: Callable[[Any], Section | None]) -> Callable[[Path], list]:
    """A study's ``sections(out)`` that builds one section from one results file (:func:`_from_file`)."""
    return lambda out: [_from_file(out / relative, what, build)]


def _findings_text(lines: list[str]) -> str:
    return "\n".join(f"- {line}" for line in lines)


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
        from polarwater_experiments.budget import BUDGET_CAPTION, budget_summary, budget_tables, plot_budget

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


def realism_summary(result: dict[str, Any]) -> str:
    """How many Table I cells each change moves beyond two standard errors, and the largest move."""
    from polarwater_experiments.realism import CHANGES

    moves = []
    for label, (a, b) in CHANGES.items():
        if a not in result["table1"] or b not in result["table1"]:
            continue
        for fs in ("without_azimuth", "with_azimuth"):
            x, y = result["table1"][a][fs], result["table1"][b][fs]
            for metric in ("accuracy", "recall", "precision"):
                se_x, se_y = ((row.get("se") or {}).get(metric) for row in (x, y))
                se = None if se_x is None or se_y is None else math.hypot(se_x, se_y)
                moves.append((label, f"{fs.replace('_', ' ')} {metric}", y[metric] - x[metric], se))
    if not moves:
        return ""
    beyond = sum(se is not None and abs(d) > 2 * se for _, _, d, se in moves)
    label, cell, diff, se = max(moves, key=lambda m: abs(m[2]))
    return (
        f"{beyond} of {len(moves)} Table I cells move by more than two standard errors; the largest move is "
        f"{cell} {round_to_uncertainty(diff, se, sign=True)} ({label})."
    )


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


def _headline(lines: list[str], prefix: str) -> tuple[str, list[str]]:
    """The first line that starts with ``prefix`` (else the first line), and the others."""
    chosen = next((line for line in lines if line.startswith(prefix)), lines[0] if lines else "")
    return chosen, [line for line in lines if line is not chosen]


GENERALIZATION_FOLDERS = ("generalization", "generalization_off_road")
"""The results folders of the generalization study, one per scenario (on_road first)."""


def generalization_sections(out: Path) -> list[Section | None]:
    """The generalization study, one section per scenario's results folder."""

    def build(result: dict[str, Any], folder: str) -> Section:
        from polarwater_experiments.generalization import (
            RANGE_CAPTION,
            findings,
            generalization_tables,
            plot_generalization_range,
        )

        figure = plot_generalization_range(result, out / folder / "generalization_range.png")
        card = out / folder / "dataset_card.png"
        summary, lines = _headline(findings(result), "with azimuth: held-out f1")
        return Section(
            f"Generalization ({result['scenario']}): held-out worlds, the range across worlds, "
            "and the dataset card",
            _findings_text(lines),
            tables=generalization_tables(result),
            figures=(Figure(figure, RANGE_CAPTION), Figure(card, CARD_CAPTION)),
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
        summary, lines = _headline(findings(result), "DoFP (datasheet")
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
        summary, lines = _headline(ablations["findings"], "adding confusers changes with_azimuth f1")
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
    parts = [section for study in STUDIES.values() for section in study.report(out)]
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
    parts = [f"<section><h2>{html.escape(section.title)}</h2>"]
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
