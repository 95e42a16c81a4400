"""Separation assurance: keep every two UAVs at least ``min_separation`` apart.

Synchronised UAVs meet by design: a son and its fathers converge on their zone at
the same moment, often along the same obstacle-free corridor, and leave it
together; neighbours on the launch slots climb out side by side; shortest paths
of unrelated UAVs share the corners of the visibility graph. After the
trajectories are fitted, every pair is checked on one clock (``step`` <= 0.1 s,
parked UAVs included) and each close approach is resolved, earliest first, by
passing a stretch of one UAV's path earlier or later (:mod:`.shift`: exact, the
path's shape and every limit kept, synchronisation times fixed):

- *later*: it leaves the stop before the conflict later (hovers longer there)
  and makes up the time by flying the stretch faster, or by waiting less at the
  stop after it (or by landing later);
- *earlier*: the reverse, or flying slower and arriving at the next stop later;
- a UAV hovering through the conflict arrives there later or leaves it earlier.

Trials are scored by the summed squared shortfall below ``min_separation +
buffer`` over all pairs (the buffer covers what falls between samples); the best
move that lowers it is kept, and the search goes on until no sample falls short.
A conflict no move improves raises :class:`~gcsplan.errors.PlanningError`
naming the two UAVs, the time and the place.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from ..errors import ParameterError, PlanningError
from .clock import clock_positions
from .lift import needed_rise
from .model import Trajectory
from .shift import Flight, retime, retime_trajectory

LiftFn = Callable[[int, Flight, float, float, float], "Flight | None"]
"""``(uav index, flight, t1, t2, dz) -> raised flight or None`` (see :mod:`.lift`)."""

__all__ = ["Conflict", "SeparationParams", "deconflict"]

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class SeparationParams:
    """Settings of the separation search.

    Parameters
    ----------
    step : float
        Sampling step of the common clock, s, in (0, 0.1].
    buffer : float
        Metres added to the required separation on the sampled clock, >= 0 (covers
        closer approaches between samples; the final check is refined).
    shifts : tuple of float
        Time shifts tried for a move, s (> 0), smallest first.
    max_moves : int
        Most moves accepted before giving up, >= 1.
    pad : float
        Seconds around a conflict that a move must clear, >= 0.
    reach : int
        Stops either side of a conflict that a re-timed span may reach back and forward
        to where the nearest ones give no move, >= 1.
    """

    step: float = 0.1
    buffer: float = 0.25
    shifts: tuple[float, ...] = (0.5, 1.0, 2.0, 3.0, 5.0, 8.0, 13.0, 21.0, 34.0)
    max_moves: int = 200
    pad: float = 0.5
    reach: int = 3

    def __post_init__(self) -> None:
        if not 0 < self.step <= 0.1:
            raise ParameterError(f"step: expected a value in (0, 0.1] s, got {self.step!r}")
        if not self.buffer >= 0:
            raise ParameterError(f"buffer: expected a value >= 0 m, got {self.buffer!r}")
        if not self.shifts or any(not s > 0 for s in self.shifts):
            raise ParameterError(f"shifts: expected positive seconds, got {self.shifts!r}")
        if not (isinstance(self.max_moves, int) and self.max_moves >= 1):
            raise ParameterError(f"max_moves: expected an integer >= 1, got {self.max_moves!r}")
        if not self.pad >= 0:
            raise ParameterError(f"pad: expected a value >= 0 s, got {self.pad!r}")
        if not (isinstance(self.reach, int) and self.reach >= 1):
            raise ParameterError(f"reach: expected an integer >= 1, got {self.reach!r}")


def _evaluate(tr: Trajectory, t: FloatArray) -> FloatArray:
    """Positions (T, 3) m at ascending times ``t`` (s): :meth:`Trajectory.evaluate` up to
    the first time after the landing, whose position (the last point) is repeated after."""
    return clock_positions(tr, t)


@dataclass(frozen=True)
class Conflict:
    """Two UAVs (indices) closer than allowed on the sampled clock: the run of samples
    ``[first, last]`` and the closest one."""

    a: int
    b: int
    first: int
    last: int
    closest: int
    distance: float


class _Fleet:
    """Every UAV's position on one clock, and the pairwise shortfalls."""

    def __init__(
        self,
        flights: Sequence[Flight | None],
        parked: Sequence[Sequence[float]],
        required: float,
        params: SeparationParams,
    ) -> None:
        self.flights = list(flights)
        self.parked = np.asarray(parked, dtype=float)
        self.need = required + params.buffer
        self.step = params.step
        self.reach = max(params.shifts) * 2.0
        self._clock()

    def _clock(self) -> None:
        end = max((f.trajectory.end_time for f in self.flights if f is not None), default=0.0)
        self.t = np.arange(0.0, end + self.reach + self.step, self.step)
        self.pos = np.stack([self._positions(u, self.t) for u in range(len(self.flights))])

    def _positions(self, u: int, t: FloatArray) -> FloatArray:
        f = self.flights[u]
        if f is None:
            return np.broadcast_to(self.parked[u], (t.size, 3)).copy()
        return _evaluate(f.trajectory, t)

    def exact(self, u: int, sl: slice) -> FloatArray:
        """Positions (T, 3) m of UAV ``u`` on the clock's samples ``sl`` by
        :meth:`Trajectory.evaluate` (which holds the last point after the landing)."""
        f = self.flights[u]
        if f is None:
            return np.broadcast_to(self.parked[u], (self.t[sl].size, 3)).copy()
        return f.trajectory.evaluate(self.t[sl])

    def shortfall(self, u: int, pos: FloatArray, sl: slice) -> float:
        """Summed squared shortfall (m^2 per sample) of UAV ``u`` at ``pos`` over ``sl``."""
        diff = self.pos[:, sl] - pos[None]
        d2 = np.einsum("ijk,ijk->ij", diff, diff)
        d2[u] = np.inf
        near = d2 < self.need * self.need
        if not near.any():
            return 0.0
        short = self.need - np.sqrt(d2[near])
        return float(short @ short)

    def conflicts(self) -> list[Conflict]:
        """Every run of samples where a pair is closer than required (+ buffer)."""
        n = len(self.flights)
        ia, ib = np.triu_indices(n, k=1)
        out = []
        # squared distances of every pair first, decided with a rounding margin; the pairs
        # that come near are measured as before
        diff = self.pos[ia] - self.pos[ib]
        near = np.einsum("ptk,ptk->pt", diff, diff) < self.need * self.need * (1.0 + 1e-9)
        for p in np.flatnonzero(near.any(axis=1)).tolist():
            a, b = int(ia[p]), int(ib[p])
            d = np.linalg.norm(diff[p], axis=1)
            bad = np.flatnonzero(d < self.need)
            if bad.size == 0:
                continue
            for run in np.split(bad, np.flatnonzero(np.diff(bad) > 1) + 1):
                k = int(run[np.argmin(d[run])])
                out.append(Conflict(a, b, int(run[0]), int(run[-1]), k, float(d[k])))
        out.sort(key=lambda c: (c.first, c.distance))
        return out

    def refined(self, c: Conflict) -> float:
        """The pair's closest approach over the conflict's samples, on a 50 times finer grid."""
        t0 = self.t[max(0, c.first - 1)]
        t1 = self.t[min(self.t.size - 1, c.last + 1)]
        t = np.linspace(t0, t1, max(2, 50 * (c.last - c.first + 2) + 1))
        d = np.linalg.norm(self._positions(c.a, t) - self._positions(c.b, t), axis=1)
        return float(d.min())

    def update(self, u: int, flight: Flight) -> None:
        self.flights[u] = flight
        if flight.trajectory.end_time + self.reach > self.t[-1]:
            self._clock()
        else:
            self.pos[u] = _evaluate(flight.trajectory, self.t)


def _candidates(
    f: Flight, t1: float, t2: float, shifts: Sequence[float], reach: int = 1
) -> list[tuple[float, int, int, float, float]]:
    """Moves ``(|shift|, i, j, depart, arrive)`` that pass the window [t1, t2] earlier or later.

    ``i`` is one of the last ``reach`` stops left before the window, ``j`` one of the first
    ``reach`` stops reached after it (a wider span re-times more legs, each by less).
    """
    arr, dep = f.times
    rest = np.flatnonzero(f.rest)
    before = rest[dep[rest] <= t1]
    after = rest[arr[rest] >= t2]
    holding = rest[(arr[rest] < t2) & (dep[rest] > t1)]
    firsts = {int(i) for i in before[-reach:]}
    lasts = {int(j) for j in after[:reach]}
    pairs = set()
    for i in firsts:
        for j in lasts:
            pairs.add((i, j))
    for h in holding.tolist():  # hovering through the conflict: arrive later, or leave earlier
        prev = rest[rest < h]
        nxt = rest[rest > h]
        for p in prev[-reach:].tolist():
            pairs.add((int(p), h))
        for q in nxt[:reach].tolist():
            pairs.add((h, int(q)))
    out = []
    for i, j in sorted(pairs):
        for s in shifts:
            for dd, da in ((s, 0.0), (s, s), (0.0, s), (-s, -s), (0.0, -s), (-s, 0.0)):
                out.append((s, i, j, float(dep[i] + dd), float(arr[j] + da)))
    out.sort(key=lambda c: c[0])
    return out


@dataclass(frozen=True)
class _Move:
    """A trial: the UAV, its new flight, the change of the shortfall, what is left of it."""

    uav: int
    flight: Flight
    change: float
    left: float
    lift: bool = False


def _span(fleet: _Fleet, lo: float, hi: float) -> slice:
    k0 = max(0, math.floor(lo / fleet.step) - 1)
    k1 = min(fleet.t.size, math.ceil(hi / fleet.step) + 2)
    return slice(k0, k1)


def _trial(fleet: _Fleet, u: int, tr: Trajectory, lo: float, hi: float) -> tuple[float, float]:
    """(change, new) of UAV ``u``'s shortfall if it flew ``tr``, which differs on [lo, hi]."""
    sl = _span(fleet, lo, hi)
    old = fleet.shortfall(u, fleet.pos[u, sl], sl)
    new = fleet.shortfall(u, tr.evaluate(fleet.t[sl]), sl)
    return new - old, new


def _best_shift(
    fleet: _Fleet, u: int, c: Conflict, params: SeparationParams, amax: float
) -> _Move | None:
    """The re-timing of UAV ``u`` that lowers its shortfall most (the smaller shift on a tie).

    Spans from the stop just before the conflict to the stop just after it come first;
    only where none of them helps are spans of up to ``params.reach`` stops either side
    tried (their limits leave more room for a large shift).
    """
    f = fleet.flights[u]
    if f is None:
        return None
    t1 = fleet.t[c.first] - params.pad
    t2 = fleet.t[c.last] + params.pad
    best: tuple[float, float, tuple[int, int, float, float]] | None = None
    arr, dep = f.times
    last = len(f.knots) - 1
    window = slice(c.first, c.last + 1)
    before = fleet.shortfall(u, fleet.pos[u, window], window)
    tried: set[tuple[int, int, float, float]] = set()
    for reach in dict.fromkeys((1, params.reach)):
        for _, i, j, depart, arrive in _candidates(f, t1, t2, params.shifts, reach):
            key = (i, j, depart, arrive)
            if key in tried:
                continue
            tried.add(key)
            got = retime_trajectory(f, i, j, depart, arrive, amax)
            if got is None:
                continue
            tr, (_, new_arr, _) = got
            if fleet.shortfall(u, tr.evaluate(fleet.t[window]), window) >= before:
                continue  # does not help with this conflict
            hi = max(arr[j], arrive) if new_arr[-1] == arr[-1] and j < last else fleet.t[-1]
            change, new = _trial(fleet, u, tr, min(dep[i], depart), hi)
            if change < -1e-9 * (1.0 + abs(change)) and (best is None or change < best[0] - 1e-9):
                best = (change, new, key)
                if new <= 0.0:
                    break  # the smallest shift that clears it all
        if best is not None:
            break
    if best is None:
        return None
    flight = retime(f, *best[2], amax)
    assert flight is not None
    return _Move(u, flight, best[0], best[1])


def _best_lift(fleet: _Fleet, u: int, v: int, c: Conflict, params: SeparationParams,
               lift: LiftFn) -> _Move | None:
    """The vertical offset of UAV ``u`` (above UAV ``v``) that lowers its shortfall most."""
    f = fleet.flights[u]
    if f is None:
        return None
    sl = slice(c.first, c.last + 1)
    # the rise is a result: both positions evaluated as the exporter will (the clock's
    # Horner values differ from them in the last bits)
    need = needed_rise(fleet.exact(u, sl), fleet.exact(v, sl), fleet.need)
    if not need > 0:
        return None
    t1 = fleet.t[c.first] - params.pad
    t2 = fleet.t[c.last] + params.pad
    best: _Move | None = None
    for dz in (need + 0.3, need + 1.5):
        new_flight = lift(u, f, t1, t2, dz)
        if new_flight is None:
            continue
        changed = [
            k for k, (a, b) in enumerate(zip(f.knots, new_flight.knots, strict=False)) if a != b
        ]
        lo = f.times[1][max(0, (changed[0] if changed else 0) - 1)]
        tr = new_flight.trajectory
        change, new = _trial(fleet, u, tr, float(lo), fleet.t[-1])
        if change < -1e-9 and (best is None or change < best.change):
            best = _Move(u, new_flight, change, new, lift=True)
        if best is not None and best.left <= 0:
            break
    return best


def deconflict(
    ids: Sequence[int],
    flights: Sequence[Flight | None],
    parked: Sequence[Sequence[float]],
    required: float,
    max_acceleration: float,
    params: SeparationParams | None = None,
    lift: LiftFn | None = None,
) -> tuple[list[Flight | None], int, int, tuple[FloatArray, FloatArray]]:
    """Flights no two of which come closer than ``required`` metres on the sampled clock.

    Parameters
    ----------
    ids : UAV ids (for messages), one per flight.
    flights : the fitted flights; None for a UAV that never leaves its slot.
    parked : per UAV, where it stays when it does not fly (ENU m; others ignored).
    required : the minimum separation, m.
    max_acceleration : the acceleration limit, m/s^2 (moves never break it).
    params : SeparationParams, optional
    lift : optional ``(uav index, flight, t1, t2, dz) -> flight or None`` that flies the
        stretch of a flight over [t1, t2] s ``dz`` m higher; tried where no re-timing
        clears a conflict.

    Returns
    -------
    flights, shifts, lifts, sampled : the separated flights, how many re-timings and
        vertical offsets were made, and the clock (T,) s with every UAV's positions on it
        (U, T, 3) m.

    Raises
    ------
    PlanningError
        Two UAVs that no move separates (the message names them, the time and the place).
    """
    prm = params or SeparationParams()
    fleet = _Fleet(flights, parked, required, prm)
    _check_rest(ids, fleet, required)
    moves = lifts = 0
    enough: set[tuple[int, int, int, int]] = set()  # within the buffer but clear when refined
    while True:
        pending = [c for c in fleet.conflicts() if (c.a, c.b, c.first, c.last) not in enough]
        if not pending:
            break
        c = pending[0]
        if moves + lifts >= prm.max_moves:
            raise _unresolved(ids, fleet, c, required)
        options = [m for u in (c.a, c.b) if (m := _best_shift(fleet, u, c, prm, max_acceleration))]
        if lift is not None and not any(m.left <= 0 for m in options):
            for u, v in ((c.a, c.b), (c.b, c.a)):
                m = _best_lift(fleet, u, v, c, prm, lift)
                if m is not None:
                    options.append(m)
        if not options:
            if fleet.refined(c) >= required:
                enough.add((c.a, c.b, c.first, c.last))
                continue
            raise _unresolved(ids, fleet, c, required)
        best = min(options, key=lambda m: m.change)
        fleet.update(best.uav, best.flight)
        if best.lift:
            lifts += 1
        else:
            moves += 1
    return fleet.flights, moves, lifts, (fleet.t, fleet.pos)


def _check_rest(ids: Sequence[int], fleet: _Fleet, required: float) -> None:
    """Refuse UAVs that stand too close before take-off or after landing (nothing moves them)."""
    for k, when in ((0, "before take-off"), (-1, "after landing")):
        p = fleet.pos[:, k]
        d = np.linalg.norm(p[:, None] - p[None], axis=2)
        d[np.diag_indices_from(d)] = np.inf
        ia, ib = np.unravel_index(int(np.argmin(d)), d.shape)
        if d[ia, ib] < required - 1e-6:
            a, b = sorted((int(ia), int(ib)))
            x, y, z = p[a]
            raise PlanningError(
                f"UAV {ids[a]} and UAV {ids[b]} stand {d[a, b]:.2f} m apart {when} near "
                f"({x:.1f}, {y:.1f}, {z:.1f}) m (min_separation {required:g} m): their slots "
                f"or parking places are too close"
            )


def _unresolved(ids: Sequence[int], fleet: _Fleet, c: Conflict, required: float) -> PlanningError:
    x, y, z = fleet.pos[c.a, c.closest]
    t = fleet.t[c.closest]
    return PlanningError(
        f"UAV {ids[c.a]} and UAV {ids[c.b]} come within {c.distance:.2f} m of each other at "
        f"t = {t:.1f} s near ({x:.1f}, {y:.1f}, {z:.1f}) m (min_separation {required:g} m), "
        f"and no re-timing of either separates them"
    )
