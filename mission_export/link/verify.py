"""Compare the items sent to a vehicle with the items read back from it.

What must match, per item in order: command, frame, autocontinue, param1..param4 (as the float32
they travel as; NaN equals NaN, since NaN means "no change" for many commands), x and y exactly
(degE7 integers), and z within ``alt_tolerance`` (1 cm by default). ``current`` is not compared:
on download it marks the vehicle's current item, not what was uploaded.

A vehicle may store less than it was sent (:mod:`mission_export.stored`):
``compare_items(..., stored=ardupilot_stored)`` accepts an item read back either exactly as sent
or exactly as ArduPilot stores it, and nothing else.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

import numpy as np
from numpy.typing import NDArray

from ..items import MissionItem
from ..stored import ardupilot_stored

__all__ = ["ALT_TOLERANCE_M", "ardupilot_stored", "compare_items"]

#: Largest altitude difference accepted between sent and read-back items, metres.
ALT_TOLERANCE_M = 0.01

_INT_FIELDS = ("command", "frame", "autocontinue", "x", "y", "mission_type")
_PARAM_FIELDS = ("param1", "param2", "param3", "param4")


def _ints(items: Sequence[MissionItem]) -> NDArray[np.int64]:
    return np.array(
        [[getattr(it, f) for f in _INT_FIELDS] for it in items], dtype=np.int64
    ).reshape(len(items), len(_INT_FIELDS))


def _floats(items: Sequence[MissionItem]) -> NDArray[np.float32]:
    return np.array(
        [[getattr(it, f) for f in (*_PARAM_FIELDS, "z")] for it in items], dtype=np.float32
    ).reshape(len(items), len(_PARAM_FIELDS) + 1)


def compare_items(
    sent: Sequence[MissionItem],
    got: Sequence[MissionItem],
    alt_tolerance: float = ALT_TOLERANCE_M,
    skip_first: bool = False,
    stored: Callable[[MissionItem], MissionItem] | None = None,
) -> str | None:
    """Describe the first difference between two item lists, or return None if they match.

    Parameters
    ----------
    sent, got : sequences of MissionItem
        What was uploaded and what was downloaded, in mission order.
    alt_tolerance : float
        Largest accepted ``|z_sent - z_got|``, metres.
    skip_first : bool
        Do not compare item 0 (ArduPilot keeps its home position there and returns that).
    stored : callable, optional
        The vehicle's storage model (e.g. :func:`ardupilot_stored`): an item read back equal to
        ``stored(sent_item)`` matches too.

    Returns
    -------
    str or None
        For example ``"2 items differ; first: item 7 param2: sent 2.5, read back 3"``.
    """
    if len(sent) != len(got):
        return f"{len(sent)} items sent, {len(got)} read back"
    start = 1 if skip_first and len(sent) > 0 else 0
    a, b = sent[start:], got[start:]
    if not a:
        return None
    ia, ib = _ints(a), _ints(b)
    fa, fb = _floats(a), _floats(b)
    int_bad = ia != ib
    pa, pb = fa[:, :4], fb[:, :4]
    param_bad = ~((pa == pb) | (np.isnan(pa) & np.isnan(pb)))
    za, zb = fa[:, 4].astype(np.float64), fb[:, 4].astype(np.float64)
    z_bad = ~(np.abs(za - zb) <= alt_tolerance)
    bad = int_bad.any(axis=1) | param_bad.any(axis=1) | z_bad
    if stored is not None and bad.any():
        ps = _floats([stored(it) for it in a])[:, :4]
        as_stored = ((ps == pb) | (np.isnan(ps) & np.isnan(pb))).all(axis=1)
        param_bad &= ~as_stored[:, None]
        bad = int_bad.any(axis=1) | param_bad.any(axis=1) | z_bad
    if not bad.any():
        return None
    k = int(np.flatnonzero(bad)[0])
    seq = k + start
    if int_bad[k].any():
        j = int(np.flatnonzero(int_bad[k])[0])
        field, x, y = _INT_FIELDS[j], int(ia[k, j]), int(ib[k, j])
    elif param_bad[k].any():
        j = int(np.flatnonzero(param_bad[k])[0])
        field, x, y = _PARAM_FIELDS[j], float(pa[k, j]), float(pb[k, j])  # type: ignore[assignment]
    else:
        field, x, y = "z", float(za[k]), float(zb[k])  # type: ignore[assignment]
    count = int(bad.sum())
    head = f"{count} item{'s' if count != 1 else ''} differ; first: " if count > 1 else ""
    return f"{head}item {seq} {field}: sent {x:g}, read back {y:g}"
