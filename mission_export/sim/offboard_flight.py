"""Offboard mode: fly the exported setpoint streams on the simulated fleet.

The fleet streamer (:class:`~mission_export.link.offboard.FleetStreamer`) does what it does for
real vehicles: it streams every UAV's setpoints CSV (``fleet.json``) before the switch, puts
each vehicle in offboard and arms it (COMMAND_ACK checked), starts all tracks at one t = 0 of
the fleet clock and lands each vehicle at the end of its track. Here the fleet clock is the
simulation's warp clock, already fast-forwarded (setpoint rates, the vehicles' loss timeout and
mission time are all simulated seconds), while command timeouts stay on real time as in
mission mode. Mission time 0 of the recorded telemetry is the streamer's t = 0.

The streamer uses the simulation's own ground links (one per vehicle, real-time clock), so each
vehicle's telemetry is parsed once.

Pacing: simulated time may not run more than two ticks ahead of the last setpoint sent, nor
of the last setpoint each vehicle has processed (:class:`PacedWarpClock`, a
:class:`~.clock.WarpClock` held back by the stream scheduler and by each vehicle's setpoint
handler). If this process is starved by a busy machine, the whole simulation waits instead of
the vehicles flying on without setpoints (or the stream outrunning a stalled vehicle loop): the
flight and its check do not depend on the load. A vehicle that hears nothing for half a real
second (its link is cut) stops holding time, so its failsafe is simulated as it would happen.

Rate: at speedup K the streamer sends K times the nominal rate per vehicle in real time. The
setpoints are streamed at the export's own rate (``setpoint_rate_hz``, 20 Hz by default), at
least ``min_rate``, so that the autopilot's 1 s loss timeout always sees many setpoints.
"""

from __future__ import annotations

import math
import threading
import time as _time
from collections.abc import Callable, Iterable
from dataclasses import replace
from typing import Any

from gcsplan.errors import LinkError

from ..clock import SystemClock
from ..link.offboard import FleetStreamer, StreamParams
from ..link.offboard_source import tracks_from_manifest
from .clock import WarpClock
from .fleet_run import SimFleet
from .takeoff import TakeoffRate

__all__ = ["PacedWarpClock", "VehiclePacing", "fly_offboard", "pace"]


class PacedWarpClock(WarpClock):
    """A warp clock whose time never passes the hold points its users keep moving forward.

    ``hold(until, key)``: simulated time stands still at the smallest hold if it gets there,
    and runs on at the speedup once that hold moves (no catch-up burst); ``hold(math.inf,
    key)`` releases ``key``. The clock stays monotonic. Made from a running
    :class:`~.clock.WarpClock` by :func:`pace`.
    """

    def _start_pacing(self, now: float, speedup: float) -> None:
        self._pace_lock = threading.Lock()
        self._pace = (_time.monotonic(), now, speedup)  # real s, simulated s, rate
        self._held = math.inf
        self._holds: dict[object, float] = {}
        self._held_since: dict[object, float] = {}

    @property
    def speedup(self) -> float:
        """Current ratio of simulated to real seconds."""
        return self._pace[2]

    @speedup.setter
    def speedup(self, value: float) -> None:
        rate = float(value)
        if not rate > 0:
            raise ValueError(f"speedup must be > 0, got {value!r}")
        with self._pace_lock:
            now = self._now()
            self._pace = (_time.monotonic(), now, rate)

    def _now(self) -> float:
        r0, s0, k = self._pace
        real = _time.monotonic()
        t = s0 + (real - r0) * k
        if t > self._held:  # stand still at the hold: re-anchor there
            self._pace = (real, self._held, k)
            return self._held
        return t

    def sleep(self, seconds: float) -> None:
        """Sleep ``seconds`` of simulated time at the current speedup (a hold may make the
        clock show less time passed)."""
        if seconds > 0:
            _time.sleep(seconds / self._pace[2])

    def monotonic(self) -> float:
        """Simulated seconds since the clock was made, never past the hold."""
        with self._pace_lock:
            return self._now()

    def hold(self, until: float, key: object = None) -> None:
        """Let time run up to ``until`` (simulated seconds) and no further, for ``key``."""
        with self._pace_lock:
            now = self._now()
            if math.isinf(until):
                self._holds.pop(key, None)
            else:
                self._holds[key] = max(float(until), now)
            self._held = min(self._holds.values(), default=math.inf)

    def holding(self) -> dict[object, float]:
        """Holders whose hold is stopping time now, each with the real time it has waited."""
        with self._pace_lock:
            now, real = self._now(), _time.monotonic()
            out = {}
            for key, until in self._holds.items():
                if until <= now:
                    out[key] = real - self._held_since.setdefault(key, real)
                else:
                    self._held_since.pop(key, None)
            return out


def pace(clock: WarpClock) -> PacedWarpClock:
    """Turn a running warp clock into a :class:`PacedWarpClock` in place (same object, so the
    vehicles and links that hold it follow the pacing); returns it."""
    if isinstance(clock, PacedWarpClock):
        return clock
    now, speedup = clock.monotonic(), clock.speedup
    clock.__class__ = PacedWarpClock
    assert isinstance(clock, PacedWarpClock)
    clock._start_pacing(now, speedup)
    return clock


def fly_offboard(sim: SimFleet, params: StreamParams | None = None) -> list[int]:
    """Stream, engage, fly and land the fleet; returns the UAVs that did not land in time.

    Raises
    ------
    LinkError
        A vehicle did not answer or refused offboard or arming (nobody took off then), or
        the stream itself failed.
    """
    inputs = sim.inputs
    tracks = tracks_from_manifest(inputs.manifest.path, [u.id for u in inputs.uavs])
    rate = float(inputs.manifest.document.get("setpoint_rate_hz") or 20.0)
    p = params or StreamParams(rate=max(rate, 20.0), connection=sim.params.connection)
    if params is None and sim.params.timeout is not None:
        p = replace(p, finish_timeout=sim.params.timeout)
    urls = [sim.vehicle(u.id).url for u in inputs.uavs]
    links = {sim.vehicle(u.id).url: sim.connections[u.id] for u in inputs.uavs}
    vehicles = [sim.vehicle(u.id) for u in inputs.uavs]
    for v in vehicles:
        _full_climb(v)
    sim.warp()
    pacing = VehiclePacing(pace(sim.clock), vehicles, p.rate)

    def started(t0: float) -> None:
        # Mission time 0 on the fleet clock's POSIX time line, as mark_start() would say.
        sim.start_utc = sim.clock.time() - (sim.clock.monotonic() - t0)
        sim.progress.start(sim.start_utc)

    streamer: FleetStreamer | None = None

    def poll() -> None:
        sim.check_alive()
        sim.recorder.pump()
        if sim.start_utc is not None:
            sim.progress.update(sim.params.status_interval)
        if streamer is not None:
            pacing.poll(s.track.sysid for s in streamer.sessions if not s.streaming)

    try:
        streamer = FleetStreamer(
            tracks,
            urls,
            p,
            sim.clock,
            link_clock=SystemClock(),
            on_start=started,
            on_poll=poll,
            connections=links,
        )
        report = streamer.run()
    finally:
        pacing.close()
    for line in report.lines():
        sim.progress.say(line)
    if report.aborted:
        raise LinkError(report.aborted)
    if sim.start_utc is None:
        raise LinkError("the offboard stream ended before mission time 0")
    return sim.wait_until_landed()


def _full_climb(vehicle: Any) -> None:
    """Give the vehicle its full climb limit: the takeoff is a part of the streamed trajectory,
    not a NAV_TAKEOFF climbing at the mission's takeoff rate (:class:`~.takeoff.TakeoffRate`)."""
    with vehicle.lock:
        for hook in [h for h in vehicle.step_hooks if isinstance(h, TakeoffRate)]:
            vehicle.pm.params = hook.full
            vehicle.step_hooks.remove(hook)


class VehiclePacing:
    """Hold a :class:`PacedWarpClock` at most ``2 / rate`` past the last setpoint each vehicle
    has processed (wrapping their SET_POSITION_TARGET_LOCAL_NED handlers).

    :meth:`poll` (call it often) drops the hold of the vehicles named (no longer streamed to)
    and of any vehicle that has held time for ``cut_after`` real seconds without a setpoint
    (its link is cut: the simulation goes on, and its failsafe acts). :meth:`close` restores
    the handlers and drops every hold.
    """

    def __init__(
        self, clock: PacedWarpClock, vehicles: list[Any], rate: float, cut_after: float = 0.5
    ) -> None:
        self.clock = clock
        self.vehicles = list(vehicles)
        self.lead = 2.0 / rate
        self.cut_after = cut_after
        self.stopped: set[int] = set()
        self._originals: dict[int, Callable[[Any], None]] = {}
        for v in self.vehicles:
            with v.lock:
                self._originals[v.sysid] = v.handlers["SET_POSITION_TARGET_LOCAL_NED"]
                v.handlers["SET_POSITION_TARGET_LOCAL_NED"] = self._wrap(v)

    def _wrap(self, vehicle: Any) -> Callable[[Any], None]:
        handler, key = self._originals[vehicle.sysid], ("vehicle", vehicle.sysid)

        def on_setpoint(msg: Any) -> None:
            handler(msg)
            if vehicle.sysid not in self.stopped:
                self.clock.hold(vehicle.now() + self.lead, key)

        return on_setpoint

    def poll(self, not_streamed: Iterable[int] = ()) -> None:
        """Drop the holds of vehicles no longer streamed to, or that hear nothing."""
        for sysid in not_streamed:
            if sysid not in self.stopped:
                self.stopped.add(sysid)
                self.clock.hold(math.inf, ("vehicle", sysid))
        for key, waited in self.clock.holding().items():
            if isinstance(key, tuple) and key[0] == "vehicle" and waited > self.cut_after:
                self.clock.hold(math.inf, key)

    def close(self) -> None:
        """Restore the handlers and drop every vehicle's hold."""
        for v in self.vehicles:
            with v.lock:
                v.handlers["SET_POSITION_TARGET_LOCAL_NED"] = self._originals[v.sysid]
            self.clock.hold(math.inf, ("vehicle", v.sysid))
