"""Mission execution on the point mass, without sockets: order, timing, holds, delays, landing."""

from __future__ import annotations

import datetime as dt
import logging
import math
from dataclasses import replace

import numpy as np
import pytest

from gcsplan.geodesy import LocalFrame
from mission_export.autopilot.dynamics import DynamicsParams, PointMass
from mission_export.autopilot.executor import (
    ExecutorParams,
    MissionExecutor,
    MissionState,
    next_time_of_day,
)
from mission_export.clock import VirtualClock
from mission_export.items import MavCmd, MavFrame, MissionItem

HOME = LocalFrame(60.17, 24.94, 12.0)
LOG = logging.getLogger("test.executor")


def at(seq, cmd, east, north, alt, frame=MavFrame.GLOBAL_RELATIVE_ALT_INT, **params):
    lat, lon, _ = HOME.to_geodetic([east, north, 0.0])
    return MissionItem.at(seq, cmd, float(lat), float(lon), alt, frame=frame, **params)


def speed(seq, v):
    return MissionItem(seq, MavFrame.MISSION, MavCmd.DO_CHANGE_SPEED, param1=1, param2=v, param3=-1)


class Sim:
    """A point mass flying a mission with the executor, stepping simulated time."""

    def __init__(self, items, first_index=0, epoch=1_700_000_000.0, **params):
        self.items = list(items)
        self.clock = VirtualClock(epoch=epoch)
        self.dyn = DynamicsParams()
        self.pm = PointMass(self.dyn)
        self.reached: list[tuple[int, float]] = []
        self.current: list[int] = []
        self.finished: list[bool] = []
        self.t = 0.0
        self.ex = MissionExecutor(
            lambda: self.items,
            HOME,
            self.clock,
            ExecutorParams(**params),
            LOG,
            on_current=self.current.append,
            on_reached=lambda s: self.reached.append((s, self.t)),
            on_finished=self.finished.append,
            first_index=first_index,
        )

    def run(self, limit=600.0):
        self.ex.start(self.pm)
        while not self.finished and self.t < limit:
            v = self.ex.step(self.pm, self.t)
            self.pm.step(v)
            self.t += self.dyn.dt
            self.clock.advance(self.dyn.dt)
        return self


def trapezoid(length, v, a):
    return length / v + v / a if length >= v * v / a else 2 * math.sqrt(length / a)


def test_items_reached_in_order_and_landed() -> None:
    """Takeoff, waypoints, delay and land are reached in order and the mission ends landed."""
    items = [
        at(0, MavCmd.NAV_TAKEOFF, 0, 0, 10),
        speed(1, 6),
        at(2, MavCmd.NAV_WAYPOINT, 60, 0, 10),
        at(3, MavCmd.NAV_WAYPOINT, 60, 60, 10, param1=2),
        MissionItem(4, MavFrame.MISSION, MavCmd.NAV_DELAY, param1=3),
        at(5, MavCmd.NAV_LAND, 0, 0, 0),
    ]
    sim = Sim(items).run()
    assert [s for s, _ in sim.reached] == [0, 2, 3, 4, 5]
    assert sim.finished == [True]
    assert sim.pm.position[2] == 0.0 and math.hypot(*sim.pm.position[:2]) < 0.5
    assert sim.ex.state == MissionState.COMPLETE
    assert sim.current[-1] == 5


@pytest.mark.parametrize("seed", range(6))
def test_hold_waypoints_timing_matches_kinematics(seed: int) -> None:
    """Stop-and-hold legs: each arrival within 0.4 s of the textbook point-mass time."""
    rng = np.random.default_rng(seed)
    a = DynamicsParams().max_accel
    v_climb, a_z = DynamicsParams().max_climb, DynamicsParams().max_accel_z
    items = [at(0, MavCmd.NAV_TAKEOFF, 0, 0, 15)]
    t_plan = [trapezoid(15, v_climb, a_z)]
    pos = np.zeros(2)
    prev_hold = 0.0
    for _ in range(4):
        v = float(rng.uniform(2, 12))
        step = rng.uniform(-80, 80, 2)
        hold = float(rng.uniform(0.5, 4))
        items.append(speed(len(items), v))
        pos = pos + step
        items.append(at(len(items), MavCmd.NAV_WAYPOINT, pos[0], pos[1], 15, param1=hold))
        t_plan.append(t_plan[-1] + prev_hold + trapezoid(float(np.hypot(*step)), v, a))
        prev_hold = hold
    sim = Sim(items).run()
    got = [t for s, t in sim.reached]
    assert len(got) == len(t_plan)
    # A hold waypoint counts as reached once within its radius and nearly stopped.
    assert np.allclose(got, t_plan, atol=0.4), (got, t_plan)


def test_change_speed_applies_to_following_legs() -> None:
    """DO_CHANGE_SPEED sets the cruise speed of the legs after it, not before."""
    items = [
        at(0, MavCmd.NAV_TAKEOFF, 0, 0, 10),
        speed(1, 4),
        at(2, MavCmd.NAV_WAYPOINT, 100, 0, 10, param1=1),
        speed(3, 10),
        at(4, MavCmd.NAV_WAYPOINT, 200, 0, 10, param1=1),
    ]
    sim = Sim(items)
    peak = {2: 0.0, 4: 0.0}
    sim.ex.start(sim.pm)
    while not sim.finished:
        sim.pm.step(sim.ex.step(sim.pm, sim.t))
        sim.t += 0.05
        if sim.ex.seq in peak:
            peak[sim.ex.seq] = max(peak[sim.ex.seq], sim.pm.speed)
    assert peak[2] == pytest.approx(4.0, abs=0.05)
    assert peak[4] == pytest.approx(10.0, abs=0.05)


def test_pass_through_waypoints_do_not_stop() -> None:
    """A row of hold-0 waypoints is flown at cruise speed, only the last one stops."""
    items = [at(0, MavCmd.NAV_TAKEOFF, 0, 0, 10), speed(1, 8)]
    items += [
        at(2 + i, MavCmd.NAV_WAYPOINT, 30.0 * (i + 1), 2.0 * (i % 2), 10, param2=2)
        for i in range(6)
    ]
    sim = Sim(items)
    sim.ex.start(sim.pm)
    slow_between = []
    while not sim.finished:
        sim.pm.step(sim.ex.step(sim.pm, sim.t))
        sim.t += 0.05
        if 40 < sim.pm.position[0] < 150:
            slow_between.append(sim.pm.speed)
    assert min(slow_between) > 7.5


def test_delay_seconds_and_loiter_time() -> None:
    """NAV_DELAY holds param1 s in place; NAV_LOITER_TIME holds param1 s at its point."""
    items = [
        at(0, MavCmd.NAV_TAKEOFF, 0, 0, 5),
        MissionItem(1, MavFrame.MISSION, MavCmd.NAV_DELAY, param1=7.5),
        at(2, MavCmd.NAV_LOITER_TIME, 20, 0, 5, param1=4),
        at(3, MavCmd.NAV_WAYPOINT, 20, 0, 8),
    ]
    sim = Sim(items).run()
    t = dict(sim.reached)
    assert t[2] - t[1] == pytest.approx(7.5 + trapezoid(20, 5.0, 3.0), abs=0.4)
    assert t[3] - t[2] == pytest.approx(
        4.0 + trapezoid(3, DynamicsParams().max_climb, 2.0), abs=0.4
    )


def test_delay_until_utc_time_of_day() -> None:
    """NAV_DELAY with param1 = -1 waits until the given UTC hour:minute:second."""
    epoch = dt.datetime(2025, 6, 1, 9, 59, 30, tzinfo=dt.UTC).timestamp()
    items = [
        at(0, MavCmd.NAV_TAKEOFF, 0, 0, 5),
        MissionItem(
            1, MavFrame.MISSION, MavCmd.NAV_DELAY, param1=-1, param2=10, param3=0, param4=15
        ),
        at(2, MavCmd.NAV_WAYPOINT, 0, 10, 5),
    ]
    sim = Sim(items, epoch=epoch).run()
    t = dict(sim.reached)
    release = 45.0  # 10:00:15 is 45 s after 09:59:30
    assert t[2] == pytest.approx(release + trapezoid(10, 5.0, 3.0), abs=0.4)


@pytest.mark.parametrize("seed", range(8))
def test_next_time_of_day_against_brute_force(seed: int) -> None:
    """next_time_of_day equals the first matching second found by stepping second by second."""
    rng = np.random.default_rng(seed)
    now = float(1_700_000_000 + rng.integers(0, 86_400 * 30))
    fields = [int(rng.integers(0, 24)), int(rng.integers(0, 60)), int(rng.integers(0, 60))]
    for i in rng.choice(3, size=int(rng.integers(0, 3)), replace=False):
        fields[i] = -1
    if fields[0] >= 0 and fields[1] >= 0 and fields[2] < 0:
        fields[2] = 0  # keep the brute force within a day of seconds
    got = next_time_of_day(now, *fields)
    t = now
    while True:
        d = dt.datetime.fromtimestamp(t, tz=dt.UTC)
        if all(w < 0 or w == c for w, c in zip(fields, (d.hour, d.minute, d.second), strict=True)):
            break
        t += 1.0
    assert got == t


def test_return_to_launch_item() -> None:
    """NAV_RETURN_TO_LAUNCH climbs to the RTL altitude, flies home and lands there."""
    items = [
        at(0, MavCmd.NAV_TAKEOFF, 0, 0, 5),
        at(1, MavCmd.NAV_WAYPOINT, 50, 40, 5),
        MissionItem(2, MavFrame.MISSION, MavCmd.NAV_RETURN_TO_LAUNCH),
    ]
    sim = Sim(items, rtl_altitude=20.0)
    sim.ex.start(sim.pm)
    top = 0.0
    while not sim.finished:
        sim.pm.step(sim.ex.step(sim.pm, sim.t))
        sim.t += 0.05
        top = max(top, sim.pm.position[2])
    assert top == pytest.approx(20.0, abs=0.5)
    assert sim.finished == [True] and math.hypot(*sim.pm.position[:2]) < 0.5


def test_amsl_frame_altitude() -> None:
    """In MAV_FRAME_GLOBAL the altitude is AMSL: home 12 m AMSL + 20 m flies at 20 m."""
    items = [
        at(0, MavCmd.NAV_TAKEOFF, 0, 0, 32.0, frame=MavFrame.GLOBAL),
        at(1, MavCmd.NAV_WAYPOINT, 30, 0, 32.0, frame=MavFrame.GLOBAL_INT),
    ]
    sim = Sim(items).run()
    assert sim.pm.position[2] == pytest.approx(20.0, abs=0.1)


def test_home_item_skipped_with_first_index() -> None:
    """With item 0 as home (ArduPilot), flying starts at item 1."""
    home = MissionItem(0, MavFrame.GLOBAL, MavCmd.NAV_WAYPOINT, x=601700000, y=249400000, z=12.0)
    items = [home, at(1, MavCmd.NAV_TAKEOFF, 0, 0, 6), at(2, MavCmd.NAV_WAYPOINT, 10, 0, 6)]
    sim = Sim(items, first_index=1).run()
    assert [s for s, _ in sim.reached] == [1, 2]


def test_autocontinue_zero_waits() -> None:
    """An item with autocontinue = 0 is reached and then held until told to go on."""
    items = [
        at(0, MavCmd.NAV_TAKEOFF, 0, 0, 5),
        replace(at(1, MavCmd.NAV_WAYPOINT, 10, 0, 5), autocontinue=0),
        at(2, MavCmd.NAV_WAYPOINT, 20, 0, 5),
    ]
    sim = Sim(items).run(limit=60)
    assert [s for s, _ in sim.reached] == [0, 1] and not sim.finished
    sim.ex.set_current(2, sim.pm)
    sim.run(limit=120)
    assert [s for s, _ in sim.reached][-1] == 2


def test_params_validation() -> None:
    """ExecutorParams refuses non-positive speeds and radii."""
    with pytest.raises(ValueError, match="default_speed"):
        ExecutorParams(default_speed=0)
    with pytest.raises(ValueError, match="rtl_altitude"):
        ExecutorParams(rtl_altitude=-1)


def test_takeoff_and_landing_speeds_apply_to_those_items_only() -> None:
    """NAV_TAKEOFF climbs at takeoff_speed and NAV_LAND descends at land_speed all the way,
    while a climbing and a descending waypoint leg use the full vertical limits."""
    items = [
        at(0, MavCmd.NAV_TAKEOFF, 0, 0, 10),
        speed(1, 12),
        at(2, MavCmd.NAV_WAYPOINT, 0, 0, 40, param1=1),
        at(3, MavCmd.NAV_WAYPOINT, 0, 0, 12, param1=1),
        at(4, MavCmd.NAV_LAND, 0, 0, 0),
    ]
    sim = Sim(items, takeoff_speed=1.2, land_speed=0.6, land_slow_altitude=math.inf)
    climb: dict[int, float] = {}
    sim.ex.start(sim.pm)
    while not sim.finished and sim.t < 300:
        v = sim.ex.step(sim.pm, sim.t)
        sim.pm.step(v)
        sim.t += sim.dyn.dt
        seq = sim.ex.seq
        climb[seq] = max(climb.get(seq, 0.0), abs(sim.pm.velocity[2]))
    assert sim.finished == [True]
    assert climb[0] == pytest.approx(1.2, abs=0.01)
    assert climb[2] == pytest.approx(sim.dyn.max_climb, abs=0.01)
    assert climb[3] == pytest.approx(sim.dyn.max_descent, abs=0.01)
    assert climb[4] == pytest.approx(0.6, abs=0.01)
    # The takeoff takes the textbook time at 1.2 m/s, the landing 12 m at 0.6 m/s.
    t = dict(sim.reached)
    assert t[0] == pytest.approx(trapezoid(10, 1.2, DynamicsParams().max_accel_z), abs=0.3)
    assert t[4] - t[3] - 1.0 == pytest.approx(12 / 0.6, abs=1.0)
