"""Command-line arguments shared by the subcommands that talk to a fleet's vehicles.

``gcsplan upload``, ``start`` and ``stream`` reach one vehicle per UAV of an export folder in
the same way: ``--connect`` URLs in manifest order (or one shared by all), or ``--connect-base``
with one port per UAV; ``--uav`` picks UAVs; ``--signing-key`` signs the traffic.
"""

from __future__ import annotations

import argparse

__all__ = [
    "add_fleet_arguments",
    "add_heartbeat_argument",
    "add_protocol_arguments",
    "add_signing_argument",
    "fleet_urls",
]


def add_fleet_arguments(p: argparse.ArgumentParser, base_example: str = "") -> None:
    """OUT, ``--connect URL...`` | ``--connect-base URL``, and ``--uav ID...``."""
    p.add_argument("out", metavar="OUT", help="export folder (with fleet.json), or its fleet.json")
    where = p.add_mutually_exclusive_group(required=True)
    where.add_argument(
        "--connect",
        nargs="+",
        metavar="URL",
        help="one connection per UAV in manifest order, or one shared by all (vehicles told "
        "apart by sysid): udpout:HOST:PORT, udpin:HOST:PORT, tcp:HOST:PORT or tcpin:HOST:PORT",
    )
    where.add_argument(
        "--connect-base",
        metavar="URL",
        help="the first UAV's URL; UAV k (0-based, manifest order) uses its port + k"
        + (f", e.g. {base_example}" if base_example else ""),
    )
    p.add_argument("--uav", type=int, nargs="+", metavar="ID", help="only these UAV ids")


def add_signing_argument(p: argparse.ArgumentParser) -> None:
    """``--signing-key FILE``."""
    p.add_argument(
        "--signing-key",
        metavar="FILE",
        help="MAVLink 2 signing key file (gcsplan keygen); default the file named by "
        "$GCSPLAN_SIGNING_KEY, else no signing",
    )


def add_protocol_arguments(p: argparse.ArgumentParser) -> None:
    """``--timeout``, ``--retries`` (mission and command protocols), ``--heartbeat-timeout``."""
    p.add_argument(
        "--timeout", type=float, default=1.5, metavar="S", help="protocol timeout (s); default 1.5"
    )
    p.add_argument(
        "--retries", type=int, default=5, metavar="N", help="resends per message; default 5"
    )
    add_heartbeat_argument(p)


def add_heartbeat_argument(p: argparse.ArgumentParser) -> None:
    """``--heartbeat-timeout``."""
    p.add_argument(
        "--heartbeat-timeout",
        type=float,
        default=5.0,
        metavar="S",
        help="how long to wait for each vehicle's heartbeat (s); default 5",
    )


def fleet_urls(args: argparse.Namespace, n: int) -> list[str]:
    """One URL per UAV from ``--connect`` or ``--connect-base`` (a ParameterError if the
    count does not fit)."""
    from mission_export.link.connection import parse_url

    from ..errors import ParameterError

    if args.connect_base is not None:
        base = parse_url(args.connect_base)
        return [base.with_port_offset(k).url for k in range(n)]
    urls = [parse_url(u).url for u in args.connect]
    if len(urls) == 1:
        return urls * n
    if len(urls) != n:
        raise ParameterError(
            f"--connect: {len(urls)} URLs for {n} UAVs; give one per UAV in manifest order, "
            "or one shared by all"
        )
    return urls
