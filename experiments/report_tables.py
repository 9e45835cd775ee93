"""The report's tables: each study's JSON as :class:`~polarwater_experiments.tables.Table` s.

One builder per table, from the numbers a study wrote; :mod:`polarwater_experiments.report`
puts them into sections.
"""

from __future__ import annotations

from typing import Any

from polarwater_experiments.tables import Column, Table, quantity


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


FRACTION = "fraction"

RATE = "{:.3f}"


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


def figures_table(title: str, figures: dict[str, Any]) -> Table:
    """A benchmark's figures (name, value) as measured."""
    return Table(
        f"{title}: the figures as measured on the machine that ran it.",
        (Column("figure"), Column("value", fmt="{:.4g}")),
        [(k, float(v)) for k, v in figures.items() if isinstance(v, int | float) and not isinstance(v, bool)],
    )
