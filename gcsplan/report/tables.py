"""Markdown tables of a FleetPlan: per UAV, per zone (the paper's Table 1), stages, limits.

Each function returns the table as a string of GitHub-flavoured markdown lines
(no trailing newline). Lengths are metres, times seconds, speeds m/s,
accelerations m/s^2.
"""

from __future__ import annotations

from collections.abc import Sequence

from ..planning.model import FleetPlan
from .analysis import Separation, UavLimits, flown_length, zone_roles

__all__ = [
    "STAGE_ORDER",
    "limits_table",
    "markdown_table",
    "separation_text",
    "stage_table",
    "uav_table",
    "zone_table",
]

STAGE_ORDER = ("edges", "assignment", "improve", "fathers", "slots", "timing", "trajectory")
"""The pipeline's stages in the order they run; other recorded stages follow."""


def _cell(value: object) -> str:
    return str(value).replace("|", "\\|").replace("\n", " ")


def markdown_table(
    headers: Sequence[str], rows: Sequence[Sequence[object]], align: str | None = None
) -> str:
    """A markdown table; ``align`` has one letter per column, ``l`` or ``r`` (default: left)."""
    spec = align or "l" * len(headers)
    if len(spec) != len(headers):
        raise ValueError(f"align: expected {len(headers)} letters, got {spec!r}")
    rule = {"l": "---", "r": "---:", "c": ":---:"}
    lines = [
        "| " + " | ".join(_cell(h) for h in headers) + " |",
        "|" + "|".join(rule[c] for c in spec) + "|",
    ]
    for row in rows:
        if len(row) != len(headers):
            raise ValueError(f"row {row!r}: expected {len(headers)} cells")
        lines.append("| " + " | ".join(_cell(c) for c in row) + " |")
    return "\n".join(lines)


def _zones_of(plan: FleetPlan, uav: int, role: str) -> str:
    names = [r.zone for r in zone_roles(plan).get(uav, []) if r.role == role]
    return ", ".join(names) or "-"


def uav_table(plan: FleetPlan) -> str:
    """One row per UAV: targets, route and flown length, flight time, son and father zones."""
    rows = []
    for u in plan.uavs:
        targets = u.target_ids
        flown = f"{flown_length(u):.1f}" if u.trajectory is not None else "-"
        rows.append(
            [
                u.id,
                len(targets),
                ", ".join(targets) or "-",
                f"{u.path_length:.1f}",
                flown,
                f"{u.flight_time:.2f}",
                _zones_of(plan, u.id, "son"),
                _zones_of(plan, u.id, "father"),
            ]
        )
    headers = [
        "UAV",
        "targets",
        "target ids (in order)",
        "route length, m",
        "flown length, m",
        "flight time, s",
        "son of",
        "father of",
    ]
    return markdown_table(headers, rows, "rrlrrrll")


def zone_table(plan: FleetPlan) -> str:
    """The paper's Table 1: zone, father ids, son id, arrival and exit time.

    Zones are sorted in the order the UAVs pass through them; zones with no
    targets (obstacles for everyone) come last with dashes.
    """
    served = sorted(
        (z for z in plan.zones if z.son is not None and z.entry is not None),
        key=lambda z: (z.entry, z.id),
    )
    rows: list[list[object]] = []
    for z in served:
        fathers = ", ".join(f"{f.uav} ({f.mode}, {f.face})" for f in z.fathers) or "-"
        assert z.entry is not None and z.exit is not None
        rows.append([z.id, fathers, z.son, f"{z.entry:.2f}", f"{z.exit:.2f}"])
    for z in plan.zones:
        if z not in served:
            rows.append([z.id, "-", "-", "-", "-"])
    headers = ["zone", "father(s) (mode, face)", "son", "arrival time, s", "exit time, s"]
    return markdown_table(headers, rows, "llrrr")


def stage_table(plan: FleetPlan) -> str:
    """Compute time of every planning stage and their total, seconds."""
    names = [s for s in STAGE_ORDER if s in plan.timings]
    names += [s for s in plan.timings if s not in names]
    rows: list[list[object]] = [[s, f"{plan.timings[s]:.3f}"] for s in names]
    rows.append(["**total**", f"**{sum(plan.timings[s] for s in names):.3f}**"])
    return markdown_table(["stage", "compute time, s"], rows, "lr")


def _verdict(ok: bool | None) -> str:
    return "n/a" if ok is None else ("ok" if ok else "**EXCEEDED**")


def limits_table(limits: Sequence[UavLimits]) -> str:
    """Largest speed, son speed in zone and acceleration of each UAV against the limits."""
    rows = []
    for lim in limits:
        zone = (
            f"{lim.max_zone_speed:.3f} (zone {lim.zone}) / {lim.challenging_speed:g}"
            if lim.max_zone_speed is not None
            else "-"
        )
        acc = (
            f"{lim.max_acceleration:.3f} / {lim.acceleration_limit:g}"
            if lim.max_acceleration is not None
            else f"n/a / {lim.acceleration_limit:g}"
        )
        verdicts = [
            _verdict(lim.speed_ok),
            _verdict(lim.zone_speed_ok),
            _verdict(lim.acceleration_ok),
        ]
        rows.append(
            [
                lim.uav,
                f"{lim.max_speed:.3f} / {lim.cruise_speed:g}",
                f"{lim.max_speed_time:.1f}",
                zone,
                acc,
                ", ".join(verdicts),
            ]
        )
    headers = [
        "UAV",
        "max speed / v_cruise, m/s",
        "at t, s",
        "max son speed in zone / v_chall, m/s",
        "max acceleration / limit, m/s²",
        "speed, zone speed, acceleration",
    ]
    return markdown_table(headers, rows, "rrrrrl")


def separation_text(sep: Separation | None, required: float) -> str:
    """One sentence on the closest approach of two UAVs against the required separation."""
    if sep is None:
        return "Only one UAV: no separation to report."
    parts = []
    if sep.uav_a is not None:
        parts.append(f"UAV {sep.uav_a} and UAV {sep.uav_b}")
    if sep.time is not None:
        parts.append(f"t = {sep.time:.1f} s")
    detail = f" ({', '.join(parts)})" if parts else ""
    how = "planner's check" if sep.source == "plan" else "sampled every 0.1 s on the waypoint legs"
    verdict = "at least" if sep.distance >= required - 1e-9 else "**below**"
    return (
        f"Minimum separation between any two UAVs: **{sep.distance:.2f} m**{detail}, "
        f"{verdict} the required {required:g} m ({how})."
    )
