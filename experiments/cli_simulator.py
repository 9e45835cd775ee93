"""Subcommands that render: validate, render, verify."""

from __future__ import annotations

import argparse
import logging
import math
import os
from collections.abc import Callable
from pathlib import Path

from polarwater_detector.errors import ConfigError
from polarwater_detector.fileio import ensure_folder
from polarwater_experiments.studies import FAILED, OPTIONS, SIZES, STUDIES

logger = logging.getLogger(__name__)

OPTION_KEYS = {
    "drive.frames": "--frames",
    "render.spp": "--spp",
    "seed": "--seed",
    "camera.width": "--resolution",
    "camera.height": "--resolution",
    "camera.focal_px": "--resolution",
}
"""Scene keys that command-line options override, for messages that blame the option."""


def _positive_int(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected an integer, got {text!r}") from None
    if value <= 0:
        raise argparse.ArgumentTypeError(f"must be > 0, got {value}")
    return value


def _int(text: str) -> int:
    try:
        return int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected an integer, got {text!r}") from None


def bounded_float(low: float, high: float, low_open: bool = False) -> Callable[[str], float]:
    """Make an argparse type: a finite float in ``[low, high]`` (``(low, high]`` if ``low_open``)."""

    def parse(text: str) -> float:
        try:
            value = float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None
        below = value <= low if low_open else value < low
        if not math.isfinite(value) or below or value > high:
            interval = f"{'(' if low_open else '['}{low:g}, {high:g}]"
            raise argparse.ArgumentTypeError(f"must lie in {interval}, got {text}")
        return value

    return parse


def _mitsuba(args: argparse.Namespace):
    from polarwater_simulator.backend import load_mitsuba, validate_variant

    if args.variant is not None:
        validate_variant(args.variant)
    return load_mitsuba(args.variant)


def cmd_validate(args: argparse.Namespace) -> int:
    """``polarwater validate [--sweep]``: Fig. 4 from the models and renders; exit 1 on a failed check."""
    from polarwater_experiments.validation.cases import ValidationConfig
    from polarwater_experiments.validation.claims import failed_checks
    from polarwater_experiments.validation.runs import run_sweep, run_validation

    config = ValidationConfig.create(
        quick=args.quick, spp=args.spp, seed=args.seed, n=args.n, parameters=args.parameters
    )
    ensure_folder(args.out)
    mi = _mitsuba(args)
    report = run_validation(config, mi, Path(args.out))
    if args.sweep:
        report = run_sweep(config, mi, Path(args.out))
    for line in report["findings"] + report.get("sweep", {}).get("findings", []):
        print(f"finding: {line}")
    failures = failed_checks(report)
    for line in failures:
        print(f"FAILED: {line}")
    checks = report["checks"] + report.get("sweep", {}).get("checks", [])
    print(
        f"validation {'failed' if failures else 'passed'}: "
        f"{sum(c['passed'] for c in checks)}/{len(checks)} checks; "
        f"wrote {Path(args.out) / 'validation.json'}"
    )
    return 1 if failures else 0


def _sun(args: argparse.Namespace):
    from datetime import datetime

    from polarwater_simulator.sun import SITES, SunPosition, sun_from_site

    if args.site is None:
        return SunPosition(args.sun_zenith, args.sun_azimuth)
    if args.site not in SITES:
        raise ConfigError(f"--site: unknown site {args.site!r}; choose one of {', '.join(SITES)}")
    try:
        time = datetime.fromisoformat(args.time)
    except ValueError:
        raise ConfigError(f"--time: expected an ISO 8601 time, got {args.time!r}") from None
    return sun_from_site(*SITES[args.site], time)


def cmd_sky(args: argparse.Namespace) -> int:
    """``polarwater sky``: the sky's DoP and AoP maps, checked against eq 1 (exit 1 if not)."""
    from polarwater_experiments.sky_maps import check_against_eq1, render_sky_maps, write_sky_figure

    sun = _sun(args)
    out = ensure_folder(args.out)
    maps = render_sky_maps(_mitsuba(args), sun, eta_max=args.eta_max, spp=args.spp)
    path = write_sky_figure(maps, sun, out / "sky_polarization.png")
    err, beyond = check_against_eq1(maps)
    print(
        f"sun zenith {sun.zenith_deg:.2f} deg, azimuth {sun.azimuth_deg:.2f} deg; "
        f"DoP range {maps['dop'].min():.3f}..{maps['dop'].max():.3f}, max |DoP - eq 1| = {err:.2e}"
    )
    print(f"wrote {path}")
    if beyond:
        print(
            f"FAILED: {beyond} of {maps['dop'].size} pixels differ from eq 1 "
            "by more than their footprint allows"
        )
    return 1 if beyond else 0


def _resolution(text: str) -> tuple[int, int]:
    try:
        width, height = (int(v) for v in text.lower().split("x"))
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected WxH, e.g. 640x360, got {text!r}") from None
    if not (16 <= width <= 8192 and 16 <= height <= 8192):
        raise argparse.ArgumentTypeError(f"each side must lie in [16, 8192] px, got {text}")
    return width, height


def _list_prefix(text: str) -> str:
    from polarwater_detector.layout import check_list_prefix

    try:
        return check_list_prefix(text, "")
    except ConfigError:
        raise argparse.ArgumentTypeError(f"expected a path prefix without spaces, got {text!r}") from None


def scene_overrides(args: argparse.Namespace) -> dict:
    """Command-line values that override the scene file."""
    from polarwater_detector.intrinsics import zed_focal_px

    overrides: dict = {}
    if args.frames is not None:
        overrides["drive"] = {"frames": args.frames}
    if args.spp is not None:
        overrides["render"] = {"spp": args.spp}
    if args.seed is not None:
        overrides["seed"] = args.seed
    if args.resolution is not None:
        width, height = args.resolution
        overrides["camera"] = {"width": width, "height": height, "focal_px": zed_focal_px(width)}
    return overrides


def _check_variant(args: argparse.Namespace) -> None:
    """Refuse an unknown or the scalar variant before the output folder is created."""
    from polarwater_simulator.backend import validate_variant

    requested = args.variant or os.environ.get("POLARWATER_VARIANT")
    if requested:
        validate_variant(requested)


def cmd_render(args: argparse.Namespace) -> int:
    """``polarwater render``: render every frame not verifiably complete, then the manifest."""
    from polarwater_scenes import resolve
    from polarwater_simulator.backend import active_variant
    from polarwater_simulator.generate import generate
    from polarwater_simulator.memory import check_memory
    from polarwater_simulator.scene_config import load_scene

    if args.address is not None and args.backend != "ray":
        raise ConfigError("--address names a Ray cluster: use it with --backend ray")
    if (args.scene is None) == (args.scenario is None):
        raise ConfigError("render: give a SCENE or --scenario FILE (with --worlds N), not both")
    if args.scenario is not None:
        return _render_scenario(args)
    if args.worlds is not None:
        raise ConfigError("--worlds: draws worlds of a --scenario; a SCENE is one world")
    config = load_scene(resolve(args.scene), scene_overrides(args), OPTION_KEYS)
    _check_variant(args)
    if args.backend == "local" or not args.address:
        check_memory([config])  # before the folder is created
    ensure_folder(args.out)  # before loading Mitsuba: a bad --out fails at once
    _mitsuba(args)
    summary = generate(
        config,
        args.out,
        active_variant(),
        backend=args.backend,
        address=args.address,
        progress=logging.getLogger().isEnabledFor(logging.INFO),
        list_prefix=args.list_prefix,
    )
    print(summary.line(Path(args.out)))
    return 0


def _render_scenario(args: argparse.Namespace) -> int:
    """``polarwater render --scenario FILE --worlds N``: draw N worlds and render each as a sequence."""
    from polarwater_simulator.backend import active_variant
    from polarwater_simulator.generate import generate_many
    from polarwater_simulator.memory import check_memory
    from polarwater_simulator.scenario import draw_worlds, load_scenario, scenario_record

    scenario = load_scenario(args.scenario)
    overrides = scene_overrides(args)
    overrides.pop("seed", None)  # --seed is the scenario's root seed, not a scene's
    worlds = draw_worlds(scenario, args.worlds or 1, args.seed, overrides)
    _check_variant(args)
    if args.backend == "local" or not args.address:
        check_memory([w.config for w in worlds])  # before the folder is created
    ensure_folder(args.out)
    _mitsuba(args)
    summary = generate_many(
        [w.config for w in worlds],
        args.out,
        active_variant(),
        backend=args.backend,
        address=args.address,
        progress=logging.getLogger().isEnabledFor(logging.INFO),
        scenario=scenario_record(scenario, worlds, args.seed),
        list_prefix=args.list_prefix,
    )
    roles = sum(w.role == "test" for w in worlds)
    print(
        f"{scenario.name}: {len(worlds)} world(s), {roles} held out for testing; "
        + summary.line(Path(args.out))
    )
    return 0


def cmd_verify(args: argparse.Namespace) -> int:
    """``polarwater verify``: check a dataset against its manifest; exit 1 if a file is bad."""
    from polarwater_simulator.manifest import verify

    report = verify(args.dir)
    for kind, files in report.items():
        for name in files:
            print(f"{kind}: {name}")
    bad = sum(len(v) for v in report.values())
    print(f"{args.dir}: {'OK' if not bad else f'{bad} bad file(s)'}")
    return 0 if not bad else 1


def cmd_experiment(args: argparse.Namespace) -> int:
    """``polarwater experiment NAME``: run a study of :data:`~polarwater_experiments.studies.STUDIES`."""
    study = STUDIES[args.name]
    size = experiment_size(args)
    options = study.given(**{key: getattr(args, key) for key in OPTIONS})  # a foreign one fails now
    ensure_folder(args.out)  # a bad --out fails now, not after the renders
    if study.mitsuba:
        _mitsuba(args)
    elif args.variant is not None:
        raise ConfigError(f"--variant: study {study.name} renders nothing")
    text = study.execute(Path(args.out), size, **options)
    if text:
        print(text)
    failed = [line for line in (text or "").splitlines() if line.startswith(FAILED)]
    verdict = f"; {len(failed)} check(s) FAILED" if failed else ""
    print(f"{study.name} ({size}): results in {args.out}{verdict}")
    return 1 if failed else 0


def experiment_size(args: argparse.Namespace) -> str:
    """The shared size a study runs at: ``--size``, ``test`` with ``--quick``, else its default.

    An old name of the study's own (``quick``, ``full``, ``full_resolution``, ...) is taken with a
    deprecation warning naming the shared one; any other is refused in one line naming the valid sizes.
    """
    study = STUDIES[args.name]
    if args.quick and args.size not in (None, "test"):
        raise ConfigError(f"--quick and --size {args.size}: give one of them")
    if args.quick:
        return study.size_from("test")[0]
    if args.size is None:
        return study.default
    size, old = study.size_from(args.size)
    if old:
        logger.warning("--size %s is deprecated: it is --size %s of %s", args.size, size, study.name)
    return size


def cmd_report(args: argparse.Namespace) -> int:
    """``polarwater report``: ``report.html`` and ``report.md`` from a results folder."""
    from polarwater_experiments.report import write_report

    page, summary = write_report(args.dir)
    print(f"report: {page}\nsummary: {summary}")
    return 0


def cmd_demo(args: argparse.Namespace) -> int:
    """``polarwater demo``: the small end-to-end run and its report."""
    from polarwater_experiments.demo import run_demo

    ensure_folder(args.out)
    page = run_demo(args.out, _mitsuba(args))
    print(f"report: {page}")
    return 0


def register(sub: argparse._SubParsersAction) -> None:
    """Add the simulator and experiment subcommands to the root parser's subparsers."""
    p = sub.add_parser(
        "experiment",
        help="run a study: " + ", ".join(STUDIES),
        description="Run a study into --out. Sizes: "
        + "; ".join(f"{name}: {meaning}" for name, meaning in SIZES.items())
        + ".",
    )
    p.add_argument("name", choices=tuple(STUDIES))
    p.add_argument("--out", required=True)
    p.add_argument("--quick", action="store_true", help="the tests' size: --size test")
    p.add_argument("--size", help=f"{', '.join(SIZES)} (the study's own; default: its largest)")
    p.add_argument("--data", type=Path, nargs="+", default=None, help=OPTIONS["data"])
    p.add_argument("--seq", default=None, help=OPTIONS["seq"])
    p.add_argument("--seeds", type=_positive_int, default=None, help=OPTIONS["seeds"])
    p.add_argument(
        "--scenario", default=None, help=OPTIONS["scenario"] + " (generalization; default on_road)"
    )
    p.add_argument("--sweep", action="store_true", help=OPTIONS["sweep"] + " (validate)")
    p.add_argument("--range-only", action="store_true", help=OPTIONS["range_only"])
    p.add_argument("--no-stretch", action="store_true", help=OPTIONS["no_stretch"] + " (generalization)")
    p.add_argument("--families", nargs="+", default=None, help=OPTIONS["families"] + " (family_ablation)")
    p.add_argument("--worlds", type=_positive_int, default=None, help=OPTIONS["worlds"])
    p.add_argument(
        "--range-data", type=Path, nargs="+", default=None, help=OPTIONS["range_data"] + " (range_worlds)"
    )
    p.set_defaults(handler=cmd_experiment)

    p = sub.add_parser("report", help="write report.html and report.md from a results folder")
    p.add_argument("dir")
    p.set_defaults(handler=cmd_report)

    p = sub.add_parser("demo", help="the main job: small end-to-end run and report")
    p.add_argument("--out", default="out/demo")
    p.set_defaults(handler=cmd_demo)

    p = sub.add_parser("render", help="render a synthetic dataset from a scene file")
    p.add_argument(
        "scene", nargs="?", help="a shipped scene's name (on_road, off_road, range) or a scene YAML file"
    )
    p.add_argument(
        "--scenario",
        default=None,
        help="draw worlds from a scenario: a shipped one's name (on_road, off_road) or a file",
    )
    p.add_argument(
        "--worlds", type=_positive_int, default=None, help="worlds to draw (with --scenario; default 1)"
    )
    p.add_argument("--out", required=True, help="dataset folder")
    p.add_argument("--frames", type=_positive_int, default=None)
    p.add_argument("--spp", type=_positive_int, default=None)
    p.add_argument("--resolution", type=_resolution, default=None, help="per view, e.g. 640x360")
    p.add_argument("--seed", type=_int, default=None)
    p.add_argument("--backend", choices=("local", "ray"), default="local")
    p.add_argument("--address", default=None, help="Ray cluster address (with --backend ray)")
    p.add_argument(
        "--list-prefix",
        type=_list_prefix,
        default=None,
        help="put this before every path of the split lists, e.g. ../Dataset/ for the Cow911 scripts "
        "(recorded in dataset.json: a rerun keeps it; '' removes it)",
    )
    p.set_defaults(handler=cmd_render)

    p = sub.add_parser("verify", help="check a dataset folder against its manifest")
    p.add_argument("dir")
    p.set_defaults(handler=cmd_verify)

    p = sub.add_parser("sky", help="render the polarized sky's DoP and AoP maps (Fig. 2)")
    p.add_argument("--sun-zenith", type=bounded_float(0.0, 89.0), default=30.0, help="[deg], 0..89")
    p.add_argument(
        "--sun-azimuth", type=bounded_float(-360.0, 360.0), default=0.0, help="[deg] clockwise from north"
    )
    p.add_argument("--site", default=None, help="paper site: on_road or off_road (with --time)")
    p.add_argument("--time", default="2016-06-21T02:00:00+00:00", help="UTC time, ISO 8601, with --site")
    p.add_argument(
        "--eta-max", type=bounded_float(0.0, 1.0), default=0.8, help="maximum degree of polarization, 0..1"
    )
    p.add_argument("--spp", type=_positive_int, default=64)
    p.add_argument("--out", default="out/sky")
    p.set_defaults(handler=cmd_sky)

    p = sub.add_parser("validate", help="check the paper's energy model against Mitsuba renders (Fig. 4)")
    p.add_argument("--quick", action="store_true", help="fewer angles and a smaller strip")
    p.add_argument("--out", default="out/validate", help="output folder")
    p.add_argument("--spp", type=_positive_int, default=None, help="samples per pixel")
    p.add_argument("--seed", type=_int, default=0)
    p.add_argument("--n", type=bounded_float(1.0, 3.0), default=1.333, help="refractive index of water, 1..3")
    p.add_argument(
        "--sweep", action="store_true", help="also render the sweep of puddles (validation.json 'sweep')"
    )
    p.add_argument(
        "--parameters",
        default="measured",
        help="mu of the printed model: 'measured' by the render, or a named mapping ('single_pass': the "
        "first generation's, mu_p = mu_b = 0.2 given)",
    )
    p.set_defaults(handler=cmd_validate)
