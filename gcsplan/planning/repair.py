"""Fit one UAV's trajectory through its knots, then repair collisions and limit violations.

:func:`fit_route` alternates three steps until the trajectory is clean:

1. solve the minimum-snap trajectory with the knot times (:mod:`.knots`);
2. **limits** (:mod:`.limits`): |v| <= the leg's speed limit and |a| <= a_max;
   intervals between synchronisation knots that break one are re-timed. Limits
   come first: a re-timed trajectory follows its legs closely, so what is left
   for the collision check is local;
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

from collections.abc import Callable, Sequence
from dataclasses import dataclass, replace

import numpy as np
from numpy.typing import NDArray

from ..errors import PlanningError
from .knots import Knot, KnotColumns, Vec3, check_times, describe, knot_arrays, knot_columns
from .limits import Retimer, Solved, solve
from .minsnap import evaluate_at
from .model import Trajectory, Waypoint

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
    """A clean trajectory, its knots, its largest speed (m/s) and acceleration (m/s^2);
    ``solved`` holds the motion legs' polynomials and per-leg peaks."""

    knots: tuple[Knot, ...]
    trajectory: Trajectory
    max_speed: float
    max_acceleration: float
    collision_vertices: int
    stops_added: int
    retimed_intervals: int
    passes: int
    solved: Solved


# ---------------------------------------------------------------------------- collisions
def _straight_legs(
    knots: Sequence[Knot], points: FloatArray | None = None, columns: KnotColumns | None = None
) -> NDArray[np.bool_]:
    """Legs flown exactly along their straight line: both ends fixed, velocities along it.

    ``points`` (K, 3) m and ``columns`` are the knots' positions and columns if the caller
    has them.
    """
    p = knot_arrays(knots)[0] if points is None else points
    c = knot_columns(knots) if columns is None else columns
    d = np.diff(p, axis=0)
    n = np.linalg.norm(d, axis=1)
    u = d / np.maximum(n, 1e-300)[:, None]
    # velocity and acceleration at both ends of every leg against its direction, at once
    vel, acc = c.velocity, c.acceleration
    w = np.concatenate([vel[:-1], acc[:-1], vel[1:], acc[1:]])
    uu = np.concatenate([u, u, u, u])
    w0, w1, w2 = w[:, 0], w[:, 1], w[:, 2]
    u0, u1, u2 = uu[:, 0], uu[:, 1], uu[:, 2]
    cross = np.empty_like(w)  # np.cross, term by term
    cross[:, 0] = w1 * u2 - w2 * u1
    cross[:, 1] = w2 * u0 - w0 * u2
    cross[:, 2] = w0 * u1 - w1 * u0
    off = np.linalg.norm(cross, axis=1)
    along = (off <= 1e-9 * (1.0 + np.linalg.norm(w, axis=1))).reshape(4, len(knots) - 1)
    rest, has_v = c.rest, c.moving
    start_ok = rest[:-1] | (has_v[:-1] & along[0] & along[1])
    end_ok = rest[1:] | (has_v[1:] & along[2] & along[3])
    return (n > 0) & start_ok & end_ok


def _collisions(
    knots: Sequence[Knot], sol: Solved, depth: DepthFn, params: RepairParams
) -> list[tuple[int, FloatArray, float, float]]:
    """Deepest sample of each colliding run: ``(leg, point, time, depth)``.

    Straight legs coincide with the planned polyline, which the planning core keeps
    clear, and are not sampled. Samples deeper than half the tolerance count, so
    that the depth between samples stays within it.
    """
    legs = np.flatnonzero(~_straight_legs(knots, sol.points, sol.columns))
    if legs.size == 0:
        return []
    path = sol.speed[legs] * sol.tau[legs]  # bounds the arc length of each leg
    counts = np.maximum(2, np.ceil(path / params.spacing).astype(int) + 1)
    leg = np.repeat(legs, counts)
    first = np.concatenate([[0], np.cumsum(counts)[:-1]])
    local = np.arange(leg.size) - np.repeat(first, counts)
    s = local / np.repeat(counts - 1, counts)
    d = depth(_sample_positions(sol.coef, sol.tau, leg, s))
    hit = d > 0.5 * params.collision_tolerance
    if not np.any(hit):
        return []
    dep = knot_arrays(knots)[2] if sol.departure is None else sol.departure
    idx = np.flatnonzero(hit)
    breaks = np.flatnonzero((np.diff(idx) > 1) | (np.diff(leg[idx]) != 0)) + 1
    deepest = np.array([run[int(np.argmax(d[run]))] for run in np.split(idx, breaks)])
    # the points a repair builds on, evaluated as the trajectory itself is
    pts = evaluate_at(sol.coef, sol.tau, leg[deepest], s[deepest])
    return [
        (int(leg[j]), pts[k], float(dep[leg[j]] + s[j] * sol.tau[leg[j]]), float(d[j]))
        for k, j in enumerate(deepest.tolist())
    ]


def _sample_positions(
    coef: FloatArray, tau: FloatArray, leg: NDArray[np.intp], s: FloatArray
) -> FloatArray:
    """Positions (M, 3) m of legs ``leg`` at normalised times ``s`` (M,): ``evaluate_at``
    to rounding, by Horner's rule on the normalised coefficients (one gather, no powers)."""
    n_c = coef.shape[2]
    b = (coef * tau[None, :, None] ** np.arange(n_c)[None, None, :]).transpose(2, 0, 1)
    rows = b.reshape(n_c * coef.shape[0], -1).take(leg, axis=1)  # row p * D + axis
    n_ax = coef.shape[0]
    acc = rows[n_ax * (n_c - 1) :]
    for p in range(n_c - 2, -1, -1):
        acc *= s
        acc += rows[n_ax * p : n_ax * (p + 1)]
    return acc.T


def _line_direction(knots: Sequence[Knot], i: int) -> FloatArray:
    """Unit direction of the straight leg a collision vertex was put on."""
    lo, hi = i - 1, i + 1
    while knots[lo].origin != "plan" and lo > 0:
        lo -= 1
    while knots[hi].origin != "plan" and hi < len(knots) - 1:
        hi += 1
    d = np.subtract(knots[hi].waypoint.enu, knots[lo].waypoint.enu)
    return d / max(float(np.linalg.norm(d)), 1e-12)


def _velocity_at(sol: Solved, j: int) -> FloatArray:
    """Velocity of the solved trajectory at knot ``j``, m/s."""
    if j < sol.tau.size:
        return evaluate_at(sol.coef, sol.tau, [j], [0.0], 1)[0]
    return evaluate_at(sol.coef, sol.tau, [j - 1], [1.0], 1)[0]


def _vec(v: FloatArray) -> Vec3:
    return (float(v[0]), float(v[1]), float(v[2]))


def _repair_collisions(
    knots: Sequence[Knot],
    hits: list[tuple[int, FloatArray, float, float]],
    sol: Solved,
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
    check_times(route, uav)
    retimer = Retimer(prm, max_acceleration, uav)
    collision_passes = vertices = stops = 0
    max_passes = (prm.max_collision_passes + 1) * (prm.max_retimes + 2)
    if len(route) > 1:
        # Profile first: a minimum-snap leg between stops timed at its mean speed peaks at
        # 35/16 of it, so nearly every interval would break a limit on the first solve anyway.
        route = retimer.run(route, None, np.ones(len(route) - 1, dtype=bool))
    for passes in range(1, max_passes + 1):
        sol = solve(route, uav, prm.peak_samples)
        lim = sol.columns.limits if sol.columns is not None else knot_columns(route).limits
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
            solved=sol,
        )
    raise PlanningError(f"UAV {uav}: trajectory repair did not settle after {max_passes} passes")
