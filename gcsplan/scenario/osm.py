"""OpenStreetMap buildings (OSM XML or PBF) -> building prisms in the local ENU frame.

pyosmium assembles areas from closed ways and multipolygon relations tagged
``building`` or ``building:part``. Where a building outline holds parts (Simple 3D
Buildings), the parts replace the outline; the piece of the outline no part covers
keeps the outline's own tags, so nothing of the building is lost.

Heights, metres above ground:

* top: ``height`` (metres; ``ft`` and ``'`` converted), else ``building:levels``
  × 3 m plus ``roof:height`` (or ``roof:levels`` × 3 m), else the scenario default;
* base: ``min_height``, else ``building:min_level`` × 3 m, else 0.

Footprints are repaired with ``make_valid`` when OSM gives an invalid ring, and
clipped to the scenario's area of interest. Every repair, skip and unreadable tag
is reported as a warning line.
"""

from __future__ import annotations

import re
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import shapely
from numpy.typing import NDArray
from shapely.geometry import Polygon
from shapely.geometry.base import BaseGeometry

from ..geodesy import LocalFrame
from .model import Building, HeightSource
from .osm_read import OsmAreas, _Area, read_osm_areas

__all__ = [
    "LEVEL_HEIGHT",
    "OsmAreas",
    "OsmBuildings",
    "building_heights",
    "osm_buildings",
    "parse_length",
    "parse_levels",
    "read_osm_areas",
    "read_osm_buildings",
]

LEVEL_HEIGHT = 3.0
"""Metres per storey when a height comes from a level count."""

MIN_AREA = 0.5
"""Square metres: footprint pieces smaller than this (repair and clip slivers) are dropped."""

_SLIVER = 0.25
"""Metres: half-width below which an outline's uncovered rest is a sliver, not a building."""

_FEET = 0.3048
_INCH = 0.0254
_NUMBER = r"[0-9]+(?:[.,][0-9]+)?"
_METRES_RE = re.compile(rf"^({_NUMBER})\s*(m|metres?|meters?)?$", re.IGNORECASE)
_FEET_RE = re.compile(rf"^({_NUMBER})\s*(?:ft|feet|foot|')$", re.IGNORECASE)
_FEET_INCH_RE = re.compile(r"^([0-9]+)\s*'\s*([0-9]+(?:\.[0-9]+)?)\s*(?:\"|in)?$")


def _number(text: str) -> float:
    return float(text.replace(",", "."))


def parse_length(value: str | None) -> float | None:
    """An OSM length tag in metres, or None if it is absent or unreadable.

    Accepts ``"12"``, ``"12.5 m"``, ``"12,5"``, ``"40 ft"``, ``"40'"`` and ``"12'6\\""``;
    of a ``;``-separated list the largest value is taken (conservative for obstacles).

    >>> parse_length("40 ft")
    12.192
    >>> parse_length("12'6\\"")
    3.81
    >>> parse_length("tall") is None
    True
    """
    if value is None:
        return None
    values = []
    for item in value.split(";"):
        text = item.strip()
        if m := _METRES_RE.match(text):
            values.append(_number(m.group(1)))
        elif m := _FEET_RE.match(text):
            values.append(round(_number(m.group(1)) * _FEET, 6))
        elif m := _FEET_INCH_RE.match(text):
            values.append(round(int(m.group(1)) * _FEET + float(m.group(2)) * _INCH, 6))
        else:
            return None
    return max(values) if values else None


def parse_levels(value: str | None) -> float | None:
    """A level count (``"3"``, ``"3.5"``, ``"3;4"`` -> largest), or None if unreadable."""
    if value is None:
        return None
    try:
        levels = [_number(v.strip()) for v in value.split(";")]
    except ValueError:
        return None
    best = max(levels)
    return best if np.isfinite(best) and best >= 0 else None


def building_heights(
    tags: Mapping[str, str], default_height: float
) -> tuple[float, float, HeightSource, list[str]]:
    """(base, top, height source, problems) of one building or part from its tags.

    ``base`` and ``top`` are metres above ground; ``problems`` lists the tags that
    could not be used (the next rule then applies).
    """
    problems: list[str] = []
    top: float | None = None
    source: HeightSource = "default"
    if "height" in tags:
        h = parse_length(tags["height"])
        if h is not None and h > 0:
            top, source = h, "height"
        else:
            problems.append(f"height={tags['height']!r}")
    if top is None and "building:levels" in tags:
        levels = parse_levels(tags["building:levels"])
        roof = parse_length(tags.get("roof:height"))
        if roof is None:
            roof = LEVEL_HEIGHT * (parse_levels(tags.get("roof:levels")) or 0.0)
        if levels is not None and levels * LEVEL_HEIGHT + roof > 0:
            top, source = levels * LEVEL_HEIGHT + roof, "levels"
        else:
            problems.append(f"building:levels={tags['building:levels']!r}")
    if top is None:
        top = default_height
    base = 0.0
    if "min_height" in tags:
        b = parse_length(tags["min_height"])
        if b is None:
            problems.append(f"min_height={tags['min_height']!r}")
        else:
            base = b
    elif "building:min_level" in tags:
        lv = parse_levels(tags["building:min_level"])
        if lv is None:
            problems.append(f"building:min_level={tags['building:min_level']!r}")
        else:
            base = lv * LEVEL_HEIGHT
    if base >= top:
        problems.append(f"base {base:g} m not below top {top:g} m (base set to 0)")
        base = 0.0
    return base, top, source, problems


@dataclass(frozen=True)
class OsmBuildings:
    """What :func:`read_osm_buildings` found."""

    buildings: tuple[Building, ...]
    """Buildings and parts in the area, ENU footprints, one polygon each."""
    warnings: tuple[str, ...]
    """One line per repair, skipped object or unreadable tag (grouped)."""
    areas: int
    """Building and part areas read from the file before clipping."""


def _to_enu(geoms: list[BaseGeometry], frame: LocalFrame) -> NDArray[np.object_]:
    """Convert lon/lat geometries to ENU metres in one vectorised call."""

    def convert(lonlat: NDArray[np.float64]) -> NDArray[np.float64]:
        enu = frame.to_enu(lonlat[:, 1], lonlat[:, 0], frame.alt)
        return np.ascontiguousarray(enu[:, :2])

    return shapely.transform(np.asarray(geoms, dtype=object), convert)


def _polygons(geom: BaseGeometry) -> list[Polygon]:
    """The polygons of a geometry (of any type) with area above MIN_AREA."""
    parts = shapely.get_parts(geom)
    out: list[Polygon] = []
    for part in parts:
        if isinstance(part, Polygon):
            if part.area >= MIN_AREA:
                out.append(part)
        elif part.geom_type in ("MultiPolygon", "GeometryCollection"):
            out.extend(_polygons(part))
    return out


def _short(items: list[str], limit: int = 5) -> str:
    shown = ", ".join(items[:limit])
    return shown + (f" and {len(items) - limit} more" if len(items) > limit else "")


def osm_buildings(
    raw: OsmAreas,
    frame: LocalFrame,
    area: Polygon | None = None,
    default_height: float = 10.0,
) -> OsmBuildings:
    """Project, repair, resolve parts, clip and give heights to the areas of :func:`read_osm_areas`.

    Parameters are as for :func:`read_osm_buildings`.
    """
    path = raw.path
    warnings: list[str] = []
    if raw.unassembled:
        warnings.append(
            f"{path}: {len(raw.unassembled)} building object(s) could not be fully assembled "
            f"(unclosed way, missing nodes or members) and were skipped or cut short: "
            f"{_short(list(raw.unassembled))}"
        )
    if not raw.areas:
        return OsmBuildings((), tuple(warnings), 0)
    geoms = _to_enu([a.geom for a in raw.areas], frame)
    repaired: list[str] = []
    pieces: list[_Area] = []
    for a, g in zip(raw.areas, geoms, strict=True):
        if not g.is_valid:
            repaired.append(a.source)
            g = shapely.make_valid(g)
        pieces.append(_Area(a.source, a.tags, g, a.is_part))
    if repaired:
        warnings.append(
            f"{path}: {len(repaired)} invalid footprint(s) repaired with make_valid: "
            f"{_short(repaired)}"
        )
    pieces = _replace_outlines(pieces)
    if area is not None:
        clipped = shapely.intersection(np.asarray([p.geom for p in pieces], dtype=object), area)
        for p, g in zip(pieces, clipped, strict=True):
            p.geom = g
    buildings: list[Building] = []
    bad_tags: list[str] = []
    for p in pieces:
        polys = _polygons(p.geom)
        if not polys:
            continue
        base, top, source, problems = building_heights(p.tags, default_height)
        bad_tags.extend(f"{p.source} {text}" for text in problems)
        for poly in polys:
            buildings.append(Building(shapely.normalize(poly), base, top, source, p.source))
    if bad_tags:
        warnings.append(f"{path}: {len(bad_tags)} height tag(s) not used: {_short(bad_tags)}")
    return OsmBuildings(tuple(buildings), tuple(warnings), len(raw.areas))


def read_osm_buildings(
    path: str | Path,
    frame: LocalFrame,
    area: Polygon | None = None,
    default_height: float = 10.0,
) -> OsmBuildings:
    """Read the buildings of an OSM XML (``.osm``) or PBF (``.osm.pbf``) file.

    Parameters
    ----------
    path : str or Path
        The OSM file.
    frame : LocalFrame
        The scenario frame; footprints come back in its ENU metres.
    area : Polygon, optional
        Area of interest in ENU metres; footprints are clipped to it. None keeps all.
    default_height : float
        Metres above ground for buildings with no usable height or level tag.

    Returns
    -------
    OsmBuildings

    Raises
    ------
    ScenarioError
        The file is missing or is not readable OSM data.
    """
    return osm_buildings(read_osm_areas(path), frame, area, default_height)


def _replace_outlines(areas: list[_Area]) -> list[_Area]:
    """Parts replace the outline that holds them; the uncovered rest keeps the outline."""
    outlines = [a for a in areas if not a.is_part]
    parts = [a for a in areas if a.is_part]
    if not parts or not outlines:
        return areas
    tree = shapely.STRtree([o.geom for o in outlines])
    probes = shapely.point_on_surface(np.asarray([p.geom for p in parts], dtype=object))
    part_idx, outline_idx = tree.query(probes, predicate="within")
    held: dict[int, list[int]] = {}
    for pi, oi in zip(part_idx.tolist(), outline_idx.tolist(), strict=True):
        held.setdefault(oi, []).append(pi)
    out: list[_Area] = []
    for oi, outline in enumerate(outlines):
        if oi not in held:
            out.append(outline)
            continue
        covered = shapely.union_all([parts[pi].geom for pi in held[oi]])
        rest = shapely.difference(outline.geom, covered)
        # An opening (shrink, then grow back) drops the slivers left where the parts'
        # edges do not quite follow the outline's.
        rest = shapely.buffer(
            shapely.buffer(rest, -_SLIVER, join_style="mitre"), _SLIVER, join_style="mitre"
        )
        if rest.area > max(MIN_AREA, 0.01 * outline.geom.area):
            out.append(_Area(outline.source, outline.tags, rest, False))
    return out + parts
