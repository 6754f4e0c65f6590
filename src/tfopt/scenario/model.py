"""From a validated :class:`~tfopt.scenario.Scenario` to the arrays the kernels take.

This is the only place that knows both the scenario's vocabulary and the physics' array
layouts (see :mod:`tfopt.core.fields`).
"""

from __future__ import annotations

import math

import numpy as np

from tfopt.core import arrays
from tfopt.core.arrays import EOM_CODES

SENSE = {"clockwise": 1.0, "counterclockwise": -1.0}


def dem_grid(scenario):
    """The scenario's :class:`~tfopt.scenario.dem.DemGrid`, or None without a DEM."""
    t = scenario.terrain
    if t.dem is None:
        return None
    from tfopt.scenario import dem

    return dem.load(t.dem, t.smoothing, t.crs, scenario.units)


def intercept_time(rel, vt, V) -> float:
    """Time to meet, flying straight at V in still air, a target at ``rel`` moving at ``vt``.

    |rel + vt T| = V T  gives  (V^2 - |vt|^2) T^2 - 2 rel.vt T - |rel|^2 = 0.
    """
    rel, vt = np.asarray(rel, float), np.asarray(vt, float)
    a, b, c = V * V - vt @ vt, -2.0 * rel @ vt, -(rel @ rel)
    return float((-b + math.sqrt(b * b - 4.0 * a * c)) / (2.0 * a))


def requested_region(scenario) -> tuple[float, float, float, float]:
    """``(xmin, xmax, ymin, ymax)``: start and target (also where a moving target is met in
    still air) grown by the terrain margin (default half their distance, with a DEM at least
    ``MIN_MARGIN_CELLS`` cells)."""
    s, tg = scenario.start, scenario.target
    vt = np.array(tg.velocity)
    rel = np.array([tg.x - s.x, tg.y - s.y])
    T = intercept_time(rel, vt, scenario.vehicle.speed)
    xs = [s.x, tg.x, tg.x + vt[0] * T]
    ys = [s.y, tg.y, tg.y + vt[1] * T]
    grid = dem_grid(scenario)
    margin = scenario.terrain.margin
    if margin is None:
        margin = 0.5 * math.hypot(*rel)
        if grid is not None:
            from tfopt.scenario.dem import MIN_MARGIN_CELLS

            margin = max(margin, MIN_MARGIN_CELLS * grid.cell)
    return min(xs) - margin, max(xs) + margin, min(ys) - margin, max(ys) + margin


def planning_region(scenario) -> tuple[float, float, float, float]:
    """``(xmin, xmax, ymin, ymax)`` where paths are planned: the :func:`requested_region`;
    over a DEM the part of it that :func:`tfopt.scenario.dem.planning_cells` keeps (clipped to the
    data around start, target and the line between them)."""
    d = dem_terrain(scenario)
    if d is None:
        return requested_region(scenario)
    x0, x1, y0, y1 = (float(v) for v in d[1])
    return x0, x1, y0, y1


def dem_terrain(scenario):
    """``(spline arrays, domain box, height floor)`` of the DEM over the planning region
    (cached: the DEM and its spline are made once per file, options and region)."""
    grid = dem_grid(scenario)
    if grid is None:
        return None
    from tfopt.scenario import dem

    s, tg = scenario.start, scenario.target
    route = (("start", s.x, s.y), ("target", tg.x, tg.y))
    return dem.planning_spline(grid, *requested_region(scenario), route=route)


def domain_box(scenario) -> np.ndarray:
    """``[xmin, xmax, ymin, ymax]`` where the terrain is defined (infinite without a DEM)."""
    d = dem_terrain(scenario)
    return d[1].copy() if d is not None else np.array([-np.inf, np.inf, -np.inf, np.inf])


def _vortex_rows(scenario):
    return [(v.x, v.y, v.strength, v.area, SENSE[v.direction]) for v in scenario.wind.vortices]


def field_arrays(scenario, known_at: float = 0.0) -> arrays.FieldArrays:
    """Fields of ``scenario`` with the threats known at time ``known_at`` (appears_at <= it)."""
    hills = [(h.x, h.y, h.height, h.area) for h in scenario.terrain.hills]
    threats = [(t.x, t.y, t.height, t.area, *t.velocity)
               for t in scenario.threats if t.appears_at <= known_at]
    d = dem_terrain(scenario)
    return arrays.make_fields(base=scenario.terrain.base, hills=hills, threats=threats,
                              wind_uniform=scenario.wind.uniform,
                              wind_gradient=scenario.wind.gradient,
                              vortices=_vortex_rows(scenario), dem=None if d is None else d[0])


def wind_at(scenario, x: float, y: float) -> tuple[float, float]:
    """The wind (north, east) at one point (needs no terrain)."""
    fld = arrays.make_fields(wind_uniform=scenario.wind.uniform,
                             wind_gradient=scenario.wind.gradient,
                             vortices=_vortex_rows(scenario))
    u, v = arrays.wind(float(x), float(y), fld)[:2]
    return u, v


def target_array(scenario) -> np.ndarray:
    """``[x0, y0, vx, vy]``: the target's position at t = 0 and its velocity."""
    tg = scenario.target
    return np.array([tg.x, tg.y, *tg.velocity], dtype=float)


def eom_code(scenario) -> int:
    return EOM_CODES[scenario.vehicle.eom]


def terrain_floor(scenario) -> float:
    """A lower bound of the terrain height (hills only add their negative parts; a DEM its
    lowest sample in the planning region)."""
    d = dem_terrain(scenario)
    return (scenario.terrain.base + sum(min(0.0, h.height) for h in scenario.terrain.hills)
            + (d[2] if d is not None else 0.0))


def feature_length(scenario) -> float:
    """The shortest length scale of any field (sqrt of the smallest area); inf if none."""
    areas = [h.area for h in scenario.terrain.hills]
    areas += [t.area for t in scenario.threats]
    areas += [v.area for v in scenario.wind.vortices]
    grid = dem_grid(scenario)
    if grid is not None:
        areas.append((2.0 * grid.cell) ** 2)  # the spline's pieces are one cell wide
    return math.sqrt(min(areas)) if areas else math.inf


def wind_bound(fld) -> float:
    """An upper bound of the wind speed anywhere (inf with shear, which grows without bound)."""
    if np.any(fld.wind_affine[2:]):
        return math.inf
    return float(math.hypot(*fld.wind_affine[:2]) + np.abs(fld.vortices[:, 2]).sum())
