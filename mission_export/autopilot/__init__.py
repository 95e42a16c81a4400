"""Simulated autopilots: MAVLink 2 vehicles on UDP that accept and fly what gcsplan exports.

- :class:`Vehicle` (:mod:`.vehicle`): one simulated multicopter on a UDP socket;
- :class:`VehicleRunner` (:mod:`.runner`): one thread serving any number of vehicles;
- :class:`Fleet` (:mod:`.fleet`): N vehicles on one shared scaled clock;
- :mod:`.flavours` (PX4 / ArduPilot mode numbering), :mod:`.mission_store` (vehicle side of the
  mission protocol), :mod:`.executor` (AUTO mission flying), :mod:`.dynamics` (point mass).
"""

from .flavours import FlightMode, get_flavour
from .fleet import Fleet
from .params import VehicleParams
from .runner import VehicleRunner
from .vehicle import Vehicle

__all__ = ["Fleet", "FlightMode", "Vehicle", "VehicleParams", "VehicleRunner", "get_flavour"]
