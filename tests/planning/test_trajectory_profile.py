"""Speed profiles for re-timing: S-curve ramps, caps, turning zones, knots that reproduce them."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from gcsplan.planning.minsnap import peak_norms, solve_min_snap
from gcsplan.planning.retime import required_time
from gcsplan.planning.speed_profile import (
    RAMP_MEAN,
    corner_limits,
    place_knots,
    profile,
)

SEEDS = range(20)


def _integrate_s_curve(u0: float, u1: float, duration: float, n: int = 200001):
    """Brute-force S-curve: smoothstep rise over T/4, hold, smoothstep fall; returns v, s, a."""
    t = np.linspace(0.0, duration, n)
    t1 = duration / 4
    a_r = (u1 - u0) / (RAMP_MEAN * duration)
    x = np.clip(t / t1, 0, 1)
    y = np.clip((duration - t) / t1, 0, 1)
    a = a_r * np.minimum(3 * x**2 - 2 * x**3, 3 * y**2 - 2 * y**3)
    dt = t[1] - t[0]
    v = u0 + np.concatenate([[0.0], np.cumsum(0.5 * (a[1:] + a[:-1]) * dt)])
    s = np.concatenate([[0.0], np.cumsum(0.5 * (v[1:] + v[:-1]) * dt)])
    return t, v, s, a


@pytest.mark.parametrize(
    ("u0", "u1", "duration"), [(0.0, 5.0, 3.0), (7.0, 1.0, 2.0), (2, 2.5, 0.4)]
)
def test_s_curve_ramp_covers_the_mean_speed_distance(u0, u1, duration) -> None:
    """An S-curve ramp ends at u1, covers (u0 + u1) T / 2 and peaks at |u1 - u0| / (0.75 T)."""
    _, v, s, a = _integrate_s_curve(u0, u1, duration)
    assert v[-1] == pytest.approx(u1, abs=1e-6)
    assert s[-1] == pytest.approx(0.5 * (u0 + u1) * duration, rel=1e-6)
    assert np.abs(a).max() == pytest.approx(abs(u1 - u0) / (RAMP_MEAN * duration), rel=1e-6)


@pytest.mark.parametrize("seed", SEEDS)
def test_profile_respects_caps_and_stops(seed: int) -> None:
    """Knot speeds within caps, zero at stops, leg speeds within caps, distances add up."""
    rng = np.random.default_rng(seed)
    n = int(rng.integers(1, 9))
    length = rng.uniform(0.5, 80, n)
    caps = rng.uniform(2, 10, n)
    knot_caps = np.minimum(np.r_[caps, caps[-1]], np.r_[caps[0], caps]) * rng.uniform(0, 1, n + 1)
    knot_caps[[0, -1]] = 0.0
    accel = rng.uniform(0.5, 3)
    prof = profile(length, caps, knot_caps, accel)
    assert np.all(prof.speed <= knot_caps + 1e-12)
    assert prof.speed[0] == 0 and prof.speed[-1] == 0
    assert np.all(prof.cruise <= caps + 1e-12)
    total = prof.d_in + prof.d_cruise + prof.d_out + prof.zone[:-1] + prof.zone[1:]
    assert np.allclose(total, length, rtol=1e-9, atol=1e-9)
    # Every speed change is reachable at the ramp acceleration: v^2 changes by <= 2 a d.
    assert np.all(np.abs(prof.cruise**2 - prof.speed[:-1] ** 2) <= 2 * accel * prof.d_in + 1e-9)
    assert np.all(np.abs(prof.cruise**2 - prof.speed[1:] ** 2) <= 2 * accel * prof.d_out + 1e-9)


def test_rest_to_rest_leg_is_the_trapezoid() -> None:
    """A long rest-to-rest leg: ramp up, cruise at the cap, ramp down; time L/v + v/a."""
    prof = profile([100.0], [5.0], [0.0, 0.0], 2.0)
    assert prof.cruise[0] == 5.0
    assert prof.duration == pytest.approx(100 / 5 + 5 / 2.0)
    assert required_time([[0, 0, 0], [100, 0, 0]], [True, True], [5.0], 2.0 / RAMP_MEAN) == (
        pytest.approx(100 / 5 + 5 / 2.0)
    )


def test_corner_speed_falls_with_the_turn() -> None:
    """Sharper turns and shorter legs get lower corner caps; straight knots keep the leg cap."""
    caps = np.array([8.0, 8.0])
    rest = np.array([True, False, True])
    speeds = []
    for angle in (0.0, 30.0, 90.0, 150.0):
        a = np.radians(angle)
        pts = np.array([[0, 0, 0], [10, 0, 0], [10 + 10 * np.cos(a), 10 * np.sin(a), 0.0]])
        u, turn = corner_limits(pts, rest, caps, 3.0)
        speeds.append(u[1])
        assert (turn[1] == 0) == (angle == 0.0)
    assert speeds[0] == 8.0
    assert all(a > b for a, b in itertools.pairwise(speeds))
    short = np.array([[0, 0, 0], [4, 0, 0], [4, 4, 0.0]])  # the 90-degree turn, shorter legs
    assert corner_limits(short, rest, caps, 3.0)[0][1] < speeds[2]


@pytest.mark.parametrize("seed", SEEDS)
def test_placed_knots_reproduce_a_straight_profile(seed: int) -> None:
    """Knots placed on a straight rest-to-rest line give a polynomial within the design limits."""
    rng = np.random.default_rng(seed)
    length = float(rng.uniform(5, 200))
    v_cap, a_peak = float(rng.uniform(2, 10)), float(rng.uniform(0.5, 3))
    points = np.array([[0.0, 0.0, 0.0], [length, 0.0, 0.0]])
    prof = profile([length], [v_cap], [0.0, 0.0], RAMP_MEAN * a_peak)
    slack = float(rng.uniform(1.0, 2.0))
    kp = place_knots(points, prof, prof.duration * slack, 1.0, 0.2)
    assert kp.sigma == pytest.approx(1 / slack)
    times = [0.0] + [k[2] for k in kp.inserted] + [kp.knot_times[-1]]
    pos = np.vstack([points[0]] + [k[1] for k in kp.inserted] + [points[1]])
    deriv = np.zeros((len(times), 3, 3))
    for j, k in enumerate(kp.inserted, start=1):
        deriv[j, 0], deriv[j, 1] = k[3], k[4]
    coef = solve_min_snap(np.diff(times), pos, np.ones(len(times), bool), deriv)
    v, _ = peak_norms(coef, np.diff(times), 1)
    a, _ = peak_norms(coef, np.diff(times), 2)
    assert v.max() <= v_cap * kp.sigma * (1 + 1e-9)
    assert a.max() <= a_peak * kp.sigma**2 * (1 + 1e-6)
    assert np.abs(coef[1:]).max() <= 1e-9 * length  # it stays on the line
