"""The scenario model: frozen dataclasses in the local ENU frame.

A :class:`Scenario` is what every planning stage reads. Coordinates are metres
in the scenario's :class:`~gcsplan.geodesy.LocalFrame` (x east, y north, z up,
z = 0 at the ground, which is flat at ``ground_alt_amsl``). Footprints are
shapely polygons in the same frame. Parameter objects (``...Params``) validate
themselves in ``__post_init__`` and are built from TOML tables by ``from_dict``.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import MISSING, dataclass, field, fields, replace
from pathlib import Path
from typing import Any, Literal

from shapely.geometry import Polygon

from ..errors import ParameterError, suggest
from ..geodesy import LocalFrame

__all__ = [
    "AreaOfInterest",
    "Building",
    "ChallengingZone",
    "Depot",
    "FleetParams",
    "HeightSource",
    "PlanningParams",
    "Point3",
    "Prism",
    "Scenario",
    "Target",
    "params_from_dict",
]

Point3 = tuple[float, float, float]
"""A point in the local ENU frame, metres."""

HeightSource = Literal["height", "levels", "default", "feature"]
"""Where a building's height came from: a height tag, a level count, the scenario default,
or a ``building`` feature of the GeoJSON file."""


def _positive(name: str, value: float) -> None:
    if not isinstance(value, int | float) or isinstance(value, bool) or not math.isfinite(value):
        raise ParameterError(f"{name}: expected a number, got {value!r}")
    if value <= 0:
        raise ParameterError(f"{name}: expected a value > 0, got {value!r}")


def params_from_dict(cls: type, table: Mapping[str, Any], where: str) -> Any:
    """Build a ``...Params`` dataclass from a TOML table, refusing unknown keys.

    ``where`` names the table for messages, e.g. ``"scenario.toml [fleet]"``.
    Missing required keys and unknown keys raise :class:`ParameterError` naming
    the key (with the nearest valid key suggested).
    """
    names = [f.name for f in fields(cls) if f.init]
    for key in table:
        if key not in names:
            raise ParameterError(f"{where}: unknown key {key!r}{suggest(key, names)}")
    try:
        return cls(**dict(table))
    except TypeError as exc:  # a required key is missing
        missing = [
            f.name
            for f in fields(cls)
            if f.init
            and f.name not in table
            and f.default is MISSING
            and f.default_factory is MISSING
        ]
        message = f"{where}: missing key {missing[0]!r}" if missing else f"{where}: {exc}"
        raise ParameterError(message) from None
    except ParameterError as exc:
        raise ParameterError(f"{where}: {exc}") from None


@dataclass(frozen=True)
class FleetParams:
    """The fleet: all UAVs share the same limits (paper, Section 2).

    Parameters
    ----------
    uavs : int
        Number of UAVs, >= 1.
    cruise_speed : float
        v_cruise, m/s: the speed no UAV exceeds outside challenging zones.
    challenging_speed : float
        v_chall, m/s: the speed a son does not exceed inside its zone; < cruise_speed.
    max_acceleration : float
        Largest acceleration magnitude, m/s^2.
    """

    uavs: int
    cruise_speed: float
    challenging_speed: float
    max_acceleration: float = 3.0

    def __post_init__(self) -> None:
        if not isinstance(self.uavs, int) or isinstance(self.uavs, bool) or self.uavs < 1:
            raise ParameterError(f"uavs: expected an integer >= 1, got {self.uavs!r}")
        _positive("cruise_speed", self.cruise_speed)
        _positive("challenging_speed", self.challenging_speed)
        _positive("max_acceleration", self.max_acceleration)
        if self.challenging_speed >= self.cruise_speed:
            raise ParameterError(
                f"challenging_speed ({self.challenging_speed} m/s) must be below "
                f"cruise_speed ({self.cruise_speed} m/s)"
            )

    @classmethod
    def from_dict(cls, table: Mapping[str, Any], where: str = "[fleet]") -> FleetParams:
        """Build from a TOML table; unknown keys are errors."""
        return params_from_dict(cls, table, where)


@dataclass(frozen=True)
class PlanningParams:
    """Planner settings.

    Parameters
    ----------
    safety_margin : float
        Metres by which obstacle footprints are inflated and ceilings raised (paper: 3 m).
    alpha_min, alpha_max : float
        Bounds of the quadratic alpha(k) schedule of eq. 2: alpha_min at the first and
        last assignment steps, alpha_max at k = n/2. 0 < alpha_min <= alpha_max. The
        paper gives no values; the defaults (0.1, 1.0) were tuned on seeded random
        instances (bench/routing.py): mean Δρ below 2 % against the exact min-max
        optimum for n <= 9 with the insertion alone. Larger alpha favours the shortest
        total, smaller the most even path lengths.
    slot_spacing : float
        Metres between neighbouring launch and landing slots around the depot.
    improve : bool
        Run the local-search improvement phase after insertion (off reproduces the paper).
    min_separation : float or None
        Metres: the smallest distance any two UAVs may come to each other over the
        whole mission (parked ones included), > 0; None (the default) means the
        safety margin. Planning resolves closer approaches or refuses the plan.
    """

    safety_margin: float = 3.0
    alpha_min: float = 0.1
    alpha_max: float = 1.0
    slot_spacing: float = 5.0
    improve: bool = True
    min_separation: float | None = None

    def __post_init__(self) -> None:
        if (
            isinstance(self.safety_margin, bool)
            or not isinstance(self.safety_margin, int | float)
            or not math.isfinite(self.safety_margin)
            or self.safety_margin < 0
        ):
            raise ParameterError(
                f"safety_margin: expected a value >= 0, got {self.safety_margin!r}"
            )
        _positive("alpha_min", self.alpha_min)
        _positive("alpha_max", self.alpha_max)
        if self.alpha_min > self.alpha_max:
            raise ParameterError(
                f"alpha_min ({self.alpha_min}) must not exceed alpha_max ({self.alpha_max})"
            )
        _positive("slot_spacing", self.slot_spacing)
        if not isinstance(self.improve, bool):
            raise ParameterError(f"improve: expected true or false, got {self.improve!r}")
        if self.min_separation is not None:
            _positive("min_separation", self.min_separation)

    @property
    def separation(self) -> float:
        """The required minimum separation between UAVs, m (``min_separation`` or the margin)."""
        return self.safety_margin if self.min_separation is None else float(self.min_separation)

    @classmethod
    def from_dict(cls, table: Mapping[str, Any], where: str = "[planning]") -> PlanningParams:
        """Build from a TOML table; unknown keys are errors."""
        return params_from_dict(cls, table, where)


@dataclass(frozen=True)
class Target:
    """A mission target: a point to visit and serve.

    ``position`` is ENU metres (z = ``alt`` above ground); ``service_time`` seconds
    spent hovering there; ``zone`` the id of the challenging zone holding it, if any.
    """

    id: str
    position: Point3
    service_time: float = 0.0
    zone: str | None = None


@dataclass(frozen=True)
class Depot:
    """The common start and end point of the paper; launch slots are laid out around it."""

    position: Point3


@dataclass(frozen=True)
class Building:
    """One building (or building part) as a prism: footprint, base and top, metres above ground."""

    footprint: Polygon
    base: float
    height: float
    height_source: HeightSource
    source: str
    """Where it came from: ``"osm:way/123"``, ``"osm:relation/45"``, ``"features.geojson#7"``."""


@dataclass(frozen=True)
class Prism:
    """A vertical obstacle prism for planning (not inflated): footprint, floor, ceiling (m)."""

    id: str
    kind: Literal["building", "no_fly"]
    footprint: Polygon
    floor: float
    ceiling: float
    sources: tuple[str, ...] = ()
    """The buildings merged into it (their ``Building.source``), or the no-fly feature."""


@dataclass(frozen=True)
class ChallengingZone:
    """A GNSS-challenging zone: a prism from the ground (``floor``) to ``ceiling``.

    ``fathers`` is r_c, the number of father UAVs its son needs; ``target_ids`` the
    targets inside it (empty: the zone is an obstacle for everyone).
    """

    id: str
    footprint: Polygon
    ceiling: float
    fathers: int
    floor: float = 0.0
    target_ids: tuple[str, ...] = ()
    origin: Literal["user", "derived"] = "user"


@dataclass(frozen=True)
class AreaOfInterest:
    """The scenario's extent: ENU bounds (m) and the matching lat/lon bounds (degrees)."""

    enu_bounds: tuple[float, float, float, float]
    """(min_x, min_y, max_x, max_y), metres."""
    latlon_bounds: tuple[float, float, float, float]
    """(min_lat, min_lon, max_lat, max_lon), degrees."""


@dataclass(frozen=True)
class Scenario:
    """A loaded, validated scenario in its local ENU frame."""

    name: str
    directory: Path
    frame: LocalFrame
    ground_alt_amsl: float
    depot: Depot
    targets: tuple[Target, ...]
    buildings: tuple[Building, ...]
    """Individual buildings (parts where OSM has them), for GNSS ray tests and figures."""
    obstacles: tuple[Prism, ...]
    """Merged building prisms plus no-fly zones, not inflated: what planning avoids."""
    zones: tuple[ChallengingZone, ...]
    fleet: FleetParams
    planning: PlanningParams = field(default_factory=PlanningParams)
    area: AreaOfInterest | None = None
    default_building_height: float = 10.0
    attribution: str | None = None
    """"© OpenStreetMap contributors, ODbL 1.0" when OSM data is used; carried to every output."""
    description: str = ""
    warnings: tuple[str, ...] = ()
    """Repairs and doubtful input the loader accepted (one line each), for the user to read."""

    def with_uavs(self, uavs: int) -> Scenario:
        """The same scenario with another fleet size."""
        return replace(self, fleet=replace(self.fleet, uavs=uavs))

    def with_planning(self, **changes: Any) -> Scenario:
        """The same scenario with some planning parameters changed."""
        return replace(self, planning=replace(self.planning, **changes))

    def target(self, target_id: str) -> Target:
        """The target with this id (KeyError if there is none)."""
        for t in self.targets:
            if t.id == target_id:
                return t
        raise KeyError(target_id)

    def zone(self, zone_id: str) -> ChallengingZone:
        """The challenging zone with this id (KeyError if there is none)."""
        for z in self.zones:
            if z.id == zone_id:
                return z
        raise KeyError(zone_id)

    def height_source_counts(self) -> dict[str, int]:
        """How many buildings took their height from each source."""
        counts: dict[str, int] = {"height": 0, "levels": 0, "default": 0, "feature": 0}
        for b in self.buildings:
            counts[b.height_source] += 1
        return counts
