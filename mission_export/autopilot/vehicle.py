"""One simulated vehicle: a real MAVLink 2 peer on a UDP socket.

The vehicle owns a non-blocking UDP socket, a pymavlink parser/encoder, a mission store, a
mission executor and a point mass. It does nothing by itself: a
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
import socket
import threading
from collections import OrderedDict, deque
from collections.abc import Callable
from typing import Any

from gcsplan.errors import LinkError
from gcsplan.geodesy import LocalFrame

from ..clock import Clock, SystemClock
from ..items import MavFrame, MissionType
from ..link.lossy import MAX_DATAGRAM, LossParams, LossyLink
from ..link.mav import mavlink
from .commands import DEFAULT_COMMANDS, CommandHandler, CommandRequest
from .dynamics import PointMass, Vec3
from .executor import MissionExecutor, MissionState
from .flavours import FlightMode, get_flavour
from .mission_store import MissionStore
from .params import VehicleParams, parse_endpoint
from .tasks import Goto, Hover, Land, ReturnToLaunch, Task, stop_point
from .telemetry import BUILDERS, Streams

__all__ = ["Vehicle"]

M = mavlink
_MAX_PEERS = 8
_MISSION_PLANNER_COMPID = 190
_IN_AIR = 0.05  # m above ground: flying


class _Writer:
    """File-like sink for pymavlink's encoder."""

    def __init__(self, emit: Callable[[bytes], None]) -> None:
        self.write = emit


class Vehicle:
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
        self.sysid, self.compid = params.sysid, params.compid
        self.clock: Clock = clock or SystemClock()
        self.flavour = get_flavour(params.flavour)
        self.frame = LocalFrame(*params.home)
        self.log = logging.getLogger(f"mission_export.autopilot.vehicle.{self.sysid}")
        self.lock = threading.RLock()
        self.kind, host, port = parse_endpoint(listen)
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        try:
            self.sock.bind((host, port) if self.kind == "udpin" else (host, 0))
        except OSError as exc:
            self.sock.close()
            raise LinkError(f"vehicle {self.sysid}: cannot bind {listen}: {exc.strerror}") from None
        self.sock.setblocking(False)
        self.host, self.port = self.sock.getsockname()[:2]
        self.peers: OrderedDict[tuple[str, int], None] = OrderedDict()
        if self.kind == "udpout":
            self.peers[(host, port)] = None
        self.mav = M.MAVLink(_Writer(self._emit), srcSystem=self.sysid, srcComponent=self.compid)
        self.mav.robust_parsing = True
        up, down = params.uplink_loss, params.downlink_loss
        self.link = (
            None
            if up is None and down is None
            else LossyLink(up or LossParams(), down or LossParams(), params.seed)
        )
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
        self._boot = self.clock.monotonic()
        self._t = 0.0  # simulated seconds since boot of the physics state
        self._ground_since: float | None = 0.0
        self._next_trace = 0.0
        self.trace: list[tuple[Any, ...]] = []
        self.events: deque[tuple[float, str, Any]] = deque(maxlen=100_000)
        self.streams = Streams(self.default_rates(), 0.0)
        self._after_ack: list[Callable[[], None]] = []
        self.gcs_seen: dict[int, float] = {}
        self.rejected = 0
        self.handlers: dict[str, Callable[[Any], None]] = {
            "HEARTBEAT": self._on_heartbeat,
            "COMMAND_LONG": self._on_command,
            "COMMAND_INT": self._on_command,
            "SET_MODE": self._on_set_mode,
            "MISSION_SET_CURRENT": self._on_mission_set_current,
            "TIMESYNC": self._on_timesync,
        }
        for name in MissionStore._dispatch:
            self.handlers[name] = self._on_mission_message
        self.commands: dict[int, CommandHandler] = dict(DEFAULT_COMMANDS)
        self.inbound_filters: list[Callable[[Any], str | None]] = []
        self.mode_guards: dict[FlightMode, Callable[[Vehicle], str | None]] = {
            FlightMode.MISSION: lambda v: None if v.executor.has_mission() else "no mission",
            FlightMode.OFFBOARD: lambda v: "no offboard setpoints",
        }
        self.mode_entry: dict[FlightMode, Callable[[Vehicle], Task]] = {}
        self.step_hooks: list[Callable[[Vehicle, float], None]] = []
        self.log.info(
            "%s vehicle %d on %s:%d (%s), home %.6f, %.6f, %.1f m AMSL",
            self.flavour.name,
            self.sysid,
            self.host,
            self.port,
            self.kind,
            *params.home,
        )

    # ----------------------------------------------------------------- addresses and time
    @property
    def url(self) -> str:
        """Where a ground station connects: ``udpout:HOST:PORT`` of this vehicle's socket."""
        return f"udpout:{self.host}:{self.port}"

    def now(self) -> float:
        """Simulated seconds since boot."""
        return self.clock.monotonic() - self._boot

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

    @property
    def in_air(self) -> bool:
        """Whether the vehicle is off the ground."""
        return self.pm.position[2] > _IN_AIR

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

    def inbound_drop_rate(self) -> float:
        """Fraction of received datagrams the lossy link dropped."""
        if self.link is None or not self.link.uplink.stats.pushed:
            return 0.0
        s = self.link.uplink.stats
        return s.dropped / s.pushed

    # ----------------------------------------------------------------- I/O
    def fileno(self) -> int:
        """The socket's file descriptor (for selectors)."""
        return self.sock.fileno()

    def on_readable(self) -> None:
        """Read every waiting datagram and process the messages in it."""
        with self.lock:
            now = self.now()
            self._advance_physics(now)
            while True:
                try:
                    data, addr = self.sock.recvfrom(MAX_DATAGRAM)
                except (BlockingIOError, InterruptedError):
                    break
                except OSError:  # e.g. ICMP port unreachable from a peer that went away
                    continue
                batch = (
                    [(data, addr)]
                    if self.link is None
                    else self.link.uplink.push((data, addr), now)
                )
                for d, a in batch:
                    self._process(d, a)

    def send(self, msg: Any) -> None:
        """Encode and send one message to every known peer."""
        with self.lock:
            self.mav.send(msg)

    def _emit(self, buf: bytes) -> None:
        now = self.now()
        for addr in list(self.peers):
            out = (
                [(buf, addr)]
                if self.link is None
                else self.link.downlink.push((bytes(buf), addr), now)
            )
            for d, a in out:
                self._sendto(d, a)

    def _sendto(self, data: bytes, addr: tuple[str, int]) -> None:
        try:
            self.sock.sendto(data, addr)
        except OSError:
            pass  # nobody listening there any more: a lost datagram

    def _process(self, data: bytes, addr: tuple[str, int]) -> None:
        for msg in self.mav.parse_buffer(data) or []:
            mtype = msg.get_type()
            if mtype == "BAD_DATA":
                reason = getattr(msg, "reason", "")
                if reason and "signature" in reason.lower():
                    self.rejected += 1
                    self.log.warning("rejected packet from %s:%d: %s", *addr, reason)
                else:
                    self.log.debug("bad data from %s:%d: %s", *addr, reason)
                continue
            rejected = next((r for f in self.inbound_filters if (r := f(msg))), None)
            if rejected:
                self.rejected += 1
                self.log.warning(
                    "rejected %s from %d/%d: %s",
                    mtype,
                    msg.get_srcSystem(),
                    msg.get_srcComponent(),
                    rejected,
                )
                continue
            self._add_peer(addr)
            target = getattr(msg, "target_system", 0)
            if target not in (0, self.sysid):
                continue
            comp = getattr(msg, "target_component", 0)
            if comp not in (0, self.compid, _MISSION_PLANNER_COMPID):
                continue
            handler = self.handlers.get(mtype)
            if handler is None:
                continue
            try:
                handler(msg)
            except Exception:  # a malformed message must never stop the vehicle
                self.log.exception(
                    "%s from %d/%d could not be handled",
                    mtype,
                    msg.get_srcSystem(),
                    msg.get_srcComponent(),
                )

    def _add_peer(self, addr: tuple[str, int]) -> None:
        if addr in self.peers:
            self.peers.move_to_end(addr)
            return
        self.peers[addr] = None
        self.log.info("peer %s:%d", *addr)
        while len(self.peers) > _MAX_PEERS:
            self.peers.popitem(last=False)

    # ----------------------------------------------------------------- the loop
    def tick(self) -> None:
        """Advance physics to now, run protocol timers, send due telemetry and held datagrams."""
        with self.lock:
            now = self.now()
            self._advance_physics(now)
            self.store.poll(now)
            for msg_id in self.streams.due(now):
                self.mav.send(BUILDERS[msg_id](self))
            if self.link is not None:
                for d, a in self.link.uplink.due(now):
                    self._process(d, a)
                for d, a in self.link.downlink.due(now):
                    self._sendto(d, a)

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

    def close(self) -> None:
        """Close the socket."""
        self.sock.close()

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

    # ----------------------------------------------------------------- arming and modes
    def arm(self, force: bool = False) -> str | None:
        """Arm; returns None, or why arming is refused."""
        if self.armed:
            return None
        if not force:
            if self.mode not in self.flavour.armable:
                return f"arming denied: cannot arm in {self.mode.name}"
            if self.in_air:
                return "arming denied: not landed"
            if self.mode == FlightMode.MISSION and not self.executor.has_mission():
                return "arming denied: no mission"
            if self.store.upload is not None:
                return "arming denied: mission upload in progress"
        self.armed = True
        self._event("armed", None)
        self._ground_since = self._t
        self.log.info("armed in %s", self.mode.name)
        self._statustext(M.MAV_SEVERITY_INFO, "Armed")
        self._enter(self.mode, None)
        return None

    def disarm(self, force: bool = False) -> str | None:
        """Disarm; refused in the air unless forced (then the vehicle comes down)."""
        if not self.armed:
            return None
        if self.in_air and not force:
            return "disarming denied: not landed"
        self._disarm_now("force-disarmed in flight" if self.in_air else "disarmed")
        return None

    def _disarm_now(self, why: str) -> None:
        self.armed = False
        self._event("disarmed", why)
        self.executor.pause()
        self.log.info(why)
        self._statustext(
            M.MAV_SEVERITY_INFO if "force" not in why else M.MAV_SEVERITY_CRITICAL, why.capitalize()
        )

    def set_mode(self, mode: FlightMode, first_item: int | None = None) -> str | None:
        """Switch flight mode; returns None or why the switch is refused."""
        guard = self.mode_guards.get(mode)
        reason = guard(self) if guard is not None else None
        if reason:
            return f"mode {mode.name} denied: {reason}"
        self._switch(mode, entry=True, first_item=first_item)
        return None

    def _switch(self, mode: FlightMode, entry: bool, first_item: int | None = None) -> None:
        prev, self.mode = self.mode, mode
        if prev != mode:
            self.log.info("mode %s -> %s", prev.name, mode.name)
            self._event("mode", mode.name)
        if prev == FlightMode.MISSION and mode != FlightMode.MISSION:
            self.executor.pause()
        if entry:
            self._enter(mode, first_item)

    def _enter(self, mode: FlightMode, first_item: int | None) -> None:
        """Set up what the vehicle flies in ``mode`` (on a switch, and on arming)."""
        pm, ex = self.pm, self.params.executor
        custom = self.mode_entry.get(mode)
        if custom is not None:
            self.task = custom(self)
            return
        if mode == FlightMode.MISSION:
            if self.armed:
                self.executor.start(pm, first_item)
            elif first_item is not None:
                self.executor.set_current(first_item, pm)
            return
        if mode == FlightMode.TAKEOFF and self.armed and not self.in_air:
            self._start_takeoff(self.params.takeoff_altitude)
        elif mode == FlightMode.LAND:
            self.task = Land(
                pm.position[0],
                pm.position[1],
                self.executor.speed,
                ex.land_speed,
                ex.land_slow_altitude,
                ex.acceptance_radius,
            )
        elif mode == FlightMode.RTL:
            self.task = ReturnToLaunch(
                (0.0, 0.0, 0.0),
                ex.rtl_altitude,
                self.executor.speed,
                ex.land_speed,
                ex.acceptance_radius,
            )
        else:
            self.task = Hover(stop_point(pm))

    def takeoff(self, height: float) -> str | None:
        """Take off to ``height`` metres above home (takeoff command)."""
        if not self.armed:
            return "takeoff denied: not armed"
        if self.in_air:
            return "takeoff denied: already flying"
        if not (math.isfinite(height) and height > 0.5):
            return f"takeoff denied: altitude {height:g} m above home"
        self._switch(self.flavour.takeoff_mode, entry=False)
        self._start_takeoff(height)
        return None

    def _start_takeoff(self, height: float) -> None:
        x, y, _ = self.pm.position
        ex = self.params.executor
        self.task = Goto(
            self.pm.position,
            (x, y, height),
            self.params.dynamics.max_climb,
            ex.acceptance_radius,
            ex.stop_speed,
            takeoff=True,
        )
        self.log.info("takeoff to %.1f m", height)

    def reposition(
        self, lat: float, lon: float, alt: float, speed: float | None, frame: int | None
    ) -> str | None:
        """Fly to a point and hover there (MAV_CMD_DO_REPOSITION); NaN keeps that coordinate."""
        if not (self.armed and self.in_air):
            return "reposition denied: not flying"
        x, y, z = self.pm.position
        if math.isfinite(lat) and math.isfinite(lon):
            e = self.frame.to_enu(lat, lon, self.frame.alt)
            x, y = float(e[0]), float(e[1])
        if math.isfinite(alt):
            rel = frame in (MavFrame.GLOBAL_RELATIVE_ALT, MavFrame.GLOBAL_RELATIVE_ALT_INT)
            z = alt if rel else alt - self.frame.alt
        target: Vec3 = (x, y, max(z, 0.5))
        self._switch(FlightMode.GUIDED, entry=False)
        ex = self.params.executor
        self.task = Goto(
            self.pm.position,
            target,
            speed or self.executor.speed,
            ex.acceptance_radius,
            ex.stop_speed,
        )
        return None

    def set_mission_current(self, seq: int) -> str | None:
        """Continue the mission from item ``seq``."""
        if not self.executor.set_current(seq, self.pm):
            return f"item {seq} is not in the mission (0..{len(self.store.items()) - 1})"
        return None

    # ----------------------------------------------------------------- message handlers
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
        self.events.append((self._t, kind, value))

    def _statustext(self, severity: int, text: str) -> None:
        self.mav.send(M.MAVLink_statustext_message(severity, text.encode()[:50], 0, 0))
