"""Arming, flight modes, takeoff and repositioning of the simulated vehicle.

:class:`FlightControl` is the part of :class:`~.vehicle.Vehicle` that decides what the vehicle
flies: it checks arming and mode switches (the flavour's armable modes, ``mode_guards``) and
sets the task of a mode on entry (``mode_entry`` overrides it, e.g. for offboard control).
Every method returns None when done, or the reason it refused, which the command handlers turn
into COMMAND_ACK DENIED plus a STATUSTEXT.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Callable
from typing import Any

from gcsplan.geodesy import LocalFrame

from ..items import MavFrame
from ..link.mav import mavlink
from .dynamics import PointMass, Vec3
from .executor import MissionExecutor
from .flavours import Flavour, FlightMode
from .mission_store import MissionStore
from .params import VehicleParams
from .tasks import Goto, Hover, Land, ReturnToLaunch, Task, stop_point

__all__ = ["FlightControl"]

M = mavlink
_IN_AIR = 0.05  # m above ground: flying


class FlightControl:
    """Arming and mode logic; mixed into :class:`~.vehicle.Vehicle`, which provides the state."""

    params: VehicleParams
    flavour: Flavour
    frame: LocalFrame
    log: logging.Logger
    pm: PointMass
    store: MissionStore
    executor: MissionExecutor
    mode: FlightMode
    armed: bool
    task: Task
    _t: float
    _ground_since: float | None
    mode_guards: dict[FlightMode, Callable[[Any], str | None]]
    mode_entry: dict[FlightMode, Callable[[Any], Task]]

    def _event(self, kind: str, value: Any) -> None:  # provided by Vehicle
        raise NotImplementedError

    def _statustext(self, severity: int, text: str) -> None:  # provided by Vehicle
        raise NotImplementedError

    @property
    def in_air(self) -> bool:
        """Whether the vehicle is off the ground."""
        return self.pm.position[2] > _IN_AIR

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
            ex.climb_speed(self.params.dynamics.max_climb),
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
