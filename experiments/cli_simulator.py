"""Subcommands that render: validate, render, verify."""

from __future__ import annotations

import argparse
from pathlib import Path


def _positive_int(text: str) -> int:
    value = int(text)
    if value <= 0:
        raise argparse.ArgumentTypeError(f"must be > 0, got {value}")
    return value


def _mitsuba(args: argparse.Namespace):
    from simulator.backend import load_mitsuba, validate_variant

    if args.variant is not None:
        validate_variant(args.variant)
    return load_mitsuba(args.variant)


def cmd_validate(args: argparse.Namespace) -> int:
    from experiments.validate import ValidationConfig, failed_checks, run_validation

    config = ValidationConfig.create(quick=args.quick, spp=args.spp, seed=args.seed, n=args.n)
    report = run_validation(config, _mitsuba(args), Path(args.out))
    for line in report["findings"]:
        print(f"finding: {line}")
    failures = failed_checks(report)
    for line in failures:
        print(f"FAILED: {line}")
    print(f"validation {'passed' if report['passed'] else 'failed'}: "
          f"{sum(c['passed'] for c in report['checks'])}/{len(report['checks'])} checks; "
          f"wrote {Path(args.out) / 'validation.json'}")
    return 0 if report["passed"] else 1


def _sun(args: argparse.Namespace):
    from datetime import datetime

    from simulator.sun import SITES, SunPosition, sun_from_site

    if args.site is None:
        return SunPosition(args.sun_zenith, args.sun_azimuth)
    if args.site not in SITES:
        raise ValueError(f"unknown site {args.site!r}; choose one of {', '.join(SITES)}")
    return sun_from_site(*SITES[args.site], datetime.fromisoformat(args.time))


def cmd_sky(args: argparse.Namespace) -> int:
    from experiments.sky_maps import render_sky_maps, write_sky_figure

    sun = _sun(args)
    maps = render_sky_maps(_mitsuba(args), sun, eta_max=args.eta_max, spp=args.spp)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    path = write_sky_figure(maps, sun, out / "sky_polarization.png")
    err = float(abs(maps["dop"] - maps["dop_eq1"]).max())
    print(f"sun zenith {sun.zenith_deg:.2f} deg, azimuth {sun.azimuth_deg:.2f} deg; "
          f"DoP range {maps['dop'].min():.3f}..{maps['dop'].max():.3f}, max |DoP - eq 1| = {err:.2e}")
    print(f"wrote {path}")
    return 0


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("sky", help="render the polarized sky's DoP and AoP maps (Fig. 2)")
    p.add_argument("--sun-zenith", type=float, default=30.0, help="[deg]")
    p.add_argument("--sun-azimuth", type=float, default=0.0, help="[deg] clockwise from north")
    p.add_argument("--site", default=None, help="paper site: on_road or off_road (with --time)")
    p.add_argument("--time", default="2016-06-21T02:00:00+00:00", help="UTC time, ISO 8601, with --site")
    p.add_argument("--eta-max", type=float, default=0.8, help="maximum degree of polarization")
    p.add_argument("--spp", type=_positive_int, default=64)
    p.add_argument("--out", default="out/sky")
    p.set_defaults(handler=cmd_sky)

    p = sub.add_parser("validate", help="check the paper's energy model against Mitsuba renders (Fig. 4)")
    p.add_argument("--quick", action="store_true", help="fewer angles and a smaller strip")
    p.add_argument("--out", default="out/validate", help="output folder")
    p.add_argument("--spp", type=_positive_int, default=None, help="samples per pixel")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--n", type=float, default=1.333, help="refractive index of water")
    p.set_defaults(handler=cmd_validate)
