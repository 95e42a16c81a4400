"""The column-wise leg items (mission_export.leg_items) are the items a plain loop makes."""

from __future__ import annotations

from dataclasses import fields

import numpy as np
import pytest

from mission_export.items import MavCmd, MissionItem
from mission_export.leg_items import STOP_LEAD_S, accept_radii
from mission_export.route_model import RoutePoints
from mission_export.sampling import SamplingParams, fleet_missions


@pytest.mark.parametrize("firmware", ["px4", "ardupilot"])
def test_leg_items_are_constructor_items(make_hand_plan, firmware):
    """Every item equals, field for field and type for type, the item the dataclass
    constructor makes from its values, and hashes and prints the same."""
    params = SamplingParams(firmware=firmware)
    for seed in range(3):
        for m in fleet_missions(make_hand_plan(seed), params):
            for it in m.items:
                ref = MissionItem(**{f.name: getattr(it, f.name) for f in fields(MissionItem)})
                assert it == ref and hash(it) == hash(ref) and repr(it) == repr(ref)
                assert [type(getattr(it, f.name)) for f in fields(MissionItem)] == [
                    type(getattr(ref, f.name)) for f in fields(MissionItem)
                ]
                assert isinstance(it.x, int) and isinstance(it.param2, float)
            assert [it.seq for it in m.items] == list(range(len(m.items)))
            assert [it.current for it in m.items] == [1] + [0] * (len(m.items) - 1)


def test_leg_items_alternate_speed_and_waypoint(hand_plan):
    """Between takeoff and landing every waypoint follows its DO_CHANGE_SPEED, whose time is
    the previous waypoint's departure, and carries its point's ENU position."""
    for m in fleet_missions(hand_plan, SamplingParams()):
        cmds = [it.command for it in m.items]
        for i, c in enumerate(cmds):
            if c == MavCmd.DO_CHANGE_SPEED:
                assert cmds[i + 1] == MavCmd.NAV_WAYPOINT
                assert m.arrival[i] == m.departure[i] == m.departure[i - 1]
                assert np.isnan(m.enu[i]).all()
            elif c == MavCmd.NAV_WAYPOINT:
                assert np.isfinite(m.enu[i]).all()


@pytest.mark.parametrize("seed", range(4))
def test_accept_radii_are_the_per_stop_rule(seed):
    """accept_radii gives at each stop min(stop radius, half the leg, max(floor, 0.5 s of
    flight)) with the leg's np.linalg.norm, and the given radius elsewhere."""
    rng = np.random.default_rng(seed)
    n = 60
    p = np.cumsum(rng.normal(0.0, rng.uniform(0.2, 20.0), (n, 3)), axis=0)
    t = np.arange(n, dtype=float)
    pts = RoutePoints(p, t, t.copy(), [[] for _ in range(n)], np.zeros(n, bool), np.ones(n, bool))
    stop = (rng.random(n) < 0.4).tolist()
    speed = rng.uniform(0.1, 9.0, n)
    radius = rng.uniform(0.0, 3.0, n)
    params = SamplingParams()
    got = accept_radii(pts, stop, speed, radius, params)
    for k in range(n):
        if stop[k] and 2 <= k < n - 1:
            into = float(np.linalg.norm(p[k] - p[k - 1]))
            slow = max(params.accept_radius_min, STOP_LEAD_S * float(speed[k]))
            assert got[k] == min(params.accept_radius_stop, 0.5 * into, slow)
        else:
            assert got[k] == radius[k]
