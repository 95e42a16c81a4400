"""``simulate --mode offboard`` on the hand-made three-UAV plan: the fleet flown by streaming.

Every measurement comes from the vehicles' telemetry received over UDP (the simulation's
recorder), never from the setpoints: the flown track is compared with the plan's trajectory at
the same mission time (tracking error), and the flight's check is compared with the check of the
plan's own trajectory (:func:`assert_as_good_as_plan`): whatever the plan meets (zone times
within 2 s, no inflated obstacle entered, speeds within the limits, targets, landings), the
offboard flight meets too. (The hand-made plan crosses no-fly zone N2 on purpose and its hover
father's planned interval differs from its trajectory's by design, so the plan itself does not
meet everything; the shipped scenarios are held to every criterion in test_stream_shipped.py.)
"""

from __future__ import annotations

import importlib.util
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from gcsplan.planning.model import FleetPlan
from gcsplan.planning.plan_io import save_plan
from mission_export.export import ExportParams, export_fleet
from mission_export.sampling import SamplingParams
from mission_export.sim.check import CheckParams, check_flight
from mission_export.sim.fleet_run import SimParams
from mission_export.sim.run import SimulationResult, simulate
from mission_export.sim.telemetry import Track

_CONFTEST = Path(__file__).resolve().parents[1] / "tests" / "mission_export" / "conftest.py"
ZONE_TOLERANCE = 2.0  # s, the bound for offboard flights
TRACKING = 1.0  # m, the bound on the tracking error
SPEEDUP = 40.0


def hand_plan(seed: int) -> FleetPlan:
    spec = importlib.util.spec_from_file_location("hand_plan_fixture", _CONFTEST)
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module.build_hand_plan(seed)  # type: ignore[no-any-return]


def fly_offboard(plan: FleetPlan, out: Path, firmware: str) -> SimulationResult:
    """Export ``plan`` (setpoints at 20 Hz) and fly it in offboard mode; returns the result."""
    export_fleet(plan, out, ExportParams(sampling=SamplingParams(firmware=firmware), rate=20.0))
    save_plan(plan, out / "plan.json")
    params = SimParams(speedup=SPEEDUP, status_interval=0.0)
    check = CheckParams(zone_tolerance=ZONE_TOLERANCE)
    return simulate(out, params=params, check=check, mode="offboard", out=None)


def planned_tracks(plan: FleetPlan, dt: float = 0.1) -> dict[int, Track]:
    """The plan's own trajectories sampled like telemetry."""
    out = {}
    for u in plan.uavs:
        tr = u.trajectory
        assert tr is not None
        t = np.arange(tr.start_time, tr.end_time + 1e-9, dt)
        out[u.id] = Track(u.id, t, tr.evaluate(t), tr.evaluate(t, 1))
    return out


def tracking_errors(result: SimulationResult) -> dict[int, float]:
    """Largest distance (m) between flown and planned position at the same mission time."""
    errs = {}
    for u in result.inputs.plan.uavs:
        tr, traj = result.tracks[u.id], u.trajectory
        assert traj is not None and len(tr) > 100
        sel = (tr.t >= traj.start_time) & (tr.t <= traj.end_time)
        errs[u.id] = float(
            np.max(np.linalg.norm(tr.position[sel] - traj.evaluate(tr.t[sel]), axis=1))
        )
    return errs


def assert_as_good_as_plan(result: SimulationResult) -> Any:
    """Every row the plan's own trajectory passes, the flight passes; returns the plan's check."""
    plan = result.inputs.plan
    ideal = check_flight(
        plan,
        planned_tracks(plan),
        {u.id: True for u in plan.uavs},
        CheckParams(zone_tolerance=ZONE_TOLERANCE),
    )
    flown = result.check
    for kind in ("zones", "targets", "obstacles", "speeds"):
        for want, got in zip(getattr(ideal, kind), getattr(flown, kind), strict=True):
            if want.ok:
                assert got.ok, (kind, got)
    assert all(row.ok for row in flown.landings) and result.not_done == ()
    return ideal


@pytest.mark.parametrize(("seed", "firmware"), [(0, "px4"), (3, "ardupilot")])
def test_hand_plan_flown_by_streaming(tmp_path: Path, seed: int, firmware: str) -> None:
    """Streamed on PX4 or ArduPilot vehicles at 40x, the fleet stays within 1 m of the planned
    trajectories and meets every criterion the plan itself meets; every vehicle was switched
    to offboard (or GUIDED) and armed once, and landed at the end."""
    result = fly_offboard(hand_plan(seed), tmp_path / "out", firmware)
    errs = tracking_errors(result)
    assert max(errs.values()) <= TRACKING, errs
    ideal = assert_as_good_as_plan(result)
    son = next(r for r in result.check.zones if r.role == "son")
    assert son.ok and next(r for r in ideal.zones if r.role == "son").ok
    engage = "OFFBOARD" if firmware == "px4" else "GUIDED"
    for uav, events in result.events.items():
        modes = [v for _, kind, v in events if kind == "mode"]
        assert modes.count(engage) == 1 and modes[-1] == "LAND", (uav, modes)
        assert [k for _, k, _ in events if k in ("armed", "disarmed")] == ["armed", "disarmed"]
        assert not [e for e in events if e[1] == "offboard_lost"], uav
