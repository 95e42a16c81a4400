"""Limit repair of one UAV's route: re-time the intervals that break a limit.

|v| <= the leg's speed limit (v_cruise, or v_chall for the son inside its zone)
and |a| <= a_max on every leg. Each interval between two synchronisation knots
(whose times never move) that breaks a limit is re-timed (:mod:`.retime`),
together with the chain of intervals joined to it by flown-through
synchronisation points, which then meet there at a common speed; a second
failure in the same interval tightens its design, and a flown-through corner
that keeps breaking a limit becomes a stop. An interval too short for its path,
or one whose design cannot be tightened any more, raises :class:`PlanningError`
naming the UAV, the time, the limit and the value.
"""

from __future__ import annotations

import itertools
from collections.abc import Sequence
from dataclasses import dataclass, replace
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray

from ..errors import PlanningError
from .knots import (
    Knot,
    KnotColumns,
    Vec3,
    assemble,
    check_times,
    describe,
    knot_arrays,
    knot_columns,
)
from .minsnap import peak_norms_pair, solve_min_snap
from .model import Trajectory
from .retime import (
    Design,
    IntervalPlan,
    RouteArrays,
    build_interval,
    plan_interval,
    route_arrays,
    route_speed_caps,
    straight_through,
    tighten,
)

if TYPE_CHECKING:  # pragma: no cover
    from .repair import RepairParams

__all__ = ["Retimer", "Solved", "limit_error", "solve", "solve_route"]

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class Solved:
    """A solved route: its trajectory, the motion legs' polynomials and peaks.

    ``points`` (K, 3) m, ``arrival`` and ``departure`` (K,) s and ``columns`` are the
    knots' own.
    """

    trajectory: Trajectory
    coef: FloatArray  # (3, K-1, 8) motion legs
    tau: FloatArray  # (K-1,) leg durations, s
    speed: FloatArray  # (K-1,) peak speed per leg, m/s
    speed_t: FloatArray  # local time of that peak, s
    accel: FloatArray
    accel_t: FloatArray
    points: FloatArray | None = None
    arrival: FloatArray | None = None
    departure: FloatArray | None = None
    columns: KnotColumns | None = None


def solve_route(
    knots: Sequence[Knot], uav: int
) -> tuple[Trajectory, FloatArray, FloatArray, tuple[FloatArray, FloatArray, FloatArray]]:
    """:func:`~gcsplan.planning.knots.solve_knots`, also returning the knots' arrays.

    ``(trajectory, coefficients (3, K-1, 8), leg durations (K-1,), (points, arrival,
    departure))``; raises the same :class:`PlanningError` on knots out of time order.
    """
    traj, coef, tau, arrays, _ = _solve_route(knots, uav)
    return traj, coef, tau, arrays


def _solve_route(
    knots: Sequence[Knot], uav: int
) -> tuple[
    Trajectory, FloatArray, FloatArray, tuple[FloatArray, FloatArray, FloatArray], KnotColumns
]:
    p, arr, dep = knot_arrays(knots)
    if len(knots) < 2 or not (np.all(arr[1:] - dep[:-1] > 0) and np.all(dep >= arr)):
        check_times(knots, uav)  # raises, naming the UAV and the waypoints
    tau = arr[1:] - dep[:-1]
    hold = dep - arr
    cols = knot_columns(knots)
    fixed = cols.rest | cols.moving  # at rest, or with a prescribed velocity
    deriv = np.zeros((len(knots), 3, 3))
    if np.any(cols.moving):
        deriv[cols.moving, 0] = cols.velocity[cols.moving]
        deriv[cols.moving, 1] = cols.acceleration[cols.moving]  # zero where none is given
    coef = solve_min_snap(tau, p, fixed, deriv)
    return assemble(p, arr, hold, coef, tau), coef, tau, (p, arr, dep), cols


def solve(knots: Sequence[Knot], uav: int, samples: int) -> Solved:
    """Solve the route and find each leg's largest speed and acceleration."""
    traj, coef, tau, (p, arr, dep), cols = _solve_route(knots, uav)
    v, vt, a, at = peak_norms_pair(coef, tau, samples)
    return Solved(traj, coef, tau, v, vt, a, at, p, arr, dep, cols)


def _vec(v: FloatArray) -> Vec3:
    return (float(v[0]), float(v[1]), float(v[2]))


def _intervals(knots: Sequence[Knot]) -> list[tuple[int, int, bool]]:
    """``(first, last, open_end)`` knot indices of the intervals between synchronisation knots.

    The route start is an anchor too (mission start); the interval after the last
    synchronisation knot is open: its end (landing) may move later.
    """
    anchors = sorted({0} | {i for i, k in enumerate(knots) if k.sync})
    last = len(knots) - 1
    out = [(a, b, False) for a, b in itertools.pairwise(anchors)]
    if anchors[-1] < last:
        out.append((anchors[-1], last, True))
    return out


def limit_error(
    knots: Sequence[Knot], sol: Solved, amax: float, uav: int, legs: NDArray[np.intp], why: str
) -> PlanningError:
    """A PlanningError naming the worst violation among ``legs``."""
    _, _, dep = knot_arrays(knots)
    lim = np.array([k.leg_limit for k in knots[:-1]])
    gv = sol.speed[legs] / lim[legs]
    ga = sol.accel[legs] / amax
    if gv.max() >= ga.max():
        j = int(legs[int(np.argmax(gv))])
        what = "v_chall" if knots[j].leg_zone is not None else "v_cruise"
        value, limit, t = sol.speed[j], lim[j], dep[j] + sol.speed_t[j]
        text = f"speed {value:.2f} m/s exceeds {what} = {limit:.2f} m/s"
    else:
        j = int(legs[int(np.argmax(ga))])
        value, limit, t = sol.accel[j], amax, dep[j] + sol.accel_t[j]
        text = f"acceleration {value:.2f} m/s^2 exceeds max_acceleration = {limit:.2f} m/s^2"
    where = f"at t = {t:.1f} s after {describe(knots[j], j)}"
    return PlanningError(f"UAV {uav}: {text} {where}; {why}")


def _short_interval(knots: Sequence[Knot], plan: IntervalPlan, amax: float, uav: int) -> str:
    a, b = plan.first, plan.last
    p, arr, dep = knot_arrays(knots[a : b + 1])
    length = float(np.sum(np.linalg.norm(np.diff(p, axis=0), axis=1)))
    vmax = max(k.leg_limit for k in knots[a:b])
    return (
        f"UAV {uav}: the {plan.have:.1f} s of flight from {describe(knots[a], a)} at "
        f"t = {dep[0]:.1f} s to {describe(knots[b], b)} at t = {arr[-1]:.1f} s are too short "
        f"for its {length:.0f} m path within {vmax:.2f} m/s and {amax:.2f} m/s^2: it needs "
        f"about {plan.need:.1f} s"
    )


class Retimer:
    """Designs and attempts per interval (intervals are numbered by their start anchor)."""

    def __init__(self, params: RepairParams, amax: float, uav: int) -> None:
        self.params, self.amax, self.uav = params, amax, uav
        self.designs: dict[int, Design] = {}
        self.tries: dict[int, int] = {}
        self.caps: dict[int, float] = {}  # route-wide speed caps of this pass, by knot
        self._arrays: tuple[list[Knot], RouteArrays] | None = None  # of the route planned now
        self.stops = 0  # flown-through waypoints made stops

    def _plan(
        self,
        route: Sequence[Knot],
        a: int,
        b: int,
        open_end: bool,
        design: Design,
        start: float | None = None,
        end: float | None = None,
        fill: bool = True,
    ) -> IntervalPlan:
        known = self._arrays
        return plan_interval(
            route,
            a,
            b,
            open_end,
            design,
            self.amax,
            self.params.min_cruise,
            start,
            end,
            fill,
            (self.caps.get(a), self.caps.get(b)),
            known[1] if known is not None and known[0] is route else None,
        )

    def plan(
        self,
        route: Sequence[Knot],
        q: int,
        interval: tuple[int, int, bool],
        sol: Solved | None,
        violating: bool,
    ) -> IntervalPlan | None:
        """A fitting profile for interval ``q``, tightened if it failed before.

        A neighbour that breaks no limit itself keeps its design and is left alone
        (None) if that design does not fit.
        """
        a, b, open_end = interval
        prm, amax = self.params, self.amax
        if not violating:
            design = self.designs.get(q, Design(prm.speed_design, prm.accel_design))
            plan = self._plan(route, a, b, open_end, design)
            if plan.sigma > 1.0:
                design = Design(1.0, 1.0, design.corner)
                plan = self._plan(route, a, b, open_end, design)
            if plan.sigma > 1.0:
                return None
            self.designs[q] = design
            return plan
        legs = np.arange(a, b)
        n = self.tries.get(q, 0)
        if violating and n >= prm.max_retimes:
            assert sol is not None  # only the first pass plans without a solve
            raise limit_error(
                route,
                sol,
                amax,
                self.uav,
                legs,
                f"{n} re-timings between its synchronisation points failed",
            )
        previous = self.designs.get(q, Design(prm.speed_design, prm.accel_design))
        design = previous
        if violating and n:
            assert sol is not None
            lim = np.array([k.leg_limit for k in route[a:b]])
            ratio = np.maximum(sol.speed[legs] / lim, sol.accel[legs] / amax)
            j = int(legs[int(np.argmax(ratio))])
            at_corner = any(
                not route[i].rest and route[i].velocity is None and route[i].origin == "plan"
                for i in (j, j + 1)
            )
            if at_corner:  # the swing through a flown-through corner: slow down there only
                design = Design(previous.speed, previous.accel, previous.corner * 0.6)
            else:
                design = tighten(
                    previous,
                    float(np.max(sol.speed[legs] / lim)),
                    float(np.max(sol.accel[legs] / amax)),
                )
        plan = self._plan(route, a, b, open_end, design)
        if plan.sigma > 1.0 and n == 0:
            # The design fractions leave no room: plan at the limits themselves.
            design = Design(1.0, 1.0, design.corner)
            plan = self._plan(route, a, b, open_end, design)
            if plan.sigma > 1.0:
                raise PlanningError(_short_interval(route, plan, amax, self.uav))
        for _ in range(4):
            if plan.sigma <= 1.0:
                break
            design = previous.towards(design, 0.5)  # tightened too far: go back halfway
            plan = self._plan(route, a, b, open_end, design)
        if plan.sigma > 1.0 and n < prm.max_retimes - 1:
            # No room to slow down: keep the design; the next failure adds a stop instead.
            design = previous
            plan = self._plan(route, a, b, open_end, design)
            if plan.sigma > 1.0:  # not even that: plan at the limits; the solve will tell
                design = Design(1.0, 1.0, previous.corner)
                plan = self._plan(route, a, b, open_end, design)
        if plan.sigma > 1.0:
            assert sol is not None
            raise limit_error(
                route,
                sol,
                amax,
                self.uav,
                legs,
                "the time between its synchronisation points leaves no room for a slower profile",
            )
        self.designs[q] = design
        if violating:
            self.tries[q] = n + 1
        return plan

    def _replan(
        self,
        route: Sequence[Knot],
        pl: IntervalPlan,
        start: float | None,
        end: float | None,
        fill: bool = True,
    ) -> IntervalPlan:
        return self._plan(route, pl.first, pl.last, pl.open_end, pl.design, start, end, fill)

    def _share(self, route: Sequence[Knot], plans: dict[int, IntervalPlan]) -> dict[int, float]:
        """Speeds at the flown-through synchronisation points between re-timed intervals.

        Keyed by the interval before the point. Each is the fastest speed both
        intervals allow there (a forward sweep for what the earlier interval can
        reach, a backward one for the later), which leaves both the most time to
        spare; the plans are then re-made to meet those speeds exactly, filling
        their time by slower cruising. A point where that fails stays free.
        """
        keys = [
            q
            for q in sorted(plans)
            if q + 1 in plans
            and not route[plans[q].last].rest
            and straight_through(route, plans[q].last) is not None
        ]
        speed: dict[int, float] = {}
        for q in keys:  # forward: what the earlier interval can reach, given its own start
            top_end = self._replan(route, plans[q], speed.get(q - 1), None, False).top_end
            speed[q] = min(top_end, plans[q + 1].top_start)
        for q in reversed(keys):  # backward: what the later one allows, given its own end
            top_start = self._replan(route, plans[q + 1], None, speed.get(q + 1), False).top_start
            speed[q] = min(speed[q], top_start)
        for _ in range(len(keys) + 1):
            failed = False
            for q in sorted(plans):
                start, end = speed.get(q - 1), speed.get(q)
                if start is None and end is None:
                    continue
                exact = self._replan(route, plans[q], start, end)
                if exact.sigma <= 1.0:
                    plans[q] = exact
                    continue
                speed.pop(q - 1, None)  # cannot meet them: leave its ends free
                speed.pop(q, None)
                failed = True
                break
            if not failed:
                break
        return speed

    def _stop_worst(
        self,
        route: list[Knot],
        sol: Solved,
        bad: NDArray[np.bool_],
        interval: tuple[int, int, bool],
        q: int,
    ) -> None:
        """After a failed re-timing, stop at a flown-through waypoint of the worst leg.

        A flown-through waypoint couples its two legs; a stop makes each leg an exact
        ramp profile of its own. Plan corners go first, then synchronisation points
        (whose times do not move either way). A leg between two ramp knots of a
        profile belongs to the nearest flown-through waypoint on either side (corners
        close together swing as one). A stop costs time: one after which the interval
        no longer fits its time, even planned at the limits, is not made; the next
        worst leg is tried instead.
        """
        a, b, open_end = interval
        lim = np.array([k.leg_limit for k in route[a:b]])
        ratio = np.maximum(sol.speed[a:b] / lim, sol.accel[a:b] / self.amax)
        previous = self.designs.get(q, Design(self.params.speed_design, self.params.accel_design))
        designs = (previous, Design(1.0, 1.0, previous.corner))

        def free(i: int) -> bool:
            k = route[i]
            return k.origin == "plan" and not k.rest and k.velocity is None

        tried: set[int] = set()
        for j in (a + np.argsort(-ratio))[: max(1, int(np.count_nonzero(bad[a:b])))]:
            j = int(j)
            ends = [i for i in (j, j + 1) if a <= i <= b and free(i)]
            if not ends:
                lo = next((i for i in range(j, a - 1, -1) if route[i].rest or free(i)), None)
                hi = next((i for i in range(j + 1, b + 1) if route[i].rest or free(i)), None)
                ends = [i for i in (lo, hi) if i is not None and free(i)]
                t = 0.5 * (route[j].waypoint.departure + route[j + 1].waypoint.arrival)
                ends.sort(key=lambda i: abs(route[i].waypoint.arrival - t))
            ends.sort(key=lambda i: route[i].sync)  # stable: the nearer first among equals
            for i in ends:
                if i in tried:
                    continue
                tried.add(i)
                old = route[i]
                route[i] = replace(old, rest=True, waypoint=replace(old.waypoint, stop=True))
                if any(self._plan(route, a, b, open_end, d).sigma <= 1.0 for d in designs):
                    self.stops += 1
                    return
                route[i] = old  # no time for that stop

    def run(self, route: list[Knot], sol: Solved | None, bad: NDArray[np.bool_]) -> list[Knot]:
        """Re-time every violating interval and its neighbours across flown-through sync points.

        ``sol`` is the solved route whose legs ``bad`` break a limit; None (with every leg
        bad) plans every interval by its profile before any solve.
        """
        route = list(route)
        intervals = _intervals(route)
        # positions and times stay as they are until the plans are built (stops only change
        # rest flags)
        arrays = route_arrays(route)
        self._arrays = (route, arrays)
        self.caps = route_speed_caps(route, self.amax, arrays)
        violating = {q for q, (a, b, _) in enumerate(intervals) if np.any(bad[a:b])}
        for q in violating:
            if self.tries.get(q, 0) >= 1 and sol is not None:
                self._stop_worst(route, sol, bad, intervals[q], q)
        # Intervals joined by a flown-through synchronisation point share its speed: re-time
        # the whole chain they form with a violating one.
        todo = set(violating)
        stack = list(violating)
        while stack:
            q = stack.pop()
            a, b, _ = intervals[q]
            for n, joint in ((q - 1, a), (q + 1, b)):
                if 0 <= n < len(intervals) and n not in todo and not route[joint].rest:
                    todo.add(n)
                    stack.append(n)
        plans: dict[int, IntervalPlan] = {}
        for q in todo:
            plan = self.plan(route, q, intervals[q], sol, q in violating)
            if plan is not None:
                plans[q] = plan
        # Two re-timed intervals meeting at a flown-through synchronisation point where the
        # path runs straight plan for a common speed there, prescribed along the path.
        shared: dict[int, Vec3] = {}
        for q, u in self._share(route, plans).items():
            b = plans[q].last
            direction = straight_through(route, b)
            assert direction is not None  # only straight-through points are shared
            shared[b] = _vec(direction * u)
        self._arrays = None
        for q in sorted(plans, reverse=True):  # back to front: earlier indices stay valid
            pl = plans[q]
            new = build_interval(pl, shared.get(pl.first), shared.get(pl.last))
            route = route[: pl.first] + new + route[pl.last + 1 :]
        return route
