"""Readable JSON written fast: containers indented down to a depth, deeper values on one line.

``json.dumps(..., indent=...)`` falls back to the pure-Python encoder, which is several times
slower than the C one; for files with thousands of mission items that is most of the export
time. Here the outer structure is indented and each value below ``depth`` (a mission item, a
polygon, a manifest item entry) is written by the C encoder on a line of its own. The text is
exactly what ``json.dumps(value, allow_nan=False, ensure_ascii=False)`` gives for each of those
values; the encoder is made once, not once per value.
"""

from __future__ import annotations

import json
import json.encoder
from collections.abc import Callable
from typing import Any

__all__ = ["RawJson", "dumps", "encode_value"]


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


class RawJson(str):
    """JSON text made elsewhere (e.g. a mission item rendered directly), written as it is."""

    __slots__ = ()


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
