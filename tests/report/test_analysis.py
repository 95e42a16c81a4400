"""The report's own measurements: positions, speeds, limits, separation, lengths."""

from __future__ import annotations

import itertools
import math
from dataclasses import replace

import numpy as np
import pytest

from gcsplan.planning.model import FleetPlan, Trajectory, UavPlan, ZonePlan
from gcsplan.report.analysis import (
    check_limits,
    flown_length,
    min_separation,
    positions,
    speeds,
    zone_roles,
)

SEEDS = range(8)


def _brute_position(uav: UavPlan, t: float) -> np.ndarray:
    """Where a UAV flying its waypoint legs is at ``t``: linear scan over the waypoints."""
    w = uav.waypoints
    if t <= w[0].arrival:
        return np.array(w[0].enu)
    for a, b in itertools.pairwise(w):
        if t <= a.departure:
            return np.array(a.enu)
        if t <= b.arrival:
            f = (t - a.departure) / (b.arrival - a.departure)
            return (1 - f) * np.array(a.enu) + f * np.array(b.enu)
    return np.array(w[-1].enu)


@pytest.mark.parametrize("seed", SEEDS)
def test_polyline_positions_match_a_linear_scan(seed, helpers):
    """Without a trajectory, positions interpolate the timed legs and stay put during holds."""
    rng = np.random.default_rng(seed)
    pts = rng.uniform(-50, 50, size=(6, 3))
    hold = rng.uniform(0, 5, size=6)
    uav = UavPlan(1, helpers.timed_waypoints(pts, 3.0, hold), 0.0, 0.0, (0.0, 0.0, 0.0))
    t = rng.uniform(-5, uav.waypoints[-1].departure + 5, size=200)
    ref = np.array([_brute_position(uav, x) for x in t])
    np.testing.assert_allclose(positions(uav, t), ref, atol=1e-9)


@pytest.mark.parametrize("seed", SEEDS)
def test_polyline_speeds_are_leg_speeds_and_zero_in_holds(seed, helpers):
    """Leg speed is leg length over leg time; while holding a waypoint the speed is zero."""
    rng = np.random.default_rng(seed)
    pts = rng.uniform(-50, 50, size=(5, 3))
    speed = float(rng.uniform(1, 8))
    wps = helpers.timed_waypoints(pts, speed, rng.uniform(1, 4, size=5))
    uav = UavPlan(1, wps, 0.0, 0.0, (0.0, 0.0, 0.0))
    for a, b in itertools.pairwise(wps):
        mid_leg = 0.5 * (a.departure + b.arrival)
        assert speeds(uav, [mid_leg])[0] == pytest.approx(speed)
        assert speeds(uav, [0.5 * (a.arrival + a.departure)])[0] == 0.0


@pytest.mark.parametrize("seed", SEEDS)
def test_trajectory_speed_and_acceleration_of_a_parabola(seed, helpers):
    """On x = a t^2 / 2 the speed is a t and the largest acceleration is a."""
    rng = np.random.default_rng(seed)
    acc = float(rng.uniform(0.5, 5))
    dur = float(rng.uniform(2, 6))
    co = np.zeros((3, 1, 3))
    co[0, 0, 2] = acc / 2
    tr = Trajectory(0.0, np.array([dur]), co)
    uav = UavPlan(1, (), 0.0, dur, (0.0, 0.0, 0.0), tr)
    t = rng.uniform(0, dur, 50)
    np.testing.assert_allclose(speeds(uav, t), acc * t, rtol=1e-12)
    lim = check_limits(FleetPlan(helpers.summary(), (uav,), (), dur))[0]
    assert lim.max_acceleration == pytest.approx(acc, rel=1e-12)
    assert lim.max_speed == pytest.approx(acc * dur, rel=1e-12)


def test_limits_flag_too_fast_too_hard_and_too_fast_in_zone(helpers):
    """A son faster than v_chall inside its zone, or any UAV over v_cruise or a_max, is flagged."""
    s = helpers.summary()
    # UAV 1: 10 m/s along x for 10 s (over v_cruise); UAV 2: 3 m/s, son of za during [2, 6]
    fast = helpers.linear_trajectory(
        np.array([[0, 0, 10], [100, 0, 10]], float), np.array([0.0, 10.0])
    )
    son = helpers.linear_trajectory(
        np.array([[0, 5, 10], [30, 5, 10]], float), np.array([0.0, 10.0])
    )
    co = np.zeros((3, 1, 3))
    co[1, 0, 2] = 2.0  # y = 2 t^2: acceleration 4 m/s^2 > 3
    hard = Trajectory(0.0, np.array([1.0]), co)
    uavs = tuple(
        UavPlan(k + 1, (), 0.0, 10.0, (0.0, 0.0, 0.0), tr) for k, tr in enumerate([fast, son, hard])
    )
    zones = (ZonePlan("za", 2, (), 2.0, 6.0),)
    plan = FleetPlan(s, uavs, zones, 10.0)
    lim = {x.uav: x for x in check_limits(plan)}
    assert lim[1].max_speed == pytest.approx(10.0) and not lim[1].speed_ok
    assert lim[1].max_zone_speed is None and lim[1].zone_speed_ok
    assert lim[2].max_zone_speed == pytest.approx(3.0) and lim[2].zone == "za"
    assert lim[2].speed_ok and not lim[2].zone_speed_ok and not lim[2].ok
    assert lim[3].max_acceleration == pytest.approx(4.0) and lim[3].acceleration_ok is False
    assert lim[1].acceleration_ok is True
    # the same son outside its zone interval is within every limit
    calm = replace(plan, zones=(ZonePlan("za", 2, (), 20.0, 30.0),))
    assert {x.uav: x for x in check_limits(calm)}[2].ok


def test_limits_without_trajectory_have_no_acceleration(plan_factory):
    """A plan of waypoint legs reports speeds but no acceleration verdict."""
    for lim in check_limits(plan_factory(3, 0)):
        assert lim.max_acceleration is None and lim.acceleration_ok is None
        assert lim.max_speed == pytest.approx(4.0)


def _closest_approach(p0, v0, p1, v1, t_end):
    """Exact minimum of |(p1 + v1 t) - (p0 + v0 t)| over t in [0, t_end]."""
    r, w = np.subtract(p1, p0), np.subtract(v1, v0)
    t = 0.0 if not np.any(w) else float(np.clip(-np.dot(r, w) / np.dot(w, w), 0, t_end))
    return float(np.linalg.norm(r + w * t)), t


@pytest.mark.parametrize("seed", SEEDS)
def test_sampled_separation_matches_the_exact_closest_approach(seed, helpers):
    """Two straight constant-speed flights: sampled minimum within speed x step of the exact one."""
    rng = np.random.default_rng(seed)
    t_end = 20.0
    ends = rng.uniform(-60, 60, size=(2, 2, 3))
    trs = [helpers.linear_trajectory(e, np.array([0.0, t_end])) for e in ends]
    uavs = tuple(UavPlan(k + 1, (), 0.0, t_end, (0.0, 0.0, 0.0), tr) for k, tr in enumerate(trs))
    plan = FleetPlan(helpers.summary(), uavs, (), t_end)
    vel = [(e[1] - e[0]) / t_end for e in ends]
    exact, when = _closest_approach(ends[0][0], vel[0], ends[1][0], vel[1], t_end)
    sep = min_separation(plan, step=0.1)
    rel_speed = float(np.linalg.norm(vel[1] - vel[0]))
    assert sep is not None and sep.source == "sampled"
    assert exact - 1e-9 <= sep.distance <= exact + rel_speed * 0.05 + 1e-9
    assert (sep.uav_a, sep.uav_b) == (1, 2)
    assert abs(sep.time - when) <= 0.1 + 1e-9 or sep.distance - exact < 1e-6


def test_separation_of_the_plan_is_reported_with_its_pair(plan_factory):
    """When the plan carries its minimum separation, that value and pair are reported."""
    plan = plan_factory(3, 1, min_separation=4.25)
    plan = replace(plan, metrics={"separation": {"uavs": [1, 3], "distance": 4.25, "time": 7.5}})
    sep = min_separation(plan)
    assert sep is not None and sep.source == "plan"
    assert (sep.distance, sep.uav_a, sep.uav_b, sep.time) == (4.25, 1, 3, 7.5)
    assert min_separation(plan_factory(1, 1)) is None


def test_flown_length_of_a_parabola_is_its_arc_length():
    """The trajectory's length is the arc length of y = x^2 on [0, 1] (closed form)."""
    co = np.zeros((3, 1, 3))
    co[0, 0, 1] = 1.0  # x = t
    co[1, 0, 2] = 1.0  # y = t^2
    uav = UavPlan(1, (), 0.0, 1.0, (0.0, 0.0, 0.0), Trajectory(0.0, np.array([1.0]), co))
    exact = 0.5 * math.sqrt(5.0) + 0.25 * math.asinh(2.0)
    assert flown_length(uav, step=0.001) == pytest.approx(exact, rel=1e-6)


def test_zone_roles_in_entry_order(plan_factory):
    """Roles list son and father parts in order of entry; zones without a son are skipped."""
    plan = plan_factory(3, 2)
    plan = replace(
        plan,
        zones=(
            ZonePlan("late", 2, plan.zones[0].fathers[:0], 9.0, 12.0),
            *plan.zones,
        ),
    )
    roles = zone_roles(plan)
    assert [(r.zone, r.role) for r in roles[1]] == [("za", "son")]
    assert [(r.zone, r.role) for r in roles[2]] == [("za", "father"), ("late", "son")]
    assert roles[3] == []
    assert roles[2][0].mode == "hover"
