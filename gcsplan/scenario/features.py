"""Read and check a scenario's GeoJSON feature file (lon/lat, before any projection).

Every feature has a ``kind`` property; each kind has its geometry type and its
properties (see ``KINDS``). Errors name the file, the feature by index
(``features[3]``) and id, and what is wrong. Polygons that are not valid
(self-intersecting rings, for example) are refused, not repaired: they are drawn
by the user, who can fix them, and a guessed no-fly boundary is not safe.
"""

from __future__ import annotations

import json
import math
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import shapely
from shapely.geometry import Point, Polygon, shape
from shapely.validation import explain_validity

from ..errors import ScenarioError, suggest

__all__ = ["KINDS", "Feature", "FeatureSet", "read_features"]


@dataclass(frozen=True)
class _Schema:
    geometry: tuple[str, ...]
    required: tuple[str, ...]
    optional: dict[str, Any]


_COMMON = {"kind": None, "name": None, "description": None}

KINDS: dict[str, _Schema] = {
    "target": _Schema(("Point",), ("id", "alt"), {"service_time": 0.0}),
    "depot": _Schema(("Point",), (), {"alt": 0.0, "id": "depot"}),
    "no_fly": _Schema(("Polygon", "MultiPolygon"), ("ceiling",), {"floor": 0.0, "id": None}),
    "challenging": _Schema(
        ("Polygon",),
        ("id", "ceiling", "fathers"),
        {"floor": 0.0, "origin": "user", "derived_at": None},
    ),
    "building": _Schema(("Polygon", "MultiPolygon"), ("height",), {"min_height": 0.0, "id": None}),
}
"""Feature kinds: geometry types, required properties, optional properties with defaults."""


@dataclass(frozen=True)
class Feature:
    """One checked feature: kind, properties (defaults filled), lon/lat geometry."""

    index: int
    kind: str
    props: dict[str, Any]
    geometry: Point | Polygon | shapely.MultiPolygon
    label: str
    """How messages name it: ``"features[3] (target 't3')"``."""

    @property
    def id(self) -> str | None:
        """The feature's id (a string) or None."""
        value = self.props.get("id")
        return None if value is None else str(value)


@dataclass(frozen=True)
class FeatureSet:
    """The features of one file, by kind, in file order."""

    path: Path
    features: tuple[Feature, ...] = ()
    by_kind: dict[str, list[Feature]] = field(default_factory=dict)

    def of(self, kind: str) -> list[Feature]:
        """Features of one kind."""
        return self.by_kind.get(kind, [])


def _number(
    where: str, key: str, value: Any, *, minimum: float | None = None, strict: bool = False
) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
        raise ScenarioError(f"{where}: property {key!r} must be a number, got {value!r}")
    if minimum is not None and (value <= minimum if strict else value < minimum):
        bound = f"> {minimum:g}" if strict else f">= {minimum:g}"
        raise ScenarioError(f"{where}: property {key!r} must be {bound}, got {value!r}")
    return float(value)


def _check_position(where: str, pos: Any) -> None:
    if not isinstance(pos, list | tuple) or len(pos) not in (2, 3):
        raise ScenarioError(
            f"{where}: a position must be [lon, lat] or [lon, lat, alt], got {pos!r}"
        )
    for v in pos:
        if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v):
            raise ScenarioError(f"{where}: a coordinate must be a number, got {v!r}")
    lon, lat = pos[0], pos[1]
    if not -90.0 <= lat <= 90.0:
        hint = " (GeoJSON order is [lon, lat]; are they swapped?)" if -90 <= lon <= 90 else ""
        raise ScenarioError(f"{where}: latitude {lat} is outside -90..90{hint}")
    if not -180.0 <= lon <= 180.0:
        raise ScenarioError(f"{where}: longitude {lon} is outside -180..180")


def _check_rings(where: str, rings: Any) -> None:
    if not isinstance(rings, list) or not rings:
        raise ScenarioError(f"{where}: a polygon needs a list of rings, got {rings!r}")
    for r, ring in enumerate(rings):
        if not isinstance(ring, list) or len(ring) < 4:
            raise ScenarioError(
                f"{where}: ring {r} needs at least 4 positions (closed), got "
                f"{len(ring) if isinstance(ring, list) else ring!r}"
            )
        for pos in ring:
            _check_position(where, pos)
        if list(ring[0][:2]) != list(ring[-1][:2]):
            raise ScenarioError(
                f"{where}: ring {r} is not closed (first and last positions differ)"
            )


def _reason(g: shapely.Geometry) -> str:
    """shapely's validity reason, e.g. ``"self-intersection at lon 25.002, lat 60.0005"``."""
    text = explain_validity(g)
    m = re.match(r"^(.*)\[([-0-9.e]+) ([-0-9.e]+)\]$", text)
    if not m:
        return text
    return f"{m.group(1).lower()} at lon {float(m.group(2)):g}, lat {float(m.group(3)):g}"


_NAMES = {"challenging": "challenging zone", "no_fly": "no-fly zone"}


def _geometry(where: str, kind: str, geom: Any) -> Point | Polygon | shapely.MultiPolygon:
    allowed = KINDS[kind].geometry
    if not isinstance(geom, dict) or "type" not in geom:
        raise ScenarioError(f"{where}: missing geometry (a {' or '.join(allowed)} is needed)")
    gtype = geom["type"]
    if gtype not in allowed:
        raise ScenarioError(
            f"{where}: a {_NAMES.get(kind, kind)} needs a {' or '.join(allowed)} geometry, "
            f"got {gtype!r}"
        )
    coords = geom.get("coordinates")
    if gtype == "Point":
        _check_position(where, coords)
    elif gtype == "Polygon":
        _check_rings(where, coords)
    else:
        if not isinstance(coords, list) or not coords:
            raise ScenarioError(f"{where}: a MultiPolygon needs a list of polygons")
        for rings in coords:
            _check_rings(where, rings)
    g = shape({"type": gtype, "coordinates": coords})
    if gtype != "Point":
        g = shapely.force_2d(g)
        if not g.is_valid:
            raise ScenarioError(f"{where}: polygon is not valid: {_reason(g)}; fix the ring")
        if g.area <= 0:
            raise ScenarioError(f"{where}: polygon has zero area")
    return g


def _feature(path: Path, index: int, raw: Any) -> Feature:
    where = f"{path}: features[{index}]"
    if not isinstance(raw, dict) or raw.get("type") != "Feature":
        raise ScenarioError(f"{where}: expected a GeoJSON Feature object")
    props = raw.get("properties")
    if not isinstance(props, dict):
        raise ScenarioError(f"{where}: missing 'properties' (every feature needs a 'kind')")
    kind = props.get("kind")
    if kind is None:
        raise ScenarioError(f"{where}: missing property 'kind' (one of {', '.join(KINDS)})")
    if kind not in KINDS:
        raise ScenarioError(
            f"{where}: unknown kind {kind!r}{suggest(str(kind), KINDS)}; "
            f"expected one of {', '.join(KINDS)}"
        )
    schema = KINDS[kind]
    if "id" in schema.required or "id" in schema.optional:
        if "id" not in props and raw.get("id") is not None:
            props = {**props, "id": raw["id"]}
    pid = props.get("id")
    label = (
        f"features[{index}] ({kind} {str(pid)!r})"
        if pid is not None
        else f"features[{index}] ({kind})"
    )
    where = f"{path}: {label}"
    valid = [*schema.required, *schema.optional, *_COMMON]
    for key in props:
        if key not in valid:
            raise ScenarioError(f"{where}: unknown property {key!r}{suggest(key, valid)}")
    for key in schema.required:
        if key not in props:
            raise ScenarioError(f"{where}: missing property {key!r}")
    out: dict[str, Any] = {**schema.optional, **props}
    if "id" in out and out["id"] is not None:
        if (
            isinstance(out["id"], bool)
            or not isinstance(out["id"], str | int)
            or str(out["id"]) == ""
        ):
            raise ScenarioError(
                f"{where}: property 'id' must be a non-empty string, got {out['id']!r}"
            )
        out["id"] = str(out["id"])
    for key in ("name", "description"):
        if key in out and not isinstance(out[key], str):
            raise ScenarioError(f"{where}: property {key!r} must be a string")
    _check_values(where, kind, out)
    return Feature(index, kind, out, _geometry(where, kind, raw.get("geometry")), label)


def _check_values(where: str, kind: str, p: dict[str, Any]) -> None:
    if kind in ("target", "depot"):
        p["alt"] = _number(where, "alt", p["alt"], minimum=0.0)
    if kind == "target":
        p["service_time"] = _number(where, "service_time", p["service_time"], minimum=0.0)
    if kind in ("no_fly", "challenging"):
        p["floor"] = _number(where, "floor", p["floor"], minimum=0.0)
        p["ceiling"] = _number(where, "ceiling", p["ceiling"], minimum=0.0, strict=True)
        if p["ceiling"] <= p["floor"]:
            raise ScenarioError(
                f"{where}: ceiling ({p['ceiling']:g} m) must be above floor ({p['floor']:g} m)"
            )
    if kind == "challenging":
        f = p["fathers"]
        if isinstance(f, bool) or not isinstance(f, int) or f < 1:
            raise ScenarioError(f"{where}: property 'fathers' must be an integer >= 1, got {f!r}")
        if p["origin"] not in ("user", "derived"):
            raise ScenarioError(
                f"{where}: property 'origin' must be 'user' or 'derived', got {p['origin']!r}"
            )
        if p["derived_at"] is not None and not isinstance(p["derived_at"], str):
            raise ScenarioError(f"{where}: property 'derived_at' must be a UTC time string")
    if kind == "building":
        p["height"] = _number(where, "height", p["height"], minimum=0.0, strict=True)
        p["min_height"] = _number(where, "min_height", p["min_height"], minimum=0.0)
        if p["min_height"] >= p["height"]:
            raise ScenarioError(
                f"{where}: min_height ({p['min_height']:g} m) must be below "
                f"height ({p['height']:g} m)"
            )


_WGS84_NAMES = ("CRS84", "EPSG::4326", "EPSG:4326", "4326")


def _check_crs(path: Path, crs: Any) -> None:
    """Refuse the old GeoJSON ``crs`` member when it names anything but WGS84 lon/lat."""
    if crs is None:
        return
    name = crs.get("properties", {}).get("name", "") if isinstance(crs, dict) else str(crs)
    if not any(str(name).upper().endswith(w) for w in _WGS84_NAMES):
        raise ScenarioError(
            f"{path}: coordinates are in {name!r}; GeoJSON features must be WGS84 lon/lat "
            "(export again as EPSG:4326)"
        )


def read_features(path: Path) -> FeatureSet:
    """Read and check a GeoJSON FeatureCollection of scenario features.

    Raises
    ------
    ScenarioError
        Missing or malformed file, unknown kind or property, wrong geometry type,
        out-of-range coordinate or value, invalid polygon, duplicate id.
    """
    if not path.is_file():
        raise ScenarioError(f"{path}: features file not found")
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except json.JSONDecodeError as exc:
        raise ScenarioError(
            f"{path}: not valid JSON: {exc.msg} at line {exc.lineno} column {exc.colno}"
        ) from None
    except UnicodeDecodeError:
        raise ScenarioError(f"{path}: not UTF-8 text") from None
    except OSError as exc:
        raise ScenarioError(f"{path}: cannot read: {exc.strerror}") from None
    if not isinstance(data, dict) or data.get("type") != "FeatureCollection":
        raise ScenarioError(f"{path}: expected a GeoJSON FeatureCollection at the top level")
    _check_crs(path, data.get("crs"))
    raw = data.get("features")
    if not isinstance(raw, list):
        raise ScenarioError(f"{path}: 'features' must be a list")
    if not raw:
        raise ScenarioError(
            f"{path}: no features; a scenario needs at least a depot and one target"
        )
    features = tuple(_feature(path, i, f) for i, f in enumerate(raw))
    by_kind: dict[str, list[Feature]] = {}
    for f in features:
        by_kind.setdefault(f.kind, []).append(f)
    for kind in ("target", "challenging", "no_fly", "building"):
        seen: dict[str, Feature] = {}
        for f in by_kind.get(kind, []):
            if f.id is None:
                continue
            if f.id in seen:
                raise ScenarioError(
                    f"{path}: {f.label}: duplicate {kind} id {f.id!r} "
                    f"(also features[{seen[f.id].index}])"
                )
            seen[f.id] = f
    return FeatureSet(path, features, by_kind)
