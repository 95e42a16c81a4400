"""Merge individual buildings into the obstacle prisms planning avoids.

Rule: buildings whose footprints touch, overlap or lie within ``tolerance`` of each
other form one group (connected components of the "closer than tolerance"
relation). A group becomes one prism whose footprint is the union of its members
(holes such as courtyards kept), whose ceiling is the highest member's top and
whose floor is the lowest member's base. Taking the highest top is conservative:
no point of the merged prism is lower than the building really standing there,
and planning never has to thread a path through a party wall between two
buildings of different height.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import shapely
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components
from shapely.geometry import Polygon

from .model import Building, Prism

__all__ = ["MERGE_TOLERANCE", "merge_buildings"]

MERGE_TOLERANCE = 0.5
"""Metres: footprints closer than this are merged (mapping gaps between party walls)."""


def _closing(geom: shapely.Geometry, distance: float) -> shapely.Geometry:
    """Grow by ``distance`` then shrink back: bridges gaps narrower than 2 * distance."""
    grown = shapely.buffer(geom, distance, join_style="mitre", mitre_limit=2.0)
    return shapely.buffer(grown, -distance, join_style="mitre", mitre_limit=2.0)


def merge_buildings(
    buildings: Sequence[Building], tolerance: float = MERGE_TOLERANCE, prefix: str = "building"
) -> tuple[Prism, ...]:
    """Group touching buildings and return one prism per group.

    Parameters
    ----------
    buildings : sequence of Building
        Footprints in local ENU metres; base and height in metres above ground.
    tolerance : float
        Metres; footprints at most this far apart belong to the same group.
    prefix : str
        Prism ids are ``f"{prefix}-{n}"``, numbered from 1 in order of each group's
        first member.

    Returns
    -------
    tuple of Prism
        Not inflated. ``sources`` lists the members' sources.
    """
    n = len(buildings)
    if n == 0:
        return ()
    geoms = np.asarray([b.footprint for b in buildings], dtype=object)
    tree = shapely.STRtree(geoms)
    left, right = tree.query(geoms, predicate="dwithin", distance=tolerance)
    graph = coo_matrix((np.ones(left.size), (left, right)), shape=(n, n))
    _, labels = connected_components(graph, directed=False)
    order: dict[int, list[int]] = {}
    for i, label in enumerate(labels.tolist()):
        order.setdefault(label, []).append(i)
    prisms: list[Prism] = []
    for members in order.values():
        union = shapely.union_all(geoms[members])
        if union.geom_type != "Polygon":
            union = _closing(union, tolerance / 2 + 1e-6)
        ceiling = max(buildings[i].height for i in members)
        floor = min(buildings[i].base for i in members)
        sources = tuple(dict.fromkeys(buildings[i].source for i in members))
        for part in shapely.get_parts(union):
            if isinstance(part, Polygon) and part.area > 0:
                prisms.append(
                    Prism(
                        f"{prefix}-{len(prisms) + 1}",
                        "building",
                        shapely.normalize(part),
                        floor,
                        ceiling,
                        sources,
                    )
                )
    return tuple(prisms)
