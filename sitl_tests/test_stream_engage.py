"""Engaging offboard over UDP: refused without a running stream; a refusal grounds the fleet."""

from __future__ import annotations

import time
from typing import Any

import numpy as np
import pytest

from mission_export.autopilot import Fleet, FlightMode, VehicleParams
from mission_export.link.mav import mavlink as M
from mission_export.link.offboard import FleetStreamer, StreamParams
from mission_export.link.offboard_source import track_through
from sitl_tests.pymav_ground import running_vehicle

SPEEDUP = 2.0
OFFBOARD = (float(M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED), 6.0, 0.0)  # PX4 main mode 6
PX4_OFFBOARD_CUSTOM = 6 << 16


def stream(g: Any, seconds: float, rate: float = 20.0) -> None:
    """Send hold-here setpoints at ``rate`` Hz of the vehicle's clock for ``seconds``."""
    end = time.monotonic() + seconds / SPEEDUP
    while time.monotonic() < end:
        g.mav.set_position_target_local_ned_send(
            0, g.target, 1, M.MAV_FRAME_LOCAL_NED, 0x0800, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0
        )
        time.sleep(1.0 / rate / SPEEDUP)


def set_offboard(g: Any) -> tuple[int, str | None]:
    """DO_SET_MODE to OFFBOARD: the ACK's result and the STATUSTEXT that explains a refusal."""
    g.drain()
    ack = g.command(M.MAV_CMD_DO_SET_MODE, *OFFBOARD)
    assert ack is not None
    text = None
    if ack.result != M.MAV_RESULT_ACCEPTED:
        st = g.recv("STATUSTEXT", 2.0)
        text = st.text if st is not None else None
    return int(ack.result), text


def heartbeat_mode(g: Any) -> int:
    g.drain()
    hb = g.recv("HEARTBEAT", 3.0, lambda m: m.get_srcSystem() == g.target)
    assert hb is not None
    return int(hb.custom_mode)


def test_offboard_refused_until_setpoints_have_streamed_for_a_second() -> None:
    """No setpoints: DENIED, with the reason, and the vehicle stays in HOLD; after 0.5 s of
    stream still DENIED; after 1.5 s ACCEPTED (HEARTBEAT says OFFBOARD); with the stream
    stopped, arming in OFFBOARD is DENIED and the vehicle stays disarmed."""
    params = VehicleParams(position_rate=5.0)
    with running_vehicle(params, speedup=SPEEDUP) as (vehicle, g):
        result, why = set_offboard(g)
        assert result == M.MAV_RESULT_DENIED and why is not None
        assert "no offboard setpoints" in why
        assert heartbeat_mode(g) != PX4_OFFBOARD_CUSTOM
        stream(g, 0.5)
        result, why = set_offboard(g)
        assert result == M.MAV_RESULT_DENIED and why is not None and "setpoints for" in why
        stream(g, 1.5)
        assert set_offboard(g) == (M.MAV_RESULT_ACCEPTED, None)
        assert heartbeat_mode(g) == PX4_OFFBOARD_CUSTOM
        time.sleep(1.0 / SPEEDUP)  # the stream has stopped: 1 s of silence
        ack = g.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 1)
        assert ack is not None and ack.result == M.MAV_RESULT_DENIED
        g.drain()
        hb = g.recv("HEARTBEAT", 3.0)
        assert hb is not None and not hb.base_mode & M.MAV_MODE_FLAG_SAFETY_ARMED
        with vehicle.lock:
            assert not vehicle.armed


@pytest.mark.parametrize("flavour", ["px4", "ardupilot"])
def test_one_refusal_grounds_the_whole_fleet(flavour: str) -> None:
    """If one vehicle refuses offboard, the streamer reports its reason and nobody takes off:
    the vehicles that had armed are disarmed again and none left the ground."""
    fleet = Fleet.launch(3, VehicleParams(flavour=flavour, trace_interval=0.1), speedup=10.0)
    try:
        refuse = fleet.by_sysid(2)
        with refuse.lock:
            mode = FlightMode.OFFBOARD if flavour == "px4" else FlightMode.GUIDED
            refuse.mode_guards[mode] = lambda v: "preflight check failed"
        pts = [(0, 0, 0), (0, 0, -5), (20, 0, -5), (20, 0, 0)]
        tracks = [track_through(i + 1, pts, [4.0, 6.0, 4.0]) for i in range(3)]
        report = FleetStreamer(tracks, fleet.urls, StreamParams(), fleet.clock).run()
        assert report.aborted is not None and "preflight check failed" in report.aborted
        assert "nobody took off" in report.aborted and not report.ok
        for v in fleet.vehicles:
            with v.lock:
                assert not v.armed, v.sysid
                assert max(row[3] for row in v.trace) == 0.0, v.sysid  # z, ENU metres
                kinds = [k for _, k, _ in v.events if k in ("armed", "disarmed")]
            assert kinds in ([], ["armed", "disarmed"]), (v.sysid, kinds)
    finally:
        fleet.stop()


def test_a_vehicle_off_its_track_start_grounds_the_fleet() -> None:
    """A vehicle standing 8 m from where its track starts (moved after its local origin was
    set): the streamer names it and the distance, and nobody arms."""
    fleet = Fleet.launch(3, VehicleParams(trace_interval=0.1), speedup=10.0)
    try:
        moved = fleet.by_sysid(3)
        with moved.lock:
            x, y, z = moved.pm.position
            moved.pm.position = (x + 8.0, y, z)  # ENU: 8 m east of its local origin
        pts = [(0, 0, 0), (0, 0, -5), (20, 0, -5), (20, 0, 0)]
        tracks = [track_through(i + 1, pts, [4.0, 6.0, 4.0]) for i in range(3)]
        report = FleetStreamer(tracks, fleet.urls, StreamParams(), fleet.clock).run()
        assert report.aborted is not None and "nobody took off" in report.aborted
        assert "uav 3: at N 0.0 E 8.0 m, 8.0 m from its track's start" in report.aborted
        assert "uav 1" not in report.aborted and "uav 2" not in report.aborted
        for v in fleet.vehicles:
            with v.lock:
                assert not v.armed and not any(k == "armed" for _, k, _ in v.events), v.sysid
    finally:
        fleet.stop()


def test_ardupilot_vehicles_are_taken_off_as_their_tracks_leave_the_ground() -> None:
    """ArduPilot fleet (armed in GUIDED on the ground it follows no setpoint): each vehicle
    gets one takeoff command, about takeoff_lead (plus twice the streamer's longest pause
    between looks) before its track (climbing from t = 1, 3 or 5 s) rises liftoff_height, and
    from then on follows its track; it left the ground no earlier than that lead, and flew
    within 0.5 m of the track's height. A vehicle whose takeoff is refused is reported lost
    with the refusal, stays on the ground, and the others fly on."""
    fleet = Fleet.launch(3, VehicleParams(flavour="ardupilot", trace_interval=0.05), speedup=10.0)
    try:
        refuse = fleet.by_sysid(3)
        with refuse.lock:
            refuse.commands[M.MAV_CMD_NAV_TAKEOFF] = lambda v, c: (
                M.MAV_RESULT_DENIED,
                "takeoff denied: test",
            )
        late = (0, 2.0, 4.0)
        tracks = [
            track_through(
                i + 1, [(0, 0, 0), (0, 0, 0), (0, 0, -6), (0, 0, -6)], [1.0 + late[i], 4.0, 3.0]
            )
            for i in range(3)
        ]
        t0: list[float] = []
        params = StreamParams(end_settle=30.0)  # they hover at the end; no landing needed
        streamer = FleetStreamer(tracks, fleet.urls, params, fleet.clock, on_start=t0.append)
        report = streamer.run()
        outcome = {v.sysid: v for v in report.vehicles}
        assert outcome[3].lost is not None and "takeoff denied: test" in outcome[3].lost
        for sysid in (1, 2):
            assert outcome[sysid].lost is None, outcome[sysid]
            takeoffs = [e for e in outcome[sysid].events if "takeoff to" in e]
            assert len(takeoffs) == 1, outcome[sysid].events
        for v, track in zip(fleet.vehicles, tracks, strict=True):
            with v.lock:
                trace = np.array([(row[0], row[3]) for row in v.trace])  # boot s, up m
            if v.sysid == 3:
                assert trace[:, 1].max() == 0.0
                continue
            # Boot time of mission time 0: the streamer's t = 0 on the fleet clock.
            boot0 = t0[0] - (fleet.clock.monotonic() - v.now())
            tau = trace[:, 0] - boot0
            up = -track.rows(np.clip(tau, track.start, track.end))[:, 2]
            lift, _ = streamer.sessions[v.sysid - 1].liftoff(params.liftoff_height)
            first_up = tau[np.argmax(trace[:, 1] > 0.05)]
            lead = params.takeoff_lead + 2.0 * streamer._look_gap
            assert first_up >= lift - lead - 0.2, (v.sysid, first_up, lift, lead)
            flying = (tau >= 0) & (tau <= track.end)
            assert np.max(np.abs(trace[flying, 1] - up[flying])) < 0.5, v.sysid
    finally:
        fleet.stop()
