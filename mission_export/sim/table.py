"""The printed check of a simulated flight: zone table, then per-UAV targets, clearance, speed.

Zone rows follow the order the zones are served; times are seconds from the mission start,
deltas flown minus planned. A failed row ends with ``FAIL``; the last line says PASSED or
lists what failed.
"""

from __future__ import annotations

from collections.abc import Sequence

from .check import FlightCheck

__all__ = ["format_check"]


def _t(v: float | None) -> str:
    return "-" if v is None else f"{v:.1f}"


def _d(flown: float | None, planned: float) -> str:
    return "-" if flown is None else f"{flown - planned:+.1f}"


def _table(headers: Sequence[str], rows: Sequence[Sequence[str]]) -> list[str]:
    widths = [max([len(h)] + [len(r[k]) for r in rows]) for k, h in enumerate(headers)]

    def line(cells: Sequence[str]) -> str:
        last = len(cells) - 1
        out = [
            c.ljust(w) if k in (0, last) else c.rjust(w)
            for k, (c, w) in enumerate(zip(cells, widths, strict=True))
        ]
        return "  ".join(out).rstrip()

    return [line(headers), line(["-" * w for w in widths]), *(line(r) for r in rows)]


def _ok(flag: bool) -> str:
    return "ok" if flag else "FAIL"


def _verdict(flags: dict[str, bool]) -> str:
    bad = [name for name, good in flags.items() if not good]
    return "ok" if not bad else "FAIL " + ",".join(bad)


def format_check(check: FlightCheck, attribution: str | None = None) -> str:
    """The check as text (see the module docstring)."""
    lines: list[str] = []
    if check.zones:
        tol = check.zones[0].tolerance
        lines.append(f"Challenging zones: measured entry and exit beside the plan (±{tol:g} s)")
        rows = [
            [
                z.zone,
                f"uav{z.uav}",
                z.role,
                _t(z.planned_in),
                _t(z.flown_in),
                _d(z.flown_in, z.planned_in),
                _t(z.planned_out),
                _t(z.flown_out),
                _d(z.flown_out, z.planned_out),
                _ok(z.ok),
            ]
            for z in check.zones
        ]
        lines += _table(
            ["zone", "uav", "role", "plan in", "flown in", "Δ", "plan out", "flown out", "Δ", ""],
            rows,
        )
        lines.append("")
    lines.append(
        "Per UAV: targets reached in order (miss m: the worst closest approach to one), "
        "clearance to the inflated obstacles, speed, landing"
    )
    rows = []
    for o, s, land in zip(check.obstacles, check.speeds, check.landings, strict=True):
        mine = [t for t in check.targets if t.uav == o.uav]
        reached = sum(t.ok for t in mine)
        worst = max((t.miss for t in mine if t.ok), default=None)
        zone = "-" if s.zone_speed is None else f"{s.zone_speed:.2f}/{s.zone_limit:g}"
        clear = "-" if o.obstacle is None else f"{o.clearance:.2f} {o.obstacle}"
        rows.append(
            [
                f"uav{o.uav}",
                f"{reached}/{len(mine)}",
                "-" if worst is None else f"{worst:.2f}",
                clear,
                f"{s.max_speed:.2f}/{s.limit:g}",
                zone,
                _t(land.flown),
                _t(land.planned),
                _verdict(
                    {
                        "targets": reached == len(mine),
                        "clearance": o.ok,
                        "speed": s.ok,
                        "landing": land.ok,
                    }
                ),
            ]
        )
    lines += _table(
        [
            "uav",
            "targets",
            "miss m",
            "clearance m",
            "speed m/s",
            "in zone m/s",
            "landed s",
            "plan s",
            "",
        ],
        rows,
    )
    missed = [t for t in check.targets if not t.ok]
    for t in missed:
        lines.append(f"  uav{t.uav}: target {t.target} not reached (closest {t.miss:.1f} m)")
    lines.append("")
    failures = check.failures()
    if failures:
        lines.append(f"check FAILED ({len(failures)}):")
        lines += [f"  {f}" for f in failures]
    else:
        n = len(check.zones) + len(check.targets) + 3 * len(check.obstacles)
        lines.append(f"check PASSED ({n} checks)")
    if attribution:
        lines.append(f"data: {attribution}")
    return "\n".join(lines)
