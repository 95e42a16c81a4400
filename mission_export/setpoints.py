"""Setpoint streams: one CSV per UAV, NED about the UAV's home, for offboard streaming.

The header is exactly :data:`HEADER`; one row per setpoint, comma-separated, LF line ends.
Times in seconds from mission start (6 decimals); positions (m), velocities (m/s) and
accelerations (m/s^2) in NED relative to the UAV's own home (its slot), 4 decimals (0.1 mm);
yaw in radians, 0 = north, +pi/2 = east, 6 decimals. Values are rounded to these decimals on
writing, so reading a written file gives those rounded values exactly, and writing them again
gives the same bytes.
"""

from __future__ import annotations

import io
import os
import warnings
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from gcsplan.errors import FormatError
from gcsplan.planning.plan_io import atomic_write_text

__all__ = ["DECIMALS", "HEADER", "Setpoints", "read_setpoints", "setpoints_text", "write_setpoints"]

HEADER = "t_s,north_m,east_m,down_m,vn_mps,ve_mps,vd_mps,an_mps2,ae_mps2,ad_mps2,yaw_rad"
#: Decimals written per column.
DECIMALS = (6, 4, 4, 4, 4, 4, 4, 4, 4, 4, 6)

FloatArray = NDArray[np.float64]


@dataclass(frozen=True, eq=False)
class Setpoints:
    """One UAV's setpoints: ``t`` (N,), ``pos``/``vel``/``acc`` (N, 3) NED, ``yaw`` (N,)."""

    uav: int
    t: FloatArray
    pos: FloatArray
    vel: FloatArray
    acc: FloatArray
    yaw: FloatArray

    def as_array(self) -> FloatArray:
        """All columns in header order, shape (N, 11)."""
        return np.column_stack([self.t, self.pos, self.vel, self.acc, self.yaw])

    def rounded(self) -> Setpoints:
        """The values as the CSV file holds them (rounded to :data:`DECIMALS`)."""
        return _from_array(self.uav, _round(self.as_array()))


def _round(a: FloatArray) -> FloatArray:
    out = np.empty_like(a)
    for j, d in enumerate(DECIMALS):
        out[:, j] = np.round(a[:, j], d) + 0.0  # + 0.0 turns -0.0 into 0.0
    return out


def _from_array(uav: int, a: FloatArray) -> Setpoints:
    return Setpoints(uav=uav, t=a[:, 0], pos=a[:, 1:4], vel=a[:, 4:7], acc=a[:, 7:10], yaw=a[:, 10])


def _fixed_columns(a: FloatArray, decimals: tuple[int, ...]) -> str:
    """Rows of ``a`` as comma-separated fixed-point decimals, one line each (vectorised).

    Each value is rounded to ``round(x * 10**d)`` and written without leading zeros; the text
    is what ``"%.{d}f"`` would give for the rounded value.
    """
    n = a.shape[0]
    blocks, masks = [], []
    for j, d in enumerate(decimals):
        k = np.rint(a[:, j] * 10.0**d).astype(np.int64)
        mag = np.abs(k)
        ip, fp = np.divmod(mag, 10**d)
        width = max(1, len(str(int(ip.max(initial=0)))))
        pw_i = 10 ** np.arange(width - 1, -1, -1, dtype=np.int64)
        pw_f = 10 ** np.arange(d - 1, -1, -1, dtype=np.int64)
        chars = np.empty((n, width + d + 3), dtype=np.uint8)
        keep = np.ones(chars.shape, dtype=bool)
        chars[:, 0] = ord("-")
        keep[:, 0] = k < 0
        chars[:, 1 : width + 1] = ord("0") + (ip[:, None] // pw_i) % 10
        keep[:, 1 : width + 1] = ip[:, None] >= pw_i
        keep[:, width] = True  # at least one integer digit
        chars[:, width + 1] = ord(".")
        chars[:, width + 2 : width + 2 + d] = ord("0") + (fp[:, None] // pw_f) % 10
        chars[:, -1] = ord("\n") if j == len(decimals) - 1 else ord(",")
        if d == 0:
            keep[:, width + 1] = False
        blocks.append(chars)
        masks.append(keep)
    chars = np.hstack(blocks)
    return chars[np.hstack(masks)].tobytes().decode("ascii")


def setpoints_text(sp: Setpoints) -> str:
    """The CSV text of a setpoint stream."""
    a = sp.as_array()
    if not np.all(np.isfinite(a)):
        raise ValueError(f"UAV {sp.uav}: setpoints hold a non-finite value")
    return HEADER + "\n" + _fixed_columns(a, DECIMALS)


def write_setpoints(path: str | os.PathLike[str], sp: Setpoints) -> Path:
    """Write the CSV atomically; returns the path."""
    p = Path(path)
    atomic_write_text(p, setpoints_text(sp))
    return p


def read_setpoints(path: str | os.PathLike[str], uav: int = 0) -> Setpoints:
    """Read a setpoints CSV; FormatError (one line naming file and line) if it is not one."""
    p = Path(path)
    try:
        raw = p.read_bytes()
    except OSError as exc:
        raise FormatError(f"{p}: cannot read setpoints ({exc.strerror})") from None
    if b"\r" in raw:
        at = raw[: raw.index(b"\r")].count(b"\n") + 1
        raise FormatError(f"{p}: line {at} ends with CR (CRLF); setpoint files use LF line ends")
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError:
        raise FormatError(f"{p}: not UTF-8 text") from None
    head, _, body = text.partition("\n")
    if head != HEADER:
        raise FormatError(f"{p}: line 1: expected the header {HEADER!r}, got {head[:80]!r}")
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            a = np.loadtxt(io.StringIO(body), delimiter=",", dtype=float, ndmin=2)
    except ValueError:
        a = None  # find the line and say what is wrong with it
    if a is None or a.shape[1] != len(DECIMALS):
        rows = []
        for i, line in enumerate(body.split("\n"), start=2):
            if not line:
                continue
            fields = line.split(",")
            if len(fields) != len(DECIMALS):
                raise FormatError(
                    f"{p}: line {i}: expected 11 comma-separated values, got {len(fields)}"
                )
            try:
                rows.append([float(f) for f in fields])
            except ValueError:
                raise FormatError(
                    f"{p}: line {i}: a value is not a number: {line[:80]!r}"
                ) from None
        a = np.array(rows, dtype=float).reshape(-1, len(DECIMALS))
    if len(a) == 0:
        raise FormatError(f"{p}: no setpoints after the header")
    if not np.all(np.isfinite(a)):
        raise FormatError(f"{p}: a value is not finite (nan or inf)")
    dt = np.diff(a[:, 0])
    if np.any(dt <= 0):
        at = int(np.argmax(dt <= 0)) + 3
        raise FormatError(f"{p}: line {at}: time does not increase")
    return _from_array(uav, a)
