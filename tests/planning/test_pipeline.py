"""plan_routes on seeded random cities: the rules of Sections 4-5 hold on every plan."""

from __future__ import annotations

import itertools
from collections import Counter

import numpy as np
import pytest

from gcsplan.errors import PlanningError
from gcsplan.planning.obstacles import ObstacleField
from gcsplan.planning.pipeline import plan_routes
from gcsplan.planning.plan_io import plan_to_dict

SEEDS = range(16)


@pytest.fixture(scope="module")
def plans(city_factory):
    """(scenario, plan) for seeded random cities, flat and with varied altitudes."""
    out = []
    for seed in SEEDS:
        sc = city_factory(seed, n_targets=10, uavs=3 + seed % 3,
                          altitude=(12.0, 45.0) if seed % 2 else 20.0)
        out.append((sc, plan_routes(sc)))
    return out


def _legs(u):
    p = np.array([w.enu for w in u.waypoints])
    return p[:-1], p[1:]


def test_every_target_served_exactly_once(plans):
    """Each target id appears in exactly one route, once."""
    for sc, plan in plans:
        served = Counter(t for u in plan.uavs for t in u.target_ids)
        assert served == Counter(t.id for t in sc.targets)


def test_zone_roles(plans):
    """A zone with targets has one son and exactly r_c distinct fathers, none the son."""
    for sc, plan in plans:
        for z in sc.zones:
            zp = plan.zone(z.id)
            if not z.target_ids:
                assert zp.son is None and zp.fathers == () and zp.entry is None
                continue
            assert zp.son is not None
            ids = zp.father_ids
            assert len(ids) == z.fathers == len(set(ids))
            assert zp.son not in ids
            son = plan.uav(zp.son)
            assert set(z.target_ids) <= set(son.target_ids)


def test_only_the_son_enters_and_nobody_enters_an_obstacle(plans):
    """Every leg is clear of inflated obstacles, and of every zone its UAV is not son of."""
    for sc, plan in plans:
        field = ObstacleField.from_scenario(sc)
        sons = {z.id: z.son for z in plan.zones if z.son is not None}
        for u in plan.uavs:
            if len(u.waypoints) < 2:
                continue
            a, b = _legs(u)
            ok = field.segments_clear(a, b, uav=u.id, sons=sons)
            assert ok.all(), (sc.name, u.id, field.blocking(a, b, u.id, sons))


def test_son_and_fathers_share_entry_and_exit_times(plans):
    """Son and flyover fathers reach their entry at the zone's entry time and their exit at
    its exit time, to 1e-9 s; a side father holds its point over the whole interval."""
    for _, plan in plans:
        for zp in plan.zones:
            if zp.son is None:
                continue
            son = plan.uav(zp.son)
            ent = [w for w in son.waypoints if w.kind == "entry" and w.zone == zp.id]
            ext = [w for w in son.waypoints if w.kind == "exit" and w.zone == zp.id]
            assert len(ent) == len(ext) == 1
            assert abs(ent[0].arrival - zp.entry) <= 1e-9 and ent[0].departure == ent[0].arrival
            assert abs(ext[0].arrival - zp.exit) <= 1e-9
            assert ent[0].stop and ext[0].stop
            for f in zp.fathers:
                wps = plan.uav(f.uav).waypoints
                fw = [w for w in wps if w.kind == "father" and w.zone == zp.id]
                assert len(fw) == 1
                if f.mode == "hover":
                    assert fw[0].arrival <= zp.entry + 1e-9
                    assert abs(fw[0].departure - zp.exit) <= 1e-9
                    assert fw[0].stop
                else:
                    e = [w for w in wps if w.zone == zp.id and w.kind == "entry"]
                    x = [w for w in wps if w.zone == zp.id and w.kind == "exit"]
                    assert len(e) == len(x) == 1 and e[0].stop and x[0].stop
                    assert abs(e[0].arrival - zp.entry) <= 1e-9 and e[0].hold == 0
                    assert abs(x[0].arrival - zp.exit) <= 1e-9
                    assert e[0].departure <= fw[0].arrival <= fw[0].departure <= x[0].arrival


def test_mean_speeds(plans):
    """Inside its zone the son averages v_chall/2; no leg's mean speed exceeds v_cruise/2."""
    for sc, plan in plans:
        cap = sc.fleet.cruise_speed / 2
        v_in = sc.fleet.challenging_speed / 2
        for zp in plan.zones:
            if zp.son is None:
                continue
            wps = plan.uav(zp.son).waypoints
            i = next(k for k, w in enumerate(wps) if w.kind == "entry" and w.zone == zp.id)
            j = next(k for k, w in enumerate(wps) if w.kind == "exit" and w.zone == zp.id)
            p = np.array([w.enu for w in wps[i : j + 1]])
            dist = np.linalg.norm(np.diff(p, axis=0), axis=1).sum()
            hold = sum(w.hold for w in wps[i + 1 : j])
            assert dist / (zp.exit - zp.entry - hold) == pytest.approx(v_in, rel=1e-9)
        for u in plan.uavs:
            for w0, w1 in itertools.pairwise(u.waypoints):
                d = np.linalg.norm(np.subtract(w1.enu, w0.enu))
                dt = w1.arrival - w0.departure
                assert d > 1e-9  # no zero-length legs
                assert dt > 0
                assert d / dt <= cap * (1 + 1e-9)


def test_times_are_consistent(plans):
    """Times never decrease, start at 0 on the ground slot and end on it; holds are services."""
    for sc, plan in plans:
        service = {t.id: t.service_time for t in sc.targets}
        for u in plan.uavs:
            w = u.waypoints
            assert w[0].kind == "slot" and w[0].arrival == 0.0 and w[0].enu == u.home
            assert w[-1].kind == "slot" and w[-1].enu == u.home and u.home[2] == 0.0
            assert u.flight_time == w[-1].arrival
            for a in w:
                assert a.departure >= a.arrival
                if a.kind == "target":
                    assert a.stop and a.hold == pytest.approx(service[a.id], abs=1e-9)
            for a, b in itertools.pairwise(w):
                assert b.arrival > a.departure
        assert plan.mission_time == max(u.flight_time for u in plan.uavs)


def _proper_cross(p, q, r, s):
    """Brute force: do 2D segments pq and rs cross at a point interior to both (1 mm)?"""

    def orient(a, b, c):
        return (b[0] - a[0]) * (c[1] - a[1]) - (b[1] - a[1]) * (c[0] - a[0])

    d1, d2 = orient(r, s, p), orient(r, s, q)
    d3, d4 = orient(p, q, r), orient(p, q, s)
    if not (d1 * d2 < 0 and d3 * d4 < 0):
        return None
    t = d1 / (d1 - d2)
    u = d3 / (d3 - d4)
    lp, lr = np.hypot(q[0] - p[0], q[1] - p[1]), np.hypot(s[0] - r[0], s[1] - r[1])
    if min(t, 1 - t) * lp < 1e-3 or min(u, 1 - u) * lr < 1e-3:
        return None
    return p[2] + t * (q[2] - p[2]), r[2] + u * (s[2] - r[2])


def test_no_two_routes_cross(plans):
    """No two UAV paths cross in plan view where they are within the margin vertically."""
    for sc, plan in plans:
        for u, v in itertools.combinations(plan.uavs, 2):
            for a, b in itertools.pairwise(u.waypoints):
                for c, d in itertools.pairwise(v.waypoints):
                    z = _proper_cross(a.enu, b.enu, c.enu, d.enu)
                    if z is not None:
                        assert abs(z[0] - z[1]) >= sc.planning.safety_margin, (sc.name, u.id, v.id)


def test_deterministic(plans):
    """Planning the same scenario twice gives the same plan (timings aside)."""
    sc, plan = plans[3]
    again = plan_routes(sc)
    a, b = plan_to_dict(plan), plan_to_dict(again)
    a.pop("timings")
    b.pop("timings")
    assert a == b


def test_improvement_never_lengthens_the_longest_route(plans):
    """The local search never lengthens the longest route it starts from."""
    for _, plan in plans:
        m = plan.metrics
        assert max(m["route_lengths"]) <= m["untangled_longest"] + 1e-9
        if m["untangle_moves"] == 0:
            assert m["untangled_longest"] == m["insertion_longest"]


@pytest.mark.parametrize(
    "case, pattern",
    [
        ("small-fleet", r"zone z0: needs 2 father\(s\) and a son, but the fleet has only 2"),
        ("walled", r"target t1: no obstacle-free path"),
        ("inside", r"target t1 .* lies inside b0"),
    ],
)
def test_planning_errors_name_the_item(case, pattern, scenario_factory):
    """Bad scenarios raise PlanningError naming the zone or target."""
    if case == "small-fleet":
        sc = scenario_factory(
            [(50.0, 0.0, 10.0)], zones=[((40.0, -10.0, 60.0, 10.0, 30.0), 2)], uavs=2
        )
    elif case == "walled":
        walls = [(60.0, -30.0, 64.0, 30.0, 90.0), (96.0, -30.0, 100.0, 30.0, 90.0),
                 (60.0, -34.0, 100.0, -30.0, 90.0), (60.0, 30.0, 100.0, 34.0, 90.0)]
        sc = scenario_factory([(80.0, 0.0, 20.0)], buildings=walls)
    else:
        sc = scenario_factory([(50.0, 0.0, 10.0)], buildings=[(40.0, -10.0, 60.0, 10.0, 30.0)])
    with pytest.raises(PlanningError, match=pattern):
        plan_routes(sc)
