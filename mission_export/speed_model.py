"""How long a multicopter takes to fly a straight mission leg, and the speed that makes it on time.

The model of :func:`leg_time`: at the start of a leg the vehicle changes from the speed it has to
the newly commanded one at a constant acceleration (a DO_CHANGE_SPEED takes effect when the
waypoint before it is reached), cruises, and near the end of the leg brakes at the same
acceleration so as not to be faster than ``end_speed`` when the leg ends: 0 where it must stop
(a hold, a NAV_DELAY, the end of a takeoff, before a landing), the speed a corner allows where it
passes through a waypoint (:func:`corner_speed`), no limit on a straight continuation.
:func:`speed_for_time` inverts the model: the commanded speed that makes a leg take exactly its
planned time.

Why the model and not simply ``speed = chord / time``: a vehicle that starts from rest, or must
stop at a target, loses ``v / (2 a)`` seconds on each of those ends. At 5 m/s and 3 m/s^2 that is
0.8 s per stop, and a route with a few targets before a challenging zone would arrive seconds late
at the zone entry where son and fathers must meet. With the compensated speeds, a vehicle that
accelerates as modelled reproduces every planned arrival time.
"""

from __future__ import annotations

import math
from collections.abc import Iterator

__all__ = [
    "capped_leg_time",
    "capped_speed_for_time",
    "corner_speed",
    "leg_time",
    "solve_leg",
    "speed_for_time",
]


def corner_speed(theta: float, radius: float, accel: float) -> float:
    """Speed (m/s) at which a turn by ``theta`` radians fits in the acceptance radius.

    Turning by ``theta`` at speed ``v`` changes the velocity by ``2 v sin(theta / 2)``; at the
    acceleration ``accel`` that takes a path of about ``2 v**2 sin(theta / 2) / accel``, which
    must fit in the ``2 radius`` around the waypoint: ``v = sqrt(accel radius / sin(theta / 2))``.
    ``inf`` for a straight continuation, 0 for a reversal or a zero radius.
    """
    half = math.sin(0.5 * min(max(theta, 0.0), math.pi))
    if half < 1e-6:
        return math.inf
    if theta >= math.pi * 0.999 or radius <= 0.0:
        return 0.0
    return math.sqrt(accel * radius / half) if math.isfinite(accel) else math.inf


def _end_cap(stop: bool, end_speed: float | None) -> float:
    if end_speed is not None:
        return max(0.0, float(end_speed))
    return 0.0 if stop else math.inf


def leg_time(
    length: float,
    entry_speed: float,
    speed: float,
    accel: float,
    stop: bool = False,
    end_speed: float | None = None,
) -> tuple[float, float]:
    """Time (s) to fly a straight leg under the speed model, and the speed (m/s) at its end.

    Parameters
    ----------
    length : float
        Leg length, metres (> 0).
    entry_speed : float
        Speed at the start of the leg, m/s (0 after a stop).
    speed : float
        Commanded speed for the leg, m/s (> 0).
    accel : float
        Acceleration and braking magnitude, m/s^2; ``inf`` for instant speed changes.
    stop : bool
        Whether the vehicle comes to rest at the end of the leg (``end_speed = 0``).
    end_speed : float or None
        Largest speed at the end of the leg, m/s (overrides ``stop``; None: 0 if ``stop``,
        else no limit).
    """
    return capped_leg_time(length, entry_speed, speed, accel, _end_cap(stop, end_speed))


def capped_leg_time(d: float, u: float, v: float, a: float, e: float) -> tuple[float, float]:
    """:func:`leg_time` with the end cap ``e`` (m/s, >= 0, ``inf`` for none) given directly.

    Plain floats in, plain floats out: this is the inner loop of the exporter's timing.
    """
    if math.isinf(a):
        return d / v, min(v, e)
    vv = v * v
    d_change = abs(vv - u * u) / (2.0 * a)
    d_brake = (vv - e * e) / (2.0 * a) if v > e else 0.0
    if d_change + d_brake <= d:
        t = abs(v - u) / a + (d - d_change - d_brake) / v + ((v - e) / a if v > e else 0.0)
        return t, (v if v < e else e)
    if v > u:
        reach = math.sqrt(u * u + 2.0 * a * d)  # accelerating all the way
        if reach <= e:
            return (reach - u) / a, reach
        if 2.0 * a * d + e * e >= u * u:
            # Triangular: speed up to a peak below the command, then brake to the end cap.
            peak = math.sqrt(0.5 * (2.0 * a * d + u * u + e * e))
            return (peak - u) / a + (peak - e) / a, e
    # Braking all the way (from above the command, or from above the end cap).
    low = v if v < e else e
    floor = low if u > low else u
    w = math.sqrt(max(u * u - 2.0 * a * d, floor * floor))
    return (u - w) / a, w


def speed_for_time(
    length: float,
    duration: float,
    entry_speed: float,
    accel: float,
    stop: bool = False,
    end_speed: float | None = None,
) -> float:
    """The commanded speed (m/s) that makes :func:`leg_time` equal ``duration``.

    Solves the model in closed form (a quadratic or a linear equation in the speed on each side
    of the entry speed and of the end cap; for a leg too short for the speed profile to
    complete, the speed it reaches). When no commanded speed gives the planned time, returns
    ``length / duration``, the mean speed.
    """
    return capped_speed_for_time(length, duration, entry_speed, accel, _end_cap(stop, end_speed))


def capped_speed_for_time(d: float, tt: float, u: float, a: float, e: float) -> float:
    """:func:`speed_for_time` with the end cap ``e`` (m/s, >= 0, ``inf`` for none) given directly.

    The candidate speeds are tried in a fixed order (the likely shapes first) and the first
    one whose modelled time is within 1e-9 relative of ``tt`` wins; otherwise the closest one
    within 1e-6 relative, otherwise the mean speed ``d / tt``.
    """
    return solve_leg(d, tt, u, a, e)[0]


def solve_leg(
    d: float, tt: float, u: float, a: float, e: float
) -> tuple[float, tuple[float, float] | None]:
    """:func:`capped_speed_for_time` and the :func:`capped_leg_time` of the speed it returns
    (None when that is the mean-speed fallback, whose time was not modelled)."""
    mean = d / tt
    if math.isinf(a) or a <= 0.0:
        return mean, None
    finite = e != math.inf
    best = mean
    best_tw: tuple[float, float] | None = None
    err = math.inf
    scale = tt if tt > 1.0 else 1.0
    enough = 1e-9 * scale
    # capped_leg_time(d, u, v, a, e) of each candidate v, written out with what does not
    # depend on v computed once (the same operations on the same values: the same results).
    two_a = 2.0 * a
    uu = u * u
    ee = e * e
    tad = two_a * d
    peaks = tad + ee >= uu
    # The likely shapes first: most legs stop at the first or second candidate, so the
    # candidates are made one at a time, as they are tried.
    for v in _candidates(d, tt, u, a, e, finite):
        if not (0.0 < v < math.inf):
            continue
        vv = v * v
        d_change = abs(vv - uu) / two_a
        d_brake = (vv - ee) / two_a if v > e else 0.0
        if d_change + d_brake <= d:
            t = abs(v - u) / a + (d - d_change - d_brake) / v + ((v - e) / a if v > e else 0.0)
            w = v if v < e else e
        else:
            braking = True
            if v > u:
                reach = math.sqrt(uu + tad)  # accelerating all the way
                if reach <= e:
                    t, w, braking = (reach - u) / a, reach, False
                elif peaks:
                    # Triangular: speed up to a peak below the command, then brake to the cap.
                    peak = math.sqrt(0.5 * (tad + uu + ee))
                    t, w, braking = (peak - u) / a + (peak - e) / a, e, False
            if braking:
                # Braking all the way (from above the command, or from above the end cap).
                low = v if v < e else e
                floor = low if u > low else u
                w = math.sqrt(max(uu - tad, floor * floor))
                t = (u - w) / a
        gap = abs(t - tt)
        if gap < err:
            best, best_tw, err = v, (t, w), gap
            if err <= enough:
                return best, best_tw
    if err > 1e-6 * scale:
        return mean, None
    return best, best_tw


def _candidates(d: float, tt: float, u: float, a: float, e: float, finite: bool) -> Iterator[float]:
    """The commanded speeds :func:`solve_leg` tries, in its order (roots may be invalid)."""
    uu = u * u
    ad = a * d
    at = a * tt
    # Braking to e after slowing from u to v < u: linear, T = (u - e)/a + (d - (u^2 -
    # e^2) / (2a)) / v.
    if finite:
        den = tt - (u - e) / a
        if den > 0.0:
            yield (d - (uu - e * e) / (2.0 * a)) / den
    # Quadratics v^2 + qb v + qc = 0, one per shape of the profile (every root is checked):
    # no braking, v >= u: v^2 - 2 (u + aT) v + (u^2 + 2 a d) = 0;
    # no braking, v < u:  v^2 + 2 (aT - u) v + (u^2 - 2 a d) = 0;
    # braking to e, v >= u: v^2 - (u + e + aT) v + (a d + (u^2 + e^2) / 2) = 0.
    # (Unrolled: this runs for every leg of every UAV.)
    qb, qc = -2.0 * (u + at), uu + 2.0 * ad
    disc = qb * qb - 4.0 * qc
    if disc >= 0.0:
        root = math.sqrt(disc)
        yield 0.5 * (-qb - root)
        yield 0.5 * (-qb + root)
    qb, qc = 2.0 * (at - u), uu - 2.0 * ad
    disc = qb * qb - 4.0 * qc
    if disc >= 0.0:
        root = math.sqrt(disc)
        yield 0.5 * (-qb - root)
        yield 0.5 * (-qb + root)
    if finite:
        qb, qc = -(u + e + at), ad + 0.5 * (uu + e * e)
        disc = qb * qb - 4.0 * qc
        if disc >= 0.0:
            root = math.sqrt(disc)
            yield 0.5 * (-qb - root)
            yield 0.5 * (-qb + root)
    # Legs too short for the profile to complete: the time no longer depends on the command
    # beyond the speed actually reached, which is then the natural command.
    yield math.sqrt(uu + 2.0 * ad)
    yield math.sqrt(max(uu - 2.0 * ad, 0.0))
    if finite:
        yield math.sqrt(max(0.5 * (2.0 * ad + uu + e * e), 0.0))
