"""The ``gcsplan`` command line: argparse subcommands, thin.

Each subcommand lives in :mod:`gcsplan.commands` as a small module with
``register(subparsers)`` (arguments only, no heavy imports) and ``run(args) ->
int`` (calls library functions). This file ties them together and turns a
:class:`~gcsplan.errors.GcsplanError` into one line on stderr and exit code 2.
"""

from __future__ import annotations

import argparse
import importlib
import sys
from collections.abc import Sequence

from . import __version__
from .errors import GcsplanError

__all__ = ["COMMANDS", "build_parser", "main"]

#: Subcommand modules under gcsplan.commands, in the order --help lists them.
COMMANDS = (
    "scenario",
    "plan",
    "export",
    "upload",
    "start",
    "simulate",
    "stream",
    "autopilot",
    "gnss",
    "keygen",
    "install_key",
)


def build_parser() -> argparse.ArgumentParser:
    """The full parser with every subcommand registered."""
    parser = argparse.ArgumentParser(
        prog="gcsplan",
        description="Plan navigation-aware multi-UAV missions for mixed GNSS coverage and "
        "export them to MAVLink autopilots and ground stations.",
    )
    parser.add_argument("--version", action="version", version=f"gcsplan {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    sub.required = True
    for name in COMMANDS:
        module = importlib.import_module(f"gcsplan.commands.{name}")
        module.register(sub)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``gcsplan`` console script; returns the exit status."""
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return int(args.run(args) or 0)
    except GcsplanError as exc:
        print(f"gcsplan: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("gcsplan: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
