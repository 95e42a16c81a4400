"""Vertical offsets of a stretch of one UAV's path (for separation), re-fitted in place.

Where two UAVs are at the same place at the same time and neither can pass it
earlier or later (two flyover fathers leaving a zone at the synchronised exit
toward the same corner, two UAVs meeting head-on in one corridor), one of them
flies that stretch higher. :class:`Lifter` raises the knots of the stretch that
may move (corners, repair vertices, a flyover father's entry, father point and
exit, the climbed slot; never a target, a son's point in its zone, a side
father's point or a slot on the ground) by ``dz`` metres; the legs into and out
of the stretch climb and descend. Raising cannot enter a prism standing on the
ground, but it can meet an overhang, a no-fly volume with a floor or a zone
from below: the raised polyline is checked against everything that blocks the
UAV. Only the part of the route between the stops around the stretch is
fitted again (:func:`~gcsplan.planning.repair.fit_route`, its ends held at
their times), so synchronisation times and every other part stay as they are.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import replace

import numpy as np

from ..errors import PlanningError
from .knots import Knot
from .repair import DepthFn, NameFn, RepairParams, fit_route
from .shift import Flight, TimeBounds

__all__ = ["Lifter", "needed_rise"]

BoundsFn = Callable[[tuple[Knot, ...]], TimeBounds]


class Lifter:
    """Raises stretches of one UAV's route and re-fits them.

    Parameters
    ----------
    uav : the UAV id.
    field_clear : ``(a, b) -> bool array``: whether straight segments (N, 3) -> (N, 3)
        are clear of everything that blocks this UAV.
    depth, name : the collision functions of :func:`~gcsplan.planning.repair.fit_route`.
    max_acceleration : m/s^2.
    params : RepairParams
    bounds : knots -> their :class:`~gcsplan.planning.shift.TimeBounds`.
    son_zones, hover_zones : zones this UAV is the son, or a side father, of.
    """

    def __init__(
        self,
        uav: int,
        field_clear: Callable[[np.ndarray, np.ndarray], np.ndarray],
        depth: DepthFn,
        name: NameFn,
        max_acceleration: float,
        params: RepairParams,
        bounds: BoundsFn,
        son_zones: frozenset[str],
        hover_zones: frozenset[str],
    ) -> None:
        self.uav, self.clear, self.depth, self.name = uav, field_clear, depth, name
        self.amax, self.params, self.bounds = max_acceleration, params, bounds
        self.son_zones, self.hover_zones = son_zones, hover_zones

    def movable(self, k: Knot, index: int, last: int) -> bool:
        """Whether a knot may be raised."""
        w = k.waypoint
        if k.origin == "ramp" or index in (0, last):
            return False
        if w.kind == "slot":
            return w.enu[2] > 0.0
        if w.kind in ("corner", "vertex"):
            return w.zone is None or w.zone not in self.son_zones
        if w.kind in ("entry", "exit", "father"):
            return w.zone not in self.son_zones and w.zone not in self.hover_zones
        return False

    def lift(self, flight: Flight, t1: float, t2: float, dz: float) -> Flight | None:
        """The flight with its stretch over [t1, t2] s raised by ``dz`` m, or None."""
        knots = flight.knots
        last = len(knots) - 1
        arr, dep = flight.times
        plan = [i for i, k in enumerate(knots) if k.origin != "ramp"]
        lo = max((i for i in plan if dep[i] <= t1), default=plan[0])
        hi = min((i for i in plan if arr[i] >= t2), default=plan[-1])
        chosen = [i for i in plan if lo <= i <= hi]
        runs: list[list[int]] = [[]]
        for i in chosen:
            if self.movable(knots[i], i, last):
                runs[-1].append(i)
            elif runs[-1]:
                runs.append([])
        runs = [r for r in runs if r]
        if not runs:
            return None
        mid = 0.5 * (t1 + t2)
        run = min(runs, key=lambda r: min(abs(arr[i] - mid) for i in r))
        rest = flight.rest
        r = max((i for i in range(run[0]) if rest[i]), default=None)
        s = min((i for i in range(run[-1] + 1, last + 1) if rest[i]), default=None)
        if r is None or s is None:
            return None
        open_end = not any(k.sync for k in knots[run[-1] + 1 :])
        if open_end:
            s = last  # on the way home: the landing may move later
        raised = set(run)
        piece: list[Knot] = []
        for i in range(r, s + 1):
            k = knots[i]
            if k.origin == "ramp":
                continue
            if i in raised:
                x, y, z = k.waypoint.enu
                w = replace(k.waypoint, enu=(x, y, z + dz))
                velocity = None if k.origin == "collision" else k.velocity
                k = replace(k, waypoint=w, velocity=velocity)
            elif k.origin == "collision" and r < i < s:
                continue  # on a leg that now climbs or descends: the repair places it anew
            piece.append(k)
        p = np.array([k.waypoint.enu for k in piece], dtype=float)
        if not bool(np.all(self.clear(p[:-1], p[1:]))):
            return None
        end = piece[-1]
        if not open_end:
            piece[-1] = replace(end, sync=True)  # the stop after the stretch keeps its times
        try:
            fit = fit_route(piece, self.uav, self.amax, self.depth, self.name, self.params)
        except PlanningError:
            return None
        new = list(fit.knots)
        new[-1] = replace(new[-1], sync=end.sync)
        out = (*knots[:r], *new, *knots[s + 1 :])
        sol = fit.solved
        coef = np.concatenate([flight.coef[:, :r], sol.coef, flight.coef[:, s:]], axis=1)
        tau = np.concatenate([flight.tau[:r], sol.tau, flight.tau[s:]])
        speed = np.concatenate([flight.speed[:r], sol.speed, flight.speed[s:]])
        accel = np.concatenate([flight.accel[:r], sol.accel, flight.accel[s:]])
        return Flight(flight.uav, out, coef, tau, speed, accel, self.bounds(out))


def needed_rise(own: np.ndarray, other: np.ndarray, required: float) -> float:
    """Metres to raise ``own`` (T, 3) so that it stays ``required`` from ``other`` (T, 3)."""
    dxy = np.linalg.norm(own[:, :2] - other[:, :2], axis=1)
    dz0 = own[:, 2] - other[:, 2]
    want = np.sqrt(np.maximum(0.0, required**2 - dxy**2))
    return float(np.max(want - dz0))


