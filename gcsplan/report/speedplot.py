"""Speed against time for every UAV (the paper's Figure 16).

One panel per UAV on a common time axis (seconds from mission start); UAVs with
no target and no zone role (idle) get no panel and are named in the title. The
intervals a UAV spends in a challenging zone are shaded grey and labelled with
the zone id; inside them its curve is dashed where it is the son and dash-dotted
where it is a father. v_cruise and v_chall are drawn as dotted lines. Without a
trajectory the curve is the constant speed of each timed waypoint leg.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from ..planning.model import FleetPlan
from .analysis import ZoneRole, id_ranges, idle_uavs, speeds, time_grid, zone_roles
from .style import matplotlib_modules, new_figure, uav_style

__all__ = ["speed_plot"]

_STYLE = {"son": "--", "father": "-."}
_MAX_POINTS = 8000


def _pieces(t: np.ndarray, roles: list[ZoneRole]) -> list[tuple[slice, str]]:
    """Index ranges of ``t`` with their line style: solid, or the role's style inside a zone."""
    style = np.full(t.shape, "-", dtype=object)
    for r in roles:
        style[(t >= r.entry) & (t <= r.exit)] = _STYLE[r.role]
    out = []
    start = 0
    for i in range(1, len(t) + 1):
        if i == len(t) or style[i] != style[start]:
            # overlap by one sample so the pieces join without a gap
            out.append((slice(max(0, start - 1), i), str(style[start])))
            start = i
    return out


def _panel_title(uid: int, flight: float, roles: list[ZoneRole]) -> str:
    son = ", ".join(r.zone for r in roles if r.role == "son")
    father = ", ".join(r.zone for r in roles if r.role == "father")
    parts = [f"UAV {uid}: flight time {flight:.1f} s"]
    parts += [f"son of {son}"] if son else []
    parts += [f"father of {father}"] if father else []
    return "; ".join(parts)


def speed_plot(plan: FleetPlan) -> Any:
    """Speed magnitude (m/s) against time (s) of every UAV; returns a matplotlib Figure."""
    mpl = matplotlib_modules()
    s = plan.scenario
    roles = zone_roles(plan)
    idle = idle_uavs(plan)
    shown = [(k, u) for k, u in enumerate(plan.uavs) if u.id not in idle]
    if not shown:  # nothing flies: one empty panel rather than none
        shown = [(0, plan.uavs[0])]
    m = len(shown)
    per = 1.55 if m <= 6 else 1.2
    fig = new_figure(10.5, 1.1 + per * m)
    fig.set_layout_engine("constrained")
    axes = fig.subplots(m, 1, sharex=True, squeeze=False)[:, 0]
    end = max(plan.mission_time, max(u.flight_time for u in plan.uavs))
    step = max(0.02, end / _MAX_POINTS)
    t = time_grid(0.0, end, step)
    curves = [speeds(u, t) for _, u in shown]
    top = max(s.cruise_speed * 1.18, max(float(np.max(v)) for v in curves) * 1.08)
    for ax, (k, u), v in zip(axes, shown, curves, strict=True):
        mine = roles.get(u.id, [])
        colour = uav_style(k).colour
        for r in mine:
            ax.axvspan(r.entry, r.exit, color="0.86", lw=0, zorder=0)
            ax.text(
                0.5 * (r.entry + r.exit),
                top * 0.97,
                r.zone,
                ha="center",
                va="top",
                fontsize=8.5,
                fontweight="bold",
                color="0.25",
                zorder=5,
            )
        for sl, ls in _pieces(t, mine):
            ax.plot(t[sl], v[sl], color=colour, ls=ls, lw=1.6, zorder=3)
        for value, name in ((s.cruise_speed, "v_cruise"), (s.challenging_speed, "v_chall")):
            ax.axhline(value, color="0.3", ls=":", lw=1.0, zorder=2)
            ax.text(
                1.005,
                value,
                f"{name}\n{value:g} m/s",
                transform=ax.get_yaxis_transform(),
                ha="left",
                va="center",
                fontsize=7.5,
                color="0.3",
            )
        ax.set_ylim(-0.04 * top, top)
        ax.set_ylabel("m/s", fontsize=8.5)
        ax.tick_params(labelsize=8)
        ax.set_title(_panel_title(u.id, u.flight_time, mine), fontsize=9, loc="left", color="0.1")
        ax.grid(True, axis="x", color="0.92", lw=0.6)
    axes[-1].set_xlim(0.0, end)
    axes[-1].set_xlabel("time from mission start, s")
    lines = mpl.lines
    handles = [
        lines.Line2D([], [], color="0.2", ls="-", label="flying"),
        lines.Line2D([], [], color="0.2", ls="--", label="son in its zone"),
        lines.Line2D([], [], color="0.2", ls="-.", label="father of the zone"),
        mpl.patches.Patch(color="0.86", label="zone interval (entry to exit)"),
        lines.Line2D([], [], color="0.3", ls=":", label="speed limits"),
    ]
    note = "" if all(u.trajectory is not None for u in plan.uavs) else " (waypoint legs)"
    rest = f"; idle, stay home: UAV {id_ranges(idle)}" if idle else ""
    fig.suptitle(f"{s.name}: speed of each UAV{note}{rest}", fontsize=11)
    fig.legend(handles=handles, loc="outside lower center", ncols=5, fontsize=8.5, frameon=False)
    return fig
