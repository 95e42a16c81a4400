"""The flight check on tracks made from the hand-made plan: perfect, late, fast, off-route."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from gcsplan.errors import ParameterError
from gcsplan.planning.model import FleetPlan, UavPlan, Waypoint
from mission_export.sim.check import CheckParams, check_flight
from mission_export.sim.table import format_check
from mission_export.sim.telemetry import Track


def _track(u: UavPlan, rng: np.random.Generator, max_gap: float = 0.5, shift: float = 0.0):
    """The planned trajectory sampled at irregular times, optionally flown ``shift`` s late."""
    tr = u.trajectory
    assert tr is not None
    gaps = rng.uniform(0.02, max_gap, int(tr.end_time / 0.02) + 10)
    t = np.concatenate([[-1.0], np.cumsum(gaps)])
    t = t[t <= tr.end_time + 3.0]
    return Track(u.id, t + shift, tr.evaluate(t), tr.evaluate(t, 1))


def _tracks(plan: FleetPlan, seed: int, **kw: float) -> dict[int, Track]:
    rng = np.random.default_rng(seed)
    return {u.id: _track(u, rng, **kw) for u in plan.uavs}


def _all_down(plan: FleetPlan) -> dict[int, bool]:
    return {u.id: True for u in plan.uavs}


def _dense_hover(u: UavPlan, point: np.ndarray, radius: float, lo: float, hi: float):
    """First and last time within ``radius`` of ``point`` around [lo, hi], 1 ms steps."""
    tr = u.trajectory
    assert tr is not None
    t = np.arange(lo - 20.0, hi + 20.0, 1e-3)
    near = np.flatnonzero(np.linalg.norm(tr.evaluate(t) - point, axis=1) <= radius)
    return t[near[0]], t[near[-1]]


@pytest.mark.parametrize("seed", range(4))
def test_flying_the_plan_itself_meets_the_plan(make_hand_plan, seed: int) -> None:
    """Tracks sampled from the planned trajectories: zone times as planned, targets reached."""
    plan = make_hand_plan(seed)
    z = plan.zone("Z1")
    params = CheckParams()
    check = check_flight(plan, _tracks(plan, seed), _all_down(plan), params)
    rows = {r.uav: r for r in check.zones}
    assert set(rows) == {z.son, *z.father_ids}
    # Samples up to 0.5 s apart joined by straight chords: crossings within a few hundredths.
    # Son and flyover father cross the zone's boundary at the entry and exit waypoints.
    for uav in (1, 3):
        assert rows[uav].flown_in == pytest.approx(z.entry, abs=0.03)
        assert rows[uav].flown_out == pytest.approx(z.exit, abs=0.03)
    # The hover father's arrival within the radius, from a dense search on the trajectory.
    father = next(f for f in z.fathers if f.mode == "hover")
    lo, hi = _dense_hover(
        plan.uav(father.uav), np.array(father.point), params.father_radius, z.entry, z.exit
    )
    assert rows[father.uav].role == "hover father"
    assert rows[father.uav].flown_in == pytest.approx(lo, abs=0.03)
    assert rows[father.uav].flown_out == pytest.approx(hi, abs=0.03)
    # ... and it is judged against the plan's own visit of that sphere, not against the
    # start and end of its hold (the trajectory leaves the sphere after the hold ends).
    assert rows[father.uav].planned_in == pytest.approx(lo, abs=0.03)
    assert rows[father.uav].planned_out == pytest.approx(hi, abs=0.03)
    assert all(abs(r.flown_in - r.planned_in) < 0.05 for r in check.zones)
    assert all(abs(r.flown_out - r.planned_out) < 0.05 for r in check.zones)
    assert all(r.ok for r in check.zones)
    assert [(t.uav, t.target) for t in check.targets] == [(1, "T1"), (2, "T2")]
    assert all(t.ok and t.miss < 1e-6 for t in check.targets)
    assert all(s.max_speed <= plan.uav(s.uav).max_speed + 1e-9 for s in check.speeds)  # type: ignore[operator]
    assert all(s.ok for s in check.speeds)


def test_late_father_fails_with_its_delay(hand_plan) -> None:
    """The hover father flown 7 s late fails by +7 s at entry and exit; the others pass."""
    tracks = _tracks(hand_plan, 1)
    u2 = hand_plan.uav(2)
    tracks[2] = _track(u2, np.random.default_rng(9), shift=7.0)
    late = check_flight(hand_plan, tracks, _all_down(hand_plan))
    good = check_flight(hand_plan, _tracks(hand_plan, 1), _all_down(hand_plan))
    row = next(r for r in late.zones if r.uav == 2)
    ref = next(r for r in good.zones if r.uav == 2)
    assert not row.ok
    assert row.flown_in - ref.flown_in == pytest.approx(7.0, abs=0.05)  # type: ignore[operator]
    assert row.flown_out - ref.flown_out == pytest.approx(7.0, abs=0.05)  # type: ignore[operator]
    assert all(r.ok for r in late.zones if r.uav != 2)
    assert any("zone Z1: uav2 (hover father) entry +" in f for f in late.failures())


def test_father_never_at_its_point(hand_plan) -> None:
    """A hover father 5 m off its point is 'not there' and fails."""
    tracks = _tracks(hand_plan, 2)
    tr = tracks[2]
    tracks[2] = Track(2, tr.t, tr.position + np.array([0.0, 5.0, 0.0]), tr.velocity)
    check = check_flight(hand_plan, tracks, _all_down(hand_plan))
    row = next(r for r in check.zones if r.uav == 2)
    assert row.flown_in is None and not row.ok
    assert "not there" in row.describe()


def test_speeds_against_the_limits(hand_plan) -> None:
    """Velocities 1.5 times the plan's exceed the cruise speed and, for the son, the zone speed."""
    tracks = _tracks(hand_plan, 3)
    fast = {k: Track(k, t.t, t.position, 1.5 * t.velocity) for k, t in tracks.items()}
    check = check_flight(hand_plan, fast, _all_down(hand_plan))
    s = hand_plan.scenario
    for row in check.speeds:
        planned = hand_plan.uav(row.uav).max_speed
        assert row.max_speed == pytest.approx(1.5 * planned, rel=0.02)  # type: ignore[operator]
        assert row.ok == (row.max_speed <= s.cruise_speed * 1.02 and row.zone_speed is None)
    son = next(r for r in check.speeds if r.uav == 1)
    assert son.zone_limit == s.challenging_speed
    assert son.zone_speed is not None and son.zone_speed > s.challenging_speed * 1.02
    assert any("inside its zone" in f for f in check.failures())


def test_obstacle_intrusion_is_measured(hand_plan) -> None:
    """UAV 1 of the hand-made plan crosses no-fly zone N2's 3 m margin: the check names it.

    Reference: N2 is the square 77..84 x 46..53 m up to 15 m; inflated by 3 m it is
    74..87 x 43..56 up to 18 m, and the depth of a point inside is its distance to the
    nearest face.
    """
    tracks = _tracks(hand_plan, 4, max_gap=0.1)
    check = check_flight(hand_plan, tracks, _all_down(hand_plan))
    row = next(o for o in check.obstacles if o.uav == 1)
    p = tracks[1].position
    depth = np.min(
        np.stack([p[:, 0] - 74, 87 - p[:, 0], p[:, 1] - 43, 56 - p[:, 1], 18 - p[:, 2]]), axis=0
    )
    assert depth.max() > 0.5  # the reference says the track goes in
    assert row.obstacle == "N2"
    assert -row.clearance == pytest.approx(depth.max(), abs=1e-6)
    assert not row.ok
    assert all(o.ok for o in check.obstacles if o.uav != 1)


def _straight(points: list[tuple[float, float, float]], speed: float, uav: int) -> Track:
    """A track along a polyline at constant speed, sampled every 0.2 s."""
    pts = np.asarray(points, dtype=float)
    seg = np.linalg.norm(np.diff(pts, axis=0), axis=1)
    s_knots = np.concatenate([[0.0], np.cumsum(seg)])
    t = np.arange(0.0, s_knots[-1] / speed, 0.2)
    s = t * speed
    p = np.column_stack([np.interp(s, s_knots, pts[:, k]) for k in range(3)])
    return Track(uav, t, p, np.gradient(p, t, axis=0))


def test_targets_must_be_reached_in_order(hand_plan) -> None:
    """A UAV that visits its targets in the other order misses the second one it was given."""
    t1, t2 = hand_plan.scenario.targets["T1"], hand_plan.scenario.targets["T2"]
    home = hand_plan.uav(1).home

    def with_targets(order: tuple[str, str]) -> FleetPlan:
        u1 = hand_plan.uav(1)
        wps = (
            u1.waypoints[0],
            *(
                Waypoint("target", hand_plan.scenario.targets[k], 10.0 * (i + 1), 10.0 * (i + 1), k)
                for i, k in enumerate(order)
            ),
            u1.waypoints[-1],
        )
        uavs = tuple(replace(u, waypoints=wps) if u.id == 1 else u for u in hand_plan.uavs)
        return replace(hand_plan, uavs=uavs)

    tracks = _tracks(hand_plan, 5)
    tracks[1] = _straight([home, t1, t2, home], 3.0, 1)
    in_order = check_flight(with_targets(("T1", "T2")), tracks, _all_down(hand_plan))
    swapped = check_flight(with_targets(("T2", "T1")), tracks, _all_down(hand_plan))
    mine = [t for t in in_order.targets if t.uav == 1]
    assert [t.ok for t in mine] == [True, True]
    assert mine[0].flown < mine[1].flown  # type: ignore[operator]
    mine = [t for t in swapped.targets if t.uav == 1]
    assert [t.target for t in mine] == ["T2", "T1"]
    assert [t.ok for t in mine] == [True, False]
    assert "target T1 not reached" in " ".join(swapped.failures())


def test_landing_and_missing_tracks(hand_plan) -> None:
    """Not disarmed, or a track that ends in the air, fails the landing; no track is an error."""
    tracks = _tracks(hand_plan, 6)
    check = check_flight(hand_plan, tracks, {1: True, 2: False, 3: True})
    rows = {r.uav: r for r in check.landings}
    assert rows[1].ok and not rows[2].ok and rows[3].ok
    assert rows[1].flown == pytest.approx(hand_plan.uav(1).flight_time, abs=1.0)
    cut = tracks[3]
    half = len(cut) // 2
    tracks[3] = Track(3, cut.t[:half], cut.position[:half], cut.velocity[:half])
    check = check_flight(hand_plan, tracks, _all_down(hand_plan))
    assert next(r for r in check.landings if r.uav == 3).flown is None
    assert "uav3: did not land" in " ".join(check.failures())
    del tracks[2]
    with pytest.raises(ParameterError, match=r"no track for UAVs \[2\]"):
        check_flight(hand_plan, tracks, _all_down(hand_plan))


def test_table_says_what_failed(hand_plan) -> None:
    """The printed check has a row per zone member and ends with the failures, or PASSED."""
    tracks = _tracks(hand_plan, 7)
    text = format_check(check_flight(hand_plan, tracks, _all_down(hand_plan)), "© X")
    assert text.count("\nZ1 ") == 3
    assert "check FAILED" in text and "inside N2" in text  # the fixture's known intrusion
    assert text.rstrip().endswith("data: © X")
    clean = CheckParams(clearance_tolerance=10.0)
    text = format_check(check_flight(hand_plan, tracks, _all_down(hand_plan), clean))
    assert "check PASSED" in text
