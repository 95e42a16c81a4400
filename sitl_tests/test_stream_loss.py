"""A link cut for one vehicle while the fleet streams: its failsafe, the report, the others.

Three simulated vehicles (one process, one paced clock at 10x) fly hand-made tracks: climb,
a 100 m leg north at up to 10 m/s, hover, land. At mission time 12 s, in the middle of the leg,
vehicle 2's radio uplink is cut (every datagram from the ground dropped), or its downlink (it
stops answering). Vehicle ground truth (its event log) gives the failsafe's time on its own
clock; positions come from LOCAL_POSITION_NED telemetry received over UDP.
"""

from __future__ import annotations

import math
import queue
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import pytest

from gcsplan.geodesy import LocalFrame
from mission_export.autopilot import Fleet, VehicleParams
from mission_export.clock import SystemClock
from mission_export.link.connection import MavConnection
from mission_export.link.lossy import LossParams, LossyLink
from mission_export.link.offboard import FleetStreamer, StreamParams
from mission_export.link.offboard_report import StreamReport
from mission_export.link.offboard_source import track_through
from mission_export.sim.clock import WarpClock
from mission_export.sim.offboard_flight import VehiclePacing, pace

HOME = LocalFrame(60.16952, 24.95253, 15.0)
SPEEDUP = 10.0
CUT_AT = 12.0  # mission time of the cut, s: vehicle 2 is at full speed on its leg
DT = 0.05  # the vehicles' physics step, s


@dataclass
class Flight:
    """What one streamed flight with a cut gave."""

    report: StreamReport
    events: dict[int, list[tuple[float, str, Any]]]
    positions: dict[int, np.ndarray]  # (t since boot, N, E, D, vN, vE, vD) from telemetry
    cut_at: float  # vehicle 2's clock (s since boot) when its link was cut
    last_setpoint: float  # vehicle 2's clock when it processed its last setpoint


def tracks() -> list[Any]:
    """Climb 10 m in 5 s, 100 m north in 19 s, hover 3 s, descend in 5 s."""
    pts = [(0, 0, 0), (0, 0, -10), (100, 0, -10), (100, 0, -10.001), (100, 0, 0)]
    return [track_through(i + 1, pts, [5.0, 19.0, 3.0, 5.0]) for i in range(3)]


def fly_with_cut(direction: str, on_loss: str) -> Flight:
    """Stream the three tracks, cut vehicle 2's ``direction`` ("uplink"/"downlink") at CUT_AT."""
    clock = pace(WarpClock(1.0))
    clock.speedup = SPEEDUP
    homes = [tuple(float(c) for c in HOME.to_geodetic([15.0 * i, 0.0, 0.0])) for i in range(3)]
    params = [VehicleParams(sysid=i + 1, home=homes[i], position_rate=10.0) for i in range(3)]  # type: ignore[arg-type]
    fleet = Fleet(params, clock, max_rate=400.0).start()
    v2 = fleet.by_sysid(2)
    links = {url: MavConnection(url, clock=SystemClock()) for url in fleet.urls}
    taps = {i + 1: links[url].tap() for i, url in enumerate(fleet.urls)}
    positions: dict[int, list[tuple[float, ...]]] = {1: [], 2: [], 3: []}
    pacing = VehiclePacing(clock, fleet.vehicles, 20.0)
    state: dict[str, float] = {}
    streamer: FleetStreamer | None = None

    def poll() -> None:
        for sysid, q in taps.items():
            while True:
                try:
                    m = q.get_nowait()
                except queue.Empty:
                    break
                if m.get_type() == "LOCAL_POSITION_NED" and m.get_srcSystem() == sysid:
                    positions[sysid].append(
                        (m.time_boot_ms / 1000.0, m.x, m.y, m.z, m.vx, m.vy, m.vz)
                    )
        assert streamer is not None
        pacing.poll(s.track.sysid for s in streamer.sessions if not s.streaming)
        tau = streamer.mission_time()
        if tau is not None and tau >= CUT_AT and "cut" not in state:
            with v2.lock:
                cut = LossParams(drop=1.0)
                v2.link = (
                    LossyLink(cut, LossParams())
                    if direction == "uplink"
                    else LossyLink(LossParams(), cut)
                )
                state["cut"] = v2.now()
                state["last"] = v2.offboard.last.t if v2.offboard.last else math.nan
            pacing.poll([2])  # a cut vehicle no longer holds the simulation back

    try:
        streamer = FleetStreamer(
            tracks(),
            fleet.urls,
            StreamParams(rate=20.0, on_loss=on_loss, heartbeat_timeout=3.0),
            clock,
            link_clock=SystemClock(),
            on_poll=poll,
            connections=links,
        )
        report = streamer.run()
        clock.speedup = 4 * SPEEDUP
        end = clock.monotonic() + 15.0  # let the held vehicles settle, keep reading telemetry
        while clock.monotonic() < end:
            poll()
            clock.sleep(0.2)
    finally:
        pacing.close()
        for conn in links.values():
            conn.close()
        fleet.stop()
    assert fleet.runner.error is None
    events = {}
    for v in fleet.vehicles:
        with v.lock:
            events[v.sysid] = list(v.events)
    pos = {k: np.array(v) for k, v in positions.items()}
    return Flight(report, events, pos, state["cut"], state["last"])


def mode_changes(events: list[tuple[float, str, Any]]) -> list[tuple[float, str]]:
    return [(t, v) for t, kind, v in events if kind == "mode"]


def settled_after(pos: np.ndarray, t: float) -> tuple[float, float]:
    """Largest reported speed (m/s) and largest distance (m) from the first reported position
    after time ``t`` (vehicle clock), from LOCAL_POSITION_NED."""
    after = pos[pos[:, 0] >= t]
    assert len(after) > 20, "too little telemetry after the hold"
    d = np.linalg.norm(after[:, 1:4] - after[0, 1:4], axis=1)
    return float(np.max(np.linalg.norm(after[:, 4:7], axis=1))), float(np.max(d))


@dataclass
class _Cache:
    flights: dict[tuple[str, str], Flight] = field(default_factory=dict)


_CACHE = _Cache()


def flight(direction: str, on_loss: str) -> Flight:
    key = (direction, on_loss)
    if key not in _CACHE.flights:
        _CACHE.flights[key] = fly_with_cut(direction, on_loss)
    return _CACHE.flights[key]


@pytest.mark.parametrize("on_loss", ["continue", "hold-all"])
def test_cut_vehicle_holds_within_a_second(on_loss: str) -> None:
    """Uplink cut: vehicle 2 switches to HOLD more than 1 s after its last setpoint and at
    most 1 s (+ one physics step) after the cut, says why in a STATUSTEXT the streamer
    reports, and then hovers where it stopped."""
    f = flight("uplink", on_loss)
    lost = [t for t, kind, _ in f.events[2] if kind == "offboard_lost"]
    holds = [t for t, mode in mode_changes(f.events[2]) if mode == "HOLD" and t > f.cut_at]
    assert len(lost) == 1 and holds and holds[0] == lost[0]
    assert 1.0 < holds[0] - f.last_setpoint <= 1.0 + DT + 1e-6
    assert 0.0 < holds[0] - f.cut_at <= 1.0 + DT + 1e-6
    v2 = next(v for v in f.report.vehicles if v.sysid == 2)
    assert v2.lost is not None and "left offboard" in v2.lost and "HOLD" in v2.lost
    assert any("Offboard lost" in e for e in v2.events)
    speed, drift = settled_after(f.positions[2], holds[0] + 5.0)
    assert speed < 0.1 and drift < 0.2
    assert not f.report.ok


def test_continue_lets_the_others_finish() -> None:
    """--on-loss continue: vehicles 1 and 3 fly their whole tracks and land."""
    f = flight("uplink", "continue")
    for sysid in (1, 3):
        out = next(v for v in f.report.vehicles if v.sysid == sysid)
        assert out.ok, out.line()
        assert mode_changes(f.events[sysid])[-1][1] == "LAND"
        assert [k for _, k, _ in f.events[sysid] if k == "disarmed"]
    assert f.report.held_all is None


def test_hold_all_stops_everyone() -> None:
    """--on-loss hold-all: once vehicle 2 is seen lost, vehicles 1 and 3 are switched to HOLD
    (a mode change) and hover; nobody lands; the report says so."""
    f = flight("uplink", "hold-all")
    assert f.report.held_all is not None and "uav 2" in f.report.held_all
    hold2 = next(t for t, m in mode_changes(f.events[2]) if m == "HOLD" and t > f.cut_at)
    for sysid in (1, 3):
        modes = mode_changes(f.events[sysid])
        held = [t for t, m in modes if m == "HOLD" and t > f.cut_at - 1.0]
        assert held and modes[-1][1] == "HOLD" and not [m for _, m in modes if m == "LAND"]
        assert hold2 < held[0] < hold2 + 3.0  # after the loss is heard on the ground
        speed, _ = settled_after(f.positions[sysid], held[0] + 5.0)
        assert speed < 0.1
        out = next(v for v in f.report.vehicles if v.sysid == sysid)
        assert any("holding (HOLD mode)" in e for e in out.events)


def test_silent_vehicle_is_reported_and_held() -> None:
    """Downlink cut (vehicle 2 stops answering): the streamer reports no heartbeat within
    its 3 s timeout (+ its polling), and with hold-all every vehicle, the silent one too
    (it still hears the ground), is switched to HOLD."""
    f = flight("downlink", "hold-all")
    v2 = next(v for v in f.report.vehicles if v.sysid == 2)
    assert v2.lost is not None and v2.lost.startswith("no heartbeat")
    seen = float(v2.lost.split()[3])
    assert 3.0 <= seen < 3.0 + 1.5  # the last heartbeat came up to 1 s before the cut
    for sysid in (1, 2, 3):
        modes = mode_changes(f.events[sysid])
        assert modes[-1][1] == "HOLD" and not [m for _, m in modes if m == "LAND"], sysid
    assert not [e for e in f.events[2] if e[1] == "offboard_lost"]  # its uplink was fine
