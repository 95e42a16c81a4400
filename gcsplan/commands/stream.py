"""``gcsplan stream``: fly every UAV of an export folder by streaming its offboard setpoints.

Reads ``fleet.json`` and each UAV's setpoints CSV, connects to one vehicle per UAV, streams
SET_POSITION_TARGET_LOCAL_NED (position, velocity and acceleration feed-forward, yaw) to all of
them from one clock, switches each to offboard and arms it once the stream runs, starts every
track at one common t = 0 and lands each vehicle at the end of its track. One line per vehicle
shows its state while it flies; a vehicle that stops answering or leaves offboard is reported,
and ``--on-loss`` says what the others do. Exit 0 only if every vehicle flew its whole track.
"""

from __future__ import annotations

import argparse
import logging
import sys

from .vehicles import add_fleet_arguments, add_signing_argument, fleet_urls

__all__ = ["register", "run"]


def register(sub: argparse._SubParsersAction) -> None:  # type: ignore[type-arg,unused-ignore]
    """Declare the subcommand and its arguments."""
    p = sub.add_parser(
        "stream",
        help="fly the fleet by streaming offboard setpoints (MAVLink), all on one clock",
        description="Stream every UAV's setpoints (the export's CSVs) to its vehicle as "
        "SET_POSITION_TARGET_LOCAL_NED with velocity and acceleration feed-forward, switch "
        "each vehicle to offboard (PX4 OFFBOARD, ArduPilot GUIDED) and arm it once the stream "
        "runs, start all tracks at one t = 0, and land each vehicle at the end of its track. "
        "Exit 0 only if every vehicle flew its whole track, 1 otherwise, 2 on bad input.",
    )
    add_fleet_arguments(p)
    p.add_argument(
        "--rate",
        type=float,
        default=20.0,
        metavar="HZ",
        help="setpoints per second per vehicle (2..500; PX4 leaves offboard below 2); default 20",
    )
    p.add_argument(
        "--speedup",
        type=float,
        default=1.0,
        metavar="K",
        help="run the fleet clock K times faster than real time, for simulated vehicles "
        "started with the same --speedup (gcsplan autopilot); default 1",
    )
    p.add_argument(
        "--on-loss",
        choices=("continue", "hold-all"),
        default="continue",
        help="when a vehicle stops answering or leaves offboard: the others fly on "
        "(continue, default), or every vehicle is switched to HOLD by a mode change (hold-all)",
    )
    add_signing_argument(p)
    p.add_argument(
        "--heartbeat-timeout",
        type=float,
        default=3.0,
        metavar="S",
        help="a vehicle silent this long (s) is lost; default 3",
    )
    p.add_argument(
        "--connect-timeout",
        type=float,
        default=5.0,
        metavar="S",
        help="how long to wait for each vehicle's first heartbeat (s); default 5",
    )
    p.add_argument(
        "--prestream",
        type=float,
        default=1.5,
        metavar="S",
        help="seconds of setpoints before the switch to offboard; default 1.5",
    )
    p.add_argument(
        "--start-tolerance",
        type=float,
        default=2.0,
        metavar="M",
        help="largest horizontal distance between a vehicle's reported local position and "
        "the start of its track before engaging (m); farther, nobody takes off; 0 skips the "
        "check; default 2",
    )
    p.add_argument(
        "--progress",
        choices=("auto", "plain", "none"),
        default="auto",
        help="vehicle states on stderr: redrawn lines on a terminal (auto), plain lines, or none",
    )
    p.add_argument("--verbose", action="store_true", help="log every event on stderr")
    p.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    """Run the subcommand: 0 if every vehicle flew its track, 1 if not."""
    from mission_export.clock import ScaledClock, SystemClock
    from mission_export.link.connection import ConnectionParams
    from mission_export.link.offboard import StreamParams, stream_fleet
    from mission_export.link.offboard_source import tracks_from_manifest
    from mission_export.link.progress import ProgressDisplay
    from mission_export.link.signing import SigningParams, key_fingerprint, resolve_key

    from ..errors import ParameterError

    if not 2.0 <= args.rate <= 500.0:
        raise ParameterError(f"--rate: expected 2..500 Hz, got {args.rate:g}")
    if not args.speedup > 0:
        raise ParameterError(f"--speedup: expected a factor > 0, got {args.speedup!r}")
    tracks = tracks_from_manifest(args.out, args.uav)
    urls = fleet_urls(args, len(tracks))
    key = resolve_key(args.signing_key)
    signing = SigningParams(key) if key is not None else None
    params = StreamParams(
        rate=args.rate,
        prestream=args.prestream,
        start_tolerance=args.start_tolerance,
        heartbeat_timeout=args.heartbeat_timeout,
        on_loss=args.on_loss,
        connection=ConnectionParams(heartbeat_timeout=args.connect_timeout),
    )
    clock = SystemClock() if args.speedup == 1.0 else ScaledClock(args.speedup)
    if args.verbose:
        handler = logging.StreamHandler(sys.stderr)
        handler.setFormatter(logging.Formatter("%(asctime)s %(message)s", "%H:%M:%S"))
        log = logging.getLogger("mission_export.link.offboard")
        log.addHandler(handler)
        log.setLevel(logging.INFO)
    display = None
    if args.progress != "none":
        tty = False if args.progress == "plain" else None
        display = ProgressDisplay([t.name for t in tracks], sys.stderr, tty=tty, clock=clock)
    span = max(t.end for t in tracks) - min(t.start for t in tracks)
    print(
        f"streaming {len(tracks)} UAVs at {args.rate:g} Hz, {span:.1f} s of setpoints"
        + (f", signed (key {key_fingerprint(key)})" if key is not None else "")
        + (f", clock at {args.speedup:g}x" if args.speedup != 1.0 else ""),
        flush=True,
    )
    report = stream_fleet(tracks, urls, params, clock, display, signing)
    for line in report.lines():
        print(line)
    return 0 if report.ok else 1
