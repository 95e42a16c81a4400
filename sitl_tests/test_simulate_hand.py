"""``simulate`` on the hand-made three-UAV plan: real UDP vehicles, measured against truth.

The plan (tests/mission_export/conftest.py) has a son, a hover father and a flyover father at
zone Z1, and UAV 1's path runs through or near the 3 m margin of no-fly zone N2 (the fixture is
hand-made, not planned), which the check must measure as an independent formula does. The
vehicles' own ground-truth state (``vehicle.trace``) checks the telemetry capture: times and
positions.
"""

from __future__ import annotations

import importlib.util
from pathlib import Path

import numpy as np
import pytest

from gcsplan.geodesy import LocalFrame
from mission_export.export import ExportParams, export_fleet
from mission_export.sampling import SamplingParams
from mission_export.sim.fleet_run import SimFleet, SimParams
from mission_export.sim.inputs import load_inputs
from mission_export.sim.mission_flight import fly_missions
from mission_export.sim.run import simulate

_CONFTEST = Path(__file__).resolve().parents[1] / "tests" / "mission_export" / "conftest.py"


def _hand_plan(seed: int):
    spec = importlib.util.spec_from_file_location("hand_plan_fixture", _CONFTEST)
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module.build_hand_plan(seed)


def _export(tmp: Path, seed: int, firmware: str) -> Path:
    plan = _hand_plan(seed)
    out = tmp / f"hand-{seed}-{firmware}"
    export_fleet(plan, out, ExportParams(sampling=SamplingParams(firmware=firmware), rate=1.0))
    return out  # the folder carries its plan.json: simulate needs no --plan


@pytest.mark.parametrize(("seed", "firmware"), [(0, "px4"), (3, "ardupilot")])
def test_zones_targets_and_landings(tmp_path: Path, seed: int, firmware: str) -> None:
    """Son and fathers in Z1 within 5 s of plan, targets reached, all landed; N2 as measured."""
    out = _export(tmp_path, seed, firmware)
    result = simulate(out, params=SimParams(speedup=50.0, status_interval=0.0), out=None)
    check = result.check
    assert result.not_done == ()
    assert [(r.uav, r.role) for r in check.zones] == [
        (1, "son"),
        (2, "hover father"),
        (3, "flyover father"),
    ]
    for row in check.zones:
        assert row.ok, row.describe()
    assert [t.target for t in check.targets] == ["T1", "T2"] and all(t.ok for t in check.targets)
    assert all(landing.ok for landing in check.landings)
    assert all(s.max_speed <= result.inputs.plan.scenario.cruise_speed for s in check.speeds)
    # Independent reference for N2 (77..84 x 46..53 m up to 15 m, 3 m margin): the depth of the
    # flown samples inside 74..87 x 43..56 up to 18 m.
    p = result.tracks[1].position
    depth = np.min(
        np.stack([p[:, 0] - 74, 87 - p[:, 0], p[:, 1] - 43, 56 - p[:, 1], 18 - p[:, 2]]), axis=0
    ).max()
    row = next(o for o in check.obstacles if o.uav == 1)
    if depth > row.tolerance:
        assert row.obstacle == "N2" and not row.ok
        assert -row.clearance == pytest.approx(depth, abs=1e-6)
    else:
        assert row.ok
    assert all(o.ok for o in check.obstacles if o.uav != 1)
    # Ground truth: each vehicle was told to start when the ground marked mission time 0.
    for uav, events in result.events.items():
        starts = [t for t, kind, value in events if kind == "mode" and value == "MISSION"]
        assert len(starts) == 1, uav


def test_telemetry_matches_the_vehicles_truth(tmp_path: Path) -> None:
    """Captured tracks equal the vehicles' true states at the same instants (cm, ms)."""
    out = _export(tmp_path, 1, "px4")
    params = SimParams(speedup=50.0, status_interval=0.0, trace_interval=0.05)
    inputs = load_inputs(out)
    truth = {}
    with SimFleet(inputs, params, out=None) as sim:
        assert fly_missions(sim) == []
        tracks = sim.tracks()
        start = sim.start_utc
        for u in inputs.uavs:
            v = sim.vehicle(u.id)
            with v.lock:
                # The vehicle's boot on the fleet clock, in POSIX seconds.
                boot = sim.clock.time() - v.now()
                truth[u.id] = (np.array([row[:4] for row in v.trace]), boot, v.params.home)
    assert start is not None
    frame = inputs.plan.scenario.frame
    for uav, track in tracks.items():
        rows, boot, home = truth[uav]
        t_truth = boot + rows[:, 0] - start  # mission seconds of each true state
        lat, lon, alt = LocalFrame(*home).to_geodetic(rows[:, 1:4])
        p_truth = frame.to_enu(lat, lon, alt)
        # Telemetry goes out on the physics grid: pair each sample with the nearest true state.
        k = np.clip(np.searchsorted(t_truth, track.t), 1, len(t_truth) - 1)
        k = np.where(track.t - t_truth[k - 1] < t_truth[k] - track.t, k - 1, k)
        assert np.max(np.abs(t_truth[k] - track.t)) < 0.06  # within one physics step
        gap = np.linalg.norm(p_truth[k] - track.position, axis=1)
        speed = np.linalg.norm(track.velocity, axis=1)
        # At most one physics step of motion (the boot estimate's lag) plus degE7 rounding.
        assert np.all(gap <= 0.05 * speed + 0.03), float(gap.max())
        assert len(track) > 0.5 * inputs.plan.uav(uav).flight_time  # >= 0.5 samples per s


def test_time_of_day_delays_release_the_zone_team_at_its_utc_second(tmp_path: Path) -> None:
    """An ArduPilot export with --sync delays flies on simulated vehicles whose UTC runs up to
    the export's mission_start_utc: the zone team waits at its NAV_DELAYs, is released at the
    planned UTC second (entries within the rounding and the sync margin) and lands."""
    from datetime import UTC, datetime

    plan = _hand_plan(3)
    out = tmp_path / "delays"
    start = datetime(2026, 6, 1, 10, 0, 0, tzinfo=UTC)
    sampling = SamplingParams(firmware="ardupilot", sync="delays", start_utc=start)
    export_fleet(plan, out, ExportParams(sampling=sampling, rate=1.0))
    result = simulate(out, params=SimParams(speedup=50.0, status_interval=0.0), out=None)
    assert result.not_done == ()
    assert abs(result.start_utc - start.timestamp()) < 0.5
    for row in result.check.zones:
        assert row.ok, row.describe()
        # released at the entry's whole UTC second, arrived by the sync margin before it
        assert -3.5 <= row.flown_in - row.planned_in <= 1.0, row.describe()
    assert all(landing.ok for landing in result.check.landings)
