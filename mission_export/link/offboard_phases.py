"""The phases of a fleet stream after the connection: engaging, flying, losses, the end.

:class:`Phases` is the part of :class:`~.offboard.FleetStreamer` that decides what happens to
each vehicle (the streamer provides the state, the scheduler and the helpers): engage everyone
or nobody, watch every vehicle while the tracks run (heartbeats, modes, texts), apply the loss
policy, and end each vehicle's track with LAND or HOLD. Commands run in the streamer's thread
pool, so one slow vehicle never delays the others or the stream.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Callable
from concurrent.futures import Future, ThreadPoolExecutor

from gcsplan.errors import GcsplanError

from ..clock import Clock
from .offboard_params import StreamParams
from .offboard_schedule import StreamScheduler
from .offboard_session import Phase, VehicleSession

__all__ = ["Phases"]

_log = logging.getLogger("mission_export.link.offboard")


class Phases:
    """Engaging, flying and ending; mixed into :class:`~.offboard.FleetStreamer`."""

    p: StreamParams
    clock: Clock
    sessions: list[VehicleSession]
    k0: int | None
    held_all: str | None
    on_start: Callable[[float], None] | None
    on_poll: Callable[[], None] | None
    _scheduler: StreamScheduler
    _pool: ThreadPoolExecutor
    _pending: dict[int, Future[None]]
    _look_gap: float = 0.0
    """Longest fleet-clock time between two looks at the vehicles while flying."""

    def mission_time(self) -> float | None:  # provided by FleetStreamer
        raise NotImplementedError

    def _event(self, s: VehicleSession, text: str) -> None:  # provided by FleetStreamer
        raise NotImplementedError

    def _show(self) -> None:  # provided by FleetStreamer
        raise NotImplementedError

    def _pause(self, at_most: float = math.inf) -> None:  # provided by FleetStreamer
        raise NotImplementedError

    # ----------------------------------------------------------------- engaging
    def _prestream(self) -> str | None:
        """Stream until the stream has been steady for ``prestream`` seconds."""
        sched, limit = self._scheduler, self.clock.monotonic() + 5.0 * self.p.prestream + 5.0
        while True:
            self._look()
            now = self.clock.monotonic()
            since = sched.steady_since
            if since is not None and now - since >= self.p.prestream:
                return None
            if now > limit:
                for s in self.sessions:
                    s.phase = Phase.FAILED
                    s.streaming = False
                return (
                    f"the setpoint stream was never steady for {self.p.prestream:g} s (this "
                    "process is too busy for the rate and speedup); nobody took off"
                )
            self._pause()

    def _check_start(self) -> str | None:
        """Every vehicle reports a position within ``start_tolerance`` of its first setpoint."""
        tol = self.p.start_tolerance
        if tol <= 0:
            return None
        bad = []
        for s in self.sessions:
            pos, first = s.telemetry.position, s.row(0, None, self.p.rate)
            if pos is None:
                bad.append(f"{s.track.name}: no LOCAL_POSITION_NED heard")
                continue
            off = math.hypot(pos[0] - first[0], pos[1] - first[1])
            if off > tol:
                bad.append(
                    f"{s.track.name}: at N {pos[0]:.1f} E {pos[1]:.1f} m, {off:.1f} m from its "
                    f"track's start (tolerance {tol:g} m): is it on its slot, with its local "
                    "origin there?"
                )
        if not bad:
            return None
        for s in self.sessions:
            s.phase = Phase.FAILED
            s.streaming = False
            self._event(s, "not engaged: " + "; ".join(bad))
        return "vehicles not at their start (" + "; ".join(bad) + "); nobody took off"

    def _engage(self) -> str | None:
        for s in self.sessions:
            s.phase = Phase.ENGAGING
        self._show()
        jobs = [(s, self._pool.submit(self._engage_one, s)) for s in self.sessions]
        failed = []
        for s, job in jobs:
            try:
                job.result()
                s.phase = Phase.FLYING
                self._event(s, "engaged: offboard and armed")
            except GcsplanError as exc:
                s.phase = Phase.FAILED
                failed.append(f"{s.track.name}: {exc}")
                self._event(s, f"FAILED to engage: {exc}")
        if not failed:
            self.k0 = self._scheduler.index_at(self.clock.monotonic() + self.p.start_delay) + 1
            t0 = self._scheduler.deadline(self.k0)
            _log.info("t = 0 at fleet clock %.3f s", t0)
            if self.on_start is not None:
                self.on_start(t0)
            return None
        # Nobody flies a partial fleet: sons and fathers need each other.
        for s, _ in jobs:
            if s.phase is Phase.FLYING:
                s.phase = Phase.FAILED
            self._pending[id(s)] = self._pool.submit(self._stand_down, s)
        for job in list(self._pending.values()):
            job.result()
        return "engaging failed (" + "; ".join(failed) + "); nobody took off"

    def _engage_one(self, s: VehicleSession) -> None:
        p = self.p
        s.set_mode(s.flavour.offboard, p.command_timeout, p.command_retries)
        s.arm(p.command_timeout, p.command_retries)
        s.engaged_at = self.clock.monotonic()

    def _stand_down(self, s: VehicleSession) -> None:
        p = self.p
        for step in (
            lambda: s.arm(p.command_timeout, p.command_retries, arm=False),
            lambda: s.set_mode(s.flavour.hold, p.command_timeout, p.command_retries),
        ):
            try:
                step()
            except GcsplanError as exc:
                self._event(s, f"stand-down: {exc}")
        s.streaming = False

    # ----------------------------------------------------------------- flying
    def _fly(self) -> None:
        last_end = max(s.track.end for s in self.sessions)
        deadline = last_end + self.p.end_settle + self.p.finish_timeout + 10.0
        last_tau: float | None = None
        while True:
            self._look()
            tau = self.mission_time() or 0.0
            if last_tau is not None:  # fleet seconds between two looks (the speedup, a load)
                self._look_gap = max(self._look_gap, tau - last_tau)
            last_tau = tau
            active = [s for s in self.sessions if s.phase in (Phase.FLYING, Phase.ENDING)]
            if not active and not self._pending:
                return
            if self.held_all and not self._pending:
                return
            if tau > deadline:
                for s in active:
                    self._event(s, f"still {s.phase.value} at t = {tau:.1f} s: giving up")
                    s.phase = Phase.FAILED
                return
            for s in active:
                if s.phase is Phase.FLYING and s.flavour.takeoff_first and not s.takeoff_sent:
                    self._lift_off(s, tau)
                if s.phase is Phase.FLYING and tau > s.track.end + self.p.end_settle:
                    self._end(s)
            self._pause()

    def _lift_off(self, s: VehicleSession, tau: float) -> None:
        """The takeoff command of a vehicle that needs one (none if it is already flying):
        ``takeoff_lead`` before its track rises ``liftoff_height`` above its start, to that
        height, where its setpoints hold it until the track gets there."""
        p = self.p
        if s.liftoff_plan is None:
            s.liftoff_plan = s.liftoff(p.liftoff_height)
        at, down = s.liftoff_plan
        # Early enough that neither the next look nor the command's way adds a delay: the
        # floor holds the vehicle at the takeoff height while it waits for its track.
        if tau < at - p.takeoff_lead - 2.0 * self._look_gap:
            return
        s.takeoff_sent = True
        pos = s.telemetry.position
        if pos is not None and pos[2] < down + p.liftoff_height - 0.5:
            return  # already more than 0.5 m above its start
        s.floor = (down, at)
        self._pending[id(s)] = self._pool.submit(self._take_off, s, -down)

    def _take_off(self, s: VehicleSession, altitude: float) -> None:
        try:
            s.take_off(altitude, self.p.command_timeout, self.p.command_retries)
            self._event(s, f"takeoff to {altitude:.1f} m, where its track takes over")
        except GcsplanError as exc:
            s.takeoff_failed = str(exc)  # the main thread's _check reports the loss

    def _look(self) -> None:
        tau = self.mission_time()
        for s in self.sessions:
            for text in s.poll(self.p.heartbeat_timeout):
                self._event(s, text)
            if s.phase is Phase.FLYING:
                self._check(s)
            elif s.phase is Phase.ENDING and id(s) not in self._pending and not s.telemetry.armed:
                s.phase = Phase.DONE
                self._event(s, "landed and disarmed" if s.end_action == "land" else "done")
            if (
                s.phase is Phase.ENDING
                and s.end_action == "land"
                and tau is not None
                and tau > s.track.end + self.p.end_settle + self.p.finish_timeout
            ):
                s.phase = Phase.FAILED
                self._event(s, f"did not disarm within {self.p.finish_timeout:g} s of landing")
        for key, job in list(self._pending.items()):
            if job.done():
                del self._pending[key]
        self._show()
        if self.on_poll is not None:
            self.on_poll()

    def _check(self, s: VehicleSession) -> None:
        tel = s.telemetry
        engaged = s.engaged_at if s.engaged_at is not None else math.inf
        if s.in_offboard and tel.armed and tel.heartbeat_at >= engaged:
            s.seen_offboard = True
        why = None
        if s.lost and s.lost.startswith("no heartbeat") and not s.reported:
            why = s.lost
        elif s.takeoff_failed and not s.reported:
            why = f"its takeoff failed ({s.takeoff_failed}); it stays on the ground"
            s.lost = why
            s.streaming = False
            s.phase = Phase.FAILED
        elif s.seen_offboard and not (s.in_offboard and tel.armed) and not s.reported:
            why = f"left offboard by itself (now {s.mode_name}{'' if tel.armed else ', disarmed'})"
            s.lost = why
            s.streaming = False
            s.phase = Phase.HOLDING if tel.armed else Phase.FAILED
        if why is None:
            return
        s.reported = True
        self._event(s, f"LOST: {why}")
        _log.warning("%s lost: %s", s.label, why)
        if self.p.on_loss == "hold-all" and self.held_all is None:
            self.held_all = f"{s.track.name} lost ({why})"
            for other in self.sessions:
                if other.phase is Phase.FLYING:
                    other.phase = Phase.HOLDING
                    self._pending[id(other)] = self._pool.submit(self._hold, other)

    def _hold(self, s: VehicleSession) -> None:
        p = self.p
        try:
            s.set_mode(s.flavour.hold, p.command_timeout, p.command_retries)
            s.streaming = False
            self._event(s, "holding (HOLD mode)")
        except GcsplanError as exc:
            s.hold_here()
            self._event(s, f"HOLD refused ({exc}): streaming a constant setpoint where it is")

    def _end(self, s: VehicleSession) -> None:
        last = s.track.rows([s.track.end])[0]
        s.end_action = "land" if last[2] > -0.3 else "hold"
        s.phase = Phase.ENDING
        self._pending[id(s)] = self._pool.submit(self._end_one, s)

    def _end_one(self, s: VehicleSession) -> None:
        p = self.p
        mode = s.flavour.land if s.end_action == "land" else s.flavour.hold
        try:
            s.set_mode(mode, p.command_timeout, p.command_retries)
            s.streaming = False
            self._event(s, f"track finished: {s.end_action.upper()}")
            if s.end_action == "hold":
                s.phase = Phase.DONE
        except GcsplanError as exc:
            s.hold_here()
            s.phase = Phase.FAILED
            self._event(s, f"end of track: {exc}; holding its last setpoint")
