"""Failing grid cells -> challenging-zone prisms, with the fathers each needs.

A cell fails the navigation need where fewer than ``min_satellites`` are in
view or PDOP exceeds ``pdop_max``. Zones are prisms from the ground, so the
failing cells of all levels are projected onto the ground plan and joined into
edge-connected regions there (stacked levels merge; two zones can never
overlap). Each region becomes a footprint polygon - the exact union of its
cells, minus the buildings that fill the prism to its ceiling, minus the
user's zones - with its ceiling at the highest failing level. Pieces smaller
than ``min_area`` are dropped.

Fathers follow the paper's Section 2: at least four scalar measurements bound
the position error; satellites in view count one each, an RF-ranging father
gives one, a camera father two (two angles). A receiver using two
constellations has one more unknown (a second clock), so it needs one more
measurement. A zone needs enough fathers for its worst cell, and at least
one: a cell that fails on PDOP alone still needs aiding to fix its geometry.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import shapely
from numpy.typing import ArrayLike, NDArray
from scipy import ndimage
from shapely.geometry import Polygon

from ..errors import ParameterError, check_option
from ..scenario.model import ChallengingZone, Prism
from .cells import cells_polygon, label_regions
from .visibility import VisibilityMap

__all__ = [
    "COOP_SENSORS",
    "MAX_ROOF_FRACTION",
    "REQUIRED_MEASUREMENTS",
    "ZoneParams",
    "ZoneSummary",
    "extract_zones",
    "failing_cells",
    "fathers_needed",
]

COOP_SENSORS = {"rf-ranging": 1, "camera": 2}
"""Scalar measurements one father gives the son, per cooperative sensor."""

REQUIRED_MEASUREMENTS = 4
"""Scalar measurements that bound a position error with one receiver clock (paper, Sec. 2)."""

MAX_ROOF_FRACTION = 0.45
"""Largest share of a derived zone's footprint over (lower) buildings; kept below the
loader's refusal threshold for zones lying inside buildings."""


def fathers_needed(
    satellites: ArrayLike, coop: str, clocks: ArrayLike = 1
) -> NDArray[np.int64] | int:
    """Fathers that bring the measurements to the number needed (may be 0).

    Parameters
    ----------
    satellites : int or array
        Satellites in view (one pseudorange each).
    coop : {"rf-ranging", "camera"}
        Cooperative sensor: one range, or two angles, per father.
    clocks : int or array
        Constellations in view (receiver clock unknowns); fewer than 1 counts as 1.

    >>> fathers_needed(2, "rf-ranging"), fathers_needed(2, "camera")
    (2, 1)
    """
    per_father = COOP_SENSORS[check_option("coop", coop, COOP_SENSORS)]
    sats = np.asarray(satellites, dtype=np.int64)
    clk = np.maximum(np.asarray(clocks, dtype=np.int64), 1)
    missing = np.maximum(REQUIRED_MEASUREMENTS + clk - 1 - sats, 0)
    out = -(-missing // per_father)
    return int(out) if out.ndim == 0 else out


@dataclass(frozen=True)
class ZoneParams:
    """When a cell fails and how zones are shaped.

    Parameters
    ----------
    min_satellites : int
        A cell with fewer satellites in view fails (>= 1; default 4).
    pdop_max : float
        A cell with a larger PDOP fails (> 1; default 6).
    coop : {"rf-ranging", "camera"}
        Cooperative sensor of the fathers.
    min_area : float
        Zone pieces smaller than this, m^2, are dropped (>= 0).
    """

    min_satellites: int = 4
    pdop_max: float = 6.0
    coop: str = "rf-ranging"
    min_area: float = 20.0

    def __post_init__(self) -> None:
        if not isinstance(self.min_satellites, int) or self.min_satellites < 1:
            raise ParameterError(
                f"min_satellites: expected an integer >= 1, got {self.min_satellites!r}"
            )
        if not isinstance(self.pdop_max, int | float) or not self.pdop_max > 1.0:
            raise ParameterError(f"pdop_max: expected a number > 1, got {self.pdop_max!r}")
        check_option("coop", self.coop, COOP_SENSORS)
        if not isinstance(self.min_area, int | float) or not self.min_area >= 0:
            raise ParameterError(f"min_area: expected a value >= 0 m^2, got {self.min_area!r}")


@dataclass(frozen=True)
class ZoneSummary:
    """One derived zone and the worst cell behind it.

    ``levels`` are the flight levels (metres) where it has failing cells; ``cells``
    the failing grid points inside, all levels together; ``worst_satellites`` the
    fewest satellites in view in it, ``worst_pdop`` the largest PDOP (inf: no fix).
    """

    zone: ChallengingZone
    area: float
    levels: tuple[float, ...]
    cells: int
    worst_satellites: int
    worst_pdop: float
    fathers: int


def failing_cells(vmap: VisibilityMap, params: ZoneParams) -> NDArray[np.bool_]:
    """``(L, ny, nx)``: open-air points with too few satellites or too large a PDOP."""
    with np.errstate(invalid="ignore"):
        bad = (vmap.n_visible < params.min_satellites) | ~(vmap.pdop <= params.pdop_max)
    return bad & ~vmap.inside


def _solid_union(
    obstacles: Sequence[Prism], window: Any, low: float = np.inf, high: float = -np.inf
) -> Any:
    """Footprints of building prisms touching ``window`` that fill the heights ``low`` to
    ``high`` (floor <= low, ceiling >= high; the defaults take every building); None if none."""
    feet = [
        o.footprint
        for o in obstacles
        if o.kind == "building"
        and o.floor <= low
        and o.ceiling >= high
        and o.footprint.intersects(window)
    ]
    return shapely.union_all(feet) if feet else None


def extract_zones(
    vmap: VisibilityMap,
    failing: NDArray[np.bool_],
    obstacles: Sequence[Prism],
    user_zones: Sequence[ChallengingZone],
    params: ZoneParams,
) -> list[ZoneSummary]:
    """Zone pieces (each with a provisional id ``""``), largest first.

    ``obstacles`` are the planning prisms (merged buildings): a zone leaves out
    the building prisms that fill all its failing levels, since no UAV flies
    there. Airspace above lower buildings (or below raised ones) stays in the
    zone unless such buildings would cover more than :data:`MAX_ROOF_FRACTION`
    of it (the scenario loader refuses zones lying mostly over buildings); then
    they are left out too.
    The user's zones win: a derived region is clipped to what lies outside them.
    """
    grid = vmap.grid
    labels, _ = label_regions(np.asarray(failing.any(axis=0), dtype=bool))
    keep_user = [z.footprint for z in user_zones]
    user_union = shapely.union_all(keep_user) if keep_user else None
    min_cells = params.min_area / grid.spacing**2
    pieces: list[ZoneSummary] = []
    for k, window in enumerate(ndimage.find_objects(labels), start=1):
        if window is None:
            continue
        region = labels[window] == k
        if region.sum() < min_cells:
            continue
        origin = (window[0].start, window[1].start)
        fail = failing[:, window[0], window[1]] & region[None]
        failing_levels = grid.levels[np.flatnonzero(fail.any(axis=(1, 2)))]
        footprint = cells_polygon(region, grid, origin)
        solid = _solid_union(obstacles, footprint, failing_levels[0], failing_levels[-1])
        if solid is not None:
            footprint = footprint.difference(solid)
        roofs = _solid_union(obstacles, footprint)
        if roofs is not None:
            if footprint.intersection(roofs).area > MAX_ROOF_FRACTION * footprint.area:
                footprint = footprint.difference(roofs)
        if user_union is not None and footprint.intersects(user_union):
            footprint = footprint.difference(user_union)
        xs, ys = np.meshgrid(grid.x[window[1]], grid.y[window[0]])
        for part in shapely.get_parts(footprint):
            if not isinstance(part, Polygon) or part.area < max(params.min_area, 1e-9):
                continue
            summary = _summarise(
                vmap, window, fail, shapely.contains_xy(part, xs, ys), part, params
            )
            if summary is not None:
                pieces.append(summary)
    pieces.sort(key=lambda p: (-p.area, p.zone.footprint.centroid.x, p.zone.footprint.centroid.y))
    return pieces


def _summarise(
    vmap: VisibilityMap,
    window: tuple[slice, slice],
    fail: NDArray[np.bool_],
    inside: NDArray[np.bool_],
    part: Polygon,
    params: ZoneParams,
) -> ZoneSummary | None:
    cells = fail & inside[None]
    if not cells.any():
        return None
    n_vis = vmap.n_visible[:, window[0], window[1]][cells]
    clocks = vmap.clocks[:, window[0], window[1]][cells]
    pdop = vmap.pdop[:, window[0], window[1]][cells]
    fathers = np.maximum(fathers_needed(n_vis, params.coop, clocks), 1)
    level_idx = np.flatnonzero(cells.any(axis=(1, 2)))
    levels = tuple(float(vmap.grid.levels[i]) for i in level_idx)
    zone = ChallengingZone(
        id="",
        footprint=part,
        ceiling=levels[-1],
        fathers=int(np.max(fathers)),
        floor=0.0,
        origin="derived",
    )
    return ZoneSummary(
        zone=zone,
        area=float(part.area),
        levels=levels,
        cells=int(cells.sum()),
        worst_satellites=int(n_vis.min()),
        worst_pdop=float(np.max(pdop)),
        fathers=int(np.max(fathers)),
    )
