"""The data of the fields, and the formulas needed without the compiled stack.

Pure numpy and math, no numba: a scenario is validated (the wind at its start and target)
without compiling anything. :mod:`tfopt.core.fields` compiles the same :func:`wind` for the
kernels; this module holds the one copy of its formula.

All quantities are in the scenario's length unit (ft or m), seconds and units/s. The frame is
``x`` north, ``y`` east. A :class:`FieldArrays` bundles every array a kernel needs:

``base``          shape (1,)   constant terrain height
``hills``         shape (n, 4) rows ``[x, y, height, area]``: f += height * exp(-r^2 / area)
``threats``       shape (m, 6) rows ``[x0, y0, height, area, vx, vy]``: penalty
                  height * exp(-r^2 / area) about the centre (x0 + vx t, y0 + vy t)
``wind_affine``   shape (6,)   ``[u0, v0, u_x, u_y, v_x, v_y]``: the wind
                  (u0 + u_x x + u_y y, v0 + v_x x + v_y y) (a uniform wind plus linear shear)
``vortices``      shape (k, 5) rows ``[x, y, strength, area, sense]``: tangential speed
                  strength * exp(-r^2 / area) about (x, y); sense +1 is clockwise on a map
                  (north up, east right), -1 counterclockwise
``dem``           the bicubic spline of a gridded DEM, one polynomial per cell (see
                  :mod:`tfopt.core.spline`), or None

The tangential wind of a vortex is undefined at its centre; we regularise the direction with a
core of radius ``VORTEX_CORE * sqrt(area)`` (speed multiplied by r / sqrt(r^2 + core^2)),
which changes the field only within that core.

``EOM_CODES``: the integer codes of the two equations of motion (:mod:`tfopt.core.eom`).
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

VORTEX_CORE = 1.0e-3
EOM_TANGENT = 0
EOM_SIMPLIFIED = 1
EOM_CODES = {"tangent": EOM_TANGENT, "simplified": EOM_SIMPLIFIED}


class FieldArrays(NamedTuple):
    """The arrays that define g(x, y, t) and the wind; see the module docstring for layouts."""

    base: np.ndarray
    hills: np.ndarray
    threats: np.ndarray
    wind_affine: np.ndarray
    vortices: np.ndarray
    dem: tuple | None  # (bx, by, c) of the DEM's spline, or None


def make_fields(
    base: float = 0.0,
    hills=None,
    threats=None,
    wind_uniform=(0.0, 0.0),
    wind_gradient=((0.0, 0.0), (0.0, 0.0)),
    vortices=None,
    dem=None,
) -> FieldArrays:
    """Pack field parameters into contiguous float64 arrays (empty tables allowed)."""

    def table(rows, ncol):
        a = np.zeros((0, ncol)) if rows is None or len(rows) == 0 else np.asarray(rows, float)
        return np.ascontiguousarray(a.reshape(-1, ncol), dtype=np.float64)

    if dem is not None:
        dem = tuple(np.ascontiguousarray(a, dtype=np.float64) for a in dem)
    return FieldArrays(
        base=np.array([float(base)]),
        hills=table(hills, 4),
        threats=table(threats, 6),
        wind_affine=np.concatenate([np.asarray(wind_uniform, dtype=np.float64).reshape(2),
                                    np.asarray(wind_gradient, dtype=np.float64).reshape(4)]),
        vortices=table(vortices, 5),
        dem=dem,
    )


def wind(x, y, fld):
    """Wind (u, v) (north, east) and its gradient.

    Returns ``(u, v, u_x, u_y, v_x, v_y)``.
    """
    wa = fld.wind_affine
    u = wa[0] + wa[2] * x + wa[3] * y
    v = wa[1] + wa[4] * x + wa[5] * y
    ux, uy, vx, vy = wa[2], wa[3], wa[4], wa[5]
    vo = fld.vortices
    for i in range(vo.shape[0]):
        dx = x - vo[i, 0]
        dy = y - vo[i, 1]
        w = vo[i, 3]
        sense = vo[i, 4]
        core2 = VORTEX_CORE * VORTEX_CORE * w
        r2 = dx * dx + dy * dy
        rho2 = r2 + core2
        # phi = strength * exp(-r^2/w) / sqrt(r^2 + core^2); the clockwise (map) unit
        # tangent at relative position (north dx, east dy) is (-dy, dx) / r.
        phi = vo[i, 2] * math.exp(-r2 / w) / math.sqrt(rho2)
        phix = phi * (-2.0 * dx / w - dx / rho2)
        phiy = phi * (-2.0 * dy / w - dy / rho2)
        u -= sense * phi * dy
        v += sense * phi * dx
        ux -= sense * phix * dy
        uy -= sense * (phiy * dy + phi)
        vx += sense * (phix * dx + phi)
        vy += sense * phiy * dx
    return u, v, ux, uy, vx, vy
