"""Read and check ``scenario.toml``: top-level keys, ``[origin]``, ``[fleet]``, ``[planning]``."""

from __future__ import annotations

import math
import tomllib
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from ..errors import ParameterError, ScenarioError, suggest
from .model import FleetParams, PlanningParams

__all__ = ["DEFAULT_AREA_MARGIN", "TOP_LEVEL_KEYS", "ScenarioConfig", "read_config"]

DEFAULT_AREA_MARGIN = 50.0
"""Metres added on every side of the features' bounding box to make the area of interest."""

TOP_LEVEL_KEYS = (
    "name",
    "description",
    "osm",
    "features",
    "ground_alt_amsl",
    "default_building_height",
    "area_margin",
    "origin",
    "attribution",
    "fleet",
    "planning",
)


@dataclass(frozen=True)
class ScenarioConfig:
    """The checked contents of ``scenario.toml``; paths resolved against its folder."""

    path: Path
    name: str
    description: str
    osm: Path | None
    features: Path
    ground_alt_amsl: float
    default_building_height: float
    area_margin: float
    origin: tuple[float, float] | None
    """(lat, lon) degrees, or None for the depot."""
    attribution: str | None
    fleet: FleetParams
    planning: PlanningParams


def _string(path: Path, key: str, value: Any) -> str:
    if not isinstance(value, str) or not value.strip():
        raise ScenarioError(f"{path}: {key!r} must be a non-empty string, got {value!r}")
    return value


def _float(
    path: Path, key: str, value: Any, minimum: float | None = None, strict: bool = False
) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
        raise ScenarioError(f"{path}: {key!r} must be a number, got {value!r}")
    if minimum is not None and (value <= minimum if strict else value < minimum):
        raise ScenarioError(
            f"{path}: {key!r} must be {'>' if strict else '>='} {minimum:g}, got {value!r}"
        )
    return float(value)


def _file(path: Path, key: str, value: Any) -> Path:
    rel = Path(_string(path, key, value))
    full = rel if rel.is_absolute() else path.parent / rel
    if not full.is_file():
        raise ScenarioError(f"{path}: {key} = {value!r}: file not found ({full})")
    return full


def _table(path: Path, key: str, value: Any) -> dict[str, Any]:
    if not isinstance(value, dict):
        raise ScenarioError(f"{path}: {key!r} must be a table ([{key}]), got {value!r}")
    return value


def _origin(path: Path, value: Any) -> tuple[float, float]:
    table = _table(path, "origin", value)
    for key in table:
        if key not in ("lat", "lon"):
            raise ScenarioError(
                f"{path}: [origin]: unknown key {key!r}{suggest(key, ['lat', 'lon'])}"
            )
    for key in ("lat", "lon"):
        if key not in table:
            raise ScenarioError(f"{path}: [origin]: missing key {key!r}")
    lat = _float(path, "origin.lat", table["lat"])
    lon = _float(path, "origin.lon", table["lon"])
    if not -90 <= lat <= 90:
        raise ScenarioError(f"{path}: [origin]: lat {lat} is outside -90..90")
    if not -180 <= lon <= 180:
        raise ScenarioError(f"{path}: [origin]: lon {lon} is outside -180..180")
    return lat, lon


def read_config(path: Path) -> ScenarioConfig:
    """Parse and check a ``scenario.toml``.

    Raises
    ------
    ScenarioError
        Missing file, malformed TOML, unknown or missing key, bad value; the
        message names the file and the key.
    """
    if not path.is_file():
        raise ScenarioError(f"{path}: scenario file not found")
    try:
        data = tomllib.loads(path.read_text(encoding="utf-8"))
    except tomllib.TOMLDecodeError as exc:
        raise ScenarioError(f"{path}: malformed TOML: {exc}") from None
    except UnicodeDecodeError:
        raise ScenarioError(f"{path}: not UTF-8 text") from None
    except OSError as exc:
        raise ScenarioError(f"{path}: cannot read: {exc.strerror}") from None
    for key in data:
        if key not in TOP_LEVEL_KEYS:
            raise ScenarioError(f"{path}: unknown key {key!r}{suggest(key, TOP_LEVEL_KEYS)}")
    for key in ("name", "fleet"):
        if key not in data:
            raise ScenarioError(f"{path}: missing key {key!r}")
    try:
        fleet = FleetParams.from_dict(_table(path, "fleet", data["fleet"]), f"{path}: [fleet]")
        planning = PlanningParams.from_dict(
            _table(path, "planning", data.get("planning", {})), f"{path}: [planning]"
        )
    except ParameterError as exc:
        raise ScenarioError(str(exc)) from None
    return ScenarioConfig(
        path=path,
        name=_string(path, "name", data["name"]),
        description=str(data.get("description", "")),
        osm=_file(path, "osm", data["osm"]) if "osm" in data else None,
        features=_file(path, "features", data.get("features", "features.geojson")),
        ground_alt_amsl=_float(path, "ground_alt_amsl", data.get("ground_alt_amsl", 0.0)),
        default_building_height=_float(
            path, "default_building_height", data.get("default_building_height", 10.0), 0.0, True
        ),
        area_margin=_float(path, "area_margin", data.get("area_margin", DEFAULT_AREA_MARGIN), 0.0),
        origin=_origin(path, data["origin"]) if "origin" in data else None,
        attribution=_string(path, "attribution", data["attribution"])
        if "attribution" in data
        else None,
        fleet=fleet,
        planning=planning,
    )
