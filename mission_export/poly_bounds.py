"""Proven bounds of a piecewise polynomial between samples (Bernstein control points).

A polynomial on ``[0, T]`` written in the Bernstein basis of degree ``n`` is a convex combination
of its ``n + 1`` control points at every time of the segment, so its norm is at most the largest
control-point norm. :func:`acceleration_bounds` applies this to each segment's acceleration; with
it, a trajectory sampled every ``dt`` inside one segment stays within ``A dt**2 / 8`` of the
straight line between consecutive samples (the interpolation error of a curve whose second
derivative is at most ``A`` in norm), which is what :func:`mission_export.legs.split_legs` needs
to check chords on a coarse sampling.
"""

from __future__ import annotations

from math import comb

import numpy as np
from numpy.typing import NDArray

from gcsplan.planning.model import Trajectory

__all__ = ["acceleration_bounds", "bernstein_matrix"]

FloatArray = NDArray[np.float64]

#: Allowance for the rounding of the conversion, relative to its terms (far above its real
#: error, about 1e-15).
_ROUNDING = 1e-9


def bernstein_matrix(n: int) -> FloatArray:
    """``M`` with ``b = M @ a``: Bernstein coefficients ``b`` of degree ``n`` on ``[0, 1]`` from
    the power coefficients ``a`` (ascending) of the same polynomial; shape ``(n + 1, n + 1)``.

    ``b_j = sum_{m <= j} C(j, m) / C(n, m) a_m``.
    """
    m = np.zeros((n + 1, n + 1))
    for j in range(n + 1):
        for k in range(j + 1):
            m[j, k] = comb(j, k) / comb(n, k)
    return m


def acceleration_bounds(trajectory: Trajectory) -> FloatArray:
    """Per segment, an upper bound of the acceleration norm over the segment, m/s^2, shape ``(N,)``.

    The acceleration of segment ``i`` in the local time ``u = tau / T_i`` has the power
    coefficients ``(m + 2)(m + 1) c_{m+2} T_i**m``; the largest norm of its Bernstein control
    points bounds it on the whole segment (convex hull property). The bound is exact for
    constant accelerations and within a small factor of the true maximum otherwise.
    """
    co = trajectory.coefficients  # (3, N, deg + 1), powers of tau ascending
    n_seg = co.shape[1]
    deg = co.shape[2] - 1
    if deg < 2:
        return np.zeros(n_seg)
    n = deg - 2
    m = np.arange(n + 1)
    scale = ((m + 2) * (m + 1)) * trajectory.segment_times[:, None] ** m  # (N, n + 1)
    power = co[:, :, 2:] * scale[None]  # (3, N, n + 1)
    mat = bernstein_matrix(n)
    control = power @ mat.T  # (3, N, n + 1)
    bound = np.sqrt(np.einsum("anj,anj->nj", control, control)).max(axis=1)
    # The sums may cancel: allow for rounding relative to the size of their terms.
    size = np.sqrt(np.square(np.abs(power) @ np.abs(mat).T).sum(axis=0)).max(axis=1)
    return bound + _ROUNDING * size + 1e-12
