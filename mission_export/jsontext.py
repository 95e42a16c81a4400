"""Readable JSON written fast: containers indented down to a depth, deeper values on one line.

``json.dumps(..., indent=...)`` falls back to the pure-Python encoder, which is several times
slower than the C one; for files with thousands of mission items that is most of the export
time. Here the outer structure is indented and each value below ``depth`` (a mission item, a
polygon, a manifest item entry) is written by the C encoder on a line of its own.
"""

from __future__ import annotations

import json
from typing import Any

__all__ = ["dumps"]


def dumps(obj: Any, depth: int = 3, indent: int = 4, _level: int = 0) -> str:
    """``obj`` as JSON text (no NaN allowed, non-ASCII kept), indented ``depth`` levels deep."""
    if _level >= depth or not isinstance(obj, dict | list) or not obj:
        return json.dumps(obj, allow_nan=False, ensure_ascii=False)
    pad = " " * (indent * (_level + 1))
    end = " " * (indent * _level)
    if isinstance(obj, dict):
        parts = [
            f"{pad}{json.dumps(str(k), ensure_ascii=False)}: {dumps(v, depth, indent, _level + 1)}"
            for k, v in obj.items()
        ]
        return "{\n" + ",\n".join(parts) + "\n" + end + "}"
    parts = [pad + dumps(v, depth, indent, _level + 1) for v in obj]
    return "[\n" + ",\n".join(parts) + "\n" + end + "]"
