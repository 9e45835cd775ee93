"""``make bench``: every benchmark of the study registry in one run. Figures are as measured on this machine.

The benchmarks are the studies marked :attr:`~polarwater_experiments.studies.Study.benchmark`; each
runs at ``paper`` size (or the size given) into ``OUT/<its folder>`` and prints its lines.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from polarwater_experiments.studies import SIZES, benchmarks


def main(argv: list[str] | None = None) -> None:
    """Run every benchmark study at ``--size`` (default ``paper``) into ``--out``."""
    parser = argparse.ArgumentParser(description=(__doc__ or "").splitlines()[0])
    parser.add_argument("--size", choices=tuple(SIZES), default="paper")
    parser.add_argument("--out", type=Path, default=Path("out/bench"))
    args = parser.parse_args(argv)
    for study in benchmarks():
        if args.size not in study.sizes:
            print(f"[{study.name}] has no {args.size} size (it has {', '.join(study.sizes)}): skipped")
            continue
        text = study.execute(study.results(args.out), args.size)
        if text:
            print(text)


if __name__ == "__main__":
    main()
