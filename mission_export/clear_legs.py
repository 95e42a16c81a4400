"""Keep the chords of a route out of obstacles: split them, and move passing points off walls.

:func:`split_blocked` halves every chord that enters an inflated obstacle (beyond the
exporter's slack) on the trajectory until none does; where the trajectory itself is not clear
the items follow it and a warning says where. :func:`keep_margin` moves the points the route
only passes away from obstacles by up to the tracking margin and splits chords that pass
closer than half of it (best effort). See :mod:`mission_export.clearance`.
"""

from __future__ import annotations

from operator import itemgetter

import numpy as np

from gcsplan.planning.model import UavPlan

from .clearance import FlightClearance
from .route_model import RoutePoints, fail, insert_points, row_norms

__all__ = ["keep_margin", "movable", "split_blocked"]

#: Rounds of halving a blocked chord (a chord 1/2^16 as long).
_SPLIT_ROUNDS = 16
#: Tags of points the route only passes (added points have none).
_PASSING = frozenset({"corner", "vertex"})
_kind = itemgetter(0)  # a tag's waypoint kind
#: Chords shorter than this (m) are not split for the tracking margin.
_MARGIN_SPLIT_M = 1.0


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


def movable(pts: RoutePoints) -> np.ndarray:
    """Which points may be moved off the trajectory (by up to the tracking margin): those the
    route only passes (added points, avoidance corners, repair vertices), not the takeoff and
    landing, targets, father points or zone boundaries."""
    n = len(pts.arr)
    out = np.fromiter(
        (not tg or _PASSING.issuperset(map(_kind, tg)) for tg in pts.tags), bool, len(pts.tags)
    )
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
        length = row_norms(np.diff(pts.p, axis=0))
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
