"""plan_mission on both shipped scenarios over fleet sizes, and on seeded random cities:
every plan flies within every limit, clear of obstacles, synchronised, separated.

The default run covers a few fleet sizes and seeds; ``GCSPLAN_FULL_SWEEP=1`` runs every m
from 3 to 20 on both shipped scenarios and 48 random cities (bench/trajectory.py --sweep
prints the same sweep as a table).
"""

from __future__ import annotations

import os
from collections import Counter
from dataclasses import replace

import numpy as np
import pytest
from shapely import contains_xy, distance, points

from gcsplan.planning.obstacles import ObstacleField
from gcsplan.planning.pipeline import plan_mission
from gcsplan.planning.plan_io import load_plan, plan_to_dict, save_plan
from gcsplan.planning.trajectory import TrajectoryParams
from gcsplan.scenario.load import load_scenario

FULL = os.environ.get("GCSPLAN_FULL_SWEEP") == "1"
FLEETS = tuple(range(3, 21)) if FULL else (3, 4, 8, 20)
SEEDS = tuple(range(48)) if FULL else (1, 6, 11, 14, 19, 27, 44, 83)
TOL = TrajectoryParams().collision_tolerance


def city_case(city_factory, seed: int):
    """A seeded random city: 10-30 targets, 3-10 UAVs, one to three zones."""
    n = (10, 16, 24, 30)[seed % 4]
    m = (3, 5, 7, 10)[(seed // 4) % 4]
    altitude = (12.0, 40.0) if seed % 2 == 0 else 20.0
    return city_factory(seed, n_targets=n, uavs=m, n_zones=1 + seed % 3, altitude=altitude)


def check_flyable(sc, plan, tmp_path) -> None:
    """Every property a plan handed to the exporter must have (independent dense checks)."""
    fleet = sc.fleet
    # every target served exactly once
    assert Counter(t for u in plan.uavs for t in u.target_ids) == Counter(t.id for t in sc.targets)
    field = ObstacleField.from_scenario(sc)
    sons = {z.id: z.son for z in plan.zones if z.son is not None}
    end = max(u.flight_time for u in plan.uavs)
    clock = np.arange(0.0, end + 0.02, 0.02)
    where = []
    for u in plan.uavs:
        tr = u.trajectory
        if tr is None:
            where.append(np.broadcast_to(np.asarray(u.home, dtype=float), (clock.size, 3)))
            continue
        where.append(tr.evaluate(clock))
        # limits, every 0.01 s
        t = np.arange(tr.start_time, tr.end_time, 0.01)
        v = np.linalg.norm(tr.evaluate(t, 1), axis=1)
        a = np.linalg.norm(tr.evaluate(t, 2), axis=1)
        assert v.max() <= fleet.cruise_speed + 1e-9, (u.id, v.max())
        assert a.max() <= fleet.max_acceleration + 1e-9, (u.id, a.max())
        for z in plan.zones:
            if z.son == u.id:
                inside = (t >= z.entry) & (t <= z.exit)
                assert v[inside].max() <= fleet.challenging_speed + 1e-9, (u.id, z.id)
        # obstacles and foreign zones, every 0.2 m of flight
        tp = np.arange(tr.start_time, tr.end_time, 0.2 / fleet.cruise_speed)
        p = tr.evaluate(tp)
        assert p[:, 2].min() >= -1e-6
        inside = field.inside(p, u.id, sons)
        if inside.any():
            assert -field.clearance(p[inside], u.id, sons).min() <= TOL + 1e-9, u.id
        # the waypoints are passed at their times
        enu = np.array([w.enu for w in u.waypoints])
        for times in ([w.arrival for w in u.waypoints], [w.departure for w in u.waypoints]):
            assert np.abs(tr.evaluate(np.array(times)) - enu).max() <= 1e-6
    # synchronisation: exact times, son in its zone, side fathers at their points
    for z in plan.zones:
        if z.son is None:
            continue
        son = plan.uav(z.son)
        ent = [w for w in son.waypoints if w.kind == "entry" and w.zone == z.id]
        ext = [w for w in son.waypoints if w.kind == "exit" and w.zone == z.id]
        assert len(ent) == len(ext) == 1
        assert abs(ent[0].arrival - z.entry) <= 1e-9 and abs(ext[0].arrival - z.exit) <= 1e-9
        zone = sc.zone(z.id)
        t = np.linspace(z.entry, z.exit, 801)
        ps = son.trajectory.evaluate(t)
        out = ~contains_xy(zone.footprint, ps[:, 0], ps[:, 1])
        if out.any():
            assert np.max(distance(zone.footprint, points(ps[out, :2]))) <= 0.5
        for f in z.fathers:
            u = plan.uav(f.uav)
            if f.mode == "hover":
                fw = next(w for w in u.waypoints if w.kind == "father" and w.zone == z.id)
                assert fw.arrival <= z.entry + 1e-9 and abs(fw.departure - z.exit) <= 1e-9
                assert np.abs(u.trajectory.evaluate(t) - np.asarray(f.point)).max() <= 1e-6
            else:
                e = next(w for w in u.waypoints if w.kind == "entry" and w.zone == z.id)
                x = next(w for w in u.waypoints if w.kind == "exit" and w.zone == z.id)
                assert abs(e.arrival - z.entry) <= 1e-9 and abs(x.arrival - z.exit) <= 1e-9
    # separation: all pairs, parked UAVs included, every 0.02 s
    required = sc.planning.separation
    pos = np.stack(where)
    closest = np.inf
    for i in range(len(plan.uavs)):
        for j in range(i + 1, len(plan.uavs)):
            closest = min(closest, float(np.linalg.norm(pos[i] - pos[j], axis=1).min()))
    if len(plan.uavs) > 1:
        assert closest >= required - 1e-9, closest
        assert required - 1e-9 <= plan.min_separation <= closest + 1e-9
    # the exporter gets exactly this back from the file
    back = load_plan(save_plan(plan, tmp_path / f"{sc.name}-{len(plan.uavs)}.json"))
    assert plan_to_dict(back) == plan_to_dict(plan)


@pytest.mark.parametrize("name", ["paper-synthetic", "helsinki-centre"])
@pytest.mark.parametrize("uavs", FLEETS)
def test_shipped_scenarios_fly_at_every_fleet_size(name, uavs, tmp_path) -> None:
    """Both shipped scenarios plan and fly for fleets of 3 to 20 (a few by default)."""
    sc = load_scenario(name).with_uavs(uavs)
    check_flyable(sc, plan_mission(sc), tmp_path)


def test_a_larger_required_separation_is_kept(tmp_path) -> None:
    """min_separation = 8 m on helsinki-centre with 5 UAVs: slots spaced for it, kept apart."""
    sc = load_scenario("helsinki-centre").with_uavs(5)
    sc = replace(sc, planning=replace(sc.planning, min_separation=8.0))
    plan = plan_mission(sc)
    assert plan.min_separation >= 8.0
    check_flyable(sc, plan, tmp_path)


@pytest.mark.parametrize("seed", SEEDS)
def test_random_cities_fly(seed, city_factory, tmp_path) -> None:
    """Seeded random cities (10-30 targets, 3-10 UAVs, zones with one or two fathers) fly."""
    sc = city_case(city_factory, seed)
    check_flyable(sc, plan_mission(sc), tmp_path)


# Random targets in paper-synthetic's district (the paper's Table 4 experiment) with large
# fleets, improvement on. Each of these was refused by the trajectory stage before father
# points and slots stopped being waypoints of other UAVs' paths, re-timings could span
# several stops, and flown-through corners packed between profile knots could become stops.
DISTRICT = ((38, 20, 1),)


@pytest.mark.parametrize(("targets", "uavs", "seed"), DISTRICT)
def test_larger_district_missions_fly(targets, uavs, seed, district_factory, tmp_path) -> None:
    """Seeded random-target district missions with 15-20 UAVs plan without refusal and
    fly within every limit, synchronised and min_separation apart (checked densely)."""
    sc = district_factory(load_scenario("paper-synthetic"), targets, uavs, seed)
    check_flyable(sc, plan_mission(sc, improve=True), tmp_path)
