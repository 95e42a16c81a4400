"""Parameters of one simulated vehicle, and the endpoint syntax of its UDP socket."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from gcsplan.errors import ParameterError

from ..link.lossy import LossParams
from ..link.signing import SigningParams
from .dynamics import DynamicsParams
from .executor import ExecutorParams
from .flavours import get_flavour
from .mission_store import STORAGE_BEHAVIOURS, StoreParams
from .offboard import OffboardParams

__all__ = ["DEFAULT_HOME", "VehicleParams", "parse_endpoint"]

#: Default home: Senate Square, Helsinki (degrees, degrees, metres AMSL).
DEFAULT_HOME = (60.16952, 24.95253, 15.0)


@dataclass(frozen=True)
class VehicleParams:
    """Everything that makes one simulated vehicle.

    Parameters
    ----------
    sysid, compid : int
        MAVLink system and component id (1..255).
    flavour : str
        Registered flavour name (``"px4"``, ``"ardupilot"``).
    home : tuple[float, float, float]
        Home and start position: latitude, longitude (degrees), altitude (metres AMSL, the
        ground). The local ENU frame and LOCAL_POSITION_NED are relative to it.
    storage : str or None
        ``"atomic"`` or ``"in-place"``; None keeps the flavour's.
    store : StoreParams or None
        Full mission-protocol behaviour; None uses the flavour's (with ``storage`` applied).
    dynamics, executor : DynamicsParams, ExecutorParams
        Flight model and mission flying.
    position_rate : float
        GLOBAL_POSITION_INT and LOCAL_POSITION_NED rate, Hz of simulated time.
    status_rate : float
        SYS_STATUS, EXTENDED_SYS_STATE, GPS_RAW_INT, SYSTEM_TIME and MISSION_CURRENT rate, Hz.
    home_rate : float
        HOME_POSITION rate, Hz.
    takeoff_altitude : float
        Height above home (m) of a takeoff command without an altitude (PX4 MIS_TAKEOFF_ALT).
    disarm_after_land : float or None
        Seconds on the ground after a landing before the vehicle disarms itself (None: never).
    preflight_disarm : float or None
        Seconds armed on the ground without taking off before disarming (PX4 COM_DISARM_PRFLT,
        10 s on a real vehicle); None (default) disables it.
    uplink_loss, downlink_loss : LossParams or None
        Lossy link around the vehicle's socket: ground to vehicle, vehicle to ground.
    seed : int
        Seed of the lossy link.
    trace_interval : float or None
        Record the true state every this many simulated seconds (None: no trace).
    endurance : float
        Battery endurance in flight, seconds (SYS_STATUS battery_remaining).
    offboard : OffboardParams
        Offboard setpoint following and its loss failsafe (:mod:`.offboard`).
    signing : SigningParams or None
        MAVLink 2 signing: with a key the vehicle signs what it sends and refuses every
        message that is not signed with it (:mod:`mission_export.link.signing`).
    """

    sysid: int = 1
    compid: int = 1
    flavour: str = "px4"
    home: tuple[float, float, float] = DEFAULT_HOME
    storage: str | None = None
    store: StoreParams | None = None
    dynamics: DynamicsParams = field(default_factory=DynamicsParams)
    executor: ExecutorParams = field(default_factory=ExecutorParams)
    position_rate: float = 10.0
    status_rate: float = 1.0
    home_rate: float = 0.5
    takeoff_altitude: float = 2.5
    disarm_after_land: float | None = 2.0
    preflight_disarm: float | None = None
    uplink_loss: LossParams | None = None
    downlink_loss: LossParams | None = None
    seed: int = 0
    trace_interval: float | None = None
    endurance: float = 1800.0
    offboard: OffboardParams = field(default_factory=OffboardParams)
    signing: SigningParams | None = None

    def __post_init__(self) -> None:
        for name in ("sysid", "compid"):
            value = getattr(self, name)
            if not isinstance(value, int) or not 1 <= value <= 255:
                raise ParameterError(f"vehicle {name}: expected 1..255, got {value!r}")
        get_flavour(self.flavour)
        if self.storage is not None and self.storage not in STORAGE_BEHAVIOURS:
            listed = ", ".join(repr(s) for s in STORAGE_BEHAVIOURS)
            raise ParameterError(f"vehicle storage: expected one of {listed}, got {self.storage!r}")
        lat, lon, alt = self.home
        if not (-90 <= lat <= 90 and -180 <= lon <= 180 and math.isfinite(alt)):
            raise ParameterError(f"vehicle {self.sysid} home: {self.home!r} is not lat, lon, alt")
        for name in ("position_rate", "status_rate", "home_rate", "takeoff_altitude", "endurance"):
            if not getattr(self, name) > 0:
                raise ParameterError(f"vehicle {name}: expected > 0, got {getattr(self, name)!r}")
        for name in ("disarm_after_land", "preflight_disarm", "trace_interval"):
            value = getattr(self, name)
            if value is not None and not value >= 0:
                raise ParameterError(
                    f"vehicle {name}: expected seconds >= 0 or None, got {value!r}"
                )

    def with_limits(
        self,
        *,
        max_speed: float | None = None,
        climb_rate: float | None = None,
        descent_rate: float | None = None,
        acceleration: float | None = None,
    ) -> VehicleParams:
        """A copy that flies an exported mission's speed model.

        ``climb_rate`` becomes the takeoff climb rate (``executor.takeoff_speed``, PX4's
        MPC_TKO_SPEED) and ``descent_rate`` the whole landing descent (``executor.land_speed``
        from any height, PX4's MPC_LAND_SPEED): NAV_TAKEOFF and NAV_LAND only, every other leg
        keeps the climb and descent limits. ``acceleration`` becomes both acceleration limits,
        ``max_speed`` the horizontal limit; None keeps a value. (The manifest's
        ``takeoff.climb_rate_mps``, ``landing.descent_rate_mps`` and
        ``speed_model.acceleration_mps2``.)
        """
        from dataclasses import replace

        dyn, ex = self.dynamics, self.executor
        if max_speed is not None:
            dyn = replace(dyn, max_speed=max_speed)
        if climb_rate is not None:
            ex = replace(ex, takeoff_speed=climb_rate)
        if acceleration is not None:
            dyn = replace(dyn, max_accel=acceleration, max_accel_z=acceleration)
        if descent_rate is not None:
            ex = replace(ex, land_speed=descent_rate, land_slow_altitude=math.inf)
        return replace(self, dynamics=dyn, executor=ex)

    def store_params(self) -> StoreParams:
        """The mission-protocol behaviour this vehicle uses."""
        from dataclasses import replace

        base = self.store or get_flavour(self.flavour).store
        return base if self.storage is None else replace(base, storage=self.storage)


def parse_endpoint(url: str) -> tuple[str, str, int]:
    """Split ``udpin:HOST:PORT`` / ``udpout:HOST:PORT`` (``udp:`` = ``udpin:``).

    >>> parse_endpoint("udpin:127.0.0.1:14540")
    ('udpin', '127.0.0.1', 14540)
    """
    kind, _, rest = url.partition(":")
    host, _, port = rest.rpartition(":")
    kind = {"udp": "udpin"}.get(kind, kind)
    if kind not in ("udpin", "udpout") or not host or not port.isdigit() or int(port) > 65535:
        raise ParameterError(f"endpoint {url!r}: expected udpin:HOST:PORT or udpout:HOST:PORT")
    if kind == "udpout" and int(port) == 0:
        raise ParameterError(f"endpoint {url!r}: udpout needs the ground station's port")
    return kind, host, int(port)
