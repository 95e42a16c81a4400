"""route_model.row_norms: np.linalg.norm(x, axis=1), bit for bit."""

from __future__ import annotations

import numpy as np
import pytest

from mission_export.route_model import row_norms


@pytest.mark.parametrize("seed", range(6))
def test_row_norms_are_numpys(seed):
    """Rows over many magnitudes, zeros, signed zeros, an empty block: the values
    np.linalg.norm gives along axis 1."""
    rng = np.random.default_rng(seed)
    n = int(rng.integers(0, 3000))
    x = rng.normal(0.0, 1.0, (n, 3)) * 10.0 ** rng.integers(-150, 150, (n, 3))
    x[rng.random((n, 3)) < 0.1] = 0.0
    x[rng.random((n, 3)) < 0.05] = -0.0
    got = row_norms(x)
    assert got.shape == (n,)
    assert np.array_equal(got, np.linalg.norm(x, axis=1))
    view = x[::2]  # a strided view
    assert np.array_equal(row_norms(view), np.linalg.norm(view, axis=1))
