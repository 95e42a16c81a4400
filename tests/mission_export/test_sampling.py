"""Timed mission items from a plan: structure, kept points, holds, timing, sync delays, refusals."""

from __future__ import annotations

import dataclasses
import itertools
import math
from datetime import UTC, datetime, timedelta

import numpy as np
import pytest

from gcsplan.errors import ExportError, ParameterError
from mission_export.sampling import SamplingParams, fleet_missions, uav_mission

NAV = (16, 21, 22)


def _enu_of(plan, item):
    lat, lon = item.x / 1e7, item.y / 1e7
    return plan.scenario.frame.to_enu(lat, lon, plan.scenario.origin["alt"])


@pytest.mark.parametrize("seed", range(5))
@pytest.mark.parametrize("firmware", ["px4", "ardupilot"])
def test_item_sequence(make_hand_plan, seed, firmware):
    """[home], takeoff, then a DO_CHANGE_SPEED before each waypoint leg, landing at the slot."""
    plan = make_hand_plan(seed)
    for m in fleet_missions(plan, SamplingParams(firmware=firmware)):
        items = list(m.items)
        assert [i.seq for i in items] == list(range(len(items)))
        if firmware == "ardupilot":
            home = items.pop(0)
            assert (home.command, home.frame) == (16, 0)
        assert items[0].command == 22 and items[-1].command == 21
        assert (items[0].x, items[0].y) == (items[-1].x, items[-1].y) == m.home_e7
        for prev, it in itertools.pairwise(items):
            if it.command == 16 and prev.command != 16:
                assert prev.command in (178, 22), it.seq
        for it in items:
            if it.command == 178:
                assert it.param1 == 1.0 and it.param2 > 0 and it.param3 == -1.0
        yaw = {it.param4 for it in items if it.command in NAV}
        assert (all(math.isnan(y) for y in yaw)) if firmware == "px4" else yaw == {0.0}
        assert all(b >= a for a, b in zip(m.arrival, m.departure, strict=True))
        assert all(b >= a - 1e-9 for a, b in zip(m.departure, m.arrival[1:], strict=False))


@pytest.mark.parametrize("seed", range(5))
def test_kept_points_at_their_times(make_hand_plan, seed):
    """Every slot, target, father, entry and exit is an item at its position and time."""
    plan = make_hand_plan(seed)
    for m, u in zip(fleet_missions(plan, SamplingParams()), plan.uavs, strict=True):
        wps = [(k, it) for k, it in enumerate(m.items) if it.command in (16, 22)]
        for w in u.waypoints[1:-1]:
            if w.kind not in ("slot", "target", "father", "entry", "exit"):
                continue
            hits = [k for k, it in wps if np.linalg.norm(_enu_of(plan, it)[:2] - w.enu[:2]) < 0.02]
            assert hits, (u.id, w.kind, w.enu)
            assert any(abs(m.arrival[k] - w.arrival) < 1e-6 for k in hits), (u.id, w.kind)


def test_holds_for_service_and_hover(hand_plan):
    """param1 holds the service time at a target and the son's whole zone time for a side father."""
    zone = hand_plan.zone("Z1")
    m1, m2, _ = fleet_missions(hand_plan, SamplingParams())
    target = next(w for w in hand_plan.uav(1).waypoints if w.kind == "target")
    served = [it for it, lab in zip(m1.items, m1.labels, strict=True) if lab == "target T1"]
    assert [it.param1 for it in served] == [pytest.approx(target.hold, abs=1e-5)]
    # The acceptance radius at a stop: 1 m, but no more than half a second of the approach
    # (a slow vehicle inside it counts as stopped) nor half the leg into it.
    k = m1.items.index(served[0])
    v_in = next(it.param2 for it in reversed(m1.items[:k]) if it.command == 178)
    leg = float(np.linalg.norm(m1.enu[k] - m1.enu[k - 2]))
    assert served[0].param2 == pytest.approx(min(1.0, 0.5 * v_in, 0.5 * leg), rel=1e-6)
    father = next(it for it, lab in zip(m2.items, m2.labels, strict=True) if lab == "father Z1")
    f_wp = next(w for w in hand_plan.uav(2).waypoints if w.kind == "father")
    assert father.param1 == pytest.approx(f_wp.departure - f_wp.arrival, abs=1e-5)
    assert f_wp.departure == pytest.approx(zone.exit)


@pytest.mark.parametrize("seed", range(4))
def test_ardupilot_holds_are_whole_seconds_never_shorter(make_hand_plan, seed):
    """For ArduPilot (which keeps a hold as an integer) every hold is a whole number of
    seconds, at least the plan's and less than a second more; PX4 keeps the plan's."""
    plan = make_hand_plan(seed)
    px4 = {m.uav: m for m in fleet_missions(plan, SamplingParams())}
    seen = 0
    for m in fleet_missions(plan, SamplingParams(firmware="ardupilot")):
        holds = [it.param1 for it in m.items if it.command == 16 and it.param1 > 0]
        assert all(h == int(h) for h in holds), holds
        seen += len(holds)
        for label in ("target T1", "target T2", "father Z1"):
            got = [it.param1 for it, lab in zip(m.items, m.labels, strict=True) if lab == label]
            want = [
                it.param1
                for it, lab in zip(px4[m.uav].items, px4[m.uav].labels, strict=True)
                if lab == label
            ]
            assert len(got) == len(want)
            for g, w in zip(got, want, strict=True):
                assert w - 1e-5 <= g < w + 1.0, (label, g, w)
    assert seen > 0


def test_altitude_frames(hand_plan):
    """Relative: z - home z in frame 3; AMSL: ground altitude + z in frame 0."""
    target = next(w for w in hand_plan.uav(1).waypoints if w.kind == "target")
    ground = hand_plan.scenario.ground_alt_amsl
    for frame_name, frame, alt in (
        ("relative", 3, target.enu[2]),
        ("amsl", 0, ground + target.enu[2]),
    ):
        m = uav_mission(hand_plan, hand_plan.uav(1), SamplingParams(alt_frame=frame_name))
        it = next(i for i, lab in zip(m.items, m.labels, strict=True) if lab == "target T1")
        assert it.frame == frame and it.z == pytest.approx(alt, abs=1e-4)
        land = m.items[-1]
        assert land.z == pytest.approx(0.0 if frame_name == "relative" else ground, abs=1e-4)


@pytest.mark.parametrize("start", [
    datetime(2025, 6, 1, 10, 0, 0, 250000, tzinfo=UTC),
    datetime(2025, 12, 31, 23, 59, 30, tzinfo=UTC),  # the entry falls after midnight
    datetime.fromisoformat("2025-06-01T12:00:00.9+02:00"),
])  # fmt: skip
def test_nav_delay_time_of_day(hand_plan, start):
    """NAV_DELAY: param1 -1 and the UTC hour, minute, second of the entry, rounded down."""
    zone = hand_plan.zone("Z1")
    entry_utc = (start + timedelta(seconds=zone.entry)).astimezone(UTC)
    missions = fleet_missions(hand_plan, SamplingParams(sync="delays", start_utc=start))
    delays = []
    for m in missions:
        for k, it in enumerate(m.items):
            if it.command == 93:
                delays.append(it)
                assert m.items[k - 1].command == 16 and m.items[k - 1].param1 == 0.0
                release = m.departure[k]
                assert release <= zone.entry and zone.entry - release < 1.0
    assert len(delays) == 3  # son and both fathers
    for it in delays:
        assert it.frame == 2 and it.param1 == -1.0
        assert (it.param2, it.param3, it.param4) == (
            entry_utc.hour,
            entry_utc.minute,
            entry_utc.second,
        )


def test_tolerance_controls_the_waypoints(hand_plan):
    """A tighter tolerance never gives fewer waypoints, and 0.25 m gives more than 2 m."""
    counts = []
    for tol in (0.25, 0.5, 1.0, 2.0):
        m = uav_mission(hand_plan, hand_plan.uav(3), SamplingParams(tolerance=tol))
        counts.append(sum(1 for it in m.items if it.command == 16))
    assert counts == sorted(counts, reverse=True) and counts[0] > counts[-1]


def _without_trajectory(plan, uav_id):
    uavs = tuple(
        dataclasses.replace(u, trajectory=None) if u.id == uav_id else u for u in plan.uavs
    )
    return dataclasses.replace(plan, uavs=uavs)


def _shift_waypoint(plan, uav_id, index, dx):
    u = plan.uav(uav_id)
    w = u.waypoints[index]
    moved = dataclasses.replace(w, enu=(w.enu[0] + dx, w.enu[1], w.enu[2]))
    wps = (*u.waypoints[:index], moved, *u.waypoints[index + 1 :])
    uavs = tuple(dataclasses.replace(x, waypoints=wps) if x.id == uav_id else x for x in plan.uavs)
    return dataclasses.replace(plan, uavs=uavs)


def test_refusals(hand_plan):
    """A plan the items cannot follow is an ExportError naming the UAV and the reason."""
    with pytest.raises(ExportError, match="UAV 2: the plan has no trajectory"):
        fleet_missions(_without_trajectory(hand_plan, 2), SamplingParams())
    with pytest.raises(
        ExportError, match=r"UAV 1: waypoint 4 \(target T1\) is 0.50 m from the trajectory"
    ):
        fleet_missions(_shift_waypoint(hand_plan, 1, 4, 0.5), SamplingParams())
    with pytest.raises(ExportError, match="must be below the plan's safety margin"):
        fleet_missions(hand_plan, SamplingParams(tolerance=3.0))


def test_sync_margin_that_cannot_be_met(hand_plan):
    """Asking to arrive far ahead of the release refuses with the zone named."""
    start = datetime(2025, 6, 1, 10, 0, 0, tzinfo=UTC)
    with pytest.raises(ExportError, match="sync point of zone 'Z1'"):
        fleet_missions(hand_plan, SamplingParams(sync="delays", start_utc=start, sync_margin=40.0))


@pytest.mark.parametrize(("kwargs", "pattern"), [
    ({"tolerance": 0.0}, "tolerance"),
    ({"firmware": "px5"}, "did you mean 'px4'"),
    ({"alt_frame": "agl"}, "alt_frame"),
    ({"sync": "delays"}, "--start-utc"),
    ({"start_utc": datetime(2025, 6, 1)}, "time zone"),
    ({"acceleration": -1.0}, "acceleration"),
    ({"accept_radius_min": 3.0}, "accept_radius_min"),
    ({"track_margin": 1.0}, "track_margin"),
    ({"stop_hold": 0.0}, "stop_hold"),
])  # fmt: skip
def test_bad_parameters(kwargs, pattern):
    """SamplingParams validates itself with a message naming the option."""
    with pytest.raises(ParameterError, match=pattern):
        SamplingParams(**kwargs)


def _son_stretch(m, zone):
    """Item indices of the son's entry and exit waypoints of ``zone``."""
    i = next(k for k, lab in enumerate(m.labels) if lab.startswith("entry") and zone in lab)
    j = next(
        k for k, lab in enumerate(m.labels) if k > i and lab.startswith("exit") and zone in lab
    )
    return i, j


@pytest.mark.parametrize("seed", range(4))
def test_son_stops_on_its_zone_boundary_and_is_slow_inside(make_hand_plan, seed):
    """The son's entry and exit hold (param1 > 0: the vehicle stops on the boundary) even where
    the plan flies through them, and every leg inside is commanded below v_chall."""
    plan = make_hand_plan(seed)
    son = next(w for w in plan.uav(1).waypoints if w.kind == "entry")
    assert not son.stop  # the hand-made plan passes its zone entry
    m = fleet_missions(plan, SamplingParams())[0]
    i, j = _son_stretch(m, "Z1")
    assert m.items[i].param1 > 0 and m.items[j].param1 > 0
    inside = [it.param2 for it in m.items[i:j] if it.command == 178]
    assert inside and max(inside) <= plan.scenario.challenging_speed


@pytest.mark.parametrize(("firmware", "hold"), [("px4", 0.1), ("ardupilot", 1.0)])
def test_rest_points_get_a_short_hold(make_hand_plan, firmware, hold):
    """A point where the plan is at rest without holding gets the firmware's stop hold, taken
    from the next leg: its arrival stays the plan's."""
    plan = make_hand_plan(1)
    m = fleet_missions(plan, SamplingParams(firmware=firmware))[0]
    i, _ = _son_stretch(m, "Z1")
    entry = next(w for w in plan.uav(1).waypoints if w.kind == "entry")
    assert m.items[i].param1 == pytest.approx(hold)
    assert m.arrival[i] == pytest.approx(entry.arrival)
    assert m.departure[i] == pytest.approx(entry.arrival + hold)


def _climb_through_corner(plan, uid=3):
    """The plan with UAV ``uid``'s top-of-climb and top-of-descent slots made passing corners
    (as a planner that flies through them writes them)."""
    u = plan.uav(uid)
    wps = list(u.waypoints)
    for k in (1, len(wps) - 2):
        wps[k] = dataclasses.replace(wps[k], kind="corner", stop=False)
    uavs = tuple(
        dataclasses.replace(x, waypoints=tuple(wps)) if x.id == uid else x for x in plan.uavs
    )
    return dataclasses.replace(plan, uavs=uavs)


def test_takeoff_to_the_top_of_the_column_whatever_ends_it(hand_plan):
    """A route straight up from the slot whose top is a corner the plan flies through takes
    off to that corner (not a sloped fallback) and lands from the top of its descent."""
    plan = _climb_through_corner(hand_plan)
    m = fleet_missions(plan, SamplingParams())[2]
    top = plan.uav(3).waypoints[1]
    assert m.items[0].command == 22 and m.items[0].z == pytest.approx(top.enu[2])
    assert m.items[-2].z == pytest.approx(plan.uav(3).waypoints[-2].enu[2])
    assert m.extra["follows_plan_from_s"] is None and m.extra["follows_plan_until_s"] is None
    assert not any("slope" in w for w in m.warnings)
