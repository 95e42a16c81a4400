"""Setpoint streams: NED about each UAV's home, yaw convention, the CSV layout, round trip."""

from __future__ import annotations

import math

import numpy as np
import pytest

from gcsplan.errors import ParameterError
from mission_export.sampling import setpoints_for_uav
from mission_export.setpoints import HEADER, read_setpoints, setpoints_text, write_setpoints


@pytest.mark.parametrize("uav", [1, 2, 3])
@pytest.mark.parametrize("rate", [20.0, 7.0, 50.0])
def test_ned_about_home(hand_plan, uav, rate):
    """north = y - y_home, east = x - x_home, down = -(z - z_home), at t = k / rate, to the end."""
    u = hand_plan.uav(uav)
    sp = setpoints_for_uav(u, rate)
    tr = u.trajectory
    k = np.arange(len(sp.t) - 1)
    assert np.allclose(sp.t[:-1], tr.start_time + k / rate, rtol=0, atol=1e-12)
    assert sp.t[-1] == pytest.approx(tr.end_time) and sp.t[-1] - sp.t[-2] <= 1 / rate + 1e-12
    hx, hy, hz = u.home
    p = tr.evaluate(sp.t)
    assert np.allclose(sp.pos[:, 0], p[:, 1] - hy) and np.allclose(sp.pos[:, 1], p[:, 0] - hx)
    assert np.allclose(sp.pos[:, 2], -(p[:, 2] - hz))
    assert np.allclose(sp.pos[0], 0.0, atol=1e-9)  # starts on its own home


def test_velocity_and_acceleration_match_positions(hand_plan):
    """Velocity and acceleration are the derivatives of the positions (finite differences)."""
    sp = setpoints_for_uav(hand_plan.uav(3), 200.0)
    dt = np.diff(sp.t)[:-1].mean()
    v_fd = np.gradient(sp.pos[:-1], dt, axis=0)
    a_fd = np.gradient(sp.vel[:-1], dt, axis=0)
    assert np.max(np.abs(v_fd[2:-2] - sp.vel[:-1][2:-2])) < 0.02
    assert np.max(np.abs(a_fd[2:-2] - sp.acc[:-1][2:-2])) < 0.1


def test_yaw_convention_and_hold(hand_plan):
    """Yaw is atan2(east, north) of the horizontal velocity, held while hovering or climbing."""
    u = hand_plan.uav(2)
    sp = setpoints_for_uav(u, 20.0, min_speed=0.3)
    speed = np.hypot(sp.vel[:, 0], sp.vel[:, 1])
    moving = speed >= 0.3
    expected = np.arctan2(sp.vel[moving, 1], sp.vel[moving, 0])
    assert np.allclose(sp.yaw[moving], expected)
    # The climb has no horizontal speed: it holds the first heading of the flight.
    first = int(np.argmax(moving))
    assert np.all(sp.yaw[:first] == sp.yaw[first])
    # Every slow sample keeps the yaw of the last moving one.
    for i in np.flatnonzero(~moving)[::17]:
        prev = np.flatnonzero(moving[:i])
        if len(prev):
            assert sp.yaw[i] == sp.yaw[prev[-1]]
    # UAV 2 leaves its slot to the north-east (T2 is north-east of it): 0 < yaw < pi/2.
    assert 0 < sp.yaw[first] < math.pi / 2


def test_csv_round_trip_and_bytes(tmp_path, hand_plan):
    """Reading gives the rounded values exactly, and writing them again gives the same bytes."""
    sp = setpoints_for_uav(hand_plan.uav(1), 20.0)
    path = write_setpoints(tmp_path / "a.csv", sp)
    text = path.read_text()
    assert text.split("\n", 1)[0] == HEADER and "\r" not in text
    back = read_setpoints(path, uav=1)
    assert np.array_equal(back.as_array(), sp.rounded().as_array())
    assert setpoints_text(back) == text
    assert np.max(np.abs(back.as_array() - sp.as_array())) <= 5e-5


def test_bad_rate_refused(hand_plan):
    """A rate that is not a positive number is a ParameterError."""
    with pytest.raises(ParameterError, match="rate"):
        setpoints_for_uav(hand_plan.uav(1), 0.0)
