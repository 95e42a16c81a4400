"""The points a UAV's mission items visit: kept plan waypoints, pass-through points, slot legs.

:func:`route_points` keeps every waypoint of the plan that matters (slots, targets, father
points, zone entries and exits, and every point where the UAV stops or holds), checks them
against the trajectory, gives the route a vertical takeoff and landing at the slot, and adds
the pass-through points of :func:`mission_export.legs.split_legs`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from gcsplan.errors import ExportError
from gcsplan.planning.model import UavPlan

from .legs import split_legs
from .sampling_params import SamplingParams

__all__ = ["KEPT_KINDS", "RoutePoints", "fail", "is_stop", "route_points"]

#: Waypoint kinds that always become mission waypoints.
KEPT_KINDS = frozenset({"slot", "depot", "target", "father", "entry", "exit"})
_MERGE_M = 1e-3
_CONSISTENT_M = 0.1


@dataclass
class RoutePoints:
    """The points a UAV's items visit: ENU positions, times, tags; index 0 is on the ground."""

    p: np.ndarray
    arr: np.ndarray
    dep: np.ndarray
    tags: list[list[tuple[str, str | None, str | None]]]


def fail(uav: UavPlan, what: str) -> ExportError:
    """The ExportError for ``what`` is wrong with a UAV's plan, naming the UAV."""
    return ExportError(f"UAV {uav.id}: {what}")


def _nodes(uav: UavPlan, min_hold: float, tol: float) -> RoutePoints:
    """The plan waypoints that are kept, checked against the trajectory, coincident ones merged."""
    tr = uav.trajectory
    assert tr is not None
    wps = uav.waypoints
    keep = []
    for i, w in enumerate(wps):
        if w.departure < w.arrival - 1e-9:
            raise fail(uav, f"waypoint {i} ({w.kind}) departs before it arrives")
        if i and w.arrival < wps[i - 1].departure - 1e-6:
            raise fail(uav, f"waypoint {i} ({w.kind}) is not in time order")
        if w.kind in KEPT_KINDS or w.stop or w.hold >= min_hold:
            keep.append(i)
    if len(keep) < 4:
        raise fail(uav, "the route needs a slot, a climb, a descent and a landing")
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
    out = RoutePoints(enu[:1], arr[:1], dep[:1], [[_tag(wps[keep[0]])]])
    for j in range(1, len(keep)):
        w = wps[keep[j]]
        same = np.linalg.norm(enu[j] - out.p[-1]) < _MERGE_M
        if same and _stationary(tr, out.dep[-1], arr[j], enu[j], tol):
            out.dep[-1] = dep[j]
            out.tags[-1].append(_tag(w))
            continue
        out.p = np.vstack([out.p, enu[j]])
        out.arr = np.append(out.arr, arr[j])
        out.dep = np.append(out.dep, dep[j])
        out.tags.append([_tag(w)])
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


def _tag(w: object) -> tuple[str, str | None, str | None]:
    return (w.kind, w.id, w.zone)  # type: ignore[attr-defined]


def _stationary(tr: object, t0: float, t1: float, p: np.ndarray, tol: float) -> bool:
    if t1 <= t0:
        return True
    t = np.linspace(t0, t1, max(2, math.ceil((t1 - t0) / 0.1) + 1))
    return bool(np.all(np.linalg.norm(tr.evaluate(t) - p, axis=1) <= tol))  # type: ignore[attr-defined]


def _vertical(uav: UavPlan, t0: float, t1: float, tol: float) -> bool:
    """Whether the trajectory stays above the slot (within ``tol`` horizontally) on [t0, t1]."""
    tr = uav.trajectory
    assert tr is not None
    t = np.linspace(t0, t1, max(2, math.ceil((t1 - t0) / 0.05) + 1))
    off = np.linalg.norm(tr.evaluate(t)[:, :2] - np.asarray(uav.home[:2]), axis=1)
    return bool(np.max(off) <= tol)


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


def _ends(
    uav: UavPlan, nodes: RoutePoints, params: SamplingParams, accel: float
) -> tuple[RoutePoints, set[int], tuple[float | None, float | None]]:
    """The nodes with a vertical takeoff and landing at the slot, the legs flown straight, and
    the times from and until which the items follow the plan's path (None: all along).

    A plan that climbs vertically above the slot (its second point above the slot, at least
    ``takeoff_alt`` up) takes off to that point. A plan that climbs on a slope from the ground
    gets a vertical climb to ``takeoff_alt`` and one straight leg to where its trajectory
    passes that height; the landing likewise in reverse. Those legs (returned, by the index of
    the node they end at) are not split: they are where the vehicle leaves the plan's path
    (by up to ``takeoff_alt``), which autopilots cannot fly as a sloped climb from the ground.
    """
    tol = params.tolerance
    home = np.asarray(uav.home, dtype=float)
    n = len(nodes.arr)
    for k in (0, n - 1):
        if np.linalg.norm(nodes.p[k] - home) > tol:
            where = "start" if k == 0 else "end"
            raise fail(uav, f"the route does not {where} at its slot {tuple(home)} on the ground")
    h = params.takeoff_alt
    ok_up = (
        np.linalg.norm(nodes.p[1, :2] - home[:2]) <= tol
        and nodes.p[1, 2] - home[2] >= h
        and _vertical(uav, nodes.dep[0], nodes.arr[1], tol)
    )
    ok_down = (
        np.linalg.norm(nodes.p[-2, :2] - home[:2]) <= tol
        and nodes.p[-2, 2] - home[2] >= h
        and _vertical(uav, nodes.dep[-2], nodes.arr[-1], tol)
    )
    if ok_up and ok_down:
        return nodes, set(), (None, None)
    t_j = t_l = None
    p, arr, dep, tags = list(nodes.p), list(nodes.arr), list(nodes.dep), list(nodes.tags)
    straight: set[str] = set()
    if not ok_up:
        t_j = _crossing(uav, nodes.dep[0], nodes.arr[-1], h, rising=True)
        if t_j is None:
            raise fail(uav, f"it never climbs {h:g} m above its slot (--takeoff-alt)")
        skipped = [k for k in range(1, n - 1) if arr[k] < t_j]
        _only_passing(uav, [tags[k] for k in skipped], "takeoff")
        join = uav.trajectory.evaluate(t_j)  # type: ignore[union-attr]
        top = np.array([home[0], home[1], home[2] + h])
        t_top = dep[0] + _climb_time(t_j - dep[0], h, float(np.linalg.norm(join - top)), accel)
        keep = [k for k in range(n) if k not in skipped]
        p = [p[0], top, join, *(p[k] for k in keep[1:])]
        arr = [arr[0], t_top, t_j, *(arr[k] for k in keep[1:])]
        dep = [dep[0], t_top, t_j, *(dep[k] for k in keep[1:])]
        tags = [
            tags[0],
            [("slot", None, None)],
            [("climb", None, None)],
            *(tags[k] for k in keep[1:]),
        ]
        straight.add("up")
    if not ok_down:
        m = len(arr)
        t_l = _crossing(uav, dep[2 if "up" in straight else 1], arr[-1], h, rising=False)
        if t_l is None:
            raise fail(uav, f"it never flies {h:g} m above its slot before landing")
        skipped = [k for k in range(1, m - 1) if dep[k] > t_l]
        _only_passing(uav, [tags[k] for k in skipped], "landing")
        leave = uav.trajectory.evaluate(t_l)  # type: ignore[union-attr]
        top = np.array([home[0], home[1], home[2] + h])
        t_top = arr[-1] - _climb_time(arr[-1] - t_l, h, float(np.linalg.norm(leave - top)), accel)
        keep = [k for k in range(m) if k not in skipped]
        p = [*(p[k] for k in keep[:-1]), leave, top, p[-1]]
        arr = [*(arr[k] for k in keep[:-1]), t_l, t_top, arr[-1]]
        dep = [*(dep[k] for k in keep[:-1]), t_l, t_top, dep[-1]]
        tags = [*(tags[k] for k in keep[:-1]), [("descent", None, None)], [("slot", None, None)],
                tags[-1]]  # fmt: skip
        straight.add("down")
    out = RoutePoints(np.array(p, dtype=float), np.array(arr), np.array(dep), tags)
    legs = set()
    if "up" in straight:
        legs.add(2)  # top of the climb -> where the plan passes takeoff_alt
    if "down" in straight:
        legs.add(len(out.arr) - 2)  # where the plan passes takeoff_alt -> top of the descent
    return out, legs, (t_j, t_l)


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


def route_points(
    uav: UavPlan, params: SamplingParams, speed_bound: float, accel: float
) -> tuple[RoutePoints, tuple[float | None, float | None]]:
    """Kept waypoints plus the pass-through points that keep every chord within tolerance.

    Also returns the times from and until which the items follow the plan's path (see
    :func:`_ends`; None when the plan climbs and descends vertically above its slot).
    """
    tr = uav.trajectory
    assert tr is not None
    tol = params.tolerance
    nodes, straight, follow = _ends(uav, _nodes(uav, params.min_hold, tol), params, accel)
    n = len(nodes.arr)
    # Every leg but the takeoff, the landing and the straight ones gets pass-through points.
    split = [k for k in range(1, n - 2) if k + 1 not in straight]
    done = split_legs(tr, [(nodes.dep[k], nodes.arr[k + 1]) for k in split], tol, speed_bound)
    inner = {k: t[1:-1] for k, t in zip(split, done, strict=True)}
    times = [nodes.arr[:2]]
    deps = [nodes.dep[:2]]
    is_node = [np.ones(2, dtype=bool)]
    tags = [nodes.tags[0], nodes.tags[1]]
    for k in range(1, n - 1):  # the leg from node k to node k + 1
        t = inner.get(k, np.empty(0))
        times.append(t)
        deps.append(t)
        is_node.append(np.zeros(len(t), dtype=bool))
        tags.extend([] for _ in t)
        times.append(nodes.arr[k + 1 : k + 2])
        deps.append(nodes.dep[k + 1 : k + 2])
        is_node.append(np.ones(1, dtype=bool))
        tags.append(nodes.tags[k + 1])
    arr, dep, node = np.concatenate(times), np.concatenate(deps), np.concatenate(is_node)
    p = np.empty((len(arr), 3))
    p[node] = nodes.p
    p[~node] = tr.evaluate(arr[~node]).reshape(-1, 3)
    return _merge_close(RoutePoints(p, arr, dep, tags)), follow


def _merge_close(pts: RoutePoints) -> RoutePoints:
    """Fold a point that is (almost) where the previous one is into it, as a hold."""
    keep = [0]
    for k in range(1, len(pts.arr)):
        j = keep[-1]
        if 1 < k < len(pts.arr) - 1 and np.linalg.norm(pts.p[k] - pts.p[j]) < _MERGE_M:
            pts.dep[j] = pts.dep[k]
            pts.tags[j] = pts.tags[j] + pts.tags[k]
        else:
            keep.append(k)
    idx = np.asarray(keep)
    return RoutePoints(pts.p[idx], pts.arr[idx], pts.dep[idx], [pts.tags[k] for k in keep])


def is_stop(k: int, pts: RoutePoints, min_hold: float) -> bool:
    """Whether the vehicle is at rest at point ``k``: top of the climb, top of the descent, the
    landing, or a hold of at least ``min_hold`` seconds."""
    n = len(pts.arr)
    return k in (1, n - 2, n - 1) or pts.dep[k] - pts.arr[k] >= min_hold
