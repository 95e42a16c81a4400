"""Positions of a trajectory on the separation clock (many ascending times), fast.

The separation search samples every UAV every 0.1 s over the whole mission:
thousands of times per trajectory. :func:`clock_positions` gives the positions
:meth:`~gcsplan.planning.model.Trajectory.evaluate` gives (to rounding: the
polynomials are evaluated by Horner's rule, all three axes at once, instead of as
sums of powers), with the segments' coefficients gathered for all times in one
``take``, and the position after the landing repeated instead of evaluated.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from .model import Trajectory

__all__ = ["clock_positions", "horner_positions"]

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
    """``tr.evaluate(t)`` for ascending ``t``, the segment of each time counted, not searched."""
    knots = tr.knots
    # the segment of each time: how many knots are at or before it, less one (counted from
    # where each knot falls among the ascending times: searchsorted(knots, t, "right") - 1)
    first = np.searchsorted(t, knots, side="left")  # first time at or after each knot
    at_or_before = np.cumsum(np.bincount(first, minlength=t.shape[0] + 1)[: t.shape[0]])
    idx = np.clip(at_or_before - 1, 0, tr.segment_times.shape[0] - 1)
    return _horner(tr, idx, np.clip(t, knots[0], knots[-1]) - knots[idx])


def horner_positions(tr: Trajectory, t: FloatArray) -> FloatArray:
    """Positions (T, 3) m of ``tr`` at any times ``t`` (T,) s (clamped to its span), as
    ``tr.evaluate(t)`` gives them to rounding, by Horner's rule."""
    knots = tr.knots
    idx = np.clip(np.searchsorted(knots, t, side="right") - 1, 0, tr.segment_times.shape[0] - 1)
    return _horner(tr, idx, np.clip(t, knots[0], knots[-1]) - knots[idx])


def _horner(tr: Trajectory, idx: NDArray[np.intp], tau: FloatArray) -> FloatArray:
    """Positions (T, 3) m on segments ``idx`` at local times ``tau`` (s)."""
    n_c = tr.coefficients.shape[2]
    # coefficient p of axis a for every time: row p * 3 + a, one gather for all
    rows = tr.coefficients.transpose(2, 0, 1).reshape(3 * n_c, -1).take(idx, axis=1)
    acc = rows[3 * (n_c - 1) :]
    for p in range(n_c - 2, -1, -1):
        acc *= tau
        acc += rows[3 * p : 3 * p + 3]
    return acc.T
