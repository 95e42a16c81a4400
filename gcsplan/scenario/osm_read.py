"""Parse OSM XML or PBF into building and part footprints (lon/lat), with pyosmium.

Closed ways tagged ``building`` or ``building:part`` become polygons from their
node locations; multipolygon relations so tagged are assembled from their member
ways with shapely (outer faces minus inner faces), which also copes with rings
split over several ways. Invalid rings are kept as they are here and repaired
later, in metres. Objects that cannot give a ring (unclosed way, missing nodes or
members) are listed so the caller can report them.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path

import osmium
import shapely
from shapely.geometry import LineString, Polygon
from shapely.geometry.base import BaseGeometry

from ..errors import ScenarioError

__all__ = ["OsmAreas", "read_osm_areas"]

_TAGS = (
    "building",
    "building:part",
    "height",
    "min_height",
    "building:levels",
    "building:min_level",
    "roof:levels",
    "roof:height",
    "location",
)
"""The tags the height rules read; the others are not kept."""


@dataclass
class _Area:
    source: str
    tags: dict[str, str]
    geom: BaseGeometry
    is_part: bool


@dataclass(frozen=True)
class OsmAreas:
    """Building and part footprints as read from an OSM file, lon/lat geometry."""

    path: Path
    areas: tuple[_Area, ...]
    unassembled: tuple[str, ...]
    """Building ways/relations that gave no ring (unclosed, missing nodes or members)."""


def _is_on(tags: Mapping[str, str], key: str) -> bool:
    return tags.get(key, "no") not in ("no", "")


def _wanted(tags: osmium.osm.TagList) -> dict[str, str] | None:
    """The height-relevant tags of a building or part, or None if it is not one we keep."""
    kept = {k: tags[k] for k in _TAGS if k in tags}
    if not (_is_on(kept, "building") or _is_on(kept, "building:part")):
        return None
    if kept.get("location") == "underground" or kept.get("building") == "underground":
        return None
    return kept


def _relations(path: Path) -> dict[int, tuple[dict[str, str], list[tuple[int, str]]]]:
    """Building multipolygon relations: id -> (tags, [(member way id, role)])."""
    out: dict[int, tuple[dict[str, str], list[tuple[int, str]]]] = {}
    for rel in osmium.FileProcessor(str(path), osmium.osm.RELATION):
        if not isinstance(rel, osmium.osm.Relation) or rel.tags.get("type") != "multipolygon":
            continue
        tags = _wanted(rel.tags)
        if tags is not None:
            out[rel.id] = (tags, [(m.ref, m.role) for m in rel.members if m.type == "w"])
    return out


def _assemble(lines: list[LineString]) -> BaseGeometry:
    """The union of the faces the lines enclose (rings may span several lines)."""
    if not lines:
        return Polygon()
    noded = shapely.union_all(lines)
    return shapely.union_all(shapely.get_parts(shapely.polygonize([noded])))


def read_osm_areas(path: str | Path) -> OsmAreas:
    """Parse an OSM XML or PBF file into building and part footprints (lon/lat).

    Raises
    ------
    ScenarioError
        The file is missing or is not readable OSM data.
    """
    path = Path(path)
    if not path.is_file():
        raise ScenarioError(f"{path}: OSM file not found")
    areas: list[_Area] = []
    skipped: list[str] = []
    try:
        relations = _relations(path)
        members = {ref for _, refs in relations.values() for ref, _ in refs}
        member_lines: dict[int, LineString] = {}
        entities = osmium.osm.NODE | osmium.osm.WAY
        for obj in osmium.FileProcessor(str(path), entities).with_locations():
            if not isinstance(obj, osmium.osm.Way):
                continue
            tags = _wanted(obj.tags)
            if tags is None and obj.id not in members:
                continue
            nodes = obj.nodes
            if not all(n.location.valid() for n in nodes) or len(nodes) < 2:
                if tags is not None:
                    skipped.append(f"way/{obj.id}")
                continue
            coords = [(n.lon, n.lat) for n in nodes]
            if obj.id in members:
                member_lines[obj.id] = LineString(coords)
            if tags is not None:
                if len(coords) < 4 or coords[0] != coords[-1]:
                    skipped.append(f"way/{obj.id}")
                    continue
                part = _is_on(tags, "building:part")
                areas.append(_Area(f"osm:way/{obj.id}", tags, Polygon(coords), part))
    except RuntimeError as exc:
        raise ScenarioError(f"{path}: cannot read OSM data: {exc}") from None
    for rel_id, (tags, refs) in relations.items():
        outer = [member_lines[r] for r, role in refs if role != "inner" and r in member_lines]
        inner = [member_lines[r] for r, role in refs if role == "inner" and r in member_lines]
        geom = shapely.difference(_assemble(outer), _assemble(inner))
        if geom.is_empty or len(outer) + len(inner) < len(refs):
            skipped.append(f"relation/{rel_id}")
        if not geom.is_empty:
            areas.append(_Area(f"osm:relation/{rel_id}", tags, geom,
                               _is_on(tags, "building:part")))  # fmt: skip
    return OsmAreas(path, tuple(areas), tuple(skipped))
