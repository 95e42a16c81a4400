"""The one exception hierarchy of gcsplan and mission_export.

Every error a user can cause derives from :class:`GcsplanError`. Its message is
one line that names the file, the item (feature id or index, key, UAV, vehicle)
and what is wrong; the CLI prints exactly that line and exits with status 2.
"""

from __future__ import annotations

import difflib
from collections.abc import Iterable

__all__ = [
    "ExportError",
    "FormatError",
    "GcsplanError",
    "GnssError",
    "LinkError",
    "ParameterError",
    "PlanningError",
    "ScenarioError",
    "check_option",
    "suggest",
]


class GcsplanError(Exception):
    """Base class of every error caused by user input or by the environment."""


class ScenarioError(GcsplanError):
    """A scenario folder, its TOML, GeoJSON or OSM data is missing or invalid."""


class ParameterError(GcsplanError, ValueError):
    """A parameter object was given a value outside its allowed range."""


class PlanningError(GcsplanError):
    """The planner cannot produce a plan that meets every rule and limit."""


class GnssError(GcsplanError):
    """GNSS constellation data or a visibility request is invalid."""


class FormatError(GcsplanError):
    """A mission file (.plan, .waypoints, setpoints CSV, manifest, plan JSON) is malformed."""


class ExportError(GcsplanError):
    """An export cannot be written (output folder not empty, bad option, ...)."""


class LinkError(GcsplanError):
    """A MAVLink link or transfer failed (timeout, refusal, mismatch)."""


def suggest(word: str, valid: Iterable[str]) -> str:
    """Return ``" (did you mean 'x'?)"`` for the nearest valid word, or ``""``."""
    close = difflib.get_close_matches(word, list(valid), n=1, cutoff=0.5)
    return f" (did you mean {close[0]!r}?)" if close else ""


def check_option(name: str, value: str, valid: Iterable[str]) -> str:
    """Return ``value`` if it is one of ``valid``; else raise ParameterError listing them."""
    options = list(valid)
    if value not in options:
        listed = ", ".join(repr(v) for v in options)
        raise ParameterError(
            f"{name}: expected one of {listed}, got {value!r}{suggest(value, options)}"
        )
    return value
