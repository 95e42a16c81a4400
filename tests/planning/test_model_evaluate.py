"""Trajectory.evaluate against its documented einsum form: random segments of every degree,
the edges of its span (starts, knots, ends), its term order, pickles and copies."""

from __future__ import annotations

import copy
import math
import pickle
import platform

import numpy as np
import pytest

from gcsplan.planning.model import Trajectory


def _einsum_evaluate(tr, t, derivative):
    """Trajectory.evaluate as first written: the power basis and one einsum over the terms."""
    tt = np.atleast_1d(np.asarray(t, dtype=float))
    knots = tr.knots
    idx = np.clip(np.searchsorted(knots, tt, side="right") - 1, 0, len(tr.segment_times) - 1)
    tau = np.clip(tt, knots[0], knots[-1]) - knots[idx]
    powers = np.arange(tr.degree + 1)
    factor = np.ones(tr.degree + 1)
    for j in range(derivative):
        factor = factor * (powers - j)
    expo = np.clip(powers - derivative, 0, None)
    basis = factor[None, :] * tau[:, None] ** expo[None, :]
    out = np.einsum("atp,tp->ta", tr.coefficients[:, idx, :], basis)
    if derivative > 0:
        out[(tt < knots[0]) | (tt > knots[-1])] = 0.0
    return out


def _random_trajectory(rng: np.random.Generator, degree: int) -> Trajectory:
    """Random segments over many magnitudes, with zero and negative-zero coefficients."""
    n = int(rng.integers(1, 40))
    co = rng.normal(0.0, 1.0, (3, n, degree + 1)) * 10.0 ** rng.integers(-6, 4, (3, n, degree + 1))
    co[rng.random(co.shape) < 0.15] = 0.0
    co[rng.random(co.shape) < 0.05] = -0.0
    return Trajectory(float(rng.uniform(-50, 500)), rng.uniform(0.05, 30.0, n), co)


@pytest.mark.parametrize("seed", range(6))
def test_trajectory_evaluate_is_the_einsum_form(seed):
    """evaluate gives the einsum form's values (bit for bit on x86-64, signed zeros too)."""
    rng = np.random.default_rng(seed)
    for degree in (0, 3, 5, 7, 9):
        tr = _random_trajectory(rng, degree)
        for size in (40, 3000):  # one einsum for a few times, columns for many
            t = np.r_[rng.uniform(tr.start_time - 5, tr.end_time + 5, size), tr.knots]
            _check_evaluate(tr, t)


def _check_evaluate(tr, t):
    """evaluate(t, d) against the einsum form for every derivative."""
    for d in range(5):
        got, ref = tr.evaluate(t, d), _einsum_evaluate(tr, t, d)
        assert got.shape == ref.shape == (len(t), 3)
        if platform.machine() in ("x86_64", "AMD64"):
            assert np.array_equal(got, ref)
            assert np.array_equal(np.signbit(got), np.signbit(ref))
        else:  # another einsum kernel may add the terms in another order
            assert np.allclose(got, ref, rtol=1e-12, atol=1e-300)
        mid = 0.5 * (tr.start_time + tr.end_time)
        assert np.array_equal(tr.evaluate(mid, d), _einsum_evaluate(tr, mid, d)[0])
        assert tr.evaluate(mid, d).shape == (3,)


@pytest.mark.parametrize("seed", range(3))
def test_trajectory_evaluate_sums_terms_in_its_documented_order(seed):
    """evaluate equals a plain-float sum of the terms in the documented lane order."""
    rng = np.random.default_rng(100 + seed)
    for degree in (5, 7, 9):
        tr = _random_trajectory(rng, degree)
        t = rng.uniform(tr.start_time, tr.end_time, 2500)  # (enough for the column sums)
        idx = np.clip(np.searchsorted(tr.knots, t, side="right") - 1, 0, len(tr.segment_times) - 1)
        tau = t - tr.knots[idx]
        for d in (0, 1, 2):
            got = tr.evaluate(t, d)
            for i in range(0, len(t), 13):
                terms = []
                for p in range(degree + 1):
                    k = math.prod(p - j for j in range(d))
                    e = p - d
                    # (an array exponent: numpy squares for a scalar 2.0, a different rounding)
                    power = np.power(tau[i : i + 1], np.full(1, float(e)))
                    b = 1.0 if e <= 0 else float(power[0])
                    terms.append([float(tr.coefficients[a, idx[i], p]) * (k * b) for a in range(3)])
                for a in range(3):
                    lanes = [0.0, 0.0]
                    j = 0
                    while degree + 1 - j >= 8:
                        for lane in (0, 1):
                            for q in (3, 2, 1, 0):
                                lanes[lane] = terms[j + 2 * q + lane][a] + lanes[lane]
                        j += 8
                    for q in range(j, degree + 1):
                        lanes[(q - j) % 2] = lanes[(q - j) % 2] + terms[q][a]
                    assert got[i, a] == 0.0 + (lanes[0] + lanes[1])


@pytest.mark.parametrize("seed", range(8))
def test_edges_of_the_span_give_the_reference_bits(seed: int) -> None:
    """Times before, at and after the span, at every knot, and a signed zero start, sorted or
    not, give the reference's values and signs of zero for every derivative."""
    rng = np.random.default_rng(seed)
    n = int(rng.integers(1, 30))
    co = rng.normal(0.0, 5.0, (3, n, 8))
    co[:, :, 0][rng.random((3, n)) < 0.3] = 0.0  # positions at exactly zero (the ground)
    start = 0.0 if seed % 2 else float(rng.uniform(-20, 20))
    tr = Trajectory(start, rng.uniform(0.1, 9.0, n), co)
    t = np.r_[
        -0.0,
        0.0,
        tr.knots,
        np.nextafter(tr.knots, -np.inf),
        np.nextafter(tr.knots, np.inf),
        rng.uniform(tr.start_time - 3, tr.end_time + 3, 200),
    ]
    for times in (t, np.sort(t)):
        for d in range(5):
            got, ref = tr.evaluate(times, d), _einsum_evaluate(tr, times, d)
            assert np.array_equal(got, ref)
            assert np.array_equal(np.signbit(got), np.signbit(ref))


def test_evaluate_leaves_its_input_alone_and_derivatives_vanish_outside() -> None:
    """The caller's times are not modified; outside the span position is held and the
    derivatives are zero."""
    rng = np.random.default_rng(11)
    tr = Trajectory(1.0, np.array([2.0, 3.0]), rng.normal(0.0, 1.0, (3, 2, 6)))
    t = np.array([-4.0, 0.5, 1.0, 2.5, 6.0, 9.0])
    kept = t.copy()
    pos = tr.evaluate(t)
    assert np.array_equal(t, kept)
    assert np.array_equal(pos[0], tr.evaluate(1.0)) and np.array_equal(pos[1], pos[0])
    assert np.array_equal(pos[-1], tr.evaluate(6.0)) and np.array_equal(pos[-2], pos[-1])
    for d in (1, 2, 3):
        out = tr.evaluate(t, d)
        assert np.all(out[[0, 1, 5]] == 0.0)
        assert np.any(out[[2, 3]] != 0.0)


def test_pickled_and_copied_trajectories_evaluate_alike() -> None:
    """A trajectory evaluated before pickling or copying gives the same values after, and the
    copy kept for evaluation does not travel with it."""
    rng = np.random.default_rng(5)
    tr = Trajectory(0.0, rng.uniform(0.5, 3.0, 12), rng.normal(0.0, 2.0, (3, 12, 8)))
    t = np.sort(rng.uniform(-1.0, tr.end_time + 1.0, 300))
    before = tr.evaluate(t, 1)
    for clone in (pickle.loads(pickle.dumps(tr)), copy.deepcopy(tr)):
        assert "_segment_rows" not in vars(clone)
        assert np.array_equal(clone.evaluate(t, 1), before)
        assert np.array_equal(clone.evaluate(t), tr.evaluate(t))
