"""Vehicle parameters and endpoint syntax: validation tables and derived values."""

from __future__ import annotations

import math

import pytest

from gcsplan.errors import ParameterError
from mission_export.autopilot.params import VehicleParams, parse_endpoint


@pytest.mark.parametrize(
    ("kwargs", "pattern"),
    [
        ({"sysid": 0}, "sysid"),
        ({"sysid": 256}, "sysid"),
        ({"flavour": "inav"}, "flavour"),
        ({"storage": "lazy"}, "storage"),
        ({"home": (95.0, 0.0, 0.0)}, "home"),
        ({"position_rate": 0}, "position_rate"),
        ({"disarm_after_land": -1}, "disarm_after_land"),
    ],
)
def test_vehicle_params_validation(kwargs, pattern) -> None:
    """VehicleParams refuses bad values with a message naming the field."""
    with pytest.raises(ParameterError, match=pattern):
        VehicleParams(**kwargs)


def test_storage_override_and_flavour_default() -> None:
    """The flavour gives the storage behaviour unless ``storage`` overrides it."""
    assert VehicleParams(flavour="ardupilot").store_params().storage == "in-place"
    assert VehicleParams(flavour="ardupilot", storage="atomic").store_params().storage == "atomic"
    assert VehicleParams().store_params().storage == "atomic"


def test_with_limits_matches_a_speed_model() -> None:
    """with_limits sets speed and acceleration limits, the takeoff rate and a one-rate
    landing, and leaves the climb and descent limits of other legs alone."""
    p = VehicleParams().with_limits(max_speed=9, climb_rate=1.5, descent_rate=0.8, acceleration=2)
    d, base = p.dynamics, VehicleParams().dynamics
    assert (d.max_speed, d.max_accel, d.max_accel_z) == (9, 2, 2)
    assert (d.max_climb, d.max_descent) == (base.max_climb, base.max_descent)
    assert p.executor.takeoff_speed == 1.5
    assert p.executor.land_speed == 0.8 and p.executor.land_slow_altitude == math.inf
    assert VehicleParams().with_limits().dynamics == VehicleParams().dynamics


@pytest.mark.parametrize(
    ("url", "expected"),
    [
        ("udpin:127.0.0.1:14540", ("udpin", "127.0.0.1", 14540)),
        ("udp:0.0.0.0:0", ("udpin", "0.0.0.0", 0)),
        ("udpout:127.0.0.1:14550", ("udpout", "127.0.0.1", 14550)),
    ],
)
def test_parse_endpoint(url, expected) -> None:
    """Endpoint URLs split into kind, host and port."""
    assert parse_endpoint(url) == expected


@pytest.mark.parametrize(
    "url", ["tcp:1.2.3.4:5", "udpin:127.0.0.1", "udpin::99", "udpout:h:0", "udpin:h:70000"]
)
def test_parse_endpoint_errors(url) -> None:
    """Malformed endpoints raise a ParameterError quoting the URL."""
    with pytest.raises(ParameterError, match="endpoint"):
        parse_endpoint(url)
