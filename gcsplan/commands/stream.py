"""``gcsplan stream``: not built yet (see the issue that adds it)."""

from __future__ import annotations

import argparse

from ..errors import GcsplanError


def register(sub: argparse._SubParsersAction) -> None:  # type: ignore[type-arg]
    """Declare the subcommand and its arguments."""
    p = sub.add_parser("stream", help="(not built yet)")
    p.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    """Run the subcommand."""
    raise GcsplanError("'gcsplan stream' is not built yet")
