"""Fit one UAV's trajectory through its knots, then repair collisions and limit violations.

:func:`fit_route` alternates three steps until the trajectory is clean:

1. solve the minimum-snap trajectory with the knot times (:mod:`.knots`);
2. **limits**: |v| <= the leg's speed limit (v_cruise, or v_chall for the son
   inside its zone) and |a| <= a_max on every leg. Each interval between two
   synchronisation knots that breaks a limit is re-timed (:mod:`.retime`),
   together with its neighbours across flown-through synchronisation points;
   a second failure in the same interval tightens its design. Limits come
   first: a re-timed trajectory follows its legs closely, so what is left for
   the collision check is local;
3. **collisions** (paper Section 6, Figure 9): sample every motion leg at most
   ``spacing`` metres apart; where the trajectory is inside a blocking volume,
   add a vertex at the projection of the deepest point on the straight leg, its
   time by eq. 10 (the leg's mean speed). Where it still cuts in next to such a
   vertex, pin the vertex's tangent to its leg; where it still cuts in between a
   pinned knot and a flown-through waypoint (a corner whose legs run along an
   inflated wall), make that waypoint a stop.

A route that still collides or breaks a limit after the bounded number of
passes, or an interval too short for its path, raises :class:`PlanningError`
naming the UAV, the place or time, the limit and the value.
"""

from __future__ import annotations

import itertools
from collections.abc import Callable, Sequence
from dataclasses import dataclass, replace

import numpy as np
from numpy.typing import NDArray

from ..errors import PlanningError
from .knots import Knot, Vec3, describe, knot_arrays, solve_knots
from .minsnap import evaluate_at, peak_norms
from .model import Trajectory, Waypoint
from .retime import (
    Design,
    IntervalPlan,
    build_interval,
    plan_interval,
    route_speed_caps,
    straight_through,
    tighten,
)

__all__ = ["DepthFn", "FitResult", "NameFn", "RepairParams", "fit_route"]

FloatArray = NDArray[np.float64]
DepthFn = Callable[[FloatArray], FloatArray]
"""Penetration depth (m, 0 where clear) of points (M, 3) ENU m into what blocks this UAV."""
NameFn = Callable[[FloatArray], str]
"""What blocks a point (3,): ``"building b3"``, ``"zone z1"``, ``"the ground"``."""

_END_GAP = 1.0
"""Metres: the smallest distance between a collision vertex and the ends of its leg
(a quarter of the leg on legs shorter than 4 m)."""


@dataclass(frozen=True)
class RepairParams:
    """Settings of :func:`fit_route` (see :class:`gcsplan.planning.trajectory.TrajectoryParams`)."""

    spacing: float = 0.5
    collision_tolerance: float = 0.05
    max_collision_passes: int = 12
    max_retimes: int = 6
    speed_design: float = 0.95
    accel_design: float = 0.9
    min_cruise: float = 1.0
    peak_samples: int = 33


@dataclass(frozen=True)
class FitResult:
    """A clean trajectory, its knots, its largest speed (m/s) and acceleration (m/s^2)."""

    knots: tuple[Knot, ...]
    trajectory: Trajectory
    max_speed: float
    max_acceleration: float
    collision_vertices: int
    stops_added: int
    retimed_intervals: int
    passes: int


@dataclass(frozen=True)
class _Solved:
    trajectory: Trajectory
    coef: FloatArray  # (3, K-1, 8) motion legs
    tau: FloatArray  # (K-1,) leg durations, s
    speed: FloatArray  # (K-1,) peak speed per leg, m/s
    speed_t: FloatArray  # local time of that peak, s
    accel: FloatArray
    accel_t: FloatArray


def _solve(knots: Sequence[Knot], uav: int, samples: int) -> _Solved:
    traj, coef, tau = solve_knots(knots, uav)
    v, vt = peak_norms(coef, tau, 1, samples)
    a, at = peak_norms(coef, tau, 2, samples)
    return _Solved(traj, coef, tau, v, vt, a, at)


# ---------------------------------------------------------------------------- collisions
def _straight_legs(knots: Sequence[Knot]) -> NDArray[np.bool_]:
    """Legs flown exactly along their straight line: both ends fixed, velocities along it."""
    p, _, _ = knot_arrays(knots)
    d = np.diff(p, axis=0)
    n = np.linalg.norm(d, axis=1)
    rest = np.array([k.rest for k in knots])
    has_v = np.array([k.velocity is not None and not k.rest for k in knots])
    zero = (0.0, 0.0, 0.0)
    vel = np.array([k.velocity if k.velocity is not None else zero for k in knots])
    acc = np.array([k.acceleration if k.acceleration is not None else zero for k in knots])
    u = d / np.maximum(n, 1e-300)[:, None]

    def along(v: FloatArray) -> NDArray[np.bool_]:
        off = np.linalg.norm(np.cross(v, u), axis=1)
        return off <= 1e-9 * (1.0 + np.linalg.norm(v, axis=1))

    start_ok = rest[:-1] | (has_v[:-1] & along(vel[:-1]) & along(acc[:-1]))
    end_ok = rest[1:] | (has_v[1:] & along(vel[1:]) & along(acc[1:]))
    return (n > 0) & start_ok & end_ok


def _collisions(
    knots: Sequence[Knot], sol: _Solved, depth: DepthFn, params: RepairParams
) -> list[tuple[int, FloatArray, float, float]]:
    """Deepest sample of each colliding run: ``(leg, point, time, depth)``.

    Straight legs coincide with the planned polyline, which the planning core keeps
    clear, and are not sampled. Samples deeper than half the tolerance count, so
    that the depth between samples stays within it.
    """
    legs = np.flatnonzero(~_straight_legs(knots))
    if legs.size == 0:
        return []
    path = sol.speed[legs] * sol.tau[legs]  # bounds the arc length of each leg
    counts = np.maximum(2, np.ceil(path / params.spacing).astype(int) + 1)
    leg = np.repeat(legs, counts)
    first = np.concatenate([[0], np.cumsum(counts)[:-1]])
    local = np.arange(leg.size) - np.repeat(first, counts)
    s = local / np.repeat(counts - 1, counts)
    pts = evaluate_at(sol.coef, sol.tau, leg, s)
    d = depth(pts)
    hit = d > 0.5 * params.collision_tolerance
    if not np.any(hit):
        return []
    _, _, dep = knot_arrays(knots)
    idx = np.flatnonzero(hit)
    breaks = np.flatnonzero((np.diff(idx) > 1) | (np.diff(leg[idx]) != 0)) + 1
    out = []
    for run in np.split(idx, breaks):
        j = run[int(np.argmax(d[run]))]
        i = int(leg[j])
        out.append((i, pts[j], float(dep[i] + s[j] * sol.tau[i]), float(d[j])))
    return out


def _line_direction(knots: Sequence[Knot], i: int) -> FloatArray:
    """Unit direction of the straight leg a collision vertex was put on."""
    lo, hi = i - 1, i + 1
    while knots[lo].origin != "plan" and lo > 0:
        lo -= 1
    while knots[hi].origin != "plan" and hi < len(knots) - 1:
        hi += 1
    d = np.subtract(knots[hi].waypoint.enu, knots[lo].waypoint.enu)
    return d / max(float(np.linalg.norm(d)), 1e-12)


def _velocity_at(sol: _Solved, j: int) -> FloatArray:
    """Velocity of the solved trajectory at knot ``j``, m/s."""
    if j < sol.tau.size:
        return evaluate_at(sol.coef, sol.tau, [j], [0.0], 1)[0]
    return evaluate_at(sol.coef, sol.tau, [j - 1], [1.0], 1)[0]


def _vec(v: FloatArray) -> Vec3:
    return (float(v[0]), float(v[1]), float(v[2]))


def _repair_collisions(
    knots: Sequence[Knot],
    hits: list[tuple[int, FloatArray, float, float]],
    sol: _Solved,
    uav: int,
    name: NameFn,
) -> tuple[list[Knot], int, int]:
    """One collision pass: returns the new knots, vertices added and stops added."""
    route = list(knots)
    p, arr, dep = knot_arrays(route)
    new: dict[int, list[tuple[float, Knot]]] = {}
    stops = 0
    for i, x, t, deep in hits:
        ends = (i, i + 1)
        loose = [
            j
            for j in ends
            if route[j].origin == "collision" and route[j].velocity is None and not route[j].rest
        ]
        if loose:  # cut in again next to a vertex: pin its tangent to its straight leg
            for j in loose:
                u = _line_direction(route, j)
                speed = max(0.0, float(np.dot(_velocity_at(sol, j), u)))
                route[j] = replace(route[j], velocity=_vec(u * speed))
            continue
        pinned = [j for j in ends if route[j].velocity is not None and not route[j].rest]
        free = [
            j
            for j in ends
            if not route[j].rest and route[j].velocity is None and route[j].origin == "plan"
        ]
        if pinned and free:  # still cutting in at a flown-through waypoint: stop there
            for j in free:
                w = replace(route[j].waypoint, stop=True)
                route[j] = replace(route[j], rest=True, waypoint=w)
                stops += 1
            continue
        a, ab = p[i], p[i + 1] - p[i]
        length = float(np.linalg.norm(ab))
        if length <= 0.1:
            raise PlanningError(
                f"UAV {uav}: the trajectory enters {name(x)} at ({x[0]:.1f}, {x[1]:.1f}, "
                f"{x[2]:.1f}) m, t = {t:.1f} s, {deep:.2f} m deep, on a {length:.2f} m leg after "
                f"{describe(route[i], i)}: is that waypoint inside it?"
            )
        margin = min(0.25, _END_GAP / length)  # a vertex this close to an end is useless
        frac = float(np.clip(np.dot(x - a, ab) / length**2, margin, 1.0 - margin))
        k = route[i]
        when = float(dep[i] + frac * (arr[i + 1] - dep[i]))  # eq. 10: the leg's mean speed
        w = Waypoint("vertex", _vec(a + frac * ab), when, when, zone=k.leg_zone)
        new.setdefault(i, []).append(
            (frac, Knot(w, False, False, k.leg_limit, k.leg_zone, origin="collision"))
        )
    out: list[Knot] = []
    added = 0
    for i, k in enumerate(route):
        out.append(k)
        last = -1.0
        for frac, knot in sorted(new.get(i, []), key=lambda fk: fk[0]):
            if frac > last + 1e-6:  # two runs projecting onto one point give one vertex
                out.append(knot)
                added += 1
                last = frac
    return out, added, stops


# ---------------------------------------------------------------------------- limits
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


def _limit_error(
    knots: Sequence[Knot], sol: _Solved, amax: float, uav: int, legs: NDArray[np.intp], why: str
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


class _Retimer:
    """Designs and attempts per interval (intervals are numbered by their start anchor)."""

    def __init__(self, params: RepairParams, amax: float, uav: int) -> None:
        self.params, self.amax, self.uav = params, amax, uav
        self.designs: dict[int, Design] = {}
        self.tries: dict[int, int] = {}
        self.caps: dict[int, float] = {}  # route-wide speed caps of this pass, by knot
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
        )

    def plan(
        self,
        route: Sequence[Knot],
        q: int,
        interval: tuple[int, int, bool],
        sol: _Solved,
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
            raise _limit_error(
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
        if plan.sigma > 1.0:
            raise _limit_error(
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
        sol: _Solved,
        bad: NDArray[np.bool_],
        interval: tuple[int, int, bool],
    ) -> None:
        """After a failed re-timing, stop at a flown-through waypoint of the worst leg.

        A flown-through waypoint couples its two legs; a stop makes each leg an exact
        ramp profile of its own. Plan corners go first, then synchronisation points
        (whose times do not move either way).
        """
        a, b, _ = interval
        lim = np.array([k.leg_limit for k in route[a:b]])
        ratio = np.maximum(sol.speed[a:b] / lim, sol.accel[a:b] / self.amax)
        for j in (a + np.argsort(-ratio))[: max(1, int(np.count_nonzero(bad[a:b])))]:
            ends = [i for i in (int(j), int(j) + 1) if a <= i <= b]
            free = [
                i
                for i in ends
                if route[i].origin == "plan" and not route[i].rest and route[i].velocity is None
            ]
            free.sort(key=lambda i: route[i].sync)
            if free:
                i = free[0]
                route[i] = replace(
                    route[i], rest=True, waypoint=replace(route[i].waypoint, stop=True)
                )
                self.stops += 1
                return

    def run(self, route: list[Knot], sol: _Solved, bad: NDArray[np.bool_]) -> list[Knot]:
        """Re-time every violating interval and its neighbours across flown-through sync points."""
        route = list(route)
        intervals = _intervals(route)
        self.caps = route_speed_caps(route, self.amax)
        violating = {q for q, (a, b, _) in enumerate(intervals) if np.any(bad[a:b])}
        for q in violating:
            if self.tries.get(q, 0) >= 1:
                self._stop_worst(route, sol, bad, intervals[q])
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
        for q in sorted(plans, reverse=True):  # back to front: earlier indices stay valid
            pl = plans[q]
            new = build_interval(pl, shared.get(pl.first), shared.get(pl.last))
            route = route[: pl.first] + new + route[pl.last + 1 :]
        return route


def fit_route(
    knots: Sequence[Knot],
    uav: int,
    max_acceleration: float,
    depth: DepthFn,
    name: NameFn,
    params: RepairParams | None = None,
) -> FitResult:
    """Solve, then repair collisions and limit violations until the trajectory is clean.

    Parameters
    ----------
    knots : sequence of Knot
        The route, in time order (at rest at both ends).
    uav : int
        The UAV id, for messages.
    max_acceleration : float
        |a| limit, m/s^2 (speed limits are on the knots).
    depth, name : callables
        Penetration depth of points into what blocks this UAV, and what that is.
    params : RepairParams, optional
        Sampling, tolerances, bounds on the number of passes, design fractions.

    Raises
    ------
    PlanningError
        When a collision or a limit violation survives the repairs, or an interval
        between two synchronisation points is too short for its path.
    """
    prm = params or RepairParams()
    route = list(knots)
    retimer = _Retimer(prm, max_acceleration, uav)
    collision_passes = vertices = stops = 0
    max_passes = (prm.max_collision_passes + 1) * (prm.max_retimes + 2)
    for passes in range(1, max_passes + 1):
        sol = _solve(route, uav, prm.peak_samples)
        lim = np.array([k.leg_limit for k in route[:-1]])
        bad = (sol.speed > lim) | (sol.accel > max_acceleration)
        if np.any(bad):
            # Limits first: a re-timed trajectory follows its legs closely, so what is
            # left for the collision repair is local.
            route = retimer.run(route, sol, bad)
            continue
        hits = _collisions(route, sol, depth, prm)
        if hits:
            collision_passes += 1
            if collision_passes > prm.max_collision_passes:
                i, x, t, deep = max(hits, key=lambda h: h[3])
                raise PlanningError(
                    f"UAV {uav}: the trajectory still enters {name(x)} at ({x[0]:.1f}, "
                    f"{x[1]:.1f}, {x[2]:.1f}) m, t = {t:.1f} s, {deep:.2f} m deep, after "
                    f"{prm.max_collision_passes} repair passes (leg after {describe(route[i], i)})"
                )
            route, added, stopped = _repair_collisions(route, hits, sol, uav, name)
            vertices += added
            stops += stopped
            continue
        return FitResult(
            knots=tuple(route),
            trajectory=sol.trajectory,
            max_speed=float(np.max(sol.speed)),
            max_acceleration=float(np.max(sol.accel)),
            collision_vertices=vertices,
            stops_added=stops + retimer.stops,
            retimed_intervals=len(retimer.tries),
            passes=passes,
        )
    raise PlanningError(f"UAV {uav}: trajectory repair did not settle after {max_passes} passes")
