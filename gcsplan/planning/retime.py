"""Re-timing one interval between synchronisation knots, keeping its total time.

When the trajectory breaks a speed or acceleration limit between two
synchronisation knots (whose times never move), the knots of that interval are
re-timed by a kinematic speed profile (:mod:`.speed_profile`) at *design*
fractions of the limits, stretched to fill the interval's motion time exactly,
and cruise knots (prescribed velocity along the leg) are placed at the ends of
every cruise phase. Holds keep their durations. The interval after the last
synchronisation knot is open: when its profile does not fit, its end (the
landing) moves later.

:func:`plan_interval` computes the profile; :func:`build_interval` makes the
knots, with prescribed velocities at the interval's ends when a neighbouring
interval is re-timed in the same pass (both must agree on the speed they share
at a flown-through synchronisation point).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, replace
from functools import cached_property

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.optimize import brentq

from .knots import Knot, Vec3, knot_arrays, make_knot, make_waypoint
from .speed_profile import (
    RAMP_MEAN,
    KnotPlan,
    KnotRows,
    Profile,
    corner_speeds,
    corner_speeds_of,
    leg_geometry,
    padded_total,
    place_knot_rows,
    place_knots,
    profile,
    profile_of_floats,
    profile_of_rows,
    profile_rows,
)

__all__ = [
    "MIN_LEG_TIME",
    "Design",
    "IntervalPlan",
    "RouteArrays",
    "build_interval",
    "plan_interval",
    "required_time",
    "route_arrays",
    "route_speed_caps",
    "straight_through",
    "tighten",
]

FloatArray = NDArray[np.float64]

MIN_LEG_TIME = 1e-3
"""Seconds: the shortest leg a profile plans (a zero-length leg still needs a segment)."""


@dataclass(frozen=True)
class Design:
    """Fractions of the limits an interval's profile plans with (tightened on failure).

    ``speed`` and ``accel`` scale the speed caps and the acceleration; ``corner``
    scales the acceleration allowed for turning at flown-through corners.
    """

    speed: float
    accel: float
    corner: float = 1.0

    def towards(self, other: Design, weight: float) -> Design:
        """The design ``weight`` of the way from this one to ``other``."""
        return Design(
            self.speed + weight * (other.speed - self.speed),
            self.accel + weight * (other.accel - self.accel),
            self.corner + weight * (other.corner - self.corner),
        )


def tighten(design: Design, speed_ratio: float, accel_ratio: float) -> Design:
    """A more careful design after a failed re-timing (worst |v|/limit and |a|/limit seen)."""
    speed, accel, corner = design.speed, design.accel, design.corner
    if speed_ratio > 1:
        speed *= 0.98 / speed_ratio
        corner *= 0.7
    if accel_ratio > 1:
        accel *= 0.95 / accel_ratio
        corner *= 0.7
    return Design(speed, accel, corner)


@dataclass(frozen=True)
class IntervalPlan:
    """A profile for knots ``first..last`` of a route (ramp knots of earlier passes dropped).

    ``have`` is the motion time available (s, holds excluded), ``need`` the
    fastest profile's duration at the design, ``total`` the time the plan fills
    (``have``, or ``need`` for an open end that has to move), ``sigma`` the
    stretch (> 1: too short; infinite: impossible). The knots to insert are only
    placed when asked for.
    """

    first: int
    last: int
    open_end: bool
    design: Design
    sub: tuple[Knot, ...]
    prof: Profile
    have: float
    need: float
    fixed_start: float | None
    fixed_end: float | None
    top_start: float
    """Fastest speed (m/s) the interval can have at its first knot (before any filling)."""
    top_end: float
    """Fastest speed (m/s) the interval can have at its last knot."""
    points: FloatArray
    total: float
    sigma: float
    """Stretch of the profile (speeds scale by it, accelerations by its square)."""
    min_cruise: float
    stops: tuple[int, ...] = ()
    """Positions in ``sub`` of flown-through corners the plan makes stops (faster there)."""
    arrival: FloatArray | None = None
    """Arrival times (s) of ``sub`` (computed again when None)."""
    departure: FloatArray | None = None
    """Departure times (s) of ``sub``."""
    lengths: list[float] | None = None
    """Lengths (m) of the legs of ``sub`` (computed again when None)."""

    @cached_property
    def knots(self) -> KnotPlan:
        """Times of the interval's knots and the knots to insert."""
        if not math.isfinite(self.sigma):
            return KnotPlan.empty(np.zeros(len(self.sub)), self.sigma)
        return place_knots(
            self.points, self.prof, self.total, self.min_cruise, MIN_LEG_TIME, self.lengths
        )

    @cached_property
    def knot_rows(self) -> KnotRows:
        """:attr:`knots` as plain floats (what :func:`build_interval` reads)."""
        if not math.isfinite(self.sigma):
            return [0.0] * len(self.sub), [], [], [], [], [], self.sigma
        return place_knot_rows(
            self.points, self.prof, self.total, self.min_cruise, MIN_LEG_TIME, self.lengths
        )

    @property
    def start_speed(self) -> float:
        """Planned speed at the first knot, m/s."""
        return float(self.prof.speed[0]) * self.sigma

    @property
    def end_speed(self) -> float:
        """Planned speed at the last knot, m/s."""
        return float(self.prof.speed[-1]) * self.sigma


def plan_interval(
    knots: Sequence[Knot],
    first: int,
    last: int,
    open_end: bool,
    design: Design,
    max_acceleration: float,
    min_cruise: float,
    start_speed: float | None = None,
    end_speed: float | None = None,
    fill: bool = True,
    end_caps: tuple[float | None, float | None] = (None, None),
    arrays: RouteArrays | None = None,
) -> IntervalPlan:
    """The speed profile of knots ``first..last`` at ``design``, filling the interval's time.

    Without ``start_speed`` / ``end_speed`` the fastest profile is stretched
    uniformly. With them (m/s), the interval must start / end at exactly that
    speed, and the time is filled by lowering the cruise speeds instead, so that
    two neighbouring intervals can meet at a common speed. ``sigma > 1`` flags a
    profile that does not fit (or cannot meet a given end speed). With ``fill``
    False the given end speeds are only checked, not filled to (for sweeps that
    only read ``top_start`` / ``top_end``). ``end_caps`` (m/s) bound the speed at
    the two ends further, e.g. by what the rest of the route allows there.
    ``arrays`` are :func:`route_arrays` of ``knots`` if the caller has them.
    """
    keep = [first, *(i for i in range(first + 1, last) if knots[i].origin != "ramp"), last]
    sub = tuple(knots[i] for i in keep)
    peak_acc = design.accel * max_acceleration
    # Turn angles at the interval's ends involve the legs just outside it.
    lo = [knots[first - 1]] if first > 0 else []
    hi = [knots[last + 1]] if last + 1 < len(knots) else []
    ext = [*lo, *sub, *hi]
    inner = slice(len(lo), len(lo) + len(sub))
    if arrays is not None and len(keep) == last - first + 1:  # no ramp knot dropped
        r0, r1 = first - len(lo), last + 1 + len(hi)
        pe, arr_e, dep_e = arrays[0][r0:r1], arrays[1][r0:r1], arrays[2][r0:r1]
        length = arrays[3][first:last]
        geometry = arrays[3][r0 : r1 - 1].tolist(), arrays[4][r0 : r1 - 2].tolist()
    else:  # one pass over the knots, the interval's rows sliced out
        pe, arr_e, dep_e = knot_arrays(ext)
        length = np.linalg.norm(np.diff(pe[inner], axis=0), axis=1)
        geometry = leg_geometry(pe)
    p, arr, dep = pe[inner], arr_e[inner], dep_e[inner]
    hold = dep - arr
    ce = np.array([k.leg_limit for k in ext[:-1]]) * design.speed
    caps = ce[len(lo) : len(lo) + len(sub) - 1]
    re = [k.rest for k in ext]
    u, tn = corner_speeds_of(*geometry, ce.tolist(), re, peak_acc * design.corner)
    knot_caps, turn = np.array(u), np.array(tn)  # as corner_limits gives them
    cut = slice(len(lo), len(lo) + len(sub))
    knot_caps, turn = knot_caps[cut].copy(), turn[cut]
    for end, cap in zip((0, -1), end_caps, strict=True):
        if cap is not None:
            knot_caps[end] = min(knot_caps[end], cap)
    acc = RAMP_MEAN * peak_acc
    have = float(arr[-1] - dep[0] - np.sum(hold[1:-1]))
    exact = start_speed is not None or end_speed is not None
    stops, fastest = _faster_stops(sub, length, caps, knot_caps, turn, acc)
    knot_caps[list(stops)] = 0.0
    turn[list(stops)] = 0.0

    def make(scale: float) -> Profile:
        kc = knot_caps * scale
        if start_speed is not None:
            kc[0] = start_speed
        if end_speed is not None:
            kc[-1] = end_speed
        return profile(length, caps * scale, kc, acc, turn)

    # the stop search ends with the profile of exactly these caps when the ends are free
    prof = fastest if fastest is not None and not exact else make(1.0)
    top = (float(prof.speed[0]), float(prof.speed[-1]))
    need = _duration(prof)
    reached = (start_speed is None or prof.speed[0] >= start_speed * (1 - 1e-9)) and (
        end_speed is None or prof.speed[-1] >= end_speed * (1 - 1e-9)
    )
    total = max(have, need) if open_end else have
    sigma = need / total if total > 0 else math.inf
    if total <= 0 or not reached:
        sigma = math.inf
    elif exact and need < total and fill:
        prof = _fill(make, total)
        sigma = _duration(prof) / total
        if abs(sigma - 1.0) > 1e-4:  # cannot slow down that much
            sigma = math.inf
    return IntervalPlan(
        first,
        last,
        open_end,
        design,
        sub,
        prof,
        have,
        need,
        start_speed,
        end_speed,
        *top,
        p,
        total,
        sigma,
        min_cruise,
        stops,
        arr,
        dep,
        length.tolist(),
    )


def _faster_stops(
    sub: Sequence[Knot],
    length: FloatArray,
    caps: FloatArray,
    knot_caps: FloatArray,
    turn: FloatArray,
    acc: float,
) -> tuple[tuple[int, ...], Profile | None]:
    """Sharp corners (inner, flown through, not synchronisation points) where a stop is faster.

    A corner flown through slowly spends its whole turning zone at that low speed; a
    stop instead turns on the spot and ramps both straight legs. Greedy, corner by
    corner, keeping each stop that shortens the profile. Returns the stops and the
    profile with them (None when there was no corner to try).
    """
    tl, kl, cl = turn.tolist(), knot_caps.tolist(), caps.tolist()
    cand = [
        j
        for j in range(1, len(sub) - 1)
        if tl[j] > 0
        and not sub[j].rest
        and not sub[j].sync
        and sub[j].velocity is None
        and kl[j] < 0.5 * min(cl[j - 1], cl[j])
    ]
    if not cand:
        return (), None
    # Trials compare durations only; the profile kept is built once, at the end.
    ln = length.tolist()
    kept = profile_rows(ln, cl, kl, acc, tl)
    best = padded_total(kept[3], MIN_LEG_TIME)
    stops = []
    for j in cand:
        old = kl[j], tl[j]
        kl[j], tl[j] = 0.0, 0.0
        trial = profile_rows(ln, cl, kl, acc, tl)
        d = padded_total(trial[3], MIN_LEG_TIME)
        if d < best:
            best, kept = d, trial
            stops.append(j)
        else:
            kl[j], tl[j] = old
    return tuple(stops), profile_of_rows(kept, acc)


def _fill(make: Callable[[float], Profile], total: float) -> Profile:
    """The profile whose cruise speeds are scaled down just enough to last ``total`` s.

    Root-finding (Brent) on the log of the speed scale; the duration falls as the
    scale grows. Returns the slowest profile if even that one is too short.
    """
    lo, hi = math.log(1e-3), 0.0
    slowest = make(math.exp(lo))
    if _duration(slowest) < total:
        return slowest  # cannot slow down enough this way (the caller checks)

    def excess(x: float) -> float:
        return math.log(_duration(make(math.exp(x))) / total)

    x = brentq(excess, lo, hi, xtol=1e-9, rtol=1e-9, maxiter=80)
    for _ in range(20):  # end on the side that fits (sigma <= 1), just faster than the root
        prof = make(math.exp(x))
        if _duration(prof) <= total:
            return prof
        x = min(hi, x + 1e-8)
    return make(math.exp(hi))


def _duration(prof: Profile) -> float:
    return prof.padded_duration(MIN_LEG_TIME)


def _vec(v: FloatArray) -> Vec3:
    x, y, z = v.tolist()  # one conversion, not three numpy scalar look-ups
    return (x, y, z)


def _retimed(k: Knot, arrival: float, departure: float) -> Knot:
    """``k`` with new waypoint times (built directly: ``dataclasses.replace`` costs several
    times as much, and this runs for every knot of every re-timed interval)."""
    w = k.waypoint
    w = make_waypoint(w.kind, w.enu, arrival, departure, w.id, w.stop, w.zone)
    return make_knot(
        w, k.rest, k.sync, k.leg_limit, k.leg_zone, k.velocity, k.origin, k.acceleration
    )


def _moving(k: Knot, velocity: Vec3 | None) -> Knot:
    """``replace(k, velocity=velocity, acceleration=None)``, built directly (see
    :func:`_retimed`)."""
    return make_knot(
        k.waypoint, k.rest, k.sync, k.leg_limit, k.leg_zone, velocity, k.origin, None
    )


def build_interval(
    plan: IntervalPlan, start_velocity: Vec3 | None = None, end_velocity: Vec3 | None = None
) -> list[Knot]:
    """The re-timed knots ``first..last``: plan knots with new times, and cruise knots.

    Synchronisation knots at the ends keep their exact times; ``start_velocity``
    and ``end_velocity`` (m/s) are prescribed at the ends when given.
    """
    sub = plan.sub
    knot_times, legs, pos_l, times_l, vel_l, acc_l, sigma = plan.knot_rows
    if plan.arrival is None or plan.departure is None:
        _, arr, dep = knot_arrays(sub)
    else:
        arr, dep = plan.arrival, plan.departure
    hold_l = (dep - arr).tolist()
    h_incl = [0.0]  # holds of knots 1..j (added in sequence, as np.cumsum does)
    acc = 0.0
    for h in hold_l[1:]:
        acc += h
        h_incl.append(acc)
    t0 = float(dep[0])
    # The ends' prescribed speeds hold for this pass only: set (or clear) them anew.
    first = sub[0] if sub[0].rest else _moving(sub[0], start_velocity)
    out = [first]
    m = len(legs)
    r = 0
    last = len(sub) - 1
    for j in range(1, last + 1):
        k = sub[j - 1]
        if r < m and legs[r] == j - 1:
            h = h_incl[j - 1]
            limit, zone = k.leg_limit, k.leg_zone
            while r < m and legs[r] == j - 1:
                when = t0 + times_l[r] + h
                w = make_waypoint("vertex", pos_l[r], when, when, None, False, zone)
                out.append(make_knot(w, False, False, limit, zone, vel_l[r], "ramp", acc_l[r]))
                r += 1
        kj = sub[j]
        if j in plan.stops:
            kj = replace(kj, rest=True, waypoint=replace(kj.waypoint, stop=True))
        if j == last and not plan.open_end:
            out.append(kj if kj.rest else _moving(kj, end_velocity))
            continue
        arrival = t0 + knot_times[j] + h_incl[j - 1]
        kj = _retimed(kj, arrival, arrival + hold_l[j])
        if kj.velocity is not None and not kj.rest and j < last:
            # A pinned collision vertex keeps its straight leg and takes the profile's speed.
            d = np.subtract(sub[j + 1].waypoint.enu, sub[j - 1].waypoint.enu)
            d = d / max(float(np.linalg.norm(d)), 1e-12)
            kj = replace(kj, velocity=_vec(d * float(plan.prof.speed[j]) * sigma))
        out.append(kj)
    return out


def straight_through(
    knots: Sequence[Knot], i: int, max_angle_deg: float = 3.0
) -> FloatArray | None:
    """Unit direction at knot ``i`` if the path goes straight through it, else None."""
    if i == 0 or i + 1 >= len(knots):
        return None
    p0, p1, p2 = (np.asarray(knots[j].waypoint.enu, dtype=float) for j in (i - 1, i, i + 1))
    d_in, d_out = p1 - p0, p2 - p1
    n_in, n_out = float(np.linalg.norm(d_in)), float(np.linalg.norm(d_out))
    if n_in < 1e-9 or n_out < 1e-9:
        return None
    if float(np.dot(d_in, d_out)) < n_in * n_out * np.cos(np.radians(max_angle_deg)):
        return None
    return d_out / n_out


def required_time(
    points: ArrayLike,
    rest: ArrayLike,
    speed_limits: ArrayLike,
    max_acceleration: float,
) -> float:
    """Shortest flight time (s) the limit repair can honour along a polyline.

    For the planning core's timing: an interval between two synchronisation points
    whose flight time (holds excluded) is at least this is never refused as too
    short. The polyline's ``points`` (K, 3) m are flown straight through except
    where ``rest`` (K,) is set (an end that is not at rest is flown through at up
    to its leg's limit), each leg within ``speed_limits`` (K-1,) m/s, accelerating by
    S-curve ramps that peak at ``max_acceleration`` m/s^2.
    """
    caps = np.asarray(speed_limits, dtype=float).tolist()
    length, knot_caps, turn = corner_speeds(points, rest, caps, max_acceleration)
    return _duration(profile_of_floats(length, caps, knot_caps, RAMP_MEAN * max_acceleration, turn))


RouteArrays = tuple[FloatArray, FloatArray, FloatArray, FloatArray, FloatArray]
""":func:`route_arrays` of a route."""


def route_arrays(knots: Sequence[Knot]) -> RouteArrays:
    """Positions (K, 3) m, arrival and departure (K,) s of the knots, the lengths (K-1,) m
    of their legs and the dot products (K-2,) m^2 of consecutive legs: what
    :func:`plan_interval` reads of a route."""
    p, arr, dep = knot_arrays(knots)
    legs = np.diff(p, axis=0)
    dots = np.einsum("ij,ij->i", legs[:-1], legs[1:]) if len(knots) > 2 else np.zeros(0)
    return p, arr, dep, np.linalg.norm(legs, axis=1), dots


def route_speed_caps(
    knots: Sequence[Knot], max_acceleration: float, arrays: RouteArrays | None = None
) -> dict[int, float]:
    """Fastest speed (m/s) at each plan or collision knot that the whole route allows.

    One profile over the route at the limits themselves: a knot just before a stop
    or a sharp corner cannot be passed fast, whichever interval it ends. ``arrays``
    are :func:`route_arrays` of ``knots`` if the caller has them.
    """
    idx = [i for i, k in enumerate(knots) if k.origin != "ramp"]
    sub = [knots[i] for i in idx]
    if len(sub) < 2:
        return {}
    caps = [float(k.leg_limit) for k in sub[:-1]]
    if arrays is not None and len(sub) == len(knots):  # no ramp knot: the route's own legs
        ln, dots = arrays[3].tolist(), arrays[4].tolist()
    else:
        ln, dots = leg_geometry(knot_arrays(sub)[0])
    knot_caps, turn = corner_speeds_of(ln, dots, caps, [k.rest for k in sub], max_acceleration)
    speed = profile_rows(ln, caps, knot_caps, RAMP_MEAN * max_acceleration, turn)[0]
    return dict(zip(idx, speed, strict=True))
