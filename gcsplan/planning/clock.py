"""Positions of a trajectory on the separation clock (many ascending times), fast.

The separation search samples every UAV every 0.1 s over the whole mission:
thousands of times per trajectory. :func:`clock_positions` gives exactly the
positions :meth:`~gcsplan.planning.model.Trajectory.evaluate` gives (the same
products added in the same order, so the same bits), with the segments'
coefficients gathered for all times in one ``take`` instead of one per power and
axis, and the position after the landing repeated instead of evaluated.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from .model import _COLUMNS_FROM, Trajectory, _sum_terms

__all__ = ["clock_positions"]

FloatArray = NDArray[np.float64]


def clock_positions(tr: Trajectory, t: FloatArray) -> FloatArray:
    """Positions (T, 3) m of ``tr`` at ascending times ``t`` (T,) s: ``tr.evaluate(t)``.

    Up to the first time after the landing the polynomials are evaluated; that
    position (the last point) is repeated after it.
    """
    stop = int(np.searchsorted(t, tr.end_time, side="right")) + 1
    if stop >= t.size:
        return _positions(tr, t)
    out = np.empty((t.size, 3))
    out[:stop] = _positions(tr, t[:stop])
    out[stop:] = out[stop - 1]
    return out


def _positions(tr: Trajectory, t: FloatArray) -> FloatArray:
    """``tr.evaluate(t)`` for ascending ``t``; its column-by-column sums for many times."""
    if t.shape[0] < _COLUMNS_FROM:
        return tr.evaluate(t)
    knots = tr.knots
    n_seg = tr.segment_times.shape[0]
    # the segment of each time: how many knots are at or before it, less one (counted from
    # where each knot falls among the ascending times: searchsorted(knots, t, "right") - 1)
    first = np.searchsorted(t, knots, side="left")  # first time at or after each knot
    at_or_before = np.cumsum(np.bincount(first, minlength=t.shape[0] + 1)[: t.shape[0]])
    idx = np.clip(at_or_before - 1, 0, n_seg - 1)
    tau = np.clip(t, knots[0], knots[-1]) - knots[idx]
    n_c = tr.coefficients.shape[2]
    # basis[p] = tau**p: 1 for p = 0, tau itself for p = 1, numpy's power above (as evaluate)
    basis: list[FloatArray | float] = [1.0, tau]
    basis += [np.power(tau, np.full(tau.shape, float(e))) for e in range(2, n_c)]
    # coefficient p of axis a for every time: row a * n_c + p, one gather for all
    rows = tr.coefficients.transpose(0, 2, 1).reshape(3 * n_c, n_seg).take(idx, axis=1)
    out = np.empty((t.shape[0], 3))
    for a in range(3):
        col = a * n_c
        out[:, a] = _sum_terms([rows[col + p] * basis[p] for p in range(n_c)])
    return out
