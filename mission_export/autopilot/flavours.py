"""Autopilot flavours: how a PX4 or an ArduPilot vehicle numbers its modes and behaves.

The simulated vehicle works with one internal :class:`FlightMode`; a :class:`Flavour` translates
it to and from the flavour's HEARTBEAT ``custom_mode``, reads MAV_CMD_DO_SET_MODE the way that
autopilot does, and carries its mission-protocol quirks (:class:`~.mission_store.StoreParams`).

- PX4: ``custom_mode`` is a union of ``main_mode`` (bits 16..23) and ``sub_mode`` (bits 24..31);
  AUTO (main 4) has sub modes READY 1, TAKEOFF 2, LOITER 3, MISSION 4, RTL 5, LAND 6.
  DO_SET_MODE carries main and sub mode in param2 and param3.
- ArduPilot (Copter): ``custom_mode`` is the mode number (STABILIZE 0, ALT_HOLD 2, AUTO 3,
  GUIDED 4, LOITER 5, RTL 6, LAND 9, POSHOLD 16, BRAKE 17); DO_SET_MODE carries it in param2.
  Copter takes off in GUIDED and cannot arm in AUTO, RTL or LAND. Mission item 0 is the home
  position (Mission Planner writes it, ArduPilot keeps it there); the mission flies from item 1.

New flavours register with :func:`register_flavour`; :func:`get_flavour` finds one by name.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from enum import Enum

from gcsplan.errors import check_option

from ..link.mav import mavlink
from .mission_store import StoreParams

__all__ = [
    "ARDUPILOT",
    "PX4",
    "Flavour",
    "FlightMode",
    "flavour_names",
    "get_flavour",
    "px4_custom_mode",
    "register_flavour",
]


class FlightMode(Enum):
    """What the simulated vehicle does, whatever the flavour calls it."""

    MANUAL = "manual"
    """Pilot modes; with no pilot the simulation holds position."""
    ALTCTL = "altctl"
    POSCTL = "posctl"
    HOLD = "hold"
    """Hover at a point (PX4 AUTO.LOITER, ArduPilot LOITER/BRAKE)."""
    TAKEOFF = "takeoff"
    MISSION = "mission"
    RTL = "rtl"
    LAND = "land"
    OFFBOARD = "offboard"
    """Follow streamed setpoints (PX4 OFFBOARD; ArduPilot takes them in GUIDED)."""
    GUIDED = "guided"
    """Go to and hover at a commanded point (ArduPilot GUIDED)."""


def px4_custom_mode(main: int, sub: int = 0) -> int:
    """PX4's ``custom_mode`` for a main mode and sub mode."""
    return (int(main) & 0xFF) << 16 | (int(sub) & 0xFF) << 24


@dataclass(frozen=True)
class Flavour:
    """One autopilot's mode numbering and behaviour.

    Parameters
    ----------
    name : str
        Registry key (``"px4"``, ``"ardupilot"``).
    autopilot : int
        MAV_AUTOPILOT sent in HEARTBEAT.
    encode : Mapping[FlightMode, int]
        ``custom_mode`` reported for each internal mode.
    decode : Mapping[int, FlightMode]
        Internal mode for each ``custom_mode`` a ground station may set.
    set_mode_uses_sub_mode : bool
        Whether DO_SET_MODE's param3 is a sub mode (PX4) rather than unused (ArduPilot).
    armable : frozenset[FlightMode]
        Modes in which arming is allowed.
    initial_mode : FlightMode
        Mode at boot.
    takeoff_alt_amsl : bool
        Whether MAV_CMD_NAV_TAKEOFF's param7 (as a command, not a mission item) is AMSL (PX4)
        rather than relative to home (ArduPilot).
    takeoff_mode : FlightMode
        Mode entered by a takeoff command (PX4 AUTO.TAKEOFF; ArduPilot stays in GUIDED).
    after_takeoff : FlightMode
        Mode after a commanded takeoff completes.
    mission_start_needs_armed : bool
        Whether MAV_CMD_MISSION_START fails on a disarmed vehicle (ArduPilot) instead of only
        selecting mission mode (PX4).
    home_item : bool
        Whether mission item 0 is the home position and flying starts at item 1 (ArduPilot).
    store : StoreParams
        Mission protocol behaviour.
    """

    name: str
    autopilot: int
    encode: Mapping[FlightMode, int]
    decode: Mapping[int, FlightMode]
    set_mode_uses_sub_mode: bool
    armable: frozenset[FlightMode]
    initial_mode: FlightMode
    takeoff_alt_amsl: bool
    takeoff_mode: FlightMode
    after_takeoff: FlightMode
    mission_start_needs_armed: bool = False
    home_item: bool = False
    store: StoreParams = field(default_factory=StoreParams)

    def custom_mode(self, mode: FlightMode) -> int:
        """HEARTBEAT ``custom_mode`` for an internal mode."""
        return int(self.encode[mode])

    def mode_from_custom(self, custom_mode: int) -> FlightMode | None:
        """Internal mode for a ``custom_mode`` (SET_MODE message), or None if unknown."""
        custom_mode = int(custom_mode)
        if self.set_mode_uses_sub_mode:
            main = (custom_mode >> 16) & 0xFF
            sub = (custom_mode >> 24) & 0xFF
            # Only AUTO has meaningful sub modes; the others ignore them.
            custom_mode = px4_custom_mode(main, sub if main == 4 else 0)
        return self.decode.get(custom_mode)

    def mode_from_command(self, param1: float, param2: float, param3: float) -> FlightMode | None:
        """Internal mode for MAV_CMD_DO_SET_MODE params, or None if not a known custom mode."""
        if not all(math.isfinite(p) for p in (param1, param2)):
            return None
        if not int(param1) & mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED:
            return None
        if self.set_mode_uses_sub_mode:
            sub = int(param3) if math.isfinite(param3) else 0
            return self.mode_from_custom(px4_custom_mode(int(param2), sub))
        return self.decode.get(int(param2))

    def mode_name(self, mode: FlightMode) -> str:
        """The flavour's own name of a mode, for logs."""
        return f"{self.name}:{mode.name}"


_PX4_ENCODE = {
    FlightMode.MANUAL: px4_custom_mode(1),
    FlightMode.ALTCTL: px4_custom_mode(2),
    FlightMode.POSCTL: px4_custom_mode(3),
    FlightMode.HOLD: px4_custom_mode(4, 3),
    FlightMode.TAKEOFF: px4_custom_mode(4, 2),
    FlightMode.MISSION: px4_custom_mode(4, 4),
    FlightMode.RTL: px4_custom_mode(4, 5),
    FlightMode.LAND: px4_custom_mode(4, 6),
    FlightMode.OFFBOARD: px4_custom_mode(6),
    FlightMode.GUIDED: px4_custom_mode(4, 3),  # PX4 repositions in AUTO.LOITER
}
_PX4_DECODE = {v: k for k, v in _PX4_ENCODE.items() if k is not FlightMode.GUIDED} | {
    px4_custom_mode(4, 1): FlightMode.HOLD,  # AUTO.READY
    px4_custom_mode(5): FlightMode.MANUAL,  # ACRO
    px4_custom_mode(7): FlightMode.MANUAL,  # STABILIZED
    px4_custom_mode(8): FlightMode.MANUAL,  # RATTITUDE
}

PX4 = Flavour(
    name="px4",
    autopilot=mavlink.MAV_AUTOPILOT_PX4,
    encode=_PX4_ENCODE,
    decode=_PX4_DECODE,
    set_mode_uses_sub_mode=True,
    armable=frozenset(
        {
            FlightMode.MANUAL,
            FlightMode.ALTCTL,
            FlightMode.POSCTL,
            FlightMode.HOLD,
            FlightMode.TAKEOFF,
            FlightMode.MISSION,
            FlightMode.OFFBOARD,
        }
    ),
    initial_mode=FlightMode.HOLD,
    takeoff_alt_amsl=True,
    takeoff_mode=FlightMode.TAKEOFF,
    after_takeoff=FlightMode.HOLD,
    store=StoreParams(storage="atomic", legacy_reply="float"),
)

_APM_ENCODE = {
    FlightMode.MANUAL: 0,  # STABILIZE
    FlightMode.ALTCTL: 2,  # ALT_HOLD
    FlightMode.POSCTL: 16,  # POSHOLD
    FlightMode.HOLD: 5,  # LOITER
    FlightMode.TAKEOFF: 4,  # GUIDED
    FlightMode.MISSION: 3,  # AUTO
    FlightMode.RTL: 6,
    FlightMode.LAND: 9,
    FlightMode.OFFBOARD: 4,  # GUIDED
    FlightMode.GUIDED: 4,
}
_APM_DECODE = {
    0: FlightMode.MANUAL,
    2: FlightMode.ALTCTL,
    16: FlightMode.POSCTL,
    5: FlightMode.HOLD,
    17: FlightMode.HOLD,  # BRAKE
    3: FlightMode.MISSION,
    4: FlightMode.GUIDED,
    6: FlightMode.RTL,
    9: FlightMode.LAND,
}

ARDUPILOT = Flavour(
    name="ardupilot",
    autopilot=mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA,
    encode=_APM_ENCODE,
    decode=_APM_DECODE,
    set_mode_uses_sub_mode=False,
    armable=frozenset(
        {
            FlightMode.MANUAL,
            FlightMode.ALTCTL,
            FlightMode.POSCTL,
            FlightMode.HOLD,
            FlightMode.GUIDED,
        }
    ),
    initial_mode=FlightMode.HOLD,
    takeoff_alt_amsl=False,
    takeoff_mode=FlightMode.GUIDED,
    after_takeoff=FlightMode.GUIDED,
    mission_start_needs_armed=True,
    home_item=True,
    store=StoreParams(
        storage="in-place",
        request_timeout=1.0,
        upload_timeout=8.0,
        out_of_sequence="nack",
        cancel_ack_on_timeout=True,
        restart_on_count=True,
        legacy_reply="float",
        clear_while_active=False,
    ),
)

_REGISTRY: dict[str, Flavour] = {}


def register_flavour(flavour: Flavour) -> Flavour:
    """Add (or replace) a flavour in the registry; returns it."""
    _REGISTRY[flavour.name] = flavour
    return flavour


def get_flavour(name: str) -> Flavour:
    """The registered flavour called ``name``; ParameterError listing the others if none."""
    return _REGISTRY[check_option("flavour", name, sorted(_REGISTRY))]


def flavour_names() -> list[str]:
    """Names of the registered flavours, sorted."""
    return sorted(_REGISTRY)


register_flavour(PX4)
register_flavour(ARDUPILOT)
