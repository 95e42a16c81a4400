"""Both shipped scenarios planned, exported and flown in offboard mode by the fleet streamer.

The fleet follows the planned trajectories within 1 m; son and fathers enter and leave each
zone within 2 s of the plan; no inflated obstacle is entered; speeds stay within the limits;
every target is reached and every vehicle lands. All of it measured from the vehicles'
telemetry received over UDP. A shipped scenario the planner refuses fails.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import pytest

from gcsplan.errors import PlanningError
from mission_export.sim.check import CheckParams, check_flight
from mission_export.sim.run import SimulationResult
from sitl_tests.test_stream_fleet import TRACKING, fly_offboard, planned_tracks, tracking_errors

ROOT = Path(__file__).resolve().parents[1] / "scenarios"
CASES = [("paper-synthetic", "px4"), ("helsinki-centre", "ardupilot")]


def _plan(name: str) -> Any:
    from gcsplan.planning import pipeline
    from gcsplan.scenario.load import load_scenario

    scenario = load_scenario(ROOT / name)
    if hasattr(pipeline, "plan_mission"):
        return pipeline.plan_mission(scenario)
    from gcsplan.planning.trajectory import build_trajectories

    return build_trajectories(scenario, pipeline.plan_routes(scenario))


@pytest.fixture(scope="module")
def flights(tmp_path_factory: Any) -> Any:
    """One offboard flight per (scenario, flavour), flown on first use."""
    done: dict[tuple[str, str], SimulationResult | PlanningError] = {}

    def fly(name: str, flavour: str) -> SimulationResult:
        if (name, flavour) not in done:
            try:
                plan = _plan(name)
            except PlanningError as exc:
                done[(name, flavour)] = exc
            else:
                out = tmp_path_factory.mktemp("offboard") / f"{name}-{flavour}"
                done[(name, flavour)] = fly_offboard(plan, out, flavour)
        got = done[(name, flavour)]
        if isinstance(got, PlanningError):
            pytest.fail(f"{name}: the planner refuses it: {got}")
        return got

    return fly


@pytest.mark.parametrize(("name", "flavour"), CASES)
def test_tracking_within_a_metre(flights: Any, name: str, flavour: str) -> None:
    """Flown position within 1 m of the planned trajectory at every telemetry sample."""
    errs = tracking_errors(flights(name, flavour))
    assert max(errs.values()) <= TRACKING, errs


@pytest.mark.parametrize(("name", "flavour"), CASES)
def test_zone_times_within_two_seconds(flights: Any, name: str, flavour: str) -> None:
    """Son and every father enter and leave each zone within 2 s of the plan. The plan's own
    trajectory, checked the same way, must pass too (else the planner is at fault, and the
    failure says so with its numbers)."""
    result = flights(name, flavour)
    plan = result.inputs.plan
    assert result.check.zones, "the plan has no zone to check"
    ideal = check_flight(
        plan, planned_tracks(plan), {u.id: True for u in plan.uavs}, CheckParams(zone_tolerance=2.0)
    )
    ours, planners = [], []
    for want, got in zip(ideal.zones, result.check.zones, strict=True):
        if not got.ok:
            (ours if want.ok else planners).append(f"zone {got.zone} uav{got.uav} {got.role}")
    assert ours == [], ours
    assert planners == [], "the plan's own trajectory misses 2 s at: " + "; ".join(
        f"zone {r.zone} uav{r.uav} {r.role}: {r.describe()}" for r in ideal.zones if not r.ok
    )


@pytest.mark.parametrize(("name", "flavour"), CASES)
def test_no_obstacle_entered_speeds_within_limits(flights: Any, name: str, flavour: str) -> None:
    """No inflated obstacle entered, speeds within the limits, targets reached, all landed."""
    result = flights(name, flavour)
    check = result.check
    assert [o for o in check.obstacles if not o.ok] == []
    assert [s for s in check.speeds if not s.ok] == []
    assert all(t.ok for t in check.targets) and all(x.ok for x in check.landings)
    assert result.not_done == ()
