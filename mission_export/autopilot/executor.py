"""Mission execution in AUTO: turn the stored items into guidance tasks, one item at a time.

Item semantics (MAV_CMD, https://mavlink.io/en/messages/common.html):

- NAV_TAKEOFF: climb vertically to the item's altitude; reached when there and stopped.
- NAV_WAYPOINT: fly the leg from the previous position item at the current speed. param1 > 0
  (hold, s): stop at the waypoint and hold that long after arrival. param1 = 0: pass through;
  the waypoint is reached within its acceptance radius (param2, default
  :attr:`ExecutorParams.acceptance_radius`) or once past it, at the speed the next turn allows
  (:func:`~.dynamics.corner_speed`), so that legs join without stopping.
- DO_CHANGE_SPEED: param2 (m/s) becomes the speed of the following legs (-1 no change, -2 the
  default speed); takes effect at once.
- NAV_LOITER_TIME: fly there, stop, hover param1 seconds. NAV_LOITER_UNLIM: fly there, hover.
- NAV_DELAY: hover where the vehicle is for param1 seconds, or (param1 = -1) until the next UTC
  time of day matching hour param2, minute param3, second param4 (-1 = any).
- NAV_LAND: fly to the item's position (or stay, if lat = lon = 0), descend, touch down.
- NAV_RETURN_TO_LAUNCH: climb to the RTL altitude, fly home, land.

MISSION_ITEM_REACHED is reported when a position item is reached (before its hold), when a delay
starts, and when a landing touches down; MISSION_CURRENT whenever the current item changes.
Positions come from the items through the home :class:`~gcsplan.geodesy.LocalFrame`: in
GLOBAL_RELATIVE_ALT(_INT) frames the altitude is above home, in GLOBAL(_INT) it is AMSL.
"""

from __future__ import annotations

import datetime as _dt
import logging
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from enum import IntEnum

from gcsplan.errors import ParameterError
from gcsplan.geodesy import LocalFrame

from ..clock import Clock
from ..items import MavCmd, MavFrame, MissionItem
from .dynamics import Leg, PointMass, Vec3, corner_speed
from .tasks import FlyLeg, Goto, Hover, Land, ReturnToLaunch, Task, stop_point

__all__ = ["ExecutorParams", "MissionExecutor", "MissionState", "next_time_of_day"]

_FLY_THROUGH = frozenset({MavCmd.NAV_WAYPOINT, MavCmd.NAV_LOITER_TIME, MavCmd.NAV_LOITER_UNLIM})
_RELATIVE = frozenset({MavFrame.GLOBAL_RELATIVE_ALT, MavFrame.GLOBAL_RELATIVE_ALT_INT})


class MissionState(IntEnum):
    """MAVLink MISSION_STATE values."""

    NO_MISSION = 1
    NOT_STARTED = 2
    ACTIVE = 3
    PAUSED = 4
    COMPLETE = 5


@dataclass(frozen=True)
class ExecutorParams:
    """How the vehicle flies a mission.

    Parameters
    ----------
    default_speed : float
        Leg speed (m/s) before any DO_CHANGE_SPEED (PX4's MPC_XY_CRUISE default, 5 m/s).
    acceptance_radius : float
        Waypoint acceptance radius (m) when an item's param2 is 0.
    stop_speed : float
        A stopping item is reached only when slower than this (m/s) as well as within radius.
    takeoff_speed : float or None
        Climb rate (m/s) of NAV_TAKEOFF and of a takeoff command, like PX4's MPC_TKO_SPEED;
        None climbs at the vehicle's climb limit. Legs that climb keep the full climb limit.
    land_speed : float
        Final descent speed (m/s) of a landing, like PX4's MPC_LAND_SPEED.
    land_slow_altitude : float
        Height (m) below which the descent slows to ``land_speed`` (``inf``: the whole
        descent at ``land_speed``).
    rtl_altitude : float
        Return altitude above home (m).
    """

    default_speed: float = 5.0
    acceptance_radius: float = 1.0
    stop_speed: float = 0.3
    takeoff_speed: float | None = None
    land_speed: float = 0.7
    land_slow_altitude: float = 5.0
    rtl_altitude: float = 30.0

    def __post_init__(self) -> None:
        for name in ("default_speed", "acceptance_radius", "stop_speed", "land_speed"):
            if not getattr(self, name) > 0:
                raise ParameterError(f"executor {name}: expected > 0, got {getattr(self, name)!r}")
        if self.takeoff_speed is not None and not self.takeoff_speed > 0:
            raise ParameterError(
                f"executor takeoff_speed: expected > 0 m/s or None, got {self.takeoff_speed!r}"
            )
        for name in ("land_slow_altitude", "rtl_altitude"):
            if not getattr(self, name) >= 0:
                raise ParameterError(f"executor {name}: expected >= 0, got {getattr(self, name)!r}")

    def climb_speed(self, climb_limit: float) -> float:
        """The takeoff climb rate (m/s) of a vehicle whose climb limit is ``climb_limit``."""
        if self.takeoff_speed is None:
            return climb_limit
        return min(self.takeoff_speed, climb_limit)


def next_time_of_day(now_utc: float, hour: float, minute: float, second: float) -> float:
    """The earliest POSIX time >= ``now_utc`` whose UTC hour/minute/second match (-1 = any)."""
    now = _dt.datetime.fromtimestamp(now_utc, tz=_dt.UTC)
    want = [None if v < 0 else int(v) for v in (hour, minute, second)]
    if all(w is None for w in want):
        return now_utc
    if all(
        w is None or w == c for w, c in zip(want, (now.hour, now.minute, now.second), strict=True)
    ):
        return now_utc
    day0 = now.replace(hour=0, minute=0, second=0, microsecond=0)
    best = math.inf
    for day in (0, 1):
        for h in [want[0]] if want[0] is not None else range(24):
            for m in [want[1]] if want[1] is not None else range(60):
                s = want[2] if want[2] is not None else 0
                t = (day0 + _dt.timedelta(days=day, hours=h, minutes=m, seconds=s)).timestamp()
                if t >= now_utc:
                    best = min(best, t)
        if best < math.inf:
            break
    return best


class MissionExecutor:
    """Flies the stored mission on a point mass.

    Parameters
    ----------
    items : callable
        Returns the current mission items (read at every item change, so an in-place upload
        takes effect as it arrives).
    frame : LocalFrame
        Home frame: item positions are converted with it (ENU metres about home).
    clock : Clock
        For NAV_DELAY until a UTC time of day.
    params : ExecutorParams
        Speeds and radii.
    log : logging.Logger
        The vehicle's logger.
    on_current, on_reached : callable
        Called with a seq when the current item changes / an item is reached.
    on_finished : callable
        Called with ``landed`` when the mission has run out of items.
    first_index : int
        Index of the first item to fly: 1 where item 0 is the home position (ArduPilot).
    """

    MAX_ITEMS_PER_STEP = 64

    def __init__(
        self,
        items: Callable[[], Sequence[MissionItem]],
        frame: LocalFrame,
        clock: Clock,
        params: ExecutorParams,
        log: logging.Logger,
        on_current: Callable[[int], None] = lambda seq: None,
        on_reached: Callable[[int], None] = lambda seq: None,
        on_finished: Callable[[bool], None] = lambda landed: None,
        first_index: int = 0,
    ) -> None:
        self.first_index = int(first_index)
        self._items = items
        self.frame = frame
        self.clock = clock
        self.params = params
        self.log = log
        self._on_current = on_current
        self._on_reached = on_reached
        self._on_finished = on_finished
        self.seq = self.first_index
        self.state = MissionState.NOT_STARTED
        self.speed = params.default_speed
        self.task: Task | None = None
        self._phase = "begin"
        self._hold_until = 0.0
        self._anchor: Vec3 | None = None
        self.landed = False

    # ----------------------------------------------------------------- control
    @property
    def mission_state(self) -> MissionState:
        """MISSION_STATE for MISSION_CURRENT."""
        if not self.has_mission():
            return MissionState.NO_MISSION
        return self.state

    def has_mission(self) -> bool:
        """Whether there is at least one item to fly (beyond a home item 0)."""
        return len(self._items()) > self.first_index

    def mission_changed(self, pm: PointMass) -> None:
        """The stored mission was replaced as a whole: go on from its item 0.

        A running mission keeps running (the new one, from where the vehicle is); a complete
        one becomes not started.
        """
        self.seq = self.first_index
        self._phase = "begin"
        self._anchor = pm.position
        if self.state == MissionState.COMPLETE:
            self.state = MissionState.NOT_STARTED
        self._on_current(self.seq)

    def start(self, pm: PointMass, first: int | None = None) -> None:
        """Run the mission from item ``first``, or resume the current item (None).

        A complete mission restarts from item 0.
        """
        items = self._items()
        if first is not None:
            self.seq = min(max(first, self.first_index), max(len(items) - 1, 0))
        elif self.state == MissionState.COMPLETE:
            self.seq = self.first_index
        self.speed = self._speed_before(items, self.seq)
        self.state = MissionState.ACTIVE
        self.landed = False
        self._phase = "begin"
        self._anchor = pm.position
        self.log.info("mission started at item %d of %d", self.seq, len(items))
        self._on_current(self.seq)

    def pause(self) -> None:
        """Stop executing (the vehicle's mode holds position); resumable with :meth:`start`."""
        if self.state == MissionState.ACTIVE:
            self.state = MissionState.PAUSED
            self._phase = "begin"

    def set_current(self, seq: int, pm: PointMass) -> bool:
        """Make ``seq`` the current item; False if out of range."""
        items = self._items()
        if not 0 <= seq < len(items):
            return False
        self.seq = max(seq, self.first_index)
        self._phase = "begin"
        self._anchor = pm.position
        if self.state == MissionState.COMPLETE:
            self.state = MissionState.PAUSED
        self._on_current(seq)
        return True

    # ----------------------------------------------------------------- stepping
    def step(self, pm: PointMass, t: float) -> Vec3:
        """Desired velocity for the step starting at simulated time ``t`` (seconds)."""
        if self.state != MissionState.ACTIVE:
            return self._hover(pm)
        items = self._items()
        for _ in range(self.MAX_ITEMS_PER_STEP):
            if self.seq >= len(items):
                return self._finish(pm, items)
            item = items[self.seq]
            if self._phase == "begin" and self._begin(item, items, pm, t):
                continue  # an immediate item (DO_CHANGE_SPEED): next one in the same step
            assert self.task is not None
            if self._phase == "fly" and self.task.done(pm):
                self._arrived(item, t)
            if self._phase == "hold" and t >= self._hold_until:
                self._advance(items)
                continue
            if self._phase == "next":
                self._advance(items)
                continue
            return self.task.velocity(pm)
        return self._hover(pm)

    def _begin(
        self, item: MissionItem, items: Sequence[MissionItem], pm: PointMass, t: float
    ) -> bool:
        """Set up the task of ``item``; True if the item completes at once."""
        cmd = item.command
        p = self.params
        radius = (
            item.param2 if cmd == MavCmd.NAV_WAYPOINT and item.param2 > 0 else p.acceptance_radius
        )
        anchor = self._anchor or pm.position
        self._phase = "fly"
        if cmd == MavCmd.DO_CHANGE_SPEED:
            if item.param1 in (0, 1):
                if item.param2 > 0:
                    self.speed = float(item.param2)
                elif item.param2 == -2:
                    self.speed = p.default_speed
            self.log.debug("item %d: speed %.2f m/s", item.seq, self.speed)
            self._advance(items)
            return True
        if cmd == MavCmd.NAV_TAKEOFF:
            x, y, _ = pm.position
            top = (x, y, self._altitude(item))
            self.task = Goto(
                pm.position,
                top,
                p.climb_speed(pm.params.max_climb),
                p.acceptance_radius,
                p.stop_speed,
                takeoff=True,
            )
        elif cmd in _FLY_THROUGH:
            target = self.position_of(item)
            end_speed = self._end_speed(item, items, target, anchor, radius, pm)
            self.task = FlyLeg(Leg(anchor, target, self.speed, end_speed), radius, p.stop_speed)
        elif cmd == MavCmd.NAV_DELAY:
            self.task = Hover(stop_point(pm))
            self._on_reached(item.seq)
            self._phase = "hold"
            if item.param1 == -1:
                until = next_time_of_day(self.clock.time(), item.param2, item.param3, item.param4)
                self._hold_until = t + max(0.0, until - self.clock.time())
            else:
                self._hold_until = t + max(0.0, item.param1)
            self.log.info("item %d: delay until t=%.1f s", item.seq, self._hold_until)
        elif cmd == MavCmd.NAV_LAND:
            if item.x == 0 and item.y == 0:
                x, y = pm.position[0], pm.position[1]
            else:
                x, y, _ = self.position_of(item)
            self.task = Land(
                x, y, self.speed, p.land_speed, p.land_slow_altitude, p.acceptance_radius
            )
        elif cmd == MavCmd.NAV_RETURN_TO_LAUNCH:
            self.task = ReturnToLaunch(
                (0.0, 0.0, 0.0), p.rtl_altitude, self.speed, p.land_speed, p.acceptance_radius
            )
        else:  # not uploadable (items_check refuses it); skip rather than stall
            self.log.warning("item %d: command %d not executable, skipped", item.seq, cmd)
            self._advance(items)
            return True
        return False

    def _arrived(self, item: MissionItem, t: float) -> None:
        cmd = item.command
        self._on_reached(item.seq)
        if cmd in (MavCmd.NAV_LAND, MavCmd.NAV_RETURN_TO_LAUNCH):
            self.landed = True
            self._anchor = None
            self._phase = "next"
            return
        target = self.task.target if isinstance(self.task, Goto) else self.task.leg.end  # type: ignore[union-attr]
        self._anchor = target
        hold = 0.0
        if cmd == MavCmd.NAV_WAYPOINT and item.param1 > 0:
            hold = float(item.param1)
        elif cmd == MavCmd.NAV_LOITER_TIME:
            hold = max(0.0, float(item.param1))
        elif cmd == MavCmd.NAV_LOITER_UNLIM:
            hold = math.inf
        if hold > 0 or not item.autocontinue:
            self.task = Hover(target)
            self._phase = "hold"
            self._hold_until = t + hold if item.autocontinue else math.inf
        else:
            self._phase = "next"

    def _advance(self, items: Sequence[MissionItem]) -> None:
        self.seq += 1
        self._phase = "begin"
        if self.seq < len(items):
            self._on_current(self.seq)

    def _finish(self, pm: PointMass, items: Sequence[MissionItem]) -> Vec3:
        self.seq = max(len(items) - 1, self.first_index)  # MISSION_CURRENT stays on the last
        self.state = MissionState.COMPLETE
        self.log.info("mission complete (%s)", "landed" if self.landed else "hovering")
        self._on_finished(self.landed)
        return self._hover(pm)

    def _hover(self, pm: PointMass) -> Vec3:
        if not isinstance(self.task, Hover):
            self.task = Hover(stop_point(pm))
        return self.task.velocity(pm)

    # ----------------------------------------------------------------- geometry
    def position_of(self, item: MissionItem) -> Vec3:
        """Local ENU metres of a position item."""
        alt = self._altitude(item) + self.frame.alt
        e = self.frame.to_enu(item.lat, item.lon, alt)
        return (float(e[0]), float(e[1]), float(e[2]))

    def _altitude(self, item: MissionItem) -> float:
        """The item's altitude above home, metres."""
        return float(item.z) if item.frame in _RELATIVE else float(item.z) - self.frame.alt

    def _end_speed(
        self,
        item: MissionItem,
        items: Sequence[MissionItem],
        target: Vec3,
        anchor: Vec3,
        radius: float,
        pm: PointMass,
    ) -> float:
        """Speed to pass ``item``'s position with: 0 to stop, else what the next turn allows."""
        if item.command != MavCmd.NAV_WAYPOINT or item.param1 > 0 or not item.autocontinue:
            return 0.0
        nxt = self._next_nav(items, item.seq)
        if nxt is None or nxt.command not in _FLY_THROUGH:
            return 0.0
        after = self.position_of(nxt)
        u_in = Leg(anchor, target, 1.0).direction()
        u_out = Leg(target, after, 1.0).direction()
        if u_in == (0.0, 0.0, 0.0) or u_out == (0.0, 0.0, 0.0):
            return 0.0
        return min(self.speed, corner_speed(u_in, u_out, radius, pm.params))

    @staticmethod
    def _next_nav(items: Sequence[MissionItem], seq: int) -> MissionItem | None:
        for it in items[seq + 1 :]:
            if it.command != MavCmd.DO_CHANGE_SPEED:
                return it
        return None

    def _speed_before(self, items: Sequence[MissionItem], seq: int) -> float:
        speed = self.params.default_speed
        for it in items[:seq]:
            if it.command == MavCmd.DO_CHANGE_SPEED and it.param1 in (0, 1):
                if it.param2 > 0:
                    speed = float(it.param2)
                elif it.param2 == -2:
                    speed = self.params.default_speed
        return speed
