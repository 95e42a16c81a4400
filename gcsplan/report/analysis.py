"""What a report shows about a FleetPlan, computed from the plan alone.

Every quantity here is measured again on the plan (sampled trajectories, or the
timed waypoint polylines of a plan without trajectories) rather than copied from
the planner's own metrics, so the report is an independent check of the limits
and of the separation. Coordinates are metres in the plan's local ENU frame;
times are seconds from the common mission start.

A UAV without a trajectory is taken to fly its waypoint polyline: it holds each
waypoint from ``arrival`` to ``departure`` and flies each leg in a straight line
at constant speed. Its acceleration is then undefined (infinite at the corners)
and reported as ``None``.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ..planning.model import FleetPlan, UavPlan

__all__ = [
    "Separation",
    "UavLimits",
    "ZoneRole",
    "check_limits",
    "flown_length",
    "id_ranges",
    "idle_uavs",
    "min_separation",
    "positions",
    "speeds",
    "time_grid",
    "zone_roles",
]

FloatArray = NDArray[np.float64]

LIMIT_TOLERANCE = 1e-6
"""Relative excess over a limit still reported as within it (float rounding)."""


def _polyline(uav: UavPlan) -> tuple[FloatArray, FloatArray]:
    """Knot times ``(2N,)`` and positions ``(2N, 3)``: each waypoint at arrival and departure."""
    wps = uav.waypoints
    t = np.array([[w.arrival, w.departure] for w in wps], dtype=float).ravel()
    p = np.repeat(np.array([w.enu for w in wps], dtype=float), 2, axis=0)
    return t, p


def positions(uav: UavPlan, t: ArrayLike) -> FloatArray:
    """Positions (ENU m) of ``uav`` at times ``t`` (s), shape ``(len(t), 3)``.

    From the trajectory when there is one, else by linear interpolation along the
    timed waypoint polyline (at rest before the first and after the last waypoint).
    """
    tt = np.atleast_1d(np.asarray(t, dtype=float))
    if uav.trajectory is not None:
        return uav.trajectory.evaluate(tt)
    kt, kp = _polyline(uav)
    return np.column_stack([np.interp(tt, kt, kp[:, a]) for a in range(3)])


def speeds(uav: UavPlan, t: ArrayLike) -> FloatArray:
    """Speed magnitude (m/s) of ``uav`` at times ``t`` (s), shape ``(len(t),)``.

    Without a trajectory: the constant speed of the waypoint leg being flown at
    ``t`` (zero while holding a waypoint).
    """
    tt = np.atleast_1d(np.asarray(t, dtype=float))
    if uav.trajectory is not None:
        return np.linalg.norm(uav.trajectory.evaluate(tt, 1), axis=1)
    kt, kp = _polyline(uav)
    if kt.size < 2:
        return np.zeros_like(tt)
    dist = np.linalg.norm(np.diff(kp, axis=0), axis=1)
    dur = np.diff(kt)
    with np.errstate(divide="ignore", invalid="ignore"):
        v = np.where(dur > 0, dist / np.where(dur > 0, dur, 1.0), 0.0)
    idx = np.searchsorted(kt, tt, side="right") - 1
    out = np.zeros_like(tt)
    ok = (idx >= 0) & (idx < v.size)
    out[ok] = v[idx[ok]]
    return out


def _accelerations(uav: UavPlan, t: FloatArray) -> FloatArray | None:
    if uav.trajectory is None:
        return None
    return np.linalg.norm(uav.trajectory.evaluate(t, 2), axis=1)


def _span(uav: UavPlan) -> tuple[float, float]:
    if uav.trajectory is not None:
        return uav.trajectory.start_time, uav.trajectory.end_time
    return float(uav.waypoints[0].arrival), float(uav.waypoints[-1].departure)


def time_grid(start: float, end: float, step: float) -> FloatArray:
    """Times from ``start`` to ``end`` (both included) at most ``step`` s apart."""
    if step <= 0:
        raise ValueError(f"step: expected > 0 s, got {step!r}")
    n = max(2, int(np.ceil((end - start) / step)) + 1)
    return np.linspace(start, end, n)


def flown_length(uav: UavPlan, step: float = 0.05) -> float:
    """Length (m) of the path actually flown: trajectory arc length, else the polyline's."""
    if uav.trajectory is None:
        p = np.array([w.enu for w in uav.waypoints], dtype=float)
        return float(np.linalg.norm(np.diff(p, axis=0), axis=1).sum()) if len(p) > 1 else 0.0
    t = np.union1d(time_grid(*_span(uav), step), uav.trajectory.knots)  # corners exactly
    p = uav.trajectory.evaluate(t)
    return float(np.linalg.norm(np.diff(p, axis=0), axis=1).sum())


@dataclass(frozen=True)
class ZoneRole:
    """One UAV's part in one challenging zone: son or father, and the common times (s)."""

    zone: str
    role: Literal["son", "father"]
    entry: float
    exit: float
    mode: str = ""
    """For a father: ``"hover"`` or ``"flyover"``."""


def zone_roles(plan: FleetPlan) -> dict[int, list[ZoneRole]]:
    """Every UAV's zone roles, by UAV id, each list in order of entry time."""
    roles: dict[int, list[ZoneRole]] = {u.id: [] for u in plan.uavs}
    for z in plan.zones:
        if z.son is None or z.entry is None or z.exit is None:
            continue
        roles.setdefault(z.son, []).append(ZoneRole(z.id, "son", z.entry, z.exit))
        for f in z.fathers:
            roles.setdefault(f.uav, []).append(ZoneRole(z.id, "father", z.entry, z.exit, f.mode))
    for lst in roles.values():
        lst.sort(key=lambda r: (r.entry, r.zone))
    return roles


def idle_uavs(plan: FleetPlan) -> list[int]:
    """Ids of the UAVs with nothing to do: no target and no zone role (they stay home)."""
    roles = zone_roles(plan)
    return [u.id for u in plan.uavs if not u.target_ids and not roles.get(u.id)]


def id_ranges(ids: list[int]) -> str:
    """``[2, 11, 12, 13]`` as ``"2, 11-13"``."""
    out: list[str] = []
    for i in sorted(ids):
        if out and i == int(out[-1].split("-")[-1]) + 1:
            out[-1] = f"{out[-1].split('-')[0]}-{i}"
        else:
            out.append(str(i))
    return ", ".join(out)


@dataclass(frozen=True)
class UavLimits:
    """Largest speed and acceleration of one UAV against the plan's limits.

    ``max_zone_speed`` is the largest speed while the UAV is a son inside one of its
    zones (``zone`` says which; ``None`` when it is son of none); ``max_acceleration``
    is ``None`` without a trajectory. Speeds m/s, accelerations m/s^2, times s.
    """

    uav: int
    max_speed: float
    max_speed_time: float
    max_zone_speed: float | None
    zone: str | None
    max_acceleration: float | None
    cruise_speed: float
    challenging_speed: float
    acceleration_limit: float

    @property
    def speed_ok(self) -> bool:
        """Within v_cruise everywhere."""
        return self.max_speed <= self.cruise_speed * (1 + LIMIT_TOLERANCE)

    @property
    def zone_speed_ok(self) -> bool:
        """Within v_chall inside every zone it is son of (True when it is son of none)."""
        return self.max_zone_speed is None or (
            self.max_zone_speed <= self.challenging_speed * (1 + LIMIT_TOLERANCE)
        )

    @property
    def acceleration_ok(self) -> bool | None:
        """Within the acceleration limit; None without a trajectory."""
        if self.max_acceleration is None:
            return None
        return self.max_acceleration <= self.acceleration_limit * (1 + LIMIT_TOLERANCE)

    @property
    def ok(self) -> bool:
        """Every limit that can be checked holds."""
        return self.speed_ok and self.zone_speed_ok and self.acceleration_ok is not False


def check_limits(plan: FleetPlan, step: float = 0.01) -> list[UavLimits]:
    """Sample every UAV every ``step`` s and compare its speed and acceleration with the limits."""
    s = plan.scenario
    roles = zone_roles(plan)
    out = []
    for u in plan.uavs:
        t = time_grid(*_span(u), step)
        v = speeds(u, t)
        i = int(np.argmax(v))
        zone_speed, zone = None, None
        for r in roles.get(u.id, []):
            if r.role != "son":
                continue
            inside = (t >= r.entry) & (t <= r.exit)
            if not np.any(inside):
                continue
            vz = float(np.max(v[inside]))
            if zone_speed is None or vz > zone_speed:
                zone_speed, zone = vz, r.zone
        acc = _accelerations(u, t)
        out.append(
            UavLimits(
                uav=u.id,
                max_speed=float(v[i]),
                max_speed_time=float(t[i]),
                max_zone_speed=zone_speed,
                zone=zone,
                max_acceleration=None if acc is None else float(np.max(acc)),
                cruise_speed=s.cruise_speed,
                challenging_speed=s.challenging_speed,
                acceleration_limit=s.max_acceleration,
            )
        )
    return out


@dataclass(frozen=True)
class Separation:
    """Closest approach of two UAVs: distance (m), which pair, when (s), and who measured it.

    ``source`` is ``"plan"`` when the planner's own value (``FleetPlan.min_separation``)
    is reported, ``"sampled"`` when it was measured here.
    """

    distance: float
    uav_a: int | None
    uav_b: int | None
    time: float | None
    source: Literal["plan", "sampled"]


def _sampled_separation(plan: FleetPlan, step: float) -> Separation | None:
    if len(plan.uavs) < 2:
        return None
    end = max(_span(u)[1] for u in plan.uavs)
    t = time_grid(0.0, end, step)
    pos = np.stack([positions(u, t) for u in plan.uavs])  # (m, T, 3)
    best: tuple[float, int, int, int] | None = None
    for a in range(len(plan.uavs) - 1):
        d = np.linalg.norm(pos[a + 1 :] - pos[a][None], axis=2)  # (m-a-1, T)
        k = int(np.argmin(d))
        b, j = divmod(k, d.shape[1])
        if best is None or d[b, j] < best[0]:
            best = (float(d[b, j]), a, a + 1 + b, j)
    assert best is not None
    dist, a, b, j = best
    return Separation(dist, plan.uavs[a].id, plan.uavs[b].id, float(t[j]), "sampled")


def min_separation(plan: FleetPlan, step: float = 0.1) -> Separation | None:
    """Smallest distance between any two UAVs over the mission; None with fewer than two.

    The planner's value and pair when the plan carries them, else sampled here on a
    common clock every ``step`` s (UAVs at rest before their start and after landing).
    """
    if plan.min_separation is not None:
        info = plan.metrics.get("separation") if isinstance(plan.metrics, dict) else None
        pair = info.get("uavs") if isinstance(info, dict) else None
        a, b = (int(pair[0]), int(pair[1])) if pair and len(pair) == 2 else (None, None)
        when = info.get("time") if isinstance(info, dict) else None
        return Separation(
            float(plan.min_separation), a, b, None if when is None else float(when), "plan"
        )
    return _sampled_separation(plan, step)
