"""The 3D analysis grid: cell centres on horizontal flight levels, local ENU metres."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from ..errors import GnssError, ParameterError
from ..scenario.model import Scenario

__all__ = ["MAX_CELLS", "Grid", "default_levels", "make_grid", "scenario_bounds"]

MAX_CELLS = 4_000_000
"""Most grid points (all levels) one analysis takes: the visibility array holds one byte per
point and satellite (about 80 MB at 20 satellites)."""

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class Grid:
    """Cell centres ``x`` (east, ``(nx,)``) and ``y`` (north, ``(ny,)``), metres, local ENU,
    on flight ``levels`` (metres above ground, ``(L,)``), ``spacing`` metres apart.

    Arrays over the grid are shaped ``(L, ny, nx)``: level, row (north), column (east).
    """

    x: FloatArray
    y: FloatArray
    levels: FloatArray
    spacing: float

    @property
    def shape(self) -> tuple[int, int, int]:
        """``(L, ny, nx)``."""
        return len(self.levels), len(self.y), len(self.x)

    @property
    def cells(self) -> int:
        """Number of grid points, all levels together."""
        n_l, n_y, n_x = self.shape
        return n_l * n_y * n_x

    @property
    def extent(self) -> tuple[float, float, float, float]:
        """(min_x, max_x, min_y, max_y) of the cell edges, metres (matplotlib ``extent``)."""
        h = self.spacing / 2.0
        return (
            float(self.x[0] - h),
            float(self.x[-1] + h),
            float(self.y[0] - h),
            float(self.y[-1] + h),
        )


def scenario_bounds(scenario: Scenario, margin: float = 10.0) -> tuple[float, float, float, float]:
    """(min_x, min_y, max_x, max_y) to analyse: the area of interest, else everything + margin."""
    if scenario.area is not None:
        return tuple(float(v) for v in scenario.area.enu_bounds)  # type: ignore[return-value]
    xs: list[float] = [scenario.depot.position[0]]
    ys: list[float] = [scenario.depot.position[1]]
    for t in scenario.targets:
        xs.append(t.position[0])
        ys.append(t.position[1])
    for geom in [b.footprint for b in scenario.buildings] + [z.footprint for z in scenario.zones]:
        x0, y0, x1, y1 = geom.bounds
        xs += [x0, x1]
        ys += [y0, y1]
    return min(xs) - margin, min(ys) - margin, max(xs) + margin, max(ys) + margin


def default_levels(scenario: Scenario) -> tuple[float, ...]:
    """The target altitudes and zone ceilings, metres above ground, sorted, unique to 1 cm."""
    values = [t.position[2] for t in scenario.targets] + [z.ceiling for z in scenario.zones]
    levels = sorted({round(float(v), 2) for v in values if v > 0.0})
    if not levels:
        raise GnssError(
            f"scenario {scenario.name!r}: no target altitudes or zone ceilings to analyse; "
            "give the flight levels (--levels 10,20,30)"
        )
    return tuple(levels)


def make_grid(
    bounds: tuple[float, float, float, float], spacing: float, levels: Sequence[float]
) -> Grid:
    """Cells of side ``spacing`` metres that lie wholly inside ``bounds`` (min_x, min_y, max_x,
    max_y), on the lattice whose cell corners are the multiples of ``spacing``."""
    if not np.isfinite(spacing) or spacing <= 0:
        raise ParameterError(f"spacing: expected a value > 0 metres, got {spacing!r}")
    lv = np.array(sorted(float(v) for v in levels), dtype=float)
    if lv.size == 0 or not np.all(np.isfinite(lv)) or np.any(lv <= 0):
        raise ParameterError(f"levels: expected heights > 0 metres, got {list(levels)!r}")
    if np.any(np.diff(lv) <= 0):
        raise ParameterError(f"levels: heights must differ, got {list(levels)!r}")
    x0, y0, x1, y1 = bounds
    # Cells sit on one lattice anchored at the frame origin (centres at (k + 1/2) spacing),
    # so two analyses of overlapping areas share their cells and agree where they overlap.
    i0, i1 = int(np.ceil(x0 / spacing - 1e-9)), int(np.floor(x1 / spacing + 1e-9))
    j0, j1 = int(np.ceil(y0 / spacing - 1e-9)), int(np.floor(y1 / spacing + 1e-9))
    nx, ny = i1 - i0, j1 - j0
    if nx < 1 or ny < 1:
        raise ParameterError(f"area {bounds!r} is smaller than one {spacing:g} m cell")
    if nx * ny * lv.size > MAX_CELLS:
        raise ParameterError(
            f"spacing {spacing:g} m gives {nx} x {ny} cells on {lv.size} levels, more than "
            f"{MAX_CELLS:,}; use a coarser spacing or fewer levels"
        )
    return Grid(
        x=np.asarray((i0 + np.arange(nx) + 0.5) * spacing, dtype=np.float64),
        y=np.asarray((j0 + np.arange(ny) + 0.5) * spacing, dtype=np.float64),
        levels=lv,
        spacing=float(spacing),
    )
