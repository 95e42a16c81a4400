"""The vehicle's offboard side on a virtual clock: engaging, tracking, limits, loss failsafe."""

from __future__ import annotations

import math
import re
from collections.abc import Callable
from typing import Any

import numpy as np
import pytest

from gcsplan.errors import ParameterError
from gcsplan.geodesy import enu_to_ned
from mission_export.autopilot import FlightMode, Vehicle, VehicleParams
from mission_export.autopilot.commands import CommandRequest
from mission_export.autopilot.dynamics import DynamicsParams
from mission_export.autopilot.offboard import OffboardParams
from mission_export.clock import VirtualClock
from mission_export.link.mav import mavlink as M

ALL = 0b0000_1000_0000_0000  # use position, velocity, acceleration and yaw; ignore yaw rate
Traj = Callable[[float], tuple[np.ndarray, np.ndarray, np.ndarray]]


class Harness:
    """One vehicle (its socket unused) driven by hand on a virtual clock at 20 Hz setpoints."""

    def __init__(self, flavour: str = "px4", **offboard: Any) -> None:
        self.clock = VirtualClock()
        params = VehicleParams(flavour=flavour, offboard=OffboardParams(**offboard))
        self.v = Vehicle(params, self.clock)
        self.texts: list[str] = []
        send = self.v.mav.send

        def record(msg: Any, *a: Any, **k: Any) -> None:
            if msg.get_type() == "STATUSTEXT":
                self.texts.append(msg.text)
            send(msg, *a, **k)

        self.v.mav.send = record
        self.t = 0.0  # seconds since the vehicle's boot

    def close(self) -> None:
        self.v.close()

    def setpoint(
        self, p_enu: Any, v_enu: Any = (0, 0, 0), a_enu: Any = (0, 0, 0), **kw: Any
    ) -> None:
        """Deliver one setpoint given in ENU (sent NED, as a ground station does)."""
        p, v, a = (enu_to_ned(np.asarray(x, float)) for x in (p_enu, v_enu, a_enu))
        msg = M.MAVLink_set_position_target_local_ned_message(
            int(self.t * 1000),
            1,
            1,
            kw.get("frame", M.MAV_FRAME_LOCAL_NED),
            kw.get("mask", ALL),
            *p,
            *v,
            *a,
            kw.get("yaw", 0.0),
            0.0,
        )
        with self.v.lock:
            self.v._before_input(self.v.now())
            self.v.handlers["SET_POSITION_TARGET_LOCAL_NED"](msg)

    def run(self, seconds: float, traj: Traj | None = None, rate: float = 20.0) -> list[tuple]:
        """Advance time, streaming ``traj(t)`` at ``rate`` if given; return (t, pos, vel) per
        physics step of the vehicle's trace."""
        out = []
        end = self.t + seconds
        while self.t < end - 1e-9:
            step = min(1.0 / rate, end - self.t)
            self.clock.advance(step)
            self.t += step
            if traj is not None:
                self.setpoint(*traj(self.t))
            self.v.tick()
            out.append((self.t, self.v.pm.position, self.v.pm.velocity))
        return out

    def arm_offboard(self, traj: Traj) -> None:
        self.run(1.2, traj)
        assert self.v.set_mode(FlightMode.OFFBOARD) is None
        assert self.v.arm() is None


@pytest.fixture
def harness() -> Any:
    made: list[Harness] = []

    def make(**kw: Any) -> Harness:
        made.append(Harness(**kw))
        return made[-1]

    yield make
    for h in made:
        h.close()


def still(p: Any) -> Traj:
    return lambda t: (np.asarray(p, float), np.zeros(3), np.zeros(3))


def test_offboard_refused_without_a_stream(harness: Any) -> None:
    """No setpoints: refused; 0.5 s of stream: refused (too short); 1.2 s: accepted; after a
    0.8 s silence: refused again."""
    h = harness()
    assert h.v.set_mode(FlightMode.OFFBOARD) == "mode OFFBOARD denied: no offboard setpoints"
    h.run(0.5, still((0, 0, 0)))
    assert re.search(r"setpoints for 0\.\d s of 1 s", h.v.set_mode(FlightMode.OFFBOARD) or "")
    h.run(0.7, still((0, 0, 0)))
    assert h.v.set_mode(FlightMode.OFFBOARD) is None and h.v.mode == FlightMode.OFFBOARD
    h.v.set_mode(FlightMode.HOLD)
    h.run(0.8)
    assert "setpoints stopped 0.8 s ago" in (h.v.set_mode(FlightMode.OFFBOARD) or "")
    assert h.v.mode == FlightMode.HOLD


def test_arming_in_offboard_needs_the_stream(harness: Any) -> None:
    """In OFFBOARD with the stream gone, ARM_DISARM is DENIED and the vehicle stays disarmed."""
    h = harness()
    h.run(1.2, still((0, 0, 0)))
    assert h.v.set_mode(FlightMode.OFFBOARD) is None
    h.run(0.8)
    handler = h.v.commands[M.MAV_CMD_COMPONENT_ARM_DISARM]
    result, why = handler(
        h.v, CommandRequest(M.MAV_CMD_COMPONENT_ARM_DISARM, (1, 0, 0, 0, 0, 0, 0), (255, 190))
    )
    assert result == M.MAV_RESULT_DENIED and "setpoints stopped" in why
    assert not h.v.armed


def smooth(seed: int) -> Traj:
    """A climb-out and a smooth random Lissajous path within the default limits."""
    rng = np.random.default_rng(seed)
    amp = rng.uniform(10, 30, 3) * np.array([1, 1, 0.15])
    w = rng.uniform(0.08, 0.2, 3)
    phase = rng.uniform(0, 2 * np.pi, 3)
    base = np.array([0.0, 0.0, 10.0])

    def f(t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        s = min(t / 10.0, 1.0)  # fade the motion in over 10 s so it starts at rest
        ds = 0.1 if t < 10 else 0.0
        ramp = s * s * (3 - 2 * s)
        dramp = 6 * s * (1 - s) * ds
        dd = 6 * (1 - 2 * s) * ds * ds if t < 10 else 0.0
        g = amp * (np.sin(w * t + phase) - np.sin(phase))
        dg = amp * w * np.cos(w * t + phase)
        ddg = -amp * w * w * np.sin(w * t + phase)
        p = base * ramp + g * ramp
        v = base * dramp + dg * ramp + g * dramp
        a = base * dd + ddg * ramp + 2 * dg * dramp + g * dd
        return p, v, a

    return f


@pytest.mark.parametrize("seed", range(6))
def test_tracks_a_smooth_trajectory_closely(harness: Any, seed: int) -> None:
    """With position, velocity and acceleration feed-forward at 20 Hz the vehicle stays within
    5 cm of the commanded path (checked against the path itself, after take-off)."""
    h = harness()
    traj = smooth(seed)
    h.run(1.2, lambda t: traj(0.0))
    assert h.v.set_mode(FlightMode.OFFBOARD) is None and h.v.arm() is None
    t0 = h.t
    trace = h.run(60.0, lambda t: traj(t - t0))
    errs = [math.dist(p, traj(t - t0)[0]) for t, p, _ in trace if t - t0 > 12.0]
    assert max(errs) < 0.05, max(errs)


def test_feed_forward_matters(harness: Any) -> None:
    """The same path flown from positions alone lags much more (so the feed-forward is used)."""
    traj = smooth(1)
    runs = []
    for mask in (ALL, ALL | 0b1_1111_1000):  # second run ignores velocity and acceleration
        h = harness()
        h.run(1.2, lambda t: traj(0.0))
        h.v.set_mode(FlightMode.OFFBOARD)
        h.v.arm()
        t0 = h.t
        trace = []
        end = h.t + 40.0
        while h.t < end:
            h.clock.advance(0.05)
            h.t += 0.05
            h.setpoint(*traj(h.t - t0), mask=mask)
            h.v.tick()
            trace.append(math.dist(h.v.pm.position, traj(h.t - t0)[0]))
        runs.append(max(trace[300:]))
    assert runs[1] > 3 * runs[0]


def test_far_setpoint_respects_limits_and_does_not_overshoot(harness: Any) -> None:
    """A setpoint 60 m away: speed and acceleration stay within the vehicle's limits and the
    vehicle arrives without overshooting by more than 0.3 m."""
    h = harness()
    h.arm_offboard(still((0, 0, 10)))
    h.run(10.0, still((0, 0, 10)))
    dyn = DynamicsParams()
    trace = h.run(40.0, still((60, -20, 10)))
    vel = np.array([v for _, _, v in trace])
    assert np.max(np.hypot(vel[:, 0], vel[:, 1])) <= dyn.max_speed + 1e-9
    acc = np.diff(vel, axis=0) / 0.05
    assert np.max(np.hypot(acc[:, 0], acc[:, 1])) <= dyn.max_accel + 1e-6
    goal = np.array([60.0, -20.0])
    along = [(np.asarray(p[:2]) - goal) @ (goal / np.linalg.norm(goal)) for _, p, _ in trace]
    assert max(along) < 0.3
    assert math.dist(h.v.pm.position, (60, -20, 10)) < 0.05


def test_small_step_is_critically_damped(harness: Any) -> None:
    """A 1 m step: no overshoot beyond 1 cm, settled within 5 s (zeta = 1 by default)."""
    h = harness()
    h.arm_offboard(still((0, 0, 10)))
    h.run(12.0, still((0, 0, 10)))
    trace = h.run(6.0, still((1, 0, 10)))
    xs = [p[0] for _, p, _ in trace]
    assert max(xs) < 1.01 and abs(xs[-1] - 1.0) < 0.02


def test_velocity_only_setpoints(harness: Any) -> None:
    """Position ignored (type_mask bits 0-2): the vehicle flies the commanded velocity."""
    h = harness()
    h.arm_offboard(still((0, 0, 5)))
    h.run(6.0, still((0, 0, 5)))
    for _ in range(100):
        h.clock.advance(0.05)
        h.t += 0.05
        h.setpoint((0, 0, 0), (3.0, -1.0, 0.0), mask=ALL | 0b111)
        h.v.tick()
    vx, vy, _ = h.v.pm.velocity
    assert vx == pytest.approx(3.0, abs=0.05) and vy == pytest.approx(-1.0, abs=0.05)


def test_unsupported_setpoints_are_refused(harness: Any) -> None:
    """Another frame, FORCE_SET, or every field ignored: refused and counted, not followed."""
    h = harness()
    h.setpoint((0, 0, 3), frame=M.MAV_FRAME_BODY_NED)
    h.setpoint((0, 0, 3), mask=ALL | (1 << 9))
    h.setpoint((0, 0, 3), mask=0b1_1111_1111)
    assert h.v.offboard.refused == 3 and h.v.offboard.last is None


@pytest.mark.parametrize(("action", "mode"), [("hold", FlightMode.HOLD), ("land", FlightMode.LAND)])
def test_lost_stream_triggers_the_failsafe(harness: Any, action: str, mode: FlightMode) -> None:
    """Setpoints stop in flight: after loss_timeout (and not before) the vehicle says so in a
    STATUSTEXT and switches mode; in HOLD it stops near where it was."""
    h = harness(loss_action=action)
    traj = smooth(3)
    h.run(1.2, lambda t: traj(0.0))
    h.v.set_mode(FlightMode.OFFBOARD)
    h.v.arm()
    t0 = h.t
    h.run(30.0, lambda t: traj(t - t0))
    with h.v.lock:
        last = h.v.offboard.last.t
    h.run(0.9)
    assert h.v.mode == FlightMode.OFFBOARD and not h.texts[-1].startswith("Offboard lost")
    h.run(0.3)
    assert h.v.mode == mode
    lost = [t for t, kind, _ in h.v.events if kind == "offboard_lost"]
    assert len(lost) == 1 and 1.0 < lost[0] - last <= 1.0 + 0.05 + 1e-9
    assert any(t.startswith("Offboard lost") for t in h.texts)
    if mode == FlightMode.HOLD:
        h.run(10.0)
        assert h.v.pm.speed < 0.05 and h.v.pm.position[2] > 1.0


def test_ardupilot_guided_follows_setpoints_and_stops_on_loss(harness: Any) -> None:
    """ArduPilot: in GUIDED, armed and taken off, setpoints are followed; a lost stream stops
    the vehicle in GUIDED (no mode change) and says so."""
    h = harness(flavour="ardupilot")
    assert h.v.set_mode(FlightMode.GUIDED) is None and h.v.arm() is None
    assert h.v.takeoff(2.0) is None
    h.run(15.0, still((5, 5, 8)))
    assert math.dist(h.v.pm.position, (5, 5, 8)) < 0.1
    h.run(3.0)
    assert h.v.mode == FlightMode.GUIDED and any(t.startswith("Offboard lost") for t in h.texts)


def test_ardupilot_guided_waits_on_the_ground_for_a_takeoff(harness: Any) -> None:
    """ArduPilot: armed in GUIDED on the ground, setpoints above it are not followed; after a
    takeoff command it climbs, and once off the ground follows them (the takeoff's target
    replaced); following them down to the ground ends the following until the next takeoff."""
    h = harness(flavour="ardupilot")
    assert h.v.set_mode(FlightMode.GUIDED) is None and h.v.arm() is None
    h.run(3.0, still((4, 0, 6)))
    assert h.v.pm.position[2] < 0.01 and h.v.armed
    assert h.v.takeoff(2.0) is None
    h.run(15.0, still((4, 0, 6)))
    assert math.dist(h.v.pm.position, (4, 0, 6)) < 0.1  # past the takeoff's 2 m, to 6 m
    h.run(15.0, still((4, 0, 0)))
    assert h.v.pm.position[2] < 0.01
    h.run(3.0, still((4, 0, 6)))
    assert h.v.pm.position[2] < 0.01 and h.v.mode == FlightMode.GUIDED


def test_offboard_params_checks() -> None:
    """Bad parameters are refused with the parameter's name."""
    with pytest.raises(ParameterError, match="loss_timeout"):
        OffboardParams(loss_timeout=0)
    with pytest.raises(ParameterError, match="loss_action"):
        OffboardParams(loss_action="panic")
