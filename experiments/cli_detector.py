"""``polarwater train | predict | evaluate``: thin handlers over :mod:`detector`."""

from __future__ import annotations

import argparse
import logging
from pathlib import Path

from polarwater_detector.calibration import StereoCalibration, frame_view_size, load_calibration
from polarwater_detector.config import PIPELINES
from polarwater_detector.dataset import parse_remap
from polarwater_detector.dofp import Pattern, parse_pattern
from polarwater_detector.errors import NoGroundError
from polarwater_detector.evaluate import evaluate, format_report
from polarwater_detector.features import DEFAULT_FEATURES
from polarwater_detector.fileio import check_output_file, write_json
from polarwater_detector.model import WaterModel, load_model
from polarwater_detector.predict import predict
from polarwater_detector.training import SEED_LIMIT, check_seed, train

logger = logging.getLogger(__name__)


def output_path(text: str) -> Path:
    """Argparse type of an output path: not empty (``Path("")`` would be the current folder)."""
    if not text:
        raise argparse.ArgumentTypeError("expected a path, got ''")
    return Path(text)


def seed_arg(text: str) -> int:
    """Argparse type of a training seed: an integer in ``[0, 2**32)`` (:func:`check_seed`)."""
    try:
        return check_seed(int(text), "")
    except ValueError as exc:  # not an integer, or out of range (a ConfigError)
        message = f"expected an integer from 0 to {SEED_LIMIT - 1}, got {text[:20]!r}"
        raise argparse.ArgumentTypeError(message) from exc


def dofp_pattern_arg(text: str) -> Pattern:
    """Argparse type of a DoFP pattern order, ``a,b,c,d`` row-major [deg] (:func:`parse_pattern`)."""
    try:
        return parse_pattern(text)
    except ValueError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from exc


def _dofp_pattern(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--dofp-pattern",
        type=dofp_pattern_arg,
        default=None,
        metavar="ORDER",
        help="a DoFP rig's 2x2 analyzer order a,b,c,d in deg, row-major (e.g. 90,45,135,0: polanalyser's "
        "IMX250); default: the dataset's record (meta/<seq>/scene.json, calibration.json)",
    )


def register(sub: argparse._SubParsersAction) -> None:
    """Add the detector subcommands to the root parser's subparsers."""
    p = sub.add_parser("train", help="train the water / not-water GMMs on a dataset split")
    p.add_argument("data", type=Path, help="dataset folder")
    p.add_argument("--seq", required=True, help="sequence name, e.g. on_road")
    p.add_argument("--split", default="train")
    p.add_argument("--features", default=",".join(DEFAULT_FEATURES), help="comma-separated feature names")
    p.add_argument("--seed", type=seed_arg, default=0, help=f"0 to {SEED_LIMIT - 1}")
    p.add_argument(
        "--pipeline",
        choices=sorted(PIPELINES),
        default="exact",
        help="per-frame settings, stored in the model: exact (default) or fast (plane tracking)",
    )
    _remap_and_calib(p)
    p.add_argument("--out", type=output_path, required=True, help="model file (.npz)")
    p.set_defaults(handler=_train)

    p = sub.add_parser("predict", help="write water masks and likelihood-ratio images")
    p.add_argument("model", type=Path)
    p.add_argument("input", type=Path, help="video, folder of side-by-side frames, or one frame")
    p.add_argument("--out", type=output_path, required=True, help="output folder")
    p.add_argument(
        "--calib", type=Path, default=None, help="calibration file or dataset folder (default: the model's)"
    )
    p.add_argument(
        "--temporal", action="store_true", help="filter the likelihood ratio over consecutive frames"
    )
    p.add_argument(
        "--rectified",
        action="store_true",
        help="also write rectified_mask_*, rectified_ratio_* (the rectified view; masks are in the raw grid)",
    )
    _dofp_pattern(p)
    p.set_defaults(handler=_predict)

    p = sub.add_parser("evaluate", help="score a model on a dataset split")
    p.add_argument("model", type=Path)
    p.add_argument("data", type=Path, help="dataset folder")
    p.add_argument("--seq", required=True)
    p.add_argument("--split", default="test")
    _remap_and_calib(p)
    p.add_argument("--temporal", action="store_true", help="also score temporally filtered masks")
    p.add_argument("--json", type=output_path, default=None, help="write the report as JSON")
    _dofp_pattern(p)
    p.set_defaults(handler=_evaluate)


def _remap_and_calib(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--remap",
        action="append",
        default=[],
        metavar="OLD=NEW",
        help="path prefix remap for the split list (repeatable; the first matching prefix applies)",
    )
    p.add_argument(
        "--calib",
        type=Path,
        default=None,
        help="calibration.json, SN*.conf or folder (default: the dataset's; settles a conflict between them)",
    )


def _remaps(texts: list[str]) -> list[tuple[str, str]]:
    return [parse_remap(text) for text in texts]


def _calibration(path: Path | None, data: Path | None = None) -> StereoCalibration | None:
    """Read the ``--calib`` calibration, with the view size of the dataset's frames for an SN*.conf."""
    if path is None:
        return None
    return load_calibration(path, None if data is None else frame_view_size(data))


def calibration_differs(calib: StereoCalibration | None, model: WaterModel) -> bool:
    """Warn when ``--calib`` gives other views than the model's calibration; returns whether it does.

    The model's features (the ground plane's angles, the horizon) were learnt on views of its
    own calibration: a calibration that does not fit the frames looks like bad ground.
    """
    if calib is None:
        return False
    own = model.stereo_calibration()
    if calib.agrees_with(own):
        return False
    logger.warning(
        "--calib %s (%s) differs from the model's calibration %s (%s); the detector's ground and "
        "horizon depend on it",
        calib.source,
        calib.describe(),
        own.source,
        own.describe(),
    )
    return True


def _likely_cause(differs: bool, flagged: list[dict[str, str]]) -> str:
    """Why no frame was scored or written: the calibration, else what the frames were flagged for."""
    if differs:
        return "--calib differs from the model's calibration (see the warning above)"
    if flagged:
        return f"no frame has a usable ground plane (the first: {flagged[0]['reason']})"
    return "the input holds no frame"


def _train(args: argparse.Namespace) -> int:
    check_output_file(args.out)  # before training, not after
    model = train(
        args.data,
        args.seq,
        args.split,
        features=args.features,
        seed=args.seed,
        remap=_remaps(args.remap),
        calib=_calibration(args.calib, args.data),
        config=PIPELINES[args.pipeline],
    )
    print(f"calibration: {model.calibration['source']}")
    print(f"model ({', '.join(model.features)}) written to {model.save(args.out)}")
    return 0


def _predict(args: argparse.Namespace) -> int:
    calib = _calibration(args.calib, args.input)
    model = load_model(args.model)
    differs = calibration_differs(calib, model)
    summary = predict(
        model,
        args.input,
        args.out,
        calib=calib,
        temporal=args.temporal,
        rectified=args.rectified,
        progress=logging.getLogger().isEnabledFor(logging.INFO),
        dofp_pattern=args.dofp_pattern,
    )
    if not summary["frames"]:
        raise NoGroundError(
            f"{args.input}: no frame written ({len(summary['flagged'])} skipped); likely cause: "
            + _likely_cause(differs, summary["flagged"])
        )
    print(f"calibration: {summary['calibration']}")
    if "dofp_pattern" in summary:
        print(_patterns(summary["dofp_pattern"]))
    print(
        f"{summary['frames']} frames written to {args.out} (masks in the input's pixel grid), "
        f"{len(summary['flagged'])} skipped (no usable ground)"
    )
    return 0


def _evaluate(args: argparse.Namespace) -> int:
    if args.json is not None:
        check_output_file(args.json)
    model = load_model(args.model)
    calib = _calibration(args.calib, args.data)
    differs = calibration_differs(calib, model)
    report = evaluate(
        model,
        args.data,
        args.seq,
        args.split,
        temporal=args.temporal,
        remap=_remaps(args.remap),
        calib=calib,
        dofp_pattern=args.dofp_pattern,
    )
    if not report["frames"]:
        raise NoGroundError(
            f"{args.data}: no frame of {args.seq}_{args.split} scored ({report['skipped']} skipped); "
            f"likely cause: {_likely_cause(differs, report['flagged'])}"
        )
    print(f"calibration: {report['calibration']}")
    if "dofp_pattern" in report:
        print(_patterns(report["dofp_pattern"]))
    print(format_report(report))
    if args.json is not None:
        write_json(args.json, report, sort_keys=False, allow_nan=True)
    return 0


def _patterns(patterns: dict[str, str]) -> str:
    """The DoFP pattern orders read, one line: ``dofp pattern (row-major): <seq>: a,b,c,d, ...``."""
    return "dofp pattern (row-major): " + ", ".join(f"{Path(k).name}: {v}" for k, v in patterns.items())
