"""Fixtures for the scenario tests: small hand-made OSM files, rings given in metres."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from xml.sax.saxutils import quoteattr

import numpy as np
import pytest

from gcsplan.geodesy import LocalFrame

FRAME = LocalFrame(60.0, 25.0, 0.0)


def rect(x0: float, y0: float, x1: float, y1: float) -> list[tuple[float, float]]:
    """A closed rectangle ring in metres (counter-clockwise)."""
    return [(x0, y0), (x1, y0), (x1, y1), (x0, y1), (x0, y0)]


@dataclass
class OsmBuilder:
    """Collects nodes, ways and relations and writes OSM XML by hand."""

    nodes: list[tuple[int, float, float]] = field(default_factory=list)
    ways: list[tuple[int, list[int], dict[str, str]]] = field(default_factory=list)
    relations: list[tuple[int, list[tuple[str, int, str]], dict[str, str]]] = field(
        default_factory=list
    )
    _next_node: int = 1
    frame: LocalFrame = FRAME

    rect = staticmethod(rect)

    def ring(self, points: Sequence[tuple[float, float]], closed: bool = True) -> list[int]:
        """Add nodes for a ring given in metres; return their ids (first repeated if closed)."""
        pts = list(points[:-1]) if points[0] == points[-1] else list(points)
        xy = np.asarray(pts, dtype=float)
        lat, lon, _ = FRAME.to_geodetic(np.column_stack([xy, np.zeros(len(xy))]))
        ids = []
        for la, lo in zip(np.atleast_1d(lat), np.atleast_1d(lon), strict=True):
            self.nodes.append((self._next_node, float(la), float(lo)))
            ids.append(self._next_node)
            self._next_node += 1
        return [*ids, ids[0]] if closed else ids

    def way(self, way_id: int, ring: Sequence[tuple[float, float]], closed: bool = True,
            **tags: str) -> int:  # fmt: skip
        """Add a way over a new ring; tag keys use '__' for ':' (building__levels)."""
        self.ways.append((way_id, self.ring(ring, closed), _tags(tags)))
        return way_id

    def relation(self, rel_id: int, members: list[tuple[int, str]], **tags: str) -> None:
        """Add a relation of ways with roles."""
        self.relations.append((rel_id, [("way", w, role) for w, role in members], _tags(tags)))

    def xml(self) -> str:
        """The OSM XML document."""
        out = ["<?xml version='1.0' encoding='UTF-8'?>", '<osm version="0.6" generator="test">']
        for nid, lat, lon in self.nodes:
            out.append(f' <node id="{nid}" version="1" lat="{lat:.7f}" lon="{lon:.7f}"/>')
        for wid, refs, tags in self.ways:
            out.append(f' <way id="{wid}" version="1">')
            out += [f'  <nd ref="{r}"/>' for r in refs]
            out += [f"  <tag k={quoteattr(k)} v={quoteattr(v)}/>" for k, v in tags.items()]
            out.append(" </way>")
        for rid, members, tags in self.relations:
            out.append(f' <relation id="{rid}" version="1">')
            out += [f'  <member type="{t}" ref="{r}" role="{role}"/>' for t, r, role in members]
            out += [f"  <tag k={quoteattr(k)} v={quoteattr(v)}/>" for k, v in tags.items()]
            out.append(" </relation>")
        out.append("</osm>")
        return "\n".join(out) + "\n"

    def write(self, path: Path) -> Path:
        """Write the XML to ``path``."""
        path.write_text(self.xml(), encoding="utf-8")
        return path


def _tags(tags: dict[str, str]) -> dict[str, str]:
    return {k.replace("__", ":"): v for k, v in tags.items()}


@pytest.fixture
def osm() -> OsmBuilder:
    """A fresh OSM XML builder whose metres are ENU about ``FRAME`` (60 N, 25 E)."""
    return OsmBuilder()
