"""Minimum-snap solver: optimality against a dense KKT solve, interpolation, continuity, rest."""

from __future__ import annotations

from math import factorial

import numpy as np
import pytest

from gcsplan.errors import ParameterError
from gcsplan.planning.minsnap import (
    evaluate_at,
    evaluate_segments,
    peak_norms,
    peak_norms_pair,
    snap_cost,
    solve_min_snap,
)
from gcsplan.planning.model import Trajectory

SEEDS = range(12)


def _random_problem(seed: int, n_max: int = 9):
    rng = np.random.default_rng(seed)
    n = int(rng.integers(1, n_max))
    durations = rng.uniform(0.4, 3.0, n)
    points = rng.normal(size=(n + 1, 3)) * [20.0, 20.0, 3.0]
    fixed = rng.random(n + 1) < 0.3
    fixed[0] = fixed[-1] = True
    derivs = np.zeros((n + 1, 3, 3))
    prescribed = fixed & (rng.random(n + 1) < 0.5)
    derivs[prescribed] = rng.normal(size=(int(prescribed.sum()), 3, 3))
    return durations, points, fixed, derivs


def _dense_kkt(durations, points, fixed, derivs):
    """Independent reference: all 8N monomial coefficients, snap Hessian, equality constraints.

    Position at both ends of every segment; prescribed velocity, acceleration and jerk
    at fixed knots; continuity of derivatives 1..4 at the other interior knots; the
    KKT system solved densely. Returns (coefficients (3, N, 8), snap cost).
    """
    n = durations.size
    size = 8 * n
    hess = np.zeros((size, size))
    for i, tt in enumerate(durations):
        for p in range(4, 8):
            for r in range(4, 8):
                fp = factorial(p) / factorial(p - 4)
                fr = factorial(r) / factorial(r - 4)
                hess[8 * i + p, 8 * i + r] = fp * fr * tt ** (p + r - 7) / (p + r - 7)

    def row(i: int, tau: float, k: int) -> np.ndarray:
        out = np.zeros(size)
        for p in range(k, 8):
            out[8 * i + p] = factorial(p) / factorial(p - k) * tau ** (p - k)
        return out

    rows, rhs = [], []
    for i in range(n):
        rows += [row(i, 0.0, 0), row(i, durations[i], 0)]
        rhs += [points[i], points[i + 1]]
    for j in range(n + 1):
        if fixed[j]:
            for k in range(1, 4):
                if j > 0:
                    rows.append(row(j - 1, durations[j - 1], k))
                    rhs.append(derivs[j, k - 1])
                if j < n:
                    rows.append(row(j, 0.0, k))
                    rhs.append(derivs[j, k - 1])
        elif 0 < j < n:
            for k in range(1, 5):
                rows.append(row(j - 1, durations[j - 1], k) - row(j, 0.0, k))
                rhs.append(np.zeros(3))
    a = np.array(rows)
    b = np.array(rhs)
    m = a.shape[0]
    kkt = np.block([[2 * hess, a.T], [a, np.zeros((m, m))]])
    sol = np.linalg.solve(kkt, np.vstack([np.zeros((size, 3)), b]))[:size]
    cost = sum(float(sol[:, ax] @ hess @ sol[:, ax]) for ax in range(3))
    return sol.T.reshape(3, n, 8), cost


@pytest.mark.parametrize("seed", SEEDS)
def test_snap_cost_matches_dense_kkt(seed: int) -> None:
    """The sparse solve reaches the snap cost of a dense KKT solve to 1e-6 relative."""
    durations, points, fixed, derivs = _random_problem(seed)
    coef = solve_min_snap(durations, points, fixed, derivs)
    ref_coef, ref_cost = _dense_kkt(durations, points, fixed, derivs)
    assert snap_cost(coef, durations) == pytest.approx(ref_cost, rel=1e-6)
    assert snap_cost(ref_coef, durations) == pytest.approx(ref_cost, rel=1e-6)
    scale = np.abs(ref_coef).max()
    assert np.abs(coef - ref_coef).max() <= 1e-6 * scale


@pytest.mark.parametrize("seed", SEEDS)
def test_any_feasible_perturbation_costs_more(seed: int) -> None:
    """Prescribing other derivatives at the free knots only raises the snap cost."""
    durations, points, fixed, derivs = _random_problem(seed)
    if durations.size < 2:  # make room for a free knot
        durations = np.append(durations, 1.3)
        points = np.vstack([points, points[-1] + 4.0])
        fixed = np.append(fixed, True)
        derivs = np.concatenate([derivs, np.zeros((1, 3, 3))])
    fixed[1] = False
    base = solve_min_snap(durations, points, fixed, derivs)
    cost = snap_cost(base, durations)
    at_start = [evaluate_segments(base, durations, np.array([0.0]), k)[:, 0] for k in (1, 2, 3)]
    starts = np.stack(at_start, axis=1)  # (N, 3 derivatives, 3 axes) at each segment's start
    rng = np.random.default_rng(100 + seed)
    free = np.flatnonzero(~fixed)
    for _ in range(5):
        d = derivs.copy()
        d[free] = starts[free] + rng.normal(scale=0.1, size=(free.size, 3, 3))
        perturbed = solve_min_snap(durations, points, np.ones_like(fixed), d)
        assert snap_cost(perturbed, durations) > cost


@pytest.mark.parametrize("seed", SEEDS)
def test_passes_every_knot_at_its_time(seed: int) -> None:
    """Positions at both ends of every segment equal the knots to 1e-6 m."""
    durations, points, fixed, derivs = _random_problem(seed, n_max=40)
    coef = solve_min_snap(durations, points, fixed, derivs)
    ends = evaluate_segments(coef, durations, np.array([0.0, 1.0]))
    assert np.abs(ends[:, 0, :] - points[:-1]).max() <= 1e-6
    assert np.abs(ends[:, 1, :] - points[1:]).max() <= 1e-6


@pytest.mark.parametrize("seed", SEEDS)
def test_continuous_to_sixth_derivative_at_free_knots(seed: int) -> None:
    """Derivatives 1..6 agree across every free interior knot; 1..3 everywhere."""
    durations, points, fixed, derivs = _random_problem(seed, n_max=40)
    coef = solve_min_snap(durations, points, fixed, derivs)
    for k in range(1, 7):
        ends = evaluate_segments(coef, durations, np.array([0.0, 1.0]), k)
        jump = np.abs(ends[1:, 0, :] - ends[:-1, 1, :]).max(axis=1)
        scale = 1.0 + np.abs(ends).max()
        free = ~fixed[1:-1]
        assert np.all(jump[free] <= 1e-7 * scale), k
        if k <= 3:
            assert np.all(jump <= 1e-7 * scale), k


@pytest.mark.parametrize("seed", SEEDS)
def test_fixed_knots_get_their_derivatives(seed: int) -> None:
    """Velocity, acceleration and jerk at fixed knots are the prescribed ones (zero at rest)."""
    durations, points, fixed, derivs = _random_problem(seed)
    coef = solve_min_snap(durations, points, fixed, derivs)
    for k in range(1, 4):
        ends = evaluate_segments(coef, durations, np.array([0.0, 1.0]), k)
        for j in np.flatnonzero(fixed):
            if j < durations.size:
                assert np.allclose(ends[j, 0], derivs[j, k - 1], atol=1e-8)
            if j > 0:
                assert np.allclose(ends[j - 1, 1], derivs[j, k - 1], atol=1e-8)


def test_rest_to_rest_segment_is_the_septic_smoothstep() -> None:
    """One rest-to-rest segment is d * (35 s^4 - 84 s^5 + 70 s^6 - 20 s^7): peak speed 35/16 d/T."""
    d = np.array([12.0, -5.0, 3.0])
    for t_seg in (0.3, 4.0, 90.0):
        coef = solve_min_snap([t_seg], np.stack([np.zeros(3), d]), [True, True])
        s = np.linspace(0, 1, 101)
        smooth = 35 * s**4 - 84 * s**5 + 70 * s**6 - 20 * s**7
        pos = evaluate_segments(coef, [t_seg], s)[0]
        assert np.allclose(pos, smooth[:, None] * d, atol=1e-9 * np.linalg.norm(d))
        peak, when = peak_norms(coef, [t_seg], 1)
        assert peak[0] == pytest.approx(35 / 16 * np.linalg.norm(d) / t_seg, rel=1e-9)
        assert when[0] == pytest.approx(t_seg / 2, rel=1e-6)


def test_wildly_different_segment_times_stay_accurate() -> None:
    """Segments of 0.1 s to 120 s side by side: knots met, free knots smooth to snap and beyond."""
    rng = np.random.default_rng(7)
    durations = np.array([0.1, 120.0, 0.2, 30.0, 0.15, 2.0, 90.0, 0.5, 60.0, 0.3])
    steps = rng.normal(size=(durations.size, 3))
    steps *= (4.0 * durations / np.linalg.norm(steps, axis=1))[:, None]  # about 4 m/s
    points = np.vstack([np.zeros(3), np.cumsum(steps, axis=0)])
    fixed = np.zeros(durations.size + 1, dtype=bool)
    fixed[[0, -1]] = True
    coef = solve_min_snap(durations, points, fixed)
    ends = evaluate_segments(coef, durations, np.array([0.0, 1.0]))
    assert np.abs(ends[:, 0] - points[:-1]).max() <= 1e-6
    assert np.abs(ends[:, 1] - points[1:]).max() <= 1e-6
    for k in (4, 5, 6):
        e = evaluate_segments(coef, durations, np.array([0.0, 1.0]), k)
        jump = np.abs(e[1:, 0] - e[:-1, 1])
        assert np.all(jump <= 1e-6 * np.abs(e).max()), k


def test_banded_and_superlu_agree() -> None:
    """The LAPACK band Cholesky and the scipy.sparse SuperLU paths give the same polynomials."""
    rng = np.random.default_rng(3)
    n = 500
    durations = rng.uniform(0.2, 20, n)
    points = np.cumsum(rng.normal(size=(n + 1, 3)) * 10, axis=0)
    fixed = rng.random(n + 1) < 0.1
    fixed[[0, -1]] = True
    a = solve_min_snap(durations, points, fixed, method="banded")
    b = solve_min_snap(durations, points, fixed, method="superlu")
    assert np.abs(a - b).max() <= 1e-9 * np.abs(a).max()


@pytest.mark.parametrize("seed", SEEDS)
def test_peak_norms_match_dense_sampling(seed: int) -> None:
    """Peak speed and acceleration per segment equal a 20001-sample brute force to 1e-6."""
    durations, points, fixed, derivs = _random_problem(seed)
    coef = solve_min_snap(durations, points, fixed, derivs)
    s = np.linspace(0, 1, 20001)
    for k in (1, 2):
        dense = np.linalg.norm(evaluate_segments(coef, durations, s, k), axis=2).max(axis=1)
        peak, when = peak_norms(coef, durations, k)
        assert np.all(peak >= dense * (1 - 1e-12))  # at least every sample
        assert np.allclose(peak, dense, rtol=1e-6)  # and no more than the samples' maximum allows
        at = evaluate_at(coef, durations, np.arange(durations.size), when / durations, k)
        assert np.allclose(np.linalg.norm(at, axis=1), peak, rtol=1e-9)


@pytest.mark.parametrize("seed", range(40))
def test_peak_norms_pair_matches_two_single_calls(seed: int) -> None:
    """The joint speed/acceleration peaks equal two peak_norms calls, and are taken where said."""
    durations, points, fixed, derivs = _random_problem(seed, n_max=40)
    coef = solve_min_snap(durations, points, fixed, derivs)
    pair = peak_norms_pair(coef, durations)
    for k, (peak, when) in zip((1, 2), (pair[:2], pair[2:]), strict=True):
        single, _ = peak_norms(coef, durations, k)
        assert np.allclose(peak, single, rtol=1e-12, atol=0)
        assert np.all((when >= 0) & (when <= durations))
        at = evaluate_at(coef, durations, np.arange(durations.size), when / durations, k)
        assert np.allclose(np.linalg.norm(at, axis=1), peak, rtol=1e-9)


def test_evaluation_matches_the_trajectory_model() -> None:
    """evaluate_segments and Trajectory.evaluate agree on positions and derivatives."""
    durations, points, fixed, derivs = _random_problem(5)
    coef = solve_min_snap(durations, points, fixed, derivs)
    tr = Trajectory(start_time=3.0, segment_times=durations, coefficients=coef)
    s = np.linspace(0.0, 0.95, 7)  # at s = 1 the model reads the next segment: snap may jump
    for k in range(5):
        mine = evaluate_segments(coef, durations, s, k)
        t = tr.knots[:-1, None] + s[None, :] * durations[:, None]
        theirs = tr.evaluate(t.ravel(), k).reshape(mine.shape)
        assert np.allclose(mine, theirs, rtol=1e-9, atol=1e-9)


@pytest.mark.parametrize(
    ("durations", "points", "fixed", "kwargs", "error", "match"),
    [
        ([1.0, 0.0], np.zeros((3, 3)), [1, 0, 1], {}, ValueError, "durations"),
        ([1.0, -2.0], np.zeros((3, 3)), [1, 0, 1], {}, ValueError, "durations"),
        ([1.0, np.nan], np.zeros((3, 3)), [1, 0, 1], {}, ValueError, "durations"),
        ([], np.zeros((1, 3)), [1], {}, ValueError, "durations"),
        ([1.0], np.zeros((3, 3)), [1, 1], {}, ValueError, "points"),
        ([1.0], [[0, 0, 0], [np.inf, 0, 0]], [1, 1], {}, ValueError, "points"),
        ([1.0], np.zeros((2, 3)), [1, 1, 1], {}, ValueError, "fixed"),
        (
            [1.0],
            np.zeros((2, 3)),
            [1, 1],
            {"derivatives": np.zeros((2, 3))},
            ValueError,
            "derivatives",
        ),
        ([1.0], np.zeros((2, 3)), [1, 1], {"method": "dense"}, ParameterError, "method"),
    ],
)
def test_bad_input_is_refused(durations, points, fixed, kwargs, error, match) -> None:
    """Malformed inputs raise an error naming the argument."""
    with pytest.raises(error, match=match):
        solve_min_snap(durations, points, np.asarray(fixed, dtype=bool), **kwargs)
