"""Upload and verify missions and fences on a whole fleet, vehicles in parallel.

Each vehicle gets its own worker thread; its operations run one after another (mission, then
fence), so there is only ever one transfer per vehicle, while all vehicles transfer at once.
Vehicles that share a URL (several autopilots behind one router port) share one connection and
are told apart by system id. A failure on one vehicle never stops the others; the outcome says,
per vehicle, whether its mission and fence are verified, unknown (an upload failed part-way) or
untouched (nothing was sent).
"""

from __future__ import annotations

import contextlib
import threading
import time as _time
from collections.abc import Callable, Iterator, Sequence
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field, replace

from gcsplan.errors import GcsplanError, ParameterError

from ..clock import Clock, SystemClock
from ..items import MissionItem, MissionType
from .connection import ConnectionParams, MavConnection, parse_url
from .progress import ProgressDisplay
from .results import MissionUnsupported
from .signing import SigningParams, connection_signing
from .transfer import Link, MissionClient, MissionState, TransferParams, UploadFailed

__all__ = [
    "FleetUploadParams",
    "VehicleOutcome",
    "VehiclePlan",
    "upload_fleet",
]


@dataclass(frozen=True)
class VehiclePlan:
    """What one vehicle must end up holding.

    Parameters
    ----------
    name : str
        UAV id from the fleet manifest (used in every message).
    sysid : int
        The vehicle's MAVLink system id.
    url : str
        Connection URL (``udpout:127.0.0.1:14540``, ...).
    mission : sequence of MissionItem
        Mission items, ``seq`` 0..n-1, mission_type 0.
    fence : sequence of MissionItem
        Fence items (mission_type 1); an empty fence clears the vehicle's fence.
    rally : sequence of MissionItem
        Rally points (mission_type 2), uploaded only when there are some (PX4 has none).
    skip_home_item : bool
        Item 0 of the mission is an ArduPilot home; the read-back does not compare it.
    """

    name: str
    sysid: int
    url: str
    mission: tuple[MissionItem, ...]
    fence: tuple[MissionItem, ...] = ()
    rally: tuple[MissionItem, ...] = ()
    skip_home_item: bool = False

    @property
    def label(self) -> str:
        """How messages name this vehicle."""
        return f"{self.name} (sysid {self.sysid} at {parse_url(self.url).url})"


@dataclass(frozen=True)
class FleetUploadParams:
    """Parameters of a fleet upload.

    Parameters
    ----------
    transfer : TransferParams
        Timeouts, retries and verification of each transfer.
    connection : ConnectionParams
        Our ids, heartbeats and the heartbeat timeout.
    max_parallel : int
        Largest number of vehicles served at once.
    with_fence : bool
        Also upload (and verify) each vehicle's fence.
    signing : SigningParams, optional
        MAVLink 2 signing on every connection (each connection gets its own link id).
    """

    transfer: TransferParams = field(default_factory=TransferParams)
    connection: ConnectionParams = field(default_factory=ConnectionParams)
    max_parallel: int = 32
    with_fence: bool = True
    signing: SigningParams | None = None

    def __post_init__(self) -> None:
        if self.max_parallel < 1:
            raise ParameterError(f"max_parallel must be >= 1, got {self.max_parallel}")


@dataclass(frozen=True)
class VehicleOutcome:
    """What happened to one vehicle."""

    name: str
    sysid: int
    url: str
    mission: MissionState
    fence: MissionState
    mission_count: int
    fence_count: int
    seconds: float
    error: str | None = None
    notes: tuple[str, ...] = ()

    @property
    def ok(self) -> bool:
        """Mission verified, and fence verified unless it was not asked for."""
        return self.error is None and self.mission is MissionState.VERIFIED

    def line(self) -> str:
        """One line for the terminal: ``uav1 sysid 1: verified (mission 120, fence 8) in 1.2 s``."""
        head = f"{self.name} sysid {self.sysid}"
        if self.ok:
            fence = f", fence {self.fence_count}" if self.fence is MissionState.VERIFIED else ""
            return f"{head}: verified (mission {self.mission_count}{fence}) in {self.seconds:.1f} s"
        return (
            f"{head}: FAILED: {self.error} [mission {self.mission.value}, fence {self.fence.value}]"
        )


#: Opens the link to one vehicle: ``open_link(plan) -> context manager of Link``.
LinkOpener = Callable[[VehiclePlan], contextlib.AbstractContextManager[Link]]


class _Connections:
    """One MavConnection per distinct URL, opened on first use, closed together."""

    def __init__(
        self, params: ConnectionParams, clock: Clock, signing: SigningParams | None = None
    ) -> None:
        self.params, self.clock, self.signing = params, clock, signing
        self._open: dict[str, MavConnection] = {}
        self._lock = threading.Lock()

    def get(self, url: str) -> MavConnection:
        key = parse_url(url).url
        with self._lock:
            if key not in self._open:
                # One link id per connection: the vehicle tracks signing timestamps per
                # (sysid, compid, link id), so two connections must not share one.
                hook = (
                    None
                    if self.signing is None
                    else connection_signing(self.signing.with_link_id(len(self._open) + 1))
                )
                self._open[key] = MavConnection(key, self.params, self.clock, signing=hook)
            return self._open[key]

    @contextlib.contextmanager
    def link(self, plan: VehiclePlan) -> Iterator[Link]:
        conn = self.get(plan.url)
        info = conn.wait_vehicle(plan.sysid)
        link = conn.vehicle(plan.sysid, info.compid, plan.label)
        try:
            yield link
        finally:
            link.close()

    def close(self) -> None:
        with self._lock:
            for conn in self._open.values():
                conn.close()
            self._open.clear()


def _check_plans(plans: Sequence[VehiclePlan]) -> None:
    seen: dict[tuple[str, int], str] = {}
    names: set[str] = set()
    for p in plans:
        if p.name in names:
            raise ParameterError(f"vehicle {p.name!r} appears twice")
        names.add(p.name)
        key = (parse_url(p.url).url, p.sysid)
        if key in seen:
            raise ParameterError(
                f"{p.name} and {seen[key]} both use sysid {p.sysid} on {key[0]}: "
                "one vehicle cannot take two missions"
            )
        seen[key] = p.name


def _signing_hint(link: Link, sysid: int) -> str:
    """:meth:`MavConnection.signing_hint` of the link's connection ("" for other links)."""
    conn = getattr(link, "connection", None)
    return conn.signing_hint(sysid) if isinstance(conn, MavConnection) else ""


def _serve(
    plan: VehiclePlan,
    params: FleetUploadParams,
    opener: LinkOpener,
    display: ProgressDisplay | None,
) -> VehicleOutcome:
    t0 = _time.perf_counter()
    mission_state = fence_state = MissionState.UNTOUCHED
    notes: list[str] = []

    def progress(phase: str, done: int, total: int) -> None:
        if display is not None:
            display.update(plan.name, phase, done, total)

    def outcome(error: str | None = None) -> VehicleOutcome:
        progress("done" if error is None else "FAILED", 0, 0)
        return VehicleOutcome(
            plan.name,
            plan.sysid,
            plan.url,
            mission_state,
            fence_state,
            len(plan.mission),
            len(plan.fence),
            _time.perf_counter() - t0,
            error,
            tuple(notes),
        )

    progress("waiting for heartbeat", 0, 0)
    try:
        with opener(plan) as link:
            transfer = params.transfer
            if plan.skip_home_item and not transfer.skip_home_item:
                transfer = replace(transfer, skip_home_item=True)
            client = MissionClient(link, transfer)
            try:
                done = client.upload_verified(plan.mission, MissionType.MISSION, progress)
                mission_state = MissionState.VERIFIED
                notes.extend(done.notes)
            except UploadFailed as exc:
                mission_state = MissionState.UNKNOWN
                return outcome(str(exc) + _signing_hint(link, plan.sysid))
            if not params.with_fence:
                return outcome()
            try:
                done = client.upload_verified(plan.fence, MissionType.FENCE, progress)
                fence_state = MissionState.VERIFIED
                notes.extend(done.notes)
            except UploadFailed as exc:
                if isinstance(exc.cause, MissionUnsupported) and not plan.fence:
                    notes.append("the vehicle has no fence support, and there is no fence to send")
                    return outcome()
                fence_state = MissionState.UNKNOWN
                return outcome(str(exc) + _signing_hint(link, plan.sysid))
            if plan.rally:
                try:
                    client.upload_verified(plan.rally, MissionType.RALLY, progress)
                    notes.append(f"{len(plan.rally)} rally points verified")
                except UploadFailed as exc:
                    return outcome(str(exc))
            return outcome()
    except GcsplanError as exc:  # no heartbeat, cannot open the URL, ...
        return outcome(str(exc))


def upload_fleet(
    plans: Sequence[VehiclePlan],
    params: FleetUploadParams | None = None,
    clock: Clock | None = None,
    display: ProgressDisplay | None = None,
    open_link: LinkOpener | None = None,
) -> list[VehicleOutcome]:
    """Upload and verify every vehicle's mission (and fence), in parallel.

    Parameters
    ----------
    plans : sequence of VehiclePlan
        One per vehicle; names unique, (url, sysid) unique.
    params : FleetUploadParams
        Transfer, connection and parallelism parameters.
    clock : Clock
        Clock of all timeouts (default real time).
    display : ProgressDisplay, optional
        Where per-vehicle progress goes.
    open_link : callable, optional
        Replaces the MAVLink connections (tests use in-memory vehicles).

    Returns
    -------
    list of VehicleOutcome
        In the order of ``plans``; never raises for a vehicle's failure.
    """
    params = params or FleetUploadParams()
    _check_plans(plans)
    connections = _Connections(params.connection, clock or SystemClock(), params.signing)
    opener = open_link or connections.link
    try:
        workers = max(1, min(params.max_parallel, len(plans)))
        with ThreadPoolExecutor(max_workers=workers, thread_name_prefix="upload") as pool:
            futures = [pool.submit(_serve, p, params, opener, display) for p in plans]
            results = [f.result() for f in futures]
    finally:
        connections.close()
        if display is not None:
            display.close()
    return results
