"""The fields and the EOMs again, as CasADi expressions, for the IPOPT transcriptions.

The same physics as :mod:`tfopt.core.fields` and :mod:`tfopt.core.eom` (hills, threats,
the affine wind and vortices with the same core regularisation ``VORTEX_CORE``, both EOMs),
built from the arrays of a :class:`~tfopt.core.fields.FieldArrays` as constants. The DEM's
part of the terrain is an expression the caller supplies (its per-cell polynomial, or the
B-spline it came from). CasADi is imported by the caller and passed in as ``ca``, so that
importing tfopt does not import it.
"""

from __future__ import annotations

from tfopt.core.eom import EOM_SIMPLIFIED
from tfopt.core.fields import VORTEX_CORE


def terrain_height(ca, x, y, fld, dem_height=0):
    """f = base + hills + ``dem_height`` (an expression in x, y)."""
    f = fld.base[0] + dem_height
    for hx, hy, height, area in fld.hills:
        f = f + height * ca.exp(-((x - hx) ** 2 + (y - hy) ** 2) / area)
    return f


def threat_penalty(ca, x, y, t, fld):
    """p(x, y, t), the threats' centres moving with their velocities."""
    p = 0
    for x0, y0, height, area, vx, vy in fld.threats:
        p = p + height * ca.exp(-((x - x0 - vx * t) ** 2 + (y - y0 - vy * t) ** 2) / area)
    return p


def wind(ca, x, y, fld):
    """(u, v): the affine wind plus the vortices (clockwise sense +1 on a map)."""
    u0, v0, ux, uy, vx, vy = fld.wind_affine
    u = u0 + ux * x + uy * y
    v = v0 + vx * x + vy * y
    for cx, cy, strength, area, sense in fld.vortices:
        dx, dy = x - cx, y - cy
        r2 = dx * dx + dy * dy
        phi = strength * ca.exp(-r2 / area) / ca.sqrt(r2 + VORTEX_CORE ** 2 * area)
        u = u - sense * phi * dy
        v = v + sense * phi * dx
    return u, v


def velocity(ca, eom, V, psi, fx, fy, u, v):
    """The EOM's ground velocity (x', y') = V a(psi; f_x, f_y) + (u, v), a = M (cos, sin)
    with M of :mod:`tfopt.core.eom` (the simplified EOM does not use f_x, f_y)."""
    c, s = ca.cos(psi), ca.sin(psi)
    if eom == EOM_SIMPLIFIED:
        a1, a2 = c, s
    else:  # the tangent plane's axes projected on the level plane
        A1 = ca.sqrt(1 + fx * fx)
        A2 = ca.sqrt(1 + fx * fx + fy * fy)
        a1 = c / A1 - fx * fy / (A1 * A2) * s
        a2 = A1 / A2 * s
    return V * a1 + u, V * a2 + v


def point_expressions(ca, x, y, psi, t, eom, V, K, fld, dem_height=0):
    """``(x', y', L)`` at one point: F = V a(psi; f_x, f_y) + w, L = (1 - K) + K (f + p)."""
    f = terrain_height(ca, x, y, fld, dem_height)
    fx = fy = None
    if eom != EOM_SIMPLIFIED:
        grad = ca.gradient(f, ca.vertcat(x, y))
        fx, fy = grad[0], grad[1]
    u, v = wind(ca, x, y, fld)
    xdot, ydot = velocity(ca, eom, V, psi, fx, fy, u, v)
    L = 1.0 - K + K * (f + threat_penalty(ca, x, y, t, fld))
    return xdot, ydot, L
