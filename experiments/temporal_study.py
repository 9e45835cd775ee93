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
a recall loss of 0.02 or less) and the ground-homography success rate.
Run ``python -m polarwater_experiments.temporal_study DATA SEQ [DATA SEQ ...] [--json FILE]``.
"""

from __future__ import annotations

import argparse
import logging
from pathlib import Path
from typing import Any

from polarwater_detector.fileio import write_json
from polarwater_experiments.runs import WITH_AZIMUTH, WITHOUT_AZIMUTH, train_and_score

logger = logging.getLogger(__name__)

FEATURE_SETS = {"without_azimuth": WITHOUT_AZIMUTH, "with_azimuth": WITH_AZIMUTH}
TARGET_PRECISION_GAIN = 0.10
TARGET_RECALL_LOSS = 0.02
DECISIONS = ("single", "single + prior", "temporal")


def study_row(data: Path, seq: str, features: tuple[str, ...]) -> dict[str, Any]:
    """Precision, recall and F1 of the three decisions on a test split, and the homography counts."""
    report = train_and_score(data, seq, features, temporal=True)
    metrics = ("precision", "recall", "f1")
    sources = {
        "single": report,
        "single + prior": report["single_with_prior"],
        "temporal": report["temporal"],
    }
    return {
        "frames": report["frames"],
        "homography": report["homography"],
        **{name: {m: source[m] for m in metrics} for name, source in sources.items()},
    }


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
                gain = values["precision"] - base["precision"]
                loss = base["recall"] - values["recall"]
                ok = gain >= TARGET_PRECISION_GAIN and loss <= TARGET_RECALL_LOSS
                verdict = f"  {refined}/{counts.get('attempts', 0)} {'target met' if ok else 'target missed'}"
            lines.append(f"{name:<36}{decision:<16}{cells}{verdict}")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> dict[str, Any]:
    """Score every dataset and feature set; print the table and optionally write JSON."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("pairs", nargs="+", help="DATA SEQ pairs: dataset folder and sequence name")
    parser.add_argument("--json", type=Path, default=None, help="write the rows as JSON")
    args = parser.parse_args(argv)
    if len(args.pairs) % 2:
        parser.error("give DATA SEQ pairs")
    rows: dict[str, dict[str, Any]] = {}
    for data, seq in zip(args.pairs[::2], args.pairs[1::2], strict=True):
        for label, features in FEATURE_SETS.items():
            logger.info("%s %s %s", data, seq, label)
            rows[f"{Path(data).name} {seq} {label}"] = study_row(Path(data), seq, features)
    print(format_rows(rows))
    if args.json is not None:
        write_json(args.json, rows, allow_nan=True)
    return rows


if __name__ == "__main__":
    main()
