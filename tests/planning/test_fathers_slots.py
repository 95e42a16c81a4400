"""Father points on open faces (Section 4.2), launch slots, and the plan as a whole object."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
from shapely.geometry import Point, box

from gcsplan.planning.fathers import face_candidates
from gcsplan.planning.obstacles import ObstacleField
from gcsplan.planning.pipeline import plan_routes
from gcsplan.planning.plan_io import load_plan, save_plan
from gcsplan.planning.slots import slot_positions
from gcsplan.scenario.load import load_scenario
from gcsplan.scenario.model import Prism


def test_faces_against_a_building_are_closed(scenario_factory):
    """A zone side touching a building has no father point; the others are 3 m outside."""
    zone = (40.0, -10.0, 60.0, 10.0, 25.0)
    sc = scenario_factory(
        [(45.0, 2.0, 12.0), (55.0, -2.0, 12.0)],
        zones=[(zone, 1)],
        buildings=[(60.0, -30.0, 90.0, 30.0, 40.0)],  # east of the zone, touching it
    )
    field = ObstacleField.from_scenario(sc)
    z = sc.zones[0]
    faces = face_candidates(z.id, z.footprint, z.floor, z.ceiling, (50.0, 0.0, 12.0), 1, field)
    pts = {f.face: np.array(f.points[0][0]) for f in faces}
    fp = box(*zone[:4])
    assert "top" in pts and np.allclose(pts["top"], [50.0, 0.0, 28.0])
    for name, p in pts.items():
        if name == "top":
            continue
        assert fp.exterior.distance(Point(p[0], p[1])) == pytest.approx(3.0)
        assert p[0] < 63.0  # never on the building side
        assert p[2] == pytest.approx(12.0)
    # the barycentre (50, 0) projects to x = 50 on the north and south faces
    ns = [p for n, p in pts.items() if n != "top" and abs(p[1]) > 10]
    assert len(ns) == 2 and all(p[0] == pytest.approx(50.0) for p in ns)
    assert len(pts) == 4  # west, north, south, top


def test_fathers_sharing_a_face_are_spaced(scenario_factory):
    """Several fathers on one face get evenly spaced points slot_spacing apart."""
    zone = (40.0, -10.0, 60.0, 10.0, 25.0)
    sc = scenario_factory([(50.0, 0.0, 12.0)], zones=[(zone, 3)])
    field = ObstacleField.from_scenario(sc)
    z = sc.zones[0]
    for f in face_candidates(z.id, z.footprint, z.floor, z.ceiling, (50.0, 0.0, 12.0), 3, field,
                             spacing=5.0):
        for q, group in enumerate(f.points, start=1):
            assert len(group) == q
            p = np.array(group)
            if q > 1:
                gaps = np.linalg.norm(np.diff(p, axis=0), axis=1)
                assert np.allclose(gaps, 5.0)
                assert np.allclose(p.mean(axis=0), f.points[0][0])


def test_top_father_flies_over_and_side_father_hovers(scenario_factory):
    """A zone walled in on three sides by tall buildings is served from what is left."""
    zone = (40.0, -10.0, 60.0, 10.0, 25.0)
    walls = [(60.0, -30.0, 90.0, 30.0, 80.0), (10.0, -30.0, 40.0, 30.0, 80.0),
             (40.0, 10.0, 60.0, 30.0, 80.0)]
    sc = scenario_factory([(50.0, 0.0, 12.0)], zones=[(zone, 2)], buildings=walls, uavs=3,
                          depot=(50.0, -60.0, 20.0))
    plan = plan_routes(sc)
    zp = plan.zone("z0")
    assert len(zp.fathers) == 2
    for f in zp.fathers:
        assert f.mode == ("flyover" if f.face == "top" else "hover")
        if f.face == "top":
            assert f.point[2] == pytest.approx(28.0)
        else:  # the open south face, 3 m outside it
            assert f.point[1] == pytest.approx(-13.0) and 40.0 < f.point[0] < 60.0


def test_slots_are_spaced_free_and_deterministic(scenario_factory):
    """Slots are at least slot_spacing apart, outside obstacles, nearest the depot first."""
    sc = scenario_factory([(80.0, 0.0, 20.0)], buildings=[(3.0, -20.0, 30.0, 20.0, 40.0)])
    field = ObstacleField.from_scenario(sc)
    slots = slot_positions(sc.depot.position, 9, 5.0, field)
    assert np.array_equal(slots, slot_positions(sc.depot.position, 9, 5.0, field))
    d = np.linalg.norm(slots[:, None] - slots[None], axis=2) + np.eye(9) * 1e9
    assert d.min() >= 5.0 - 1e-9
    ground = np.c_[slots, np.zeros(9)]
    assert not field.inside(ground).any()
    r = np.hypot(*(slots - np.asarray(sc.depot.position[:2])).T)
    assert np.all(np.diff(r) >= -1e-9)


@pytest.mark.parametrize("name, uavs", [("paper-synthetic", 3), ("paper-synthetic", 6),
                                        ("helsinki-centre", 3)])
def test_shipped_scenarios_plan_and_round_trip(name, uavs, tmp_path):
    """Shipped scenarios plan with every zone in the plan, distinct homes, exact JSON."""
    sc = load_scenario(name).with_uavs(uavs)
    plan = plan_routes(sc)
    assert [z.id for z in plan.zones] == [z.id for z in sc.zones]
    homes = np.array([u.home for u in plan.uavs])
    gaps = np.linalg.norm(homes[:, None] - homes[None], axis=2) + np.eye(uavs) * 1e9
    assert gaps.min() >= sc.planning.slot_spacing - 1e-9
    path = save_plan(plan, tmp_path / "plan.json")
    back = load_plan(path)
    assert back == plan
    field = ObstacleField.from_summary(back.scenario)
    sons = {z.id: z.son for z in back.zones if z.son is not None}
    for u in back.uavs:
        p = np.array([w.enu for w in u.waypoints])
        if len(p) > 1:
            assert field.segments_clear(p[:-1], p[1:], u.id, sons).all()


def test_enclosed_zone_is_served_by_a_flyover_father(scenario_factory):
    """Low buildings on every side close the side faces: the father flies over the top."""
    zone = (40.0, -10.0, 60.0, 10.0, 25.0)
    around = [(20.0, -30.0, 40.0, 30.0, 10.0), (60.0, -30.0, 80.0, 30.0, 10.0),
              (40.0, 10.0, 60.0, 30.0, 10.0), (40.0, -30.0, 60.0, -10.0, 10.0)]
    sc = scenario_factory([(50.0, 0.0, 12.0)], zones=[(zone, 1)], buildings=around, uavs=2,
                          depot=(50.0, -80.0, 30.0))
    plan = plan_routes(sc)
    zp = plan.zone("z0")
    (f,) = zp.fathers
    assert f.face == "top" and f.mode == "flyover" and f.point[2] == pytest.approx(28.0)
    wps = plan.uav(f.uav).waypoints
    kinds = [w.kind for w in wps if w.zone == "z0"]
    assert kinds == ["entry", "father", "exit"]
    ent = next(w for w in wps if w.kind == "entry")
    ext = next(w for w in wps if w.kind == "exit")
    assert ent.arrival == zp.entry and ext.arrival == zp.exit
    fp = box(*zone[:4])
    for w in (ent, ext):
        assert fp.exterior.distance(Point(w.enu[0], w.enu[1])) < 1e-6
        assert w.enu[2] > zone[4]


@pytest.mark.parametrize("roof", [False, True])
def test_father_is_kept_off_the_sons_way_in(roof, scenario_factory):
    """A son flying straight at the face's centre does not pass its hovering father
    (with a roof over the zone, the only open face is the one the son comes through)."""
    zone = (40.0, -15.0, 70.0, 15.0, 25.0)
    walls = [(10.0, -40.0, 40.0, 40.0, 80.0), (70.0, -40.0, 100.0, 40.0, 80.0),
             (40.0, 15.0, 70.0, 40.0, 80.0)]
    sc = scenario_factory([(55.0, 0.0, 12.0)], zones=[(zone, 1)], buildings=walls, uavs=2,
                          depot=(55.0, -90.0, 12.0))
    if roof:
        cover = Prism("roof", "building", box(35.0, -20.0, 75.0, 20.0), 30.0, 40.0)
        sc = replace(sc, obstacles=(*sc.obstacles, cover))
    plan = plan_routes(sc)
    if roof:
        assert plan.zone("z0").fathers[0].mode == "hover"
        assert plan.metrics["fathers_moved"] == 1
    (father,) = plan.zone("z0").fathers
    son = plan.uav(plan.zone("z0").son)
    p = np.array([w.enu for w in son.waypoints])
    a, b = p[:-1], p[1:]
    d = b - a
    t = np.clip(np.einsum("ij,ij->i", np.asarray(father.point) - a, d)
                / np.maximum(np.einsum("ij,ij->i", d, d), 1e-12), 0, 1)
    gap = np.linalg.norm(a + t[:, None] * d - np.asarray(father.point), axis=1).min()
    assert gap >= 2 * sc.planning.safety_margin - 1e-6
