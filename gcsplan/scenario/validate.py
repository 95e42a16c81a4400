"""Cross-checks of a scenario in ENU: points against obstacles and zones, zones against each other.

Each check raises :class:`~gcsplan.errors.ScenarioError` naming the file and the
feature, or returns warning lines for doubtful but usable input.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np
import shapely
from shapely.geometry import Point

from ..errors import ScenarioError
from .model import ChallengingZone, Prism, Target

__all__ = [
    "MAX_EXTENT",
    "ZONE_IN_BUILDINGS_ERROR",
    "ZONE_IN_BUILDINGS_WARNING",
    "check_extent",
    "check_point_clear",
    "check_zones",
    "check_zones_disjoint",
    "targets_near_obstacles",
    "zone_of_targets",
]

MAX_EXTENT = 20_000.0
"""Metres: the largest side of a scenario; a flat local frame is meant for a district."""

ZONE_IN_BUILDINGS_WARNING = 0.05
"""Fraction of a zone footprint inside buildings above which the loader warns."""

ZONE_IN_BUILDINGS_ERROR = 0.5
"""Fraction of a zone footprint inside buildings above which the zone is refused."""


def _inside(prism_floor: float, prism_ceiling: float, z: float) -> bool:
    return prism_floor <= z < prism_ceiling


def check_point_clear(
    path: Path, label: str, position: tuple[float, float, float], obstacles: Sequence[Prism]
) -> None:
    """Refuse a target or depot that lies inside an obstacle prism (footprint and height)."""
    p = Point(position[0], position[1])
    for ob in obstacles:
        if ob.footprint.covers(p) and _inside(ob.floor, ob.ceiling, position[2]):
            what = "no-fly zone" if ob.kind == "no_fly" else "building obstacle"
            extra = f", merged from {len(ob.sources)} buildings" if len(ob.sources) > 1 else ""
            raise ScenarioError(
                f"{path}: {label} at {position[2]:g} m lies inside {what} {ob.id!r} "
                f"(floor {ob.floor:g} m, ceiling {ob.ceiling:g} m{extra}); "
                "move it outside or above"
            )


def zone_of_targets(
    path: Path,
    labels: Sequence[str],
    targets: Sequence[Target],
    zones: Sequence[ChallengingZone],
) -> tuple[list[str | None], dict[str, tuple[str, ...]]]:
    """Which zone holds each target (inside the footprint, floor <= z <= ceiling).

    Returns the zone id per target and the target ids per zone. A target in two
    zones is refused (zones should not overlap; this names the target).
    """
    per_target: list[str | None] = []
    per_zone: dict[str, list[str]] = {z.id: [] for z in zones}
    for label, t in zip(labels, targets, strict=True):
        p = Point(t.position[0], t.position[1])
        holders = [
            z.id for z in zones if z.footprint.covers(p) and z.floor <= t.position[2] <= z.ceiling
        ]
        if len(holders) > 1:
            raise ScenarioError(f"{path}: {label} lies in two challenging zones {holders[:2]}")
        per_target.append(holders[0] if holders else None)
        if holders:
            per_zone[holders[0]].append(t.id)
    return per_target, {k: tuple(v) for k, v in per_zone.items()}


def check_zones_disjoint(
    path: Path, labels: dict[str, str], zones: Sequence[ChallengingZone]
) -> None:
    """Refuse challenging zones that overlap (in footprint and height)."""
    for i, a in enumerate(zones):
        for b in zones[i + 1 :]:
            if a.footprint.intersection(b.footprint).area > 1e-6 and (
                a.floor < b.ceiling and b.floor < a.ceiling
            ):
                raise ScenarioError(
                    f"{path}: {labels[a.id]} overlaps challenging zone {b.id!r}; zones must not "
                    "overlap (merge them or split the area)"
                )


def check_zones(
    path: Path,
    labels: dict[str, str],
    zones: Sequence[ChallengingZone],
    buildings: Sequence[Prism],
    uavs: int,
) -> list[str]:
    """Refuse zones mostly inside buildings and zones needing too many fathers; return
    warnings for zones partly inside buildings."""
    warnings: list[str] = []
    blocks = shapely.union_all([ob.footprint for ob in buildings]) if buildings else None
    for z in zones:
        if blocks is not None:
            fraction = z.footprint.intersection(blocks).area / z.footprint.area
            if fraction > ZONE_IN_BUILDINGS_ERROR:
                raise ScenarioError(
                    f"{path}: {labels[z.id]}: {fraction:.0%} of the zone's footprint lies inside "
                    "buildings; a challenging zone is open air between buildings"
                )
            if fraction > ZONE_IN_BUILDINGS_WARNING:
                warnings.append(
                    f"{path}: {labels[z.id]}: {fraction:.0%} of the zone's footprint lies inside "
                    "buildings"
                )
        if z.target_ids and z.fathers > uavs - 1:
            raise ScenarioError(
                f"{path}: {labels[z.id]} needs {z.fathers} father(s) but a fleet of {uavs} "
                f"UAV(s) can give at most {uavs - 1} (one is the son)"
            )
    return warnings


def targets_near_obstacles(
    path: Path,
    labels: Sequence[str],
    targets: Sequence[Target],
    obstacles: Sequence[Prism],
    margin: float,
) -> list[str]:
    """Warnings for targets closer than ``margin`` to an obstacle below its ceiling + margin.

    Planning inflates obstacles by the safety margin, so such a target sits inside
    the inflated obstacle.
    """
    if not obstacles or not targets or margin <= 0:
        return []
    out: list[str] = []
    shapes = np.asarray([o.footprint for o in obstacles], dtype=object)
    tree = shapely.STRtree(shapes)
    pts = shapely.points(np.asarray([t.position[:2] for t in targets], dtype=float))
    t_idx, o_idx = tree.query(pts, predicate="dwithin", distance=margin)
    reported: set[int] = set()
    for ti, oi in zip(t_idx.tolist(), o_idx.tolist(), strict=True):
        t, ob = targets[ti], obstacles[oi]
        if ti in reported or not ob.floor - margin <= t.position[2] < ob.ceiling + margin:
            continue
        horizontal = float(shapely.distance(pts[ti], shapes[oi]))
        vertical = max(0.0, t.position[2] - ob.ceiling, ob.floor - t.position[2])
        gap = float(np.hypot(horizontal, vertical))
        if gap >= margin:
            continue
        reported.add(ti)
        out.append(
            f"{path}: {labels[ti]} is {gap:.1f} m from obstacle {ob.id!r}, "
            f"inside the {margin:g} m safety margin"
        )
    return out


def check_extent(path: Path, bounds: tuple[float, float, float, float]) -> None:
    """Refuse a scenario whose features span more than MAX_EXTENT."""
    width, height = bounds[2] - bounds[0], bounds[3] - bounds[1]
    if max(width, height) > MAX_EXTENT:
        raise ScenarioError(
            f"{path}: the features span {width / 1000:.1f} km x {height / 1000:.1f} km; a scenario "
            f"is one district (at most {MAX_EXTENT / 1000:g} km a side) - check the coordinates"
        )
