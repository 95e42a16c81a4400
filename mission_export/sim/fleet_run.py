"""A simulated fleet for an export folder: vehicles, ground links, telemetry, fleet commands.

:class:`SimFleet` starts one simulated vehicle per UAV at its home (its slot) with the speed
model the items were timed with, all on one :class:`~.clock.WarpClock`, opens one ground
connection per vehicle whose receive thread reads the socket continuously, and records every
vehicle's telemetry (:class:`~.telemetry.TelemetryRecorder`). What is flown, and how, is the
business of a flight mode (:mod:`.mission_flight`, and the offboard mode), which uses:

- :meth:`SimFleet.link` to talk to one vehicle (mission protocol, commands);
- :meth:`SimFleet.command_all` to send one command to every vehicle at the same moment and
  collect every COMMAND_ACK (arming, mission start);
- :meth:`SimFleet.warp` to fast-forward once the protocol exchanges are done (they run in real
  time: vehicle-side protocol timeouts are meant in real seconds);
- :meth:`SimFleet.mark_start` for mission time 0, then :meth:`SimFleet.wait_until_landed`;
- :meth:`SimFleet.tracks` for the flown tracks in the plan's frame, on the mission clock.

The ground side keeps protocol timeouts and heartbeats on real time (a ground station is not
sped up); only the vehicles and the mission clock run on the warp clock.
"""

from __future__ import annotations

import sys
import time as _time
from collections.abc import Callable, Iterator, Mapping
from contextlib import contextmanager
from datetime import datetime
from typing import TextIO

from gcsplan.errors import LinkError, ParameterError

from ..autopilot import Fleet, Vehicle
from ..clock import SystemClock
from ..link.command import CommandMachine
from ..link.connection import MavConnection, VehicleLink
from ..link.transfer import Exchange
from .clock import WarpClock
from .inputs import SimInputs, UavInput
from .params import SimParams, vehicle_params
from .progress import FlightProgress
from .telemetry import TELEMETRY_KINDS, TelemetryRecorder, Track

__all__ = ["SimFleet", "SimParams", "vehicle_params"]

_POLL_S = 0.002  # real seconds between polls of several exchanges


#: Simulated seconds between the fleet clock's start and an export's mission_start_utc.
SETUP_LEAD = 120.0


def mission_start_posix(inputs: SimInputs) -> float | None:
    """The export's ``mission_start_utc`` as POSIX seconds, or None."""
    text = inputs.manifest.document.get("mission_start_utc")
    if not text:
        return None
    return datetime.fromisoformat(str(text).replace("Z", "+00:00")).timestamp()


class SimFleet:
    """Vehicles, ground connections and telemetry for one simulation; a context manager.

    Parameters
    ----------
    inputs : SimInputs
        The export folder and its plan.
    params : SimParams
        Speedup, flavour, rates, timeouts.
    out : text stream or None
        Where progress lines go (None: nowhere).
    """

    def __init__(
        self, inputs: SimInputs, params: SimParams | None = None, out: TextIO | None = sys.stdout
    ) -> None:
        self.inputs = inputs
        self.params = params = params or SimParams()
        flavour = params.flavour or inputs.firmware
        if flavour != inputs.firmware:
            raise ParameterError(
                f"--flavour {flavour}: {inputs.folder} was exported for {inputs.firmware} "
                f"(re-export with --firmware {flavour})"
            )
        self.flavour = flavour
        self.out = out
        # An export with time-of-day NAV_DELAYs starts at its mission_start_utc: the fleet's
        # UTC is set to run up to it, with SETUP_LEAD simulated seconds for the uploads.
        self.start_at = mission_start_posix(inputs)
        epoch = None if self.start_at is None else self.start_at - SETUP_LEAD
        self.clock = WarpClock(1.0, epoch)
        self.start_utc: float | None = None
        self.connections: dict[int, MavConnection] = {}
        self._compids: dict[int, int] = {}
        vparams = [vehicle_params(inputs, u, params) for u in inputs.uavs]
        # Enough runner wakeups for the telemetry rate at full speed (the runner sends due
        # telemetry once per wakeup).
        rate = min(2000.0, max(200.0, 1.2 * params.speedup * params.position_rate))
        self.fleet = Fleet(vparams, self.clock, max_rate=rate)
        self._vehicles = {u.id: v for u, v in zip(inputs.uavs, self.fleet.vehicles, strict=True)}
        try:
            self.fleet.start()
            taps = {}
            for u in inputs.uavs:
                conn = MavConnection(self._vehicles[u.id].url, params.connection, SystemClock())
                self.connections[u.id] = conn
                taps[u.id] = (u.sysid, conn.tap(TELEMETRY_KINDS))
            self.recorder = TelemetryRecorder(taps)
            for u in inputs.uavs:
                info = self.connections[u.id].wait_vehicle(u.sysid)
                self._compids[u.id] = info.compid
        except BaseException:
            self.close()
            raise
        self.progress = FlightProgress(inputs, self.recorder, out)

    # -- life cycle ---------------------------------------------------------------------------

    def __enter__(self) -> SimFleet:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def close(self) -> None:
        """Close the ground connections and stop the vehicles."""
        for conn in self.connections.values():
            conn.close()
        self.fleet.stop()

    def check_alive(self) -> None:
        """Raise LinkError if the vehicles' loop has died."""
        err = self.fleet.runner.error
        if err is not None:
            raise LinkError(f"the simulated vehicles stopped: {err!r}")

    # -- talking to vehicles ------------------------------------------------------------------

    def vehicle(self, uav: int) -> Vehicle:
        """The simulated vehicle of a UAV (ground truth for tests: ``vehicle.events``)."""
        return self._vehicles[uav]

    @contextmanager
    def link(self, uav: int) -> Iterator[VehicleLink]:
        """A link to one UAV's vehicle for the duration of a ``with`` block."""
        u = self.inputs.uav(uav)
        v = self._vehicles[uav]
        link = self.connections[uav].vehicle(
            u.sysid, self._compids[uav], f"{u.name} (sysid {u.sysid} at {v.url})"
        )
        try:
            yield link
        finally:
            link.close()

    def run_together(
        self, make: Callable[[UavInput, VehicleLink], Exchange]
    ) -> dict[int, Exception | None]:
        """Run one exchange per vehicle, all started in one burst; returns each one's error.

        ``make(uav, link)`` builds the state machine of a UAV. The first messages of every
        machine go out back to back, so the vehicles act at (nearly) the same moment; then
        every link is polled until all machines are done.
        """
        links = {
            u.id: self.connections[u.id].vehicle(u.sysid, self._compids[u.id], u.name)
            for u in self.inputs.uavs
        }
        try:
            machines = {u.id: make(u, links[u.id]) for u in self.inputs.uavs}
            now = _time.monotonic()
            for link in links.values():
                link.drain()
            for uid, m in machines.items():
                for msg in m.start(now):
                    links[uid].send(msg)
            while not all(m.done for m in machines.values()):
                idle = True
                for uid, m in machines.items():
                    if m.done:
                        continue
                    msg = links[uid].recv(0.0)
                    now = _time.monotonic()
                    if msg is not None:
                        idle = False
                        replies = m.on_message(msg, now)
                    elif now >= m.deadline:
                        replies = m.on_timeout(now)
                    else:
                        continue
                    for out in replies:
                        links[uid].send(out)
                if idle:
                    _time.sleep(_POLL_S)
            return {uid: m.error for uid, m in machines.items()}
        finally:
            for link in links.values():
                link.close()

    def command_all(self, command: int, *params: float) -> dict[int, Exception | None]:
        """COMMAND_LONG to every vehicle at once; returns each one's error (None: accepted)."""
        p = self.params.transfer

        def make(u: UavInput, link: VehicleLink) -> Exchange:
            target = (link.target_system, link.target_component)
            return CommandMachine(command, params, target, link.name, p.timeout, p.retries)

        return self.run_together(make)

    # -- the flight ---------------------------------------------------------------------------

    def warp(self) -> None:
        """Switch the clock to the flight speedup."""
        self.clock.speedup = self.params.speedup

    def mark_start(self) -> float:
        """Make now the mission time 0 (POSIX seconds on the fleet clock); returns it.

        For an export with a ``mission_start_utc``, first wait (on the fleet clock) until that
        instant; a set-up that took longer than ``SETUP_LEAD`` is an error, since the vehicles
        would wait a day at their time-of-day NAV_DELAYs."""
        if self.start_at is not None:
            late = self.clock.time() - self.start_at
            if late > 0:
                raise LinkError(
                    f"the vehicles were ready {late:.1f} s after the export's mission_start_utc "
                    f"(set-up longer than {SETUP_LEAD:g} simulated s)"
                )
            self.clock.sleep(-late)
        self.start_utc = self.clock.time()
        self.progress.start(self.start_utc)
        return self.start_utc

    def default_timeout(self) -> float:
        """Simulated seconds after the start to wait for every landing."""
        if self.params.timeout is not None:
            return self.params.timeout
        return 1.2 * self.inputs.plan.mission_time + 60.0

    def wait_until_landed(self, timeout: float | None = None) -> list[int]:
        """Record telemetry until every vehicle has landed and disarmed, or ``timeout``.

        Returns the UAVs not done (empty when all are).
        """
        if self.start_utc is None:
            raise ParameterError("wait_until_landed: the mission has not been started")
        limit = self.default_timeout() if timeout is None else timeout
        deadline = self.start_utc + limit
        interval = self.params.status_interval
        while True:
            self.check_alive()
            self.recorder.pump()
            self.progress.update(interval)
            waiting = self.progress.not_done()
            if not waiting or self.clock.time() >= deadline:
                self.recorder.pump()
                self.progress.finish(waiting)
                return waiting
            _time.sleep(0.02)

    def tracks(self) -> Mapping[int, Track]:
        """Every UAV's flown track in the plan's frame, times from the mission start."""
        if self.start_utc is None:
            raise ParameterError("tracks: the mission has not been started")
        self.recorder.pump()
        frame = self.inputs.plan.scenario.frame
        return {u.id: self.recorder.track(u.id, frame, self.start_utc) for u in self.inputs.uavs}
