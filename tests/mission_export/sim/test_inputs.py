"""Reading an export folder and its plan for a simulation, and refusing mismatched ones."""

from __future__ import annotations

import json
import shutil
from dataclasses import replace
from pathlib import Path

import pytest

from gcsplan.errors import FormatError, ParameterError
from gcsplan.planning.plan_io import save_plan
from mission_export.export import ExportParams, export_fleet
from mission_export.qgc_plan import read_qgc_plan
from mission_export.sampling import SamplingParams
from mission_export.sim.clock import WarpClock
from mission_export.sim.fleet_run import SimParams, vehicle_params
from mission_export.sim.inputs import load_inputs


@pytest.fixture(scope="module")
def exported(tmp_path_factory, hand_plan) -> Path:
    """The hand-made plan exported for ArduPilot, with plan.json beside fleet.json."""
    out = tmp_path_factory.mktemp("sim") / "out"
    sampling = SamplingParams(firmware="ardupilot")
    export_fleet(hand_plan, out, ExportParams(sampling=sampling, rate=1.0))
    save_plan(hand_plan, out / "plan.json")
    return out


def test_reads_what_each_vehicle_gets(exported: Path, hand_plan) -> None:
    """Upload lists, fences, labels, homes and rates come from the folder's own files."""
    inputs = load_inputs(exported)
    assert inputs.firmware == "ardupilot"
    assert [u.id for u in inputs.uavs] == [u.id for u in hand_plan.uavs]
    doc = json.loads((exported / "fleet.json").read_text())
    for u, raw in zip(inputs.uavs, doc["uavs"], strict=True):
        qgc = read_qgc_plan(exported / raw["files"]["plan"])
        assert u.mission == qgc.upload_items()
        assert u.mission[0].seq == 0 and len(u.mission) == len(qgc.items) + 1  # home item 0
        assert u.fence == qgc.fence
        assert u.labels == tuple(it["label"] for it in raw["items"])
        assert u.home == (raw["home"]["lat"], raw["home"]["lon"], raw["home"]["alt_amsl"])
        assert u.climb_rate == raw["takeoff"]["climb_rate_mps"]
        assert u.name == f"uav{u.id}"


def test_vehicle_follows_the_speed_model(exported: Path, hand_plan) -> None:
    """Each vehicle gets the export's takeoff and landing rates and acceleration, and caps
    above cruise."""
    inputs = load_inputs(exported)
    params = SimParams(vehicle_speed_factor=1.5)
    cap = 1.5 * hand_plan.scenario.cruise_speed
    for u in inputs.uavs:
        vp = vehicle_params(inputs, u, params)
        assert vp.sysid == u.sysid and vp.flavour == "ardupilot" and vp.home == u.home
        assert vp.executor.land_speed == u.descent_rate
        assert vp.executor.takeoff_speed == u.climb_rate  # NAV_TAKEOFF only, not climbing legs
        assert vp.executor.land_slow_altitude >= 1000.0  # the whole descent at land_speed
        assert vp.dynamics.max_accel == vp.dynamics.max_accel_z == inputs.acceleration
        d = vp.dynamics
        assert d.max_speed == d.max_climb == d.max_descent == pytest.approx(cap)


def test_plan_is_required(exported: Path, tmp_path: Path) -> None:
    """Without plan.json and without --plan the folder is refused, naming what to pass."""
    bare = tmp_path / "bare"
    shutil.copytree(exported, bare)
    (bare / "plan.json").unlink()
    with pytest.raises(FormatError, match=r"--plan PLAN\.json"):
        load_inputs(bare)
    assert load_inputs(bare, exported / "plan.json").plan_path == exported / "plan.json"


def test_mismatched_plan_is_refused(exported: Path, tmp_path: Path, hand_plan) -> None:
    """A plan of another scenario, other UAVs or other homes is not the folder's plan."""
    cases = [
        (replace(hand_plan, scenario=replace(hand_plan.scenario, name="other")), "scenario"),
        (replace(hand_plan, uavs=hand_plan.uavs[:2]), "UAVs"),
        (
            replace(
                hand_plan,
                uavs=tuple(
                    replace(u, home=(u.home[0] + 4.0, u.home[1], 0.0)) if u.id == 2 else u
                    for u in hand_plan.uavs
                ),
            ),
            "UAV 2 starts 4.0 m away",
        ),
    ]
    for k, (plan, message) in enumerate(cases):
        path = save_plan(plan, tmp_path / f"p{k}.json")
        with pytest.raises(FormatError, match=message):
            load_inputs(exported, path)


def test_not_a_folder(tmp_path: Path) -> None:
    """A path that is not an export folder is refused by name."""
    with pytest.raises(FormatError, match="not an export folder"):
        load_inputs(tmp_path / "nothing")


def test_params_are_checked() -> None:
    """Out-of-range simulation parameters are refused with the option's name."""
    table = [
        ({"speedup": 0.5}, "--speedup"),
        ({"speedup": 500.0}, "--speedup"),
        ({"flavour": "inav"}, "--flavour"),
        ({"position_rate": 0.0}, "position_rate"),
        ({"vehicle_speed_factor": 0.9}, "vehicle_speed_factor"),
        ({"timeout": -1.0}, "timeout"),
    ]
    for kwargs, name in table:
        with pytest.raises(ParameterError, match=name):
            SimParams(**kwargs)  # type: ignore[arg-type]


def test_warp_clock_is_continuous() -> None:
    """Changing the speedup never moves simulated time back, and POSIX time follows it."""
    clock = WarpClock(1.0, epoch=1000.0)
    last = clock.monotonic()
    for k in (50.0, 1.0, 200.0, 3.0, 0.5, 80.0):
        clock.speedup = k
        now = clock.monotonic()
        assert now >= last
        assert clock.speedup == k
        posix = clock.time()
        assert clock.monotonic() >= posix - 1000.0 >= now  # one time line, epoch 1000 s
        last = now
    with pytest.raises(ValueError, match="speedup"):
        clock.speedup = 0.0
