"""Numbers to text a column at a time, each distinct value formatted once.

A mission file spells the same few numbers thousands of times (holds of 0, a speed item's time
that is the waypoint's before it, the radius of most pass-through points), and formatting a
float is most of a writer's work. :func:`json_floats` and :func:`formatted` give, for a whole
column, exactly the text the per-value formatting gives (``float.__repr__`` as :mod:`json`
writes it, or ``format(v, spec)``), formatting each distinct value once and looking the others
up. Zeros are kept apart by sign (``0.0 == -0.0``, but they print differently) and NaNs never
reach the table.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence

import numpy as np

__all__ = ["formatted", "json_floats"]

_repr = float.__repr__


def _table_texts(values: list[float], render: Callable[[float], str]) -> list[str]:
    """``[render(v) for v in values]`` for plain, non-NaN floats, each distinct one rendered once.

    Equal non-zero floats have the same bits, so they share a text; zeros are rendered one by
    one (their sign is not part of the equality).
    """
    table = {v: render(v) for v in set(values)}
    out = list(map(table.__getitem__, values))
    if 0.0 in table:
        for i in np.flatnonzero(np.asarray(values) == 0.0).tolist():
            out[i] = render(values[i])
    return out


def _plain_floats(values: Sequence[object]) -> bool:
    return set(map(type, values)) <= {float}


def json_floats(values: Sequence[object], fallback: Callable[[object], str]) -> list[str]:
    """The JSON text of every value: ``float.__repr__`` for finite plain floats, ``fallback``
    (called per value) for everything else (NaN, infinities, ints, float subclasses)."""
    vals = list(values)
    if not vals:
        return []
    if not _plain_floats(vals):
        return [fallback(v) for v in vals]
    finite = np.isfinite(np.asarray(vals, dtype=float))
    if finite.all():
        return _table_texts(vals, _repr)
    out = [""] * len(vals)
    good = np.flatnonzero(finite).tolist()
    for i, text in zip(good, _table_texts([vals[i] for i in good], _repr), strict=True):
        out[i] = text
    for i in np.flatnonzero(~finite).tolist():
        out[i] = fallback(vals[i])
    return out


def formatted(values: Sequence[object], spec: str, nan: str) -> list[str]:
    """``format(v, spec)`` of every value, ``nan`` for NaN (any sign); values that are not plain
    floats are formatted one by one (``nan`` where ``math.isnan``)."""
    vals = list(values)
    if not vals:
        return []
    fmt = ("{:" + spec + "}").format
    if not _plain_floats(vals):
        return [nan if math.isnan(v) else fmt(v) for v in vals]  # type: ignore[arg-type]
    isnan = np.isnan(np.asarray(vals, dtype=float))
    if not isnan.any():
        return _table_texts(vals, fmt)
    out = [nan] * len(vals)
    good = np.flatnonzero(~isnan).tolist()
    for i, text in zip(good, _table_texts([vals[i] for i in good], fmt), strict=True):
        out[i] = text
    return out
