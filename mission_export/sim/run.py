"""One whole simulation: export folder in, flown tracks and the check out.

::

    result = simulate("out/", params=SimParams(speedup=40))
    print(format_check(result.check))
    result.passed

:func:`simulate` reads the folder and its plan (:func:`~.inputs.load_inputs`), starts the
simulated fleet (:class:`~.fleet_run.SimFleet`), flies it in the requested mode
(:mod:`.modes`), and checks the telemetry against the plan (:func:`~.check.check_flight`).
"""

from __future__ import annotations

import os
import sys
import time as _time
from collections.abc import Mapping
from dataclasses import dataclass
from typing import TextIO

from .check import CheckParams, FlightCheck, check_flight
from .fleet_run import SimFleet, SimParams
from .inputs import SimInputs, load_inputs
from .modes import get_mode
from .telemetry import Track

__all__ = ["SimulationResult", "simulate"]


@dataclass(frozen=True)
class SimulationResult:
    """What a simulation gives: the inputs, the flown tracks, the check, and the timings.

    ``not_done`` lists the UAVs that had not landed and disarmed when the run ended;
    ``events`` holds each vehicle's ground-truth event log ``(t, kind, value)`` (simulated
    seconds since its boot), for tests; ``wall_seconds`` the real time of the run.
    """

    inputs: SimInputs
    mode: str
    tracks: Mapping[int, Track]
    check: FlightCheck
    not_done: tuple[int, ...]
    events: Mapping[int, tuple[tuple[float, str, object], ...]]
    start_utc: float
    wall_seconds: float

    @property
    def passed(self) -> bool:
        """Every check passed."""
        return self.check.passed


def simulate(
    folder: str | os.PathLike[str],
    plan: str | os.PathLike[str] | None = None,
    params: SimParams | None = None,
    check: CheckParams | None = None,
    mode: str = "mission",
    out: TextIO | None = sys.stdout,
) -> SimulationResult:
    """Fly an export folder on simulated vehicles and check the flight.

    Parameters
    ----------
    folder : path
        Export folder (``gcsplan export ... --out folder``).
    plan : path, optional
        The plan JSON it was exported from (default ``folder/plan.json``).
    params : SimParams
        Speedup, flavour, telemetry rate, timeouts.
    check : CheckParams
        Tolerances of the check.
    mode : str
        Flight mode (:data:`~.modes.MODES`).
    out : text stream or None
        Where progress lines go.

    Raises
    ------
    FormatError
        The folder or plan is missing, malformed or mismatched.
    LinkError
        An upload, arming or start failed (the check cannot run).
    """
    fly = get_mode(mode)
    inputs = load_inputs(folder, plan)
    t0 = _time.perf_counter()
    with SimFleet(inputs, params, out) as sim:
        not_done = fly(sim)
        tracks = sim.tracks()
        assert sim.start_utc is not None
        events = {}
        for u in inputs.uavs:
            v = sim.vehicle(u.id)
            with v.lock:
                events[u.id] = tuple(v.events)
        start = sim.start_utc
    wall = _time.perf_counter() - t0
    disarmed = {u.id: u.id not in not_done for u in inputs.uavs}
    result = check_flight(inputs.plan, tracks, disarmed, check)
    return SimulationResult(inputs, mode, tracks, result, tuple(not_done), events, start, wall)
