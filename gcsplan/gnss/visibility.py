"""Satellites in view and DOP on a 3D grid over the scenario, buildings blocking the sky.

:func:`compute_visibility` is the whole pipeline for one mission time:
constellations -> ECEF -> local sky (above the mask angle) -> per satellite,
the grid points a building shadows (:mod:`gcsplan.gnss.blocking`) -> per point,
the satellites in view and PDOP/HDOP/VDOP (:mod:`gcsplan.gnss.dop`).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from datetime import datetime

import numpy as np
from numpy.typing import NDArray

from ..errors import ParameterError
from ..scenario.model import Scenario
from .blocking import inside_buildings, shadow, walls_of
from .constellation import SatelliteSource, nominal_constellations, satellite_ecef
from .dop import dop
from .grid import Grid, default_levels, make_grid, scenario_bounds
from .sky import SkyView, sky_view
from .timeutil import j2000_seconds

__all__ = ["ProgressCallback", "VisibilityMap", "VisibilityParams", "compute_visibility"]

FloatArray = NDArray[np.float64]
ProgressCallback = Callable[[int, int, str], None]
"""``progress(done, total, what)``: called as the work advances."""


@dataclass(frozen=True)
class VisibilityParams:
    """How to sample the sky over the scenario.

    Parameters
    ----------
    spacing : float
        Grid spacing, metres (> 0).
    levels : tuple of float or None
        Flight levels, metres above ground (> 0); None: the target altitudes and zone ceilings.
    mask_deg : float
        Elevation mask, degrees in [0, 90): satellites below it are not used.
    bounds : tuple (min_x, min_y, max_x, max_y) or None
        Area to analyse, metres local ENU; None: the scenario's area of interest.
    """

    spacing: float = 2.0
    levels: tuple[float, ...] | None = None
    mask_deg: float = 10.0
    bounds: tuple[float, float, float, float] | None = None

    def __post_init__(self) -> None:
        if not isinstance(self.spacing, int | float) or not self.spacing > 0:
            raise ParameterError(f"spacing: expected a value > 0 metres, got {self.spacing!r}")
        if not isinstance(self.mask_deg, int | float) or not 0.0 <= self.mask_deg < 90.0:
            raise ParameterError(f"mask: expected 0 <= mask < 90 degrees, got {self.mask_deg!r}")
        if self.levels is not None and (
            len(self.levels) == 0 or any(not np.isfinite(v) or v <= 0 for v in self.levels)
        ):
            raise ParameterError(f"levels: expected heights > 0 metres, got {self.levels!r}")
        if self.bounds is not None:
            x0, y0, x1, y1 = self.bounds
            if not (x1 > x0 and y1 > y0):
                raise ParameterError(f"bounds: expected min < max, got {self.bounds!r}")


@dataclass(frozen=True)
class VisibilityMap:
    """Sky visibility over a grid at one time.

    Arrays are ``(L, ny, nx)`` over ``grid`` unless stated. Points inside
    buildings have ``inside`` set, no satellite in view and NaN DOPs; points with
    too few satellites (or a degenerate geometry) have infinite DOPs.
    """

    grid: Grid
    time: datetime
    mask_deg: float
    sky: SkyView
    """The satellites above the mask angle at ``time``; axis S of ``visible``."""
    inside: NDArray[np.bool_]
    visible: NDArray[np.bool_]
    """``(L, ny, nx, S)``: the point sees satellite s (above the mask, not blocked)."""
    n_visible: NDArray[np.int64]
    clocks: NDArray[np.int64]
    """Constellations with at least one satellite in view (receiver clock unknowns)."""
    pdop: FloatArray
    hdop: FloatArray
    vdop: FloatArray

    @property
    def open_sky_satellites(self) -> int:
        """Satellites above the mask with nothing in the way."""
        return len(self.sky)


def compute_visibility(
    scenario: Scenario,
    time: datetime,
    params: VisibilityParams | None = None,
    sources: Sequence[SatelliteSource] | None = None,
    progress: ProgressCallback | None = None,
) -> VisibilityMap:
    """Satellites in view and DOP at every grid point at ``time`` (aware UTC).

    Parameters
    ----------
    scenario : Scenario
        Its ``buildings`` block the sky; its frame places the sky.
    time : datetime
        Mission time, timezone-aware.
    params : VisibilityParams, optional
        Grid and mask; defaults as documented there.
    sources : sequence of SatelliteSource, optional
        Constellations; default nominal GPS and Galileo.
    progress : callable, optional
        ``progress(done, total, what)``.
    """
    p = params or VisibilityParams()
    levels = p.levels if p.levels is not None else default_levels(scenario)
    grid = make_grid(p.bounds or scenario_bounds(scenario), p.spacing, levels)
    srcs = list(sources) if sources is not None else nominal_constellations()
    ecef, names, systems = satellite_ecef(srcs, j2000_seconds(time))
    finite = np.all(np.isfinite(ecef[0]), axis=1)
    sky = sky_view(
        scenario.frame,
        ecef[0][finite],
        tuple(n for n, f in zip(names, finite, strict=True) if f),
        tuple(s for s, f in zip(systems, finite, strict=True) if f),
        p.mask_deg,
    )
    walls = walls_of(scenario.buildings)
    total = len(sky) + 2
    if progress:
        progress(0, total, "buildings")
    inside = inside_buildings(grid, walls)
    visible = np.empty((*grid.shape, len(sky)), dtype=bool)
    for s in range(len(sky)):
        visible[..., s] = ~shadow(grid, walls, sky.los[s])
        visible[..., s] &= ~inside
        if progress:
            progress(s + 1, total, f"satellite {sky.names[s]}")
    result = dop(sky.los, sky.systems, visible)
    pdop, hdop, vdop = (
        np.where(inside, np.nan, v) for v in (result.pdop, result.hdop, result.vdop)
    )
    if progress:
        progress(total, total, "dop")
    return VisibilityMap(
        grid=grid,
        time=time,
        mask_deg=float(p.mask_deg),
        sky=sky,
        inside=inside,
        visible=visible,
        n_visible=result.n_visible,
        clocks=result.clocks,
        pdop=pdop,
        hdop=hdop,
        vdop=vdop,
    )
