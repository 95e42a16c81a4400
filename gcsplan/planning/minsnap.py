"""Minimum-snap piecewise polynomials with fixed segment times (pure maths).

A trajectory through ``N + 1`` knots ``p_0 .. p_N`` reached at fixed times is a
degree-7 polynomial per segment and axis. At a *rest* knot velocity,
acceleration and jerk are zero; at a *free* knot they are unknowns shared by the
two segments that meet there. Each segment is written in Hermite form on its
normalised time ``s = tau / T`` in ``[0, 1]``: its eight coefficients follow
from position, velocity, acceleration and jerk at both ends, so positions are
met and the first three derivatives are continuous by construction. The snap
integral is then a quadratic form in the free derivatives (Richter, Bry & Roy;
Burri et al.: the unconstrained reformulation), and its minimiser solves one
sparse symmetric block-tridiagonal system (3x3 blocks, one block row per free
knot) that all axes share: it is factored once and solved for every axis.

The minimiser of the snap integral is a degree-7 spline that is continuous up
to the sixth derivative at every free knot (the optimality conditions of the
free derivatives); tests check this against a dense KKT solve.

Conditioning: every segment is handled in normalised time, so the monomial
powers never meet ``T**7`` directly, and the assembled system is symmetrically
scaled to a unit diagonal before the factorisation.

Units are whatever the caller uses (metres and seconds in gcsplan); nothing in
this module knows about UAVs, waypoints or frames.
"""

from __future__ import annotations

from fractions import Fraction
from functools import cache
from math import factorial

import numpy as np
import scipy.sparse as sp
from numpy.typing import ArrayLike, NDArray
from scipy.linalg import cho_solve_banded, cholesky_banded
from scipy.sparse.linalg import splu

from ..errors import check_option

__all__ = [
    "DEGREE",
    "evaluate_at",
    "evaluate_segments",
    "peak_norms",
    "peak_norms_pair",
    "snap_cost",
    "solve_min_snap",
]

DEGREE = 7
"""Polynomial degree of every segment (minimum snap)."""

_NC = DEGREE + 1
_POW = np.arange(_NC)
_EXP = np.array([0, 1, 2, 3, 0, 1, 2, 3])
_DERIV_LOCAL = np.array([1, 2, 3, 5, 6, 7])  # Hermite slots holding v, a, j at start and end
_BW = 5  # half-bandwidth of the free-derivative system (3x3 blocks, block tridiagonal)

FloatArray = NDArray[np.float64]


def _exact_inverse(a: list[list[Fraction]]) -> list[list[Fraction]]:
    """Gauss-Jordan inverse in exact rational arithmetic (the Hermite matrix is small)."""
    n = len(a)
    m = [row[:] + [Fraction(int(i == j)) for j in range(n)] for i, row in enumerate(a)]
    for col in range(n):
        piv = next(r for r in range(col, n) if m[r][col] != 0)
        m[col], m[piv] = m[piv], m[col]
        inv = 1 / m[col][col]
        m[col] = [x * inv for x in m[col]]
        for r in range(n):
            if r != col and m[r][col] != 0:
                f = m[r][col]
                m[r] = [x - f * y for x, y in zip(m[r], m[col], strict=True)]
    return [row[n:] for row in m]


@cache
def _hermite() -> tuple[FloatArray, FloatArray]:
    """``(A^-1, M)``: Hermite values -> normalised coefficients, and the snap form on them.

    ``A @ b`` gives ``q(0), q'(0), q''(0), q'''(0), q(1), q'(1), q''(1), q'''(1)``
    for ``q(s) = sum b_p s^p``; ``z @ M @ z`` is ``int_0^1 q''''(s)^2 ds`` for
    Hermite values ``z``. Both are computed in exact rational arithmetic, so that
    structural zeros of ``A^-1`` stay exactly zero (a position is never polluted
    by rounding times a large derivative).
    """
    a = [[Fraction(0)] * _NC for _ in range(_NC)]
    for k in range(4):
        a[k][k] = Fraction(factorial(k))
        for p in range(k, _NC):
            a[4 + k][p] = Fraction(factorial(p), factorial(p - k))
    a_inv = _exact_inverse(a)
    q0 = [[Fraction(0)] * _NC for _ in range(_NC)]
    for p in range(4, _NC):
        for r in range(4, _NC):
            fp = Fraction(factorial(p), factorial(p - 4))
            fr = Fraction(factorial(r), factorial(r - 4))
            q0[p][r] = fp * fr / (p + r - 7)
    idx = range(_NC)
    # M = A^-T Q0 A^-1, as two matrix products (exact, and quick)
    q_a = [[sum(q0[k][el] * a_inv[el][j] for el in idx) for j in idx] for k in idx]
    m = [[sum(a_inv[k][i] * q_a[k][j] for k in idx) for j in idx] for i in idx]
    return np.array(a_inv, dtype=float), np.array(m, dtype=float)


@cache
def _deriv_factors(k: int) -> tuple[FloatArray, NDArray[np.int64]]:
    """Factors ``p!/(p-k)!`` and exponents ``p - k`` (clipped at 0) of the k-th derivative."""
    factor = np.ones(_NC)
    for j in range(k):
        factor = factor * (_POW - j)
    return factor, np.clip(_POW - k, 0, None)


def _check_inputs(
    durations: ArrayLike, points: ArrayLike, fixed: ArrayLike, derivatives: ArrayLike | None
) -> tuple[FloatArray, FloatArray, NDArray[np.bool_], FloatArray]:
    t = np.asarray(durations, dtype=float)
    p = np.asarray(points, dtype=float)
    f = np.asarray(fixed, dtype=bool)
    if t.ndim != 1 or t.size == 0:
        raise ValueError("durations: expected a non-empty 1-D array of segment times")
    if p.ndim == 1:
        p = p[:, None]
    if p.ndim != 2 or p.shape[0] != t.size + 1:
        raise ValueError(f"points: expected {t.size + 1} knots, got shape {p.shape}")
    if f.shape != (t.size + 1,):
        raise ValueError(f"fixed: expected shape ({t.size + 1},), got {f.shape}")
    if not np.all(np.isfinite(t)) or np.any(t <= 0):
        raise ValueError("durations: every segment time must be finite and > 0")
    if not np.all(np.isfinite(p)):
        raise ValueError("points: every coordinate must be finite")
    if derivatives is None:
        y = np.zeros((t.size + 1, 3, p.shape[1]))
    else:
        y = np.asarray(derivatives, dtype=float)
        if y.shape != (t.size + 1, 3, p.shape[1]) or not np.all(np.isfinite(y)):
            raise ValueError(
                f"derivatives: expected finite values of shape {(t.size + 1, 3, p.shape[1])}, "
                f"got {y.shape}"
            )
    return t, p, f, y


def _powers(t: FloatArray, lo: int, hi: int) -> FloatArray:
    """``t ** k`` for integer ``k = lo .. hi`` by products (no float ``pow``), shape ``(K, N)``."""
    out = np.empty((hi - lo + 1, t.size))
    base = t if lo >= 0 else 1.0 / t
    first = np.ones_like(t)
    for _ in range(abs(lo)):
        first = first * base
    out[0] = first
    for k in range(1, hi - lo + 1):
        out[k] = out[k - 1] * t
    return out


def _assemble(
    t: FloatArray, p: FloatArray, fixed: NDArray[np.bool_], y: FloatArray
) -> tuple[FloatArray, FloatArray]:
    """The snap Hessian of the free derivatives in symmetric band storage, and the right-hand sides.

    Returns ``(ab, rhs)``: ``ab[_BW + i - j, j] = K[i, j]`` for ``j - _BW <= i <= j``
    (LAPACK upper band storage, bandwidth 5: 3x3 blocks on three block diagonals),
    unknown ``3 f + d`` being derivative ``d + 1`` of the ``f``-th free knot, and
    ``rhs`` of shape ``(3 * n_free, D)``. Only the free knots' rows are computed,
    all derivative pairs at once (the arithmetic of each entry is the same as term
    by term).
    """
    _, m = _hermite()
    n_seg = t.size
    n_axes = p.shape[1]
    # W[m, n] = M[m, n] T^(e_m + e_n - 7): derivative slots have e = 1..3, positions e = 0.
    t_pow = _powers(t, -7, -1)  # row k holds T^(k - 7)
    s_sl, e_sl = _DERIV_LOCAL[:3], _DERIV_LOCAL[3:]
    free = ~fixed
    fi = np.flatnonzero(free)  # the free knots; only their rows and their neighbours matter
    n_free = fi.size
    # Each free knot i is the start of segment i (unless last) and the end of segment i - 1
    # (unless first): the powers of those segments' times, zero where there is none.
    t_s = np.where(fi < n_seg, t_pow[:, np.minimum(fi, n_seg - 1)], 0.0)  # (7, F)
    t_e = np.where(fi > 0, t_pow[:, np.maximum(fi - 1, 0)], 0.0)
    ab = np.zeros((_BW + 1, 3, n_free))  # [band row, derivative within block, free knot]
    # Diagonal blocks (upper triangle a <= b): as the start of one segment plus as the end of
    # the one before.
    da, db = _UPPER
    ab[(_BW + da - db)[:, None], db[:, None], np.arange(n_free)[None, :]] = (
        m[s_sl[da], s_sl[db]][:, None] * t_s[da + db + 2]
        + m[e_sl[da], e_sl[db]][:, None] * t_e[da + db + 2]
    )
    # Coupling with the known positions and with the prescribed derivatives of the
    # neighbours, all three derivative rows at once: rhs[a, axis, free knot].
    pt = p.T  # (D, N + 1)
    nxt, prv = np.minimum(fi + 1, n_seg), np.maximum(fi - 1, 0)
    p_at, p_nxt, p_prv = pt[None, :, fi], pt[None, :, nxt], pt[None, :, prv]
    col = (slice(None), None, None)
    rhs = 0.0 - t_s[1:4, None, :] * (m[s_sl, 0][col] * p_at + m[s_sl, 4][col] * p_nxt)
    rhs -= t_e[1:4, None, :] * (m[e_sl, 0][col] * p_prv + m[e_sl, 4][col] * p_at)
    yt = np.where(fixed[:, None, None], y, 0.0).transpose(1, 2, 0)  # (3, D, N + 1), prescribed only
    for b in range(3):
        w_s = m[s_sl, e_sl[b]][:, None] * t_s[b + 2 : b + 5]  # (3 rows a, F)
        rhs -= w_s[:, None, :] * yt[b][None, :, nxt]
        w_e = m[e_sl, s_sl[b]][:, None] * t_e[b + 2 : b + 5]
        rhs -= w_e[:, None, :] * yt[b][None, :, prv]
    # Off-diagonal block between consecutive free knots i, i + 1 (segment i): free numbers f, f + 1.
    both = free[:-1] & free[1:]
    if np.any(both):
        cols = np.cumsum(free)[1:][both] - 1  # free number of knot i + 1
        oa, ob = _FULL
        ab[(_BW + oa - ob - 3)[:, None], ob[:, None], cols[None, :]] = (
            m[s_sl[oa], e_sl[ob]][:, None] * t_pow[oa + ob + 2][:, both]
        )
    ab_flat = ab.transpose(0, 2, 1).reshape(_BW + 1, 3 * n_free)
    return ab_flat, rhs.transpose(2, 0, 1).reshape(3 * n_free, n_axes)


_UPPER = (np.array([0, 0, 0, 1, 1, 2]), np.array([0, 1, 2, 1, 2, 2]))
"""Derivative pairs ``(a, b)``, ``a <= b``, of a diagonal block's upper triangle."""
_FULL = (np.repeat(np.arange(3), 3), np.tile(np.arange(3), 3))
"""Every derivative pair ``(a, b)`` of an off-diagonal block."""


def _solve_banded(ab: FloatArray, rhs: FloatArray, method: str) -> FloatArray:
    """Solve ``K x = rhs`` (all columns), ``K`` SPD in band storage, scaled to a unit diagonal."""
    d = 1.0 / np.sqrt(ab[_BW])
    size = d.size
    scaled = np.zeros_like(ab)
    for off in range(_BW + 1):
        # Row _BW - off holds K[j - off, j] in column j >= off (the columns before are padding).
        scaled[_BW - off, off:] = ab[_BW - off, off:] * d[: max(size - off, 0)] * d[off:]
    b = rhs * d[:, None]
    if method == "banded":
        try:
            chol = cholesky_banded(scaled, lower=False, check_finite=False)
            x = cho_solve_banded((chol, False), b, check_finite=False)
            return x * d[:, None]
        except np.linalg.LinAlgError:
            pass  # not numerically positive definite: fall through to pivoted sparse LU
    upper = [scaled[_BW - off, off:] for off in range(_BW + 1)]
    k_mat = sp.diags(
        [*upper[:0:-1], *upper],
        [-off for off in range(_BW, 0, -1)] + list(range(_BW + 1)),
        shape=(size, size),
        format="csc",
    )
    lu = splu(k_mat, permc_spec="NATURAL")
    return lu.solve(b) * d[:, None]


def solve_min_snap(
    durations: ArrayLike,
    points: ArrayLike,
    fixed: ArrayLike,
    derivatives: ArrayLike | None = None,
    method: str = "banded",
) -> FloatArray:
    """Minimum-snap degree-7 polynomials through ``points`` with fixed segment times.

    Parameters
    ----------
    durations : array_like, shape (N,)
        Time of each segment, > 0.
    points : array_like, shape (N + 1, D) or (N + 1,)
        Knot positions, one column per axis.
    fixed : array_like of bool, shape (N + 1,)
        Knots whose velocity, acceleration and jerk are prescribed (rest: all zero,
        unless ``derivatives`` says otherwise). The other knots are free: the
        solution passes them with continuity up to the sixth derivative, and a free
        end knot gets the natural conditions of the snap minimiser.
    derivatives : array_like, shape (N + 1, 3, D), optional
        Velocity, acceleration and jerk of each knot (read at fixed knots only);
        default all zero.
    method : {"banded", "superlu"}
        How the sparse system is factored: ``"banded"`` (default) a Cholesky
        factorisation in LAPACK band storage (the system is symmetric positive
        definite with bandwidth 5); ``"superlu"`` a ``scipy.sparse`` CSC matrix
        and SuperLU. Both factor once and solve every axis.

    Returns
    -------
    ndarray, shape (D, N, 8)
        ``coefficients[axis, i, p]`` multiplies ``tau**p``, ``tau`` the local time
        in segment ``i`` (ascending powers, the layout of
        :class:`gcsplan.planning.model.Trajectory`).
    """
    check_option("method", method, ("banded", "superlu"))
    t, p, fixed_mask, y = _check_inputs(durations, points, fixed, derivatives)
    n_seg = t.size
    n_axes = p.shape[1]
    a_inv, _ = _hermite()

    n_free = int(np.count_nonzero(~fixed_mask))
    derivs = np.where(fixed_mask[:, None, None], y, 0.0).transpose(2, 0, 1).copy()  # (D, N+1, 3)
    if n_free:
        ab, rhs = _assemble(t, p, fixed_mask, y)
        sol = _solve_banded(ab, rhs, method)
        derivs[:, ~fixed_mask, :] = sol.reshape(n_free, 3, n_axes).transpose(2, 0, 1)

    # Hermite values per segment in normalised time, then normalised -> physical coefficients.
    z = np.empty((n_axes, n_seg, _NC))
    z[:, :, 0] = p[:-1].T
    z[:, :, 4] = p[1:].T
    t_pow = _powers(t, 1, 3).T  # (N, 3): T, T^2, T^3
    z[:, :, 1:4] = derivs[:, :-1, :] * t_pow[None]
    z[:, :, 5:8] = derivs[:, 1:, :] * t_pow[None]
    b = z @ a_inv.T
    return b * _powers(t, -_NC + 1, 0)[::-1].T[None]


def _normalised(coefficients: FloatArray, durations: FloatArray) -> FloatArray:
    """Coefficients in normalised time ``s = tau / T``: ``b_p = c_p T^p``."""
    return coefficients * durations[None, :, None] ** _POW[None, None, :]


def snap_cost(coefficients: ArrayLike, durations: ArrayLike) -> float:
    """``sum over axes and segments of int (d^4 x / dt^4)^2 dt`` (ascending-power coefficients)."""
    c = np.asarray(coefficients, dtype=float)
    t = np.asarray(durations, dtype=float)
    b = _normalised(c, t)[:, :, 4:]
    fac = np.array([factorial(p) / factorial(p - 4) for p in range(4, _NC)])
    q0 = np.outer(fac, fac) / (np.add.outer(np.arange(4, _NC), np.arange(4, _NC)) - 7)
    per_seg = np.einsum("anp,pr,anr->n", b, q0, b)
    return float(np.sum(per_seg / t**7))


def evaluate_segments(
    coefficients: ArrayLike, durations: ArrayLike, s: ArrayLike, derivative: int = 0
) -> FloatArray:
    """Derivative ``derivative`` of every segment at normalised times ``s``.

    ``s`` is shape ``(S,)`` (the same fractions of every segment) or ``(N, S)``.
    Returns shape ``(N, S, D)`` in physical units (``d^k x / dt^k``).
    """
    c = np.asarray(coefficients, dtype=float)
    t = np.asarray(durations, dtype=float)
    ss = np.asarray(s, dtype=float)
    b = _normalised(c, t)
    factor, expo = _deriv_factors(derivative)
    if ss.ndim == 1:
        basis = factor[None, :] * ss[:, None] ** expo[None, :]  # (S, 8)
        out = np.einsum("anp,sp->nsa", b, basis)
    else:
        basis = factor[None, None, :] * ss[:, :, None] ** expo[None, None, :]  # (N, S, 8)
        out = np.einsum("anp,nsp->nsa", b, basis)
    return out / t[:, None, None] ** derivative


def _basis(s: FloatArray, derivative: int) -> FloatArray:
    """Rows ``d^k/ds^k s^p`` for ``p = 0..7`` at each ``s`` (shape ``(M, 8)``)."""
    factor, _ = _deriv_factors(derivative)
    powers = np.zeros((s.size, _NC))
    powers[:, derivative:] = s[:, None] ** np.arange(_NC - derivative)[None, :]
    return factor[None, :] * powers


@cache
def _grid_basis(samples: int, derivative: int) -> FloatArray:
    return _basis(np.linspace(0.0, 1.0, samples), derivative)


def peak_norms(
    coefficients: ArrayLike,
    durations: ArrayLike,
    derivative: int = 1,
    samples: int = 33,
    newton_steps: int = 3,
) -> tuple[FloatArray, FloatArray]:
    """Largest Euclidean norm of a derivative on each segment, and where it is reached.

    The norm is sampled at ``samples`` evenly spaced fractions of each segment
    (ends included), then each segment's best sample is refined by Newton steps on
    ``d/ds |x^(k)|^2 = 0``. The refined value is a value the polynomial really
    takes, so the result never overstates the maximum, and on these smooth
    low-degree polynomials it matches it to rounding.

    Returns
    -------
    peaks : ndarray, shape (N,)
        Largest norm per segment (physical units).
    tau : ndarray, shape (N,)
        Local time (from the segment start) where it is reached.
    """
    c = np.asarray(coefficients, dtype=float)
    t = np.asarray(durations, dtype=float)
    b = _normalised(c, t)  # (D, N, 8): derivatives in s, scaled by T^-k afterwards
    n_axes, n_seg = b.shape[0], b.shape[1]
    # one 2-D contraction for all axes and segments (the same sums as per axis, fewer loops)
    vals = np.einsum("np,sp->ns", b.reshape(n_axes * n_seg, _NC), _grid_basis(samples, derivative))
    vals = vals.reshape(n_axes, n_seg, samples)
    norm2 = np.einsum("ans,ans->ns", vals, vals)
    best = np.argmax(norm2, axis=1)
    grid = np.linspace(0.0, 1.0, samples)
    s_best = grid[best]
    best_val = norm2[np.arange(t.size), best]
    s = s_best.copy()
    bases = np.empty((3, n_seg, _NC))
    for _ in range(newton_steps):
        # the powers of s once for the three derivatives (each basis takes its slice)
        powers = s[:, None] ** _POW[None, :]
        for j in range(3):
            k = derivative + j
            shifted = np.zeros((n_seg, _NC))
            shifted[:, k:] = powers[:, : _NC - k]
            np.multiply(_deriv_factors(k)[0][None, :], shifted, out=bases[j])
        d0, d1, d2 = np.einsum("anp,jnp->jna", b, bases)
        g = np.einsum("na,na->n", d0, d1)
        gp = np.einsum("na,na->n", d1, d1) + np.einsum("na,na->n", d0, d2)
        # Only step towards a maximum (gp < 0); stay inside the segment.
        step = np.where(gp < 0, -g / np.where(gp < 0, gp, -1.0), 0.0)
        s = np.clip(s + step, 0.0, 1.0)
    d0 = np.einsum("anp,np->na", b, _basis(s, derivative))
    refined = np.einsum("na,na->n", d0, d0)
    better = refined > best_val
    peak2 = np.where(better, refined, best_val)
    return np.sqrt(peak2) / t**derivative, np.where(better, s, s_best) * t


def peak_norms_pair(
    coefficients: FloatArray,
    durations: FloatArray,
    samples: int = 33,
    newton_steps: int = 3,
) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
    """:func:`peak_norms` of the velocity and the acceleration in one pass.

    The same sampling and Newton refinement as two calls (results equal to
    rounding), with the normalisation and the grid products shared: the limit
    repair asks for both after every solve. The Newton steps evaluate the three
    derivatives they need by Horner's rule on the derivative polynomials, all
    segments, axes and both norms at once.

    Returns
    -------
    speed, speed_tau, accel, accel_tau : ndarray, shape (N,)
        Largest |v| (m/s) and |a| (m/s^2) per segment, and the local times (s).
    """
    c = np.asarray(coefficients, dtype=float)
    t = np.asarray(durations, dtype=float)
    n_axes, n_seg = c.shape[0], c.shape[1]
    b = _normalised(c, t)  # (D, N, 8)
    flat = b.reshape(n_axes * n_seg, _NC)
    # grid values of both derivatives in one product: columns [0, S) speed, [S, 2S) accel
    vals = (flat @ _pair_grid(samples)).reshape(n_axes, n_seg, 2, samples)
    norm2 = vals[0] * vals[0]
    for a in range(1, n_axes):
        norm2 += vals[a] * vals[a]
    # rows: the speed of every segment, then the acceleration
    norm2 = norm2.transpose(1, 0, 2).reshape(2 * n_seg, samples)
    best = np.argmax(norm2, axis=1)
    rows = np.arange(2 * n_seg)
    best_val = norm2[rows, best]
    s_best = np.linspace(0.0, 1.0, samples)[best]
    s = s_best.copy()
    # rev[7 - p, j, axis, row]: coefficient of s^p of derivative k + j of the row's segment
    # (k = 1 for the speed rows, 2 for the acceleration rows; zero above its degree),
    # highest power first for Horner's rule
    bt = b.transpose(2, 0, 1)  # (8, D, N)
    rev = np.zeros((_NC, 3, n_axes, 2 * n_seg))
    for j in range(3):
        for half, k in ((slice(0, n_seg), 1 + j), (slice(n_seg, 2 * n_seg), 2 + j)):
            rev[k:, j, :, half] = (bt[k:] * _deriv_coefficients(k)[:, None, None])[::-1]
    for _ in range(newton_steps):
        d = _horner(rev, s)  # (3 derivatives, D, 2N)
        d0, d1, d2 = d[0], d[1], d[2]
        g = np.sum(d0 * d1, axis=0)
        gp = np.sum(d1 * d1 + d0 * d2, axis=0)
        # Only step towards a maximum (gp < 0); stay inside the segment.
        step = np.where(gp < 0, -g / np.where(gp < 0, gp, -1.0), 0.0)
        s = np.clip(s + step, 0.0, 1.0)
    d0 = _horner(rev[:, :1], s)[0]
    refined = np.sum(d0 * d0, axis=0)
    better = refined > best_val
    peak = np.sqrt(np.where(better, refined, best_val))
    where = np.where(better, s, s_best)
    tt = np.concatenate([t, t])
    scale = np.concatenate([t, t * t])
    return (
        peak[:n_seg] / scale[:n_seg],
        where[:n_seg] * tt[:n_seg],
        peak[n_seg:] / scale[n_seg:],
        where[n_seg:] * tt[n_seg:],
    )


def _horner(rev: FloatArray, s: FloatArray) -> FloatArray:
    """Polynomials with coefficients ``rev[p]`` (highest power first, last axis per row) at
    ``s`` (one value per row)."""
    out = rev[0].copy()
    for p in range(1, rev.shape[0]):
        out *= s
        out += rev[p]
    return out


@cache
def _deriv_coefficients(k: int) -> FloatArray:
    """Factors ``(p + k)! / p!`` that turn ``b[p + k]`` into the s^p coefficient of the
    k-th derivative, p = 0 .. 7 - k."""
    return _deriv_factors(k)[0][k:].copy()


@cache
def _pair_grid(samples: int) -> FloatArray:
    """(8, 2S): the speed and the acceleration grid bases side by side (transposed)."""
    return np.ascontiguousarray(
        np.concatenate([_grid_basis(samples, 1), _grid_basis(samples, 2)]).T
    )


def evaluate_at(
    coefficients: ArrayLike,
    durations: ArrayLike,
    segment: ArrayLike,
    s: ArrayLike,
    derivative: int = 0,
) -> FloatArray:
    """Derivative ``derivative`` at normalised times ``s[k]`` of segments ``segment[k]``.

    Both arrays have shape ``(M,)``; returns ``(M, D)`` in physical units.
    """
    c = np.asarray(coefficients, dtype=float)
    t = np.asarray(durations, dtype=float)
    seg = np.asarray(segment, dtype=np.intp)
    ss = np.asarray(s, dtype=float)
    factor, expo = _deriv_factors(derivative)
    b = _normalised(c, t)[:, seg, :]  # (D, M, 8)
    basis = factor[None, :] * ss[:, None] ** expo[None, :]  # (M, 8)
    return np.einsum("amp,mp->ma", b, basis) / t[seg, None] ** derivative
