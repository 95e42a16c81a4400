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

from .clear_legs import keep_margin, split_blocked
from .clearance import FlightClearance
from .legs import linspaces, split_legs
from .route_model import RoutePoints, Tag, fail, insert_points, is_stop, row_norms
from .sampling_params import SamplingParams
from .slot_legs import slot_legs, vertical_ends

__all__ = [
    "KEPT_KINDS",
    "RoutePoints",
    "fail",
    "insert_points",
    "is_stop",
    "keep_margin",
    "route_points",
    "split_blocked",
]

#: Waypoint kinds that always become mission waypoints.
KEPT_KINDS = frozenset({"slot", "depot", "target", "father", "entry", "exit"})
_MERGE_M = 1e-3
_CONSISTENT_M = 0.1
#: Speed (m/s) below which the trajectory counts as at rest at a kept waypoint.
_STILL_MPS = 0.02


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
        row_norms(tr.evaluate(arr) - enu),
        row_norms(tr.evaluate(dep) - enu),
    )
    bad = int(np.argmax(err))
    if err[bad] > _CONSISTENT_M:
        w = wps[keep[bad]]
        raise fail(
            uav,
            f"waypoint {keep[bad]} ({w.kind} {w.id or ''}) is {err[bad]:.2f} m from the "
            f"trajectory at {w.arrival:.2f}-{w.departure:.2f} s: waypoints and trajectory disagree",
        )
    # At rest where the plan says so, or where its trajectory is still (some plans leave
    # ``stop`` unset at a point they pass at 0 m/s).
    still = row_norms(tr.evaluate(arr, 1)) < _STILL_MPS
    at_rest = [bool(wps[i].stop) or bool(s) for i, s in zip(keep, still, strict=True)]
    rows: list[int] = [0]
    tags: list[list[Tag]] = [[_tag(wps[keep[0]])]]
    rest = [at_rest[0]]
    dep_out = [float(dep[0])]
    # Until a point is merged, the one it is compared with is its predecessor: without two
    # consecutive points that close (the usual case), nothing is merged.
    step = row_norms(np.diff(enu, axis=0))
    merging = bool(np.any(step < 3.0 * _MERGE_M))
    if not merging:
        rows = list(range(len(keep)))
        tags = [[_tag(wps[i])] for i in keep]
        rest = at_rest
        dep_out = dep.tolist()
    for j in range(1, len(keep) if merging else 1):
        w = wps[keep[j]]
        same = np.linalg.norm(enu[j] - enu[rows[-1]]) < _MERGE_M
        if same and _stationary(tr, dep_out[-1], arr[j], enu[j], tol):
            dep_out[-1] = float(dep[j])
            tags[-1].append(_tag(w))
            rest[-1] = rest[-1] or at_rest[j]
            continue
        rows.append(j)
        tags.append([_tag(w)])
        rest.append(at_rest[j])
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
        frac = linspaces([(0.0, 1.0)] * len(counts), counts)
        t = out.arr[owner] + frac * (out.dep[owner] - out.arr[owner])
        off = row_norms(tr.evaluate(t) - out.p[owner])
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
    return bool(np.all(row_norms(tr.evaluate(t) - p) <= tol))  # type: ignore[attr-defined]


def route_points(
    uav: UavPlan,
    params: SamplingParams,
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
    done = split_legs(tr, spans, tol - params.track_margin)
    pts = insert_points(uav, nodes, {k: t[1:-1] for k, t in zip(legs, done, strict=True)})
    pts = split_blocked(uav, _merge_close(pts), clearance, warnings)
    pts = split_blocked(uav, keep_margin(uav, pts, clearance), clearance)
    return pts, follow, warnings


def _merge_close(pts: RoutePoints) -> RoutePoints:
    """Fold a point that is (almost) where the previous one is into it, as a hold (``pts``
    itself where there is none)."""
    n = len(pts.arr)
    # Points of a merged run are all within _MERGE_M of its first, so consecutive ones are
    # within twice that: without such a pair (the usual case) there is nothing to fold.
    step = row_norms(np.diff(pts.p, axis=0))
    if not np.any(step[1 : n - 2] < 3.0 * _MERGE_M):
        return pts
    keep = [0]
    for k in range(1, n):
        j = keep[-1]
        if 1 < k < n - 1 and np.linalg.norm(pts.p[k] - pts.p[j]) < _MERGE_M:
            pts.dep[j] = pts.dep[k]
            pts.tags[j] = pts.tags[j] + pts.tags[k]
            pts.rest[j] = pts.rest[j] or pts.rest[k]
        else:
            keep.append(k)
    return pts.take(keep)
