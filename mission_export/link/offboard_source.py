"""Where offboard setpoints come from: the exported CSVs (via ``fleet.json``) or a FleetPlan.

A :class:`SetpointTrack` is one UAV's setpoint stream in mission time (seconds from the common
start t = 0), NED metres about the UAV's home, as :mod:`mission_export.setpoints` defines it.
:meth:`SetpointTrack.rows` evaluates it on a streaming grid, vectorised: cubic Hermite on
position (from position and velocity), cubic Hermite on velocity (from velocity and
acceleration), linear acceleration and yaw (along the shorter way round). On the file's own grid
it returns the file's rows exactly. Before the first sample the track holds its first position
at rest; after the last, its last position at rest.
"""

from __future__ import annotations

import math
import os
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from gcsplan.errors import FormatError, ParameterError
from gcsplan.planning.model import FleetPlan

from ..manifest import read_fleet_manifest
from ..sampling import setpoints_for_uav
from ..setpoints import Setpoints, read_setpoints

__all__ = ["SetpointTrack", "track_through", "tracks_from_manifest", "tracks_from_plan"]

FloatArray = NDArray[np.float64]
#: Columns of :meth:`SetpointTrack.rows`.
ROW_COLUMNS = ("north", "east", "down", "vn", "ve", "vd", "an", "ae", "ad", "yaw")


@dataclass(frozen=True, eq=False)
class SetpointTrack:
    """One UAV's setpoints.

    Attributes
    ----------
    uav : int
        UAV id (the manifest's ``id``).
    sysid : int
        MAVLink system id of its vehicle.
    setpoints : Setpoints
        Samples: times (s from mission start), NED position/velocity/acceleration, yaw (rad).
    """

    uav: int
    sysid: int
    setpoints: Setpoints

    @property
    def name(self) -> str:
        """How messages name the UAV: ``"uav 2"``."""
        return f"uav {self.uav}"

    @property
    def start(self) -> float:
        """First sample time, s from mission start."""
        return float(self.setpoints.t[0])

    @property
    def end(self) -> float:
        """Last sample time, s from mission start."""
        return float(self.setpoints.t[-1])

    def rows(self, times: Sequence[float] | FloatArray) -> FloatArray:
        """Setpoints at mission times ``times``: shape (n, 10), columns :data:`ROW_COLUMNS`."""
        sp = self.setpoints
        t = np.asarray(times, dtype=float)
        ts = sp.t
        out = np.empty((t.size, 10))
        if ts.size == 1:
            out[:, 0:3] = sp.pos[0]
            out[:, 3:9] = 0.0
            out[:, 9] = sp.yaw[0]
            return out
        i = np.clip(np.searchsorted(ts, t, side="right") - 1, 0, ts.size - 2)
        h = ts[i + 1] - ts[i]
        s = np.clip((t - ts[i]) / h, 0.0, 1.0)[:, None]
        hh = h[:, None]
        out[:, 0:3] = _hermite(sp.pos[i], sp.vel[i], sp.pos[i + 1], sp.vel[i + 1], s, hh)
        out[:, 3:6] = _hermite(sp.vel[i], sp.acc[i], sp.vel[i + 1], sp.acc[i + 1], s, hh)
        out[:, 6:9] = (1.0 - s) * sp.acc[i] + s * sp.acc[i + 1]
        dyaw = np.angle(np.exp(1j * (sp.yaw[i + 1] - sp.yaw[i])))
        out[:, 9] = np.angle(np.exp(1j * (sp.yaw[i] + s[:, 0] * dyaw)))
        outside = (t < ts[0]) | (t > ts[-1])
        out[outside, 3:9] = 0.0  # at rest before the start and after the end
        return out


def _hermite(
    p0: FloatArray, m0: FloatArray, p1: FloatArray, m1: FloatArray, s: FloatArray, h: FloatArray
) -> FloatArray:
    """Cubic Hermite from p0 (slope m0) to p1 (slope m1) over intervals h, at s in [0, 1]."""
    s2, s3 = s * s, s * s * s
    return (
        (2 * s3 - 3 * s2 + 1) * p0
        + (s3 - 2 * s2 + s) * h * m0
        + (-2 * s3 + 3 * s2) * p1
        + (s3 - s2) * h * m1
    )


def tracks_from_manifest(
    path: str | os.PathLike[str], only: Sequence[int] | None = None
) -> list[SetpointTrack]:
    """Tracks of an export folder (or its ``fleet.json``), in manifest order.

    Raises
    ------
    FormatError
        Missing or malformed manifest or setpoints file (the message names it).
    ParameterError
        ``only`` names a UAV the manifest does not have.
    """
    manifest, uavs = read_fleet_manifest(path, only)
    tracks = []
    for u in uavs:
        sp = read_setpoints(manifest.file(u.id, "setpoints"), u.id)
        tracks.append(SetpointTrack(u.id, u.sysid, sp))
    if not tracks:
        raise FormatError(f"{manifest.path}: no UAVs to stream")
    return tracks


def tracks_from_plan(
    plan: FleetPlan, rate: float = 20.0, sysids: dict[int, int] | None = None
) -> list[SetpointTrack]:
    """Tracks sampled from a plan's trajectories at ``rate`` Hz (sysid = UAV id by default)."""
    if not (math.isfinite(rate) and rate > 0):
        raise ParameterError(f"rate: expected a number > 0 Hz, got {rate!r}")
    return [
        SetpointTrack(u.id, (sysids or {}).get(u.id, u.id), setpoints_for_uav(u, rate))
        for u in plan.uavs
    ]


def track_through(
    uav: int,
    points_ned: Sequence[Sequence[float]],
    durations: Sequence[float],
    rate: float = 20.0,
    sysid: int | None = None,
    start: float = 0.0,
) -> SetpointTrack:
    """A hand-made track: minimum-jerk legs between NED points, at rest at each point.

    Leg ``i`` goes from ``points_ned[i]`` to ``points_ned[i + 1]`` in ``durations[i]`` seconds
    (its peak speed is 1.875 and its peak acceleration 5.77 times the leg length over the
    duration, resp. its square); yaw faces along each leg. For test patterns, benchmarks and
    dry runs without a plan.
    """
    pts = np.asarray(points_ned, dtype=float)
    dur = np.asarray(durations, dtype=float)
    if pts.ndim != 2 or pts.shape[1] != 3 or len(pts) != len(dur) + 1 or np.any(dur <= 0):
        raise ParameterError("track_through: n + 1 points (N, E, D) and n durations > 0")
    knots = start + np.concatenate([[0.0], np.cumsum(dur)])
    t = np.arange(start, knots[-1] + 1e-9, 1.0 / rate)
    if t[-1] < knots[-1] - 1e-9:
        t = np.append(t, knots[-1])
    i = np.clip(np.searchsorted(knots, t, side="right") - 1, 0, len(dur) - 1)
    T = dur[i][:, None]
    x = np.clip((t - knots[i]) / dur[i], 0.0, 1.0)[:, None]
    d = pts[i + 1] - pts[i]
    pos = pts[i] + d * (10 * x**3 - 15 * x**4 + 6 * x**5)
    vel = d / T * (30 * x**2 - 60 * x**3 + 30 * x**4)
    acc = d / T**2 * (60 * x - 180 * x**2 + 120 * x**3)
    yaw = np.arctan2(d[:, 1], d[:, 0])
    flat = np.hypot(d[:, 0], d[:, 1]) < 1e-9
    yaw[flat] = 0.0
    sp = Setpoints(uav=uav, t=t, pos=pos, vel=vel, acc=acc, yaw=yaw)
    return SetpointTrack(uav, uav if sysid is None else sysid, sp)
