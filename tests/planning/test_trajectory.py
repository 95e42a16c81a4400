"""build_trajectories on real plans: limits, obstacles, synchronisation, roles, JSON, separation."""

from __future__ import annotations

import itertools

import numpy as np
import pytest
from shapely import contains_xy, distance, points

from gcsplan.errors import ParameterError, PlanningError
from gcsplan.planning.model import FleetPlan, UavPlan, Waypoint
from gcsplan.planning.obstacles import ObstacleField
from gcsplan.planning.pipeline import plan_routes
from gcsplan.planning.plan_io import load_plan, plan_to_dict, save_plan
from gcsplan.planning.summary import summarise
from gcsplan.planning.trajectory import TrajectoryParams, build_trajectories
from gcsplan.scenario.model import PlanningParams

CITY_SEEDS = (0, 2, 5, 6, 9, 11)
TOL = TrajectoryParams().collision_tolerance


@pytest.fixture(scope="module")
def built(city_factory):
    """(scenario, input plan, output plan or the PlanningError) per seeded random city."""
    out = {}
    for seed in CITY_SEEDS:
        sc = city_factory(seed, uavs=4)
        plan = plan_routes(sc)
        try:
            out[seed] = (sc, plan, build_trajectories(sc, plan))
        except PlanningError as exc:
            out[seed] = (sc, plan, exc)
    return out


def _ok(built):
    return [(s, p, o) for s, p, o in built.values() if isinstance(o, FleetPlan)]


def test_most_cities_get_trajectories_and_refusals_say_why(built) -> None:
    """Nearly every random city is flown; a refusal names the UAV and what it needs."""
    good = _ok(built)
    assert len(good) >= len(CITY_SEEDS) - 1
    for _, _, o in built.values():
        if isinstance(o, PlanningError):
            assert str(o).startswith("UAV ") and ("needs about" in str(o) or "exceeds" in str(o))


def test_every_waypoint_is_passed_at_its_time(built) -> None:
    """Each trajectory is within 1e-6 m of every waypoint at its arrival and departure."""
    for _, _, out in _ok(built):
        for u in out.uavs:
            tr = u.trajectory
            enu = np.array([w.enu for w in u.waypoints])
            for times in ([w.arrival for w in u.waypoints], [w.departure for w in u.waypoints]):
                assert np.abs(tr.evaluate(np.array(times)) - enu).max() <= 1e-6


def test_limits_hold_on_a_dense_grid(built) -> None:
    """|v| <= v_cruise, |v| <= v_chall for the son in its zone, |a| <= a_max, every 0.01 s."""
    for sc, _, out in _ok(built):
        fleet = sc.fleet
        for u in out.uavs:
            tr = u.trajectory
            t = np.arange(tr.start_time, tr.end_time, 0.01)
            v = np.linalg.norm(tr.evaluate(t, 1), axis=1)
            a = np.linalg.norm(tr.evaluate(t, 2), axis=1)
            assert v.max() <= fleet.cruise_speed + 1e-9
            assert a.max() <= fleet.max_acceleration + 1e-9
            # The reported maxima are refined peaks: never below what any sample shows.
            assert v.max() <= u.max_speed * (1 + 1e-9) <= fleet.cruise_speed * (1 + 1e-9)
            assert a.max() <= u.max_acceleration * (1 + 1e-9)
            assert u.max_acceleration <= fleet.max_acceleration * (1 + 1e-9)
            assert u.max_speed == pytest.approx(v.max(), rel=1e-2)
            for z in out.zones:
                if z.son == u.id:
                    inside = (t >= z.entry) & (t <= z.exit)
                    assert v[inside].max() <= fleet.challenging_speed + 1e-9


def test_no_trajectory_enters_what_blocks_it(built) -> None:
    """Samples 0.2 m apart stay out of inflated obstacles, foreign zones and the ground."""
    for sc, _, out in _ok(built):
        field = ObstacleField.from_scenario(sc)
        sons = {z.id: z.son for z in out.zones if z.son is not None}
        for u in out.uavs:
            tr = u.trajectory
            t = np.arange(tr.start_time, tr.end_time, 0.2 / sc.fleet.cruise_speed)
            p = tr.evaluate(t)
            assert p[:, 2].min() >= -1e-6
            inside = field.inside(p, u.id, sons)
            if inside.any():
                assert -field.clearance(p[inside], u.id, sons).min() <= TOL + 1e-9


def _sync_times(u):
    """(kind, zone, arrival, departure) of a UAV's zone entries and (arrival) exits."""
    return [
        (w.kind, w.zone, w.arrival, w.departure if w.kind == "entry" else None)
        for w in u.waypoints
        if w.kind in ("entry", "exit")
    ]


def test_sync_times_never_move(built) -> None:
    """Zone entry/exit times of son and fathers are those of the input plan, bit for bit; a
    side father holds its point from the entry to the exit; waypoints keep their places."""
    for _, plan, out in _ok(built):
        assert [(z.id, z.entry, z.exit) for z in out.zones] == [
            (z.id, z.entry, z.exit) for z in plan.zones
        ]
        hover = {(f.uav, z.id) for z in plan.zones for f in z.fathers if f.mode == "hover"}
        for before, after in zip(plan.uavs, out.uavs, strict=True):
            assert _sync_times(before) == _sync_times(after)
            for w in after.waypoints:
                if w.kind == "father" and (after.id, w.zone) in hover:
                    zp = out.zone(w.zone)
                    assert w.arrival <= zp.entry and w.departure == zp.exit
            kept = [w for w in after.waypoints if w.kind != "vertex"]
            assert [(w.kind, w.id, w.enu[:2]) for w in kept] == [
                (w.kind, w.id, w.enu[:2]) for w in before.waypoints
            ]
            # only separation lifts change altitudes, and only upwards
            assert all(a.enu[2] >= b.enu[2] for a, b in zip(kept, before.waypoints, strict=True))


def test_son_in_its_zone_and_fathers_at_their_points_together(built) -> None:
    """Over [entry, exit] the son is inside its zone and each father at or over its point."""
    checked = 0
    for sc, _, out in _ok(built):
        for z in out.zones:
            if z.son is None:
                continue
            zone = sc.zone(z.id)
            t = np.linspace(z.entry, z.exit, 2001)
            son = out.uav(z.son).trajectory.evaluate(t)
            outside = ~contains_xy(zone.footprint, son[:, 0], son[:, 1])
            off = distance(zone.footprint, points(son[outside, :2])) if outside.any() else [0.0]
            assert np.max(off) <= 0.5  # the entry and exit points lie on the boundary
            assert son[:, 2].max() <= zone.ceiling + 1e-6
            for f in z.fathers:
                tr = out.uav(f.uav).trajectory
                if f.mode == "hover":
                    assert np.abs(tr.evaluate(t) - np.asarray(f.point)).max() <= 1e-6
                else:
                    w = next(
                        w for w in out.uav(f.uav).waypoints if w.kind == "father" and w.zone == z.id
                    )
                    assert z.entry <= w.arrival <= z.exit
                    assert np.abs(tr.evaluate(w.arrival) - np.asarray(f.point)).max() <= 1e-6
            checked += 1
    assert checked >= 3


def test_plan_json_round_trip_is_exact(built, tmp_path) -> None:
    """save_plan then load_plan gives the same dictionary and the same trajectories."""
    for i, (_, _, out) in enumerate(_ok(built)):
        path = save_plan(out, tmp_path / f"plan{i}.json")
        back = load_plan(path)
        assert plan_to_dict(back) == plan_to_dict(out)
        for a, b in zip(out.uavs, back.uavs, strict=True):
            assert np.array_equal(a.trajectory.coefficients, b.trajectory.coefficients)
            assert np.array_equal(a.trajectory.knots, b.trajectory.knots)


def test_separation_matches_a_brute_force_check(built) -> None:
    """min_separation is the closest approach of any two UAVs, and at least the required one."""
    for sc, _, out in _ok(built):
        t = np.arange(0.0, out.mission_time, 0.01)
        pos = [u.trajectory.evaluate(t) for u in out.uavs]
        brute = min(
            np.linalg.norm(pos[i] - pos[j], axis=1).min()
            for i in range(len(pos))
            for j in range(i + 1, len(pos))
        )
        assert out.min_separation <= brute + 1e-9
        assert out.min_separation >= brute - 0.1
        assert brute >= sc.planning.separation - 1e-6
        assert out.metrics["separation"]["required"] == sc.planning.separation
        assert out.timings["trajectory"] > 0
        assert out.mission_time == max(u.flight_time for u in out.uavs)
        assert all(u.flight_time == u.trajectory.end_time for u in out.uavs)


def _hand_plan(sc, uavs) -> FleetPlan:
    return FleetPlan(scenario=summarise(sc), uavs=tuple(uavs), zones=(), mission_time=0.0)


def _uav(uid, pts, speed=4.0, hold_first=0.0) -> UavPlan:
    t, wps = hold_first, [Waypoint("slot", tuple(map(float, pts[0])), 0.0, hold_first, stop=True)]
    for a, b in itertools.pairwise(pts):
        t += float(np.linalg.norm(np.subtract(b, a))) / speed
        wps.append(
            Waypoint("slot" if b[2] == 0 else "corner", tuple(map(float, b)), t, t, stop=b[2] == 0)
        )
    return UavPlan(uid, tuple(wps), 0.0, t, tuple(map(float, pts[0])))


def test_crossing_uavs_are_kept_apart(scenario_factory) -> None:
    """Two UAVs planned through one point at one time pass it at different times instead."""
    sc = scenario_factory([(50.0, 0.0, 20.0)], uavs=2)
    a = _uav(1, [(-40, 0, 0), (-40, 0, 20), (40, 0, 20), (40, 0, 0)])
    b = _uav(2, [(0, -40, 0), (0, -40, 20), (0, 40, 20), (0, 40, 0)])
    plan = _hand_plan(sc, [a, b])
    raw = [
        build_trajectories(sc, _hand_plan(sc, [u])).uav(u.id).trajectory
        for u in (a, b)
    ]
    t = np.arange(0.0, 40.0, 0.05)
    assert np.linalg.norm(raw[0].evaluate(t) - raw[1].evaluate(t), axis=1).min() < 0.5
    out = build_trajectories(sc, plan)
    assert out.min_separation >= sc.planning.separation
    assert out.metrics["separation"]["moves"] >= 1
    assert out.metrics["separation"]["uavs"] in ([1, 2], [2, 1])
    tt = np.arange(0.0, out.mission_time, 0.01)
    gap = np.linalg.norm(
        out.uav(1).trajectory.evaluate(tt) - out.uav(2).trajectory.evaluate(tt), axis=1
    )
    assert gap.min() >= sc.planning.separation - 1e-6


def test_required_separation_is_a_parameter(scenario_factory) -> None:
    """A larger min_separation keeps the same two UAVs farther apart."""
    planning = PlanningParams(min_separation=8.0)
    sc = scenario_factory([(50.0, 0.0, 20.0)], uavs=2, planning=planning)
    a = _uav(1, [(-40, 0, 0), (-40, 0, 20), (40, 0, 20), (40, 0, 0)])
    b = _uav(2, [(0, -40, 0), (0, -40, 20), (0, 40, 20), (0, 40, 0)])
    out = build_trajectories(sc, _hand_plan(sc, [a, b]))
    assert out.min_separation >= 8.0
    assert out.metrics["separation"]["required"] == 8.0


def test_idle_uav_keeps_no_trajectory_but_counts_for_separation(scenario_factory) -> None:
    """A UAV that never leaves its slot: trajectory None, zero maxima, still in the separation."""
    sc = scenario_factory([(50.0, 0.0, 20.0)], uavs=2)
    flying = _uav(1, [(0, 0, 0), (0, 0, 20), (60, 0, 20), (60, 0, 0)])
    idle = UavPlan(
        2, (Waypoint("slot", (60.0, 5.0, 0.0), 0.0, 0.0, stop=True),), 0.0, 0.0, (60.0, 5.0, 0.0)
    )
    out = build_trajectories(sc, _hand_plan(sc, [flying, idle]))
    assert out.uav(2).trajectory is None and out.uav(2).max_speed == 0.0
    assert out.min_separation == pytest.approx(5.0, abs=1e-6)  # landing next to it


def test_landing_next_to_a_parked_uav_is_refused(scenario_factory) -> None:
    """A UAV that lands 1 m from a parked one: PlanningError naming both, nothing to re-time."""
    sc = scenario_factory([(50.0, 0.0, 20.0)], uavs=2)
    flying = _uav(1, [(0, 0, 0), (0, 0, 20), (60, 0, 20), (60, 0, 0)])
    idle = UavPlan(
        2, (Waypoint("slot", (60.0, 1.0, 0.0), 0.0, 0.0, stop=True),), 0.0, 0.0, (60.0, 1.0, 0.0)
    )
    with pytest.raises(PlanningError, match=r"UAV 1 and UAV 2 stand 1\.00 m apart after landing"):
        build_trajectories(sc, _hand_plan(sc, [flying, idle]))


@pytest.mark.parametrize(
    ("field", "value", "match"),
    [
        ("sample_spacing", 0.8, "sample_spacing"),
        ("sample_spacing", 0.0, "sample_spacing"),
        ("collision_tolerance", -0.1, "collision_tolerance"),
        ("separation_step", 0.5, "separation_step"),
        ("max_retimes", 0, "max_retimes"),
        ("speed_design", 1.2, "speed_design"),
        ("min_cruise", 0.0, "min_cruise"),
    ],
)
def test_bad_parameters_are_refused(field, value, match) -> None:
    """TrajectoryParams refuses values outside their ranges, naming the field."""
    with pytest.raises(ParameterError, match=match):
        TrajectoryParams(**{field: value})
