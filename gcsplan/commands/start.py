"""``gcsplan start``: start every UAV's uploaded mission at one moment, once all are ready.

Connects to one vehicle per UAV of an export folder (as ``gcsplan upload`` does), checks that
each holds this export's mission and stands at its home, arms all of them and sends
MAV_CMD_MISSION_START to all in one burst (:mod:`mission_export.link.fleet_start`). If any
vehicle fails a check or refuses to arm, none is started. Exit 0 only if every mission started.
"""

from __future__ import annotations

import argparse
import sys

from .vehicles import (
    add_fleet_arguments,
    add_protocol_arguments,
    add_signing_argument,
    fleet_urls,
)

__all__ = ["register", "run"]


def register(sub: argparse._SubParsersAction) -> None:  # type: ignore[type-arg,unused-ignore]
    """Declare the subcommand and its arguments."""
    p = sub.add_parser(
        "start",
        help="check, arm and start every UAV's uploaded mission at one moment",
        description="Check that every vehicle holds its UAV's mission from the export folder "
        "and stands at its home (launch slot), then arm all and send MAV_CMD_MISSION_START to "
        "all at one moment, so that the mission time t = 0 is common to the fleet. If a "
        "vehicle fails a check or refuses to arm, none is started (armed ones are disarmed). "
        "Prints one line per vehicle; exit 0 only if every mission started.",
    )
    add_fleet_arguments(p)
    p.add_argument(
        "--home-tolerance",
        type=float,
        default=2.0,
        metavar="M",
        help="largest horizontal distance between a vehicle and its home in the manifest (m); "
        "0 skips the check; default 2",
    )
    add_signing_argument(p)
    add_protocol_arguments(p)
    p.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    """Run the subcommand."""
    from mission_export.link.connection import ConnectionParams
    from mission_export.link.fleet_start import StartParams, start_fleet
    from mission_export.link.fleet_upload import VehiclePlan
    from mission_export.link.signing import SigningParams, resolve_key
    from mission_export.link.transfer import TransferParams

    from ..errors import ParameterError
    from .upload import read_fleet

    entries = read_fleet(args.out, args.uav)
    if not entries:
        raise ParameterError(f"{args.out}: the manifest has no UAVs")
    urls = fleet_urls(args, len(entries))
    key = resolve_key(args.signing_key)
    params = StartParams(
        transfer=TransferParams(timeout=args.timeout, retries=args.retries),
        connection=ConnectionParams(heartbeat_timeout=args.heartbeat_timeout),
        home_tolerance=args.home_tolerance,
        signing=None if key is None else SigningParams(key),
    )
    plans = [
        VehiclePlan(
            f"uav {e.uav}", e.sysid, url, e.mission, skip_home_item=e.firmware == "ardupilot"
        )
        for e, url in zip(entries, urls, strict=True)
    ]
    outcomes = start_fleet(
        plans,
        [e.home for e in entries],
        params,
        say=lambda line: print(line, file=sys.stderr, flush=True),
    )
    for o in outcomes:
        print(o.line())
    good = sum(o.ok for o in outcomes)
    print(f"{good} of {len(outcomes)} missions started")
    return 0 if good == len(outcomes) else 1
