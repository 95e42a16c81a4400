"""Ground-side state of one streamed vehicle: what it says (heartbeat, mode, text, position),
what we stream to it, and the commands that engage or stop it.

The mode numbers are the autopilots' own, written here from their documentation (not shared with
the simulated vehicle, so tests against it check two independent tables):

- PX4 (MAV_AUTOPILOT_PX4): ``custom_mode`` = main mode << 16 | sub mode << 24; OFFBOARD is main
  mode 6, HOLD is AUTO (4) / LOITER (3), LAND is AUTO (4) / LAND (6). MAV_CMD_DO_SET_MODE takes
  main and sub mode in param2 and param3.
- ArduPilot Copter: ``custom_mode`` is the mode number; it takes setpoints in GUIDED (4), holds
  in LOITER (5) and lands in LAND (9). MAV_CMD_DO_SET_MODE takes the number in param2. Armed in
  GUIDED on the ground it follows no setpoint until a MAV_CMD_NAV_TAKEOFF (param7: metres above
  home) has lifted it off; from then on the setpoints replace the takeoff's target.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from enum import Enum
from typing import Any

import numpy as np

from ..clock import Clock
from .command import RESULT_TEXT, CommandMachine
from .connection import MavConnection, VehicleInfo
from .mav import mavlink
from .offboard_source import SetpointTrack
from .results import CommandError
from .transfer import run_exchange

__all__ = ["GroundFlavour", "Phase", "VehicleSession", "ground_flavour"]

M = mavlink
_CUSTOM = float(M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED)
_BLOCK = 256  # setpoint rows evaluated at once


@dataclass(frozen=True)
class GroundFlavour:
    """How a ground station names and commands one autopilot's modes."""

    name: str
    offboard: tuple[float, float]
    hold: tuple[float, float]
    land: tuple[float, float]
    names: dict[int, str]
    px4_encoding: bool
    takeoff_first: bool = False
    """Whether setpoints lift the vehicle off the ground only after a MAV_CMD_NAV_TAKEOFF
    (ArduCopter in GUIDED)."""

    def mode_of(self, custom_mode: int) -> tuple[float, float]:
        """(param2, param3) of DO_SET_MODE that a ``custom_mode`` corresponds to."""
        if self.px4_encoding:
            main = (int(custom_mode) >> 16) & 0xFF
            sub = (int(custom_mode) >> 24) & 0xFF
            return float(main), float(sub if main == 4 else 0)
        return float(int(custom_mode)), 0.0

    def mode_name(self, custom_mode: int) -> str:
        """Readable name of a ``custom_mode``."""
        key = self._key(self.mode_of(custom_mode))
        return self.names.get(key, f"mode {int(custom_mode)}")

    @staticmethod
    def _key(mode: tuple[float, float]) -> int:
        return int(mode[0]) << 8 | int(mode[1])

    def is_offboard(self, custom_mode: int) -> bool:
        """Whether a ``custom_mode`` is the one that follows setpoints."""
        return self.mode_of(custom_mode) == self.offboard


def _names(table: dict[tuple[int, int], str]) -> dict[int, str]:
    return {main << 8 | sub: name for (main, sub), name in table.items()}


PX4_GROUND = GroundFlavour(
    "px4",
    offboard=(6.0, 0.0),
    hold=(4.0, 3.0),
    land=(4.0, 6.0),
    names=_names(
        {
            (1, 0): "MANUAL",
            (2, 0): "ALTCTL",
            (3, 0): "POSCTL",
            (4, 1): "AUTO.READY",
            (4, 2): "TAKEOFF",
            (4, 3): "HOLD",
            (4, 4): "MISSION",
            (4, 5): "RTL",
            (4, 6): "LAND",
            (6, 0): "OFFBOARD",
        }
    ),
    px4_encoding=True,
)
ARDUPILOT_GROUND = GroundFlavour(
    "ardupilot",
    offboard=(4.0, 0.0),
    hold=(5.0, 0.0),
    land=(9.0, 0.0),
    names=_names(
        {(0, 0): "STABILIZE", (2, 0): "ALT_HOLD", (3, 0): "AUTO", (4, 0): "GUIDED"}
        | {(5, 0): "LOITER", (6, 0): "RTL", (9, 0): "LAND", (16, 0): "POSHOLD", (17, 0): "BRAKE"}
    ),
    px4_encoding=False,
    takeoff_first=True,
)


def ground_flavour(autopilot: int) -> GroundFlavour:
    """The mode table for a HEARTBEAT's MAV_AUTOPILOT (ArduPilot, else PX4's)."""
    return ARDUPILOT_GROUND if autopilot == M.MAV_AUTOPILOT_ARDUPILOTMEGA else PX4_GROUND


class Phase(Enum):
    """Where a streamed vehicle is."""

    STREAMING = "streaming"
    """Setpoints flowing, not engaged yet."""
    ENGAGING = "engaging"
    FLYING = "flying"
    HOLDING = "holding"
    ENDING = "ending"
    DONE = "done"
    FAILED = "failed"


@dataclass
class Telemetry:
    """The latest of what the vehicle reported (clock seconds of reception)."""

    heartbeat_at: float
    custom_mode: int = 0
    armed: bool = False
    position: tuple[float, float, float] | None = None  # NED m about home
    position_at: float | None = None
    texts: list[tuple[float, int, str]] = field(default_factory=list)


class VehicleSession:
    """One vehicle being streamed to.

    Attributes
    ----------
    track : SetpointTrack
        What it flies.
    phase : Phase
        Where it is.
    streaming : bool
        Whether each tick sends it a setpoint.
    hold_row : numpy array or None
        A constant setpoint sent instead of the track (a hold when the mode switch failed).
    lost : str or None
        Why the vehicle was declared lost (no heartbeat, left offboard), once it was.
    events : list of (clock seconds, text)
        What happened, for the report (kept by the streamer).
    """

    def __init__(
        self,
        track: SetpointTrack,
        connection: MavConnection,
        info: VehicleInfo,
        url: str,
        clock: Clock | None = None,
    ) -> None:
        self.track = track
        self.connection = connection
        self.info = info
        self.url = url
        self.label = f"{track.name} (sysid {track.sysid} at {url})"
        self.flavour = ground_flavour(info.autopilot)
        self.clock = clock or connection.clock  # the fleet clock: heartbeat ages
        self.monitor = connection.vehicle(track.sysid, info.compid, self.label)
        self.telemetry = Telemetry(heartbeat_at=self.clock.monotonic())
        self.phase = Phase.STREAMING
        self.streaming = True
        self.hold_row: np.ndarray | None = None
        self.lost: str | None = None
        self.events: list[tuple[float, str]] = []
        self.sent = 0
        self.engaged_at: float | None = None
        """Clock time the vehicle acknowledged arming in offboard."""
        self.seen_offboard = False
        """Whether a heartbeat since engaging said offboard and armed."""
        self.reported = False
        self.end_action = "land"
        self.takeoff_sent = False
        """Whether the takeoff command of :meth:`liftoff` was sent (or found unneeded)."""
        self.takeoff_failed: str | None = None
        """Why that command failed, once it did."""
        self.liftoff_plan: tuple[float, float] | None = None
        """:meth:`liftoff`, once worked out."""
        self.floor: tuple[float, float] | None = None
        """(NED down m, until mission time s): setpoints below that height before that time
        are held at it (the takeoff's height, until the track is there)."""
        self._first = track.rows([track.start])[0].tolist()
        self._block: tuple[int, int] | None = None
        self._rows: list[list[float]] = []
        self._heard = False

    # ----------------------------------------------------------------- setpoints
    def row(self, k: int, k0: int | None, rate: float) -> list[float]:
        """The setpoint row of tick ``k`` when t = 0 is tick ``k0`` (None: not started)."""
        if self.hold_row is not None:
            return self.hold_row.tolist()
        if k0 is None:
            return self._floored(self._first, -math.inf)
        j = k - k0
        block = j // _BLOCK
        if self._block != (k0, block):
            times = (block * _BLOCK + np.arange(_BLOCK)) / rate
            self._rows = self.track.rows(np.maximum(times, self.track.start)).tolist()
            self._block = (k0, block)
        return self._floored(self._rows[j - block * _BLOCK], j / rate)

    def _floored(self, row: list[float], t: float) -> list[float]:
        """``row`` held at :attr:`floor` (mission time ``t``)."""
        floor = self.floor
        if floor is None or t >= floor[1] or row[2] <= floor[0]:
            return row
        out = list(row)
        out[2] = floor[0]  # the track's velocity and acceleration kept: it joins it smoothly
        return out

    def hold_here(self) -> None:
        """Stream a constant setpoint at the last reported position (at rest) from now on."""
        pos = self.telemetry.position
        row = np.zeros(10)
        row[0:3] = pos if pos is not None else self._first[0:3]
        row[9] = self._first[9]
        self.hold_row = row

    # ----------------------------------------------------------------- what it says
    def poll(self, heartbeat_timeout: float) -> list[str]:
        """Read what arrived; return new event texts (mode changes, texts, silence)."""
        out: list[str] = []
        tel = self.telemetry
        while (msg := self.monitor.recv(0.0)) is not None:
            kind = msg.get_type()
            now = self.clock.monotonic()
            if kind == "HEARTBEAT":
                if msg.type == M.MAV_TYPE_GCS or msg.get_srcComponent() != self.info.compid:
                    continue
                if self.lost and self.lost.startswith("no heartbeat"):
                    out.append("heartbeat is back")
                    self.lost = self.lost + " (heartbeat back later)"
                armed = bool(msg.base_mode & M.MAV_MODE_FLAG_SAFETY_ARMED)
                if int(msg.custom_mode) != tel.custom_mode or not self._heard:
                    out.append(f"mode {self.flavour.mode_name(int(msg.custom_mode))}")
                if armed != tel.armed:
                    out.append("armed" if armed else "disarmed")
                tel.heartbeat_at, tel.custom_mode, tel.armed = now, int(msg.custom_mode), armed
                self._heard = True
            elif kind == "STATUSTEXT":
                tel.texts.append((now, int(msg.severity), str(msg.text)))
                out.append(f'says "{msg.text}"')
            elif kind == "LOCAL_POSITION_NED":
                tel.position, tel.position_at = (msg.x, msg.y, msg.z), now
        silent = self.clock.monotonic() - tel.heartbeat_at
        if silent > heartbeat_timeout and not (self.lost or "").startswith("no heartbeat"):
            self.lost = f"no heartbeat for {silent:.1f} s"
            out.append(self.lost)
        return out

    @property
    def in_offboard(self) -> bool:
        """Whether the last heartbeat said the setpoint-following mode."""
        return self.flavour.is_offboard(self.telemetry.custom_mode)

    @property
    def mode_name(self) -> str:
        """The vehicle's mode as its last heartbeat said."""
        return self.flavour.mode_name(self.telemetry.custom_mode)

    # ----------------------------------------------------------------- commands
    def command(
        self, command: int, params: tuple[float, ...], timeout: float, retries: int
    ) -> None:
        """COMMAND_LONG until its COMMAND_ACK; raises CommandError or TransferTimeout."""
        link = self.connection.vehicle(self.track.sysid, self.info.compid, self.label)
        # A second subscriber queues what the vehicle says meanwhile: the exchange consumes the
        # messages it is fed, and the STATUSTEXT that explains a refusal follows the ACK.
        said = self.connection.vehicle(self.track.sysid, self.info.compid, self.label)
        try:
            machine = CommandMachine(
                command, params, (self.track.sysid, self.info.compid), self.label, timeout, retries
            )
            try:
                run_exchange(machine, link)
            except CommandError as exc:
                # COMMAND_ACK has no text; the vehicle says why in a STATUSTEXT right after it.
                why = _statustext(said, timeout)
                if why is None:
                    raise
                raise CommandError(
                    exc.vehicle, exc.command, exc.result, f"{RESULT_TEXT[exc.result]}: {why}"
                ) from None
        finally:
            link.close()
            said.close()

    def set_mode(self, mode: tuple[float, float], timeout: float, retries: int) -> None:
        """MAV_CMD_DO_SET_MODE to a (param2, param3) mode of :attr:`flavour`."""
        self.command(M.MAV_CMD_DO_SET_MODE, (_CUSTOM, *mode), timeout, retries)

    def arm(self, timeout: float, retries: int, arm: bool = True) -> None:
        """MAV_CMD_COMPONENT_ARM_DISARM."""
        self.command(M.MAV_CMD_COMPONENT_ARM_DISARM, (1.0 if arm else 0.0,), timeout, retries)

    def liftoff(self, height: float) -> tuple[float, float]:
        """(mission time s, NED down m) at which the track first rises ``height`` metres above
        its start, and that down; time ``inf`` for a track that never does."""
        sp = self.track.setpoints
        down = float(sp.pos[0, 2]) - height
        above = sp.pos[:, 2] <= down
        if not above.any():
            return math.inf, down
        return float(sp.t[int(np.argmax(above))]), down

    def take_off(self, altitude: float, timeout: float, retries: int) -> None:
        """MAV_CMD_NAV_TAKEOFF to ``altitude`` metres above home; raises CommandError or
        TransferTimeout."""
        self.command(
            M.MAV_CMD_NAV_TAKEOFF,
            (0.0, 0.0, 0.0, math.nan, math.nan, math.nan, altitude),
            timeout,
            retries,
        )

    def close(self) -> None:
        """Stop receiving this vehicle's messages."""
        self.monitor.close()


def _statustext(link: Any, timeout: float) -> str | None:
    """The first STATUSTEXT on ``link`` within ``timeout`` seconds of its clock, or None."""
    deadline = link.clock.monotonic() + timeout
    while (left := deadline - link.clock.monotonic()) > 0:
        msg = link.recv(left)
        if msg is not None and msg.get_type() == "STATUSTEXT":
            return str(msg.text)
    return None
