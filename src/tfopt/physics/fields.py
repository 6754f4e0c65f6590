"""Terrain, threat and wind fields as compiled functions of plain arrays.

All quantities are in the scenario's length unit (ft or m), seconds and units/s. The frame is
``x`` north, ``y`` east. A :class:`FieldArrays` bundles every array a kernel needs:

``base``          shape (1,)   constant terrain height
``hills``         shape (n, 4) rows ``[x, y, height, width]``: f += height * exp(-r^2 / width)
``threats``       shape (m, 6) rows ``[x0, y0, height, width, vx, vy]``: penalty
                  height * exp(-r^2 / width) about the centre (x0 + vx t, y0 + vy t)
``wind_affine``   shape (6,)   ``[u0, v0, u_x, u_y, v_x, v_y]``: the wind
                  (u0 + u_x x + u_y y, v0 + v_x x + v_y y) (a uniform wind plus linear shear)
``vortices``      shape (k, 5) rows ``[x, y, strength, width, sense]``: tangential speed
                  strength * exp(-r^2 / width) about (x, y); sense +1 is clockwise on a map
                  (north up, east right), -1 counterclockwise
``dem_*``         the bicubic spline of a gridded DEM, one polynomial per cell (see
                  :mod:`tfopt.physics.spline`);
                  empty arrays when the terrain has no DEM

The tangential wind of a vortex is undefined at its centre; we regularise the direction with a
core of radius ``VORTEX_CORE * sqrt(width)`` (speed multiplied by r / sqrt(r^2 + core^2)),
which changes the field only within that core.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from numba import types
from numba.extending import overload

from tfopt.physics.jit import kernel
from tfopt.physics.spline import bicubic_eval

VORTEX_CORE = 1.0e-3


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


def dem_part(x, y, dem):
    """The DEM spline's ``(s, s_x, s_y, s_xx, s_xy, s_yy)``, zeros when ``dem`` is None.

    Compiled code picks the implementation from the type of ``dem`` (see the overload below),
    so a terrain without a DEM carries no DEM code at all: a runtime test costs more than the
    analytic terrain itself.
    """
    if dem is None:
        return 0.0, 0.0, 0.0, 0.0, 0.0, 0.0
    return bicubic_eval(dem[0], dem[1], dem[2], x, y)


@overload(dem_part, inline="always")
def _dem_part_compiled(x, y, dem):
    if isinstance(dem, types.NoneType):
        return lambda x, y, dem: (0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
    return lambda x, y, dem: bicubic_eval(dem[0], dem[1], dem[2], x, y)


@kernel(inline="always")
def terrain(x, y, fld):
    """Terrain height f and its derivatives at (x, y).

    Returns ``(f, f_x, f_y, f_xx, f_xy, f_yy)``.
    """
    f, fx, fy, fxx, fxy, fyy = dem_part(x, y, fld.dem)
    f += fld.base[0]
    hills = fld.hills
    for i in range(hills.shape[0]):
        dx = x - hills[i, 0]
        dy = y - hills[i, 1]
        w = hills[i, 3]
        e = hills[i, 2] * math.exp(-(dx * dx + dy * dy) / w)
        f += e
        fx -= 2.0 * dx / w * e
        fy -= 2.0 * dy / w * e
        fxx += (4.0 * dx * dx / (w * w) - 2.0 / w) * e
        fxy += 4.0 * dx * dy / (w * w) * e
        fyy += (4.0 * dy * dy / (w * w) - 2.0 / w) * e
    return f, fx, fy, fxx, fxy, fyy


@kernel(inline="always")
def threat_penalty(x, y, t, fld):
    """Threat penalty p(x, y, t) and its partials.

    Returns ``(p, p_x, p_y, p_t)``; a threat moving with velocity v has p_t = -grad p . v.
    """
    p = px = py = pt = 0.0
    th = fld.threats
    for i in range(th.shape[0]):
        dx = x - (th[i, 0] + th[i, 4] * t)
        dy = y - (th[i, 1] + th[i, 5] * t)
        w = th[i, 3]
        e = th[i, 2] * math.exp(-(dx * dx + dy * dy) / w)
        ex = -2.0 * dx / w * e
        ey = -2.0 * dy / w * e
        p += e
        px += ex
        py += ey
        pt -= ex * th[i, 4] + ey * th[i, 5]
    return p, px, py, pt


@kernel(inline="always")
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


@kernel()
def cost_rate(x, y, t, K, fld):
    """The running cost L = (1 - K) + K g(x, y, t), g = terrain + threat penalty."""
    f = terrain(x, y, fld)[0]
    p = threat_penalty(x, y, t, fld)[0]
    return 1.0 - K + K * (f + p)


@kernel()
def heights(x, y, fld):
    """Terrain height at many points (1-D arrays ``x``, ``y``): for maps and profiles."""
    out = np.empty(x.shape[0])
    for i in range(x.shape[0]):
        out[i] = terrain(x[i], y[i], fld)[0]
    return out


@kernel()
def penalties(x, y, t, fld, part=0):
    """Threat penalty at many points and times (1-D arrays): with ``part`` 0 the penalty p,
    1 and 2 its x and y partials, 3 its time derivative p_t (see :func:`threat_penalty`)."""
    out = np.empty(x.shape[0])
    for i in range(x.shape[0]):
        out[i] = threat_penalty(x[i], y[i], t[i], fld)[part]
    return out


@kernel()
def winds(x, y, fld):
    """Wind (u, v) at many points (1-D arrays); shape (n, 2)."""
    out = np.empty((x.shape[0], 2))
    for i in range(x.shape[0]):
        u, v = wind(x[i], y[i], fld)[:2]
        out[i, 0] = u
        out[i, 1] = v
    return out
