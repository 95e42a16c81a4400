"""``gcsplan keygen``: write a fresh MAVLink 2 signing key file (mode 0600)."""

from __future__ import annotations

import argparse

__all__ = ["register", "run"]


def register(sub: argparse._SubParsersAction) -> None:  # type: ignore[type-arg,unused-ignore]
    """Declare the subcommand and its arguments."""
    p = sub.add_parser(
        "keygen",
        help="write a new MAVLink 2 signing key file (64 hex digits, mode 0600)",
        description="Write a fresh random 32-byte MAVLink 2 signing key to FILE as 64 "
        "hexadecimal characters and a newline, readable by its owner only (mode 0600). Give "
        "the same file to every vehicle and ground station of the fleet (--signing-key FILE, "
        "or GCSPLAN_SIGNING_KEY=FILE in the environment). An existing file is never replaced "
        "without --force.",
    )
    p.add_argument("file", metavar="FILE", help="where to write the key")
    p.add_argument("--force", action="store_true", help="replace FILE if it exists")
    p.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    """Write the key; print where, and its fingerprint."""
    from mission_export.link.signing import key_fingerprint, read_key, write_key

    path = write_key(args.file, force=args.force)
    print(
        f"wrote a new signing key to {path} (mode 0600, fingerprint "
        f"{key_fingerprint(read_key(path))}); use it with --signing-key {path} "
        f"or GCSPLAN_SIGNING_KEY={path}"
    )
    return 0
