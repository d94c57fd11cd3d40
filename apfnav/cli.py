"""The ``apfnav`` command line.

Each subcommand lives in its own module under :mod:`apfnav.commands` and
exposes ``add_parser(subparsers)`` and ``main(args) -> int``. Only this layer
turns exceptions into messages and exit codes:

* 0 -- success (goal reached, path found, served until interrupted);
* 1 -- ran but failed (timeout, collision, no path);
* 2 -- bad input (config, map file, port): one message on stderr, no traceback.
"""

from __future__ import annotations

import argparse
import importlib
import sys
from collections.abc import Sequence

from apfnav import __version__
from apfnav.errors import InputError

EXIT_OK = 0
EXIT_FAILED = 1
EXIT_BAD_INPUT = 2

# Subcommand name -> module in apfnav.commands (imported lazily so that
# `apfnav plan` does not pay for importing PyBullet).
COMMANDS: dict[str, str] = {
    "run": "run",
    "plan": "plan",
    "drive": "drive",
    "virtual-base": "virtual_base",
    "sweep": "sweep",
    "report": "report",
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
        epilog="Exit codes: 0 success, 1 ran but failed (timeout, collision, no path), "
        "2 bad input. Run 'apfnav COMMAND --help' for a command's options.",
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
        return int(args.func(args))
    except InputError as exc:
        print(f"apfnav {args.command}: error: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except (ValueError, OSError) as exc:
        # Library code raises ValueError / OSError naming the parameter, file or port.
        print(f"apfnav {args.command}: error: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
