"""Numbers as text for whole columns at once, exactly as Python writes them one by one.

A mission file holds tens of thousands of numbers; ``float.__repr__`` on each of them is most
of a writer's time. Most of those numbers are short decimals (degE7 / 1e7 latitudes, rounded
GeoJSON coordinates, 0.0, -1.0, 2.5), and for those the shortest round-trip text is known
without the general algorithm:

If a double ``r`` is the double nearest to a decimal ``q`` of at most 15 significant digits,
then ``repr(r)`` spells ``q`` (trailing zeros dropped). Every decimal of at most 15 digits
(``DBL_DIG``) survives the trip decimal -> double -> 15-digit decimal, so no other decimal as
short as ``q`` rounds to ``r``, and the shortest round-trip text is ``q``'s. Here ``q = k /
10**d`` with ``|k| < 10**15``, ``k`` and ``10**d`` exact doubles, so the IEEE quotient ``k /
10**d`` *is* the double nearest to ``q``: the test ``k / 10**d == r`` decides, value by value,
whether the digits of ``k`` are ``r``'s text. Python writes such a number in positional
notation when ``1e-4 <= |q| < 1e16``. Values that fail the test (17-digit doubles such as
float32 altitudes), zeros, NaN and infinities take the ordinary per-value path.
"""

from __future__ import annotations

from collections.abc import Sequence
from itertools import repeat
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

__all__ = [
    "BULK",
    "decimal_text",
    "float_reprs",
    "join_columns",
]

_SIG = 15
#: Arrays shorter than this are written value by value (the bulk path has a fixed cost).
BULK = 8192
#: Decimals tried first for every value: 8 covers degE7 / 1e7 and 8-decimal coordinates.
_SHORT = 8
_ZERO = ord("0")
#: The four ASCII digits of 0000 .. 9999, one row each.
_QUADS = np.frombuffer("".join(f"{i:04d}" for i in range(10_000)).encode(), np.uint8).reshape(
    10_000, 4
)


def _digit_matrix(mag: NDArray[np.int64], width: int) -> NDArray[np.uint8]:
    """ASCII digits of non-negative integers, zero-padded to ``width`` (<= 19) columns."""
    chunks = -(-width // 4)
    parts = np.empty((len(mag), chunks), dtype=np.int64)
    rest = mag
    for j in range(chunks - 1, 0, -1):  # four digits per step, from the right
        rest, parts[:, j] = np.divmod(rest, 10_000)
    parts[:, 0] = rest
    return _QUADS[parts].reshape(len(mag), 4 * chunks)[:, 4 * chunks - width :]


def decimal_text(k: ArrayLike, decimals: int, *, trim: bool) -> list[str]:
    """The exact decimal ``k / 10**decimals`` of every integer in ``k``, as text.

    A minus sign for negative ``k``, the integer part without leading zeros, a point and
    ``decimals`` fraction digits; with ``trim`` trailing zeros are dropped, down to one digit
    (``"2.5"``, ``"60.0"``: what ``repr`` writes), without it all are kept (``"%.{d}f"``).

    Parameters
    ----------
    k : array_like of int
        Scaled integers, ``|k| < 10**18``.
    decimals : int
        Fraction digits, 1 to 18.
    trim : bool
        Drop trailing zeros of the fraction (keeping at least one digit).
    """
    k = np.asarray(k, dtype=np.int64).ravel()
    n = len(k)
    if n == 0:
        return []
    mag = np.abs(k)
    width = max(1, len(str(int(mag.max() // 10**decimals))))
    digits = _digit_matrix(mag, width + decimals)
    chars = np.empty((n, width + decimals + 3), dtype=np.uint8)
    keep = np.ones(chars.shape, dtype=bool)
    chars[:, 0] = ord("-")
    keep[:, 0] = k < 0
    chars[:, 1 : width + 1] = digits[:, :width]
    # integer digits from the first nonzero one on, and always the units digit
    keep[:, 1 : width + 1] = np.maximum.accumulate(digits[:, :width] != _ZERO, axis=1)
    keep[:, width] = True
    chars[:, width + 1] = ord(".")
    frac = digits[:, width:]
    chars[:, width + 2 : width + 2 + decimals] = frac
    if trim:
        nonzero = frac != _ZERO
        last = decimals - 1 - np.argmax(nonzero[:, ::-1], axis=1)  # last nonzero digit
        last[~nonzero.any(axis=1)] = 0
        keep[:, width + 2 : width + 2 + decimals] = np.arange(decimals) <= last[:, None]
    chars[:, -1] = ord("\n")
    text = chars[keep].tobytes().decode("ascii")
    return text.split("\n")[:-1]


def _decimal_fill(a: NDArray[np.float64], d: int, out: NDArray[Any]) -> NDArray[np.bool_]:
    """Write into ``out`` the text of every value of ``a`` that is the double nearest some
    ``k / 10**d`` with ``10**(d-4) <= |k| < 10**15``; returns where it did."""
    p = 10.0**d
    with np.errstate(invalid="ignore"):
        k = np.rint(a * p)
        mag = np.abs(k)
        exact = (mag >= max(1, 10 ** (d - 4))) & (mag < 1e15) & (k / p == a)
    if exact.all():
        out[:] = decimal_text(k.astype(np.int64), d, trim=True)
    elif exact.any():
        out[exact] = decimal_text(k[exact].astype(np.int64), d, trim=True)
    return exact


def float_reprs(values: ArrayLike, *, dedupe: bool = False) -> list[str]:
    """``[float.__repr__(v) for v in values]`` for a float64 array, decimals done in bulk.

    Exact for every double, signed zeros, NaN and infinities included (see the module
    docstring for why the bulk path writes the same text). With ``dedupe`` each distinct
    value (by its bits) is written once, worth it for a column with many repeats. Short
    arrays (under :data:`BULK` values) are written value by value.
    """
    a = np.asarray(values, dtype=np.float64).ravel()
    n = len(a)
    if dedupe and n >= 64:
        bits, inverse = np.unique(a.view(np.int64), return_inverse=True)
        if 4 * len(bits) < 3 * n:
            texts = np.array(float_reprs(bits.view(np.float64)), dtype=object)
            strs: list[str] = texts[inverse.ravel()].tolist()
            return strs
    if n < BULK:
        return list(map(float.__repr__, a.tolist()))
    out = np.empty(n, dtype=object)
    done = _decimal_fill(a, _SHORT, out)  # (coordinates, degE7 / 1e7, 0.5, 25.0: short digits)
    mag = np.abs(a)
    with np.errstate(invalid="ignore", divide="ignore"):
        cand = (mag >= 1e-4) & (mag < 1e15) & ~done
        digits = np.floor(np.log10(np.where(cand, mag, 1.0))).astype(np.int64) + 1
    for e in np.unique(digits[cand]).tolist():  # a decimal scale per magnitude: 15 digits
        sel = np.flatnonzero(cand & (digits == e))
        part = np.empty(len(sel), dtype=object)
        exact = _decimal_fill(a[sel], max(1, _SIG - e), part)
        out[sel[exact]] = part[exact]
        done[sel[exact]] = True
    rest = np.flatnonzero(~done)
    if len(rest):
        out[rest] = list(map(float.__repr__, a[rest].tolist()))
    result: list[str] = out.tolist()
    return result


def join_columns(pieces: Sequence[str], columns: Sequence[Sequence[str]]) -> list[str]:
    """Row ``i``: ``pieces[0] + columns[0][i] + pieces[1] + ... + columns[-1][i] + pieces[-1]``.

    ``pieces`` has one more entry than ``columns``; one ``str.join`` per row (several times
    cheaper than ``str.format`` with a template).
    """
    parts: list[Any] = []
    for piece, col in zip(pieces, columns, strict=False):
        parts += (repeat(piece), col)
    parts.append(repeat(pieces[-1]))
    return list(map("".join, zip(*parts, strict=False)))  # (the pieces repeat forever)
