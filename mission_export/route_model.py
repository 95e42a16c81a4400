"""The points a UAV's mission items visit, as arrays: :class:`RoutePoints`, and small helpers."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from gcsplan.errors import ExportError
from gcsplan.planning.model import UavPlan

__all__ = ["RoutePoints", "Tag", "fail", "insert_points", "is_stop", "row_norms", "stop_points"]

Tag = tuple[str, str | None, str | None]
"""What a route point is in the plan: (waypoint kind, id, zone)."""


@dataclass
class RoutePoints:
    """The points a UAV's items visit, in order; index 0 is the slot on the ground.

    ``p`` ENU metres (N, 3); ``arr`` and ``dep`` the planned arrival and departure (s);
    ``tags`` what each point is in the plan (empty for pass-through points added on the
    trajectory); ``rest`` whether the plan is at rest there (its waypoint's ``stop``);
    ``poly`` whether the leg *into* the point follows the trajectory (False for the vertical
    takeoff and landing and for straight legs that join a sloped plan).
    """

    p: np.ndarray
    arr: np.ndarray
    dep: np.ndarray
    tags: list[list[Tag]]
    rest: np.ndarray
    poly: np.ndarray

    def take(self, idx: np.ndarray | list[int]) -> RoutePoints:
        """The points at ``idx`` (a copy)."""
        i = np.asarray(idx, dtype=int)
        return RoutePoints(
            self.p[i].copy(),
            self.arr[i].copy(),
            self.dep[i].copy(),
            list(map(list, map(self.tags.__getitem__, i.tolist()))),
            self.rest[i].copy(),
            self.poly[i].copy(),
        )

    def copy(self) -> RoutePoints:
        """A deep copy."""
        return self.take(np.arange(len(self.arr)))


def fail(uav: UavPlan, what: str) -> ExportError:
    """The ExportError for ``what`` is wrong with a UAV's plan, naming the UAV."""
    return ExportError(f"UAV {uav.id}: {what}")


def is_stop(k: int, pts: RoutePoints, min_hold: float) -> bool:
    """Whether the vehicle comes to rest at point ``k``: top of the climb, top of the descent,
    the landing, a point where the plan is at rest, or a hold of at least ``min_hold`` s."""
    n = len(pts.arr)
    return k in (1, n - 2, n - 1) or bool(pts.rest[k]) or pts.dep[k] - pts.arr[k] >= min_hold


def row_norms(x: np.ndarray) -> np.ndarray:
    """The length of every row of ``x`` (N, 3), as ``np.linalg.norm(x, axis=1)`` computes it
    (the square root of numpy's sum of the row's squares), without its per-call dispatch."""
    return np.sqrt(np.add.reduce(x * x, axis=1))


def stop_points(pts: RoutePoints, min_hold: float) -> np.ndarray:
    """:func:`is_stop` of every point at once (a new boolean array, shape ``(N,)``)."""
    n = len(pts.arr)
    out = np.asarray(pts.rest, dtype=bool) | (pts.dep - pts.arr >= min_hold)
    out[[k for k in (1, n - 2, n - 1) if 0 <= k < n]] = True
    return out


def insert_points(uav: UavPlan, pts: RoutePoints, times: dict[int, np.ndarray]) -> RoutePoints:
    """``pts`` with pass-through points on the trajectory inside legs: ``times[k]`` are the
    (increasing, interior) times added to the leg into point ``k`` (which must follow the
    trajectory)."""
    tr = uav.trajectory
    assert tr is not None
    if not times:
        return pts
    n = len(pts.arr)
    legs = sorted(k for k in times if 0 <= k < n)
    added = [np.asarray(times[k], dtype=float).ravel() for k in legs]
    count = np.zeros(n, dtype=int)
    count[legs] = [len(x) for x in added]
    # New points go before the point of their leg: point k moves to k + (points added so far).
    at = np.arange(n) + np.cumsum(count)
    total = n + int(count.sum())
    src = np.full(total, -1)
    src[at] = np.arange(n)
    new = src < 0
    t = np.empty(total)
    t[at] = pts.arr
    if total > n:
        t[new] = np.concatenate(added)
    base = np.where(new, 0, src)
    p = pts.p[base].copy()
    p[new] = tr.evaluate(t[new]).reshape(-1, 3)
    arr = np.where(new, t, pts.arr[base])
    dep = np.where(new, t, pts.dep[base])
    # (a new point's src is -1: the empty tuple appended as the last "tag list")
    tags = list(map(list, map([*pts.tags, ()].__getitem__, src.tolist())))
    rest = np.where(new, False, pts.rest[base])
    poly = np.where(new, True, pts.poly[base])
    return RoutePoints(p, arr, dep, tags, rest, poly)
