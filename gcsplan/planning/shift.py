"""Exact re-timing of a fitted trajectory between two of its stops (for separation).

A UAV's fitted route (:class:`Flight`: knots, motion polynomials, per-leg peaks)
can pass a stretch of its path earlier or later without changing its shape: the
motion legs between two *rest* knots (where velocity, acceleration and jerk are
zero) are independent of the rest of the route, and a minimum-snap solution
stays one when all its segment times scale by one factor λ: coefficient ``p``
of every leg scales by ``λ**-p``, speeds by ``1/λ`` and accelerations by
``1/λ**2``. :func:`retime` moves the departure from one stop and the arrival at
a later one, scales the legs between, and checks the limits and the times each
knot may take (:class:`TimeBounds`): synchronisation times never move, a
target's hold never falls below its service time, a side father is at its
point from the zone entry (or earlier) to the exit, take-off stays at the mission
start.
Nothing is solved again, so the result is exact and cheap.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, replace
from functools import cached_property

import numpy as np
from numpy.typing import NDArray

from .knots import Knot, assemble, knot_arrays
from .model import Trajectory

__all__ = ["Flight", "TimeBounds", "retime", "retime_trajectory", "time_bounds"]

FloatArray = NDArray[np.float64]

_SQUEEZE = 0.999
"""A re-timing that flies faster keeps its peaks within this fraction of the limits."""


@dataclass(frozen=True)
class TimeBounds:
    """Per knot: the range its arrival and departure may take (s) and its smallest hold."""

    arr_lo: FloatArray
    arr_hi: FloatArray
    dep_lo: FloatArray
    dep_hi: FloatArray
    hold_min: FloatArray

    def ok(self, k: NDArray[np.intp], arr: FloatArray, dep: FloatArray) -> bool:
        """Whether knots ``k`` may arrive at ``arr`` and depart at ``dep`` (1 ns slack)."""
        eps = 1e-9
        return bool(
            np.all(arr >= self.arr_lo[k] - eps)
            and np.all(arr <= self.arr_hi[k] + eps)
            and np.all(dep >= self.dep_lo[k] - eps)
            and np.all(dep <= self.dep_hi[k] + eps)
            and np.all(dep - arr >= self.hold_min[k] - eps)
        )


def time_bounds(
    knots: Sequence[Knot],
    service: Mapping[str, float],
    zones: Mapping[str, tuple[float, float]],
    hovers: frozenset[str],
    times: tuple[FloatArray, FloatArray] | None = None,
) -> TimeBounds:
    """The times each knot of one UAV may take when its route is shifted.

    ``service`` maps target ids to service times (s), ``zones`` zone ids to their
    (entry, exit) times (s), ``hovers`` names the zones this UAV serves as a side
    father. Fixed: the first knot (take-off at its planned time), entries (arrival
    and departure), exits (arrival), a side father's departure (the exit); a side
    father's point is reached by the entry (it may wait there longer); a target is
    held at least its service time; any other stop is free; a knot flown through
    moves with its legs. ``times`` are the knots' arrival and departure (s) if the
    caller has them.
    """
    arr, dep = knot_arrays(knots)[1:] if times is None else times
    n = len(knots)
    inf = np.inf
    arr_lo, arr_hi = np.full(n, -inf), np.full(n, inf)
    dep_lo, dep_hi = np.full(n, -inf), np.full(n, inf)
    hold_min = np.zeros(n)
    for i, k in enumerate(knots):
        w = k.waypoint
        if i == 0:
            arr_lo[i] = arr_hi[i] = arr[i]
            dep_lo[i] = dep_hi[i] = dep[i]
        elif w.kind == "entry":
            arr_lo[i] = arr_hi[i] = arr[i]
            dep_lo[i] = dep_hi[i] = dep[i]
        elif w.kind == "exit":
            arr_lo[i] = arr_hi[i] = arr[i]
            dep_lo[i] = dep[i]
        elif w.kind == "father" and w.zone in hovers and w.zone in zones:
            entry, leave = zones[w.zone]
            arr_hi[i] = entry
            dep_lo[i] = dep_hi[i] = leave  # leaves with the son, at the exit
        elif w.kind == "target" and w.id is not None:
            hold_min[i] = float(service.get(w.id, 0.0))
    return TimeBounds(arr_lo, arr_hi, dep_lo, dep_hi, hold_min)


@dataclass(frozen=True)
class Flight:
    """One UAV's fitted route: knots, motion legs (3, K-1, 8) lasting ``tau`` (K-1,) s,
    each leg's peak speed (m/s) and acceleration (m/s^2), and the time bounds."""

    uav: int
    knots: tuple[Knot, ...]
    coef: FloatArray
    tau: FloatArray
    speed: FloatArray
    accel: FloatArray
    bounds: TimeBounds

    def known(
        self, trajectory: Trajectory, points: FloatArray, arrival: FloatArray,
        departure: FloatArray,
    ) -> Flight:
        """This flight with its trajectory and knot arrays already known (they are what
        :attr:`trajectory`, :attr:`points` and :attr:`times` would compute)."""
        self.__dict__.update(trajectory=trajectory, points=points, times=(arrival, departure))
        return self

    @cached_property
    def trajectory(self) -> Trajectory:
        """The piecewise polynomial of the whole route, holds included."""
        p, arr, dep = knot_arrays(self.knots)
        return assemble(p, arr, dep - arr, self.coef, self.tau)

    @cached_property
    def times(self) -> tuple[FloatArray, FloatArray]:
        """Arrival and departure of every knot, s."""
        _, arr, dep = knot_arrays(self.knots)
        return arr, dep

    @cached_property
    def rest(self) -> NDArray[np.bool_]:
        """Knots where the UAV is at rest."""
        return np.array([k.rest for k in self.knots])

    @cached_property
    def points(self) -> FloatArray:
        """Knot positions (K, 3), ENU m."""
        return knot_arrays(self.knots)[0]

    @cached_property
    def limits(self) -> FloatArray:
        """Speed limit of every leg (K-1,), m/s."""
        return np.array([k.leg_limit for k in self.knots[:-1]])


def _times(
    flight: Flight, i: int, j: int, depart: float, arrive: float, max_acceleration: float
) -> tuple[float, FloatArray, FloatArray] | None:
    """(λ, arrivals, departures) of :func:`retime`, or None where it is not allowed."""
    n = len(flight.knots)
    if not (0 <= i < j < n) or not (flight.rest[i] and flight.rest[j]):
        return None
    arr, dep = flight.times
    hold = dep - arr
    inner_hold = float(np.sum(hold[i + 1 : j]))
    motion = float(np.sum(flight.tau[i:j]))
    new_motion = arrive - depart - inner_hold
    if motion <= 0 or new_motion <= 0:
        return None
    lam = new_motion / motion
    # a squeeze keeps a thousandth below the limits (the peaks are sampled and refined)
    squeeze = 1.0 if lam >= 1.0 else _SQUEEZE
    if np.any(flight.speed[i:j] > lam * flight.limits[i:j] * squeeze):
        return None
    if np.any(flight.accel[i:j] > lam * lam * max_acceleration * squeeze):
        return None
    # arrival at k = depart + lam * (legs i..k-1) + holds of knots i+1..k-1
    steps = lam * flight.tau[i:j] + np.concatenate([[0.0], hold[i + 1 : j]])
    new_arr, new_dep = arr.copy(), dep.copy()
    new_dep[i] = depart
    new_arr[i + 1 : j + 1] = depart + np.cumsum(steps)
    new_dep[i + 1 : j] = new_arr[i + 1 : j] + hold[i + 1 : j]
    new_arr[j] = arrive
    new_dep[j] = arrive if j == n - 1 else dep[j]
    late = arrive + flight.bounds.hold_min[j] - dep[j]
    end = j
    if j < n - 1 and late > 0:
        # j cannot wait any less: it and everything after it move later (a landing may move)
        new_dep[j] = dep[j] + late
        new_arr[j + 1 :] = arr[j + 1 :] + late
        new_dep[j + 1 :] = dep[j + 1 :] + late
        end = n - 1
    span = np.arange(i, end + 1)
    if not flight.bounds.ok(span, new_arr[span], new_dep[span]):
        return None
    return lam, new_arr, new_dep


def retime_trajectory(
    flight: Flight, i: int, j: int, depart: float, arrive: float, max_acceleration: float
) -> tuple[Trajectory, tuple[float, FloatArray, FloatArray]] | None:
    """The trajectory :func:`retime` would give, without building its knots (for trials)."""
    got = _times(flight, i, j, depart, arrive, max_acceleration)
    if got is None:
        return None
    lam, new_arr, new_dep = got
    tau = flight.tau.copy()
    tau[i:j] *= lam
    coef = flight.coef.copy()
    coef[:, i:j, :] /= lam ** np.arange(coef.shape[2])[None, None, :]
    return assemble(flight.points, new_arr, new_dep - new_arr, coef, tau), got


def retime(
    flight: Flight,
    i: int,
    j: int,
    depart: float,
    arrive: float,
    max_acceleration: float,
) -> Flight | None:
    """The flight that leaves rest knot ``i`` at ``depart`` and reaches rest knot ``j`` at
    ``arrive`` (s), its legs in between scaled by one factor; None where a limit or a time
    bound would break.

    Knot ``j`` keeps its departure (its hold absorbs the change) unless it is the last
    knot, which only arrives, or its hold would fall below its minimum: then it and
    every later knot move later (allowed only where none of them has a fixed time,
    i.e. on the way home). Holds of the knots strictly between keep their lengths.
    """
    got = _times(flight, i, j, depart, arrive, max_acceleration)
    if got is None:
        return None
    lam, new_arr, new_dep = got
    legs = slice(i, j)
    tau = flight.tau.copy()
    tau[legs] *= lam
    coef = flight.coef.copy()
    coef[:, legs, :] /= lam ** np.arange(coef.shape[2])[None, None, :]
    knots = list(flight.knots)
    arr, dep = flight.times
    moved = np.flatnonzero((new_arr != arr) | (new_dep != dep))
    for k in sorted({*range(i, j + 1), *moved.tolist()}):
        kn = knots[k]
        w = replace(kn.waypoint, arrival=float(new_arr[k]), departure=float(new_dep[k]))
        vel, acc = kn.velocity, kn.acceleration
        if vel is not None and i < k < j:
            vel = (vel[0] / lam, vel[1] / lam, vel[2] / lam)
        if acc is not None and i < k < j:
            acc = (acc[0] / lam**2, acc[1] / lam**2, acc[2] / lam**2)
        knots[k] = replace(kn, waypoint=w, velocity=vel, acceleration=acc)
    speed = flight.speed.copy()
    accel = flight.accel.copy()
    speed[legs] /= lam
    accel[legs] /= lam * lam
    return Flight(flight.uav, tuple(knots), coef, tau, speed, accel, flight.bounds)
