"""Offboard streaming to a whole fleet from one process, on one clock.

:class:`FleetStreamer` flies every UAV's setpoint track (:mod:`.offboard_source`) on its vehicle:

1. connect (one :class:`~.connection.MavConnection` per distinct URL, each with its own signing
   link id; the connection sends our GCS HEARTBEAT at 1 Hz) and wait for every vehicle's
   HEARTBEAT;
2. stream each vehicle its first setpoint for ``prestream`` seconds (PX4 refuses OFFBOARD
   unless setpoints already arrive);
3. per vehicle, in parallel: MAV_CMD_DO_SET_MODE to offboard (PX4 OFFBOARD, ArduPilot GUIDED),
   then MAV_CMD_COMPONENT_ARM_DISARM, each COMMAND_LONG resent until its COMMAND_ACK
   (:class:`~.command.CommandMachine`). If any vehicle refuses, none flies: the engaged ones are
   disarmed and put in HOLD;
4. t = 0 is one tick of the fleet clock, ``start_delay`` after the last vehicle engaged, for
   every vehicle; tick ``k`` then streams each vehicle its track at mission time
   ``(k - k0) / rate`` (:mod:`.offboard_schedule`: absolute deadlines, no drift). An
   ArduPilot vehicle (GUIDED follows no setpoint on the ground) gets MAV_CMD_NAV_TAKEOFF to
   ``liftoff_height`` ``takeoff_lead`` (and twice the longest pause between two looks at the
   vehicles) before its track first rises that high; its setpoints
   hold that height until the track gets there (:attr:`VehicleSession.floor`);
5. ``end_settle`` after its last setpoint a vehicle is switched to LAND (its track ends on the
   ground) or HOLD, and streaming to it stops once it acknowledged.

SET_POSITION_TARGET_LOCAL_NED, as sent (common.xml): ``time_boot_ms`` ms since the streamer
started, on the fleet clock (uint32); ``coordinate_frame`` MAV_FRAME_LOCAL_NED (metres NED about
the vehicle's home, which is where the exported setpoints are: each UAV's slot); ``type_mask``
:data:`TYPE_MASK` = 0x0800, bit by bit:

- bits 0-2 (1, 2, 4): x, y, z ignored? 0: the position is used;
- bits 3-5 (8, 16, 32): vx, vy, vz ignored? 0: velocity feed-forward;
- bits 6-8 (64, 128, 256): afx, afy, afz ignored? 0: acceleration feed-forward;
- bit 9 (512): FORCE_SET? 0: af* are accelerations, not forces;
- bit 10 (1024): yaw ignored? 0: yaw from the setpoints file (0 = north, +pi/2 = east);
- bit 11 (2048): yaw rate ignored? 1.

Loss. A vehicle is lost when no HEARTBEAT came for ``heartbeat_timeout`` seconds, or when, after
it was seen flying offboard, it leaves that mode or disarms by itself (a failsafe, a pilot).
It is reported at once, and then ``on_loss``:

- ``"continue"``: the others fly on. A silent vehicle keeps getting its setpoints (if only its
  telemetry died it flies on; if its uplink died too, its own offboard-loss failsafe holds it);
  one that left offboard is no longer streamed to;
- ``"hold-all"``: every vehicle still flying is switched to HOLD by a mode change
  (MAV_CMD_DO_SET_MODE, ACK checked): its autopilot brakes to a stop and hovers whatever
  happens to the link afterwards, which a streamed constant setpoint could not promise. A
  vehicle that does not acknowledge instead gets a constant setpoint at its last reported
  position. The streamer then ends and leaves the fleet hovering for a pilot to take over.
"""

from __future__ import annotations

import logging
import math
import sys
import time as _time
from collections.abc import Callable, Mapping, Sequence
from concurrent.futures import Future, ThreadPoolExecutor
from typing import Any

from gcsplan.errors import GcsplanError, LinkError, ParameterError

from ..clock import Clock, ScaledClock, SystemClock
from .connection import MavConnection, VehicleInfo, parse_url, real_seconds
from .mav import mavlink
from .offboard_params import ON_LOSS, TYPE_MASK, StreamParams
from .offboard_phases import Phases
from .offboard_report import StreamReport, VehicleOutcome
from .offboard_schedule import StreamScheduler
from .offboard_session import Phase, VehicleSession
from .offboard_source import SetpointTrack
from .progress import ProgressDisplay
from .signing import SigningParams, connection_signing

__all__ = ["ON_LOSS", "TYPE_MASK", "FleetStreamer", "StreamParams", "stream_fleet"]

M = mavlink
_POLL_REAL = 0.02  # real seconds between two looks at the vehicles
_log = logging.getLogger("mission_export.link.offboard")


class FleetStreamer(Phases):
    """Stream setpoint tracks to their vehicles (module docstring); :meth:`run` does it all.

    Parameters
    ----------
    tracks : sequence of SetpointTrack
        One per UAV.
    urls : sequence of str
        One connection URL per track (the same URL may serve several sysids).
    params : StreamParams
        Rates, timeouts, loss policy.
    clock : Clock
        The fleet clock (a ScaledClock at speedup K streams K times faster in real time).
    display : ProgressDisplay, optional
        Per-vehicle state lines.
    signing : SigningParams, optional
        Sign everything and accept only signed messages; connection ``i`` uses link id i + 1.
    link_clock : Clock, optional
        Clock of the command protocol (ACK timeouts) and of the connections (GCS heartbeat,
        first-heartbeat wait); default ``clock``. A simulation fast-forwards the fleet clock
        but keeps ground protocol timeouts on real time.
    on_start : callable, optional
        Called with the fleet-clock time of t = 0 once it is fixed.
    on_poll : callable, optional
        Called every time the streamer looks at the vehicles (about 50 times a real second).
    connections : mapping of URL to MavConnection, optional
        Connections already open (a simulation's own ground links): used as they are, not
        closed at the end, and signed only if their owner set signing up.
    """

    def __init__(
        self,
        tracks: Sequence[SetpointTrack],
        urls: Sequence[str],
        params: StreamParams | None = None,
        clock: Clock | None = None,
        display: ProgressDisplay | None = None,
        signing: SigningParams | None = None,
        link_clock: Clock | None = None,
        on_start: Callable[[float], None] | None = None,
        on_poll: Callable[[], None] | None = None,
        connections: Mapping[str, MavConnection] | None = None,
    ) -> None:
        if len(tracks) != len(urls):
            raise ParameterError(f"{len(urls)} connection URLs for {len(tracks)} UAVs")
        if not tracks:
            raise ParameterError("nothing to stream: no UAVs")
        seen: dict[tuple[str, int], str] = {}
        for tr, url in zip(tracks, urls, strict=True):
            key = (parse_url(url).url, tr.sysid)
            if key in seen:
                raise ParameterError(
                    f"{tr.name} and {seen[key]} both use sysid {tr.sysid} on {key[0]}"
                )
            seen[key] = tr.name
        self.tracks = list(tracks)
        self.urls = [parse_url(u).url for u in urls]
        self.p = params or StreamParams()
        self.clock: Clock = clock or SystemClock()
        self.link_clock: Clock = link_clock or self.clock
        self.on_start = on_start
        self.on_poll = on_poll
        self.display = display
        self.signing = signing
        self.sessions: list[VehicleSession] = []
        self.k0: int | None = None
        self.held_all: str | None = None
        self._boot = self.clock.monotonic()
        self._given = {parse_url(u).url: c for u, c in (connections or {}).items()}
        self._connections: dict[str, MavConnection] = {}
        self._scheduler = StreamScheduler(self.clock, self.p.rate, self._tick)
        self._pool = ThreadPoolExecutor(
            max_workers=max(4, 2 * len(tracks)), thread_name_prefix="cmd"
        )
        self._pending: dict[int, Future[None]] = {}

    # ----------------------------------------------------------------- the whole flight
    def run(self) -> StreamReport:
        """Connect, engage, fly, end; never raises for one vehicle's trouble (see the report)."""
        aborted: str | None = None
        switch = sys.getswitchinterval()
        if self.p.switch_interval is not None:
            sys.setswitchinterval(min(switch, self.p.switch_interval))
        try:
            self._connect()
            self._scheduler.start()
            self._show()
            aborted = self._prestream() or self._check_start() or self._engage()
            if aborted is None:
                self._fly()
        finally:
            sys.setswitchinterval(switch)
            self._scheduler.stop()
            self._pool.shutdown(wait=True)
            for s in self.sessions:
                s.close()
            for url, conn in self._connections.items():
                if url not in self._given:
                    conn.close()
            if self.display is not None:
                self.display.close()
        if self._scheduler.error is not None:
            raise LinkError(f"the setpoint stream stopped: {self._scheduler.error!r}")
        return self._report(aborted)

    def dry_run(self, seconds: float) -> StreamReport:
        """Stream every track from t = 0 for ``seconds`` without waiting for vehicles or
        commanding them (a recorder or a benchmark sink at the other end); returns the report.

        The connections still send GCS heartbeats; each endpoint is taken to be a PX4 vehicle
        with the track's sysid and component 1.
        """
        switch = sys.getswitchinterval()
        if self.p.switch_interval is not None:
            sys.setswitchinterval(min(switch, self.p.switch_interval))
        try:
            self._open()
            for tr, url in zip(self.tracks, self.urls, strict=True):
                info = VehicleInfo(tr.sysid, 1, M.MAV_AUTOPILOT_PX4, M.MAV_TYPE_QUADROTOR)
                session = VehicleSession(tr, self._connections[url], info, url, self.clock)
                session.phase = Phase.FLYING
                self.sessions.append(session)
            self.k0 = 0
            self._scheduler.start()
            if isinstance(self.clock, SystemClock | ScaledClock):
                _time.sleep(real_seconds(self.clock, seconds))
            else:
                self.clock.sleep(seconds)
        finally:
            sys.setswitchinterval(switch)
            self._scheduler.stop()
            self._pool.shutdown(wait=True)
            for session in self.sessions:
                session.close()
            for url, conn in self._connections.items():
                if url not in self._given:
                    conn.close()
        return self._report(None)

    def mission_time(self) -> float | None:
        """Seconds since the common t = 0 (None before it is set)."""
        if self.k0 is None:
            return None
        return self.clock.monotonic() - self._scheduler.deadline(self.k0)

    # ----------------------------------------------------------------- connecting
    def _open(self) -> None:
        """One connection per distinct URL (given ones as they are), link ids 1, 2, ..."""
        for i, url in enumerate(dict.fromkeys(self.urls)):
            if url in self._given:
                self._connections[url] = self._given[url]
                continue
            hook = None
            if self.signing is not None:
                hook = connection_signing(self.signing.with_link_id(i + 1))
            self._connections[url] = MavConnection(url, self.p.connection, self.link_clock, hook)

    def _connect(self) -> None:
        self._open()
        waits = {
            tr.name: self._pool.submit(self._connections[url].wait_vehicle, tr.sysid)
            for tr, url in zip(self.tracks, self.urls, strict=True)
        }
        missing = []
        for tr, url in zip(self.tracks, self.urls, strict=True):
            try:
                info = waits[tr.name].result()
            except GcsplanError as exc:
                missing.append(f"{tr.name}: {exc}{self._signing_hint(url)}")
                continue
            self.sessions.append(VehicleSession(tr, self._connections[url], info, url, self.clock))
        if missing:
            raise LinkError("; ".join(missing))

    def _signing_hint(self, url: str) -> str:
        signer = getattr(self._connections[url].mavfile, "gcsplan_signer", None)
        if signer is None:
            return ""
        if signer.rejected:
            return (
                f" ({signer.rejected} packets from it refused by signing: does the vehicle "
                "have the same key?)"
            )
        # A vehicle that refuses our packets never learns our address, so it says nothing.
        return " (signing is on: a vehicle with another key, or none, ignores us)"

    # ----------------------------------------------------------------- streaming
    def _tick(self, k: int) -> None:
        k0, rate = self.k0, self.p.rate
        boot_ms = round((self.clock.monotonic() - self._boot) * 1000) & 0xFFFFFFFF
        for s in self.sessions:
            if not s.streaming:
                continue
            r = s.row(k, k0, rate)
            s.connection.send(
                M.MAVLink_set_position_target_local_ned_message(
                    boot_ms,
                    s.track.sysid,
                    s.info.compid,
                    M.MAV_FRAME_LOCAL_NED,
                    TYPE_MASK,
                    *r,
                    0.0,
                )
            )
            s.sent += 1

    # ----------------------------------------------------------------- helpers
    def _pause(self, at_most: float = math.inf) -> None:
        if isinstance(self.clock, SystemClock | ScaledClock):
            _time.sleep(max(0.0, min(_POLL_REAL, real_seconds(self.clock, at_most))))
        else:
            self.clock.sleep(min(0.05, max(at_most, 0.0)))

    def _event(self, s: VehicleSession, text: str) -> None:
        tau = self.mission_time()
        when = f"t={tau:+.1f} s" if tau is not None else "before t=0"
        s.events.append((self.clock.monotonic(), f"{text} ({when})"))
        _log.info("%s: %s (%s)", s.label, text, when)

    def _show(self) -> None:
        if self.display is None:
            return
        tau = self.mission_time()
        for s in self.sessions:
            tel = s.telemetry
            text = f"{s.phase.value} [{s.mode_name}{', armed' if tel.armed else ''}]"
            if s.lost:
                text += f" LOST: {s.lost}"
            total = max(1, round(s.track.end))
            done = 0 if tau is None else min(total, max(0, round(tau)))
            self.display.update(s.track.name, text, done, total)

    def _report(self, aborted: str | None) -> StreamReport:
        outcomes = [
            VehicleOutcome(
                s.track.name,
                s.track.sysid,
                s.url,
                s.phase.value,
                s.lost,
                tuple(text for _, text in s.events),
                s.sent,
            )
            for s in self.sessions
        ]
        return StreamReport(
            outcomes,
            aborted=aborted,
            held_all=self.held_all,
            ticks=self._scheduler.ticks,
            skipped=self._scheduler.skipped,
            max_late=self._scheduler.max_late,
        )


def stream_fleet(
    tracks: Sequence[SetpointTrack],
    urls: Sequence[str],
    params: StreamParams | None = None,
    clock: Clock | None = None,
    display: ProgressDisplay | None = None,
    signing: SigningParams | None = None,
    **hooks: Any,
) -> StreamReport:
    """Build a :class:`FleetStreamer` and run it; returns its report.

    ``hooks``: ``link_clock``, ``on_start``, ``on_poll`` as for :class:`FleetStreamer`.
    """
    return FleetStreamer(tracks, urls, params, clock, display, signing, **hooks).run()
