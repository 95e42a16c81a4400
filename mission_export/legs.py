"""Straight legs from a polynomial trajectory, and how long an autopilot takes to fly them.

Two pure pieces of maths behind :mod:`mission_export.sampling`:

- :func:`split_chords` places pass-through points on a trajectory so that every straight chord
  between consecutive points stays within a tolerance of the polynomial;
- :func:`leg_time` and :func:`speed_for_time` are the speed model of a multicopter flying straight
  legs in a mission: at the start of each leg it changes from the speed it has to the newly
  commanded one at a constant acceleration (a DO_CHANGE_SPEED takes effect when the waypoint
  before it is reached), cruises, and if it must stop at the end of the leg (a hold, a NAV_DELAY,
  the end of a takeoff or before a landing) brakes to rest at the same acceleration.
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

import numpy as np
from numpy.typing import NDArray

from gcsplan.planning.model import Trajectory

__all__ = ["leg_time", "sample_spacing", "speed_for_time", "split_chords"]

FloatArray = NDArray[np.float64]


def sample_spacing(tolerance: float) -> float:
    """Largest distance (m) between the trajectory samples used to check a chord.

    With samples this close, a chord that is within ``tolerance - spacing/2`` of every sample is
    within ``tolerance`` of the continuous polynomial.
    """
    return min(0.25, tolerance / 8.0)


def _segment_distances(points: FloatArray, a: FloatArray, b: FloatArray) -> FloatArray:
    """Distance of each point to the segment from ``a`` to ``b`` (all ENU metres)."""
    ab = b - a
    den = float(ab @ ab)
    if den <= 0.0:
        return np.linalg.norm(points - a, axis=1)
    s = np.clip((points - a) @ ab / den, 0.0, 1.0)
    return np.linalg.norm(points - (a + s[:, None] * ab), axis=1)


def split_chords(
    trajectory: Trajectory, t0: float, t1: float, tolerance: float, speed_bound: float
) -> FloatArray:
    """Times in ``[t0, t1]`` (both included) whose chords follow the trajectory within tolerance.

    Parameters
    ----------
    trajectory : Trajectory
        The planned trajectory (ENU metres, seconds from mission start).
    t0, t1 : float
        The time span of one leg between two points that must be kept (seconds).
    tolerance : float
        Largest distance (m) between a chord and the polynomial.
    speed_bound : float
        An upper bound of the speed on ``[t0, t1]`` (m/s), used to choose the sample step.

    Returns
    -------
    numpy.ndarray
        Increasing times, first ``t0`` and last ``t1``.

    Notes
    -----
    The trajectory is sampled so that consecutive samples are at most
    :func:`sample_spacing` apart; chords are split Douglas-Peucker style at the sample farthest
    from the chord until every sample is within ``tolerance - spacing/2``. Because each chord's
    ends lie on the trajectory, the trajectory's projection onto the chord covers the whole
    chord, so the bound also holds from every chord point to the trajectory: the two-way
    (Hausdorff) distance is at most ``tolerance``.
    """
    if not t1 > t0:
        return np.array([t0, t1])
    spacing = sample_spacing(tolerance)
    n = max(2, math.ceil((t1 - t0) * max(speed_bound, 1e-3) / spacing) + 1)
    t = np.linspace(t0, t1, n)
    p = trajectory.evaluate(t)
    # The bound on speed may be loose or wrong: measure the real spacing and refine once.
    gap = float(np.max(np.linalg.norm(np.diff(p, axis=0), axis=1))) if n > 1 else 0.0
    if gap > spacing:
        n = math.ceil((n - 1) * gap / spacing) + 1
        t = np.linspace(t0, t1, n)
        p = trajectory.evaluate(t)
        gap = float(np.max(np.linalg.norm(np.diff(p, axis=0), axis=1)))
    limit = tolerance - 0.5 * gap
    keep = [0, n - 1]
    stack = [(0, n - 1)]
    while stack:
        i, j = stack.pop()
        if j - i < 2:
            continue
        d = _segment_distances(p[i + 1 : j], p[i], p[j])
        k = int(np.argmax(d))
        if d[k] > limit:
            m = i + 1 + k
            keep.append(m)
            stack.append((i, m))
            stack.append((m, j))
    return t[np.sort(np.asarray(keep))]


def leg_time(
    length: float, entry_speed: float, speed: float, accel: float, stop: bool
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
        Whether the vehicle comes to rest at the end of the leg.
    """
    u, v, d, a = entry_speed, speed, length, accel
    if math.isinf(a):
        return d / v, (0.0 if stop else v)
    d_change = abs(v * v - u * u) / (2.0 * a)
    d_brake = v * v / (2.0 * a) if stop else 0.0
    if d_change + d_brake <= d:
        t = abs(v - u) / a + (d - d_change - d_brake) / v + (v / a if stop else 0.0)
        return t, (0.0 if stop else v)
    if not stop:
        # The commanded speed is not reached within the leg.
        w = math.sqrt(u * u + 2.0 * a * d) if v > u else math.sqrt(max(u * u - 2.0 * a * d, 0.0))
        return abs(w - u) / a, w
    if 2.0 * a * d >= u * u:
        # Triangular profile: speed up (or not) to a peak below the command, then brake to rest.
        peak = math.sqrt(0.5 * (2.0 * a * d + u * u))
        return (peak - u) / a + peak / a, 0.0
    # Too fast to stop within the leg: it brakes all the way and overshoots the end.
    w = math.sqrt(u * u - 2.0 * a * d)
    return (u - w) / a, w


def speed_for_time(
    length: float, duration: float, entry_speed: float, accel: float, stop: bool
) -> float:
    """The commanded speed (m/s) that makes :func:`leg_time` equal ``duration``.

    Solves the model in closed form (a quadratic in the speed on each side of the entry speed;
    for a leg too short for the speed profile to complete, the speed it reaches). When no
    commanded speed gives the planned time, returns ``length / duration``, the mean speed.
    """
    d, tt, u, a = length, duration, entry_speed, accel
    mean = d / tt
    if math.isinf(a) or a <= 0.0:
        return mean
    k = 1.0 if stop else 0.0
    candidates: list[float] = []
    # Branch v >= u: (1+k) v^2 - 2 (u + aT) v + (u^2 + 2 a d) = 0.
    qa, qb, qc = 1.0 + k, -2.0 * (u + a * tt), u * u + 2.0 * a * d
    disc = qb * qb - 4.0 * qa * qc
    if disc >= 0.0:
        v = (-qb - math.sqrt(disc)) / (2.0 * qa)
        if v >= u and v > 0.0:
            candidates.append(v)
    # Branch v < u: (k-1) v^2 + 2 (u - aT) v + (2 a d - u^2) = 0.
    qa, qb, qc = k - 1.0, 2.0 * (u - a * tt), 2.0 * a * d - u * u
    if qa == 0.0:
        if qb != 0.0:
            candidates.append(-qc / qb)
    else:
        disc = qb * qb - 4.0 * qa * qc
        if disc >= 0.0:
            root = math.sqrt(disc)
            candidates.extend(((-qb + root) / (2.0 * qa), (-qb - root) / (2.0 * qa)))
    # Legs too short for the profile to complete: the time no longer depends on the command
    # beyond the speed actually reached, which is then the natural command.
    if stop:
        candidates.append(math.sqrt(max(0.5 * (2.0 * a * d + u * u), 0.0)))
    else:
        candidates.append(math.sqrt(u * u + 2.0 * a * d))
        candidates.append(math.sqrt(max(u * u - 2.0 * a * d, 0.0)))
    best = mean
    err = math.inf
    for v in candidates:
        if not (0.0 < v < math.inf):
            continue
        t, _ = leg_time(d, u, v, a, stop)
        if abs(t - tt) < err:
            best, err = v, abs(t - tt)
    if err > 1e-6 * max(tt, 1.0):
        return mean
    return best
