"""The ``polarwater`` command line: it parses, calls the library and prints.

A problem the user caused (a bad argument, a bad file, an out-of-range value,
an output that cannot be written) raises a
:class:`~polarwater_detector.errors.PolarwaterError`: the command prints one
line naming the file or key and exits with code 2. Anything else is a bug:
its traceback is shown and the exit code is 1. ``--debug`` shows the
traceback for user errors too. Progress and skipped frames are reported
through :mod:`logging`; ``-v`` shows debug messages, ``-q`` only warnings
and errors (``-qq`` only errors).
"""

from __future__ import annotations

import argparse
import contextlib
import logging
import os
import sys
import traceback
from collections.abc import Callable, Sequence

from polarwater_detector.errors import PolarwaterError
from polarwater_experiments import cli_detector, cli_simulator

EXIT_OK, EXIT_BUG, EXIT_USER_ERROR, EXIT_INTERRUPTED, EXIT_BROKEN_PIPE = 0, 1, 2, 130, 141


class _Parser(argparse.ArgumentParser):
    def error(self, message: str) -> None:  # type: ignore[override]  # one line, exit 2, as argparse does
        self.exit(EXIT_USER_ERROR, f"polarwater: error: {message}\n")


def _add_global_options(parser: argparse.ArgumentParser, root: bool) -> None:
    """``--debug``, ``-v`` and ``-q``, accepted before and after the subcommand."""
    default: dict = {} if root else {"default": argparse.SUPPRESS}
    parser.add_argument(
        "--debug",
        action="store_true",
        help="show the traceback of user errors too",
        **({"default": False} if root else default),
    )
    parser.add_argument(
        "-v", "--verbose", action="count", help="more log messages (debug)", **({"default": 0} | default)
    )
    parser.add_argument(
        "-q",
        "--quiet",
        action="count",
        help="fewer log messages: -q warnings, -qq errors only",
        **({"default": 0} | default),
    )


def build_parser() -> argparse.ArgumentParser:
    """Build the root parser with every subcommand."""
    parser = _Parser(prog="polarwater", description=(__doc__ or "").splitlines()[0])
    parser.add_argument("--variant", default=None, help="Mitsuba variant (overrides POLARWATER_VARIANT)")
    _add_global_options(parser, root=True)
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)
    cli_simulator.register(sub)
    cli_detector.register(sub)
    for subparser in sub.choices.values():
        _add_global_options(subparser, root=False)
    return parser


def log_level(verbose: int, quiet: int) -> int:
    """Map ``-v`` / ``-q`` counts to a logging level: INFO by default.

    >>> [logging.getLevelName(log_level(v, q)) for v, q in ((0, 0), (1, 0), (0, 1), (0, 2))]
    ['INFO', 'DEBUG', 'WARNING', 'ERROR']
    """
    return min(max(logging.INFO + 10 * (quiet - verbose), logging.DEBUG), logging.ERROR)


def configure_logging(level: int) -> None:
    """Log to stderr as ``polarwater: <level>: <message>``; Python warnings go to the log too."""
    handler = logging.StreamHandler(sys.stderr)
    handler.setFormatter(logging.Formatter("polarwater: %(levelname)s: %(message)s"))
    root = logging.getLogger()
    for old in [h for h in root.handlers if getattr(h, "_polarwater", False)]:
        root.removeHandler(old)
    handler._polarwater = True  # type: ignore[attr-defined]
    root.addHandler(handler)
    root.setLevel(level)
    logging.captureWarnings(True)


def _one_line(exc: BaseException) -> str:
    lines = str(exc).strip().splitlines()
    return lines[0] if lines else type(exc).__name__


def is_interrupt(exc: BaseException) -> bool:
    """Whether ``exc`` is a Ctrl-C, also when a library wrapped it in another exception.

    Dr.Jit and Mitsuba re-raise a ``KeyboardInterrupt`` raised in Python code they called (a
    Python emitter, say) as a ``RuntimeError`` whose cause, context or message is the interrupt.

    >>> is_interrupt(RuntimeError("drjit.loop(): KeyboardInterrupt: "))
    True
    >>> is_interrupt(ValueError("bad value"))
    False
    """
    seen: set[int] = set()
    current: BaseException | None = exc
    while current is not None and id(current) not in seen:
        seen.add(id(current))
        if isinstance(current, KeyboardInterrupt) or "KeyboardInterrupt" in str(current):
            return True
        current = current.__cause__ or current.__context__
    return False


def main(argv: Sequence[str] | None = None) -> int:
    """Run one command; returns the exit code (0, 1 for a bug, 2 for a user error, 130 on Ctrl-C)."""
    parser = build_parser()
    args = parser.parse_args(argv)
    configure_logging(log_level(args.verbose, args.quiet))
    handler: Callable[[argparse.Namespace], int] = args.handler
    try:
        return int(handler(args) or 0)
    except PolarwaterError as exc:
        if args.debug:
            traceback.print_exc()
        print(f"polarwater: error: {_one_line(exc)}", file=sys.stderr)
        return EXIT_USER_ERROR
    except KeyboardInterrupt:
        print("polarwater: interrupted", file=sys.stderr)
        return EXIT_INTERRUPTED
    except BrokenPipeError:  # the reader of our output went away (``polarwater verify DIR | head``)
        with contextlib.suppress(OSError, ValueError):  # as the Python docs advise: no second error at exit
            os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return EXIT_BROKEN_PIPE
    except Exception as exc:
        if is_interrupt(exc):
            print("polarwater: interrupted", file=sys.stderr)
            return EXIT_INTERRUPTED
        traceback.print_exc()
        print(
            "polarwater: internal error (a bug in polarwater, not in your input); "
            "please report it with the traceback above",
            file=sys.stderr,
        )
        return EXIT_BUG


if __name__ == "__main__":
    sys.exit(main())
