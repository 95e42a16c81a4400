"""Flavour mode numbering against pymavlink's own PX4 and ArduCopter mode tables."""

from __future__ import annotations

import struct
from dataclasses import replace

import pytest

from gcsplan.errors import ParameterError
from mission_export.autopilot import flavours
from mission_export.autopilot.flavours import (
    ARDUPILOT,
    PX4,
    FlightMode,
    flavour_names,
    get_flavour,
    px4_custom_mode,
    register_flavour,
)
from mission_export.link.mav import mavlink, mavutil

# Our internal mode -> the name pymavlink gives the flavour's custom mode.
PX4_NAMES = {
    FlightMode.MANUAL: "MANUAL",
    FlightMode.ALTCTL: "ALTCTL",
    FlightMode.POSCTL: "POSCTL",
    FlightMode.HOLD: "LOITER",
    FlightMode.TAKEOFF: "TAKEOFF",
    FlightMode.MISSION: "MISSION",
    FlightMode.RTL: "RTL",
    FlightMode.LAND: "LAND",
    FlightMode.OFFBOARD: "OFFBOARD",
}
APM_NAMES = {
    FlightMode.MANUAL: "STABILIZE",
    FlightMode.ALTCTL: "ALT_HOLD",
    FlightMode.POSCTL: "POSHOLD",
    FlightMode.HOLD: "LOITER",
    FlightMode.MISSION: "AUTO",
    FlightMode.GUIDED: "GUIDED",
    FlightMode.RTL: "RTL",
    FlightMode.LAND: "LAND",
}


def test_px4_custom_mode_is_the_union_layout() -> None:
    """custom_mode puts main mode in byte 2 and sub mode in byte 3 (little-endian union)."""
    for main, sub in [(1, 0), (4, 4), (4, 6), (6, 0)]:
        (union,) = struct.unpack("<I", struct.pack("<HBB", 0, main, sub))
        assert px4_custom_mode(main, sub) == union


@pytest.mark.parametrize(("mode", "name"), PX4_NAMES.items())
def test_px4_modes_decode_like_pymavlink(mode: FlightMode, name: str) -> None:
    """pymavlink reads our PX4 custom_mode as the intended mode, and DO_SET_MODE maps back."""
    custom = PX4.custom_mode(mode)
    assert mavutil.interpret_px4_mode(0, custom) == name
    base, main, sub = mavutil.px4_map[name]
    assert PX4.mode_from_command(base, main, sub) == mode
    assert PX4.mode_from_custom(custom) == mode


@pytest.mark.parametrize(("mode", "name"), APM_NAMES.items())
def test_ardupilot_modes_decode_like_pymavlink(mode: FlightMode, name: str) -> None:
    """pymavlink's ArduCopter table names our custom_mode, and the number maps back."""
    custom = ARDUPILOT.custom_mode(mode)
    assert mavutil.mode_mapping_acm[custom] == name
    number = {v: k for k, v in mavutil.mode_mapping_acm.items()}[name]
    flag = mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
    assert ARDUPILOT.mode_from_command(flag, number, 0) == mode


def test_ardupilot_takeoff_and_offboard_fly_in_guided() -> None:
    """ArduCopter has no takeoff or offboard mode: both report GUIDED."""
    guided = ARDUPILOT.custom_mode(FlightMode.GUIDED)
    assert ARDUPILOT.custom_mode(FlightMode.TAKEOFF) == guided
    assert ARDUPILOT.custom_mode(FlightMode.OFFBOARD) == guided


def test_unknown_modes_are_none() -> None:
    """Unknown numbers, and DO_SET_MODE without the custom-mode flag, decode to None."""
    flag = mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
    assert ARDUPILOT.mode_from_command(flag, 12, 0) is None
    assert PX4.mode_from_command(flag, 4, 99) is None
    assert PX4.mode_from_command(0, 4, 4) is None


def test_px4_sub_mode_ignored_outside_auto() -> None:
    """A sub mode next to a non-AUTO main mode does not change the mode (PX4 ignores it)."""
    assert PX4.mode_from_custom(px4_custom_mode(3, 7)) == FlightMode.POSCTL


def test_flavour_behaviour_differences() -> None:
    """PX4 stores atomically and arms in mission mode; ArduPilot stores in place and does not."""
    assert PX4.store.storage == "atomic" and ARDUPILOT.store.storage == "in-place"
    assert FlightMode.MISSION in PX4.armable and FlightMode.MISSION not in ARDUPILOT.armable
    assert PX4.autopilot == mavlink.MAV_AUTOPILOT_PX4
    assert ARDUPILOT.autopilot == mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA
    assert ARDUPILOT.home_item and not PX4.home_item


def test_registry(monkeypatch) -> None:
    """Flavours are found by name; a new one registers; a typo gets a suggestion."""
    assert get_flavour("px4") is PX4
    assert {"px4", "ardupilot"} <= set(flavour_names())
    monkeypatch.setattr(flavours, "_REGISTRY", dict(flavours._REGISTRY))
    custom = register_flavour(replace(PX4, name="px4-test"))
    assert get_flavour("px4-test") is custom
    with pytest.raises(ParameterError, match="did you mean 'px4'"):
        get_flavour("pxx4")
