"""Time allocation along a polyline by a kinematic speed profile (pure maths).

Used by the trajectory limit repair (:mod:`.retime`) when a minimum-snap
trajectory breaks a speed or acceleration limit between two synchronisation
points: the interval keeps its total time, and the time is shared out again the
way a vehicle would fly the path. A *speed profile* along the polyline stops at
rest knots, slows down before corners (where the polynomial has to turn), never
exceeds each leg's speed cap, and changes speed by *S-curve ramps*. Its minimum
duration is then stretched uniformly to fill the interval (speeds times sigma,
accelerations times sigma^2, sigma <= 1), which keeps every ratio to the limits.

An S-curve ramp from ``u0`` to ``u1`` over ``T`` seconds raises the acceleration
smoothly (cubic smoothstep, a quarter of ``T``), holds it, and lowers it again:
its peak acceleration is ``|u1 - u0| / (RAMP_MEAN * T)`` with ``RAMP_MEAN =
0.75``, and, its velocity being antisymmetric about the middle, it covers
``(u0 + u1) T / 2`` like a constant-acceleration ramp of the mean acceleration.
:func:`profile` is thus the classical constant-acceleration profile at
``RAMP_MEAN * a_peak``. :func:`place_knots` turns it into knots of prescribed
velocity and acceleration (jerk zero) at the phase changes: each phase is then
one degree-7 segment that reproduces it exactly, and straight legs are flown
exactly along the straight line.

Units: metres, seconds; nothing here knows about UAVs or waypoints.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass, field
from functools import cached_property

import numpy as np
from numpy.typing import ArrayLike, NDArray

__all__ = [
    "RAMP_MEAN",
    "TURN_FACTOR",
    "KnotPlan",
    "KnotRows",
    "Profile",
    "ProfileRows",
    "corner_limits",
    "corner_speeds",
    "corner_speeds_of",
    "leg_geometry",
    "numpy_sum",
    "padded_total",
    "place_knot_rows",
    "place_knots",
    "profile",
    "profile_of_floats",
    "profile_of_rows",
    "profile_rows",
]

FloatArray = NDArray[np.float64]

RAMP_MEAN = 0.75
"""Mean over peak acceleration of an S-curve ramp (jerk phases of a quarter each)."""

_JERK = 0.25
"""Fraction of a ramp's time spent raising (and again lowering) the acceleration."""

_MIN_GAP = 0.01
"""Seconds: the shortest segment next to a leg's end knot that a placed knot may leave."""

TURN_FACTOR = 1.875**2
"""Allowance for the polynomial's swing through a flown-through corner (see corner_limits)."""


def corner_limits(
    points: ArrayLike, rest: ArrayLike, caps: ArrayLike, accel: float
) -> tuple[FloatArray, FloatArray]:
    """Speed cap at every knot, and how long its turning zone is per (m/s)^2 of speed.

    A rest knot has speed 0. At an inner flown-through knot where the path turns
    by ``theta`` the velocity vector must swing by ``2 u sin(theta / 2)`` inside a
    turning zone flown at constant speed; the polynomial does this with peaks up
    to about ``TURN_FACTOR`` times the mean, so the zone reaches ``turn * u^2``
    metres either side of the knot, ``turn = TURN_FACTOR sin(theta / 2) / accel``,
    and ``u`` is capped so that the zone fits in half of the shorter adjacent leg.
    End knots that are not at rest take the cap of their leg.

    Parameters
    ----------
    points : ndarray, shape (n + 1, 3)
        Knots, metres.
    rest : ndarray of bool, shape (n + 1,)
        Knots where the vehicle stops.
    caps : ndarray, shape (n,)
        Speed cap of each leg, m/s.
    accel : float
        Peak acceleration allowed for turning, m/s^2.

    Returns
    -------
    knot_caps, turn : ndarray, shape (n + 1,)
        Speed caps (m/s) and zone coefficients (s^2/m, 0 where the path runs straight).
    """
    _, u, turn = corner_speeds(points, rest, caps, accel)
    return np.array(u), np.array(turn)


def corner_speeds(
    points: ArrayLike, rest: ArrayLike, caps: ArrayLike, accel: float
) -> tuple[list[float], list[float], list[float]]:
    """:func:`corner_limits` as plain floats, with the leg lengths: ``(length, knot_caps,
    turn)`` (m, m/s, s^2/m)."""
    ln, dots = leg_geometry(points)
    c = np.asarray(caps, dtype=float).tolist()
    r = np.asarray(rest, dtype=bool).tolist()
    return ln, *corner_speeds_of(ln, dots, c, r, accel)


def leg_geometry(points: ArrayLike) -> tuple[list[float], list[float]]:
    """Lengths (n,) m of a polyline's legs and the dot products (n - 1,) m^2 of consecutive
    legs, as plain floats (each value depends on its own rows only, so the values of a
    stretch of a longer polyline are slices of the longer one's)."""
    legs = np.diff(np.asarray(points, dtype=float), axis=0)
    length = np.linalg.norm(legs, axis=1)
    if length.size < 2:
        return length.tolist(), []
    return length.tolist(), np.einsum("ij,ij->i", legs[:-1], legs[1:]).tolist()


def corner_speeds_of(
    ln: list[float], dots: list[float], c: list[float], r: list[bool], accel: float
) -> tuple[list[float], list[float]]:
    """Knot caps (m/s) and turning coefficients (s^2/m) of :func:`corner_speeds` from the
    :func:`leg_geometry` ``ln``, ``dots``, leg caps ``c`` and rest flags ``r``."""
    # min / max written as comparisons (the same results: ``min(a, b)`` is
    # ``b if b < a else a``, ``max(a, b)`` is ``b if b > a else a``)
    n = len(ln)
    u = [c[0], *(b if b < a else a for a, b in itertools.pairwise(c)), c[-1]]
    turn = [0.0] * (n + 1)
    for k, dot in enumerate(dots, start=1):
        l0, l1 = ln[k - 1], ln[k]
        prod = l0 * l1
        cos = dot / (1e-300 if 1e-300 > prod else prod)
        if cos < -1.0:
            cos = -1.0
        if cos > 1.0:
            cos = 1.0
        h = 0.5 * (1.0 - cos)
        half_sin = math.sqrt(h if h > 0.0 else 0.0)
        tc = TURN_FACTOR * half_sin / accel if half_sin > 1e-9 else 0.0
        if tc > 0:
            turn[k] = tc
            x = math.sqrt(0.5 * (l1 if l1 < l0 else l0) / tc)
            if x < u[k]:
                u[k] = x
    for k in range(n + 1):
        if r[k]:
            u[k] = turn[k] = 0.0
    return u, turn


@dataclass(frozen=True)
class Profile:
    """A speed profile along a polyline.

    Each leg is flown: turning zone of its start knot at that knot's speed, a ramp
    to the leg's ``cruise`` speed, the cruise, a ramp to the end knot's speed, the
    end knot's turning zone. Per knot: ``speed`` (m/s) and ``zone`` (m either
    side). Per leg: ``cruise`` (m/s; above both end speeds, or below them where the
    leg slows down to fill its time), the distances of the first ramp, the cruise
    and the second ramp (m, zones excluded) and their durations (s); ``accel`` is
    the mean acceleration of a ramp (m/s^2).
    """

    speed: FloatArray
    zone: FloatArray
    cruise: FloatArray
    d_in: FloatArray
    d_cruise: FloatArray
    d_out: FloatArray
    t_in: FloatArray
    t_cruise: FloatArray
    t_out: FloatArray
    accel: float
    times: tuple[float, ...] | None = field(default=None, compare=False, repr=False)
    """Duration of each leg (s) as plain floats, when the maker computed them (the same
    values as :attr:`leg_times`)."""

    @property
    def t_zone(self) -> FloatArray:
        """Time spent in each knot's turning zone on each side, s."""
        u = self.speed
        return np.where(self.zone > 0, self.zone / np.where(u > 0, u, 1.0), 0.0)

    @cached_property
    def leg_times(self) -> FloatArray:
        """Duration of each leg, s."""
        if self.times is not None:
            return np.array(self.times, dtype=float)
        tz = self.t_zone
        return tz[:-1] + self.t_in + self.t_cruise + self.t_out + tz[1:]

    def padded_duration(self, floor: float) -> float:
        """Duration (s) with every leg lasting at least ``floor`` s: exactly
        ``np.sum(np.maximum(leg_times, floor))``."""
        if self.times is None:
            return float(np.sum(np.maximum(self.leg_times, floor)))
        return padded_total(list(self.times), floor)

    @property
    def duration(self) -> float:
        """Duration of the whole profile, s."""
        return float(np.sum(self.leg_times))


def profile(
    length: ArrayLike,
    caps: ArrayLike,
    knot_caps: ArrayLike,
    accel: float,
    turn: ArrayLike | None = None,
) -> Profile:
    """The profile with these speed caps, turning zones and mean ramp acceleration.

    Forward and backward passes over the knots give the fastest speed at each (a
    leg's turning zones do not count for changing speed); each leg then cruises at
    its cap, or as fast as it can get between its end speeds. A cap below an end
    speed makes the leg slow down to it in the middle (as far as the leg's length
    allows): that is how a profile with given end speeds fills a longer time.

    Parameters
    ----------
    length : array_like, shape (n,)
        Leg lengths, m.
    caps : array_like, shape (n,)
        Cruise speed cap of each leg, m/s (> 0).
    knot_caps : array_like, shape (n + 1,)
        Largest speed at each knot, m/s (0 at a stop).
    accel : float
        Mean acceleration of a ramp, m/s^2 (> 0).
    turn : array_like, shape (n + 1,), optional
        Turning-zone coefficient of each knot (zone = turn * speed^2 m each side);
        none by default.
    """
    # Plain floats: these polylines are short, and numpy's per-call cost would dominate.
    ln = np.asarray(length, dtype=float).tolist()
    return profile_of_floats(
        ln,
        np.asarray(caps, dtype=float).tolist(),
        np.asarray(knot_caps, dtype=float).tolist(),
        accel,
        [0.0] * (len(ln) + 1) if turn is None else np.asarray(turn, dtype=float).tolist(),
    )


def profile_of_floats(
    ln: list[float], v: list[float], cap: list[float], accel: float, tc: list[float]
) -> Profile:
    """:func:`profile` of lengths, caps, knot caps and turning coefficients given as lists."""
    return profile_of_rows(profile_rows(ln, v, cap, accel, tc), accel)


ProfileRows = tuple[
    list[float], list[float], list[tuple[float, float, float, float, float, float, float]],
    list[float],
]
"""A profile as plain floats: knot speeds, zones, per leg ``(cruise, d_in, d_cruise, d_out,
t_in, t_cruise, t_out)``, and leg durations."""


def profile_rows(
    ln: list[float], v: list[float], cap: list[float], accel: float, tc: list[float]
) -> ProfileRows:
    """The numbers of :func:`profile_of_floats` without the :class:`Profile` (for searches
    that compare many profiles by their duration, :func:`padded_total`, and keep one)."""
    # min / max written as comparisons (the same results, NaN included: ``min(a, b)`` is
    # ``b if b < a else a``); these loops run for every trial profile
    n = len(ln)
    uu = cap[:]
    two_a = 2.0 * accel
    dd = []
    for i in range(n):
        room = ln[i] - tc[i] * cap[i] ** 2 - tc[i + 1] * cap[i + 1] ** 2
        dd.append(two_a * (room if room > 0.0 else 0.0))
    for k in range(1, n + 1):  # how fast the vehicle can be at knot k coming from k - 1
        x = math.sqrt(uu[k - 1] ** 2 + dd[k - 1])
        if x < uu[k]:
            uu[k] = x
    for k in range(n - 1, -1, -1):  # ... and still slow down in time for knot k + 1
        x = math.sqrt(uu[k + 1] ** 2 + dd[k])
        if x < uu[k]:
            uu[k] = x
    zn = [t * x * x for t, x in zip(tc, uu, strict=True)]  # no larger than with the caps
    tz = [z / (x if x > 0 else 1.0) if z > 0 else 0.0 for z, x in zip(zn, uu, strict=True)]
    legs = []
    times = []
    for i in range(n):
        u0, u1 = uu[i], uu[i + 1]
        ramp = ln[i] - zn[i] - zn[i + 1]
        if not ramp > 0.0:
            ramp = 0.0
        fastest = math.sqrt(0.5 * (two_a * ramp + u0 * u0 + u1 * u1))
        low = 0.5 * (u0 * u0 + u1 * u1) - accel * ramp
        slowest = math.sqrt(low if low > 0.0 else 0.0)
        vi = v[i]
        c = fastest if fastest < vi else vi
        c = c if c > slowest else slowest
        d_a = abs(c * c - u0 * u0) / two_a
        d_b = abs(c * c - u1 * u1) / two_a
        d_c = ramp - d_a - d_b
        if not d_c > 0.0:
            d_c = 0.0
        t_a, t_c, t_b = abs(c - u0) / accel, d_c / c if c > 0 else 0.0, abs(c - u1) / accel
        legs.append((c, d_a, d_c, d_b, t_a, t_c, t_b))
        times.append(tz[i] + t_a + t_c + t_b + tz[i + 1])  # the order of Profile.leg_times
    return uu, zn, legs, times


def profile_of_rows(rows: ProfileRows, accel: float) -> Profile:
    """The :class:`Profile` of :func:`profile_rows` (``accel`` the mean ramp acceleration)."""
    uu, zn, legs, times = rows
    n = len(legs)
    cols = np.array(legs, dtype=float).reshape(n, 7).T
    cruise, d_in, d_cruise, d_out, t_in, t_cruise, t_out = cols
    u, zone = np.array(uu), np.array(zn)
    return Profile(
        u, zone, cruise, d_in, d_cruise, d_out, t_in, t_cruise, t_out, accel, tuple(times)
    )


def padded_total(times: list[float], floor: float) -> float:
    """:meth:`Profile.padded_duration` of leg durations given as floats."""
    return numpy_sum([max(t, floor) for t in times])


def numpy_sum(values: list[float]) -> float:
    """``float(np.sum(values))`` on plain floats, in numpy's own order.

    numpy sums a float64 array pairwise: blocks of up to 128 values with eight
    interleaved partial sums, halves (rounded to multiples of eight) above that.
    Repeating that order gives the same bits without the cost of an array.
    """
    n = len(values)
    if n < 8:
        total = 0.0
        for x in values:
            total += x
        return total
    if n <= 128:
        r = values[:8]
        end = n - n % 8
        for i in range(8, end, 8):
            for j in range(8):
                r[j] += values[i + j]
        total = ((r[0] + r[1]) + (r[2] + r[3])) + ((r[4] + r[5]) + (r[6] + r[7]))
        for x in values[end:]:
            total += x
        return total
    half = n // 2
    half -= half % 8
    return numpy_sum(values[:half]) + numpy_sum(values[half:])


@dataclass(frozen=True)
class KnotPlan:
    """Times for the given knots and the knots to insert, after stretching a profile.

    ``knot_times`` (n + 1,) are seconds from the start of the polyline. The knots to
    insert come as arrays, in order: ``legs`` (M,) the leg each lies on,
    ``positions`` (M, 3) m, ``times`` (M,) s, ``velocities`` (M, 3) m/s and
    ``accelerations`` (M, 3) m/s^2 (jerk zero); :attr:`inserted` gives them one by
    one. ``sigma`` is the stretch (<= 1 when the profile fits in the time given).
    """

    knot_times: FloatArray
    legs: NDArray[np.intp]
    positions: FloatArray
    times: FloatArray
    velocities: FloatArray
    accelerations: FloatArray
    sigma: float

    @classmethod
    def empty(cls, knot_times: FloatArray, sigma: float) -> KnotPlan:
        """A plan that inserts no knot."""
        none = np.zeros((0, 3))
        return cls(knot_times, np.zeros(0, np.intp), none, np.zeros(0), none, none, sigma)

    @property
    def inserted(self) -> tuple[tuple[int, FloatArray, float, FloatArray, FloatArray], ...]:
        """Each inserted knot as ``(leg, position, time, velocity, acceleration)``."""
        return tuple(
            (int(i), self.positions[k], float(self.times[k]), self.velocities[k],
             self.accelerations[k])
            for k, i in enumerate(self.legs.tolist())
        )


def _ramp_points(u0: float, u1: float, duration: float) -> list[tuple[float, float, float, float]]:
    """``(time, distance, speed, acceleration)`` at the inner phase changes of an S-curve ramp.

    The ramp goes from ``u0`` to ``u1`` (m/s) in ``duration`` s; times and distances
    are from its start.
    """
    if duration <= 0:
        return []
    t1 = _JERK * duration
    t2 = duration - 2.0 * t1
    a_r = (u1 - u0) / (RAMP_MEAN * duration)
    # Smoothstep rise of the acceleration: + a_r t1 / 2 in speed, u0 t1 + 0.15 a_r t1^2 in distance.
    v1 = u0 + 0.5 * a_r * t1
    s1 = u0 * t1 + 0.15 * a_r * t1 * t1
    v2 = v1 + a_r * t2
    s2 = s1 + v1 * t2 + 0.5 * a_r * t2 * t2
    return [(t1, s1, v1, a_r), (t1 + t2, s2, v2, a_r)]


def _spaced(
    knots: list[tuple[float, float, float, float]], length: float, t_end: float, gap: float
) -> bool:
    """Whether knots ``(time, distance, ...)`` lie inside the leg, in order, ``gap`` s apart."""
    before = 0.0
    for t, s, _, _ in knots:
        if not (0.0 < s < length and t - before > gap):
            return False
        before = t
    return t_end - before > gap


def place_knots(
    points: FloatArray,
    prof: Profile,
    total: float,
    min_cruise: float,
    min_leg_time: float,
    lengths: list[float] | None = None,
) -> KnotPlan:
    """Stretch ``prof`` to last ``total`` seconds; knot times and the knots to insert.

    See :func:`place_knot_rows` (the same, as plain floats).
    """
    knot_times, on_leg, where, when, vel, accel, sigma = place_knot_rows(
        points, prof, total, min_cruise, min_leg_time, lengths
    )
    if not on_leg:
        return KnotPlan.empty(np.array(knot_times), sigma)
    return KnotPlan(
        np.array(knot_times),
        np.array(on_leg, dtype=np.intp),
        np.array(where),
        np.array(when),
        np.array(vel),
        np.array(accel),
        sigma,
    )


Vec3 = tuple[float, float, float]
KnotRows = tuple[
    list[float], list[int], list[Vec3], list[float], list[Vec3], list[Vec3], float
]
""":class:`KnotPlan` as plain floats: ``(knot_times, legs, positions, times, velocities,
accelerations, sigma)``."""


def place_knot_rows(
    points: FloatArray,
    prof: Profile,
    total: float,
    min_cruise: float,
    min_leg_time: float,
    lengths: list[float] | None = None,
) -> KnotRows:
    """Stretch ``prof`` to last ``total`` seconds; knot times and the knots to insert.

    On every leg, knots go at the edges of the turning zones, at the phase changes
    of its ramps and at both ends of its cruise (one knot at the speed peak or dip
    when it cruises less than ``min_cruise`` metres): each with its velocity and
    acceleration along the leg, at least 0.01 s apart (a ramp's two knots go
    together or not at all; speed changes under a tenth of the speed get none).
    Every leg lasts at least ``min_leg_time`` seconds before stretching (a
    zero-length leg between two knots still needs a segment). ``lengths`` (m) are
    the legs' lengths ``|points[i + 1] - points[i]|`` if the caller has them.
    """
    # Plain floats throughout: these polylines have a handful of legs, and numpy's
    # per-call cost would dominate. The arithmetic is numpy's, element by element.
    pts = points.tolist()
    if lengths is None:
        lengths = np.linalg.norm(np.diff(points, axis=0), axis=1).tolist()
    length_l = lengths
    times = list(prof.times) if prof.times is not None else prof.leg_times.tolist()
    leg_t = [t if t > min_leg_time else min_leg_time for t in times]  # np.maximum
    sigma = numpy_sum(leg_t) / total
    sigma2 = sigma * sigma
    start_l = [0.0]
    acc = 0.0
    for t in leg_t:  # np.cumsum adds in sequence
        acc += t
        start_l.append(acc)
    cruise, speed, zone = prof.cruise.tolist(), prof.speed.tolist(), prof.zone.tolist()
    tz = [z / (u if u > 0 else 1.0) if z > 0 else 0.0 for z, u in zip(zone, speed, strict=True)]
    d_in, d_cruise, d_out = prof.d_in.tolist(), prof.d_cruise.tolist(), prof.d_out.tolist()
    t_in, t_cruise, t_out = prof.t_in.tolist(), prof.t_cruise.tolist(), prof.t_out.tolist()
    on_leg: list[int] = []
    where: list[tuple[float, float, float]] = []
    when: list[float] = []
    vel: list[tuple[float, float, float]] = []
    accel: list[tuple[float, float, float]] = []
    for i in range(len(length_l)):
        li, up = length_l[i], cruise[i]
        if not (up > 0 and li > 0):
            continue
        u0, u1 = speed[i], speed[i + 1]
        z0, t0 = zone[i], tz[i]
        da, dc = d_in[i], d_cruise[i]
        ta, tc, td = t_in[i], t_cruise[i], t_out[i]
        # Groups of knots that only make sense together (a ramp's two phase changes);
        # negligible speed changes get no ramp knots.
        small = 0.1 * max(up, u0, u1)
        groups: list[list[tuple[float, float, float, float]]] = []  # (time, dist, speed, acc)
        if z0 > 0:
            groups.append([(t0, z0, u0, 0.0)])
        if abs(up - u0) > small:
            groups.append([(t0 + t, z0 + s, v, a) for t, s, v, a in _ramp_points(u0, up, ta)])
        if dc > min_cruise:
            groups += [[(t0 + ta, z0 + da, up, 0.0)], [(t0 + ta + tc, z0 + da + dc, up, 0.0)]]
        elif (up - u0) * (up - u1) > 0 and min(abs(up - u0), abs(up - u1)) > small:
            groups.append([(t0 + ta + 0.5 * tc, z0 + da + 0.5 * dc, up, 0.0)])  # peak or dip
        t_dec0, s_dec0 = t0 + ta + tc, z0 + da + dc
        if abs(up - u1) > small:
            groups.append(
                [(t_dec0 + t, s_dec0 + s, v, a) for t, s, v, a in _ramp_points(up, u1, td)]
            )
        if zone[i + 1] > 0:
            groups.append([(t_dec0 + td, s_dec0 + d_out[i], u1, 0.0)])
        t_end = t_dec0 + td + tz[i + 1]
        t_gap = min(_MIN_GAP, 0.02 * t_end)
        last = 0.0
        t_start = start_l[i]
        (x0, y0, h0), (x1, y1, h1) = pts[i], pts[i + 1]
        ex, ey, ez = (x1 - x0) / li, (y1 - y0) / li, (h1 - h0) / li  # unit direction
        for group in groups:
            # A group is placed whole or not at all, clear of the leg's ends and of the
            # knot before it.
            if not (group[0][0] > last + t_gap and _spaced(group, li, t_end, t_gap)):
                continue
            for t, s, v, a in group:
                on_leg.append(i)
                where.append((x0 + ex * s, y0 + ey * s, h0 + ez * s))
                when.append((t_start + t) / sigma)
                vs, as_ = v * sigma, a * sigma2
                vel.append((ex * vs, ey * vs, ez * vs))
                accel.append((ex * as_, ey * as_, ez * as_))
            last = group[-1][0]
    return [x / sigma for x in start_l], on_leg, where, when, vel, accel, sigma
