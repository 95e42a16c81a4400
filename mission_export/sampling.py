"""FleetPlan -> timed MAVLink mission items and setpoint arrays, per UAV. Never re-plans.

Mission items (:func:`uav_mission`)
    NAV_TAKEOFF above the UAV's slot; then, for every leg, a DO_CHANGE_SPEED and a NAV_WAYPOINT;
    NAV_LAND at the slot. Waypoints keep every point of the plan that matters (slots, targets,
    father points, zone entries and exits, and every point where the plan rests or holds) and
    add pass-through points where the straight chord would leave the polynomial by more than
    the tolerance or enter an obstacle (:mod:`mission_export.route_points`). Where the plan
    rests without holding (and at the son's zone entry and exit, always) the waypoint gets a
    short hold (``stop_hold``, taken from the next leg) so that the vehicle stops there too.
    Each pass-through waypoint gets the acceptance radius its corner needs
    (:mod:`mission_export.radii`).

Timing
    The vehicle is modelled as an autopilot flies a mission: it switches to the next leg when
    it enters a pass-through waypoint's acceptance radius, changes speed there at
    ``acceleration``, brakes for corners to the speed their radius allows and to rest where it
    stops (:mod:`mission_export.speed_model`). Legs are flown from switch to switch: each one's
    commanded speed makes the vehicle reach the next switch when the plan is one radius before
    that waypoint, so the vehicle is where the plan is at every switch. A son's legs inside
    its zone are commanded at most 97 % of the challenging-zone speed.

``--sync delays``
    Each UAV of a zone (son, fathers) stops at its sync point (the son's or a top father's
    entry point, a side father's father point) and waits on a NAV_DELAY until the UTC time of
    day of the zone entry (param1 = -1, param2..4 = hour, minute, second). The time is rounded
    *down* to the whole second, so the whole zone team leaves together up to 1 s before the
    planned entry. Because a time-of-day delay that has just passed waits for the next day on
    ArduPilot, the approach to a sync point is flown faster so that the UAV arrives at least
    ``sync_margin`` seconds before the release time.

Setpoints (:func:`setpoints_for_uav`)
    Position, velocity and acceleration in NED metres relative to the UAV's own home (its slot),
    ``enu_to_ned(p - home)``, and yaw from the horizontal velocity (0 = north, +pi/2 = east),
    held while the UAV is slower than ``min_speed``.
"""

from __future__ import annotations

import math

import numpy as np

from gcsplan.errors import ExportError, ParameterError
from gcsplan.geodesy import LocalFrame, enu_to_ned
from gcsplan.planning.model import FleetPlan, UavPlan

from .assemble import assemble
from .clearance import FlightClearance, PlanFields, plan_fields
from .leg_chain import LegMemo
from .mission import UavMission
from .radii import acceptance_radii, switch_leads
from .route_model import RoutePoints, fail
from .route_points import route_points
from .sampling_params import SamplingParams
from .setpoints import Setpoints
from .sync_delays import sync_points
from .timing import time_route

__all__ = ["SamplingParams", "fleet_missions", "is_idle", "setpoints_for_uav", "uav_mission"]

#: Share of the challenging-zone speed a son's legs inside its zone are commanded at most.
ZONE_SPEED_SHARE = 0.97


def _son_spans(plan: FleetPlan, uav: UavPlan, pts: RoutePoints) -> list[tuple[int, int]]:
    """(entry index, exit index) of every stretch the UAV flies inside a zone it is son of."""
    spans = []
    for z in plan.zones:
        if z.son != uav.id:
            continue
        k = 0
        while k < len(pts.tags):
            if any(t[0] == "entry" and t[2] == z.id for t in pts.tags[k]):
                out = next(
                    (
                        j
                        for j in range(k, len(pts.tags))
                        if any(t[0] == "exit" and t[2] == z.id for t in pts.tags[j])
                    ),
                    None,
                )
                if out is None:
                    break
                spans.append((k, out))
                k = out
            k += 1
    return spans


def _rest_holds(pts: RoutePoints, hold: float, min_hold: float, skip: set[int]) -> None:
    """Give every point where the plan rests without holding a hold of ``hold`` s, taken from
    the leg after it (arrivals stay the plan's; ``skip``: points that stop otherwise)."""
    n = len(pts.arr)
    for k in range(2, n - 2):
        if pts.rest[k] and pts.dep[k] - pts.arr[k] < min_hold and k not in skip:
            room = pts.arr[k + 1] - pts.dep[k]
            pts.dep[k] = pts.arr[k] + min(hold, 0.5 * room)


def _whole_second_holds(pts: RoutePoints, min_hold: float) -> None:
    """Round every hold up to whole seconds, as ArduPilot keeps them (it stores a waypoint's
    hold as an integer; a fractional one would be cut short). The departure moves later by
    under a second, never past the next point's arrival; the speed model then aims the next
    leg at the plan's time from there."""
    n = len(pts.arr)
    for k in range(1, n - 1):
        hold = pts.dep[k] - pts.arr[k]
        if hold >= min_hold:
            whole = math.ceil(hold - 1e-6)
            if pts.arr[k] + whole < pts.arr[k + 1]:
                pts.dep[k] = pts.arr[k] + whole
            else:
                pts.dep[k] = pts.arr[k] + math.floor(hold + 1e-6)


def uav_mission(
    plan: FleetPlan,
    uav: UavPlan,
    params: SamplingParams,
    fields: PlanFields | None = None,
    frame: LocalFrame | None = None,
) -> UavMission:
    """The timed mission items of one UAV (see the module docstring).

    ``fields`` are the plan's obstacle fields for the exporter
    (:func:`~mission_export.clearance.plan_fields`) and ``frame`` its ENU frame
    (``plan.scenario.frame``), built if not given.

    Raises
    ------
    ExportError
        The UAV has no trajectory, its waypoints and trajectory disagree, its route does not
        start and end with a vertical leg at its slot, a leg cannot be kept out of an
        obstacle, or a sync point cannot be reached in time for its NAV_DELAY.
    """
    s = plan.scenario
    tr = uav.trajectory
    if tr is None:
        raise fail(uav, "the plan has no trajectory for it (plan with trajectories first)")
    if params.tolerance >= s.safety_margin:
        raise ExportError(
            f"--tolerance {params.tolerance:g} m must be below the plan's safety margin "
            f"{s.safety_margin:g} m, or a straight leg could cut into an obstacle"
        )
    accel = s.max_acceleration if params.acceleration is None else params.acceleration
    if fields is None:
        fields = plan_fields(plan, params.track_margin)
    clear = FlightClearance.for_uav(plan, uav.id, fields)
    pts, follow, warnings = route_points(uav, params, accel, clear)
    spans = _son_spans(plan, uav, pts)
    for i, j in spans:  # the son stops on the zone boundary: slow inside, whatever came before
        pts.rest[[i, j]] = True
    hold = pts.dep - pts.arr
    short = (hold < params.min_hold) & (hold > 0)
    pts.dep[short] = pts.arr[short]
    pts, radius = acceptance_radii(uav, pts, params, accel, clear)
    spans = _son_spans(plan, uav, pts)  # (acceptance_radii may have added points)
    delayed = (
        {sy.k for sy in sync_points(plan, uav, pts, params)} if params.sync == "delays" else set()
    )
    _rest_holds(pts, params.rest_hold, params.min_hold, delayed)
    if params.firmware == "ardupilot":
        _whole_second_holds(pts, params.min_hold)
    lead = switch_leads(uav, pts, radius)
    # Never command more than the cruise speed, the vehicle's limit (a leg the model cannot
    # fly in its time then runs late, catches up later where it can, and says so below).
    caps = np.full(len(pts.arr), s.cruise_speed)
    for i, j in spans:
        caps[i + 1 : j + 1] = ZONE_SPEED_SHARE * s.challenging_speed
    base = pts  # (time_route re-times copies of it)
    memo: LegMemo = {}  # the second timing below re-solves only the legs it changes
    pts, syncs, delay_at, stop, speed, pred = time_route(
        plan, uav, base, radius, lead, caps, accel, params, memo
    )
    # A pass-through radius spans at most a second of flight at the leg's commanded speed (a
    # slow vehicle would otherwise switch, and cut across, long before the point).
    slow = ~np.asarray(stop) & (radius > np.maximum(params.accept_radius_min, speed) + 1e-9)
    if slow.any():
        radius = np.where(slow, np.maximum(params.accept_radius_min, speed), radius)
        lead = np.where(slow, switch_leads(uav, base, radius, only=slow), lead)
        pts, syncs, delay_at, stop, speed, pred = time_route(
            plan, uav, base, radius, lead, caps, accel, params, memo
        )
    for sy in syncs:
        drift = pred[sy.k] - pts.arr[sy.k]
        if abs(drift) > 0.5:
            warnings.append(
                f"UAV {uav.id}: flown as modelled it reaches its point of zone {sy.zone!r} "
                f"{abs(drift):.1f} s {'late' if drift > 0 else 'early'} (legs too short for "
                "their speed changes)"
            )
    if pred[-1] - pts.arr[-1] > 1.0:
        warnings.append(
            f"UAV {uav.id}: flown as modelled it lands {pred[-1] - pts.arr[-1]:.1f} s after the "
            "plan (the last legs are too short to slow down as planned)"
        )
    radius = np.where(stop, 0.0, radius)
    mission = assemble(
        plan, uav, params, pts, stop, speed, syncs, delay_at, accel, warnings, radius, frame
    )
    mission.extra["follows_plan_from_s"] = follow[0]
    mission.extra["follows_plan_until_s"] = follow[1]
    return mission


def is_idle(uav: UavPlan) -> bool:
    """Whether a UAV has nothing to fly: no trajectory and a route that never leaves its slot."""
    if uav.trajectory is not None:
        return False
    home = np.asarray(uav.home, dtype=float)
    return all(np.linalg.norm(np.asarray(w.enu) - home) < 0.5 for w in uav.waypoints)


def fleet_missions(plan: FleetPlan, params: SamplingParams) -> tuple[UavMission, ...]:
    """:func:`uav_mission` for every UAV of the plan that flies (:func:`is_idle`), in plan order."""
    flying = [u for u in plan.uavs if not is_idle(u)]
    fields = plan_fields(plan, params.track_margin) if flying else None
    frame = plan.scenario.frame if flying else None
    return tuple(uav_mission(plan, u, params, fields, frame) for u in flying)


def setpoints_for_uav(uav: UavPlan, rate: float = 20.0, min_speed: float = 0.3) -> Setpoints:
    """Setpoints every ``1/rate`` s from the trajectory's start to its end (end included).

    Positions, velocities and accelerations are NED about the UAV's home (its slot); yaw
    (rad, 0 = north, +pi/2 = east) follows the horizontal velocity and is held while the
    horizontal speed is below ``min_speed`` m/s (before the first motion, the first yaw of
    the flight is used, so the UAV does not turn on its slot when it starts moving).
    """
    if not (math.isfinite(rate) and rate > 0):
        raise ParameterError(f"rate: expected a number > 0 Hz, got {rate!r}")
    tr = uav.trajectory
    if tr is None:
        raise fail(uav, "the plan has no trajectory for it")
    span = tr.end_time - tr.start_time
    count = math.floor(span * rate + 1e-9) + 1
    t = tr.start_time + np.arange(count) / rate
    if t[-1] < tr.end_time - 1e-9:
        t = np.append(t, tr.end_time)
    home = np.asarray(uav.home, dtype=float)
    pos = enu_to_ned(tr.evaluate(t) - home)
    vel = enu_to_ned(tr.evaluate(t, 1))
    acc = enu_to_ned(tr.evaluate(t, 2))
    moving = np.hypot(vel[:, 0], vel[:, 1]) >= min_speed
    yaw = np.zeros(len(t))
    if np.any(moving):
        raw = np.arctan2(vel[:, 1], vel[:, 0])
        last = np.maximum.accumulate(np.where(moving, np.arange(len(t)), -1))
        first = int(np.argmax(moving))
        yaw = raw[np.where(last >= 0, last, first)]
    return Setpoints(uav=uav.id, t=t, pos=pos, vel=vel, acc=acc, yaw=yaw)
