"""Trajectory.evaluate at the edges of its span: the einsum form's bits at starts, knots, ends."""

from __future__ import annotations

import copy
import pickle

import numpy as np
import pytest

from gcsplan.planning.model import Trajectory


def _reference(tr: Trajectory, t: np.ndarray, derivative: int) -> np.ndarray:
    """The documented form: clip the times, gather each time's segment, one einsum."""
    knots = tr.knots
    idx = np.clip(np.searchsorted(knots, t, side="right") - 1, 0, len(tr.segment_times) - 1)
    tau = np.clip(t, knots[0], knots[-1]) - knots[idx]
    powers = np.arange(tr.degree + 1)
    factor = np.ones(tr.degree + 1)
    for j in range(derivative):
        factor = factor * (powers - j)
    basis = factor[None, :] * tau[:, None] ** np.clip(powers - derivative, 0, None)[None, :]
    out = np.einsum("atp,tp->ta", tr.coefficients[:, idx, :], basis)
    if derivative > 0:
        out[(t < knots[0]) | (t > knots[-1])] = 0.0
    return out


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
            got, ref = tr.evaluate(times, d), _reference(tr, times, d)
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
