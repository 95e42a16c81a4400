"""Fleet upload: parallel vehicles, per-vehicle outcomes, progress display."""

from __future__ import annotations

import contextlib
import io
import threading

import pytest

from gcsplan.errors import ParameterError
from mission_export.clock import VirtualClock
from mission_export.link.fleet_upload import FleetUploadParams, VehiclePlan, upload_fleet
from mission_export.link.mav import mavlink
from mission_export.link.progress import ProgressDisplay
from mission_export.link.transfer import MissionState, TransferParams

PARAMS = FleetUploadParams(transfer=TransferParams(attempts=1))


def fleet(fakes, n, **per_vehicle):
    """n plans and their fake vehicles; ``per_vehicle[name]`` holds FakeVehicle knobs."""
    plans, vehicles = [], {}
    for i in range(n):
        name = f"uav{i + 1}"
        plans.append(
            VehiclePlan(
                name,
                i + 1,
                f"udpout:127.0.0.1:{14540 + i}",
                tuple(fakes.waypoints(10 + i, seed=i)),
                tuple(fakes.waypoints(4, seed=50 + i, mission_type=1)),
            )
        )
        vehicles[name] = fakes.Vehicle(sysid=i + 1, **per_vehicle.get(name, {}))
    return plans, vehicles


def opener(fakes, vehicles, barrier=None):
    """An open_link that joins each plan to its fake vehicle on its own virtual clock."""

    @contextlib.contextmanager
    def open_link(plan):
        if barrier is not None:
            barrier.wait(timeout=10)
        link = fakes.Link(vehicles[plan.name], VirtualClock())
        link.name = plan.label
        yield link

    return open_link


def no_fence(vehicle):
    """Make a fake vehicle answer every fence operation with MAV_MISSION_UNSUPPORTED."""
    original = vehicle.handle

    def handle(msg, now):
        if getattr(msg, "mission_type", 0) == 1 and msg.get_type().startswith("MISSION_"):
            return [vehicle._ack(mavlink.MAV_MISSION_UNSUPPORTED, 1)]
        return original(msg, now)

    vehicle.handle = handle


def test_outcomes_per_vehicle(fakes):
    """Good vehicles verify; a silent one is unknown; a fence refusal fails only that vehicle."""
    plans, vehicles = fleet(fakes, 5, uav2={"silent": True})
    no_fence(vehicles["uav4"])
    out = upload_fleet(plans, PARAMS, open_link=opener(fakes, vehicles))
    by = {o.name: o for o in out}
    assert [o.name for o in out] == [p.name for p in plans]
    for name in ("uav1", "uav3", "uav5"):
        assert by[name].ok and by[name].mission is MissionState.VERIFIED
        assert by[name].fence is MissionState.VERIFIED
        assert "verified (mission" in by[name].line()
    assert not by["uav2"].ok and by["uav2"].mission is MissionState.UNKNOWN
    assert by["uav2"].fence is MissionState.UNTOUCHED and "timed out" in by["uav2"].error
    assert by["uav4"].mission is MissionState.VERIFIED and by["uav4"].fence is MissionState.UNKNOWN
    assert "MAV_MISSION_UNSUPPORTED" in by["uav4"].line() and "FAILED" in by["uav4"].line()
    assert "uav4 (sysid 4 at udpout:127.0.0.1:14543)" in by["uav4"].error


def test_empty_fence_on_vehicle_without_fences_is_fine(fakes):
    """No fence to send and a vehicle without fence support: verified mission, a note, success."""
    plans, vehicles = fleet(fakes, 1)
    plans = [VehiclePlan(plans[0].name, 1, plans[0].url, plans[0].mission, ())]
    no_fence(vehicles["uav1"])
    (out,) = upload_fleet(plans, PARAMS, open_link=opener(fakes, vehicles))
    assert out.ok and any("no fence support" in n for n in out.notes)


def test_vehicles_run_in_parallel(fakes):
    """All six vehicles are being served at the same time (a barrier needs all six at once)."""
    plans, vehicles = fleet(fakes, 6)
    barrier = threading.Barrier(6)  # breaks, failing the opens, unless all six wait together
    out = upload_fleet(plans, PARAMS, open_link=opener(fakes, vehicles, barrier))
    assert all(o.ok for o in out), [o.line() for o in out]
    assert not barrier.broken
    for p in plans:
        assert len(vehicles[p.name].stored[0]) == len(p.mission)


def test_sends_happen_under_the_transfer_lock(fakes):
    """A fake link that checks the lock on every send sees it held each time."""
    plans, vehicles = fleet(fakes, 2)
    unlocked = []

    @contextlib.contextmanager
    def open_link(plan):
        link = fakes.Link(vehicles[plan.name], VirtualClock())
        send = link.send

        def checked(msg):
            if not link.transfer_lock.locked():
                unlocked.append(msg.get_type())
            send(msg)

        link.send = checked
        yield link

    assert all(o.ok for o in upload_fleet(plans, PARAMS, open_link=open_link))
    assert unlocked == []


def test_duplicate_vehicles_are_refused(fakes):
    """Two plans for one (url, sysid), or two plans with one name, are a ParameterError."""
    plans, _ = fleet(fakes, 2)
    twin = VehiclePlan("uav9", plans[0].sysid, plans[0].url.replace("udpout:", "udpout://"), ())
    with pytest.raises(ParameterError, match="uav9 and uav1 both use sysid 1"):
        upload_fleet([plans[0], twin])
    with pytest.raises(ParameterError, match="'uav1' appears twice"):
        upload_fleet([plans[0], VehiclePlan("uav1", 7, plans[1].url, ())])


def test_plain_progress_lines_when_not_a_terminal(fakes):
    """Off a terminal the display writes plain lines: phases and quarters, no escape codes."""
    plans, vehicles = fleet(fakes, 2)
    stream = io.StringIO()
    display = ProgressDisplay([p.name for p in plans], stream)
    assert not display.tty
    upload_fleet(plans, PARAMS, display=display, open_link=opener(fakes, vehicles))
    text = stream.getvalue()
    assert "\x1b" not in text
    lines = text.splitlines()
    assert any(line.startswith("uav1  mission upload 10/10") for line in lines)
    assert any(line.startswith("uav2  fence verify 4/4") for line in lines)
    assert sum("mission upload" in line and line.startswith("uav2") for line in lines) <= 5


def test_terminal_progress_redraws_in_place():
    """On a terminal the block of vehicle lines is redrawn in place, throttled by the clock."""
    clock = VirtualClock()
    stream = io.StringIO()
    display = ProgressDisplay(["a", "bb"], stream, tty=True, clock=clock, refresh_hz=10)
    display.update("a", "mission upload", 0, 100)
    first = stream.getvalue()
    assert first.count("\n") == 2 and "\x1b[" not in first.split("\x1b[2K")[0]
    for k in range(1, 50):  # same phase, no time passes: no redraw
        display.update("a", "mission upload", k, 100)
    assert stream.getvalue() == first
    clock.advance(0.2)
    display.update("a", "mission upload", 60, 100)
    redraw = stream.getvalue()[len(first) :]
    assert redraw.startswith("\x1b[2F") and "[############--------] 60/100" in redraw
    display.update("bb", "done")
    display.close()
    assert stream.getvalue().rstrip("\n").rsplit("\x1b[2K", 1)[-1].startswith("bb  done")
