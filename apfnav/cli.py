"""The ``apfnav`` command line.

Each subcommand lives in its own module under :mod:`apfnav.commands` and
exposes ``add_parser(subparsers)`` and ``main(args) -> int``. Only this layer
turns exceptions into messages and exit codes (:mod:`apfnav.errors`):

* 0 -- success (goal reached, path found, served until interrupted);
* 1 -- ran but failed (timeout, collision, no path, link lost, interrupted);
* 2 -- bad input (config, map file, URDF, port): one message on stderr naming the
  file (line and key) or the port, no traceback;
* 3 -- internal error (a bug): the traceback and a request for a bug report;
* 130 -- interrupted (SIGINT / SIGTERM / SIGHUP) before a session could end cleanly.

Bad input is recognised by type (:func:`apfnav.errors.input_error_types`), never
by a generic ``ValueError`` / ``OSError``: those are bugs.
"""

from __future__ import annotations

import argparse
import importlib
import sys
import traceback
from collections.abc import Sequence

from apfnav import __version__
from apfnav.errors import (
    EXIT_BAD_INPUT,
    EXIT_FAILED,
    EXIT_INTERNAL,
    EXIT_OK,
    EXIT_SIGNAL,
    input_error_types,
)
from apfnav.signals import interrupt_on_signals

__all__ = ["EXIT_BAD_INPUT", "EXIT_FAILED", "EXIT_INTERNAL", "EXIT_OK", "EXIT_SIGNAL",
           "build_parser", "main"]

BUG_REPORT = ("apfnav: internal error (a bug, not a problem with your input). Please "
              "report it with the traceback above, the command line and the config.")

EXIT_CODES_HELP = (
    "Exit codes: 0 success; 1 ran but failed (timeout, collision, no path, link lost, "
    "interrupted); 2 bad input (config, map, URDF, port: one message naming the file, "
    "line and key); 3 internal error (a bug: traceback and a request for a bug report); "
    "130 interrupted before a session could end. "
    "Run 'apfnav COMMAND --help' for a command's options.")

# Subcommand name -> module in apfnav.commands (imported lazily so that
# `apfnav plan` does not pay for importing PyBullet).
COMMANDS: dict[str, str] = {
    "run": "run",
    "plan": "plan",
    "drive": "drive",
    "virtual-base": "virtual_base",
    "sweep": "sweep",
    "report": "report",
    "convert": "convert",
}


def _load(module: str):
    return importlib.import_module(f"apfnav.commands.{module}")


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="apfnav",
        description=(
            "Mobile-robot navigation with modified artificial potential fields: "
            "bidirectional-APF midpoint planning, Kalman tracking and Markov prediction "
            "of moving obstacles, a PyBullet simulator and a serial drive bridge."
        ),
        epilog=EXIT_CODES_HELP,
    )
    parser.add_argument("--version", action="version", version=f"apfnav {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for module in COMMANDS.values():
        try:
            mod = _load(module)
        except ModuleNotFoundError as exc:  # a command not built yet
            if exc.name != f"apfnav.commands.{module}":
                raise
            continue
        mod.add_parser(sub)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if not getattr(args, "func", None):
        parser.print_help(sys.stderr)
        return EXIT_BAD_INPUT
    try:
        # SIGTERM and SIGHUP take the same path as Ctrl-C: a session stops its
        # wheels and writes its outputs (``interrupted: true``).
        with interrupt_on_signals():
            return int(args.func(args))
    except KeyboardInterrupt as exc:
        name = getattr(exc, "signal_name", "SIGINT")
        print(f"apfnav {args.command}: interrupted ({name})", file=sys.stderr)
        return EXIT_SIGNAL
    except input_error_types() as exc:
        print(f"apfnav {args.command}: error: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except Exception:  # noqa: BLE001 - a bug: say so, with the traceback
        traceback.print_exc()
        print(BUG_REPORT, file=sys.stderr)
        return EXIT_INTERNAL


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
