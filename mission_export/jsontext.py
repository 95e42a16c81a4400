"""Readable JSON written fast: containers indented down to a depth, deeper values on one line.

``json.dumps(..., indent=...)`` falls back to the pure-Python encoder, which is several times
slower than the C one; for files with thousands of mission items that is most of the export
time. Here the outer structure is indented and each value below ``depth`` (a mission item, a
polygon, a manifest item entry) is written by the C encoder on a line of its own. The text is
exactly what ``json.dumps(value, allow_nan=False, ensure_ascii=False)`` gives for each of those
values; the encoder is made once, not once per value.

A long list of flat records (a manifest's item entries: dicts of numbers and strings) is
written column by column by :func:`encode_rows`: the numbers of the columns are turned to text
together, each distinct one once (:mod:`mission_export.numtext`), and each row is one string
join. The text stays exactly what the encoder writes per value. Nested values (GeoJSON
features, polygons) stay with the C encoder, which walks them faster than columns can be
pulled out of them.
"""

from __future__ import annotations

import json
import json.encoder
from collections.abc import Callable, Sequence
from itertools import chain
from operator import itemgetter
from typing import Any

import numpy as np

from .numtext import float_reprs, join_columns

__all__ = ["RawJson", "dumps", "encode_rows", "encode_value"]


def _not_serializable(o: Any) -> Any:
    raise TypeError(f"Object of type {o.__class__.__name__} is not JSON serializable")


def _make_encoder() -> Callable[[Any], str]:
    """``json.dumps(value, allow_nan=False, ensure_ascii=False)`` without its per-call setup."""
    make = getattr(json.encoder, "c_make_encoder", None)
    if make is None:  # no C accelerator: the standard encoder, made once
        return json.JSONEncoder(allow_nan=False, ensure_ascii=False).encode
    # markers None: no circular-reference bookkeeping (the documents here are trees).
    c_encode = make(
        None,
        _not_serializable,
        json.encoder.encode_basestring,
        None,
        ": ",
        ", ",
        False,
        False,
        False,
    )

    def encode(value: Any) -> str:
        return "".join(c_encode(value, 0))

    return encode


encode_value = _make_encoder()
"""One value as compact JSON text (``", "`` and ``": "`` separators, no NaN, non-ASCII kept)."""

_encode_key = json.encoder.encode_basestring


#: Below this many values a column is not worth its setup: the encoder writes them one by one.
_MIN_ROWS = 16
#: Lists up to this long are written with one template per length (longer: joined per list).
_MAX_TEMPLATE = 16


def encode_rows(values: Sequence[Any]) -> list[str]:
    """``[encode_value(v) for v in values]``, written column by column.

    Values are grouped by type; dicts of one key sequence (string keys) become one template
    and a column per key, lists of one length a column of their elements, floats, ints and
    strings are written per column; anything else (tuples, subclasses, numpy scalars, odd
    keys) goes to the encoder as it is. Non-finite floats raise ``ValueError`` as the encoder
    does.
    """
    n = len(values)
    if n < _MIN_ROWS:
        return list(map(encode_value, values))
    types = set(map(type, values))
    if len(types) == 1:
        return _uniform(values, types.pop())
    groups: dict[type, list[int]] = {t: [] for t in types}
    for i, v in enumerate(values):
        groups[type(v)].append(i)
    out: list[str] = [""] * n
    for t, idx in groups.items():
        sub = [values[i] for i in idx]
        for i, text in zip(idx, _uniform(sub, t), strict=True):
            out[i] = text
    return out


def _uniform(values: Sequence[Any], kind: type) -> list[str]:
    """:func:`encode_rows` of values all of exactly type ``kind``."""
    if kind is float:
        a = np.array(values, dtype=np.float64)
        if not np.isfinite(a).all():
            return list(map(encode_value, values))  # raises as the encoder does
        return float_reprs(a)
    if kind is int:
        return list(map(int.__repr__, values))
    if kind is str:
        return list(map(_encode_key, values))
    if kind is bool:
        return ["true" if v else "false" for v in values]
    if kind is type(None):
        return ["null"] * len(values)
    if kind is dict:
        return _by_shape(values, tuple, _dict_rows)
    if kind is list:
        return _by_shape(values, _list_shape, _list_rows)
    return list(map(encode_value, values))


def _by_shape(
    values: Sequence[Any],
    shape: Callable[[Any], Any],
    render: Callable[[Sequence[Any], Any], list[str]],
) -> list[str]:
    """Render values grouped by ``shape`` (dict keys, list length), in their order."""
    shapes = list(map(shape, values))
    kinds = set(shapes)
    if len(kinds) == 1:
        return render(values, kinds.pop())
    groups: dict[Any, list[int]] = {k: [] for k in kinds}
    for i, k in enumerate(shapes):
        groups[k].append(i)
    out: list[str] = [""] * len(values)
    for k, idx in groups.items():
        sub = [values[i] for i in idx]
        texts = render(sub, k) if len(sub) >= _MIN_ROWS else list(map(encode_value, sub))
        for i, text in zip(idx, texts, strict=True):
            out[i] = text
    return out


def _list_shape(v: list[Any]) -> int:
    """A list's length, or -1 for every list too long for one template."""
    n = len(v)
    return n if n <= _MAX_TEMPLATE else -1


def _dict_rows(rows: Sequence[dict[Any, Any]], keys: tuple[Any, ...]) -> list[str]:
    """Dicts with the same keys in the same order: one column per key, joined row by row.

    The float columns are written together, each distinct number once (an item's arrival
    and departure times are often the same, and the next item's).
    """
    if not keys:
        return ["{}"] * len(rows)
    if not all(type(k) is str for k in keys):  # the encoder's own key conversions
        return list(map(encode_value, rows))
    columns = [list(map(itemgetter(k), rows)) for k in keys]
    texts: list[list[str] | None] = [None] * len(columns)
    floats = [j for j, c in enumerate(columns) if set(map(type, c)) == {float}]
    if floats:
        a = np.array([columns[j] for j in floats], dtype=np.float64)
        if np.isfinite(a).all():
            flat = float_reprs(a.ravel(), dedupe=True)
            for i, j in enumerate(floats):
                texts[j] = flat[i * len(rows) : (i + 1) * len(rows)]
    cols = [encode_rows(c) if t is None else t for c, t in zip(columns, texts, strict=True)]
    heads = [("{" if j == 0 else ", ") + _encode_key(k) + ": " for j, k in enumerate(keys)]
    return join_columns([*heads, "}"], cols)


def _list_rows(rows: Sequence[list[Any]], length: int) -> list[str]:
    """Lists of one ``length`` (-1: long lists of any length): their elements as one column."""
    if length == 0:
        return ["[]"] * len(rows)
    flat = encode_rows(list(chain.from_iterable(rows)))
    if length > 0:
        pieces = ["[", *([", "] * (length - 1)), "]"]
        return join_columns(pieces, [flat[j::length] for j in range(length)])
    ends = np.cumsum([len(r) for r in rows]).tolist()
    return ["[" + ", ".join(flat[a:b]) + "]" for a, b in zip([0, *ends], ends, strict=False)]


class RawJson(str):
    """JSON text made elsewhere (e.g. a mission item rendered directly), written as it is."""

    __slots__ = ()


def _flat_records(values: list[Any]) -> bool:
    """Whether ``values`` are many dicts of plain values (no nested lists or dicts).

    Such lists (a manifest's item entries) are written faster by :func:`encode_rows`; nested
    values (GeoJSON features, polygons) are not: the C encoder walks those faster than
    columns can be pulled out of them.
    """
    if len(values) < _MIN_ROWS or set(map(type, values)) != {dict}:
        return False
    inner = set(map(type, chain.from_iterable(map(dict.values, values))))
    return not inner & {dict, list, tuple, RawJson}


def dumps(obj: Any, depth: int = 3, indent: int = 4, _level: int = 0) -> str:
    """``obj`` as JSON text (no NaN allowed, non-ASCII kept), indented ``depth`` levels deep."""
    if isinstance(obj, RawJson):
        return str(obj)
    if _level >= depth or not isinstance(obj, dict | list) or not obj:
        return encode_value(obj)
    pad = " " * (indent * (_level + 1))
    end = " " * (indent * _level)
    deeper = _level + 1
    if isinstance(obj, dict):
        parts = [
            f"{pad}{_encode_key(str(k))}: {dumps(v, depth, indent, deeper)}" for k, v in obj.items()
        ]
    elif deeper >= depth:  # a list of leaves: no recursion per element
        if _flat_records(obj):
            return "[\n" + pad + (",\n" + pad).join(encode_rows(obj)) + "\n" + end + "]"
        parts = [pad + (v if isinstance(v, RawJson) else encode_value(v)) for v in obj]
    else:
        parts = [pad + dumps(v, depth, indent, deeper) for v in obj]
    return (
        ("{\n" if isinstance(obj, dict) else "[\n")
        + ",\n".join(parts)
        + "\n"
        + end
        + ("}" if isinstance(obj, dict) else "]")
    )
