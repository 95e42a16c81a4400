"""Flight modes of ``gcsplan simulate``: how the fleet is made to fly its plan.

Each mode is a function ``fly(sim: SimFleet) -> list[int]`` that brings the vehicles of a
:class:`~.fleet_run.SimFleet` from the ground through the mission, marks mission time 0 with
:meth:`~.fleet_run.SimFleet.mark_start` and returns the UAVs that did not land and disarm in
time (:meth:`~.fleet_run.SimFleet.wait_until_landed`). The table maps a mode name to the
``module:function`` that implements it, imported only when that mode runs, so this module is
light enough for the command line's argument declarations.

A new mode is one entry here and one module, e.g.
``"offboard": "mission_export.sim.offboard_flight:fly_offboard"``.
"""

from __future__ import annotations

import importlib
from collections.abc import Callable
from typing import TYPE_CHECKING

from gcsplan.errors import check_option

if TYPE_CHECKING:  # pragma: no cover
    from .fleet_run import SimFleet

__all__ = ["MODES", "get_mode"]

#: Mode name -> "module:function".
MODES: dict[str, str] = {
    "mission": "mission_export.sim.mission_flight:fly_missions",
    "offboard": "mission_export.sim.offboard_flight:fly_offboard",
}


def get_mode(name: str) -> Callable[[SimFleet], list[int]]:
    """The flight function of mode ``name``; ParameterError listing the modes if unknown."""
    check_option("--mode", name, MODES)
    module, _, func = MODES[name].partition(":")
    fly: Callable[[SimFleet], list[int]] = getattr(importlib.import_module(module), func)
    return fly
