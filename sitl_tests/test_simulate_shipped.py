"""Both shipped scenarios planned, exported and flown in mission mode on simulated vehicles.

Each scenario is planned once (``plan_mission`` when the pipeline has it, else its stages),
exported (paper-synthetic for PX4, helsinki-centre for ArduPilot; the export folder carries its
plan.json) and flown once at 25x over UDP loopback; the tests then read that one flight: every
target reached in order and every vehicle landed and disarmed, son and fathers in their zones
within 5 s of the plan, no inflated obstacle entered, speeds within the limits. Everything is
measured from the vehicles' telemetry.
"""

from __future__ import annotations

from pathlib import Path

import pytest

from gcsplan.errors import PlanningError
from mission_export.export import ExportParams, export_fleet
from mission_export.sampling import SamplingParams
from mission_export.sim.fleet_run import SimParams
from mission_export.sim.run import SimulationResult, simulate

ROOT = Path(__file__).resolve().parents[1] / "scenarios"
# One flavour per scenario keeps the wall time down; both flavours fly the hand-made plan too.
CASES = [("paper-synthetic", "px4"), ("helsinki-centre", "ardupilot")]
ZONE_TOLERANCE = 5.0  # s, the bound on measured zone entry and exit
SPEEDUP = 25.0  # the issue asks for >= 20; about 25 s of wall time per flight


def _plan(name: str):
    from gcsplan.planning import pipeline
    from gcsplan.scenario.load import load_scenario

    scenario = load_scenario(ROOT / name)
    if hasattr(pipeline, "plan_mission"):
        return pipeline.plan_mission(scenario)
    from gcsplan.planning.trajectory import build_trajectories

    return build_trajectories(scenario, pipeline.plan_routes(scenario))


@pytest.fixture(scope="module")
def flights(tmp_path_factory):
    """A cache of one flight per (scenario, flavour), flown on first use."""
    plans: dict[str, object] = {}
    done: dict[tuple[str, str], SimulationResult] = {}

    def fly(name: str, flavour: str) -> SimulationResult:
        if (name, flavour) in done:
            return done[(name, flavour)]
        if name not in plans:
            try:
                plans[name] = _plan(name)
            except PlanningError as exc:  # a shipped scenario must plan
                plans[name] = exc
        plan = plans[name]
        if isinstance(plan, PlanningError):
            pytest.fail(f"{name}: the planner refuses it: {plan}")
        out = tmp_path_factory.mktemp("shipped") / f"{name}-{flavour}"
        sampling = SamplingParams(firmware=flavour)
        export_fleet(plan, out, ExportParams(sampling=sampling, rate=1.0))  # type: ignore[arg-type]
        params = SimParams(speedup=SPEEDUP, status_interval=0.0)
        done[(name, flavour)] = simulate(out, params=params, out=None)
        return done[(name, flavour)]

    return fly


@pytest.mark.parametrize(("name", "flavour"), CASES)
def test_targets_reached_and_all_landed(flights, name: str, flavour: str) -> None:
    """Every planned target is reached in order, and every vehicle lands and disarms."""
    result = flights(name, flavour)
    plan = result.inputs.plan
    assert result.not_done == ()
    served = [t.target for t in result.check.targets]
    assert sorted(served) == sorted(plan.scenario.targets)  # every target, once
    missed = [(t.uav, t.target, round(t.miss, 2)) for t in result.check.targets if not t.ok]
    assert missed == []
    assert all(landing.ok for landing in result.check.landings)
    # Ground truth: each vehicle reached its items in increasing order, ending with the landing.
    for u in result.inputs.uavs:
        reached = [v for _, kind, v in result.events[u.id] if kind == "reached"]
        assert reached == sorted(reached) and reached[-1] == len(u.mission) - 1


@pytest.mark.parametrize(("name", "flavour"), CASES)
def test_son_and_fathers_in_their_zones_on_time(flights, name: str, flavour: str) -> None:
    """Measured entry and exit of the son and every father within 5 s of the plan."""
    result = flights(name, flavour)
    plan = result.inputs.plan
    rows = result.check.zones
    members = {(z.id, u) for z in plan.zones if z.son is not None for u in (z.son, *z.father_ids)}
    assert {(r.zone, r.uav) for r in rows} == members and members
    late = [(r.zone, r.uav, r.role, r.describe()) for r in rows if not r.ok]
    assert late == []
    assert all(r.tolerance == ZONE_TOLERANCE for r in rows)


@pytest.mark.parametrize(("name", "flavour"), CASES)
def test_no_inflated_obstacle_entered(flights, name: str, flavour: str) -> None:
    """No telemetry sample inside an inflated obstacle or a zone the UAV may not enter."""
    result = flights(name, flavour)
    inside = [
        (o.uav, o.obstacle, round(o.clearance, 2)) for o in result.check.obstacles if not o.ok
    ]
    assert inside == []


@pytest.mark.parametrize(("name", "flavour"), CASES)
def test_speeds_within_limits(flights, name: str, flavour: str) -> None:
    """Largest speed within the cruise speed; a son inside its zone within the zone speed."""
    result = flights(name, flavour)
    fast = [
        (s.uav, round(s.max_speed, 2), s.zone_speed and round(s.zone_speed, 2))
        for s in result.check.speeds
        if not s.ok
    ]
    assert fast == []
