"""Kinematic check: fly the exported files as a point mass and meet the plan's zone times.

The flight (conftest ``fly_items``) reads nothing but the ``.waypoints`` file, the takeoff and
landing rates and the acceleration from ``fleet.json``; positions come from the file's lat/lon
through the scenario frame. Zone times are the plan's (ZonePlan), not the exporter's.
"""

from __future__ import annotations

from datetime import UTC, datetime

import numpy as np
import pytest
from scipy.spatial import cKDTree

from mission_export.export import ExportParams, export_fleet
from mission_export.sampling import SamplingParams

START = datetime(2025, 6, 1, 9, 59, 58, 700000, tzinfo=UTC)
BUDGET = 2.0  # s, the bound on zone entry and exit


@pytest.mark.parametrize("seed", range(5))
@pytest.mark.parametrize("sync", ["speeds", "delays"])
def test_zone_entry_and_exit_on_time(tmp_path, make_hand_plan, export_flight, seed, sync):
    """Flying the items, son and fathers enter and leave the zone within 2 s of the plan
    (ArduPilot's whole-second holds let a hover father leave up to a second later, never
    earlier)."""
    plan = make_hand_plan(seed)
    ardupilot = bool(seed % 2)
    sampling = SamplingParams(
        sync=sync,
        start_utc=START if sync == "delays" else None,
        firmware="ardupilot" if ardupilot else "px4",
    )
    export_fleet(plan, tmp_path / "out", ExportParams(sampling=sampling, rate=1.0))
    _, flights = export_flight.fly(plan, tmp_path / "out")
    # The speed model keeps times to a fraction of a second (the point mass and the model
    # differ at corners: moving the pass-through points by a few centimetres alone shifts an
    # arrival by a few hundredths); NAV_DELAY releases on the whole second before the planned
    # entry, so up to 1 s early.
    tight = 0.35 if sync == "speeds" else 1.3
    for uid, role, entry, t_in, exit_, t_out in export_flight.zone_times(plan, flights):
        if role == "hover":
            assert t_in <= entry + tight, (uid, t_in, entry)
            late = 1.0 if ardupilot else 0.0
            assert -tight <= t_out - exit_ <= min(BUDGET, tight + late), (uid, t_out, exit_)
        else:
            assert abs(t_in - entry) <= min(BUDGET, tight), (uid, role, t_in, entry)
            assert abs(t_out - exit_) <= min(BUDGET, tight), (uid, role, t_out, exit_)


@pytest.mark.parametrize("seed", range(3))
def test_delays_arrive_before_release(tmp_path, make_hand_plan, export_flight, seed):
    """With --sync delays every UAV reaches its NAV_DELAY before the release second passes."""
    plan = make_hand_plan(seed)
    sampling = SamplingParams(sync="delays", start_utc=START, sync_margin=1.0)
    export_fleet(plan, tmp_path / "out", ExportParams(sampling=sampling, rate=1.0))
    _, flights = export_flight.fly(plan, tmp_path / "out")
    delays = 0
    for u, _items, arr, dep, *_ in flights.values():
        for sp in u.sync_points:
            delays += 1
            # A time of day already past would wait for the next day: ~86400 s.
            assert dep[sp.delay_seq] - arr[sp.delay_seq] < 10.0
            assert arr[sp.delay_seq] <= sp.release - 0.5
    assert delays == 3


@pytest.mark.parametrize("factor", [0.8, 1.5, 3.0])
def test_other_vehicle_acceleration_within_budget(tmp_path, make_hand_plan, export_flight, factor):
    """A vehicle accelerating faster or slower than assumed still meets the 2 s budget."""
    plan = make_hand_plan(4)
    export_fleet(plan, tmp_path / "out")
    _, flights = export_flight.fly(plan, tmp_path / "out", accel_factor=factor)
    for uid, role, entry, t_in, exit_, t_out in export_flight.zone_times(plan, flights):
        if role != "hover":
            assert abs(t_in - entry) <= BUDGET, (uid, t_in, entry)
        assert abs(t_out - exit_) <= BUDGET, (uid, t_out, exit_)


@pytest.mark.parametrize("seed", range(2))
@pytest.mark.parametrize("tolerance", [0.5, 1.0, 2.0])
def test_flown_path_within_tolerance(tmp_path, make_hand_plan, export_flight, seed, tolerance):
    """Every point of the flown straight legs is within the tolerance of the planned polynomial."""
    plan = make_hand_plan(seed)
    export_fleet(plan, tmp_path / "out", ExportParams(sampling=SamplingParams(tolerance=tolerance)))
    _, flights = export_flight.fly(plan, tmp_path / "out")
    for uid, (_, _, _, _, trace, _) in flights.items():
        tr = plan.uav(uid).trajectory
        t = np.arange(tr.start_time, tr.end_time, 0.01)
        curve = tr.evaluate(t)
        step = float(np.max(np.linalg.norm(np.diff(curve, axis=0), axis=1)))
        d, _ = cKDTree(curve).query(trace[:, 1:4])
        assert float(np.max(d)) <= tolerance + step, (uid, float(np.max(d)))
