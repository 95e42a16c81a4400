"""``gcsplan export``: a plan (or a scenario, planned first) -> an export folder for autopilots."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any

__all__ = ["register", "run"]


def register(sub: argparse._SubParsersAction) -> None:  # type: ignore[type-arg,unused-ignore]
    """Declare the subcommand and its arguments."""
    p = sub.add_parser(
        "export",
        help="write QGroundControl, Mission Planner, setpoint and manifest files for a fleet",
        description="Export a plan into one folder: per UAV a QGroundControl .plan, a Mission "
        "Planner .waypoints and a setpoints CSV; fleet.json (manifest with planned times), "
        "routes.geojson and plan.json (the plan exported, which gcsplan simulate checks the "
        "flight against). The folder is written under a temporary name and renamed at the end.",
    )
    p.add_argument(
        "source",
        nargs="?",
        default=None,
        metavar="DIR | PLAN.json",
        help="a plan JSON (gcsplan plan --json), or a scenario folder or shipped scenario name "
        "to plan first; default: the shipped default scenario",
    )
    p.add_argument("--out", required=True, metavar="OUT", help="output folder")
    p.add_argument("--uavs", type=int, metavar="M", help="fleet size when planning a scenario")
    p.add_argument("--force", action="store_true", help="replace OUT if it is not empty")
    p.add_argument(
        "--firmware",
        choices=("px4", "ardupilot"),
        default="px4",
        help="firmwareType and home handling (ArduPilot missions hold home as item 0); default px4",
    )
    p.add_argument(
        "--sync",
        choices=("speeds", "delays"),
        default="speeds",
        help="speeds: timing by DO_CHANGE_SPEED only; delays: also a NAV_DELAY "
        "until each zone entry's UTC time (needs --start-utc); default speeds",
    )
    p.add_argument(
        "--start-utc",
        metavar="TIME",
        help="UTC instant of mission time 0, ISO 8601 with a zone, e.g. 2025-06-01T10:00:00Z",
    )
    p.add_argument(
        "--tolerance",
        type=float,
        default=1.0,
        metavar="M",
        help="largest distance between a straight leg and the trajectory (m); default 1",
    )
    p.add_argument(
        "--rate", type=float, default=20.0, metavar="HZ", help="setpoint rate (Hz); default 20"
    )
    p.add_argument(
        "--alt-frame",
        choices=("relative", "amsl"),
        default="relative",
        help="mission altitudes relative to each UAV's home (default) or AMSL",
    )
    p.add_argument(
        "--accel",
        type=float,
        metavar="M/S2",
        help="acceleration the commanded speeds assume; default the plan's limit",
    )
    p.add_argument(
        "--takeoff-alt",
        type=float,
        default=2.5,
        metavar="M",
        help="lowest takeoff altitude above the slot; a plan that climbs from its slot on a "
        "slope is joined at this height (default 2.5 m)",
    )
    p.add_argument(
        "--sync-margin",
        type=float,
        default=2.0,
        metavar="S",
        help="with --sync delays: arrive this long before each release, as flown with the "
        "speed model (a UAV late for a time-of-day NAV_DELAY would wait a day); default 2 s",
    )
    p.add_argument(
        "--track-margin",
        type=float,
        default=0.15,
        metavar="M",
        help="clearance kept from the plan's inflated obstacles where the trajectory leaves "
        "room, for the vehicles' tracking errors (0: none); default 0.15 m",
    )
    p.add_argument(
        "--stop-hold",
        type=float,
        metavar="S",
        help="hold at points where the plan rests without holding (a waypoint without a hold "
        "is flown through); default 0.1 s for PX4, 1 s for ArduPilot",
    )
    p.add_argument(
        "--sysids",
        metavar="ID,ID,...",
        help="MAVLink system id of each UAV's vehicle, in UAV order (UAV 1 first); default "
        "the UAV ids 1, 2, ...",
    )
    p.set_defaults(run=run)


def _sysids(text: str | None, plan: Any) -> dict[int, int]:
    """``--sysids`` as {uav id: sysid}: one distinct id in 1..255 per UAV of the plan."""
    from ..errors import ParameterError

    if text is None:
        return {}
    ids = [u.id for u in plan.uavs]
    try:
        values = [int(v) for v in text.split(",")]
    except ValueError:
        raise ParameterError(f"--sysids {text!r}: expected integers separated by commas") from None
    if len(values) != len(ids):
        raise ParameterError(f"--sysids: {len(values)} ids for {len(ids)} UAVs {ids}")
    bad = [v for v in values if not 1 <= v <= 255]
    if bad:
        raise ParameterError(f"--sysids: {bad[0]} is not a MAVLink system id (1..255)")
    if len(set(values)) != len(values):
        raise ParameterError(f"--sysids: ids must be distinct, got {values}")
    return dict(zip(ids, values, strict=True))


def _start_time(text: str | None) -> Any:
    from datetime import datetime

    from ..errors import ParameterError

    if text is None:
        return None
    try:
        t = datetime.fromisoformat(text)
    except ValueError:
        raise ParameterError(
            f"--start-utc: {text!r} is not an ISO 8601 time (e.g. 2025-06-01T10:00:00Z)"
        ) from None
    if t.utcoffset() is None:
        raise ParameterError(f"--start-utc: {text!r} has no time zone (add Z for UTC)")
    return t


def _plan_from(source: str | None, uavs: int | None) -> Any:
    from ..errors import ExportError

    path = Path(source) if source is not None else None
    if path is not None and path.is_file() and path.suffix.lower() == ".json":
        from ..planning.plan_io import load_plan

        plan = load_plan(path)
        if uavs is not None and uavs != len(plan.uavs):
            raise ExportError(
                f"--uavs {uavs}: {path} is a plan for {len(plan.uavs)} UAVs; --uavs applies "
                "when planning a scenario folder"
            )
        return plan
    import importlib

    try:
        pipeline = importlib.import_module("gcsplan.planning.pipeline")
    except ModuleNotFoundError as exc:
        if exc.name != "gcsplan.planning.pipeline":
            raise
        pipeline = None
    plan_mission = getattr(pipeline, "plan_mission", None)
    if plan_mission is None:
        raise ExportError(
            "planning a scenario from 'gcsplan export' is not available in this build; plan it "
            "with 'gcsplan plan DIR --json PLAN.json', then run 'gcsplan export PLAN.json'"
        )
    from ..scenario.load import load_scenario, shipped_scenarios

    target: Any = source
    if source is not None and not Path(source).exists():
        target = shipped_scenarios().get(source, source)
    scenario = load_scenario(target)
    if uavs is not None:
        scenario = scenario.with_uavs(uavs)
    return plan_mission(scenario)


def run(args: argparse.Namespace) -> int:
    """Run the subcommand."""
    from mission_export.export import ExportParams, export_fleet
    from mission_export.sampling import SamplingParams

    sampling = SamplingParams(
        tolerance=args.tolerance,
        firmware=args.firmware,
        alt_frame=args.alt_frame,
        sync=args.sync,
        start_utc=_start_time(args.start_utc),
        acceleration=args.accel,
        sync_margin=args.sync_margin,
        takeoff_alt=args.takeoff_alt,
        track_margin=args.track_margin,
        stop_hold=args.stop_hold,
    )
    plan = _plan_from(args.source, args.uavs)
    params = ExportParams(sampling=sampling, rate=args.rate, sysids=_sysids(args.sysids, plan))
    result = export_fleet(plan, args.out, params, force=args.force)
    roles: dict[int, list[str]] = {}
    for z in plan.zones:
        if z.son is not None:
            roles.setdefault(z.son, []).append(f"{z.id} son")
        for f in z.fathers:
            roles.setdefault(f.uav, []).append(f"{z.id} father ({f.mode})")
    s = sampling
    print(
        f"exported {len(result.missions)} UAVs of {plan.scenario.name!r} to {result.out}/ "
        f"({s.firmware}, {s.alt_frame} altitudes, sync by {s.sync}, tolerance {s.tolerance:g} m)"
    )
    print(f"{'UAV':>4} {'items':>6} {'flight s':>9} {'climb m/s':>10} {'max cmd m/s':>12}  roles")
    for m in result.missions:
        fast = m.extra.get("max_commanded_speed", 0.0)
        print(
            f"{m.uav:>4} {len(m.items):>6} {m.flight_time:>9.1f} {m.climb_rate:>10.2f} "
            f"{fast:>12.2f}  {', '.join(roles.get(m.uav, [])) or '-'}"
        )
    if result.idle:
        print("idle (nothing to fly, no files): UAV " + ", ".join(map(str, result.idle)))
    print("wrote: " + " ".join(result.files))
    if plan.scenario.attribution:
        print(f"data: {plan.scenario.attribution}")
    warnings = list(result.warnings)
    if s.sync == "delays" and s.firmware == "px4":
        warnings.append(
            "--sync delays uses time-of-day NAV_DELAYs (param1 -1), which ArduPilot implements; "
            "check that your PX4 version honours them, or it will not wait at sync points"
        )
    for w in warnings:
        print(f"gcsplan: warning: {w}", file=sys.stderr)
    return 0
