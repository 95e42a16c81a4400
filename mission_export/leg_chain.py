"""The recursion of :func:`mission_export.timing.leg_speeds` over a route's legs.

Each leg's commanded speed, modelled time and end speed depend on the legs before it only
through its *entry state*: the speed the vehicle has when the leg starts (the previous leg's end
speed, through the corner) and the model's clock (where the vehicle is in time). The recursion
is sequential and runs on plain floats (numpy scalars are several times slower here); what does
not depend on the entry state is computed for all points at once first.

A leg's solution is a pure function of its length, aim, entry speed, end cap and speed cap, and
a change to one point of a route (a smaller acceptance radius, a re-timed approach) changes the
entry states of only a few legs after it: the model aims every leg at the plan's time again, so
a difference dies out within a few legs, bit for bit. :class:`LegMemo` keeps the solutions of
one UAV's legs, so that re-timing the same route solves only the legs whose inputs changed.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from .speed_model import capped_leg_time, solve_leg

__all__ = ["LegChain", "LegMemo", "corner_speeds", "end_caps", "sequential"]

Array = NDArray[np.float64]

LegMemo = dict[tuple[float, float, float, float, float], tuple[float, float, float]]
"""Solved legs of one UAV: (length, aim, entry speed, end cap, speed cap) -> (commanded speed,
modelled time, end speed); one mapping per UAV and acceleration."""


@dataclass(frozen=True)
class LegChain:
    """The per-point inputs of the recursion (index 0 is the start; leg ``k`` ends at point
    ``k``). Times in seconds, lengths in metres, speeds in m/s, angles in radians.

    ``stop`` whether the vehicle rests at the point, ``arr``/``dep`` its planned times,
    ``r`` its acceptance radius, ``ld`` its switch lead (both 0 at stops), ``cos``/``theta``
    the turn there, ``length`` the leg's chord, ``dist`` the length flown from switch to switch,
    ``dur`` the planned duration, ``caps`` the commanded-speed cap; ``release`` the NAV_DELAY
    release time (NaN where there is none) and ``residual`` the hold after it; ``accel`` the
    model's acceleration (m/s^2).
    """

    stop: NDArray[np.bool_]
    arr: Array
    dep: Array
    r: Array
    ld: Array
    cos: Array
    theta: Array
    length: Array
    dist: Array
    dur: Array
    caps: Array
    release: Array
    residual: Array
    accel: float


def corner_speeds(theta: Array, radius: Array, accel: float) -> Array:
    """:func:`~mission_export.speed_model.corner_speed` of every (turn, radius) pair (m/s), bit
    for bit: the same operations in the same order, Python's ``min``/``max`` as ``np.where`` on
    the same comparison, and ``math.sin`` per value (numpy's may round differently)."""
    low = np.where(0.0 > theta, 0.0, theta)  # min(max(theta, 0.0), pi)
    clipped = np.where(math.pi < low, math.pi, low)
    half = np.fromiter(map(math.sin, (0.5 * clipped).tolist()), float, len(clipped))
    if math.isfinite(accel):
        with np.errstate(divide="ignore", invalid="ignore"):
            turn = np.sqrt(accel * radius / half)
    else:
        turn = np.full(len(half), math.inf)
    out = np.where((theta >= math.pi * 0.999) | (radius <= 0.0), 0.0, turn)
    return np.where(half < 1e-6, math.inf, out)


def end_caps(c: LegChain) -> Array:
    """The end cap of every leg (m/s): 0 into a stop, else the speed from which the vehicle
    brakes to the corner speed within the acceptance radius (``inf`` on a straight line)."""
    cap = corner_speeds(c.theta, c.r, c.accel)
    with np.errstate(invalid="ignore", over="ignore"):
        through = np.where(np.isfinite(cap), np.sqrt(cap * cap + 2.0 * c.accel * c.r), math.inf)
    cap_end = np.where(c.stop, 0.0, through)
    return np.where(cap_end > 0.0, cap_end, 0.0)  # max(0.0, cap_end)


def sequential(c: LegChain, memo: LegMemo | None = None) -> tuple[Array, Array]:
    """Commanded speed of the leg into each point (m/s) and the time the model predicts the
    vehicle there (s), leg after leg; ``memo`` (see the module docstring) is read and filled."""
    n = len(c.arr)
    accel = c.accel
    memo = {} if memo is None else memo
    speed = [0.0] * n
    pred = [0.0] * n
    stop: list[bool] = c.stop.tolist()
    end = end_caps(c).tolist()
    carry = np.where(0.0 > c.cos, 0.0, c.cos).tolist()  # max(cos, 0.0)
    aim_at = (c.arr - c.ld).tolist()
    half = (0.5 * c.dur).tolist()
    hold = c.dep.tolist(), c.arr.tolist()
    dep, arr = hold
    ld, dist, caps = c.ld.tolist(), c.dist.tolist(), c.caps.tolist()
    flown = (c.length > 0.0).tolist()
    release, residual = c.release.tolist(), c.residual.tolist()
    clock = dep[0]
    w = 0.0
    for k in range(1, n):
        u = 0.0 if stop[k - 1] else w * carry[k - 1]
        # Aim at the planned switch time from where the model is: a vehicle running late
        # (a leg it could not fly in its time) catches up on the next legs, at most twice as
        # fast as planned on each.
        aim = aim_at[k] - clock
        if half[k] > aim:
            aim = half[k]
        if not flown[k]:
            speed[k], t, w = (speed[k - 1] or 1.0), 0.0, u
        else:
            key = (dist[k], aim, u, end[k], caps[k])
            got = memo.get(key)
            if got is None:
                e = end[k]
                v, tw = solve_leg(dist[k], aim, u, accel, e)
                sp = v if not caps[k] < v else caps[k]  # min(v, cap)
                if tw is None or sp != v:  # capped (or the mean speed): model it
                    tw = capped_leg_time(dist[k], u, sp, accel, e)
                got = memo[key] = (sp, tw[0], tw[1])
            speed[k], t, w = got
        p = clock + t + ld[k]
        pred[k] = p
        rel = release[k]
        if rel == rel:  # a NAV_DELAY (NaN elsewhere)
            clock = (rel if rel > p else p) + residual[k]
        elif stop[k]:
            clock = p + dep[k] - arr[k]
        else:
            clock = p - ld[k]
    return np.array(speed), np.array(pred)
