"""Fly an exported fleet mission on simulated vehicles over real UDP links, and check it.

- :func:`simulate` (:mod:`.run`): the whole thing, export folder in, :class:`SimulationResult`
  out;
- :class:`SimFleet` / :class:`SimParams` (:mod:`.fleet_run`): one simulated vehicle per UAV at
  its home on one clock, ground links, telemetry capture, fleet-wide commands;
- :mod:`.modes`: how the fleet is flown (``mission``: upload, arm, start together);
- :func:`check_flight` / :class:`CheckParams` (:mod:`.check`) and :func:`format_check`
  (:mod:`.table`): the measured zone entries and exits, targets, clearance, speeds, landings.

Names are imported on first use, so that ``import mission_export.sim.modes`` (the command
line's argument declarations) stays light.
"""

from __future__ import annotations

import importlib
from typing import Any

__all__ = [
    "CheckParams",
    "FlightCheck",
    "SimFleet",
    "SimParams",
    "SimulationResult",
    "check_flight",
    "format_check",
    "load_inputs",
    "simulate",
]

_WHERE = {
    "CheckParams": ".check",
    "FlightCheck": ".check",
    "check_flight": ".check",
    "SimFleet": ".fleet_run",
    "SimParams": ".params",
    "SimulationResult": ".run",
    "simulate": ".run",
    "format_check": ".table",
    "load_inputs": ".inputs",
}


def __getattr__(name: str) -> Any:
    if name not in _WHERE:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    return getattr(importlib.import_module(_WHERE[name], __name__), name)
