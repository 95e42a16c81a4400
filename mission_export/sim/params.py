"""Parameters of a simulation, and the simulated vehicle each UAV of an export gets."""

from __future__ import annotations

from dataclasses import dataclass, field, replace

from gcsplan.errors import ParameterError

from ..autopilot import VehicleParams
from ..link.connection import ConnectionParams
from ..link.transfer import TransferParams
from .inputs import SimInputs, UavInput

__all__ = ["SimParams", "vehicle_params"]


@dataclass(frozen=True)
class SimParams:
    """How a simulation runs.

    Parameters
    ----------
    speedup : float
        Simulated seconds per real second during the flight (1..200).
    flavour : str or None
        ``"px4"`` or ``"ardupilot"`` vehicles; None flies the flavour the folder was exported
        for (a folder exported for one flavour is refused on the other).
    position_rate : float
        Position telemetry rate, Hz of simulated time.
    vehicle_speed_factor : float
        The vehicles' horizontal speed limit, as a multiple of the plan's cruise speed (> 1, so
        that the speed check sees what the mission commands rather than the airframe's cap).
    timeout : float or None
        Simulated seconds after the start before the run gives up on vehicles that have not
        landed and disarmed; None: the plan's mission time plus 20 % plus 60 s.
    status_interval : float
        Simulated seconds between progress lines while flying (0: none).
    transfer : TransferParams
        Mission protocol timeouts and retries (real seconds).
    connection : ConnectionParams
        Ground station identity and heartbeat (real time).
    trace_interval : float or None
        Record each vehicle's true state every this many simulated seconds (ground truth for
        tests; ``vehicle.trace``); None records none.
    """

    speedup: float = 40.0
    flavour: str | None = None
    position_rate: float = 10.0
    vehicle_speed_factor: float = 1.5
    timeout: float | None = None
    status_interval: float = 60.0
    transfer: TransferParams = field(default_factory=TransferParams)
    connection: ConnectionParams = field(default_factory=ConnectionParams)
    trace_interval: float | None = None

    def __post_init__(self) -> None:
        if not 1.0 <= self.speedup <= 200.0:
            raise ParameterError(f"--speedup: expected 1..200, got {self.speedup!r}")
        if self.flavour is not None and self.flavour not in ("px4", "ardupilot"):
            raise ParameterError(f"--flavour: expected 'px4' or 'ardupilot', got {self.flavour!r}")
        if not 0.5 <= self.position_rate <= 50.0:
            raise ParameterError(f"position_rate: expected 0.5..50 Hz, got {self.position_rate!r}")
        if not self.vehicle_speed_factor >= 1.0:
            raise ParameterError(
                f"vehicle_speed_factor: expected >= 1, got {self.vehicle_speed_factor!r}"
            )
        if self.timeout is not None and not self.timeout > 0:
            raise ParameterError(f"timeout: expected seconds > 0, got {self.timeout!r}")
        if not self.status_interval >= 0:
            raise ParameterError(f"status_interval: expected >= 0 s, got {self.status_interval!r}")


def vehicle_params(inputs: SimInputs, uav: UavInput, params: SimParams) -> VehicleParams:
    """The simulated vehicle of one UAV: its sysid, flavour, home and the export's speed model.

    The acceleration is the speed model's (the vehicle's default where the model assumed
    instant speed changes); NAV_TAKEOFF climbs at the export's ``takeoff.climb_rate_mps`` and
    NAV_LAND descends all the way at its ``landing.descent_rate_mps`` (the autopilot's takeoff
    and landing speeds, PX4's MPC_TKO_SPEED and MPC_LAND_SPEED). The speed limits, horizontal
    and vertical, are ``vehicle_speed_factor`` times the cruise speed: an airframe able to fly
    every leg at the speed its DO_CHANGE_SPEED commands, whatever the leg's slope (the speed
    check then sees what the mission commands, not the airframe's cap).
    """
    flavour = params.flavour or inputs.firmware
    top = params.vehicle_speed_factor * inputs.plan.scenario.cruise_speed
    base = VehicleParams(
        sysid=uav.sysid,
        flavour=flavour,
        home=uav.home,
        position_rate=params.position_rate,
        trace_interval=params.trace_interval,
    ).with_limits(
        climb_rate=uav.climb_rate,
        descent_rate=uav.descent_rate,
        acceleration=inputs.acceleration,
    )
    dynamics = replace(base.dynamics, max_speed=top, max_climb=top, max_descent=top)
    return replace(base, dynamics=dynamics)
