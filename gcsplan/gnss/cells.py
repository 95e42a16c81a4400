"""Grid cells -> polygons: the exact union of the square cells of a boolean raster.

Cell (j, i) is the square of side ``spacing`` centred on ``(grid.x[i],
grid.y[j])``. Runs of consecutive cells along each row are merged into one
rectangle before the union, so a region of N cells costs O(rows) rectangles,
not N squares.
"""

from __future__ import annotations

import numpy as np
import shapely
from numpy.typing import NDArray
from scipy import ndimage
from shapely.geometry import MultiPolygon, Polygon

from .grid import Grid

__all__ = ["FOUR_CONNECTED", "cells_polygon", "label_regions", "level_regions"]

FOUR_CONNECTED = ndimage.generate_binary_structure(2, 1)
"""Cells sharing an edge are neighbours (sharing only a corner is not: the union of
two squares touching at a corner is not one polygon)."""


def cells_polygon(
    mask: NDArray[np.bool_], grid: Grid, origin: tuple[int, int] = (0, 0)
) -> Polygon | MultiPolygon:
    """The union of the cells set in ``mask``, metres local ENU.

    ``mask[0, 0]`` is grid cell ``origin`` = (row j0, column i0), so a window
    of the grid can be passed. Returns an empty Polygon when no cell is set.
    """
    m = np.asarray(mask, dtype=bool)
    if not m.any():
        return Polygon()
    padded = np.zeros((m.shape[0], m.shape[1] + 2), dtype=np.int8)
    padded[:, 1:-1] = m
    step = np.diff(padded, axis=1)
    rows_s, cols_s = np.nonzero(step == 1)  # run starts (column index of first cell)
    rows_e, cols_e = np.nonzero(step == -1)  # one past the last cell
    h = grid.spacing / 2.0
    j0, i0 = origin
    x_lo = grid.x[i0] - h + cols_s * grid.spacing
    x_hi = grid.x[i0] - h + cols_e * grid.spacing
    y_lo = grid.y[j0 + rows_s] - h
    y_hi = grid.y[j0 + rows_e] + h
    boxes = shapely.box(x_lo, y_lo, x_hi, y_hi)
    merged = shapely.union_all(boxes, grid_size=grid.spacing * 1e-6)
    merged = shapely.simplify(merged, 0.0)  # drop collinear vertices along straight edges
    if isinstance(merged, Polygon | MultiPolygon):
        return merged
    polys = [g for g in getattr(merged, "geoms", []) if isinstance(g, Polygon)]
    return MultiPolygon(polys) if polys else Polygon()


def label_regions(mask: NDArray[np.bool_]) -> tuple[NDArray[np.int32], int]:
    """Edge-connected regions of a 2D mask: (labels 1..n, 0 outside; n)."""
    labels, n = ndimage.label(np.asarray(mask, dtype=bool), structure=FOUR_CONNECTED)
    return labels.astype(np.int32), int(n)


def level_regions(failing: NDArray[np.bool_], grid: Grid) -> list[list[Polygon]]:
    """Per level, one polygon per edge-connected region of ``failing`` (``(L, ny, nx)``)."""
    out: list[list[Polygon]] = []
    for li in range(failing.shape[0]):
        labels, _ = label_regions(failing[li])
        polys: list[Polygon] = []
        for k, window in enumerate(ndimage.find_objects(labels), start=1):
            if window is None:
                continue
            geom = cells_polygon(labels[window] == k, grid, (window[0].start, window[1].start))
            polys.extend(geom.geoms if isinstance(geom, MultiPolygon) else [geom])
        out.append(polys)
    return out
