"""The takeoff climb rate of a simulated vehicle, apart from its climb limit (superseded).

Superseded by the autopilot's own ``ExecutorParams.takeoff_speed`` (NAV_TAKEOFF only), which
:func:`~.params.vehicle_params` sets from the export: :class:`~.fleet_run.SimFleet` no longer
installs this hook. It stays only for code that still looks for it on a vehicle.

Real autopilots climb a mission takeoff at their own rate (PX4's MPC_TKO_SPEED), not at the
largest climb rate the airframe may use on a climbing leg (MPC_Z_VEL_MAX_UP). The export times
the takeoff at ``takeoff.climb_rate_mps`` while some legs climb faster; the simulated vehicle
climbs its NAV_TAKEOFF at its climb limit. :class:`TakeoffRate` bridges the two through the
vehicle's ``step_hooks``: the vehicle starts with its climb limit at the takeoff rate and gets
its full limits back once the mission has moved past the takeoff item.
"""

from __future__ import annotations

from dataclasses import replace

from ..autopilot import Vehicle
from ..autopilot.dynamics import DynamicsParams

__all__ = ["TakeoffRate"]


class TakeoffRate:
    """Step hook: climb limit ``rate`` until the current mission item is past ``takeoff_seq``.

    Parameters
    ----------
    vehicle : Vehicle
        The vehicle (its dynamics are its full limits).
    rate : float
        Takeoff climb rate, m/s.
    takeoff_seq : int
        Sequence number of the mission's NAV_TAKEOFF.
    """

    def __init__(self, vehicle: Vehicle, rate: float, takeoff_seq: int) -> None:
        self.full: DynamicsParams = vehicle.pm.params
        self.takeoff_seq = int(takeoff_seq)
        with vehicle.lock:
            vehicle.pm.params = replace(self.full, max_climb=min(rate, self.full.max_climb))
            vehicle.step_hooks.append(self)

    def __call__(self, vehicle: Vehicle, t: float) -> None:
        """After each physics step: restore the full limits once the takeoff is done."""
        if vehicle.executor.seq > self.takeoff_seq:
            vehicle.pm.params = self.full
            vehicle.step_hooks.remove(self)
