"""Acceptance radii (param2) of pass-through waypoints: fast enough corners, clear corner cuts.

An autopilot flying a mission switches to the next leg as soon as it is within the acceptance
radius ``R`` of a pass-through waypoint (or past the plane through it); it then turns onto the
next leg, cutting the corner. Two things follow, and :func:`acceptance_radii` weighs them for
every pass-through point:

- the speed a turn by ``theta`` allows within the radius is ``sqrt(a R / sin(theta / 2))``
  (:func:`~mission_export.speed_model.corner_speed`): a radius below
  ``v**2 sin(theta / 2) / a`` makes the vehicle brake for the corner, and a vehicle that brakes
  into a tight corner overshoots it on the way out. The radius is sized so that the corner
  allows the leg's speed (with a margin), between a floor (1 m, or one second of flight on a
  slow leg) and ``accept_radius_pass``, and never more than half of either neighbouring leg;
- the corner the vehicle cuts lies inside the triangle of the waypoint and the points ``R``
  before and after it on the two legs (measured on the autopilot model: at most ``R
  sin(theta / 2)`` inside the polyline, taken with a 25 % margin). Where that triangle reaches
  into an obstacle (:class:`~mission_export.clearance.FlightClearance`) the radius is halved
  until it does not, down to ``accept_radius_min``; where even that is not enough, or where it
  leaves the vehicle braking hard for the corner, the two neighbouring legs are split on the
  trajectory (smaller turns) and the radii are chosen again.

Where the vehicle switches early matters to the timing: :func:`switch_leads` gives, for every
point, how long before reaching it the plan is one radius away (the speed model flies legs
from switch to switch, see :mod:`mission_export.sampling`).
"""

from __future__ import annotations

from operator import itemgetter

import numpy as np

from gcsplan.planning.model import Trajectory, UavPlan

from .clear_legs import split_blocked
from .clearance import FlightClearance
from .route_model import RoutePoints, insert_points, row_norms, stop_points
from .sampling_params import SamplingParams

__all__ = ["CUT_MARGIN", "acceptance_radii", "switch_leads", "turn_geometry"]

#: Factor on the corner-cut triangle checked against obstacles.
CUT_MARGIN = 1.25
#: Share of the acceleration a corner is sized with (the rest is margin).
_CORNER_ACCEL_SHARE = 0.8
#: Radius floor (m) where nothing asks for a smaller one: robust for real position control.
_FLOOR_M = 1.0
#: Seconds of flight the floor is at most: a slow leg gets a small sphere, or the vehicle
#: would switch (and cut across to the next leg) many seconds before the point.
_FLOOR_S = 1.0
#: Share of the tolerance a corner cut may take (R sin(theta / 2) at most this much of it).
_CUT_SHARE = 0.25
#: Waypoint kinds of a zone boundary.
_EDGES = frozenset({"entry", "exit"})
_kind = itemgetter(0)  # a tag's waypoint kind
#: Seconds of flight the radius spans at most at a zone entry or exit.
_EDGE_S = 0.25
#: Rounds of splitting legs next to corners that cannot be cut safely.
_SPLIT_ROUNDS = 4
#: Legs shorter than this (m) are not split for a corner.
_SPLIT_MIN_M = 0.5
#: Bisection rounds of :func:`switch_leads` before Newton's method (bracket / 2**8).
_BISECT_ROUNDS = 8
#: Newton rounds of :func:`switch_leads` (quadratic: from a bracket of 0.04 s to 1e-11 s).
_NEWTON_ROUNDS = 3
#: Distance error (m) below which a Newton result is kept; others finish by bisection.
_CONVERGED_M = 1e-9
#: Bisection rounds that finish the points Newton's method did not converge on.
_FINISH_ROUNDS = 36


def turn_geometry(p: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per point of the polyline ``p`` (N, 3): unit direction of the leg into it, of the leg out
    of it (zeros where there is none), and the turn angle between them (radians, 0 at the
    ends and next to zero-length legs)."""
    d = np.diff(p, axis=0)
    length = row_norms(d)
    u = np.where(length[:, None] > 1e-9, d / np.maximum(length, 1e-12)[:, None], 0.0)
    zero = np.zeros((1, 3))
    u_in = np.vstack([zero, u])
    u_out = np.vstack([u, zero])
    cos = np.clip(np.einsum("ij,ij->i", u_in, u_out), -1.0, 1.0)
    theta = np.where(
        (row_norms(u_in) > 0) & (row_norms(u_out) > 0),
        np.arccos(cos),
        0.0,
    )
    return u_in, u_out, theta


def _proxy_speeds(uav: UavPlan, pts: RoutePoints, k: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Per point: the speed it is approached with (the larger of the plan's speed there and
    the mean speed of the leg into it) and the larger of that and the mean speed of the leg
    out of it (m/s)."""
    tr = uav.trajectory
    assert tr is not None
    v_plan = row_norms(tr.evaluate(pts.arr[k], 1).reshape(-1, 3))
    l_in = row_norms(pts.p[k] - pts.p[k - 1])
    l_out = row_norms(pts.p[k + 1] - pts.p[k])
    t_in = np.maximum(pts.arr[k] - pts.dep[k - 1], 1e-3)
    t_out = np.maximum(pts.arr[k + 1] - pts.dep[k], 1e-3)
    approach = np.maximum(v_plan, l_in / t_in)
    return approach, np.maximum(approach, l_out / t_out)


def _cut(
    pts: RoutePoints, k: np.ndarray, r: np.ndarray, u_in: np.ndarray, u_out: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Ends of the segment that closes the corner-cut triangle of each point (margin applied)."""
    s = pts.p[k] - CUT_MARGIN * r[:, None] * u_in[k]
    j = pts.p[k] + CUT_MARGIN * r[:, None] * u_out[k]
    return s, j


def _choose(
    uav: UavPlan, pts: RoutePoints, params: SamplingParams, accel: float, clear: FlightClearance
) -> tuple[np.ndarray, set[int]]:
    """Radii of one polyline, and the points whose neighbouring legs should be split."""
    n = len(pts.arr)
    radius = np.zeros(n)
    k = np.flatnonzero(~stop_points(pts, params.min_hold))
    k = k[(k >= 2) & (k < n - 2)]
    if len(k) == 0:
        return radius, set()
    u_in, u_out, theta = turn_geometry(pts.p)
    l_in = row_norms(pts.p[k] - pts.p[k - 1])
    l_out = row_norms(pts.p[k + 1] - pts.p[k])
    cap = np.minimum.reduce([np.full(len(k), params.accept_radius_pass), 0.5 * l_in, 0.5 * l_out])
    approach, v = (1.1 * x for x in _proxy_speeds(uav, pts, k))
    a = accel if np.isfinite(accel) else 1e9
    r_speed = v * v * np.sin(0.5 * theta[k]) / (_CORNER_ACCEL_SHARE * a)
    floor = np.minimum(min(_FLOOR_M, params.accept_radius_pass), _FLOOR_S * approach)
    r = np.minimum(cap, np.maximum(floor, CUT_MARGIN * r_speed))
    # The corner cut stays within a quarter of the tolerance of the path...
    half = np.maximum(np.sin(0.5 * theta[k]), 1e-9)
    by_tol = _CUT_SHARE * params.tolerance / half
    tight = by_tol < r
    r = np.minimum(r, by_tol)
    # ... and a zone boundary is passed where it is, within a quarter second.
    edge = np.zeros(n, dtype=bool)
    at_edge = [i for i, tg in enumerate(pts.tags) if tg and not _EDGES.isdisjoint(map(_kind, tg))]
    edge[at_edge] = True
    edge = edge[k]
    r[edge] = np.minimum(r[edge], _EDGE_S * approach[edge])
    r = np.maximum(r, np.minimum(params.accept_radius_min, cap))
    # Where the plan itself is not clear the items follow it as it is: no corner checks.
    ok = clear.near_unclear(pts.arr[k])
    for _ in range(12):  # halve until the cut keeps the margin (or at the smallest radius)
        todo = np.flatnonzero(~ok)
        if len(todo) == 0:
            break
        s, j = _cut(pts, k[todo], r[todo], u_in, u_out)
        good = clear.clear_soft(s, j)
        ok[todo[good]] = True
        smallest = r[todo] <= params.accept_radius_min * 1.0001
        shrink = todo[~good & ~smallest]
        if len(shrink) == 0:
            break
        r[shrink] = np.maximum(0.5 * r[shrink], np.minimum(params.accept_radius_min, cap[shrink]))
    s, j = _cut(pts, k, r, u_in, u_out)
    hard = clear.clear(s, j) | clear.near_unclear(pts.arr[k])
    radius[k] = r
    braking = r < 0.5 * np.minimum(r_speed, cap)
    # Splitting helps where the legs are long enough to be split and the point itself is
    # clear (a point the plan puts inside an obstacle has no clear corner to cut).
    inside = ~clear.clear(pts.p[k], pts.p[k])
    room = np.minimum(l_in, l_out) >= _SPLIT_MIN_M
    split = set(k[(~hard | (braking & (~ok | tight))) & room & ~inside].tolist())
    return radius, split


def acceptance_radii(
    uav: UavPlan,
    pts: RoutePoints,
    params: SamplingParams,
    accel: float,
    clear: FlightClearance,
) -> tuple[RoutePoints, np.ndarray]:
    """The route points (with any legs split, see the module docstring) and the acceptance
    radius of every point (m; 0 where the vehicle stops)."""
    for _ in range(_SPLIT_ROUNDS):
        radius, split = _choose(uav, pts, params, accel, clear)
        legs = {j for k in split for j in (k, k + 1) if pts.poly[j]}
        if not legs:
            return pts, radius
        mids = {j: np.array([0.5 * (pts.dep[j - 1] + pts.arr[j])]) for j in sorted(legs)}
        pts = split_blocked(uav, insert_points(uav, pts, mids), clear)
    radius, _ = _choose(uav, pts, params, accel, clear)
    return pts, radius


def _distance(tr: Trajectory, t: np.ndarray, target: np.ndarray) -> np.ndarray:
    return row_norms(tr.evaluate(t).reshape(-1, 3) - target)


def switch_leads(
    uav: UavPlan, pts: RoutePoints, radius: np.ndarray, only: np.ndarray | None = None
) -> np.ndarray:
    """Per point, how long (s) before its planned arrival the plan is ``radius`` away from it
    (0 where the radius is 0): when a vehicle on time switches to the next leg.

    ``only`` (boolean, per point) limits the work to those points (0 elsewhere); each point's
    lead depends on its own radius alone, so a caller that changes a few radii recomputes just
    those.
    """
    tr = uav.trajectory
    assert tr is not None
    lead = np.zeros(len(pts.arr))
    k = np.flatnonzero(radius > 0 if only is None else (radius > 0) & only)
    k = k[k >= 1]
    if len(k) == 0:
        return lead
    lo = pts.dep[k - 1].copy()
    hi = pts.arr[k].copy()
    target = pts.p[k]
    r = radius[k]
    # Farther than the radius at lo, closer at hi. A few bisection rounds bring the bracket to
    # a fraction of a second, where the distance is smooth and Newton's method on it
    # converges quadratically; a Newton step that leaves the bracket is replaced by bisection.
    # Points where it has not converged (a vehicle slowing to the point: a near double root;
    # a point the plan passes just outside the radius: no crossing, the switch is at the
    # point) finish by bisection, as all of them once did.
    t = 0.5 * (lo + hi)
    for _ in range(_BISECT_ROUNDS):
        far = _distance(tr, t, target) > r
        lo = np.where(far, t, lo)
        hi = np.where(far, hi, t)
        t = 0.5 * (lo + hi)
    for i in range(_NEWTON_ROUNDS + 1):
        d = tr.evaluate(t).reshape(-1, 3) - target
        dist = row_norms(d)
        far = dist > r
        lo = np.where(far, t, lo)
        hi = np.where(far, hi, t)
        if i == _NEWTON_ROUNDS:  # the last Newton point only updates the bracket
            break
        rate = np.einsum("ij,ij->i", d, tr.evaluate(t, 1).reshape(-1, 3))
        with np.errstate(divide="ignore", invalid="ignore"):
            step = t - (dist - r) * dist / rate  # d(dist)/dt = (d . v) / dist
        inside = np.isfinite(step) & (step >= lo) & (step <= hi)
        t = np.where(inside, step, 0.5 * (lo + hi))
    slow = np.flatnonzero(np.abs(dist - r) > _CONVERGED_M)
    if len(slow):
        s_lo, s_hi, s_target, s_r = lo[slow], hi[slow], target[slow], r[slow]
        for _ in range(_FINISH_ROUNDS):
            mid = 0.5 * (s_lo + s_hi)
            far = _distance(tr, mid, s_target) > s_r
            s_lo = np.where(far, mid, s_lo)
            s_hi = np.where(far, s_hi, mid)
        t[slow] = 0.5 * (s_lo + s_hi)
    lead[k] = pts.arr[k] - t
    return lead
