"""The ScenarioSummary carried by every FleetPlan: what exporters and checkers need."""

from __future__ import annotations

from typing import TYPE_CHECKING

from shapely.geometry import Polygon

from .model import FleetPlan, ObstacleSummary, ScenarioSummary, ZoneSummary

if TYPE_CHECKING:  # pragma: no cover
    from ..scenario.model import Scenario

__all__ = ["required_separation", "summarise"]

Ring = tuple[tuple[float, float], ...]


def _ring(coords: object) -> Ring:
    pts = [(float(x), float(y)) for x, y, *_ in coords]  # type: ignore[attr-defined,unused-ignore]
    return tuple(pts[:-1]) if len(pts) > 1 and pts[0] == pts[-1] else tuple(pts)


def _polygon(poly: Polygon) -> tuple[Ring, tuple[Ring, ...]]:
    if not isinstance(poly, Polygon):  # a MultiPolygon footprint: keep its largest part
        poly = max(poly.geoms, key=lambda g: g.area)  # type: ignore[attr-defined,unused-ignore]
    return _ring(poly.exterior.coords), tuple(_ring(h.coords) for h in poly.interiors)


def summarise(scenario: Scenario) -> ScenarioSummary:
    """The parts of ``scenario`` a FleetPlan carries: origin, depot, targets, obstacles, zones.

    Footprints are the scenario's own (not inflated) rings in ENU metres, without
    the closing point; the safety margin is stored alongside so that
    :meth:`gcsplan.planning.obstacles.ObstacleField.from_summary` rebuilds the
    same inflated field.
    """
    obstacles = []
    for ob in scenario.obstacles:
        ring, holes = _polygon(ob.footprint)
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
    for z in scenario.zones:
        ring, _ = _polygon(z.footprint)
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
