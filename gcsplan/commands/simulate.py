"""``gcsplan simulate``: fly an export folder on simulated vehicles and check the flight."""

from __future__ import annotations

import argparse
import sys

__all__ = ["register", "run"]


def register(sub: argparse._SubParsersAction) -> None:  # type: ignore[type-arg,unused-ignore]
    """Declare the subcommand and its arguments."""
    from mission_export.sim.modes import MODES

    p = sub.add_parser(
        "simulate",
        help="fly an exported fleet mission on simulated vehicles and check it",
        description="Start one simulated MAVLink vehicle per UAV at its home, upload and "
        "verify each mission and fence over UDP, arm, start all missions at one moment, fly "
        "them faster than real time, and check the telemetry against the plan: per zone the "
        "son's and fathers' measured entry and exit beside the plan, targets reached in "
        "order, closest approach to an inflated obstacle, largest speed, landing. Exit 0 if "
        "every check passes, 1 if one fails.",
    )
    p.add_argument("out", metavar="OUT", help="export folder (gcsplan export ... --out OUT)")
    p.add_argument(
        "--plan",
        metavar="PLAN.json",
        help="the plan OUT was exported from (gcsplan plan --json); default OUT/plan.json",
    )
    p.add_argument(
        "--speedup",
        type=float,
        default=40.0,
        metavar="K",
        help="simulated seconds per real second while flying (1..200); default 40",
    )
    p.add_argument(
        "--flavour",
        choices=("px4", "ardupilot"),
        help="vehicle flavour; default the firmware OUT was exported for",
    )
    p.add_argument(
        "--mode",
        default="mission",
        metavar="MODE",
        help=f"how the fleet flies: {', '.join(MODES)}; default mission",
    )
    p.add_argument(
        "--tolerance",
        type=float,
        default=5.0,
        metavar="S",
        help="largest difference between measured and planned zone entry/exit (s); default 5",
    )
    p.add_argument(
        "--rate",
        type=float,
        default=10.0,
        metavar="HZ",
        help="position telemetry rate (Hz of simulated time); default 10",
    )
    p.add_argument(
        "--status",
        type=float,
        default=60.0,
        metavar="S",
        help="simulated seconds between progress lines while flying (0: none); default 60",
    )
    p.add_argument(
        "--timeout",
        type=float,
        metavar="S",
        help="simulated seconds to wait for all landings; default mission time + 20 %% + 60 s",
    )
    p.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    """Run the subcommand: 0 if every check passes, 1 if one fails."""
    from mission_export.sim.check import CheckParams
    from mission_export.sim.fleet_run import SimParams
    from mission_export.sim.modes import get_mode
    from mission_export.sim.run import simulate
    from mission_export.sim.table import format_check

    get_mode(args.mode)  # an unknown mode is refused before anything starts
    params = SimParams(
        speedup=args.speedup,
        flavour=args.flavour,
        position_rate=args.rate,
        timeout=args.timeout,
        status_interval=args.status,
    )
    check = CheckParams(zone_tolerance=args.tolerance)
    print(f"simulating {args.out} in {args.mode} mode at {args.speedup:g}x", flush=True)
    result = simulate(args.out, args.plan, params, check, args.mode, out=sys.stdout)
    inputs = result.inputs
    print(
        f"flew {len(inputs.uavs)} UAVs of {inputs.plan.scenario.name!r} "
        f"({result.inputs.firmware} vehicles) in {result.wall_seconds:.1f} s real time"
    )
    print()
    print(format_check(result.check, inputs.plan.scenario.attribution))
    return 0 if result.passed else 1
