"""The shipped scenarios, planned by the pipeline, exported and flown from their files.

The plans come from the session fixture ``shipped_plans`` (conftest): ``plan_mission`` when the
pipeline has it, else its stages; a scenario the planner refuses (PlanningError, the planner's
own tests report it) is skipped.
"""

from __future__ import annotations

from datetime import UTC, datetime
from pathlib import Path

import numpy as np
import pytest
from scipy.spatial import cKDTree

from mission_export.export import ExportParams, export_fleet
from mission_export.manifest import read_manifest
from mission_export.sampling import SamplingParams

SCENARIOS = ("paper-synthetic", "helsinki-centre")
START = datetime(2025, 6, 1, 10, 0, 0, 400000, tzinfo=UTC)


@pytest.mark.parametrize("name", SCENARIOS)
@pytest.mark.parametrize("sync", ["speeds", "delays"])
def test_zone_times_when_flown(tmp_path, shipped_plans, export_flight, name, sync):
    """Son and fathers enter and leave every zone within 2 s of the plan, flying the files."""
    plan = shipped_plans.get(name)
    sampling = SamplingParams(sync=sync, start_utc=START if sync == "delays" else None)
    export_fleet(plan, tmp_path / "out", ExportParams(sampling=sampling, rate=1.0))
    _, flights = export_flight.fly(plan, tmp_path / "out")
    rows = export_flight.zone_times(plan, flights)
    assert len(rows) == sum(1 + len(z.fathers) for z in plan.zones if z.son is not None) > 0
    for uid, role, entry, t_in, exit_, t_out in rows:
        if role == "hover":
            assert t_in <= entry + 2.0, (name, uid, t_in, entry)
        else:
            assert abs(t_in - entry) <= 2.0, (name, uid, role, t_in, entry)
        assert abs(t_out - exit_) <= 2.0, (name, uid, role, t_out, exit_)


@pytest.mark.parametrize("name", SCENARIOS)
def test_flown_path_follows_the_polynomial(tmp_path, shipped_plans, export_flight, name):
    """Between the climb-out and the approach, the flown legs stay within 1 m of the plan."""
    plan = shipped_plans.get(name)
    export_fleet(plan, tmp_path / "out", ExportParams(rate=1.0))
    man = read_manifest(tmp_path / "out" / "fleet.json")
    _, flights = export_flight.fly(plan, tmp_path / "out")
    for u in man.uavs:
        tr = plan.uav(u.id).trajectory
        t0 = u.raw["takeoff"]["joins_plan_at_s"] or tr.start_time
        t1 = u.raw["landing"]["leaves_plan_at_s"] or tr.end_time
        curve = tr.evaluate(np.arange(t0, t1, 0.005))
        step = float(np.max(np.linalg.norm(np.diff(curve, axis=0), axis=1)))
        _, items, arr, _, trace, _ = flights[u.id]
        labels = [lab for *_, lab in u.item_times]
        # The flight between joining the plan's path and leaving it (the items so labelled).
        k_in = labels.index("climb") if "climb" in labels else labels.index("takeoff")
        k_out = labels.index("descent") if "descent" in labels else len(items) - 2
        inside = trace[(trace[:, 0] >= arr[k_in]) & (trace[:, 0] <= arr[k_out])]
        assert len(inside) > 100
        d, _ = cKDTree(curve).query(inside[:, 1:4])
        assert float(np.max(d)) <= 1.0 + step, (name, u.id, float(np.max(d)))


# ------------------------------------------------------------------ a recorded pipeline plan
# tests/data/plans/paper-synthetic-recorded.plan.json.gz: the shipped paper-synthetic scenario
# as the planning pipeline (plan_routes, then build_trajectories) planned it, so that these
# checks do not depend on the planner of the day. It climbs from its slots on a slope and has
# legs the speed model cannot fly in their planned time: the hard cases for NAV_DELAY sync.

RECORDED = (
    Path(__file__).resolve().parents[1] / "data" / "plans" / "paper-synthetic-recorded.plan.json.gz"
)


@pytest.fixture(scope="module")
def recorded_plan(tmp_path_factory):
    """The recorded plan, read with plan_io from a decompressed copy."""
    import gzip

    from gcsplan.planning.plan_io import load_plan

    path = tmp_path_factory.mktemp("recorded") / "plan.json"
    path.write_bytes(gzip.decompress(RECORDED.read_bytes()))
    return load_plan(path)


@pytest.mark.parametrize("sync", ["speeds", "delays"])
@pytest.mark.parametrize("firmware", ["px4", "ardupilot"])
def test_recorded_plan_zone_times(tmp_path, recorded_plan, export_flight, sync, firmware):
    """The recorded plan flown from its files meets every zone within 3 s; no day-long wait.

    3 s, not the shipped scenarios' 2 s: this older plan crawls over its zones at 0.1 m/s,
    where a vehicle that switches legs a few centimetres early gains seconds on the plan.
    """
    plan = recorded_plan
    sampling = SamplingParams(
        sync=sync, firmware=firmware, start_utc=START if sync == "delays" else None
    )
    export_fleet(plan, tmp_path / "out", ExportParams(sampling=sampling, rate=1.0))
    man, flights = export_flight.fly(plan, tmp_path / "out")
    for u in man.uavs:
        _, _, arr, dep, *_ = flights[u.id]
        for sp in u.sync_points:
            if sp.delay_seq is not None:
                assert arr[sp.delay_seq] <= sp.release - 1.0, (u.id, sp.zone)
                assert dep[sp.delay_seq] == pytest.approx(sp.release)
    for uid, role, entry, t_in, exit_, t_out in export_flight.zone_times(plan, flights):
        if role == "hover":
            assert t_in <= entry + 3.0, (uid, t_in, entry)
        else:
            assert abs(t_in - entry) <= 3.0, (uid, role, t_in, entry)
        assert abs(t_out - exit_) <= 3.0, (uid, role, t_out, exit_)


def _column(u, reverse=False):
    """Height above the slot of the top of the run of waypoints straight above it (within
    1 m) from the start (or, reversed, from the end) of the route."""
    wps = list(u.waypoints[::-1] if reverse else u.waypoints)[1:-1]
    top = 0.0
    for w in wps:
        if np.hypot(w.enu[0] - u.home[0], w.enu[1] - u.home[1]) > 1.0:
            break
        top = w.enu[2] - u.home[2]
    return top


def test_recorded_plan_slot_legs(recorded_plan):
    """A route that climbs (descends) straight above its slot takes off to (lands from) the
    top of that column; a sloped one gets a vertical NAV_TAKEOFF to 2.5 m and a joining leg
    (a leg leaving the plan at 2.5 m and a vertical descent)."""
    from mission_export.sampling import fleet_missions

    sloped = {"up": 0, "down": 0}
    for m, u in zip(
        fleet_missions(recorded_plan, SamplingParams()), recorded_plan.uavs, strict=True
    ):
        up, down = _column(u), _column(u, reverse=True)
        assert m.items[0].command == 22 and m.items[-1].command == 21
        if up >= 2.5:
            assert m.items[0].z == pytest.approx(up, abs=1e-3)
            assert m.extra["follows_plan_from_s"] is None
        else:
            sloped["up"] += 1
            assert m.items[0].z == pytest.approx(2.5)
            assert m.labels[2] == "climb" and m.extra["follows_plan_from_s"] is not None
        if down >= 2.5:
            assert m.items[-2].z == pytest.approx(down, abs=1e-3)
            assert m.extra["follows_plan_until_s"] is None
        else:
            sloped["down"] += 1
            assert m.items[-2].z == pytest.approx(2.5)
            assert any("descent" in lab for lab in m.labels)
            assert m.extra["follows_plan_until_s"] is not None
    assert sloped["up"] >= 1 and sloped["down"] >= 1  # the recorded plan has both kinds
