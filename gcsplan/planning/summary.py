"""The ScenarioSummary carried by every FleetPlan: what exporters and checkers need."""

from __future__ import annotations

from collections.abc import Sequence
from typing import TYPE_CHECKING

import numpy as np
import shapely
from shapely.geometry import Polygon

from .model import FleetPlan, ObstacleSummary, ScenarioSummary, ZoneSummary

if TYPE_CHECKING:  # pragma: no cover
    from ..scenario.model import Scenario

__all__ = ["required_separation", "summarise"]

Ring = tuple[tuple[float, float], ...]


def _ring(coords: object) -> Ring:
    pts = [(float(x), float(y)) for x, y, *_ in coords]  # type: ignore[attr-defined,unused-ignore]
    return _open(pts)


def _open(pts: list[tuple[float, float]]) -> Ring:
    """The ring without its closing point."""
    return tuple(pts[:-1]) if len(pts) > 1 and pts[0] == pts[-1] else tuple(pts)


def _largest(poly: Polygon) -> Polygon:
    if not isinstance(poly, Polygon):  # a MultiPolygon footprint: keep its largest part
        poly = max(poly.geoms, key=lambda g: g.area)  # type: ignore[attr-defined,unused-ignore]
    return poly


def _polygon(poly: Polygon) -> tuple[Ring, tuple[Ring, ...]]:
    poly = _largest(poly)
    return _ring(poly.exterior.coords), tuple(_ring(h.coords) for h in poly.interiors)


def _polygons(polys: Sequence[Polygon]) -> list[tuple[Ring, tuple[Ring, ...]]]:
    """:func:`_polygon` of every footprint, the exterior rings' coordinates read in one call."""
    if not polys:
        return []
    parts = np.empty(len(polys), dtype=object)
    parts[:] = [_largest(p) for p in polys]
    xy, which = shapely.get_coordinates(shapely.get_exterior_ring(parts), return_index=True)
    bounds = np.searchsorted(which, np.arange(len(polys) + 1)).tolist()
    flat = list(zip(*xy.T.tolist(), strict=True))
    holed = shapely.get_num_interior_rings(parts).tolist()
    return [
        (
            _open(flat[bounds[i] : bounds[i + 1]]),
            tuple(_ring(h.coords) for h in parts[i].interiors) if holed[i] else (),
        )
        for i in range(len(polys))
    ]


def summarise(scenario: Scenario) -> ScenarioSummary:
    """The parts of ``scenario`` a FleetPlan carries: origin, depot, targets, obstacles, zones.

    Footprints are the scenario's own (not inflated) rings in ENU metres, without
    the closing point; the safety margin is stored alongside so that
    :meth:`gcsplan.planning.obstacles.ObstacleField.from_summary` rebuilds the
    same inflated field.
    """
    obstacles = []
    for ob, (ring, holes) in zip(
        scenario.obstacles, _polygons([ob.footprint for ob in scenario.obstacles]), strict=True
    ):
        obstacles.append(
            ObstacleSummary(
                id=ob.id,
                kind=ob.kind,
                footprint=ring,
                floor=float(ob.floor),
                ceiling=float(ob.ceiling),
                holes=holes,
            )
        )
    zones = []
    for z, (ring, _) in zip(scenario.zones, _polygons([z.footprint for z in scenario.zones]),
                            strict=True):
        members = tuple(z.target_ids) or tuple(t.id for t in scenario.targets if t.zone == z.id)
        zones.append(
            ZoneSummary(
                id=z.id,
                footprint=ring,
                floor=float(z.floor),
                ceiling=float(z.ceiling),
                fathers_needed=int(z.fathers),
                target_ids=members,
            )
        )
    return ScenarioSummary(
        name=scenario.name,
        origin=scenario.frame.to_dict(),
        ground_alt_amsl=float(scenario.ground_alt_amsl),
        depot=tuple(float(c) for c in scenario.depot.position),  # type: ignore[arg-type]
        targets={t.id: tuple(float(c) for c in t.position) for t in scenario.targets},  # type: ignore[misc]
        obstacles=tuple(obstacles),
        zones=tuple(zones),
        cruise_speed=float(scenario.fleet.cruise_speed),
        challenging_speed=float(scenario.fleet.challenging_speed),
        max_acceleration=float(scenario.fleet.max_acceleration),
        safety_margin=float(scenario.planning.safety_margin),
        attribution=scenario.attribution,
    )


def required_separation(plan: FleetPlan) -> float:
    """The separation (m) the plan was made to keep: its ``min_separation`` parameter, or the
    safety margin for a plan made before that parameter existed."""
    sep = plan.metrics.get("separation") if isinstance(plan.metrics, dict) else None
    value = sep.get("required") if isinstance(sep, dict) else None
    return float(value) if value is not None else float(plan.scenario.safety_margin)
