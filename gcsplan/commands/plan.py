"""``gcsplan plan``: routes, roles, synchronised schedule and trajectories of a scenario."""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence
from typing import Any

__all__ = ["format_plan", "register", "run"]


def register(sub: argparse._SubParsersAction) -> None:  # type: ignore[type-arg,unused-ignore]
    """Declare the subcommand and its arguments."""
    p = sub.add_parser(
        "plan",
        help="plan routes, son/father roles and the synchronised schedule",
        description="Plan a scenario: obstacle-free edge costs, target assignment with sons "
        "and fathers for the GNSS-challenging zones, and the timing that makes son and "
        "fathers enter and leave each zone together, then a minimum-snap trajectory per UAV "
        "within the speed and acceleration limits, clear of obstacles and of the other UAVs "
        "(Causa & Fasano 2018, Sections 3-6). Prints a table per UAV, the zone table (the "
        "paper's Table 1), the mission time, the trajectories' largest speed and acceleration, "
        "the minimum separation and the compute time of each stage.",
    )
    p.add_argument(
        "dir",
        nargs="?",
        default=None,
        help="scenario folder (or its scenario.toml), or the name of a shipped scenario; "
        "default: the shipped helsinki-centre",
    )
    p.add_argument("--uavs", type=int, metavar="M", help="fleet size (overrides the scenario)")
    p.add_argument("--json", metavar="PATH", help="write the plan as JSON to PATH")
    p.add_argument(
        "--report",
        metavar="OUT",
        help="write a mission report (report.md and PNG figures) into the folder OUT; "
        "needs matplotlib (the 'plot' extra)",
    )
    p.add_argument(
        "--no-improve",
        action="store_true",
        help="skip the improvement phase (the paper's insertion alone)",
    )
    p.add_argument(
        "--routes-only",
        action="store_true",
        help="stop after timing (Sections 3-5): no trajectories, nothing an exporter takes",
    )
    g = p.add_argument_group("GNSS-derived zones")
    g.add_argument(
        "--derive-zones",
        action="store_true",
        help="derive GNSS-challenging zones from the buildings and the sky at --time first",
    )
    g.add_argument("--time", help="mission time, ISO 8601 with a zone (with --derive-zones)")
    g.add_argument(
        "--coop",
        default="rf-ranging",
        choices=("rf-ranging", "camera"),
        help="cooperative sensor that sets the fathers a derived zone needs (default rf-ranging)",
    )
    p.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    """Run the subcommand."""
    from ..planning.pipeline import plan_mission, plan_routes
    from ..planning.plan_io import save_plan
    from ..scenario.load import load_scenario

    if args.report:
        from ..report.write import check_report_target

        check_report_target(args.report)  # refuse before planning, not after
    scenario = load_scenario(args.dir)
    if args.uavs is not None:
        scenario = scenario.with_uavs(args.uavs)
    if args.derive_zones:
        scenario = _derive_zones(scenario, args.time, args.coop)
    elif args.time:
        from ..errors import GcsplanError

        raise GcsplanError("--time is only used with --derive-zones")
    stage = plan_routes if args.routes_only else plan_mission
    plan = stage(scenario, improve=False if args.no_improve else None)
    if args.json:
        save_plan(plan, args.json)
    print(format_plan(plan))
    if args.json:
        print(f"\nplan written to {args.json}")
    if args.report:
        from ..report import write_report

        print(f"report written to {write_report(plan, args.report)}")
    return 0


def _derive_zones(scenario: Any, when: str | None, coop: str) -> Any:
    from ..errors import GnssError
    from ..gnss.geojson import derived_ids, features_path
    from ..gnss.regions import ZoneParams
    from ..gnss.timeutil import parse_utc
    from ..gnss.zones import analyse

    if not when:
        raise GnssError("--derive-zones needs --time (e.g. 2026-06-01T10:00:00Z)")
    analysis = analyse(
        scenario,
        parse_utc(when),
        zones=ZoneParams(coop=coop),
        replace_ids=derived_ids(features_path(scenario)),
    )
    for line in analysis.warnings:
        print(f"gcsplan: warning: {line}", file=sys.stderr)
    return analysis.scenario


def _table(headers: Sequence[str], rows: Sequence[Sequence[Any]], right: Sequence[bool]) -> str:
    cells = [[str(c) for c in r] for r in rows]
    widths = [max([len(h)] + [len(r[k]) for r in cells]) for k, h in enumerate(headers)]

    def line(values: Sequence[str]) -> str:
        return "  ".join(
            v.rjust(w) if rt else v.ljust(w)
            for v, w, rt in zip(values, widths, right, strict=True)
        ).rstrip()

    out = [line(headers), line(["-" * w for w in widths])]
    out += [line(r) for r in cells]
    return "\n".join(out)


def format_plan(plan: Any) -> str:
    """The text report of a FleetPlan: UAV table, zone table, mission time, stage timings."""
    from gcsplan.planning.summary import required_separation

    s = plan.scenario
    roles: dict[int, list[str]] = {u.id: [] for u in plan.uavs}
    for z in plan.zones:
        if z.son is not None:
            roles[z.son].append(f"son {z.id}")
        for f in z.fathers:
            roles[f.uav].append(f"father {z.id} ({f.mode})")
    lines = [
        f"Scenario {s.name}: {len(s.targets)} targets, {len(s.zones)} challenging zones, "
        f"{len(plan.uavs)} UAVs (v_cruise {s.cruise_speed:g} m/s, v_chall "
        f"{s.challenging_speed:g} m/s)",
        "",
    ]
    rows = [
        (u.id, "-".join(u.target_ids) or "-", f"{u.path_length:.1f}", f"{u.flight_time:.2f}",
         ", ".join(roles[u.id]) or "-")
        for u in plan.uavs
    ]
    lines.append(_table(("UAV", "Targets in order", "Path m", "Flight s", "Roles"), rows,
                        (True, False, True, True, False)))
    zrows = []
    served = sorted((z for z in plan.zones if z.son is not None), key=lambda z: z.entry)
    for z in served:
        zrows.append((z.id, ",".join(str(f) for f in z.father_ids), z.son, f"{z.entry:.2f}",
                      f"{z.exit:.2f}"))
    for z in plan.zones:
        if z.son is None:
            zrows.append((z.id, "-", "-", "-", "-"))
    if zrows:
        lines += ["", "Challenging zones, in the order they are served (paper Table 1):"]
        lines.append(_table(("Zone", "Father(s) ID", "Son ID", "Arrival s", "Exit s"), zrows,
                            (False, False, True, True, True)))
    lines += ["", f"Mission time (longest flight): {plan.mission_time:.2f} s"]
    flown = [u for u in plan.uavs if u.trajectory is not None]
    if flown:
        lines += ["", "Trajectories (minimum snap, limits checked on the whole flight):"]
        frows = [
            (u.id, f"{u.max_speed:.2f}", f"{s.cruise_speed:g}", f"{u.max_acceleration:.2f}",
             f"{s.max_acceleration:g}", sum(1 for w in u.waypoints if w.kind == "vertex"))
            for u in flown
        ]
        lines.append(_table(("UAV", "Max speed m/s", "Limit", "Max accel m/s2", "Limit",
                             "Added vertices"), frows, (True,) * 6))
        if plan.min_separation is not None:
            lines.append(f"Minimum separation between UAVs: {plan.min_separation:.2f} m "
                         f"(required {required_separation(plan):g} m)")
        for w in plan.metrics.get("warnings", []):
            lines.append(f"warning: {w}")
    lines.append("")
    trows = [(k, f"{v * 1e3:.1f}") for k, v in plan.timings.items()]
    trows.append(("total", f"{sum(plan.timings.values()) * 1e3:.1f}"))
    lines.append(_table(("Stage", "Compute ms"), trows, (False, True)))
    if s.attribution:
        lines += ["", s.attribution]
    return "\n".join(lines)
