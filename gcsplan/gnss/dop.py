"""Dilution of precision from line-of-sight vectors, with one receiver clock per constellation.

For the satellites in view, the geometry matrix G has rows ``[-e_E, -e_N, -e_U,
1_c]`` (e the unit line of sight, ENU; ``1_c`` a one in the clock column of the
satellite's constellation). A constellation with no satellite in view
contributes no column. ``Q = (G^T G)^-1``; PDOP = sqrt(Q_EE + Q_NN + Q_UU),
HDOP = sqrt(Q_EE + Q_NN), VDOP = sqrt(Q_UU). Where there are fewer satellites
than unknowns (3 + clocks), or the geometry is degenerate, the DOPs are inf.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

__all__ = ["DopResult", "dop"]

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class DopResult:
    """DOPs and counts, each shaped like the leading axes of ``visible``.

    ``clocks`` is the number of constellations with a satellite in view (the
    receiver clock unknowns); ``n_visible`` the number of satellites in view.
    """

    pdop: FloatArray
    hdop: FloatArray
    vdop: FloatArray
    n_visible: NDArray[np.int64]
    clocks: NDArray[np.int64]


def dop(los: FloatArray, systems: Sequence[str], visible: NDArray[np.bool_]) -> DopResult:
    """DOP for every visibility pattern in ``visible`` (``(..., S)`` booleans).

    Parameters
    ----------
    los : ndarray (S, 3)
        Unit line-of-sight vectors toward the satellites, local ENU.
    systems : sequence of str, length S
        The constellation of each satellite; each distinct one has its own clock.
    visible : ndarray (..., S) of bool
        Which satellites each point sees.

    Notes
    -----
    Points share few distinct visibility patterns, so the normal matrices are
    built and inverted once per pattern.
    """
    vis = np.asarray(visible, dtype=bool)
    lead = vis.shape[:-1]
    n_sat = vis.shape[-1]
    if n_sat == 0 or vis.size == 0:
        inf = np.full(lead, np.inf)
        zero = np.zeros(lead, dtype=np.int64)
        return DopResult(pdop=inf, hdop=inf.copy(), vdop=inf.copy(), n_visible=zero, clocks=zero)
    flat = vis.reshape(-1, n_sat)
    names = sorted(set(systems))
    sys_idx = np.array([names.index(s) for s in systems], dtype=np.int64)
    n_c = len(names)
    g = np.zeros((n_sat, 3 + n_c))
    g[:, :3] = -np.asarray(los, dtype=float)
    g[np.arange(n_sat), 3 + sys_idx] = 1.0

    if flat.shape[0] == 0 or n_sat == 0:
        patterns, inverse = (
            np.zeros((1, n_sat), dtype=bool),
            np.zeros(flat.shape[0], dtype=np.int64),
        )
    else:
        packed = np.packbits(flat, axis=1)
        _, first, inverse = np.unique(packed, axis=0, return_index=True, return_inverse=True)
        patterns = flat[first]
        inverse = inverse.reshape(-1)
    n_vis = patterns.sum(axis=1)
    per_sys = np.zeros((len(patterns), n_c), dtype=np.int64)
    for c in range(n_c):
        per_sys[:, c] = patterns[:, sys_idx == c].sum(axis=1)
    clocks = (per_sys > 0).sum(axis=1)

    outer = (g[:, :, None] * g[:, None, :]).reshape(n_sat, -1)
    normal = (patterns.astype(float) @ outer).reshape(-1, 3 + n_c, 3 + n_c)
    empty = np.flatnonzero(per_sys.ravel() == 0)
    pat_of, col_of = np.divmod(empty, n_c)
    normal[pat_of, 3 + col_of, 3 + col_of] = 1.0  # an absent clock: decouple its column

    pdop = np.full(len(patterns), np.inf)
    hdop = np.full(len(patterns), np.inf)
    vdop = np.full(len(patterns), np.inf)
    ok = n_vis >= 3 + clocks
    if np.any(ok):
        sub = normal[ok]
        scale = np.max(np.abs(sub), axis=(1, 2), keepdims=True)
        cond_ok = np.linalg.cond(sub / scale) < 1e10
        good = np.flatnonzero(ok)[cond_ok]
        q = np.linalg.inv(normal[good])
        diag = np.diagonal(q, axis1=1, axis2=2)
        pdop[good] = np.sqrt(diag[:, 0] + diag[:, 1] + diag[:, 2])
        hdop[good] = np.sqrt(diag[:, 0] + diag[:, 1])
        vdop[good] = np.sqrt(diag[:, 2])
    return DopResult(
        pdop=pdop[inverse].reshape(lead),
        hdop=hdop[inverse].reshape(lead),
        vdop=vdop[inverse].reshape(lead),
        n_visible=n_vis[inverse].reshape(lead).astype(np.int64),
        clocks=clocks[inverse].reshape(lead).astype(np.int64),
    )
