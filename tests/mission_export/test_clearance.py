"""What a vehicle flies between its mission items stays out of the plan's inflated obstacles.

Independent of the exporter's segment tests (shapely intersections of shrunk prisms), the legs
between consecutive positioned items are sampled every 5 cm and each sample's signed distance
to the nearest obstacle that blocks the UAV (:meth:`ObstacleField.clearance`, the simulation
check's measure) is read: no sample may be more than the exporter's slack inside. The corners
an autopilot cuts are flown by the tests' point mass (conftest ``fly_items``): its trace keeps
within the simulation check's 5 cm. Over the shipped scenarios and seeded random cities.
"""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from gcsplan.planning.obstacles import ObstacleField
from mission_export.clearance import CLEARANCE_SLACK, FlightClearance, plan_fields
from mission_export.export import ExportParams, export_fleet
from mission_export.sampling import SamplingParams, fleet_missions

CASES = ["paper-synthetic", "paper-synthetic:5", "helsinki-centre", 0, 1, 2, 4, 5]
CHECK_TOLERANCE = 0.05  # m, the simulation check's clearance tolerance


def _plan(key, shipped_plans, city_plans):
    return shipped_plans.get(key) if isinstance(key, str) else city_plans.get(key)


def _sons(plan):
    return {z.id: z.son for z in plan.zones if z.son is not None}


def _sampled(poly, step=0.05):
    """Points every ``step`` metres along the polyline (its vertices included)."""
    out = [poly[:1]]
    for a, b in itertools.pairwise(poly):
        n = max(1, int(np.ceil(np.linalg.norm(b - a) / step)))
        out.append(a + np.linspace(0, 1, n + 1)[1:, None] * (b - a))
    return np.vstack(out)


@pytest.mark.parametrize("key", CASES)
def test_item_legs_are_clear(key, shipped_plans, city_plans):
    """Every straight leg between positioned items, slot to slot, keeps out of the inflated
    obstacles (and the zones the UAV may not enter) up to the exporter's slack."""
    plan = _plan(key, shipped_plans, city_plans)
    field = ObstacleField.from_summary(plan.scenario)
    for m in fleet_missions(plan, SamplingParams()):
        if any("itself enters" in w for w in m.warnings):
            continue  # the plan's own trajectory is not clear there (reported)
        pos = m.enu[~np.isnan(m.enu[:, 0])]
        poly = np.vstack([m.home_enu, pos, m.home_enu])
        q = _sampled(poly)
        c = field.clearance(q, m.uav, _sons(plan), max_distance=5.0)
        k = int(np.argmin(c))
        assert c[k] >= -CLEARANCE_SLACK - 1e-6, (key, m.uav, q[k], c[k])


@pytest.mark.parametrize("key", CASES)
def test_flown_corners_are_clear(tmp_path, key, shipped_plans, city_plans, export_flight):
    """Flown as a point mass that switches legs at each acceptance sphere and cuts the corner,
    every UAV keeps out of the inflated obstacles within the simulation check's 5 cm."""
    plan = _plan(key, shipped_plans, city_plans)
    export_fleet(plan, tmp_path / "out", ExportParams(rate=1.0))
    _, flights = export_flight.fly(plan, tmp_path / "out")
    field = ObstacleField.from_summary(plan.scenario)
    for uid, flight in flights.items():
        trace = flight[4]  # (t, x, y, z) rows
        c = field.clearance(trace[:, 1:4], uid, _sons(plan), max_distance=5.0)
        k = int(np.argmin(c))
        assert c[k] >= -CHECK_TOLERANCE, (key, uid, trace[k], c[k])


def test_a_plan_through_an_obstacle_is_flown_as_planned_and_reported(hand_plan):
    """The hand-made plan's UAV 1 crosses no-fly zone N2 (as planned): the export says so
    with the obstacle and the times, and does not split the legs there without end."""
    m1 = fleet_missions(hand_plan, SamplingParams())[0]
    said = [w for w in m1.warnings if "itself enters N2" in w]
    assert said and "UAV 1" in said[0]
    assert len(m1.items) < 200


def test_passing_points_keep_the_tracking_margin(shipped_plans):
    """Where the trajectory leaves room, the points the route only passes are moved to keep
    0.15 m from every obstacle (tracking errors of a vehicle stay outside)."""
    plan = shipped_plans.get("paper-synthetic")
    fields = plan_fields(plan, 0.15)
    near_before = near_after = 0
    for m in fleet_missions(plan, SamplingParams()):
        clear = FlightClearance.for_uav(plan, m.uav, fields)
        passing = [
            k
            for k, lab in enumerate(m.labels)
            if m.items[k].command == 16 and lab in ("", "corner", "vertex") and 1 < k
        ]
        c = clear.clearance(m.enu[passing])
        near_after += int(np.sum(c < 0.15 - 1e-3))
        tr = plan.uav(m.uav).trajectory
        on_plan = tr.evaluate(np.asarray([m.arrival[k] for k in passing]))
        near_before += int(np.sum(clear.clearance(on_plan) < 0.15 - 1e-3))
    assert near_before > 0  # the plan hugs its obstacles
    assert near_after <= 0.2 * near_before


def test_no_tracking_margin_keeps_points_on_the_trajectory(hand_plan):
    """With track_margin 0 every passing point is on the trajectory at its time (1 cm)."""
    for m in fleet_missions(hand_plan, SamplingParams(track_margin=0.0)):
        tr = hand_plan.uav(m.uav).trajectory
        k = [i for i, it in enumerate(m.items) if it.command == 16 and m.labels[i] == ""]
        gap = np.linalg.norm(tr.evaluate(np.asarray(m.arrival)[k]) - m.enu[k], axis=1)
        assert float(gap.max(initial=0.0)) < 0.01
