"""``gcsplan autopilot``: run one simulated vehicle (a real MAVLink 2 peer on UDP) until Ctrl-C."""

from __future__ import annotations

import argparse
import logging
import signal
import sys
from types import FrameType

from ..errors import ParameterError

__all__ = ["register", "run"]


def register(sub: argparse._SubParsersAction) -> None:
    """Declare the subcommand and its arguments."""
    p = sub.add_parser(
        "autopilot",
        help="run a simulated PX4- or ArduPilot-style vehicle on a UDP port",
        description="A simulated multicopter speaking MAVLink 2 over UDP: heartbeat and "
        "telemetry, arming and modes, the mission protocol (upload, download, clear), "
        "mission flying in AUTO. Point a ground station (QGroundControl, MAVSDK, "
        "'gcsplan upload') at it. Runs until Ctrl-C.",
    )
    p.add_argument(
        "--listen",
        default="udpin:127.0.0.1:14540",
        metavar="URL",
        help="udpin:HOST:PORT to listen (answers whoever talks to it) or udpout:HOST:PORT to "
        "send to a ground station; default udpin:127.0.0.1:14540",
    )
    p.add_argument("--sysid", type=int, default=1, metavar="N", help="MAVLink system id; default 1")
    p.add_argument(
        "--flavour",
        default="px4",
        metavar="NAME",
        help="px4 (atomic mission storage, PX4 modes) or ardupilot (in-place storage, "
        "ArduCopter modes, item 0 is home); default px4",
    )
    p.add_argument(
        "--storage",
        choices=("atomic", "in-place"),
        help="override the flavour's mission storage behaviour",
    )
    p.add_argument(
        "--loss",
        default=None,
        metavar="P",
        help="lossy link: drop probability P both ways, or drop=P,dup=P,reorder=P",
    )
    p.add_argument("--seed", type=int, default=0, help="seed of the lossy link; default 0")
    p.add_argument(
        "--speedup",
        type=float,
        default=1.0,
        metavar="K",
        help="run physics, telemetry and timeouts K times faster than real time; default 1",
    )
    p.add_argument(
        "--home",
        default=None,
        metavar="LAT,LON,ALT",
        help="home and start position: degrees, degrees, metres AMSL; default Helsinki",
    )
    p.add_argument(
        "--rate",
        type=float,
        default=10.0,
        metavar="HZ",
        help="GLOBAL_POSITION_INT / LOCAL_POSITION_NED rate (simulated Hz); default 10",
    )
    p.add_argument(
        "--signing-key",
        metavar="FILE",
        help="MAVLink 2 signing key file (gcsplan keygen): sign everything and refuse unsigned "
        "or wrongly signed messages; default the file named by $GCSPLAN_SIGNING_KEY, else none",
    )
    p.add_argument("--quiet", action="store_true", help="do not print protocol events")
    p.set_defaults(run=run)


def _parse_home(text: str) -> tuple[float, float, float]:
    parts = text.split(",")
    try:
        if len(parts) != 3:
            raise ValueError
        lat, lon, alt = (float(x) for x in parts)
    except ValueError:
        raise ParameterError(f"--home {text!r}: expected LAT,LON,ALT (three numbers)") from None
    return lat, lon, alt


def _interrupt(signum: int, frame: FrameType | None) -> None:
    raise KeyboardInterrupt


def run(args: argparse.Namespace) -> int:
    """Run the vehicle in this thread until interrupted; exit status 0 on Ctrl-C or SIGTERM."""
    from mission_export.autopilot import Vehicle, VehicleParams, VehicleRunner
    from mission_export.autopilot.params import DEFAULT_HOME
    from mission_export.clock import ScaledClock
    from mission_export.link.lossy import parse_loss
    from mission_export.link.signing import SigningParams, resolve_key

    if not args.speedup > 0:
        raise ParameterError(f"--speedup: expected a factor > 0, got {args.speedup!r}")
    loss = parse_loss(args.loss) if args.loss is not None else None
    key = resolve_key(args.signing_key)
    params = VehicleParams(
        sysid=args.sysid,
        flavour=args.flavour,
        storage=args.storage,
        home=_parse_home(args.home) if args.home is not None else DEFAULT_HOME,
        position_rate=args.rate,
        uplink_loss=loss,
        downlink_loss=loss,
        seed=args.seed,
        signing=SigningParams(key) if key is not None else None,
    )
    if not args.quiet:
        handler = logging.StreamHandler(sys.stderr)
        handler.setFormatter(logging.Formatter("%(asctime)s vehicle %(message)s", "%H:%M:%S"))
        log = logging.getLogger("mission_export.autopilot")
        log.addHandler(handler)
        log.setLevel(logging.INFO)
    vehicle = Vehicle(params, ScaledClock(args.speedup), args.listen)
    runner = VehicleRunner([vehicle])
    previous = signal.signal(signal.SIGTERM, _interrupt)
    if vehicle.kind == "udpout":  # sending to a ground station from an OS-chosen port
        where = f"udpout to {args.listen.split(':', 1)[1]} (from port {vehicle.port})"
    else:
        where = f"udpin:{vehicle.host}:{vehicle.port}"
    print(
        f"gcsplan autopilot: {params.flavour} vehicle sysid {params.sysid} on {where}, "
        f"speedup {args.speedup:g}"
        f"{', signed' if key is not None else ''}; Ctrl-C stops",
        flush=True,
    )
    try:
        runner.run_forever()
    except KeyboardInterrupt:
        print("gcsplan autopilot: stopped", flush=True)
    finally:
        signal.signal(signal.SIGTERM, previous)
        vehicle.close()
    return 0
