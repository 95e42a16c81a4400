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

import numpy as np
from numpy.typing import NDArray

from .knots import Knot, Vec3, knot_arrays
from .model import Waypoint
from .speed_profile import RAMP_MEAN, KnotPlan, Profile, corner_limits, place_knots, profile

__all__ = [
    "MIN_LEG_TIME",
    "Design",
    "IntervalPlan",
    "build_interval",
    "plan_interval",
    "straight_through",
    "tighten",
]

FloatArray = NDArray[np.float64]

MIN_LEG_TIME = 0.2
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
    profile's duration at the design, ``sigma = need / have`` (> 1: too short,
    unless ``open_end``).
    """

    first: int
    last: int
    open_end: bool
    design: Design
    sub: tuple[Knot, ...]
    prof: Profile
    knots: KnotPlan
    have: float
    need: float
    fixed_start: float | None = None
    fixed_end: float | None = None
    top_start: float = 0.0
    """Fastest speed (m/s) the interval can have at its first knot (before any filling)."""
    top_end: float = 0.0
    """Fastest speed (m/s) the interval can have at its last knot."""

    @property
    def sigma(self) -> float:
        """Stretch of the profile (speeds scale by it, accelerations by its square)."""
        return self.knots.sigma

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
) -> IntervalPlan:
    """The speed profile of knots ``first..last`` at ``design``, filling the interval's time.

    Without ``start_speed`` / ``end_speed`` the fastest profile is stretched
    uniformly. With them (m/s), the interval must start / end at exactly that
    speed, and the time is filled by lowering the cruise speeds instead, so that
    two neighbouring intervals can meet at a common speed. ``sigma > 1`` flags a
    profile that does not fit (or cannot meet a given end speed).
    """
    keep = [first, *(i for i in range(first + 1, last) if knots[i].origin != "ramp"), last]
    sub = tuple(knots[i] for i in keep)
    p, arr, dep = knot_arrays(sub)
    hold = dep - arr
    caps = np.array([k.leg_limit for k in sub[:-1]]) * design.speed
    peak_acc = design.accel * max_acceleration
    # Turn angles at the interval's ends involve the legs just outside it.
    lo = [knots[first - 1]] if first > 0 else []
    hi = [knots[last + 1]] if last + 1 < len(knots) else []
    ext = [*lo, *sub, *hi]
    pe = np.array([k.waypoint.enu for k in ext], dtype=float)
    ce = np.array([k.leg_limit for k in ext[:-1]]) * design.speed
    re = np.array([k.rest for k in ext])
    knot_caps, turn = corner_limits(pe, re, ce, peak_acc * design.corner)
    cut = slice(len(lo), len(lo) + len(sub))
    knot_caps, turn = knot_caps[cut].copy(), turn[cut]
    length = np.linalg.norm(np.diff(p, axis=0), axis=1)
    acc = RAMP_MEAN * peak_acc
    have = float(arr[-1] - dep[0] - np.sum(hold[1:-1]))
    exact = start_speed is not None or end_speed is not None

    def make(scale: float) -> Profile:
        kc = knot_caps * scale
        if start_speed is not None:
            kc[0] = start_speed
        if end_speed is not None:
            kc[-1] = end_speed
        return profile(length, caps * scale, kc, acc, turn)

    prof = make(1.0)
    top = (float(prof.speed[0]), float(prof.speed[-1]))
    need = float(np.sum(np.maximum(prof.leg_times, MIN_LEG_TIME)))
    reached = (start_speed is None or prof.speed[0] >= start_speed * (1 - 1e-9)) and (
        end_speed is None or prof.speed[-1] >= end_speed * (1 - 1e-9)
    )
    total = max(have, need) if open_end else have
    if total <= 0 or not reached or (exact and need > total):
        kp = KnotPlan(
            np.zeros(len(sub)), (), float("inf") if total <= 0 or not reached else need / total
        )
        return IntervalPlan(
            first, last, open_end, design, sub, prof, kp, have, need, start_speed, end_speed, *top
        )
    if exact and need < total:
        prof = _fill(make, total)
        if abs(_duration(prof) - total) > 1e-6 * total:  # cannot slow down that much
            kp = KnotPlan(np.zeros(len(sub)), (), float("inf"))
            return IntervalPlan(
                first,
                last,
                open_end,
                design,
                sub,
                prof,
                kp,
                have,
                need,
                start_speed,
                end_speed,
                *top,
            )
    kp = place_knots(p, prof, total, min_cruise, MIN_LEG_TIME)
    return IntervalPlan(
        first, last, open_end, design, sub, prof, kp, have, need, start_speed, end_speed, *top
    )


def _fill(make: Callable[[float], Profile], total: float) -> Profile:
    """The profile whose cruise speeds are scaled down just enough to last ``total`` s."""
    lo, hi = 1e-3, 1.0  # log-bisection on the speed scale; duration falls as it grows
    best = make(hi)
    if _duration(make(lo)) < total:
        return make(lo)  # cannot slow down enough this way (the caller checks)
    for _ in range(40):
        mid = math.sqrt(lo * hi)
        prof = make(mid)
        if _duration(prof) > total:
            lo = mid
        else:
            hi, best = mid, prof
        if hi / lo < 1 + 1e-6:
            break
    return best


def _duration(prof: Profile) -> float:
    return float(np.sum(np.maximum(prof.leg_times, MIN_LEG_TIME)))


def _vec(v: FloatArray) -> Vec3:
    return (float(v[0]), float(v[1]), float(v[2]))


def build_interval(
    plan: IntervalPlan, start_velocity: Vec3 | None = None, end_velocity: Vec3 | None = None
) -> list[Knot]:
    """The re-timed knots ``first..last``: plan knots with new times, and cruise knots.

    Synchronisation knots at the ends keep their exact times; ``start_velocity``
    and ``end_velocity`` (m/s) are prescribed at the ends when given.
    """
    sub = plan.sub
    kp = plan.knots
    _, arr, dep = knot_arrays(sub)
    hold = dep - arr
    h_incl = np.concatenate([[0.0], np.cumsum(hold[1:])])  # holds of knots 1..j
    t0 = float(dep[0])
    # The ends' prescribed speeds hold for this pass only: set (or clear) them anew.
    first = sub[0] if sub[0].rest else replace(sub[0], velocity=start_velocity, acceleration=None)
    out = [first]
    inserted: dict[int, list[tuple[FloatArray, float, FloatArray, FloatArray]]] = {}
    for leg, pos, t, vel, acc in kp.inserted:
        inserted.setdefault(leg, []).append((pos, t, vel, acc))
    last = len(sub) - 1
    for j in range(1, last + 1):
        k = sub[j - 1]
        for pos, t, vel, acc in inserted.get(j - 1, []):
            when = t0 + t + float(h_incl[j - 1])
            w = Waypoint("vertex", _vec(pos), when, when, zone=k.leg_zone)
            out.append(Knot(w, False, False, k.leg_limit, k.leg_zone, _vec(vel), "ramp", _vec(acc)))
        kj = sub[j]
        if j == last and not plan.open_end:
            out.append(kj if kj.rest else replace(kj, velocity=end_velocity, acceleration=None))
            continue
        arrival = t0 + float(kp.knot_times[j]) + float(h_incl[j - 1])
        w = replace(kj.waypoint, arrival=arrival, departure=arrival + float(hold[j]))
        kj = replace(kj, waypoint=w)
        if kj.velocity is not None and not kj.rest and j < last:
            # A pinned collision vertex keeps its straight leg and takes the profile's speed.
            d = np.subtract(sub[j + 1].waypoint.enu, sub[j - 1].waypoint.enu)
            d = d / max(float(np.linalg.norm(d)), 1e-12)
            kj = replace(kj, velocity=_vec(d * float(plan.prof.speed[j]) * kp.sigma))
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
    return d_out / n_out  # type: ignore[no-any-return]
