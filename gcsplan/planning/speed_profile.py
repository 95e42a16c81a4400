"""Time allocation along a polyline by a kinematic speed profile (pure maths).

Used by the trajectory limit repair (:mod:`.retime`) when a minimum-snap
trajectory breaks a speed or acceleration limit between two synchronisation
points: the interval keeps its total time, and the time is shared out again the
way a vehicle would fly the path. A *speed profile* along the polyline stops at
rest knots, slows down before corners (where the polynomial has to turn), never
exceeds each leg's speed cap, and accelerates at a bounded rate. Its minimum duration is then
stretched uniformly to fill the interval (speeds times sigma, accelerations
times sigma^2, sigma <= 1), which keeps every ratio to the limits.

The profile's velocity ramps are meant to be flown by quintic-smoothstep ramps
between knots of prescribed velocity (acceleration and jerk zero): such a ramp
from ``u0`` to ``u1`` over time ``T`` peaks at ``RAMP_PEAK * |u1 - u0| / T``.
:func:`profile` therefore plans with ``accel / RAMP_PEAK`` as the mean
acceleration, and :func:`place_knots` puts *cruise knots* (prescribed velocity
along the leg) at both ends of each cruise phase, so that a rest-to-rest leg
becomes ramp - constant speed - ramp, flown exactly along the straight leg.

Units: metres, seconds; nothing here knows about UAVs or waypoints.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

__all__ = ["RAMP_PEAK", "KnotPlan", "Profile", "corner_limits", "place_knots", "profile"]

FloatArray = NDArray[np.float64]

RAMP_PEAK = 1.875
"""Peak over mean acceleration of a quintic-smoothstep velocity ramp (max of 30 s^2 (1-s)^2)."""


def corner_limits(
    points: FloatArray, rest: NDArray[np.bool_], caps: FloatArray, accel: float
) -> tuple[FloatArray, FloatArray]:
    """Speed cap at every knot, and the length of the turning zone either side of it.

    A rest knot has speed 0. An inner pass-through knot where the path turns by
    ``theta`` is limited so that the velocity vector can swing by
    ``2 u sin(theta / 2)`` within the time spent in a turning zone no longer than
    half of each adjacent leg, at a smooth-ramp acceleration: ``u <=
    sqrt(accel * d / (RAMP_PEAK * sin(theta / 2)))``, ``d`` the half of the shorter
    leg. The turning zone (no cruise knot may sit in it) is ``RAMP_PEAK u^2
    sin(theta / 2) / accel`` long. End knots that are not at rest take the cap of
    their leg.

    Parameters
    ----------
    points : ndarray, shape (n + 1, 3)
        Knots, metres.
    rest : ndarray of bool, shape (n + 1,)
        Knots where the vehicle stops.
    caps : ndarray, shape (n,)
        Speed cap of each leg, m/s.
    accel : float
        Mean acceleration the profile plans with, m/s^2.
    """
    legs = np.diff(points, axis=0)
    length = np.linalg.norm(legs, axis=1)
    n = length.size
    u = np.empty(n + 1)
    u[0], u[-1] = caps[0], caps[-1]
    u[1:-1] = np.minimum(caps[:-1], caps[1:])
    zone = np.zeros(n + 1)
    if n > 1:
        d_in, d_out = legs[:-1], legs[1:]
        norm = np.maximum(length[:-1] * length[1:], 1e-300)
        cos = np.clip(np.einsum("ij,ij->i", d_in, d_out) / norm, -1.0, 1.0)
        half_sin = np.sqrt(np.maximum(0.0, 0.5 * (1.0 - cos)))
        room = 0.5 * np.minimum(length[:-1], length[1:])
        turning = half_sin > 1e-9
        lim = np.sqrt(accel * room / (RAMP_PEAK * np.where(turning, half_sin, 1.0)))
        u[1:-1] = np.where(turning, np.minimum(u[1:-1], lim), u[1:-1])
        zone[1:-1] = np.where(turning, RAMP_PEAK * u[1:-1] ** 2 * half_sin / accel, 0.0)
    u = np.where(rest, 0.0, u)
    zone = np.where(rest, 0.0, zone)
    return u, zone


@dataclass(frozen=True)
class Profile:
    """A minimum-time speed profile along a polyline (constant-acceleration phases).

    Per knot: ``speed`` (m/s). Per leg: ``peak`` cruise speed (m/s), distances of the
    acceleration, cruise and deceleration phases (m) and their durations (s).
    """

    speed: FloatArray
    peak: FloatArray
    d_acc: FloatArray
    d_cruise: FloatArray
    d_dec: FloatArray
    t_acc: FloatArray
    t_cruise: FloatArray
    t_dec: FloatArray

    @property
    def leg_times(self) -> FloatArray:
        """Duration of each leg, s."""
        return self.t_acc + self.t_cruise + self.t_dec  # type: ignore[no-any-return]

    @property
    def duration(self) -> float:
        """Duration of the whole profile, s."""
        return float(np.sum(self.leg_times))


def profile(length: ArrayLike, caps: ArrayLike, knot_caps: ArrayLike, accel: float) -> Profile:
    """The fastest profile with these speed caps and acceleration (forward-backward passes).

    Parameters
    ----------
    length : array_like, shape (n,)
        Leg lengths, m.
    caps : array_like, shape (n,)
        Largest speed on each leg, m/s (> 0).
    knot_caps : array_like, shape (n + 1,)
        Largest speed at each knot, m/s (0 at a stop).
    accel : float
        Acceleration and deceleration, m/s^2 (> 0).
    """
    ln = np.asarray(length, dtype=float)
    v = np.asarray(caps, dtype=float)
    uu = [float(x) for x in np.asarray(knot_caps, dtype=float)]
    dd = [2.0 * accel * float(x) for x in ln]
    n = ln.size
    for k in range(1, n + 1):  # how fast the vehicle can be at knot k coming from k - 1
        uu[k] = min(uu[k], math.sqrt(uu[k - 1] ** 2 + dd[k - 1]))
    for k in range(n - 1, -1, -1):  # ... and still stop in time for knot k + 1
        uu[k] = min(uu[k], math.sqrt(uu[k + 1] ** 2 + dd[k]))
    u = np.array(uu)
    u0, u1 = u[:-1], u[1:]
    peak = np.minimum(v, np.sqrt(0.5 * (2.0 * accel * ln + u0**2 + u1**2)))
    peak = np.maximum(peak, np.maximum(u0, u1))
    d_acc = (peak**2 - u0**2) / (2.0 * accel)
    d_dec = (peak**2 - u1**2) / (2.0 * accel)
    d_cruise = np.maximum(0.0, ln - d_acc - d_dec)
    t_acc = (peak - u0) / accel
    t_dec = (peak - u1) / accel
    t_cruise = np.where(peak > 0, d_cruise / np.where(peak > 0, peak, 1.0), 0.0)
    return Profile(u, peak, d_acc, d_cruise, d_dec, t_acc, t_cruise, t_dec)


@dataclass(frozen=True)
class KnotPlan:
    """Times for the given knots and the cruise knots to insert, after stretching a profile.

    ``knot_times`` (n + 1,) are seconds from the start of the polyline. Each inserted
    knot is ``(leg, position, time, velocity)``: on leg ``leg``, at ``position`` (3,)
    m, reached at ``time`` s, with ``velocity`` (3,) m/s and zero acceleration.
    ``sigma`` is the stretch (<= 1 when the profile fits in the time given).
    """

    knot_times: FloatArray
    inserted: tuple[tuple[int, FloatArray, float, FloatArray], ...]
    sigma: float


def place_knots(
    points: FloatArray,
    prof: Profile,
    zone: FloatArray,
    total: float,
    min_cruise: float,
    min_leg_time: float,
) -> KnotPlan:
    """Stretch ``prof`` to last ``total`` seconds; knot times and cruise knots.

    A leg whose cruise phase, outside the turning zones of its end knots, is
    longer than ``min_cruise`` metres gets a cruise knot at each end of that
    phase; a leg that speeds up and slows down without cruising gets one at its
    speed peak (none within ``min_cruise / 4`` of the leg's ends).
    Every leg lasts at least ``min_leg_time`` seconds before stretching (a
    zero-length leg between two knots still needs a segment).
    """
    legs = np.diff(points, axis=0)
    length = np.linalg.norm(legs, axis=1)
    leg_t = np.maximum(prof.leg_times, min_leg_time)
    sigma = float(np.sum(leg_t)) / total
    inserted: list[tuple[int, FloatArray, float, FloatArray]] = []
    start = np.concatenate([[0.0], np.cumsum(leg_t)])
    s0 = np.maximum(prof.d_acc, zone[:-1])
    s1 = np.minimum(prof.d_acc + prof.d_cruise, length - zone[1:])
    for i in np.flatnonzero((prof.peak > 0) & (length > 0)):
        up, li, da = float(prof.peak[i]), float(length[i]), float(prof.d_acc[i])
        a, b = float(s0[i]), float(s1[i])
        if b - a > min_cruise:
            where = [a, b]  # both ends of the cruise phase
        else:
            # No real cruise: one knot at the speed peak, if the leg speeds up and slows down.
            mid = da + 0.5 * float(prof.d_cruise[i])
            rises = up - max(float(prof.speed[i]), float(prof.speed[i + 1])) > 0.05 * up
            inside = zone[i] < mid < li - zone[i + 1]
            where = [mid] if rises and inside else []
        direction = legs[i] / li
        for s in where:
            if min(s, li - s) < 0.25 * min_cruise:
                continue  # the leg's end knot already moves at about this speed
            t = float(start[i]) + float(prof.t_acc[i]) + (s - da) / up
            inserted.append((int(i), points[i] + direction * s, t / sigma, direction * up * sigma))
    return KnotPlan(start / sigma, tuple(inserted), sigma)
