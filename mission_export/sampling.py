"""FleetPlan -> timed MAVLink mission items and setpoint arrays, per UAV. Never re-plans.

Mission items (:func:`uav_mission`)
    NAV_TAKEOFF above the UAV's slot; then, for every leg, a DO_CHANGE_SPEED and a NAV_WAYPOINT;
    NAV_LAND at the slot. Waypoints keep every point of the plan that matters (slots, targets,
    father points, zone entries and exits, and every point where the UAV stops or holds) and add
    pass-through points where the straight chord would leave the polynomial by more than the
    tolerance (:func:`mission_export.legs.split_legs`). Each leg's speed is the one with which
    a vehicle that accelerates at ``acceleration`` (:mod:`mission_export.legs`) flies the leg in
    its planned time; holds (param1) at service points and for a side father's hover.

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
from gcsplan.geodesy import enu_to_ned
from gcsplan.planning.model import FleetPlan, UavPlan

from .assemble import assemble
from .legs import leg_time, speed_for_time
from .mission import UavMission
from .route_points import RoutePoints, fail, is_stop, route_points
from .sampling_params import SamplingParams
from .setpoints import Setpoints
from .sync_delays import Sync, apply_delays, sync_points

__all__ = ["SamplingParams", "fleet_missions", "is_idle", "setpoints_for_uav", "uav_mission"]


def uav_mission(plan: FleetPlan, uav: UavPlan, params: SamplingParams) -> UavMission:
    """The timed mission items of one UAV (see the module docstring).

    Raises
    ------
    ExportError
        The UAV has no trajectory, its waypoints and trajectory disagree, its route does not
        start and end with a vertical leg at its slot, or a sync point cannot be reached in
        time for its NAV_DELAY.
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
    speed_bound = 1.5 * max(s.cruise_speed, uav.max_speed or 0.0) + 1.0
    pts, follow = route_points(uav, params, speed_bound, accel)
    hold = pts.dep - pts.arr
    short = (hold < params.min_hold) & (hold > 0)
    pts.dep[short] = pts.arr[short]
    base = RoutePoints(pts.p, pts.arr.copy(), pts.dep.copy(), pts.tags)
    extra: dict[str, float] = {}
    for _ in range(6):
        pts = RoutePoints(base.p, base.arr.copy(), base.dep.copy(), base.tags)
        syncs = sync_points(plan, uav, pts, params)
        if params.sync == "delays":
            apply_delays(uav, pts, syncs, params, extra)
        delay_at = {sy.k: sy for sy in syncs} if params.sync == "delays" else {}
        stop, _, speed, pred = _speeds(uav, pts, delay_at, accel, params)
        # A UAV reaching its NAV_DELAY after the release second would wait for the next day:
        # where the speed model loses time before a sync point, plan the approach earlier.
        late = {
            sy.zone: pred[sy.k] - (sy.release - params.sync_margin)
            for sy in syncs
            if sy.release is not None and pred[sy.k] > sy.release - params.sync_margin + 1e-6
        }
        if not late:
            break
        for zone, dt in late.items():
            extra[zone] = extra.get(zone, 0.0) + dt + 0.05
    else:
        zone = next(iter(late))
        raise fail(
            uav,
            f"flown as modelled it cannot reach zone {zone!r}'s NAV_DELAY before its release "
            "(it would wait for the next day): use --sync speeds or a larger --sync-margin",
        )
    n = len(pts.arr)
    warnings: list[str] = []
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
    fast = float(np.max(speed[2 : n - 1], initial=0.0))
    if fast > s.cruise_speed * 1.001:
        warnings.append(
            f"UAV {uav.id}: commanded speed {fast:.2f} m/s exceeds the cruise speed "
            f"{s.cruise_speed:g} m/s"
        )
    if follow[0] is not None:
        warnings.append(
            f"UAV {uav.id}: the plan climbs from its slot on a slope; the items climb vertically "
            f"to {params.takeoff_alt:g} m and join it at {follow[0]:.1f} s"
        )
    if follow[1] is not None:
        warnings.append(
            f"UAV {uav.id}: the plan descends to its slot on a slope; the items leave it at "
            f"{follow[1]:.1f} s and descend vertically from {params.takeoff_alt:g} m"
        )
    mission = assemble(plan, uav, params, pts, stop, speed, syncs, delay_at, accel, warnings)
    mission.extra["follows_plan_from_s"] = follow[0]
    mission.extra["follows_plan_until_s"] = follow[1]
    return mission


def _speeds(
    uav: UavPlan, pts: RoutePoints, delay_at: dict[int, Sync], accel: float, params: SamplingParams
) -> tuple[list[bool], np.ndarray, np.ndarray, np.ndarray]:
    """Per point: at rest or not, length of the leg into it (m), its commanded speed (m/s), and
    the arrival time the speed model predicts (s; NAV_DELAYs re-align it)."""
    n = len(pts.arr)
    stop = [is_stop(k, pts, params.min_hold) or k in delay_at for k in range(n)]
    length = np.r_[0.0, np.linalg.norm(np.diff(pts.p, axis=0), axis=1)]
    duration = np.r_[0.0, pts.arr[1:] - pts.dep[:-1]]
    bad = np.flatnonzero((duration[1:] <= 0) & (length[1:] > 0))
    if len(bad):
        raise fail(uav, f"a leg ending at {pts.arr[bad[0] + 1]:.2f} s has no time to be flown")
    speed = np.zeros(n)
    pred = np.zeros(n)
    pred_dep = pts.dep[0]
    u = 0.0
    for k in range(1, n):
        speed[k] = speed_for_time(length[k], duration[k], u, accel, stop[k])
        t, w = leg_time(length[k], u, speed[k], accel, stop[k])
        pred[k] = pred_dep + t
        sy = delay_at.get(k)
        if sy is not None and sy.release is not None:
            pred_dep = max(pred[k], sy.release) + sy.residual
        else:
            pred_dep = pred[k] + pts.dep[k] - pts.arr[k]
        u = 0.0 if stop[k] else w
    return stop, length, speed, pred


def is_idle(uav: UavPlan) -> bool:
    """Whether a UAV has nothing to fly: no trajectory and a route that never leaves its slot."""
    if uav.trajectory is not None:
        return False
    home = np.asarray(uav.home, dtype=float)
    return all(np.linalg.norm(np.asarray(w.enu) - home) < 0.5 for w in uav.waypoints)


def fleet_missions(plan: FleetPlan, params: SamplingParams) -> tuple[UavMission, ...]:
    """:func:`uav_mission` for every UAV of the plan that flies (:func:`is_idle`), in plan order."""
    return tuple(uav_mission(plan, u, params) for u in plan.uavs if not is_idle(u))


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
