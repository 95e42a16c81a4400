"""Write derived challenging zones into a scenario's GeoJSON feature file.

Derived zones become ``challenging`` features (lon/lat, RFC 7946 ring order)
whose ``description`` starts with :data:`DERIVED_MARK` and names the mission
time. Features derived by an earlier run are replaced; every other feature is
kept exactly as it was parsed, in the same order. The file is written to a
temporary name and renamed, so a failure never leaves half a file.
"""

from __future__ import annotations

import json
import os
from collections.abc import Sequence
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

import numpy as np
from shapely.geometry import Polygon
from shapely.geometry.polygon import orient

from ..errors import ScenarioError
from ..planning.plan_io import atomic_write_text
from ..scenario.model import ChallengingZone, Scenario

__all__ = ["DERIVED_MARK", "derived_ids", "features_path", "write_zones_geojson"]

DERIVED_MARK = "derived by gcsplan gnss"
"""How a derived zone's ``description`` starts; the next run recognises its own zones by it."""

_DECIMALS = 9
"""Decimal places of lon/lat written (1e-9 deg is 0.1 mm)."""


def features_path(scenario: Scenario) -> Path:
    """The GeoJSON feature file of a loaded scenario (from its ``scenario.toml``)."""
    toml = scenario.directory / "scenario.toml"
    if toml.is_file():
        from ..scenario.config import read_config

        return Path(read_config(toml).features)
    return scenario.directory / "features.geojson"


def _read(path: Path) -> dict[str, Any]:
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise ScenarioError(f"{path}: features file not found") from None
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise ScenarioError(f"{path}: not valid GeoJSON ({exc})") from None
    if not isinstance(data, dict) or not isinstance(data.get("features"), list):
        raise ScenarioError(f"{path}: expected a GeoJSON FeatureCollection with a 'features' list")
    return data


def _is_derived(feature: Any) -> bool:
    props = feature.get("properties") if isinstance(feature, dict) else None
    if not isinstance(props, dict) or props.get("kind") != "challenging":
        return False
    return props.get("origin") == "derived" or str(props.get("description", "")).startswith(
        DERIVED_MARK
    )


def derived_ids(path: Path) -> set[str]:
    """Ids of the challenging features in ``path`` that an earlier run derived."""
    if not path.is_file():
        return set()
    return {
        str(f["properties"].get("id"))
        for f in _read(path)["features"]
        if _is_derived(f) and f["properties"].get("id") is not None
    }


def _ring(scenario: Scenario, coords: Any) -> list[list[float]]:
    xy = np.asarray(coords, dtype=float)[:, :2]
    enu = np.column_stack([xy, np.zeros(len(xy))])
    lat, lon, _ = scenario.frame.to_geodetic(enu)
    return [
        [round(float(lo), _DECIMALS), round(float(la), _DECIMALS)]
        for lo, la in zip(lon, lat, strict=True)
    ]


def _feature(scenario: Scenario, zone: ChallengingZone, when: str, extra: str) -> dict[str, Any]:
    poly = orient(zone.footprint, sign=1.0)  # exterior counter-clockwise (RFC 7946)
    rings = [_ring(scenario, poly.exterior.coords)]
    rings += [_ring(scenario, r.coords) for r in poly.interiors]
    description = f"{DERIVED_MARK} for {when}" + (f"; {extra}" if extra else "")
    return {
        "type": "Feature",
        "properties": {
            "kind": "challenging",
            "id": zone.id,
            "name": f"GNSS-derived zone {zone.id}",
            "description": description,
            "floor": zone.floor,
            "ceiling": zone.ceiling,
            "fathers": zone.fathers,
            "origin": "derived",
            "derived_at": when,
        },
        "geometry": {"type": "Polygon", "coordinates": rings},
    }


def write_zones_geojson(
    scenario: Scenario,
    zones: Sequence[ChallengingZone],
    time: datetime,
    notes: Sequence[str] | None = None,
    path: Path | None = None,
) -> Path:
    """Add derived ``zones`` to the scenario's GeoJSON file, replacing earlier derived ones.

    Parameters
    ----------
    scenario : Scenario
        Gives the frame (ENU -> lon/lat) and the file.
    zones : sequence of ChallengingZone
        The derived zones (footprints in local ENU metres).
    time : datetime
        The mission time they were derived for (recorded in each description).
    notes : sequence of str, optional
        One note per zone appended to its description (worst cell, sensor).
    path : Path, optional
        The file; default the scenario's features file.

    Returns
    -------
    Path
        The file written.
    """
    target = Path(path) if path is not None else features_path(scenario)
    data = _read(target)
    for z in zones:
        if not isinstance(z.footprint, Polygon) or z.footprint.is_empty:
            raise ScenarioError(f"{target}: derived zone {z.id!r} has no polygon footprint")
    when = time.astimezone(UTC).strftime("%Y-%m-%dT%H:%M:%SZ")
    extras = list(notes) if notes is not None else [""] * len(zones)
    kept = [f for f in data["features"] if not _is_derived(f)]
    taken = {
        str(f["properties"]["id"])
        for f in kept
        if isinstance(f, dict)
        and isinstance(f.get("properties"), dict)
        and f["properties"].get("kind") == "challenging"
        and f["properties"].get("id") is not None
    }
    clash = [z.id for z in zones if z.id in taken]
    if clash:
        raise ScenarioError(f"{target}: derived zone id {clash[0]!r} is already a user zone's id")
    new = [_feature(scenario, z, when, e) for z, e in zip(zones, extras, strict=True)]
    out = {**data, "features": [*kept, *new]}
    mode = target.stat().st_mode & 0o777
    atomic_write_text(target, json.dumps(out, indent=1, ensure_ascii=False) + "\n")
    os.chmod(target, mode)
    return target
