"""Telemetry capture: per-UAV time series from what the vehicles send, on the mission clock.

A :class:`TelemetryRecorder` reads the message queues of the ground connections (one per
vehicle, see :meth:`mission_export.link.connection.MavConnection.tap`) whenever
:meth:`TelemetryRecorder.pump` is called, and keeps per vehicle:

- every GLOBAL_POSITION_INT (time_boot_ms, latitude/longitude degE7, altitude mm AMSL,
  velocity cm/s NED): the track;
- SYSTEM_TIME: the vehicle's UTC and boot time, which put its ``time_boot_ms`` on the fleet's
  common time line (vehicles boot at different moments; their UTC is common);
- HEARTBEAT (armed flag), MISSION_CURRENT (current item) and EXTENDED_SYS_STATE (landed state),
  for the progress display and for knowing when a vehicle is done.

:meth:`TelemetryRecorder.track` turns one vehicle's samples into a :class:`Track` in the plan's
local ENU frame with times in seconds from the mission start. Times come from the vehicle's own
``time_boot_ms``, never from when a packet happened to be read, so a busy machine cannot skew
the measured entry and exit times.
"""

from __future__ import annotations

import queue
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from gcsplan.errors import LinkError
from gcsplan.geodesy import LocalFrame, e7_to_deg, ned_to_enu

from ..link.mav import mavlink

__all__ = ["TELEMETRY_KINDS", "TelemetryRecorder", "Track", "VehicleState"]

#: The message types the recorder reads (its connection taps need no others).
TELEMETRY_KINDS = frozenset(
    {
        "GLOBAL_POSITION_INT",
        "SYSTEM_TIME",
        "HEARTBEAT",
        "MISSION_CURRENT",
        "EXTENDED_SYS_STATE",
        "STATUSTEXT",
    }
)

FloatArray = NDArray[np.float64]
M = mavlink


@dataclass(frozen=True)
class Track:
    """One vehicle's flown track.

    ``t`` seconds from the mission start (increasing), ``position`` (N, 3) metres and
    ``velocity`` (N, 3) m/s in the plan's local ENU frame.
    """

    uav: int
    t: FloatArray
    position: FloatArray
    velocity: FloatArray

    def __len__(self) -> int:
        return int(self.t.shape[0])


@dataclass
class VehicleState:
    """What the ground knows of one vehicle right now (from its latest messages)."""

    sysid: int
    samples: list[tuple[int, int, int, int, int, int, int]] = field(default_factory=list)
    """(time_boot_ms, lat degE7, lon degE7, alt mm AMSL, vn, ve, vd cm/s) per position."""
    boot_utc: float | None = None
    """POSIX seconds of the vehicle's boot (its time_boot_ms 0), from SYSTEM_TIME."""
    armed: bool = False
    armed_ever: bool = False
    landed_state: int = M.MAV_LANDED_STATE_UNDEFINED
    current: int = 0
    total: int = 0
    heartbeats: int = 0
    texts: list[str] = field(default_factory=list)

    @property
    def last_boot_ms(self) -> int | None:
        """time_boot_ms of the latest position, or None."""
        return self.samples[-1][0] if self.samples else None


class TelemetryRecorder:
    """Collect the telemetry of several vehicles from their connections' message queues.

    Parameters
    ----------
    taps : mapping of UAV id to (sysid, queue)
        For each UAV, its vehicle's system id and a queue receiving every message of its
        connection (:meth:`MavConnection.tap`).
    """

    def __init__(self, taps: Mapping[int, tuple[int, queue.SimpleQueue[Any]]]) -> None:
        self._taps = dict(taps)
        self.state: dict[int, VehicleState] = {
            uav: VehicleState(sysid) for uav, (sysid, _q) in self._taps.items()
        }

    def pump(self) -> int:
        """Read every queued message; returns how many were read."""
        n = 0
        for uav, (sysid, q) in self._taps.items():
            st = self.state[uav]
            while True:
                try:
                    msg = q.get_nowait()
                except queue.Empty:
                    break
                n += 1
                if msg.get_srcSystem() == sysid:
                    self._take(st, msg)
        return n

    @staticmethod
    def _take(st: VehicleState, msg: Any) -> None:
        kind = msg.get_type()
        if kind == "GLOBAL_POSITION_INT":
            st.samples.append((msg.time_boot_ms, msg.lat, msg.lon, msg.alt, msg.vx, msg.vy, msg.vz))
        elif kind == "SYSTEM_TIME":
            if msg.time_unix_usec > 0:
                # The UTC is read when the message goes out, the boot time is that of the
                # physics state just before: their difference is the boot's UTC plus a lag in
                # [0, one physics step). The smallest difference is the best estimate.
                boot = msg.time_unix_usec / 1e6 - msg.time_boot_ms / 1e3
                st.boot_utc = boot if st.boot_utc is None else min(st.boot_utc, boot)
        elif kind == "HEARTBEAT":
            if msg.autopilot == M.MAV_AUTOPILOT_INVALID:
                return
            st.heartbeats += 1
            st.armed = bool(msg.base_mode & M.MAV_MODE_FLAG_SAFETY_ARMED)
            st.armed_ever |= st.armed
        elif kind == "MISSION_CURRENT":
            st.current, st.total = int(msg.seq), int(msg.total)
        elif kind == "EXTENDED_SYS_STATE":
            st.landed_state = int(msg.landed_state)
        elif kind == "STATUSTEXT":
            text = msg.text if isinstance(msg.text, str) else msg.text.decode(errors="replace")
            st.texts.append(text.rstrip("\x00"))

    def mission_time(self, uav: int, boot_ms: int, start_utc: float) -> float | None:
        """Seconds from the mission start (POSIX ``start_utc``) of a vehicle's time_boot_ms."""
        boot = self.state[uav].boot_utc
        return None if boot is None else boot + boot_ms / 1e3 - start_utc

    def track(self, uav: int, frame: LocalFrame, start_utc: float) -> Track:
        """The flown track of ``uav`` in ``frame`` (ENU m), times from the mission start.

        Raises
        ------
        LinkError
            The vehicle sent no SYSTEM_TIME, so its times cannot be put on the mission clock.
        """
        st = self.state[uav]
        if st.boot_utc is None:
            raise LinkError(
                f"uav{uav} (sysid {st.sysid}): no SYSTEM_TIME received; its telemetry cannot "
                "be put on the mission clock"
            )
        if not st.samples:
            empty = np.zeros((0, 3))
            return Track(uav, np.zeros(0), empty, empty.copy())
        raw = np.array(st.samples, dtype=np.int64)
        boot_ms = raw[:, 0]
        # Order by the vehicle's clock and drop repeats (a duplicated datagram).
        _, first = np.unique(boot_ms, return_index=True)
        raw = raw[first]
        t = st.boot_utc + raw[:, 0] / 1e3 - start_utc
        lat = e7_to_deg(raw[:, 1])
        lon = e7_to_deg(raw[:, 2])
        alt = raw[:, 3] / 1e3
        pos = frame.to_enu(lat, lon, alt)
        vel = ned_to_enu(raw[:, 4:7] / 100.0)
        return Track(uav, np.asarray(t, dtype=float), pos, vel)
