"""The two reduced-order equations of motion (paper eqs. 1-4) as compiled kernels.

State ``(x, y)`` (north, east), heading ``psi`` (rad, from north toward east), constant
airspeed ``V``. Both variants write the ground velocity as

    (x', y') = V a(psi; f_x, f_y) + (u, v),      a = M(f_x, f_y) (cos psi, sin psi)

**Tangent plane** (eqs. 1-2): the vehicle flies at speed V inside the terrain's local tangent
plane, whose axes are e1 = (1, 0, f_x)/A1 and e2 = n x e1 (n the unit normal), with
A1 = sqrt(1 + f_x^2), A2 = sqrt(1 + f_x^2 + f_y^2). Projecting V (cos psi e1 + sin psi e2)
on the level plane gives

    M = [[1/A1, -f_x f_y / (A1 A2)],
         [0,     A1 / A2          ]].

**Simplified** (eqs. 3-4): M is the identity (the slope is neglected).

``EOM_TANGENT`` and ``EOM_SIMPLIFIED`` are the integer codes the kernels take.
"""

from __future__ import annotations

import math

import numpy as np

from tfopt.core.arrays import EOM_CODES, EOM_SIMPLIFIED, EOM_TANGENT  # noqa: F401
from tfopt.core.jit import kernel


@kernel(inline="always")
def direction(eom, c, s, p, q):
    """Direction a = M(p, q) (c, s) and its partials with respect to p = f_x and q = f_y.

    Returns ``(a1, a2, da1_dp, da1_dq, da2_dp, da2_dq)``. Called with (c, s) =
    (cos psi, sin psi) it gives a; with (-sin psi, cos psi) it gives a_psi.
    """
    if eom == EOM_SIMPLIFIED:
        return c, s, 0.0, 0.0, 0.0, 0.0
    a1sq = 1.0 + p * p
    a2sq = a1sq + q * q
    A1 = math.sqrt(a1sq)
    A2 = math.sqrt(a2sq)
    # two divisions, side by side, instead of seven (of the right-hand side's fifteen)
    r1 = 1.0 / A1
    r2 = 1.0 / A2
    inv12 = r1 * r2
    r1sq = r1 * r1  # 1 / A1^2
    r2sq = r2 * r2  # 1 / A2^2
    m12 = -p * q * inv12
    a1 = c * r1 + m12 * s
    a2 = A1 * r2 * s
    # d(p q / (A1 A2)) / dp and / dq
    dpq_dp = q * inv12 * (1.0 - p * p * r1sq - p * p * r2sq)
    dpq_dq = p * inv12 * (1.0 - q * q * r2sq)
    da1_dp = -c * p * (r1sq * r1) - s * dpq_dp
    da1_dq = -s * dpq_dq
    da2_dp = s * p * (inv12 - A1 * (r2sq * r2))
    da2_dq = -s * A1 * q * (r2sq * r2)
    return a1, a2, da1_dp, da1_dq, da2_dp, da2_dq


@kernel(inline="always")
def ground_velocity(V, a1, a2, u, v):
    """(x', y') = V a + (u, v): airspeed V along the direction a, plus the wind."""
    return V * a1 + u, V * a2 + v


@kernel()
def velocity(eom, V, psi, fx, fy, u, v):
    """Ground velocity (x', y') for heading psi; the EOM's right-hand side."""
    a1, a2 = direction(eom, math.cos(psi), math.sin(psi), fx, fy)[:2]
    return ground_velocity(V, a1, a2, u, v)


def airspeed(eom, xdot, ydot, u, v, fx, fy):
    """Airspeed implied by a ground velocity, the inverse check of :func:`velocity`.

    The air-relative horizontal velocity (x' - u, y' - v) is lifted onto the tangent plane
    (vertical component grad f . (x' - u, y' - v)) for the tangent-plane EOM, and kept level
    for the simplified one. Works on arrays.
    """
    du = np.asarray(xdot) - u
    dv = np.asarray(ydot) - v
    if eom == EOM_SIMPLIFIED:
        return np.hypot(du, dv)
    dz = fx * du + fy * dv
    return np.sqrt(du * du + dv * dv + dz * dz)


@kernel()
def ground_speed(eom, V, d0, d1, u, v, fx, fy):
    """Ground speed along the unit direction (d0, d1) at airspeed V in wind (u, v); -1 if none.

    The inverse of :func:`velocity` for a given track: the air-relative velocity s d - w has
    magnitude V in the level plane (simplified) or lifted onto the tangent plane (tangent),
    a quadratic in s whose positive root is the ground speed.
    """
    wd = u * d0 + v * d1
    ww = u * u + v * v
    if eom == EOM_SIMPLIFIED:
        qa = 1.0
        qb = -2.0 * wd
        qc = ww - V * V
    else:
        gd = fx * d0 + fy * d1
        gw = fx * u + fy * v
        qa = 1.0 + gd * gd
        qb = -2.0 * (wd + gd * gw)
        qc = ww + gw * gw - V * V
    disc = qb * qb - 4.0 * qa * qc
    if disc < 0.0:
        return -1.0
    s = (-qb + math.sqrt(disc)) / (2.0 * qa)
    return s if s > 0.0 else -1.0
