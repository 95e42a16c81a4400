"""Check a flown fleet mission against its plan, from the vehicles' telemetry alone.

Per challenging zone, for the son and every father, the measured entry and exit beside the
plan's (paper Table 1 times; a hover father's are those of its father waypoint):

- son: crossings of the zone prism's boundary (footprint, floor, ceiling);
- hover father: arrival within ``father_radius`` of its father point, and departure from it,
  beside the nearer of its hold (what a mission autopilot flies) and the plan's own trajectory
  entering and leaving that sphere (what a setpoint follower flies);
- flyover father: crossings of the zone footprint's vertical projection (at any height).

The visits that overlap the planned interval (widened by the tolerance) are measured; a member
that is never there then has no time and fails. Then, per UAV: its targets reached within
``target_radius``, in the planned order; the closest approach to an inflated obstacle or to a
zone it may not enter (:class:`~gcsplan.planning.obstacles.ObstacleField` clearance of every
sample); the largest speed against the cruise speed (and, as a son inside its zone, against the
challenging-zone speed); landed and disarmed. :func:`check_flight` returns a
:class:`~.rows.FlightCheck` (rows in :mod:`.rows`); :mod:`.table` prints it.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass

import numpy as np
import shapely
from shapely.geometry import Polygon

from gcsplan.errors import ParameterError
from gcsplan.planning.model import FleetPlan, UavPlan, ZonePlan
from gcsplan.planning.obstacles import ObstacleField

from .geometry import first_approach, inside_intervals, matching, prism_signed, ring_signed
from .rows import FlightCheck, LandingRow, ObstacleRow, SpeedRow, TargetRow, ZoneRow
from .telemetry import Track

__all__ = [
    "CheckParams",
    "FlightCheck",
    "LandingRow",
    "ObstacleRow",
    "SpeedRow",
    "TargetRow",
    "ZoneRow",
    "check_flight",
]


@dataclass(frozen=True)
class CheckParams:
    """Tolerances of the check.

    Parameters
    ----------
    zone_tolerance : float
        Largest |measured - planned| zone entry or exit, seconds.
    father_radius : float
        A hover father is at its point within this distance, metres.
    target_radius : float
        A target is reached within this distance, metres.
    clearance_tolerance : float
        Depth (m) by which a sample may lie inside an inflated obstacle and still pass (the
        planner's own collision tolerance).
    speed_slack : float
        Relative slack on speed limits (telemetry rounding, cross-track corrections).
    airborne_height : float
        Height (m) above which a vehicle counts as flying, for the landing time.
    """

    zone_tolerance: float = 5.0
    father_radius: float = 1.0
    target_radius: float = 2.0
    clearance_tolerance: float = 0.05
    speed_slack: float = 0.02
    airborne_height: float = 0.1

    def __post_init__(self) -> None:
        for name in ("zone_tolerance", "father_radius", "target_radius"):
            if not getattr(self, name) > 0:
                raise ParameterError(f"{name}: expected > 0, got {getattr(self, name)!r}")
        for name in ("clearance_tolerance", "speed_slack", "airborne_height"):
            if not getattr(self, name) >= 0:
                raise ParameterError(f"{name}: expected >= 0, got {getattr(self, name)!r}")


_FAR = 50.0  # m: clearances are computed up to this distance


Signed = Callable[[np.ndarray], np.ndarray]


def _prism(foot: Polygon, floor: float, ceiling: float) -> Signed:
    return lambda q: prism_signed(foot, floor, ceiling, q)


def _column(foot: Polygon) -> Signed:
    return lambda q: ring_signed(foot, q[:, :2])


def _sphere(centre: np.ndarray, radius: float) -> Signed:
    return lambda q: np.linalg.norm(q - centre, axis=1) - radius


def _planned_visit(
    u: UavPlan, region: Signed, arrival: float, departure: float, slack: float
) -> tuple[float, float]:
    """When the plan's own trajectory enters and leaves ``region`` around its hold from
    ``arrival`` to ``departure`` (those times where it has no trajectory or never does): a
    hover father is measured against when the plan is inside its sphere, not against when its
    hold starts and ends (a slow start leaves the sphere seconds after the hold)."""
    tr = u.trajectory
    if tr is None:
        return arrival, departure
    t = np.arange(max(tr.start_time, arrival - 60.0), min(tr.end_time, departure + 60.0), 0.05)
    if len(t) < 2:
        return arrival, departure
    span = matching(inside_intervals(t, tr.evaluate(t), region), arrival, departure, slack)
    return (arrival, departure) if span is None else span


def _zone_rows(
    plan: FleetPlan, z: ZonePlan, tracks: Mapping[int, Track], p: CheckParams
) -> list[ZoneRow]:
    summary = next(zs for zs in plan.scenario.zones if zs.id == z.id)
    foot = Polygon(summary.footprint)
    tol = p.zone_tolerance
    assert z.entry is not None and z.exit is not None
    rows = []
    members: list[tuple[int, str]] = [] if z.son is None else [(z.son, "son")]
    members += [(f.uav, f"{f.mode} father") for f in z.fathers]
    for uav, role in members:
        lo, hi = z.entry, z.exit
        wp = None
        if role == "son":
            region = _prism(foot, summary.floor, summary.ceiling)
        elif role == "hover father":
            father = next(fr for fr in z.fathers if fr.uav == uav)
            region = _sphere(np.asarray(father.point, dtype=float), p.father_radius)
            visit = (lo, hi)
            wp = next(
                (w for w in plan.uav(uav).waypoints if w.kind == "father" and w.zone == z.id),
                None,
            )
            if wp is not None:
                lo, hi = wp.arrival, wp.departure
                visit = _planned_visit(plan.uav(uav), region, lo, hi, tol)
        else:
            region = _column(foot)
        tr = tracks[uav]
        if role == "hover father" and wp is not None:
            # Two readings of the same plan: a mission autopilot leaves at the end of the
            # hold, a setpoint follower when the trajectory leaves the sphere. The flown
            # visit is matched over both and compared with the nearer one.
            span = matching(
                inside_intervals(tr.t, tr.position, region),
                min(lo, visit[0]),
                max(hi, visit[1]),
                tol,
            )
            if span is not None:
                got_in, got_out = span
                lo = min((lo, visit[0]), key=lambda t: abs(t - got_in))
                hi = min((hi, visit[1]), key=lambda t: abs(t - got_out))
            else:
                lo, hi = visit
        else:
            span = matching(inside_intervals(tr.t, tr.position, region), lo, hi, tol)
        flown_in, flown_out = (None, None) if span is None else span
        rows.append(ZoneRow(z.id, uav, role, lo, hi, flown_in, flown_out, tol))
    return rows


def _target_rows(plan: FleetPlan, u: UavPlan, tr: Track, p: CheckParams) -> list[TargetRow]:
    rows = []
    after = -np.inf
    for w in u.waypoints:
        if w.kind != "target" or w.id is None:
            continue
        centre = np.asarray(plan.scenario.targets.get(w.id, w.enu), dtype=float)
        when, miss = first_approach(tr.t, tr.position, centre, p.target_radius, after)
        rows.append(TargetRow(u.id, w.id, w.arrival, when, miss, p.target_radius))
        if when is not None:
            after = when
    return rows


def _nearest(field: ObstacleField, point: np.ndarray, active: np.ndarray) -> str | None:
    """Id of the active prism nearest to ``point`` (signed, as ObstacleField.clearance)."""
    if not active.any():
        return None
    idx = np.flatnonzero(active)
    fp = field.footprints[idx]
    g = shapely.points(point[0], point[1])
    inside = shapely.contains_xy(fp, point[0], point[1])
    dh = np.where(inside, -shapely.distance(shapely.boundary(fp), g), shapely.distance(fp, g))
    dv = np.maximum(field.floors[idx] - point[2], point[2] - field.ceilings[idx])
    return field.ids[int(idx[int(np.argmin(np.maximum(dh, dv)))])]


def _obstacle_row(
    field: ObstacleField, sons: Mapping[str, int], tr: Track, p: CheckParams
) -> ObstacleRow:
    if len(tr) == 0:
        return ObstacleRow(tr.uav, float("inf"), None, None, p.clearance_tolerance)
    c = field.clearance(tr.position, tr.uav, sons, max_distance=_FAR)
    k = int(np.argmin(c))
    if c[k] >= _FAR:
        return ObstacleRow(tr.uav, float(c[k]), None, float(tr.t[k]), p.clearance_tolerance)
    name = _nearest(field, tr.position[k], field.active(tr.uav, sons))
    return ObstacleRow(tr.uav, float(c[k]), name, float(tr.t[k]), p.clearance_tolerance)


def _speed_row(plan: FleetPlan, tr: Track, p: CheckParams) -> SpeedRow:
    s = plan.scenario
    if len(tr) == 0:
        return SpeedRow(tr.uav, 0.0, None, s.cruise_speed, None, None, p.speed_slack)
    v = np.linalg.norm(tr.velocity, axis=1)
    k = int(np.argmax(v))
    zone_v: float | None = None
    for z in plan.zones:
        if z.son != tr.uav:
            continue
        zs = next(q for q in s.zones if q.id == z.id)
        inside = prism_signed(Polygon(zs.footprint), zs.floor, zs.ceiling, tr.position) < 0
        if inside.any():
            zone_v = max(zone_v or 0.0, float(v[inside].max()))
    zone_limit = s.challenging_speed if zone_v is not None else None
    return SpeedRow(
        tr.uav, float(v[k]), float(tr.t[k]), s.cruise_speed, zone_v, zone_limit, p.speed_slack
    )


def _landing_row(u: UavPlan, tr: Track, disarmed: bool, p: CheckParams) -> LandingRow:
    up = np.flatnonzero(tr.position[:, 2] - u.home[2] > p.airborne_height)
    flown = float(tr.t[up[-1]]) if up.size and up[-1] < len(tr) - 1 else None
    return LandingRow(u.id, u.flight_time, flown, disarmed)


def check_flight(
    plan: FleetPlan,
    tracks: Mapping[int, Track],
    disarmed: Mapping[int, bool],
    params: CheckParams | None = None,
    field: ObstacleField | None = None,
) -> FlightCheck:
    """Check flown tracks (one per UAV of ``plan``) against the plan.

    Parameters
    ----------
    plan : FleetPlan
        The plan the missions were exported from.
    tracks : mapping of UAV id to Track
        Flown tracks, ENU metres in the plan's frame, seconds from the mission start.
    disarmed : mapping of UAV id to bool
        Whether each vehicle landed and disarmed before the run ended.
    params : CheckParams
        Tolerances.
    field : ObstacleField, optional
        The plan's inflated obstacles if already built.
    """
    p = params or CheckParams()
    missing = [u.id for u in plan.uavs if u.id not in tracks]
    if missing:
        raise ParameterError(f"check: no track for UAVs {missing}")
    field = field or ObstacleField.from_summary(plan.scenario)
    sons = {z.id: z.son for z in plan.zones if z.son is not None}
    zones = [
        row
        for z in sorted((z for z in plan.zones if z.son is not None), key=lambda z: z.entry or 0)
        for row in _zone_rows(plan, z, tracks, p)
    ]
    targets = [row for u in plan.uavs for row in _target_rows(plan, u, tracks[u.id], p)]
    return FlightCheck(
        zones=tuple(zones),
        targets=tuple(targets),
        obstacles=tuple(_obstacle_row(field, sons, tracks[u.id], p) for u in plan.uavs),
        speeds=tuple(_speed_row(plan, tracks[u.id], p) for u in plan.uavs),
        landings=tuple(
            _landing_row(u, tracks[u.id], bool(disarmed.get(u.id)), p) for u in plan.uavs
        ),
    )
