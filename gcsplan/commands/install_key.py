"""``gcsplan install-key``: put a MAVLink 2 signing key on every vehicle (SETUP_SIGNING), verified.

Reads the system ids from the export folder's ``fleet.json``, reaches one vehicle per UAV as
``upload`` does (``--connect`` / ``--connect-base``), sends each SETUP_SIGNING with the key of
``--key FILE`` (signed with ``--signing-key`` if the vehicles already sign), and proves the key
took by hearing each vehicle on a link that accepts only messages signed with the new key
(:mod:`mission_export.link.key_install`). One line per vehicle; exit 0 only if all verified.
"""

from __future__ import annotations

import argparse

from .vehicles import (
    add_fleet_arguments,
    add_heartbeat_argument,
    add_signing_argument,
    fleet_urls,
)

__all__ = ["register", "run"]


def register(sub: argparse._SubParsersAction) -> None:  # type: ignore[type-arg,unused-ignore]
    """Declare the subcommand and its arguments."""
    p = sub.add_parser(
        "install-key",
        help="install a MAVLink 2 signing key on each UAV's vehicle (SETUP_SIGNING), verified",
        description="Send every UAV's vehicle SETUP_SIGNING with the key of --key FILE (from "
        "gcsplan keygen), then listen to it on a link that accepts only messages signed with "
        "that key: a vehicle heard there signs with it. Send it over a link the autopilot "
        "takes keys on (PX4: USB by default). Vehicles that sign already are sent the "
        "message signed with their current key (--signing-key).",
    )
    add_fleet_arguments(p, "udpout:127.0.0.1:14540")
    p.add_argument("--key", required=True, metavar="FILE", help="the new key file to install")
    add_signing_argument(p)
    add_heartbeat_argument(p)
    p.add_argument(
        "--verify-timeout",
        type=float,
        default=3.0,
        metavar="S",
        help="how long to listen for the new key's signatures after each attempt (s); default 3",
    )
    p.add_argument(
        "--attempts", type=int, default=3, metavar="N", help="SETUP_SIGNING sent at most; default 3"
    )
    p.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    """Run the subcommand."""
    from concurrent.futures import ThreadPoolExecutor

    from mission_export.link.key_install import KeyInstallParams, install_key
    from mission_export.link.signing import key_fingerprint, read_key, resolve_key
    from mission_export.manifest import read_fleet_manifest

    from ..errors import ParameterError

    new = read_key(args.key)
    old = resolve_key(args.signing_key)
    params = KeyInstallParams(
        heartbeat_timeout=args.heartbeat_timeout,
        verify_timeout=args.verify_timeout,
        attempts=args.attempts,
    )
    _, uavs = read_fleet_manifest(args.out, args.uav)
    if not uavs:
        raise ParameterError(f"{args.out}: the manifest has no UAVs")
    urls = fleet_urls(args, len(uavs))
    print(
        f"installing key {key_fingerprint(new)} on {len(uavs)} vehicles"
        + (f" (our messages signed with key {key_fingerprint(old)})" if old else "")
    )
    with ThreadPoolExecutor(max_workers=min(16, len(uavs))) as pool:
        jobs = [
            pool.submit(install_key, url, u.sysid, new, f"uav {u.id}", old, params)
            for u, url in zip(uavs, urls, strict=True)
        ]
        results = [job.result() for job in jobs]
    for r in results:
        print(r.line())
    good = sum(r.verified for r in results)
    print(f"{good} of {len(results)} vehicles sign with key {key_fingerprint(new)}")
    return 0 if good == len(results) else 1
