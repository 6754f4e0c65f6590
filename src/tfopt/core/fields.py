"""Terrain, threat and wind fields as compiled functions of plain arrays.

The arrays (:class:`~tfopt.core.arrays.FieldArrays`: shapes, units and frame) are described
in :mod:`tfopt.core.arrays`; the wind's formula lives there too, compiled here.
"""

from __future__ import annotations

import math

import numpy as np
from numba import types
from numba.extending import overload

from tfopt.core import arrays
from tfopt.core.arrays import VORTEX_CORE, FieldArrays, make_fields  # noqa: F401 (re-exported)
from tfopt.core.jit import kernel
from tfopt.core.spline import bicubic_eval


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


# the one formula (tfopt.core.arrays.wind), compiled for the kernels
wind = kernel(inline="always")(arrays.wind)


@kernel()
def cost_rate(x, y, t, K, fld):
    """The running cost L = (1 - K) + K g(x, y, t), g = terrain + threat penalty."""
    return cost_rate_over(terrain(x, y, fld)[0], x, y, t, K, fld)


@kernel(inline="always")
def cost_rate_over(f, x, y, t, K, fld):
    """:func:`cost_rate` where the terrain's height f at (x, y) is known already (a caller
    that read the terrain there for its slopes)."""
    return 1.0 - K + K * (f + threat_penalty(x, y, t, fld)[0])


@kernel()
def heights(x, y, fld):
    """Terrain height at many points (1-D arrays ``x``, ``y``): for maps and profiles."""
    out = np.empty(x.shape[0])
    for i in range(x.shape[0]):
        out[i] = terrain(x[i], y[i], fld)[0]
    return out


@kernel()
def cost_rates(x, y, t, K, fld):
    """The running cost L (:func:`cost_rate`) at many points and times (1-D arrays)."""
    out = np.empty(x.shape[0])
    for i in range(x.shape[0]):
        out[i] = cost_rate(x[i], y[i], t[i], K, fld)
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
