"""The points a UAV's mission items visit: kept plan waypoints, pass-through points, slot legs.

:func:`route_points` keeps every waypoint of the plan that matters (slots, targets, father
points, zone entries and exits, every point where the plan is at rest or holds, and the tops of
the vertical climb and descent), checks them against the trajectory, gives the route a vertical
takeoff and landing at the slot (:mod:`mission_export.slot_legs`), adds the pass-through points
of :func:`mission_export.legs.split_legs` (every chord within the tolerance of the polynomial),
and splits every chord that enters an inflated obstacle
(:class:`~mission_export.clearance.FlightClearance`) until none does.
"""

from __future__ import annotations

import math

import numpy as np

from gcsplan.planning.model import UavPlan

from .clearance import FlightClearance
from .legs import split_legs
from .route_model import RoutePoints, Tag, fail, is_stop
from .sampling_params import SamplingParams
from .slot_legs import slot_legs, vertical_ends

__all__ = [
    "KEPT_KINDS",
    "RoutePoints",
    "fail",
    "insert_points",
    "is_stop",
    "keep_margin",
    "movable",
    "route_points",
    "split_blocked",
]

#: Waypoint kinds that always become mission waypoints.
KEPT_KINDS = frozenset({"slot", "depot", "target", "father", "entry", "exit"})
_MERGE_M = 1e-3
_CONSISTENT_M = 0.1
#: Rounds of halving a blocked chord (a chord 1/2^16 as long).
_SPLIT_ROUNDS = 16
#: Chords shorter than this (m) are not split for the tracking margin.
_MARGIN_SPLIT_M = 1.0


def _kept(uav: UavPlan, min_hold: float, ends: tuple[int | None, int | None]) -> list[int]:
    """Indices of the plan waypoints that become route points (see the module docstring)."""
    wps = uav.waypoints
    keep = []
    for i, w in enumerate(wps):
        if w.departure < w.arrival - 1e-9:
            raise fail(uav, f"waypoint {i} ({w.kind}) departs before it arrives")
        if i and w.arrival < wps[i - 1].departure - 1e-6:
            raise fail(uav, f"waypoint {i} ({w.kind}) is not in time order")
        if w.kind in KEPT_KINDS or w.stop or w.hold >= min_hold:
            keep.append(i)
    up, down = ends
    last = len(wps) - 1
    # The vertical columns above the slot are flown as one takeoff and one landing.
    lo = 0 if up is None else up
    hi = last if down is None else down
    keep = sorted({i for i in keep if i == 0 or i == last or lo <= i <= hi} | {lo, hi, 0, last})
    if len(keep) < 4:
        raise fail(uav, "the route needs a slot, a climb, a descent and a landing")
    return keep


def _nodes(uav: UavPlan, keep: list[int], min_hold: float, tol: float) -> RoutePoints:
    """The kept waypoints, checked against the trajectory, coincident ones merged."""
    tr = uav.trajectory
    assert tr is not None
    wps = uav.waypoints
    enu = np.array([wps[i].enu for i in keep], dtype=float)
    arr = np.array([wps[i].arrival for i in keep])
    dep = np.array([wps[i].departure for i in keep])
    err = np.maximum(
        np.linalg.norm(tr.evaluate(arr) - enu, axis=1),
        np.linalg.norm(tr.evaluate(dep) - enu, axis=1),
    )
    bad = int(np.argmax(err))
    if err[bad] > _CONSISTENT_M:
        w = wps[keep[bad]]
        raise fail(
            uav,
            f"waypoint {keep[bad]} ({w.kind} {w.id or ''}) is {err[bad]:.2f} m from the "
            f"trajectory at {w.arrival:.2f}-{w.departure:.2f} s: waypoints and trajectory disagree",
        )
    rows: list[int] = [0]
    tags: list[list[Tag]] = [[_tag(wps[keep[0]])]]
    rest = [bool(wps[keep[0]].stop)]
    dep_out = [float(dep[0])]
    for j in range(1, len(keep)):
        w = wps[keep[j]]
        same = np.linalg.norm(enu[j] - enu[rows[-1]]) < _MERGE_M
        if same and _stationary(tr, dep_out[-1], arr[j], enu[j], tol):
            dep_out[-1] = float(dep[j])
            tags[-1].append(_tag(w))
            rest[-1] = rest[-1] or bool(w.stop)
            continue
        rows.append(j)
        tags.append([_tag(w)])
        rest.append(bool(w.stop))
        dep_out.append(float(dep[j]))
    n = len(rows)
    poly = np.ones(n, dtype=bool)
    poly[[0, 1, n - 1]] = False  # the ground point, the takeoff and the landing
    out = RoutePoints(enu[rows], arr[rows], np.array(dep_out), tags, np.array(rest), poly)
    # Every hold: the trajectory stays on its point (sampled every 0.1 s, all holds at once).
    held = np.flatnonzero(out.dep - out.arr >= min_hold)
    if len(held):
        counts = np.maximum(2, np.ceil((out.dep[held] - out.arr[held]) / 0.1).astype(int) + 1)
        owner = np.repeat(held, counts)
        frac = np.concatenate([np.linspace(0.0, 1.0, c) for c in counts])
        t = out.arr[owner] + frac * (out.dep[owner] - out.arr[owner])
        off = np.linalg.norm(tr.evaluate(t) - out.p[owner], axis=1)
        if np.any(off > min(tol, _CONSISTENT_M)):
            k = owner[int(np.argmax(off))]
            raise fail(uav, f"the trajectory moves during the hold at {out.arr[k]:.2f} s")
    return out


def _tag(w: object) -> Tag:
    return (w.kind, w.id, w.zone)  # type: ignore[attr-defined]


def _stationary(tr: object, t0: float, t1: float, p: np.ndarray, tol: float) -> bool:
    if t1 <= t0:
        return True
    t = np.linspace(t0, t1, max(2, math.ceil((t1 - t0) / 0.1) + 1))
    return bool(np.all(np.linalg.norm(tr.evaluate(t) - p, axis=1) <= tol))  # type: ignore[attr-defined]


def insert_points(uav: UavPlan, pts: RoutePoints, times: dict[int, np.ndarray]) -> RoutePoints:
    """``pts`` with pass-through points on the trajectory inside legs: ``times[k]`` are the
    (increasing, interior) times added to the leg into point ``k`` (which must follow the
    trajectory)."""
    tr = uav.trajectory
    assert tr is not None
    if not times:
        return pts
    order: list[tuple[int, float]] = []  # (source point, or -1 for a new one; its time)
    for k in range(len(pts.arr)):
        order.extend((-1, float(t)) for t in times.get(k, ()))
        order.append((k, float(pts.arr[k])))
    src = np.array([k for k, _ in order])
    t = np.array([t for _, t in order])
    new = src < 0
    base = np.where(new, 0, src)
    p = pts.p[base].copy()
    p[new] = tr.evaluate(t[new]).reshape(-1, 3)
    arr = np.where(new, t, pts.arr[base])
    dep = np.where(new, t, pts.dep[base])
    tags = [[] if s < 0 else list(pts.tags[s]) for s in src]
    rest = np.where(new, False, pts.rest[base])
    poly = np.where(new, True, pts.poly[base])
    return RoutePoints(p, arr, dep, tags, rest, poly)


def _trajectory_blocked(
    uav: UavPlan, pts: RoutePoints, legs: np.ndarray, clearance: FlightClearance
) -> np.ndarray:
    """For each leg (by the index of the point it ends at), whether the trajectory itself
    enters an obstacle there (sampled every 0.05 s)."""
    tr = uav.trajectory
    assert tr is not None
    counts = np.maximum(2, np.ceil((pts.arr[legs] - pts.dep[legs - 1]) / 0.05).astype(int) + 1)
    owner = np.repeat(np.arange(len(legs)), counts)
    frac = np.concatenate([np.linspace(0.0, 1.0, c) for c in counts])
    t = pts.dep[legs - 1][owner] + frac * (pts.arr[legs] - pts.dep[legs - 1])[owner]
    q = tr.evaluate(t).reshape(-1, 3)
    inside = clearance.fields.hard.inside(q, clearance.uav, clearance.sons)
    out = np.zeros(len(legs), dtype=bool)
    out[owner[inside]] = True
    return out


def split_blocked(
    uav: UavPlan,
    pts: RoutePoints,
    clearance: FlightClearance,
    warnings: list[str] | None = None,
    rounds: int = _SPLIT_ROUNDS,
) -> RoutePoints:
    """Halve (in time, on the trajectory) every chord that enters an obstacle, until none does.

    Only legs that follow the trajectory are split. A blocked straight leg that does not (a
    straight leg to a sloped plan) is refused with an ExportError naming the obstacle; where
    the trajectory itself enters an obstacle the items follow it and a warning (appended to
    ``warnings``) says where: the plan is not clear there.
    """
    given_up: set[float] = set()
    for _ in range(rounds + 1):
        ok = clearance.clear(pts.p[:-1], pts.p[1:])
        bad = np.flatnonzero(~ok) + 1  # points whose incoming leg is blocked
        bad = np.array([k for k in bad if float(pts.arr[k]) not in given_up], dtype=int)
        if len(bad) == 0:
            return pts
        fixed = [k for k in bad if not pts.poly[k] and 1 < k < len(pts.arr) - 1]
        if fixed:
            k = fixed[0]
            what = clearance.blocking(pts.p[k - 1 : k], pts.p[k : k + 1])[0]
            raise fail(
                uav,
                f"its straight leg from {pts.dep[k - 1]:.1f} s to {pts.arr[k]:.1f} s enters "
                f"{what} (the plan's takeoff or landing is not clear)",
            )
        own = np.zeros(len(bad), dtype=bool)
        split = pts.poly[bad]
        if split.any():
            own[split] = _trajectory_blocked(uav, pts, bad[split], clearance)
        for k in bad[own | ~split]:
            given_up.add(float(pts.arr[k]))
            clearance.unclear.append((float(pts.dep[k - 1]), float(pts.arr[k])))
            if warnings is not None:
                what = clearance.blocking(pts.p[k - 1 : k], pts.p[k : k + 1])[0]
                warnings.append(
                    f"UAV {uav.id}: the plan's trajectory itself enters {what} between "
                    f"{pts.dep[k - 1]:.1f} s and {pts.arr[k]:.1f} s; the items follow it there"
                )
        todo = bad[split & ~own]
        if len(todo) == 0:
            return pts
        mids = {int(k): np.array([0.5 * (pts.dep[k - 1] + pts.arr[k])]) for k in todo}
        pts = insert_points(uav, pts, mids)
    return pts


def route_points(
    uav: UavPlan,
    params: SamplingParams,
    speed_bound: float,
    accel: float,
    clearance: FlightClearance,
) -> tuple[RoutePoints, tuple[float | None, float | None], list[str]]:
    """Kept waypoints plus the pass-through points that keep every chord within tolerance of
    the trajectory and out of every obstacle.

    Also returns the times from and until which the items follow the plan's path (None when
    the plan climbs and descends vertically above its slot), and warnings.
    """
    tr = uav.trajectory
    assert tr is not None
    tol = params.tolerance
    ends = vertical_ends(uav, tol, params.takeoff_alt)
    nodes = _nodes(uav, _kept(uav, params.min_hold, ends), params.min_hold, tol)
    vertical = (ends[0] is not None, ends[1] is not None)
    nodes, follow, warnings = slot_legs(uav, nodes, vertical, params, accel, clearance)
    legs = [k for k in range(1, len(nodes.arr)) if nodes.poly[k]]
    spans = [(nodes.dep[k - 1], nodes.arr[k]) for k in legs]
    done = split_legs(tr, spans, tol - params.track_margin, speed_bound)
    pts = insert_points(uav, nodes, {k: t[1:-1] for k, t in zip(legs, done, strict=True)})
    pts = split_blocked(uav, _merge_close(pts), clearance, warnings)
    pts = split_blocked(uav, keep_margin(uav, pts, clearance), clearance)
    return pts, follow, warnings


def movable(pts: RoutePoints) -> np.ndarray:
    """Which points may be moved off the trajectory (by up to the tracking margin): those the
    route only passes (added points, avoidance corners, repair vertices), not the takeoff and
    landing, targets, father points or zone boundaries."""
    n = len(pts.arr)
    out = np.array([all(t[0] in ("corner", "vertex") for t in tg) for tg in pts.tags])
    out[[0, 1, n - 2, n - 1]] = False
    return out


def _free(pts: RoutePoints, clearance: FlightClearance) -> np.ndarray:
    """Movable points away from where the plan itself is not clear."""
    return movable(pts) & ~clearance.near_unclear(pts.arr)


def keep_margin(
    uav: UavPlan, pts: RoutePoints, clearance: FlightClearance, rounds: int = 4
) -> RoutePoints:
    """Move passing points away from obstacles (:meth:`FlightClearance.nudge`) and split the
    chords that still pass closer than half the tracking margin, a few rounds; best effort
    (a chord next to a target on a wall keeps what the plan gives it)."""
    if clearance.margin <= 0:
        return pts
    for _ in range(rounds):
        move = _free(pts, clearance)
        pts.p[move] = clearance.nudge(pts.p[move])
        ok = clearance.clear_soft(pts.p[:-1], pts.p[1:])
        length = np.linalg.norm(np.diff(pts.p, axis=0), axis=1)
        bad = [
            k for k in np.flatnonzero(~ok) + 1 if pts.poly[k] and length[k - 1] >= _MARGIN_SPLIT_M
        ]
        if not bad:
            break
        pts = insert_points(
            uav, pts, {int(k): np.array([0.5 * (pts.dep[k - 1] + pts.arr[k])]) for k in bad}
        )
    move = _free(pts, clearance)
    pts.p[move] = clearance.nudge(pts.p[move])
    return pts


def _merge_close(pts: RoutePoints) -> RoutePoints:
    """Fold a point that is (almost) where the previous one is into it, as a hold."""
    keep = [0]
    n = len(pts.arr)
    for k in range(1, n):
        j = keep[-1]
        if 1 < k < n - 1 and np.linalg.norm(pts.p[k] - pts.p[j]) < _MERGE_M:
            pts.dep[j] = pts.dep[k]
            pts.tags[j] = pts.tags[j] + pts.tags[k]
            pts.rest[j] = pts.rest[j] or pts.rest[k]
        else:
            keep.append(k)
    return pts.take(keep)
