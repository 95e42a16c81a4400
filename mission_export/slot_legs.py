"""The takeoff and the landing of a UAV's items: vertical above its slot.

Autopilots take off and land vertically (NAV_TAKEOFF, NAV_LAND). A plan whose route climbs
straight up from the slot (its waypoints above the slot, within the tolerance, up to the top of
the climb) takes off to the top of that column, whatever kind of waypoint ends it (a corner or a
vertex the trajectory flies through); the landing likewise from the top of the column it
descends. Where the trajectory swings off the column on the way, the items keep to the column
and say so in a warning.

A plan that climbs from its slot on a slope (an older planner) gets the fallback of
``--takeoff-alt``: a vertical climb to ``takeoff_alt`` and one straight leg to where the
trajectory passes that height; the landing likewise in reverse. Those straight legs are checked
against the plan's obstacles (:class:`~mission_export.clearance.FlightClearance`): a blocked
landing leg is moved lower (down to :data:`LOWEST_LEAVE_M`), a blocked takeoff leg is refused.
"""

from __future__ import annotations

import math

import numpy as np

from gcsplan.planning.model import UavPlan

from .clearance import FlightClearance
from .route_model import RoutePoints, fail
from .sampling_params import SamplingParams

__all__ = ["LOWEST_LEAVE_M", "slot_legs", "vertical_ends"]

#: Lowest height (m above the slot) at which a sloped descent may be left for the slot.
LOWEST_LEAVE_M = 0.5


def _off_slot(uav: UavPlan, k: int) -> float:
    w = uav.waypoints[k]
    return float(np.hypot(w.enu[0] - uav.home[0], w.enu[1] - uav.home[1]))


def vertical_ends(uav: UavPlan, tol: float, height: float) -> tuple[int | None, int | None]:
    """Waypoint indices of the top of the vertical climb and of the vertical descent.

    The top of the climb is the last waypoint of the run that starts at the slot and stays
    above it (horizontally within ``tol``); None when that run does not reach ``height`` m
    above the slot (the plan climbs on a slope). The descent likewise from the end.
    """
    wps = uav.waypoints
    n = len(wps)
    home_z = uav.home[2]
    up = 0
    while up + 1 < n - 1 and _off_slot(uav, up + 1) <= tol:
        up += 1
    down = n - 1
    while down - 1 > up and _off_slot(uav, down - 1) <= tol:
        down -= 1
    top_up = up if up > 0 and wps[up].enu[2] - home_z >= height else None
    top_down = down if down < n - 1 and wps[down].enu[2] - home_z >= height else None
    return top_up, top_down


def _swing(uav: UavPlan, t0: float, t1: float) -> float:
    """Largest horizontal distance (m) of the trajectory from the slot on [t0, t1]."""
    tr = uav.trajectory
    assert tr is not None
    t = np.linspace(t0, t1, max(2, math.ceil((t1 - t0) / 0.05) + 1))
    return float(np.max(np.linalg.norm(tr.evaluate(t)[:, :2] - np.asarray(uav.home[:2]), axis=1)))


def _crossing(uav: UavPlan, t0: float, t1: float, height: float, rising: bool) -> float | None:
    """First (``rising``) or last time in [t0, t1] at which the UAV is ``height`` m above home."""
    tr = uav.trajectory
    assert tr is not None
    t = np.linspace(t0, t1, max(2, math.ceil((t1 - t0) / 0.02) + 1))
    above = tr.evaluate(t)[:, 2] - uav.home[2] >= height
    if not np.any(above):
        return None
    k = int(np.argmax(above)) if rising else len(t) - 1 - int(np.argmax(above[::-1]))
    if (rising and k == 0) or (not rising and k == len(t) - 1):
        return float(t[k])
    lo, hi = (t[k - 1], t[k]) if rising else (t[k], t[k + 1])
    for _ in range(40):  # bisection on the crossing
        mid = 0.5 * (lo + hi)
        if (tr.evaluate(mid)[2] - uav.home[2] >= height) == rising:
            hi = mid
        else:
            lo = mid
    return float(hi if rising else lo)


def _climb_time(span: float, height: float, leg: float, accel: float) -> float:
    """Time for the vertical climb (or descent) of ``height`` m out of ``span`` s shared with a
    straight ``leg`` m long: in proportion to length, but never less than 1.5 times the
    rest-to-rest minimum at the model's acceleration, nor more than half the span."""
    share = span * height / (height + leg)
    fastest = 2.0 * math.sqrt(height / accel) if math.isfinite(accel) else 0.0
    return min(max(share, 1.5 * fastest), 0.5 * span)


def _only_passing(
    uav: UavPlan, tags: list[list[tuple[str, str | None, str | None]]], what: str
) -> None:
    for tg in tags:
        for kind, ident, zone in tg:
            if kind not in ("slot", "depot", "corner", "vertex"):
                name = ident or zone or ""
                raise fail(uav, f"its {kind} {name} is below the {what} altitude near its slot")


def _sloped_up(
    uav: UavPlan, pts: RoutePoints, h: float, accel: float, clearance: FlightClearance
) -> tuple[RoutePoints, float]:
    """The nodes with a vertical climb to ``h`` and a straight leg to the sloped plan."""
    home = np.asarray(uav.home, dtype=float)
    n = len(pts.arr)
    t_j = _crossing(uav, pts.dep[0], pts.arr[-1], h, rising=True)
    if t_j is None:
        raise fail(uav, f"it never climbs {h:g} m above its slot (--takeoff-alt)")
    skipped = [k for k in range(1, n - 1) if pts.arr[k] < t_j]
    _only_passing(uav, [pts.tags[k] for k in skipped], "takeoff")
    join = uav.trajectory.evaluate(t_j)  # type: ignore[union-attr]
    top = np.array([home[0], home[1], home[2] + h])
    blocked = clearance.blocking(np.array([home, top]), np.array([top, join]))
    if any(blocked):
        raise fail(
            uav,
            f"the plan climbs from its slot on a slope and the straight leg that joins it at "
            f"{h:g} m would enter {next(b for b in blocked if b)} (try another --takeoff-alt)",
        )
    t_top = pts.dep[0] + _climb_time(t_j - pts.dep[0], h, float(np.linalg.norm(join - top)), accel)
    keep = [k for k in range(1, n) if k not in skipped]
    out = RoutePoints(
        np.vstack([pts.p[0], top, join, pts.p[keep]]),
        np.r_[pts.arr[0], t_top, t_j, pts.arr[keep]],
        np.r_[pts.dep[0], t_top, t_j, pts.dep[keep]],
        [
            pts.tags[0],
            [("slot", None, None)],
            [("climb", None, None)],
            *(pts.tags[k] for k in keep),
        ],
        np.r_[True, True, False, pts.rest[keep]],
        np.r_[False, False, False, pts.poly[keep]],
    )
    out.poly[3] = True  # from the join on, the legs follow the trajectory
    return out, t_j


def _sloped_down(
    uav: UavPlan, pts: RoutePoints, h: float, accel: float, clearance: FlightClearance
) -> tuple[RoutePoints, float, float]:
    """The nodes with a straight leg from the sloped plan to ``h`` (lowered while the leg is
    blocked) and a vertical descent; also returns the height used."""
    home = np.asarray(uav.home, dtype=float)
    m = len(pts.arr)
    first = int(np.flatnonzero(pts.poly)[0]) - 1 if pts.poly.any() else 1
    height = h
    while True:
        t_l = _crossing(uav, pts.dep[first], pts.arr[-1], height, rising=False)
        if t_l is None:
            raise fail(uav, f"it never flies {height:g} m above its slot before landing")
        leave = uav.trajectory.evaluate(t_l)  # type: ignore[union-attr]
        top = np.array([home[0], home[1], home[2] + height])
        blocked = clearance.blocking(np.array([leave, top]), np.array([top, home]))
        if not any(blocked):
            break
        if height <= LOWEST_LEAVE_M:
            raise fail(
                uav,
                f"the plan descends to its slot on a slope and the straight leg from it to the "
                f"slot would enter {next(b for b in blocked if b)} even from {height:g} m",
            )
        height = max(LOWEST_LEAVE_M, 0.5 * height)
    skipped = [k for k in range(1, m - 1) if pts.dep[k] > t_l]
    _only_passing(uav, [pts.tags[k] for k in skipped], "landing")
    t_top = pts.arr[-1] - _climb_time(
        pts.arr[-1] - t_l, height, float(np.linalg.norm(leave - top)), accel
    )
    keep = [k for k in range(m - 1) if k not in skipped]
    out = RoutePoints(
        np.vstack([pts.p[keep], leave, top, pts.p[-1]]),
        np.r_[pts.arr[keep], t_l, t_top, pts.arr[-1]],
        np.r_[pts.dep[keep], t_l, t_top, pts.dep[-1]],
        [
            *(pts.tags[k] for k in keep),
            [("descent", None, None)],
            [("slot", None, None)],
            pts.tags[-1],
        ],
        np.r_[pts.rest[keep], False, True, True],
        np.r_[pts.poly[keep], True, False, False],
    )
    return out, t_l, height


def slot_legs(
    uav: UavPlan,
    nodes: RoutePoints,
    vertical: tuple[bool, bool],
    params: SamplingParams,
    accel: float,
    clearance: FlightClearance,
) -> tuple[RoutePoints, tuple[float | None, float | None], list[str]]:
    """The nodes with a vertical takeoff and landing at the slot.

    ``nodes`` start and end at the slot; ``vertical`` says whether the plan climbs and
    descends vertically (:func:`vertical_ends`), in which case node 1 and node -2 are the tops
    of the columns. Returns the nodes, the times from and until which the items follow the
    plan's path (None where the plan is vertical), and warnings.
    """
    tol = params.tolerance
    home = np.asarray(uav.home, dtype=float)
    n = len(nodes.arr)
    for k in (0, n - 1):
        if np.linalg.norm(nodes.p[k] - home) > tol:
            where = "start" if k == 0 else "end"
            raise fail(uav, f"the route does not {where} at its slot {tuple(home)} on the ground")
    warnings: list[str] = []
    for ok, (i, j, what) in zip(
        vertical, ((0, 1, "climb"), (n - 2, n - 1, "descent")), strict=True
    ):
        if ok:
            off = _swing(uav, nodes.dep[i], nodes.arr[j])
            if off > tol:
                warnings.append(
                    f"UAV {uav.id}: the plan's trajectory swings {off:.1f} m off its vertical "
                    f"{what} above its slot; the items keep to the vertical"
                )
    pts = nodes
    follow: list[float | None] = [None, None]
    h = params.takeoff_alt
    if not vertical[0]:
        pts, follow[0] = _sloped_up(uav, pts, h, accel, clearance)
        warnings.append(
            f"UAV {uav.id}: the plan climbs from its slot on a slope; the items climb vertically "
            f"to {h:g} m and join it at {follow[0]:.1f} s"
        )
    if not vertical[1]:
        pts, follow[1], used = _sloped_down(uav, pts, h, accel, clearance)
        warnings.append(
            f"UAV {uav.id}: the plan descends to its slot on a slope; the items leave it at "
            f"{follow[1]:.1f} s and descend vertically from {used:g} m"
        )
    return pts, (follow[0], follow[1]), warnings
