"""GNSS-challenging zones derived from the 3D city and the sky at mission time.

:func:`analyse` runs the whole chain (visibility map -> failing cells -> zone
prisms with fathers -> merged into the scenario); :func:`derive_zones` returns
just the scenario with the derived zones, ready to plan. :func:`write_zones_geojson`
writes them into the scenario's GeoJSON so that a user can inspect and edit them.

Merging with the user's zones: **the user's zones win**. They are kept as given,
and a derived region that overlaps one is clipped to the part outside it (a
derived region wholly inside a user zone disappears). Merging the two would
silently change a zone the user drew; dropping the derived region would lose
failing cells outside the user's zone. Derived ids are ``g1``, ``g2``, ... (largest
first), skipping ids the user already uses. Zones derived by an earlier run are
replaced, not kept.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from dataclasses import dataclass, replace
from datetime import datetime

import numpy as np
from numpy.typing import NDArray
from shapely.geometry import Point

from ..scenario.model import ChallengingZone, Scenario, Target
from ..scenario.validate import zone_of_targets
from .constellation import SatelliteSource
from .regions import ZoneParams, ZoneSummary, extract_zones, failing_cells
from .visibility import ProgressCallback, VisibilityMap, VisibilityParams, compute_visibility

__all__ = ["GnssAnalysis", "analyse", "derive_zones", "merge_derived"]

_USER_GAP = 0.01
"""Metres kept between a derived zone and a user zone, so that coordinate rounding in
the GeoJSON file can never make them overlap."""


@dataclass(frozen=True)
class GnssAnalysis:
    """Everything one GNSS analysis produced.

    ``scenario`` holds the user's zones plus the derived ones, with targets
    re-assigned; ``summaries`` describe the derived zones (final ids and targets);
    ``failing`` is ``(L, ny, nx)`` over ``visibility.grid``; ``warnings`` are lines
    for the user (a depot inside a zone, a zone needing more fathers than the fleet).
    """

    scenario: Scenario
    visibility: VisibilityMap
    failing: NDArray[np.bool_]
    summaries: tuple[ZoneSummary, ...]
    params: ZoneParams
    warnings: tuple[str, ...]

    @property
    def derived(self) -> tuple[ChallengingZone, ...]:
        """The derived zones, in summary order."""
        return tuple(s.zone for s in self.summaries)


def _fresh_ids(count: int, used: set[str]) -> list[str]:
    out: list[str] = []
    n = 1
    while len(out) < count:
        candidate = f"g{n}"
        if candidate not in used:
            out.append(candidate)
        n += 1
    return out


def merge_derived(
    scenario: Scenario,
    user_zones: Sequence[ChallengingZone],
    summaries: Sequence[ZoneSummary],
) -> tuple[Scenario, tuple[ZoneSummary, ...]]:
    """The scenario with ``user_zones`` plus the derived zones, targets re-assigned.

    Targets are attached to zones exactly as the scenario loader does (inside the
    footprint, floor <= altitude <= ceiling).
    """
    ids = _fresh_ids(len(summaries), {z.id for z in user_zones})
    derived = [replace(s.zone, id=i) for s, i in zip(summaries, ids, strict=True)]
    zones = [*user_zones, *derived]
    plain = [Target(t.id, t.position, t.service_time, None) for t in scenario.targets]
    labels = [f"target {t.id!r}" for t in plain]
    per_target, per_zone = zone_of_targets(scenario.directory, labels, plain, zones)
    targets = tuple(replace(t, zone=z) for t, z in zip(plain, per_target, strict=True))
    final = tuple(replace(z, target_ids=per_zone[z.id]) for z in zones)
    merged = replace(scenario, zones=final, targets=targets)
    by_id = {z.id: z for z in final}
    out = tuple(replace(s, zone=by_id[i]) for s, i in zip(summaries, ids, strict=True))
    return merged, out


def _warnings(scenario: Scenario, summaries: Sequence[ZoneSummary]) -> list[str]:
    out: list[str] = []
    depot = scenario.depot.position
    for s in summaries:
        z = s.zone
        if z.footprint.covers(Point(depot[0], depot[1])):
            out.append(
                f"depot at ({depot[0]:.1f}, {depot[1]:.1f}) m lies inside derived zone {z.id!r}: "
                "GNSS fails above it; move the depot (the loader refuses a depot in a zone)"
            )
        limit = scenario.fleet.uavs - 1
        if z.target_ids and s.fathers > limit:
            out.append(
                f"derived zone {z.id!r} holds targets {list(z.target_ids)} and needs {s.fathers} "
                f"father(s), but a fleet of {scenario.fleet.uavs} gives at most {limit}"
            )
    return out


def analyse(
    scenario: Scenario,
    time: datetime,
    visibility: VisibilityParams | None = None,
    zones: ZoneParams | None = None,
    sources: Sequence[SatelliteSource] | None = None,
    progress: ProgressCallback | None = None,
    replace_ids: Iterable[str] = (),
) -> GnssAnalysis:
    """Derive the GNSS-challenging zones of ``scenario`` at ``time`` (aware UTC).

    Parameters
    ----------
    scenario : Scenario
        Buildings, frame, targets and the user's zones.
    time : datetime
        Mission time.
    visibility, zones : params, optional
        Grid/mask and failure/zone settings (defaults as documented there).
    sources : sequence of SatelliteSource, optional
        Constellations (default nominal GPS + Galileo).
    progress : callable, optional
        ``progress(done, total, what)``.
    replace_ids : iterable of str
        Ids of zones in ``scenario`` that an earlier analysis derived (and that
        came back from the file as user zones): they are replaced. Zones with
        ``origin == "derived"`` are always replaced.
    """
    zp = zones or ZoneParams()
    vmap = compute_visibility(scenario, time, visibility, sources, progress)
    failing = failing_cells(vmap, zp)
    drop = set(replace_ids)
    user = [z for z in scenario.zones if z.origin == "user" and z.id not in drop]
    padded = [replace(z, footprint=z.footprint.buffer(_USER_GAP, join_style="mitre")) for z in user]
    pieces = extract_zones(vmap, failing, scenario.obstacles, padded, zp)
    merged, summaries = merge_derived(scenario, user, pieces)
    return GnssAnalysis(
        scenario=merged,
        visibility=vmap,
        failing=failing,
        summaries=summaries,
        params=zp,
        warnings=tuple(_warnings(merged, summaries)),
    )


def derive_zones(
    scenario: Scenario,
    time: datetime,
    visibility: VisibilityParams | None = None,
    zones: ZoneParams | None = None,
    sources: Sequence[SatelliteSource] | None = None,
    progress: ProgressCallback | None = None,
    replace_ids: Iterable[str] = (),
) -> Scenario:
    """``scenario`` with the zones derived at ``time`` merged in (see :func:`analyse`).

    For a scenario loaded from a folder, pass ``replace_ids=derived_ids(features_path(s))``
    (:mod:`gcsplan.gnss.geojson`) so that zones an earlier run wrote are re-derived.
    """
    return analyse(scenario, time, visibility, zones, sources, progress, replace_ids).scenario
