"""Adaptive chords and the leg speed model, against brute-force and time-stepping references."""

from __future__ import annotations

import numpy as np
import pytest

from gcsplan.planning.model import Trajectory
from mission_export.legs import _chord_samples, leg_time, speed_for_time, split_chords
from mission_export.poly_bounds import acceleration_bounds


def _random_trajectory(seed: int, cubic) -> Trajectory:
    """Cubic segments through random points with random velocities (continuous position)."""
    rng = np.random.default_rng(seed)
    n = 6
    pts = np.cumsum(rng.normal(0, 15, (n + 1, 3)), axis=0)
    vel = rng.normal(0, 4, (n + 1, 3))
    times = rng.uniform(3, 12, n)
    return cubic(pts, vel, times)


def _point_segment(points, a, b):
    ab = b - a
    s = np.clip(((points - a) @ ab) / max(ab @ ab, 1e-300), 0, 1)
    return np.linalg.norm(points - (a + s[:, None] * ab), axis=1)


@pytest.mark.parametrize("seed", range(6))
@pytest.mark.parametrize("tol", [0.3, 1.0, 3.0])
def test_chords_within_tolerance_both_ways(seed, tol, cubic_trajectory):
    """Curve-to-chord and chord-to-curve distances stay within the tolerance (dense brute force)."""
    tr = _random_trajectory(seed, cubic_trajectory)
    t = split_chords(tr, 0.0, tr.end_time, tol)
    assert t[0] == 0.0 and t[-1] == tr.end_time and np.all(np.diff(t) > 0)
    p = tr.evaluate(t)
    for i in range(len(t) - 1):
        fine = tr.evaluate(np.linspace(t[i], t[i + 1], 1500))
        assert _point_segment(fine, p[i], p[i + 1]).max() <= tol + 1e-9
        chord = p[i] + np.linspace(0, 1, 100)[:, None] * (p[i + 1] - p[i])
        gaps = np.linalg.norm(chord[:, None, :] - fine[None, ::3, :], axis=2).min(axis=1)
        step = np.linalg.norm(np.diff(fine[::3], axis=0), axis=1).max()
        assert gaps.max() <= tol + step


def test_chords_are_not_wasted(make_hand_plan, cubic_trajectory):
    """A straight trajectory needs no split; a looser tolerance never needs more points."""
    line = Trajectory(
        0.0, np.array([10.0]), np.array([[[0, 1, 0, 0]], [[0, 2, 0, 0]], [[5, 0, 0, 0]]], float)
    )
    assert len(split_chords(line, 0.0, 10.0, 0.1)) == 2
    curve = _random_trajectory(3, cubic_trajectory)
    counts = [len(split_chords(curve, 0, 40, tol)) for tol in (0.25, 0.5, 1, 2, 4)]
    assert counts == sorted(counts, reverse=True) and counts[0] > counts[-1]


def _stepped(length, u, v, a, stop, dt=1e-4):
    """Time-stepping reference: accelerate toward v; once braking for the end, keep braking."""
    s, speed, t, braking = 0.0, u, 0.0, False
    while length - s > 1e-12:
        rem = length - s
        braking = braking or (stop and rem - speed * dt <= speed * speed / (2 * a))
        if braking:
            new = max(speed - a * dt, 0.0)
        elif speed < v:
            new = min(speed + a * dt, v)
        else:
            new = max(speed - a * dt, v)
        ds = 0.5 * (speed + new) * dt
        if ds >= rem:
            t += dt * rem / ds
            speed = new
            break
        s, t, speed = s + ds, t + dt, new
        if braking and speed == 0.0:
            break
    return t, speed


CASES = [
    (50.0, 0.0, 3.0, 2.5, True),
    (50.0, 0.0, 3.0, 2.5, False),
    (20.0, 4.0, 2.0, 2.0, False),
    (20.0, 4.0, 2.0, 2.0, True),
    (3.0, 0.0, 5.0, 1.0, True),  # triangular: never reaches 5 m/s
    (8.0, 1.0, 6.0, 1.0, False),  # does not reach 6 m/s within the leg
]


@pytest.mark.parametrize(("length", "u", "v", "a", "stop"), CASES)
def test_leg_time_matches_time_stepping(length, u, v, a, stop):
    """The closed-form leg time and exit speed agree with a fine time-stepping integration."""
    t, w = leg_time(length, u, v, a, stop)
    t_ref, w_ref = _stepped(length, u, v, a, stop)
    # The stepping reference can end its braking a few hundredths of a second early.
    assert t == pytest.approx(t_ref, abs=0.02)
    assert w == pytest.approx(w_ref, abs=0.02)


@pytest.mark.parametrize("seed", range(20))
def test_speed_for_time_inverts_leg_time(seed):
    """For feasible legs the commanded speed makes the modelled time equal the planned time."""
    rng = np.random.default_rng(seed)
    for _ in range(50):
        a = rng.uniform(1, 4)
        d = rng.uniform(2, 120)
        stop = bool(rng.integers(2))
        u = 0.0 if rng.random() < 0.5 else rng.uniform(0.5, 4)
        v_true = rng.uniform(0.8, 6)
        T, _ = leg_time(d, u, v_true, a, stop)
        v = speed_for_time(d, T, u, a, stop)
        t_back, _ = leg_time(d, u, v, a, stop)
        assert t_back == pytest.approx(T, abs=1e-6)
        if abs(v_true - u) * (v_true + u) / (2 * a) + (v_true**2 / (2 * a) if stop else 0) < d:
            assert v == pytest.approx(v_true, rel=1e-6)


def test_speed_model_beats_the_mean_speed():
    """Starting and ending at rest, the mean speed is late; the compensated speed is not."""
    d, T, a = 40.0, 16.0, 2.5
    late, _ = leg_time(d, 0.0, d / T, a, True)
    assert late > T + 0.4
    on_time, _ = leg_time(d, 0.0, speed_for_time(d, T, 0.0, a, True), a, True)
    assert on_time == pytest.approx(T, abs=1e-9)


def _stepped_to(length, u, v, a, end, dt=5e-4):
    """Time-stepping reference for a leg that must end no faster than ``end``: accelerate
    toward v, never above the braking envelope sqrt(end^2 + 2 a (distance to go))."""
    s, speed, t = 0.0, u, 0.0
    while length - s > 1e-12:
        rem = length - s
        cap = np.sqrt(end * end + 2 * a * max(rem - speed * dt, 0.0))
        want = min(v, cap)
        new = min(speed + a * dt, want) if speed < want else max(speed - a * dt, want)
        ds = 0.5 * (speed + new) * dt
        if ds >= rem:
            t += dt * rem / ds
            speed = new
            break
        s, t, speed = s + ds, t + dt, new
    return t, speed


@pytest.mark.parametrize("seed", range(6))
def test_leg_time_with_an_end_speed_matches_time_stepping(seed):
    """Legs that must end at a corner speed: closed form against fine time stepping."""
    rng = np.random.default_rng(seed)
    for _ in range(8):
        d, u, v = rng.uniform(1, 40), rng.uniform(0, 5), rng.uniform(0.5, 8)
        a, e = rng.uniform(1, 4), rng.uniform(0, 4)
        if u > np.sqrt(e * e + 2 * a * d):
            continue  # too fast to brake to the end speed: not a leg the exporter asks for
        t, w = leg_time(d, u, v, a, end_speed=e)
        t_ref, w_ref = _stepped_to(d, u, v, a, e)
        assert t == pytest.approx(t_ref, abs=0.02), (d, u, v, a, e)
        assert w == pytest.approx(w_ref, abs=0.02), (d, u, v, a, e)


@pytest.mark.parametrize("seed", range(10))
def test_speed_for_time_inverts_legs_with_an_end_speed(seed):
    """With an end speed too, the commanded speed found gives back the planned time."""
    rng = np.random.default_rng(seed)
    for _ in range(50):
        a, d = rng.uniform(1, 4), rng.uniform(2, 120)
        u = 0.0 if rng.random() < 0.4 else rng.uniform(0.5, 4)
        e = rng.uniform(0, 5)
        T, _ = leg_time(d, u, rng.uniform(0.8, 6), a, end_speed=e)
        v = speed_for_time(d, T, u, a, end_speed=e)
        assert leg_time(d, u, v, a, end_speed=e)[0] == pytest.approx(T, abs=1e-6)


@pytest.mark.parametrize("deg", [5, 20, 45, 90, 150])
@pytest.mark.parametrize("radius", [0.2, 1.0, 2.0])
def test_corner_speed_is_the_autopilots(deg, radius):
    """The exporter's corner speed equals the simulated autopilot's for its braking share."""
    from mission_export.autopilot.dynamics import DynamicsParams
    from mission_export.autopilot.dynamics import corner_speed as autopilot_corner
    from mission_export.legs import corner_speed

    p = DynamicsParams()
    th = np.radians(deg)
    ours = corner_speed(th, radius, p.max_accel * p.brake_fraction)
    theirs = autopilot_corner((1.0, 0.0, 0.0), (np.cos(th), np.sin(th), 0.0), radius, p)
    assert ours == pytest.approx(theirs, rel=1e-9)


@pytest.mark.parametrize("seed", range(8))
def test_acceleration_bounds_hold_and_are_tight(seed):
    """The Bernstein bound of every segment is at least its densely sampled acceleration peak
    and at most a few times it (degree 3, 5 and 7 random polynomials)."""
    rng = np.random.default_rng(seed)
    deg = (3, 5, 7)[seed % 3]
    times = rng.uniform(0.5, 15.0, 5)
    coefs = rng.normal(0, 1, (3, 5, deg + 1)) / np.maximum(times[None, :, None], 1.0) ** np.arange(
        deg + 1
    )
    tr = Trajectory(0.0, times, coefs)
    bound = acceleration_bounds(tr)
    for i, (a, b) in enumerate(zip(tr.knots[:-1], tr.knots[1:], strict=True)):
        peak = np.linalg.norm(tr.evaluate(np.linspace(a, b, 4001)[1:-1], 2), axis=1).max()
        assert peak <= bound[i] and bound[i] <= 4.0 * peak + 1e-9


def test_chord_samples_respect_the_allowance(cubic_trajectory):
    """Between consecutive chord samples the curve stays within the allowance of their segment
    (dense brute force on a random trajectory, knots included)."""
    tr = _random_trajectory(11, cubic_trajectory)
    spans = [(0.0, 7.5), (7.5, tr.end_time)]
    delta = 0.05
    t, starts, ends = _chord_samples(tr, spans, delta)
    assert t[starts[0]] == 0.0 and t[ends[-1] - 1] == tr.end_time
    assert set(tr.knots[1:-1]) <= set(t.tolist())
    p = tr.evaluate(t)
    for a, b in zip(starts, ends, strict=True):
        for i in range(a, b - 1):
            fine = tr.evaluate(np.linspace(t[i], t[i + 1], 60))
            assert _point_segment(fine, p[i], p[i + 1]).max() <= delta + 1e-12
