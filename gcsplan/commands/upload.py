"""``gcsplan upload``: put each UAV's mission and fence on its vehicle over MAVLink, and prove it.

Reads the export folder's ``fleet.json`` and each UAV's QGroundControl ``.plan``, connects to one
vehicle per UAV (``--connect`` URLs in manifest order, or ``--connect-base`` with one port per
UAV), uploads mission and fence to all vehicles in parallel, reads both back and compares them
with what was sent. One line per vehicle says verified or FAILED (with the vehicle's mission
state: unknown after a failed upload); the exit status is 0 only if every vehicle verified.
"""

from __future__ import annotations

import argparse
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from .vehicles import (
    add_fleet_arguments,
    add_protocol_arguments,
    add_signing_argument,
    fleet_urls,
)

__all__ = ["FleetEntry", "read_fleet", "register", "run"]


def register(sub: argparse._SubParsersAction) -> None:
    """Declare the subcommand and its arguments."""
    p = sub.add_parser(
        "upload",
        help="upload and verify each UAV's mission and fence on its vehicle (MAVLink)",
        description="Upload every UAV's mission and geofence from an export folder to its "
        "vehicle over MAVLink (mission protocol), vehicles in parallel; read both back and "
        "compare them with what was sent. Prints one verified/FAILED line per vehicle; exits 0 "
        "only if all are verified.",
    )
    add_fleet_arguments(p, "udpout:127.0.0.1:14540")
    add_signing_argument(p)
    p.add_argument("--no-fence", action="store_true", help="upload the missions only")
    add_protocol_arguments(p)
    p.add_argument(
        "--attempts",
        type=int,
        default=2,
        metavar="N",
        help="whole upload-and-verify attempts after a timeout or mismatch; default 2",
    )
    p.add_argument(
        "--parallel", type=int, default=32, metavar="N", help="vehicles served at once; default 32"
    )
    p.add_argument(
        "--progress",
        choices=("auto", "plain", "none"),
        default="auto",
        help="progress on stderr: redrawn lines on a terminal (auto), plain lines, or none",
    )
    p.set_defaults(run=run)


@dataclass(frozen=True)
class FleetEntry:
    """One UAV of an export folder, as items ready to upload."""

    uav: int
    sysid: int
    firmware: str | None
    mission: tuple[Any, ...]
    fence: tuple[Any, ...]
    rally: tuple[Any, ...]
    home: tuple[float, float, float]
    """(lat deg, lon deg, alt m AMSL) of the UAV's home, from the manifest."""


def read_fleet(out: str | Path, only: list[int] | None = None) -> list[FleetEntry]:
    """The upload lists of an export folder (manifest order), from ``fleet.json`` and ``.plan``.

    ArduPilot plans get their home as item 0 (as QGroundControl and MAVSDK do on loading).

    Raises
    ------
    FormatError
        A missing or malformed manifest or plan file (the message names it).
    ParameterError
        ``only`` names a UAV the manifest does not have.
    """
    from mission_export.manifest import read_fleet_manifest
    from mission_export.qgc_plan import read_qgc_plan

    manifest, uavs = read_fleet_manifest(out, only)
    entries = []
    for u in uavs:
        plan = read_qgc_plan(manifest.file(u.id, "plan"))
        entries.append(
            FleetEntry(
                u.id,
                u.sysid,
                plan.firmware,
                plan.upload_items(),
                plan.fence,
                plan.rally,
                (u.home_lat, u.home_lon, u.home_alt_amsl),
            )
        )
    return entries


def run(args: argparse.Namespace) -> int:
    """Run the subcommand."""
    from mission_export.link.connection import ConnectionParams
    from mission_export.link.fleet_upload import FleetUploadParams, VehiclePlan, upload_fleet
    from mission_export.link.progress import ProgressDisplay
    from mission_export.link.signing import SigningParams, resolve_key
    from mission_export.link.transfer import TransferParams

    from ..errors import ParameterError

    entries = read_fleet(args.out, args.uav)
    if not entries:
        raise ParameterError(f"{args.out}: the manifest has no UAVs")
    urls = fleet_urls(args, len(entries))
    if args.parallel < 1:
        raise ParameterError(f"--parallel: expected at least 1, got {args.parallel}")
    params = FleetUploadParams(
        transfer=TransferParams(timeout=args.timeout, retries=args.retries, attempts=args.attempts),
        connection=ConnectionParams(heartbeat_timeout=args.heartbeat_timeout),
        max_parallel=args.parallel,
        with_fence=not args.no_fence,
        signing=None if (key := resolve_key(args.signing_key)) is None else SigningParams(key),
    )
    plans = [
        VehiclePlan(
            f"uav {e.uav}",
            e.sysid,
            url,
            e.mission,
            e.fence,
            e.rally,
            skip_home_item=e.firmware == "ardupilot",
        )
        for e, url in zip(entries, urls, strict=True)
    ]
    display = None
    if args.progress != "none":
        tty = False if args.progress == "plain" else None
        display = ProgressDisplay([p.name for p in plans], sys.stderr, tty=tty)
    outcomes = upload_fleet(plans, params, display=display)
    for o in outcomes:
        print(o.line())
    good = sum(o.ok for o in outcomes)
    print(f"{good} of {len(outcomes)} vehicles verified")
    return 0 if good == len(outcomes) else 1
