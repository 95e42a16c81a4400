"""Exported missions flown by the simulated autopilot's own mission executor, without sockets.

Each UAV's uploaded items (read back from its ``.plan`` file) are flown by
:class:`~mission_export.autopilot.executor.MissionExecutor` on the autopilot's point mass, with
the vehicle parameters ``gcsplan simulate`` gives it: it switches legs at the acceptance sphere,
brakes for corners and cuts them. The flown tracks are judged by the simulation's check
(:func:`~mission_export.sim.check.check_flight`): zone entries and exits, obstacles, speeds,
targets. This is the fleet simulation without UDP, fast enough for many plans; the SITL tests
fly the shipped scenarios over real links.
"""

from __future__ import annotations

import logging

import numpy as np
import pytest

from gcsplan.geodesy import LocalFrame
from mission_export.autopilot.dynamics import PointMass
from mission_export.autopilot.executor import MissionExecutor, MissionState
from mission_export.clock import VirtualClock
from mission_export.export import ExportParams, export_fleet
from mission_export.sampling import SamplingParams
from mission_export.sim.check import CheckParams, check_flight
from mission_export.sim.inputs import load_inputs
from mission_export.sim.params import SimParams, vehicle_params
from mission_export.sim.telemetry import Track

LOG = logging.getLogger("test.flown_by_autopilot")


def fly_folder(folder, trace_dt=0.1, reached=None):
    """Fly every UAV of an export folder; returns the inputs and the tracks (plan frame).

    ``reached``, a dict, receives per UAV ``{seq: time}`` of MISSION_ITEM_REACHED."""
    inputs = load_inputs(folder)
    frame = inputs.plan.scenario.frame
    tracks = {}
    for u in inputs.uavs:
        vp = vehicle_params(inputs, u, SimParams())
        pm = PointMass(vp.dynamics)
        clock = VirtualClock(epoch=1_750_000_000.0)
        first = 1 if vp.flavour == "ardupilot" else 0
        home = LocalFrame(*vp.home)
        got: dict[int, float] = {}
        ex = MissionExecutor(
            lambda u=u: u.mission,
            home,
            clock,
            vp.executor,
            LOG,
            on_reached=lambda seq, got=got, clock=clock: got.setdefault(seq, clock.monotonic()),
            first_index=first,
        )
        if reached is not None:
            reached[u.id] = got
        ex.start(pm)
        dt = vp.dynamics.dt
        every = max(1, round(trace_dt / dt))
        rows, t, step = [], 0.0, 0
        while ex.state != MissionState.COMPLETE and t < 2.0 * inputs.plan.mission_time + 60:
            pm.step(ex.step(pm, t), dt)
            t += dt
            clock.advance(dt)
            step += 1
            if step % every == 0:
                rows.append((t, *pm.position, *pm.velocity))
        assert ex.state == MissionState.COMPLETE and ex.landed, u.name
        a = np.array(rows)
        lat, lon, alt = home.to_geodetic(a[:, 1:4])
        tracks[u.id] = Track(u.id, a[:, 0], np.asarray(frame.to_enu(lat, lon, alt)), a[:, 4:7])
    return inputs, tracks


def _fly(plan, out, firmware):
    export_fleet(plan, out, ExportParams(sampling=SamplingParams(firmware=firmware), rate=1.0))
    inputs, tracks = fly_folder(out)
    return check_flight(inputs.plan, tracks, {uid: True for uid in tracks}, CheckParams())


@pytest.mark.parametrize(
    ("key", "firmware"),
    [("paper-synthetic", "px4"), ("paper-synthetic:5", "px4"), ("helsinki-centre", "ardupilot")],
)
def test_shipped_scenarios_meet_every_bar(tmp_path, shipped_plans, key, firmware):
    """Zones within 5 s of plan, every target, no inflated obstacle entered, speeds within
    the cruise speed and (for a son in its zone) the challenging-zone speed."""
    check = _fly(shipped_plans.get(key), tmp_path / "out", firmware)
    assert check.failures() == []
    assert check.zones and all(abs(r.flown_in - r.planned_in) <= 5 for r in check.zones)


@pytest.mark.parametrize("seed", [0, 3, 6])
def test_random_cities_meet_every_bar(tmp_path, city_plans, seed):
    """The same bars on seeded random cities (3 or 4 UAVs, box buildings and zones)."""
    check = _fly(city_plans.get(seed), tmp_path / "out", "px4")
    assert check.failures() == []


@pytest.mark.parametrize("seed", [0, 3])
def test_hand_plan_zones_and_speeds(tmp_path, make_hand_plan, seed):
    """The hand-made plan (whose UAV 1 crosses N2 as planned): zones within 2 s, speeds."""
    check = _fly(make_hand_plan(seed), tmp_path / "out", "ardupilot" if seed % 2 else "px4")
    for r in check.zones:
        assert abs(r.flown_in - r.planned_in) <= 2.0, r
        assert abs(r.flown_out - r.planned_out) <= 2.0, r
    assert all(s.ok for s in check.speeds)
    assert all(o.ok for o in check.obstacles if o.uav != 1)


def test_recorded_plan_with_crawls_and_sloped_climbs(tmp_path):
    """An older planner's plan (tests/data/plans): sloped climbs and descents, a flyover
    father crawling over its zone at 0.1 m/s. Flown by the autopilot: zones within 5 s, no
    obstacle entered, speeds within the limits."""
    import gzip
    from pathlib import Path

    from gcsplan.planning.plan_io import load_plan

    src = Path(__file__).resolve().parents[1] / "data" / "plans"
    path = tmp_path / "plan.json"
    path.write_bytes(gzip.decompress((src / "paper-synthetic-recorded.plan.json.gz").read_bytes()))
    check = _fly(load_plan(path), tmp_path / "out", "px4")
    assert check.failures() == []


def test_slow_legs_get_small_acceptance_radii(tmp_path):
    """Where the plan crawls (0.1 m/s), a pass-through waypoint's acceptance radius spans at
    most about a second of flight at its leg's commanded speed (a 2 m radius at 0.11 m/s was
    reached 18 s early), and the crawling UAV still meets its zone (recorded plan)."""
    import gzip
    from pathlib import Path

    from gcsplan.planning.plan_io import load_plan

    src = Path(__file__).resolve().parents[1] / "data" / "plans"
    path = tmp_path / "plan.json"
    path.write_bytes(gzip.decompress((src / "paper-synthetic-recorded.plan.json.gz").read_bytes()))
    plan, out = load_plan(path), tmp_path / "out"
    export_fleet(plan, out, ExportParams(rate=1.0))
    slow = 0
    for u in load_inputs(out).uavs:
        speed = 0.0
        for item in u.mission:
            if item.command == 178:
                speed = item.param2
            elif item.command == 16 and item.param1 == 0 and speed < 0.5:
                slow += 1
                assert item.param2 <= max(0.1, 1.25 * speed) + 1e-6, (u.id, item.seq, speed)
    assert slow > 5  # the recorded plan has such legs
