"""Start every vehicle's uploaded mission at one moment, after checking each one is ready.

Timing by speeds (``gcsplan export --sync speeds``) and the separation between UAVs assume that
all missions start at the same t = 0. :func:`start_fleet` runs three phases, each for all
vehicles in parallel, and goes on to the next only if every vehicle passed the last one, so a
fleet starts whole or not at all:

1. **check**: the vehicle's HEARTBEAT; its mission read back and compared with the export's
   (as ``gcsplan upload`` verifies it: an upload made from another export, or none, is refused);
   its position (GLOBAL_POSITION_INT) within ``home_tolerance`` metres (horizontal) of the UAV's
   home in the manifest: mission altitudes are relative to home, and the plan's launch slots
   are a few metres apart, so a vehicle standing elsewhere would fly a shifted mission;
2. **arm**: MAV_CMD_COMPONENT_ARM_DISARM, each acknowledged; if any vehicle refuses, the ones
   already armed are disarmed again and nothing flies;
3. **start**: MAV_CMD_MISSION_START to every vehicle in one burst (PX4 switches to
   AUTO.MISSION, ArduPilot to AUTO), each acknowledged.

The vehicles need to be able to arm (pre-arm checks, mode: ArduCopter arms in GUIDED or
LOITER). Nothing here forces a vehicle past its own safety checks.
"""

from __future__ import annotations

import threading
from collections.abc import Callable, Sequence
from concurrent.futures import ThreadPoolExecutor
from contextlib import ExitStack
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np

from gcsplan.errors import GcsplanError, ParameterError
from gcsplan.geodesy import LocalFrame

from ..clock import Clock, SystemClock
from .command import CommandMachine
from .connection import ConnectionParams, VehicleLink
from .fleet_upload import VehiclePlan, _Connections
from .mav import mavlink
from .signing import SigningParams
from .transfer import MissionClient, TransferParams, run_exchange

__all__ = ["StartOutcome", "StartParams", "start_fleet"]


@dataclass(frozen=True)
class StartParams:
    """How the fleet is checked and started.

    Parameters
    ----------
    transfer : TransferParams
        Protocol timeouts and resends (mission read-back and commands).
    connection : ConnectionParams
        Our MAVLink ids and how long to wait for each vehicle's HEARTBEAT.
    home_tolerance : float
        Largest horizontal distance (m) between a vehicle's position and its UAV's home; a
        value <= 0 skips the check.
    position_timeout : float
        Seconds to wait for a vehicle's GLOBAL_POSITION_INT.
    signing : SigningParams or None
        MAVLink 2 signing of every connection.
    """

    transfer: TransferParams = field(default_factory=TransferParams)
    connection: ConnectionParams = field(default_factory=ConnectionParams)
    home_tolerance: float = 2.0
    position_timeout: float = 5.0
    signing: SigningParams | None = None

    def __post_init__(self) -> None:
        if not self.position_timeout > 0:
            raise ParameterError(
                f"position_timeout: expected seconds > 0, got {self.position_timeout!r}"
            )


@dataclass(frozen=True)
class StartOutcome:
    """What happened to one vehicle; ``phase`` is the last phase it passed or failed in."""

    name: str
    sysid: int
    phase: str  # "check", "arm", "start"
    error: str | None = None
    home_offset: float | None = None

    @property
    def ok(self) -> bool:
        """The mission was started."""
        return self.error is None and self.phase == "start"

    def line(self) -> str:
        """One line for the terminal."""
        head = f"{self.name} sysid {self.sysid}"
        where = "" if self.home_offset is None else f", {self.home_offset:.1f} m from home"
        if self.ok:
            return f"{head}: mission started{where}"
        if self.error is None:
            return f"{head}: ready, not started ({self.phase}: another vehicle failed){where}"
        return f"{head}: FAILED to {self.phase}: {self.error}"


def _position(link: VehicleLink, timeout: float) -> tuple[float, float] | None:
    """The vehicle's next GLOBAL_POSITION_INT as (lat, lon) degrees, or None after ``timeout``
    seconds of the link's clock."""
    link.drain()
    clock = link.clock
    deadline = clock.monotonic() + timeout
    while (left := deadline - clock.monotonic()) > 0:
        msg = link.recv(left)
        if msg is not None and msg.get_type() == "GLOBAL_POSITION_INT":
            return msg.lat * 1e-7, msg.lon * 1e-7
    return None


def _check(
    plan: VehiclePlan, home: tuple[float, float, float], link: VehicleLink, p: StartParams
) -> float | None:
    """Raise GcsplanError unless the vehicle holds the mission and stands at home."""
    transfer = replace(p.transfer, skip_home_item=p.transfer.skip_home_item or plan.skip_home_item)
    diff = MissionClient(link, transfer).holds(plan.mission)
    if diff is not None:
        raise GcsplanError(f"its mission is not this export's ({diff}): run gcsplan upload first")
    if p.home_tolerance <= 0:
        return None
    pos = _position(link, p.position_timeout)
    if pos is None:
        raise GcsplanError(f"no GLOBAL_POSITION_INT within {p.position_timeout:g} s")
    e, n, _ = LocalFrame(*home).to_enu(pos[0], pos[1], home[2])
    offset = float(np.hypot(e, n))
    if offset > p.home_tolerance:
        raise GcsplanError(
            f"it stands {offset:.1f} m from its home in the manifest ({home[0]:.7f}, "
            f"{home[1]:.7f}; tolerance {p.home_tolerance:g} m): move it to its slot"
        )
    return offset


def _command(link: VehicleLink, p: TransferParams, command: int, *params: float) -> None:
    target = (link.target_system, link.target_component)
    run_exchange(CommandMachine(command, params, target, link.name, p.timeout, p.retries), link)


def start_fleet(
    plans: Sequence[VehiclePlan],
    homes: Sequence[tuple[float, float, float]],
    params: StartParams | None = None,
    clock: Clock | None = None,
    say: Callable[[str], None] | None = None,
) -> list[StartOutcome]:
    """Check, arm and start every vehicle's mission together (module docstring).

    Parameters
    ----------
    plans : sequence of VehiclePlan
        One per vehicle: its URL, sysid and the mission it must hold.
    homes : sequence of (lat, lon, alt_amsl)
        Each UAV's home (its launch slot) from the manifest, in the order of ``plans``.
    params : StartParams
    clock : Clock
        Clock of the protocol timeouts (default real time).
    say : callable, optional
        Receives one line per phase as it ends.

    Returns
    -------
    list of StartOutcome
        In the order of ``plans``; never raises for a vehicle's failure.
    """
    p = params or StartParams()
    if len(homes) != len(plans):
        raise ParameterError(f"{len(plans)} vehicles but {len(homes)} homes")
    connections = _Connections(p.connection, clock or SystemClock(), p.signing)
    names = [pl.name for pl in plans]
    outcome: dict[str, StartOutcome] = {}

    def each(fn: Callable[[int], Any]) -> dict[int, BaseException | None]:
        def run(k: int) -> BaseException | None:
            try:
                fn(k)
            except GcsplanError as exc:
                return exc
            return None

        with ThreadPoolExecutor(max_workers=max(1, len(plans))) as pool:
            return dict(enumerate(pool.map(run, range(len(plans)))))

    try:
        with ExitStack() as stack:
            links: dict[int, VehicleLink] = {}
            offsets: dict[int, float | None] = {}
            lock = threading.Lock()

            def check(k: int) -> None:
                opened = connections.link(plans[k])
                with lock:
                    links[k] = stack.enter_context(opened)  # type: ignore[assignment]
                offsets[k] = _check(plans[k], homes[k], links[k], p)

            errors = each(check)
            for k, err in errors.items():
                pl = plans[k]
                outcome[pl.name] = StartOutcome(
                    pl.name, pl.sysid, "check", None if err is None else str(err), offsets.get(k)
                )
            if say is not None:
                say(f"checked {sum(e is None for e in errors.values())} of {len(plans)} vehicles")
            if any(e is not None for e in errors.values()):
                return [outcome[n] for n in names]

            arm = mavlink.MAV_CMD_COMPONENT_ARM_DISARM
            errors = each(lambda k: _command(links[k], p.transfer, arm, 1.0))
            if any(e is not None for e in errors.values()):
                armed = [k for k, e in errors.items() if e is None]
                each(lambda k: _command(links[k], p.transfer, arm, 0.0) if k in armed else None)
                for k, err in errors.items():
                    pl = plans[k]
                    outcome[pl.name] = replace(
                        outcome[pl.name], phase="arm", error=None if err is None else str(err)
                    )
                if say is not None:
                    say(f"arming failed; disarmed the {len(armed)} vehicle(s) that had armed")
                return [outcome[n] for n in names]

            start = mavlink.MAV_CMD_MISSION_START
            errors = each(lambda k: _command(links[k], p.transfer, start, 0.0, 0.0))
            for k, err in errors.items():
                pl = plans[k]
                outcome[pl.name] = replace(
                    outcome[pl.name], phase="start", error=None if err is None else str(err)
                )
            return [outcome[n] for n in names]
    finally:
        connections.close()
