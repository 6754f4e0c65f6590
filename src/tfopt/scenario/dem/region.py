"""The planning region: the rectangle of DEM cells, without gaps, the spline is built on."""

from __future__ import annotations

import functools
import math

import numpy as np

from tfopt.scenario.dem.grid import DemError, DemGrid


def _where(grid: DemGrid, x: float, y: float) -> str:
    text = f"x {x:.7g}, y {y:.7g}"
    if grid.georeferenced:
        lat, lon = grid.latlon(x, y)
        text += f" (lat {float(lat):.5f}, lon {float(lon):.5f})"
    return text


def _gap(grid: DemGrid, i: int, j: int) -> str:
    """What a NaN cell is: the file's nodata, or beyond the file after reprojection."""
    if grid.outside is not None and grid.outside[i, j]:
        return ("cells beyond the file's extent (in the empty corners tfopt's reprojection "
                "to UTM leaves)")
    return "nodata cells of the file"


def _support(grid: DemGrid, x, y):
    """Row and column of the lower-left of the 2 x 2 cells around points (x, y)."""
    i = np.clip(np.searchsorted(grid.north, x, side="right") - 1, 0, grid.north.size - 2)
    j = np.clip(np.searchsorted(grid.east, y, side="right") - 1, 0, grid.east.size - 2)
    return i, j


def _first_gap(valid: np.ndarray, i, j):
    """The first of the points with lower-left support cells (i, j) whose 2 x 2 cells hold a
    gap: ``(its index, a gap cell)``, or None."""
    corners = [(i + di, j + dj) for di in (0, 1) for dj in (0, 1)]
    bad = np.array([~valid[a, b] for a, b in corners])  # (4, points)
    hit = bad.any(axis=0)
    if not hit.any():
        return None
    k = int(np.argmax(hit))
    a, b = corners[int(np.argmax(bad[:, k]))]
    return k, (int(a[k]), int(b[k]))


def _route_cells(grid: DemGrid, valid: np.ndarray, route) -> tuple[int, int, int, int]:
    """The smallest cell rectangle holding the route's points and the straight lines from
    the first to each other; DemError naming the cause when a gap lies on them."""
    (name0, x0, y0), rest = route[0], route[1:]
    xs, ys = [np.array([x0])], [np.array([y0])]
    for name, x, y in route:
        if not grid.contains(x, y):
            n0, n1, e0, e1 = grid.bounds
            raise DemError(f"the {name} ({_where(grid, x, y)}) lies outside the DEM (x "
                           f"{n0:.7g}..{n1:.7g}, y {e0:.7g}..{e1:.7g})")
        hit = _first_gap(valid, *_support(grid, np.array([x]), np.array([y])))
        if hit is not None:
            raise DemError(f"the {name} ({_where(grid, x, y)}) lies on "
                           f"{_gap(grid, *hit[1])}")
    for name, x, y in rest:
        steps = max(2, math.ceil(2.0 * math.hypot(x - x0, y - y0) / grid.cell) + 1)
        s = np.linspace(0.0, 1.0, steps)
        lx, ly = x0 + s * (x - x0), y0 + s * (y - y0)
        hit = _first_gap(valid, *_support(grid, lx, ly))
        if hit is not None:
            k, cell = hit
            raise DemError(f"the straight line from the {name0} to the {name} crosses "
                           f"{_gap(grid, *cell)} near {_where(grid, lx[k], ly[k])}; move the "
                           f"{name0} or the {name}")
        xs.append(lx)
        ys.append(ly)
    i, j = _support(grid, np.concatenate(xs), np.concatenate(ys))
    return int(i.min()), int(i.max()) + 2, int(j.min()), int(j.max()) + 2


def _grow(valid: np.ndarray, rect, limit) -> tuple[int, int, int, int]:
    """``rect`` grown a row or column at a time on each side in turn (south, north, west,
    east), each side stopping at ``limit`` or before the first row or column with a gap."""
    i0, i1, j0, j1 = rect
    l0, l1, m0, m1 = limit
    grew = True
    while grew:
        grew = False
        if i0 > l0 and valid[i0 - 1, j0:j1].all():
            i0, grew = i0 - 1, True
        if i1 < l1 and valid[i1, j0:j1].all():
            i1, grew = i1 + 1, True
        if j0 > m0 and valid[i0:i1, j0 - 1].all():
            j0, grew = j0 - 1, True
        if j1 < m1 and valid[i0:i1, j1].all():
            j1, grew = j1 + 1, True
    return i0, i1, j0, j1


def planning_cells(grid: DemGrid, box, route=()) -> tuple[int, int, int, int]:
    """The planning rectangle of cells ``(i0, i1, j0, j1)`` (rows ``i0:i1``, columns
    ``j0:j1``) for the region ``box = (xmin, xmax, ymin, ymax)``.

    ``route`` is ``((name, x, y), ...)``, the start first. The rule: the smallest rectangle
    of cells holding the route's points and the straight lines from the first to each other
    must be all data (else DemError naming the point or line and what lies there); it is
    grown one row or column a side at a time, each side stopping at ``box`` (clipped to the
    DEM, plus two cells) or before the first row or column with a gap, so that it is the
    largest such rectangle with about equal room on each side. Without a route, all of
    ``box`` must be data.
    """
    limit = grid._index_box(*box)
    valid = ~np.isnan(grid.z)
    if not route:
        i0, i1, j0, j1 = limit
        if not valid[i0:i1, j0:j1].all():
            k = np.argwhere(~valid[i0:i1, j0:j1])[0]
            raise DemError(f"the planning region holds {_gap(grid, i0 + k[0], j0 + k[1])}")
        return limit
    need = _route_cells(grid, valid, route)
    i0, i1, j0, j1 = need
    gaps = np.argwhere(~valid[i0:i1, j0:j1])
    if gaps.size:
        kinds = {}
        for a, b in gaps:
            kinds.setdefault(_gap(grid, i0 + a, j0 + b), []).append((i0 + a, j0 + b))
        what, cells = max(kinds.items(), key=lambda kv: len(kv[1]))
        ci, cj = cells[0]
        names = " and the ".join(name for name, _, _ in route)
        raise DemError(f"the rectangle spanned by the {names}, which the terrain's spline "
                       f"needs whole, holds {len(cells)} {what} (one near "
                       f"{_where(grid, grid.north[ci], grid.east[cj])}); fill them "
                       "(gdal_fillnodata.py) or move the points")
    limit = (min(limit[0], i0), max(limit[1], i1), min(limit[2], j0), max(limit[3], j1))
    return _grow(valid, need, limit)


@functools.lru_cache(maxsize=32)
def planning_spline(grid: DemGrid, x0: float, x1: float, y0: float, y1: float, route=()):
    """``(dem arrays, domain box, height floor)`` for the kernels over the planning rectangle
    of :func:`planning_cells`."""
    part = grid.cells(*planning_cells(grid, (x0, x1, y0, y1), route))
    pieces = part.spline()
    n0, n1, e0, e1 = part.bounds
    return pieces, np.array([n0, n1, e0, e1]), float(part.z.min())
