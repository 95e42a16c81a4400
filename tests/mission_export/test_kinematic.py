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
from mission_export.manifest import read_manifest
from mission_export.sampling import SamplingParams
from mission_export.wpl import read_wpl, upload_items

START = datetime(2025, 6, 1, 9, 59, 58, 700000, tzinfo=UTC)
BUDGET = 2.0  # s, the bound on zone entry and exit


def _enu(frame, items, home_z, alt_frame, ground):
    """ENU of every positioned item from its lat/lon/alt (NaN rows for the others)."""
    out = np.full((len(items), 3), np.nan)
    for k, it in enumerate(items):
        if it.command in (16, 21, 22):
            z = it.z + home_z if alt_frame == "relative" else it.z - ground
            out[k] = frame.to_enu(it.x / 1e7, it.y / 1e7, frame.alt + z)
            out[k, 2] = z
    return out


def _fly_export(plan, out, flight, accel_factor=1.0):
    man = read_manifest(out / "fleet.json")
    doc = man.document
    accel = doc["speed_model"]["acceleration_mps2"] * accel_factor
    start = (
        None
        if doc["mission_start_utc"] is None
        else datetime.fromisoformat(doc["mission_start_utc"])
    )
    flights = {}
    for u in man.uavs:
        items = upload_items(read_wpl(man.file(u.id, "waypoints")), doc["firmware"])
        enu = _enu(
            plan.scenario.frame,
            items,
            u.home_enu[2],
            doc["alt_frame"],
            plan.scenario.ground_alt_amsl,
        )
        raw = u.raw
        arr, dep, trace = flight(
            items,
            enu,
            raw["takeoff"]["climb_rate_mps"],
            raw["landing"]["descent_rate_mps"],
            accel,
            start_utc=start,
            home=u.home_enu,
        )
        flights[u.id] = (u, items, arr, dep, trace)
    return man, flights


def _zone_times(plan, flights):
    """(uav, role, planned entry, measured entry, planned exit, measured exit) per zone member."""
    rows = []
    for z in plan.zones:
        if z.son is None:
            continue
        for uid in (z.son, *z.father_ids):
            u, items, arr, dep, _ = flights[uid]
            sp = next(s for s in u.sync_points if s.zone == z.id)
            labels = [lab for *_, lab in u.item_times]
            if sp.role == "father" and sp.mode == "hover":
                last = sp.seq
                while last + 1 < len(items) and labels[last + 1] in (
                    labels[sp.seq],
                    f"delay {z.id}",
                ):
                    last += 1
                rows.append((uid, "hover", z.entry, arr[sp.seq], z.exit, dep[last]))
                continue
            t_in = dep[sp.delay_seq] if sp.delay_seq is not None else arr[sp.seq]
            k_out = next(k for k in range(sp.seq, len(items)) if f"exit {z.id}" in labels[k])
            rows.append((uid, sp.role, z.entry, t_in, z.exit, arr[k_out]))
    return rows


@pytest.mark.parametrize("seed", range(5))
@pytest.mark.parametrize("sync", ["speeds", "delays"])
def test_zone_entry_and_exit_on_time(tmp_path, make_hand_plan, point_mass_flight, seed, sync):
    """Flying the items, son and fathers enter and leave the zone within 2 s of the plan."""
    plan = make_hand_plan(seed)
    sampling = SamplingParams(
        sync=sync,
        start_utc=START if sync == "delays" else None,
        firmware="ardupilot" if seed % 2 else "px4",
    )
    export_fleet(plan, tmp_path / "out", ExportParams(sampling=sampling, rate=1.0))
    _, flights = _fly_export(plan, tmp_path / "out", point_mass_flight)
    # The speed model keeps times to a fraction of a second; NAV_DELAY releases on the whole
    # second before the planned entry, so up to 1 s early.
    tight = 0.3 if sync == "speeds" else 1.3
    for uid, role, entry, t_in, exit_, t_out in _zone_times(plan, flights):
        if role == "hover":
            assert t_in <= entry + tight, (uid, t_in, entry)
            assert abs(t_out - exit_) <= min(BUDGET, tight), (uid, t_out, exit_)
        else:
            assert abs(t_in - entry) <= min(BUDGET, tight), (uid, role, t_in, entry)
            assert abs(t_out - exit_) <= min(BUDGET, tight), (uid, role, t_out, exit_)


@pytest.mark.parametrize("seed", range(3))
def test_delays_arrive_before_release(tmp_path, make_hand_plan, point_mass_flight, seed):
    """With --sync delays every UAV reaches its NAV_DELAY before the release second passes."""
    plan = make_hand_plan(seed)
    sampling = SamplingParams(sync="delays", start_utc=START, sync_margin=1.0)
    export_fleet(plan, tmp_path / "out", ExportParams(sampling=sampling, rate=1.0))
    _, flights = _fly_export(plan, tmp_path / "out", point_mass_flight)
    delays = 0
    for u, _items, arr, dep, _ in flights.values():
        for sp in u.sync_points:
            delays += 1
            # A time of day already past would wait for the next day: ~86400 s.
            assert dep[sp.delay_seq] - arr[sp.delay_seq] < 10.0
            assert arr[sp.delay_seq] <= sp.release - 0.5
    assert delays == 3


@pytest.mark.parametrize("factor", [0.8, 1.5, 3.0])
def test_other_vehicle_acceleration_within_budget(
    tmp_path, make_hand_plan, point_mass_flight, factor
):
    """A vehicle accelerating faster or slower than assumed still meets the 2 s budget."""
    plan = make_hand_plan(4)
    export_fleet(plan, tmp_path / "out")
    _, flights = _fly_export(plan, tmp_path / "out", point_mass_flight, accel_factor=factor)
    for uid, role, entry, t_in, exit_, t_out in _zone_times(plan, flights):
        if role != "hover":
            assert abs(t_in - entry) <= BUDGET, (uid, t_in, entry)
        assert abs(t_out - exit_) <= BUDGET, (uid, t_out, exit_)


@pytest.mark.parametrize("seed", range(3))
@pytest.mark.parametrize("tolerance", [0.5, 1.0, 2.0])
def test_flown_path_within_tolerance(tmp_path, make_hand_plan, point_mass_flight, seed, tolerance):
    """Every point of the flown straight legs is within the tolerance of the planned polynomial."""
    plan = make_hand_plan(seed)
    export_fleet(plan, tmp_path / "out", ExportParams(sampling=SamplingParams(tolerance=tolerance)))
    _, flights = _fly_export(plan, tmp_path / "out", point_mass_flight)
    for uid, (_, _, _, _, trace) in flights.items():
        tr = plan.uav(uid).trajectory
        t = np.arange(tr.start_time, tr.end_time, 0.005)
        curve = tr.evaluate(t)
        step = float(np.max(np.linalg.norm(np.diff(curve, axis=0), axis=1)))
        d, _ = cKDTree(curve).query(trace[:, 1:4])
        assert float(np.max(d)) <= tolerance + step, (uid, float(np.max(d)))
