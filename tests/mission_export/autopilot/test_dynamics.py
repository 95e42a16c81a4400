"""Point-mass dynamics and guidance: limits hold, legs take the kinematic time, no stops."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest

from gcsplan.errors import ParameterError
from mission_export.autopilot.dynamics import (
    DynamicsParams,
    Leg,
    PointMass,
    corner_speed,
    goto_velocity,
    leg_velocity,
)
from mission_export.autopilot.tasks import FlyLeg, Land, ReturnToLaunch


def trapezoid_time(length: float, v: float, a: float) -> float:
    """Rest-to-rest time over ``length`` at cruise ``v`` and acceleration ``a`` (textbook)."""
    if length >= v * v / a:
        return length / v + v / a
    return 2.0 * math.sqrt(length / a)


def fly(pm: PointMass, leg: Leg, radius=1.0, limit=600.0) -> float:
    task = FlyLeg(leg, radius)
    t = 0.0
    while not task.done(pm):
        pm.step(task.velocity(pm))
        t += pm.params.dt
        assert t < limit, "leg never finished"
    return t


@pytest.mark.parametrize("seed", range(10))
def test_stop_leg_time_matches_trapezoid(seed: int) -> None:
    """A rest-to-rest horizontal leg takes the trapezoid time within 0.35 s, and stops on it."""
    rng = np.random.default_rng(seed)
    p = DynamicsParams()
    length, v = float(rng.uniform(5, 300)), float(rng.uniform(1, 14))
    heading = float(rng.uniform(0, 2 * math.pi))
    start = (0.0, 0.0, 20.0)
    end = (length * math.cos(heading), length * math.sin(heading), 20.0)
    pm = PointMass(p, start)
    t = fly(pm, Leg(start, end, v), radius=0.2)
    expected = trapezoid_time(length, v, p.max_accel)
    assert t == pytest.approx(expected, abs=0.35)
    assert math.dist(pm.position, end) < 0.2


@pytest.mark.parametrize("seed", range(8))
def test_limits_never_exceeded(seed: int) -> None:
    """Whatever velocity is asked, speed, climb, descent and acceleration stay within limits."""
    rng = np.random.default_rng(seed)
    p = DynamicsParams(max_speed=12, max_climb=3, max_descent=1.5, max_accel=2.5, max_accel_z=1.5)
    pm = PointMass(p, (0.0, 0.0, 50.0))
    for _ in range(400):
        desired = tuple(rng.normal(0, 30, 3))
        v0 = pm.velocity
        pm.step(desired)
        v1 = pm.velocity
        assert math.hypot(v1[0], v1[1]) <= p.max_speed + 1e-9
        assert -p.max_descent - 1e-9 <= v1[2] <= p.max_climb + 1e-9
        assert math.hypot(v1[0] - v0[0], v1[1] - v0[1]) <= p.max_accel * p.dt + 1e-9
        assert abs(v1[2] - v0[2]) <= p.max_accel_z * p.dt + 1e-9
        assert pm.position[2] >= 0.0


@pytest.mark.parametrize("seed", range(6))
def test_pass_through_keeps_speed(seed: int) -> None:
    """Nearly collinear pass-through waypoints are flown without slowing down."""
    rng = np.random.default_rng(seed)
    p = DynamicsParams()
    v = float(rng.uniform(4, 12))
    pts = [(0.0, 0.0, 15.0)]
    heading = 0.0
    for _ in range(8):
        heading += float(rng.uniform(-0.05, 0.05))
        x, y, z = pts[-1]
        pts.append((x + 40 * math.cos(heading), y + 40 * math.sin(heading), z))
    pm = PointMass(p, pts[0])
    speeds = []
    for i in range(1, len(pts) - 1):
        u_in = Leg(pts[i - 1], pts[i], 1).direction()
        u_out = Leg(pts[i], pts[i + 1], 1).direction()
        end_speed = min(v, corner_speed(u_in, u_out, 2.0, p))
        task = FlyLeg(Leg(pts[i - 1], pts[i], v, end_speed), 2.0)
        while not task.done(pm):
            pm.step(task.velocity(pm))
            speeds.append(pm.speed)
    cruise = speeds[int(v / p.max_accel / p.dt) + 5 :]
    assert min(cruise) > 0.97 * v


def test_corner_speed_properties() -> None:
    """Straight on: unlimited; reversal: 0; sharper turns and smaller radii are slower."""
    p = DynamicsParams()
    east, north, west = (1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (-1.0, 0.0, 0.0)
    assert corner_speed(east, east, 1.0, p) == math.inf
    assert corner_speed(east, west, 1.0, p) == 0.0
    angles = np.radians([10, 30, 60, 90, 135])
    speeds = [corner_speed(east, (math.cos(a), math.sin(a), 0.0), 2.0, p) for a in angles]
    assert all(a > b for a, b in itertools.pairwise(speeds))
    assert corner_speed(east, north, 1.0, p) < corner_speed(east, north, 4.0, p)


def test_cross_track_converges_without_overshoot() -> None:
    """Starting 8 m beside a leg, the vehicle joins the line and does not cross it by > 0.2 m."""
    p = DynamicsParams()
    pm = PointMass(p, (0.0, 8.0, 10.0))
    leg = Leg((0.0, 0.0, 10.0), (300.0, 0.0, 10.0), 10.0)
    worst = 0.0
    for _ in range(int(30 / p.dt)):
        pm.step(leg_velocity(leg, pm.position, p))
        worst = min(worst, pm.position[1])
    assert abs(pm.position[1]) < 0.05
    assert worst > -0.2


def test_goto_stops_at_target() -> None:
    """goto_velocity brings the vehicle to rest at a 3-D target."""
    p = DynamicsParams()
    pm = PointMass(p, (0.0, 0.0, 0.0))
    target = (30.0, -20.0, 12.0)
    for _ in range(int(60 / p.dt)):
        pm.step(goto_velocity(target, pm.position, p))
    assert math.dist(pm.position, target) < 0.05 and pm.speed < 0.05


def test_climb_uses_vertical_limits() -> None:
    """A vertical leg climbs at max_climb: the time is the vertical trapezoid time."""
    p = DynamicsParams(max_climb=2.5, max_accel_z=1.5)
    pm = PointMass(p, (0.0, 0.0, 0.0))
    t = fly(pm, Leg((0.0, 0.0, 0.0), (0.0, 0.0, 30.0), 99.0), radius=0.3)
    assert t == pytest.approx(trapezoid_time(30.0, 2.5, 1.5), abs=0.3)


def test_land_reaches_ground_at_land_speed() -> None:
    """Landing: fast above slow_altitude, then the landing speed, ending on the ground."""
    p = DynamicsParams(max_descent=2.0)
    pm = PointMass(p, (5.0, 5.0, 20.0))
    task = Land(5.0, 5.0, 5.0, land_speed=0.5, slow_altitude=4.0)
    fast = slow = 0.0
    while not task.done(pm):
        pm.step(task.velocity(pm))
        if pm.position[2] > 8:
            fast = min(fast, pm.velocity[2])
        if 0.2 < pm.position[2] < 3:
            slow = min(slow, pm.velocity[2])
    assert fast == pytest.approx(-2.0, abs=1e-6)
    assert slow == pytest.approx(-0.5, abs=0.05)
    assert pm.position[2] == 0.0


def test_rtl_climbs_returns_and_lands() -> None:
    """RTL from low and far: climbs to the RTL altitude first, then lands at home."""
    p = DynamicsParams()
    pm = PointMass(p, (80.0, -60.0, 5.0))
    task = ReturnToLaunch((0.0, 0.0, 0.0), 25.0, 8.0)
    top, z_leaving = 0.0, None
    while not task.done(pm):
        pm.step(task.velocity(pm))
        top = max(top, pm.position[2])
        if z_leaving is None and math.hypot(pm.position[0] - 80, pm.position[1] + 60) > 1.0:
            z_leaving = pm.position[2]
    assert z_leaving is not None and z_leaving > 23.0  # no horizontal motion before the climb
    assert top == pytest.approx(25.0, abs=0.5)
    assert math.hypot(*pm.position[:2]) < 0.5 and pm.position[2] == 0.0


@pytest.mark.parametrize(
    ("kwargs", "pattern"),
    [
        ({"max_speed": 0}, "max_speed"),
        ({"max_accel": -1}, "max_accel"),
        ({"dt": float("nan")}, "dt"),
        ({"brake_fraction": 0.2}, "brake_fraction"),
        ({"cross_track_gain": 50}, "cross_track_gain"),
    ],
)
def test_params_validation(kwargs, pattern) -> None:
    """DynamicsParams refuses bad values with a message naming the field."""
    with pytest.raises(ParameterError, match=pattern):
        DynamicsParams(**kwargs)
