"""One simulated vehicle: a real MAVLink 2 peer on a UDP socket.

The vehicle is a :class:`~.peer.MavPeer` (UDP socket, peers, lossy link, parsing, filters,
dispatch) with a mission store, a mission executor and a point mass. It does nothing by itself: a
:class:`~.runner.VehicleRunner` calls :meth:`Vehicle.on_readable` when datagrams arrive and
:meth:`Vehicle.tick` often enough; both take the vehicle's lock, so other threads may inspect or
poke it (``with vehicle.lock: ...``). All times are the injected clock's simulated seconds
since boot, so a :class:`~mission_export.clock.ScaledClock` runs physics, telemetry and
protocol timeouts K times faster than real time.

Extension points (used by offboard streaming and signing):

- ``handlers``: message type -> callable(msg), the dispatch table of received messages;
- ``commands``: MAV_CMD -> handler, see :mod:`.commands`;
- ``inbound_filters``: callables(msg) -> reason or None, run on every parsed message before
  dispatch; a reason rejects the message and is logged (``vehicle.mav.signing`` holds
  pymavlink's signing state; messages it rejects arrive as BAD_DATA and are logged too);
- ``mode_guards`` / ``mode_entry``: per :class:`~.flavours.FlightMode`, a check that may refuse
  a switch and the task the vehicle flies on entering the mode;
- ``step_hooks``: callables(vehicle, t) run after every physics step (failsafe timers such as
  a lost setpoint stream belong here).

Ground truth for checks: ``events`` holds ``(t, kind, value)`` in simulated seconds since boot
for "armed", "disarmed", "mode", "current", "reached", "landed"; ``trace`` (if
``trace_interval`` is set) the true state every interval.
"""

from __future__ import annotations

import logging
import math
from collections import deque
from collections.abc import Callable
from typing import Any

from gcsplan.geodesy import LocalFrame

from ..clock import Clock, SystemClock
from ..items import MissionType
from ..link.mav import mavlink
from ..link.signing import enable_vehicle_signing, setup_vehicle_signing
from .commands import DEFAULT_COMMANDS, CommandHandler, CommandRequest
from .control import FlightControl
from .dynamics import PointMass
from .executor import MissionExecutor, MissionState
from .flavours import FlightMode, get_flavour
from .mission_store import MissionStore
from .offboard import OffboardController
from .params import VehicleParams
from .peer import MavPeer
from .tasks import Goto, Hover, Land, ReturnToLaunch, Task
from .telemetry import BUILDERS, Streams

__all__ = ["Vehicle"]

M = mavlink


class Vehicle(FlightControl, MavPeer):
    """A simulated multicopter speaking MAVLink 2 on UDP.

    Parameters
    ----------
    params : VehicleParams
        Identity, flavour, home, limits, rates, lossy link.
    clock : Clock or None
        Simulated time (shared by a fleet); real time if None.
    listen : str
        ``udpin:HOST:PORT`` (bind there and answer whoever talks to it; port 0 lets the OS
        choose, see :attr:`port`) or ``udpout:HOST:PORT`` (send to a ground station there).
    """

    def __init__(
        self,
        params: VehicleParams | None = None,
        clock: Clock | None = None,
        listen: str = "udpin:127.0.0.1:0",
    ) -> None:
        self.params = params = params or VehicleParams()
        super().__init__(
            params.sysid,
            params.compid,
            clock or SystemClock(),
            listen,
            logging.getLogger(f"mission_export.autopilot.vehicle.{params.sysid}"),
            params.uplink_loss,
            params.downlink_loss,
            params.seed,
        )
        self.flavour = get_flavour(params.flavour)
        self.frame = LocalFrame(*params.home)
        self.pm = PointMass(params.dynamics)
        self.store = MissionStore(
            params.store_params(),
            self.send,
            self.log,
            current_seq=lambda: self.executor.seq,
            mission_active=lambda: (
                self.mode == FlightMode.MISSION and self.executor.state == MissionState.ACTIVE
            ),
            on_change=self._mission_changed,
        )
        self.executor = MissionExecutor(
            self.store.items,
            self.frame,
            self.clock,
            params.executor,
            self.log,
            on_current=self._on_current,
            on_reached=self._on_reached,
            on_finished=self._on_finished,
            first_index=1 if self.flavour.home_item else 0,
        )
        self.mode = self.flavour.initial_mode
        self.armed = False
        self.task: Task = Hover(self.pm.position)
        self.flight_time = 0.0
        self._t = 0.0  # simulated seconds since boot of the physics state
        self._ground_since: float | None = 0.0
        self._next_trace = 0.0
        self.trace: list[tuple[Any, ...]] = []
        self.events: deque[tuple[float, str, Any]] = deque(maxlen=100_000)
        self.streams = Streams(self.default_rates(), 0.0)
        self._after_ack: list[Callable[[], None]] = []
        self.gcs_seen: dict[int, float] = {}
        self.handlers.update(
            {
                "HEARTBEAT": self._on_heartbeat,
                "COMMAND_LONG": self._on_command,
                "COMMAND_INT": self._on_command,
                "SET_MODE": self._on_set_mode,
                "MISSION_SET_CURRENT": self._on_mission_set_current,
                "TIMESYNC": self._on_timesync,
                "SETUP_SIGNING": self._on_setup_signing,
            }
        )
        for name in MissionStore._dispatch:
            self.handlers[name] = self._on_mission_message
        self.commands: dict[int, CommandHandler] = dict(DEFAULT_COMMANDS)
        self.mode_guards: dict[FlightMode, Callable[[Vehicle], str | None]] = {
            FlightMode.MISSION: lambda v: None if v.executor.has_mission() else "no mission",
            FlightMode.OFFBOARD: lambda v: "no offboard setpoints",
        }
        self.mode_entry: dict[FlightMode, Callable[[Vehicle], Task]] = {}
        self.step_hooks: list[Callable[[Vehicle, float], None]] = []
        self.offboard = OffboardController(self, params.offboard)
        if params.signing is not None:
            enable_vehicle_signing(self, params.signing)
        self.log.info(
            "%s vehicle %d on %s:%d (%s), home %.6f, %.6f, %.1f m AMSL",
            self.flavour.name,
            self.sysid,
            self.host,
            self.port,
            self.kind,
            *params.home,
        )

    def time_boot_ms(self) -> int:
        """Milliseconds since boot of the physics state (uint32)."""
        return round(self._t * 1000) & 0xFFFFFFFF

    def default_rates(self) -> dict[int, float]:
        """Streamed message id -> rate (Hz) before any SET_MESSAGE_INTERVAL."""
        p = self.params
        return {
            M.MAVLINK_MSG_ID_HEARTBEAT: 1.0,
            M.MAVLINK_MSG_ID_SYS_STATUS: p.status_rate,
            M.MAVLINK_MSG_ID_EXTENDED_SYS_STATE: p.status_rate,
            M.MAVLINK_MSG_ID_GPS_RAW_INT: p.status_rate,
            M.MAVLINK_MSG_ID_SYSTEM_TIME: p.status_rate,
            M.MAVLINK_MSG_ID_MISSION_CURRENT: p.status_rate,
            M.MAVLINK_MSG_ID_HOME_POSITION: p.home_rate,
            M.MAVLINK_MSG_ID_GLOBAL_POSITION_INT: p.position_rate,
            M.MAVLINK_MSG_ID_LOCAL_POSITION_NED: p.position_rate,
        }

    # ----------------------------------------------------------------- state
    def geodetic(self) -> tuple[float, float, float]:
        """Latitude, longitude (degrees) and altitude (m AMSL) of the vehicle."""
        lat, lon, alt = self.frame.to_geodetic(self.pm.position)
        return float(lat), float(lon), float(alt)

    def current_task(self) -> Task | None:
        """The task being flown (the executor's in mission mode)."""
        return self.executor.task if self.mode == FlightMode.MISSION else self.task

    def landed_state(self) -> int:
        """MAV_LANDED_STATE."""
        task = self.current_task()
        if self.armed and task is not None:
            if getattr(task, "takeoff", False) and not task.done(self.pm):
                return M.MAV_LANDED_STATE_TAKEOFF
            if getattr(task, "landing", False) and self.in_air:
                return M.MAV_LANDED_STATE_LANDING
        return M.MAV_LANDED_STATE_IN_AIR if self.in_air else M.MAV_LANDED_STATE_ON_GROUND

    # ----------------------------------------------------------------- the loop
    def _before_input(self, now: float) -> None:
        self._advance_physics(now)

    def tick(self) -> None:
        """Advance physics to now, run protocol timers, send due telemetry and held datagrams."""
        with self.lock:
            now = self.now()
            self._advance_physics(now)
            self.store.poll(now)
            for msg_id in self.streams.due(now):
                self.mav.send(BUILDERS[msg_id](self))
            self._flush_link(now)

    def next_deadline(self) -> float:
        """Simulated time (since boot) at which :meth:`tick` next has work."""
        times = [self.streams.next_due() or math.inf, self.store.next_deadline() or math.inf]
        if self.armed or self.in_air:
            times.append(self._t + self.params.dynamics.dt)
        if self.link is not None:
            times += [
                t
                for t in (self.link.uplink.next_due(), self.link.downlink.next_due())
                if t is not None
            ]
        return min(times)

    def _advance_physics(self, now: float) -> None:
        dt = self.params.dynamics.dt
        if not (self.armed or self.in_air):
            # Idle on the ground: nothing moves; keep the state time on the step grid.
            if now - self._t >= dt:
                self._t += math.floor((now - self._t) / dt) * dt
            self._record()
            return
        for _ in range(100_000):
            if self._t + dt > now + 1e-9:
                break
            self._physics_step(dt)

    def _physics_step(self, dt: float) -> None:
        t = self._t
        if self.armed:
            if self.mode == FlightMode.MISSION:
                desired = self.executor.step(self.pm, t)
            else:
                desired = self.task.velocity(self.pm)
        else:  # disarmed in the air (forced): it comes down
            desired = (0.0, 0.0, -self.params.dynamics.max_descent)
        self.pm.step(desired, dt)
        self._t = t + dt
        if self.in_air:
            self.flight_time += dt
        self._after_step()
        for hook in self.step_hooks:
            hook(self, self._t)
        self._record()

    def _after_step(self) -> None:
        t = self._t
        task = self.current_task()
        if (
            self.armed
            and isinstance(task, Goto)
            and task.takeoff
            and self.mode != FlightMode.MISSION
            and task.done(self.pm)
        ):
            self.log.info("takeoff complete at %.1f m", self.pm.position[2])
            self.task = Hover(task.target)
            if self.mode == FlightMode.TAKEOFF:
                self._switch(self.flavour.after_takeoff, entry=False)
        if self.in_air:
            self._ground_since = None
            return
        if self._ground_since is None:
            self._ground_since = t
            self.log.info("on the ground at t=%.2f s", t)
            self._event("landed", None)
            self._statustext(M.MAV_SEVERITY_INFO, "Landing detected")
        if not self.armed:
            return
        landed = (isinstance(task, Land | ReturnToLaunch) and task.done(self.pm)) or (
            self.mode == FlightMode.MISSION and self.executor.landed
        )
        if landed:
            wait = self.params.disarm_after_land
        elif getattr(task, "takeoff", False) or (
            self.mode == FlightMode.MISSION and self.executor.state == MissionState.ACTIVE
        ):
            return  # about to climb away
        else:
            wait = self.params.preflight_disarm
        if wait is not None and t - self._ground_since >= wait:
            self._disarm_now(
                "auto-disarmed after landing" if landed else "auto-disarmed: no takeoff"
            )

    def _record(self) -> None:
        iv = self.params.trace_interval
        if iv is None or self._t + 1e-9 < self._next_trace:
            return
        self._next_trace = self._t + iv
        x, y, z = self.pm.position
        vx, vy, vz = self.pm.velocity
        self.trace.append(
            (self._t, x, y, z, vx, vy, vz, self.armed, self.mode.value, self.executor.seq)
        )

    # ----------------------------------------------------------------- message handlers
    def _on_setup_signing(self, msg: Any) -> None:
        done = setup_vehicle_signing(self, msg)
        if done is not None:
            self._event("signing", done)

    def _on_heartbeat(self, msg: Any) -> None:
        if msg.type == M.MAV_TYPE_GCS:
            if msg.get_srcSystem() not in self.gcs_seen:
                self.log.info("ground station %d/%d", msg.get_srcSystem(), msg.get_srcComponent())
            self.gcs_seen[msg.get_srcSystem()] = self.now()

    def _on_mission_message(self, msg: Any) -> None:
        self.store.handle(msg, self.now())

    def _on_command(self, msg: Any) -> None:
        req = CommandRequest.from_message(msg)
        handler = self.commands.get(req.command)
        if handler is None:
            result, reason = M.MAV_RESULT_UNSUPPORTED, f"command {req.command} not supported"
        else:
            try:
                result, reason = handler(self, req)
            except Exception as exc:  # answer FAILED rather than leave the sender waiting
                self.log.exception("command %d failed", req.command)
                result, reason = M.MAV_RESULT_FAILED, f"command {req.command} failed: {exc}"
        name = (
            M.enums["MAV_CMD"][req.command].name
            if req.command in M.enums["MAV_CMD"]
            else str(req.command)
        )
        res = M.enums["MAV_RESULT"][result].name
        self.log.info(
            "%s from %d/%d: %s%s", name, *req.source, res, f" ({reason})" if reason else ""
        )
        self.mav.send(
            M.MAVLink_command_ack_message(req.command, result, 0, 0, req.source[0], req.source[1])
        )
        if reason and result != M.MAV_RESULT_ACCEPTED:
            self._statustext(M.MAV_SEVERITY_WARNING, reason)
        pending, self._after_ack = self._after_ack, []
        for fn in pending:
            fn()

    def after_ack(self, fn: Callable[[], None]) -> None:
        """Run ``fn`` right after the COMMAND_ACK being prepared has been sent."""
        self._after_ack.append(fn)

    def _on_set_mode(self, msg: Any) -> None:
        mode = self.flavour.mode_from_custom(msg.custom_mode)
        if mode is None or not msg.base_mode & M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED:
            self.log.warning("SET_MODE %d/%d ignored: unknown mode", msg.base_mode, msg.custom_mode)
            return
        reason = self.set_mode(mode)
        if reason:
            self.log.warning("SET_MODE: %s", reason)
            self._statustext(M.MAV_SEVERITY_WARNING, reason)

    def _on_mission_set_current(self, msg: Any) -> None:
        reason = self.set_mission_current(int(msg.seq))
        if reason:
            self.log.warning("MISSION_SET_CURRENT: %s", reason)
            self._statustext(M.MAV_SEVERITY_WARNING, reason)

    def _on_timesync(self, msg: Any) -> None:
        if msg.tc1 == 0:
            self.mav.send(M.MAVLink_timesync_message(int(self.clock.monotonic() * 1e9), msg.ts1))

    # ----------------------------------------------------------------- executor and store events
    def _on_current(self, seq: int) -> None:
        self._event("current", seq)
        self.mav.send(BUILDERS[M.MAVLINK_MSG_ID_MISSION_CURRENT](self))

    def _on_reached(self, seq: int) -> None:
        self.log.info("mission item %d reached at t=%.2f s", seq, self._t)
        self._event("reached", seq)
        self.mav.send(M.MAVLink_mission_item_reached_message(seq))

    def _on_finished(self, landed: bool) -> None:
        self._statustext(M.MAV_SEVERITY_INFO, "Mission finished")

    def _mission_changed(self, mission_type: int) -> None:
        if mission_type != MissionType.MISSION:
            return
        # An in-place store changes item by item while the executor reads it as it goes; an
        # atomic store (or a clear) replaces the whole mission, which starts over.
        if self.store.params.storage == "atomic" or not self.executor.has_mission():
            self.executor.mission_changed(self.pm)

    def _event(self, kind: str, value: Any) -> None:
        """Record a ground-truth event at the physics time."""
        self.events.append((self._t, kind, value))

    def _statustext(self, severity: int, text: str) -> None:
        """Broadcast a STATUSTEXT (at most 50 bytes)."""
        self.mav.send(M.MAVLink_statustext_message(severity, text.encode()[:50], 0, 0))
