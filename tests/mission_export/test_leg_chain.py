"""The leg recursion of the timing (mission_export.leg_chain) against its plain scalar form."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from mission_export.leg_chain import LegChain, corner_speeds, sequential
from mission_export.speed_model import _candidates, capped_leg_time, corner_speed, solve_leg


def _reference(c: LegChain) -> tuple[list[float], list[float]]:
    """The recursion leg by leg with the scalar speed model, as the timing first ran it."""
    n = len(c.arr)
    speed, pred = [0.0] * n, [0.0] * n
    clock, w = float(c.dep[0]), 0.0
    for k in range(1, n):
        rk = float(c.r[k])
        if c.stop[k]:
            cap_end = 0.0
        else:
            cc = corner_speed(float(c.theta[k]), rk, c.accel)
            cap_end = math.sqrt(cc * cc + 2.0 * c.accel * rk) if math.isfinite(cc) else math.inf
        u = 0.0 if c.stop[k - 1] else w * max(float(c.cos[k - 1]), 0.0)
        aim = max(float(c.arr[k]) - float(c.ld[k]) - clock, 0.5 * float(c.dur[k]))
        if c.length[k] <= 0.0:
            speed[k], t, w = (speed[k - 1] or 1.0), 0.0, u
        else:
            e = max(0.0, cap_end)
            d = float(c.dist[k])
            v, tw = solve_leg(d, aim, u, c.accel, e)
            speed[k] = min(v, float(c.caps[k]))
            if tw is None or speed[k] != v:
                tw = capped_leg_time(d, u, speed[k], c.accel, e)
            t, w = tw
        pred[k] = clock + t + float(c.ld[k])
        if not math.isnan(c.release[k]):
            clock = max(pred[k], float(c.release[k])) + float(c.residual[k])
        elif c.stop[k]:
            clock = pred[k] + float(c.dep[k]) - float(c.arr[k])
        else:
            clock = pred[k] - float(c.ld[k])
    return speed, pred


def _chain(rng: np.random.Generator, n: int, accel: float) -> LegChain:
    """A random route: stops, holds, corners, zero-length legs, tight and loose leg times
    (so that the model runs late and catches up), speed caps and NAV_DELAYs."""
    stop = rng.random(n) < 0.25
    stop[[0, 1, n - 1]] = True
    length = rng.uniform(0.5, 60.0, n) * (rng.random(n) > 0.03)
    length[0] = 0.0
    hold = np.where(stop, rng.choice([0.0, 1.0, 2.5], n), 0.0)
    speed = rng.uniform(0.5, 9.0, n) * rng.choice([1.0, 3.0], n, p=[0.85, 0.15])
    leg_t = np.maximum(length / speed, 0.2)
    arr = np.cumsum(leg_t + np.r_[0.0, hold[:-1]])
    dep = arr + hold
    theta = rng.uniform(0.0, math.pi, n) * (rng.random(n) > 0.1)
    theta[rng.random(n) < 0.03] = math.pi
    r = np.where(stop, 0.0, rng.uniform(0.0, 4.0, n))
    ld = np.where(stop, 0.0, np.minimum(rng.uniform(0.0, 0.6, n), 0.4 * leg_t))
    cos = np.cos(theta)
    start = dep - ld
    dur = np.r_[0.0, (arr[1:] - ld[1:]) - start[:-1]]
    dist = np.maximum(np.r_[0.0, length[1:] + r[:-1] * cos[:-1] - r[1:]], 0.25 * length)
    caps = rng.choice([4.0, 10.0, 20.0], n)
    release = np.full(n, np.nan)
    delayed = np.flatnonzero(stop[2:-1]) + 2
    if len(delayed):
        pick = rng.choice(delayed, size=min(2, len(delayed)), replace=False)
        release[pick] = arr[pick] + rng.uniform(-1.0, 3.0, len(pick))
    residual = np.where(np.isnan(release), 0.0, rng.uniform(0.0, 2.0, n))
    return LegChain(
        stop, arr, dep, r, ld, cos, theta, length, dist, dur, caps, release, residual, accel
    )


def _same(a: np.ndarray, b: list[float]) -> bool:
    """Equal bit for bit (NaN and the sign of zero included)."""
    return np.array_equal(a.view(np.int64), np.array(b, dtype=float).view(np.int64))


@pytest.mark.parametrize("seed", range(12))
def test_sequential_is_the_scalar_recursion(seed):
    """sequential gives the scalar recursion's speeds and times bit for bit on random routes."""
    rng = np.random.default_rng(seed)
    for accel in (0.7, 2.5, 6.0, math.inf):
        c = _chain(rng, int(rng.integers(4, 160)), accel)
        speed, pred = sequential(c)
        ref_speed, ref_pred = _reference(c)
        assert _same(speed, ref_speed)
        assert _same(pred, ref_pred)


@pytest.mark.parametrize("seed", range(6))
def test_memo_changes_nothing(seed):
    """A memo filled by a route gives, for the route changed at a few points, the scalar
    result, and solves only the legs whose inputs changed."""
    rng = np.random.default_rng(100 + seed)
    c = _chain(rng, 120, 3.0)
    memo: dict = {}
    sequential(c, memo)
    for _ in range(4):  # the same route with a few points changed, as the re-timing does
        k = rng.integers(1, len(c.arr), 3)
        r = c.r.copy()
        r[k] = np.where(c.stop[k], 0.0, 0.5 * r[k])
        ld = c.ld.copy()
        ld[k] *= 0.5
        arr = c.arr.copy()
        arr[k[0] :] += rng.uniform(0.0, 0.5)
        for changed in (replace(c, r=r, ld=ld), replace(c, arr=arr, dep=c.dep + (arr - c.arr))):
            before = len(memo)
            warm = sequential(changed, memo)
            cold = _reference(changed)
            assert _same(warm[0], cold[0])
            assert _same(warm[1], cold[1])
            assert len(memo) - before < 40  # only the legs near the changes were solved


@pytest.mark.parametrize("seed", range(3))
def test_corner_speeds_are_corner_speed(seed):
    """corner_speeds equals corner_speed per value, straight, reversed and zero radii too."""
    rng = np.random.default_rng(seed)
    theta = np.r_[rng.uniform(-0.2, math.pi + 0.2, 3000), 0.0, 1e-7, math.pi, 0.9995 * math.pi]
    radius = np.r_[rng.uniform(0.0, 5.0, 3000) * (rng.random(3000) > 0.1), 1.0, 1.0, 1.0, 2.0]
    for accel in (0.5, 3.0, math.inf):
        got = corner_speeds(theta, radius, accel)
        ref = [corner_speed(float(t), float(r), accel) for t, r in zip(theta, radius, strict=True)]
        assert _same(got, ref)


def _solve_reference(d, tt, u, a, e):
    """solve_leg's rule with capped_leg_time: the first candidate within 1e-9 relative of the
    time, else the first closest one within 1e-6, else the mean speed (unmodelled)."""
    if math.isinf(a) or a <= 0.0:
        return d / tt, None
    scale = max(tt, 1.0)
    tried = [
        (v, capped_leg_time(d, u, v, a, e))
        for v in _candidates(d, tt, u, a, e, e != math.inf)
        if 0.0 < v < math.inf
    ]
    for v, tw in tried:
        if abs(tw[0] - tt) <= 1e-9 * scale:
            return v, tw
    gaps = [abs(tw[0] - tt) for _, tw in tried]
    if not gaps or min(gaps) > 1e-6 * scale:
        return d / tt, None
    return tried[gaps.index(min(gaps))]


@pytest.mark.parametrize("seed", range(4))
def test_solve_leg_is_its_rule(seed):
    """solve_leg (the leg time written out per candidate) picks what its rule picks with
    capped_leg_time, and returns that speed's capped_leg_time, bit for bit."""
    rng = np.random.default_rng(seed)
    for _ in range(3000):
        d, u, v = rng.uniform(0.01, 60.0), rng.uniform(0.0, 9.0), rng.uniform(0.3, 12.0)
        a = float(rng.choice([rng.uniform(0.3, 6.0), 2.0, math.inf]))
        e = float(rng.choice([0.0, math.inf, rng.uniform(0.0, 9.0), u]))
        tt = capped_leg_time(d, u, v, a if math.isfinite(a) else 3.0, e)[0]
        tt *= float(rng.choice([1.0, rng.uniform(0.3, 2.0)]))
        got, ref = solve_leg(d, tt, u, a, e), _solve_reference(d, tt, u, a, e)
        assert got == ref
        if got[1] is not None:
            assert got[1] == capped_leg_time(d, u, got[0], a, e)
