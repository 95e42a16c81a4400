"""MAV_MISSION_RESULT codes to typed errors, and the wording of link errors."""

from __future__ import annotations

import pytest

from gcsplan.errors import GcsplanError, LinkError
from mission_export.link import results as r
from mission_export.link.mav import mavlink

EXPECTED_CLASS = {
    "ERROR": r.MissionGenericError,
    "UNSUPPORTED_FRAME": r.MissionUnsupportedFrame,
    "UNSUPPORTED": r.MissionUnsupported,
    "NO_SPACE": r.MissionNoSpace,
    "INVALID": r.MissionInvalid,
    "INVALID_PARAM1": r.MissionInvalidParam,
    "INVALID_PARAM2": r.MissionInvalidParam,
    "INVALID_PARAM3": r.MissionInvalidParam,
    "INVALID_PARAM4": r.MissionInvalidParam,
    "INVALID_PARAM5_X": r.MissionInvalidParam,
    "INVALID_PARAM6_Y": r.MissionInvalidParam,
    "INVALID_PARAM7": r.MissionInvalidParam,
    "INVALID_SEQUENCE": r.MissionInvalidSequence,
    "DENIED": r.MissionDenied,
    "OPERATION_CANCELLED": r.MissionCancelled,
}


def test_enum_matches_the_dialect():
    """Our MAV_MISSION_RESULT values are pymavlink's common dialect values, all of them."""
    dialect = {
        name.removeprefix("MAV_MISSION_"): getattr(mavlink, name)
        for name in dir(mavlink)
        if name.startswith("MAV_MISSION_")
        and not name.startswith("MAV_MISSION_TYPE")
        and not name.endswith("ENUM_END")
        and isinstance(getattr(mavlink, name), int)
    }
    assert {c.name: int(c) for c in r.MavMissionResult} == dialect


@pytest.mark.parametrize("name", sorted(EXPECTED_CLASS))
def test_each_code_has_its_class_and_text(name):
    """Every refusal code maps to its class; the message names vehicle, operation and code."""
    code = getattr(mavlink, f"MAV_MISSION_{name}")
    err = r.mission_result_error("uav 2 (sysid 2 at udpout:127.0.0.1:9)", "fence upload", code)
    assert type(err) is EXPECTED_CLASS[name]
    assert isinstance(err, LinkError) and isinstance(err, GcsplanError)
    text = str(err)
    assert text.startswith("uav 2 (sysid 2 at udpout:127.0.0.1:9): fence upload refused:")
    assert f"MAV_MISSION_{name} (" in text and r.RESULT_TEXT[code] in text
    assert "\n" not in text
    assert (err.vehicle, err.operation, err.result) == (
        "uav 2 (sysid 2 at udpout:127.0.0.1:9)",
        "fence upload",
        code,
    )


def test_invalid_param_says_which_param():
    """INVALID_PARAM1..7 report the parameter number 1..7."""
    params = [r.mission_result_error("v", "op", code).param for code in range(6, 13)]
    assert params == list(range(1, 8))


def test_unknown_code_and_accepted():
    """An unknown code is a plain MissionResultError naming the code; ACCEPTED is not an error."""
    err = r.mission_result_error("v", "mission upload", 99)
    assert type(err) is r.MissionResultError and "code 99" in str(err)
    with pytest.raises(ValueError):
        r.mission_result_error("v", "mission upload", 0)


def test_timeout_and_heartbeat_wording():
    """Timeouts name vehicle, operation, awaited message, attempts; heartbeat timeouts the URL."""
    t = r.TransferTimeout("uav 1", "mission download", "MISSION_COUNT", 6)
    assert str(t) == "uav 1: mission download timed out: no MISSION_COUNT after 6 attempts"
    h = r.HeartbeatTimeout("udpin:127.0.0.1:14550", 5.0, sysid=3)
    assert "udpin:127.0.0.1:14550" in str(h) and "sysid 3" in str(h) and "5 s" in str(h)


def test_mission_type_names():
    """Mission types read as words in messages."""
    assert [r.mission_type_name(t) for t in (0, 1, 2, 255, 7)] == [
        "mission",
        "fence",
        "rally",
        "all",
        "mission type 7",
    ]
