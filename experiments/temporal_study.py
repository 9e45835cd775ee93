"""Tracking against single frames: what the world-fixed accumulation adds, and what its prior alone does.

For each dataset and feature set, a model is trained on ``<seq>_train`` and scores ``<seq>_test``
three ways (:func:`~polarwater_experiments.runs.train_and_score` with ``temporal=True``, the Table I
path, with the drive's speed and frame interval from its metadata):

- ``single``: the paper's rule, likelihood ratio > 1;
- ``single + prior``: the same frame decided on the posterior, ratio plus the temporal filter's prior
  log-odds > 0, without any history (what the prior does alone);
- ``temporal``: the filter's posterior over the earlier frames the split list names
  (:mod:`polarwater_detector.temporal`).

It prints precision and recall with their change against ``single`` (target: precision +0.10 or more at
a recall loss of 0.02 or less) and the ground-homography success rate. With ``--seeds N`` every row is
the mean over N trainings (pixel samples and mixture starts), and the gain and the loss carry the
standard errors of their paired differences: one training's numbers scatter by about 0.02.
Run ``python -m polarwater_experiments.temporal_study DATA SEQ [DATA SEQ ...] [--seeds N] [--json FILE]``.
"""

from __future__ import annotations

import argparse
import logging
from pathlib import Path
from typing import Any

from polarwater_detector.fileio import write_json
from polarwater_experiments.runs import (
    WITH_AZIMUTH,
    WITHOUT_AZIMUTH,
    geometry_cache,
    seed_means,
    train_and_score,
)
from polarwater_experiments.tables import Column, Table, round_to_uncertainty

logger = logging.getLogger(__name__)

FEATURE_SETS = {"without_azimuth": WITHOUT_AZIMUTH, "with_azimuth": WITH_AZIMUTH}
TARGET_PRECISION_GAIN = 0.10
TARGET_RECALL_LOSS = 0.02
DECISIONS = ("single", "single + prior", "temporal")


def study_row(
    data: Path, seq: str, features: tuple[str, ...], seeds: int = 1, cache: Any = None
) -> dict[str, Any]:
    """Precision, recall and F1 of the three decisions on a test split, and the homography counts.

    With ``seeds`` > 1 the model is trained once per seed and every number is the seeds' mean, with its
    standard error in ``se`` (:func:`~polarwater_experiments.runs.seed_means`); ``precision_gain`` and
    ``recall_loss`` (temporal against single) are taken per seed first, so their errors are those of
    the paired differences.
    """
    cache = geometry_cache(data) if cache is None else cache
    rows = [
        _seed_row(train_and_score(data, seq, features, temporal=True, seed=k, cache=cache, check=False))
        for k in range(seeds)
    ]
    mean, se = seed_means(rows)
    return {**mean, "se": se, "seeds": seeds}


def _seed_row(report: dict[str, Any]) -> dict[str, Any]:
    metrics = ("precision", "recall", "f1")
    sources = {
        "single": report,
        "single + prior": report["single_with_prior"],
        "temporal": report["temporal"],
    }
    row = {
        "frames": report["frames"],
        "homography": report["homography"],
        **{name: {m: source[m] for m in metrics} for name, source in sources.items()},
    }
    single, temporal = row["single"], row["temporal"]
    if None not in (single["precision"], temporal["precision"], single["recall"], temporal["recall"]):
        row["precision_gain"] = temporal["precision"] - single["precision"]
        row["recall_loss"] = single["recall"] - temporal["recall"]
    return row


def format_rows(rows: dict[str, dict[str, Any]]) -> str:
    """Plain-text table: per dataset and feature set, each decision's precision and recall (change)."""
    lines = [
        f"target: precision +{TARGET_PRECISION_GAIN:.2f} or more at a recall loss of "
        f"{TARGET_RECALL_LOSS:.2f} or less, against single frames",
        f"{'dataset / features':<36}{'decision':<16}{'precision':>18}{'recall':>18}  homographies",
    ]
    for name, row in rows.items():
        base = row["single"]
        counts = row["homography"]
        refined = counts.get("attempts", 0) - counts.get("failures", 0)
        for decision in DECISIONS:
            values = row[decision]
            cells = "".join(
                f"{values[m]:9.3f} ({values[m] - base[m]:+.3f})"
                if values[m] is not None and base[m] is not None
                else f"{'n/a':>18}"
                for m in ("precision", "recall")
            )
            verdict = ""
            if decision == "temporal" and None not in (values["precision"], values["recall"]):
                gain = row.get("precision_gain", values["precision"] - base["precision"])
                loss = row.get("recall_loss", base["recall"] - values["recall"])
                ok = gain >= TARGET_PRECISION_GAIN and loss <= TARGET_RECALL_LOSS
                errors = row.get("se") or {}
                spread = (
                    f" gain {round_to_uncertainty(gain, errors['precision_gain'], sign=True)}, loss "
                    f"{round_to_uncertainty(loss, errors['recall_loss'], sign=True)} ({row['seeds']} seeds)"
                    if errors.get("precision_gain") is not None and errors.get("recall_loss") is not None
                    else ""
                )
                verdict = (
                    f"  {refined:g}/{counts.get('attempts', 0):g}{spread} "
                    f"{'target met' if ok else 'target missed'}"
                )
            lines.append(f"{name:<36}{decision:<16}{cells}{verdict}")
    return "\n".join(lines)


def _with_error(value: float | None, se: float | None) -> str | None:
    """``+0.144 +- 0.006`` (rounded to the error), ``+0.1440`` without one, None without a value."""
    if value is None:
        return None
    return round_to_uncertainty(value, se, sign=True) if se else f"{value:+.4f}"


def tracking_table(rows: dict[str, dict[str, Any]]) -> Table:
    """The rows as a captioned table: single and temporal precision and recall, the gain and the loss."""
    seeds = max((row.get("seeds", 1) for row in rows.values()), default=1)
    body = []
    for name, row in rows.items():
        single, temporal, counts = row["single"], row["temporal"], row["homography"]
        errors = row.get("se") or {}
        gain, loss = row.get("precision_gain"), row.get("recall_loss")
        met = (
            None
            if gain is None or loss is None
            else gain >= TARGET_PRECISION_GAIN and loss <= TARGET_RECALL_LOSS
        )
        body.append(
            (
                name,
                single["precision"],
                temporal["precision"],
                _with_error(gain, errors.get("precision_gain")),
                single["recall"],
                temporal["recall"],
                _with_error(loss, errors.get("recall_loss")),
                f"{counts.get('attempts', 0) - counts.get('failures', 0):g}/{counts.get('attempts', 0):g}",
                None if met is None else ("met" if met else "missed"),
            )
        )
    f3 = "{:.3f}"
    return Table(
        "Tracking against single frames"
        + (f", means over {seeds} training seeds" if seeds > 1 else "")
        + f": precision gain (target +{TARGET_PRECISION_GAIN:.2f} or more) and recall loss (target "
        f"{TARGET_RECALL_LOSS:.2f} or less) of the temporal filter, each +- the standard error of the "
        "per-seed differences (rounded to it), and the ground homographies refined by ECC.",
        (
            Column("dataset / features"),
            Column("single", fmt=f3, group="precision"),
            Column("temporal", fmt=f3, group="precision"),
            Column("gain", fmt="{}", group="precision"),
            Column("single", fmt=f3, group="recall"),
            Column("temporal", fmt=f3, group="recall"),
            Column("loss", fmt="{}", group="recall"),
            Column("homographies refined"),
            Column("target"),
        ),
        body,
    )


def run_tracking(pairs: list[tuple[Path, str]], seeds: int = 1) -> dict[str, dict[str, Any]]:
    """Score every (dataset, sequence) pair with every feature set, ``seeds`` training seeds each."""
    rows: dict[str, dict[str, Any]] = {}
    for data, seq in pairs:
        cache = geometry_cache(data)  # both feature sets, every seed
        for label, features in FEATURE_SETS.items():
            logger.info("%s %s %s, %d training seeds", data, seq, label, seeds)
            rows[f"{data.name} {seq} {label}"] = study_row(data, seq, features, seeds, cache)
    return rows


def main(argv: list[str] | None = None) -> dict[str, Any]:
    """Score every dataset and feature set; print the table and optionally write JSON."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("pairs", nargs="+", help="DATA SEQ pairs: dataset folder and sequence name")
    parser.add_argument("--json", type=Path, default=None, help="write the rows as JSON")
    parser.add_argument("--seeds", type=int, default=1, help="training seeds per row (means and errors)")
    args = parser.parse_args(argv)
    if len(args.pairs) % 2:
        parser.error("give DATA SEQ pairs")
    pairs = [(Path(data), seq) for data, seq in zip(args.pairs[::2], args.pairs[1::2], strict=True)]
    rows = run_tracking(pairs, args.seeds)
    print(format_rows(rows))
    if args.json is not None:
        write_json(args.json, rows, allow_nan=True)
    return rows


if __name__ == "__main__":
    main()
