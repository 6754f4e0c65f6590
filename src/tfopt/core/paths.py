"""Compiled straight legs and flown heading schedules: the admissible paths that bound J.

A straight ground leg is flown at airspeed V with the heading that holds its track in the
wind (:func:`straight_leg`); :func:`two_leg_bound` takes the cheapest of many two-leg paths
to the (moving) target, an upper bound of the optimal cost; :func:`fly_headings` flies a
heading schedule through the same equations of motion as the extremals.
"""

from __future__ import annotations

import math

import numpy as np

from tfopt.core.eom import direction, ground_speed, velocity
from tfopt.core.fields import cost_rate_over, terrain, wind
from tfopt.core.jit import kernel
from tfopt.core.layout import FLOWN


@kernel()
def straight_leg(x0, y0, t0, seg0, seg1, n, dyn, fld):
    """Fly the straight segment (x0, y0) + s (seg0, seg1), s in [0, 1], at airspeed V
    (``dyn``, a :class:`~tfopt.core.layout.Dynamics`), from time t0.

    Midpoint rule over ``n`` pieces; returns ``(time, cost)``, or (-1, -1) where some piece
    has no positive ground speed (wind too strong along the track).
    """
    length = math.hypot(seg0, seg1)
    t = 0.0
    cost = 0.0
    for k in range(n):
        dt, x, y, f = _piece(x0, y0, seg0, seg1, length, k, n, dyn, fld)
        if dt < 0.0:
            return -1.0, -1.0
        t += dt
        cost += dt * cost_rate_over(f, x, y, t0 + t - 0.5 * dt, dyn.K, fld)
    return t, cost


@kernel(inline="always")
def _piece(x0, y0, seg0, seg1, length, k, n, dyn, fld):
    """Piece k of n of the straight leg (x0, y0) + s (seg0, seg1) by the midpoint rule:
    ``(dt, x, y)``, its duration and its midpoint; dt = -1 where the ground speed there is not
    positive; f, the terrain's height there. (One body for :func:`straight_leg` and
    :func:`record_leg`, so that a recorded leg takes the time the bound's does.)"""
    d0 = seg0 / length
    d1 = seg1 / length
    s = (k + 0.5) / n
    x = x0 + s * seg0
    y = y0 + s * seg1
    f, fx, fy = terrain(x, y, fld)[:3]
    u, v = wind(x, y, fld)[:2]
    gs = ground_speed(dyn.eom, dyn.V, d0, d1, u, v, fx, fy)
    if gs <= 0.0:
        return -1.0, x, y, f
    return length / n / gs, x, y, f


@kernel()
def track_heading(eom, V, d0, d1, gs, u, v, fx, fy):
    """The heading psi that flies the ground velocity gs (d0, d1) in the wind (u, v):
    V a(psi) = gs d - w, a = M (cos psi, sin psi) (:func:`tfopt.core.eom.direction`)."""
    r0 = gs * d0 - u
    r1 = gs * d1 - v
    m11, m21 = direction(eom, 1.0, 0.0, fx, fy)[:2]  # M's columns
    m12, m22 = direction(eom, 0.0, 1.0, fx, fy)[:2]
    det = m11 * m22 - m12 * m21
    return math.atan2((m11 * r1 - m21 * r0) / det, (m22 * r0 - m12 * r1) / det)


@kernel()
def record_leg(x0, y0, t0, j0, seg0, seg1, n, dyn, fld, out):
    """:func:`straight_leg` recorded: ``out[k]`` = [t, x, y, psi, J] (a
    :data:`~tfopt.core.layout.FLOWN` row) at s = k / n, k = 0..n, from time ``t0`` and cost
    ``j0``, psi the heading that holds the track there. Returns False where some piece has no
    positive ground speed (``out`` is then incomplete)."""
    length = math.hypot(seg0, seg1)
    d0 = seg0 / length
    d1 = seg1 / length
    t = 0.0
    cost = 0.0
    for k in range(n + 1):
        x = x0 + seg0 if k == n else x0 + k / n * seg0  # (the end exactly)
        y = y0 + seg1 if k == n else y0 + k / n * seg1
        fx, fy = terrain(x, y, fld)[1:3]
        u, v = wind(x, y, fld)[:2]
        gs = ground_speed(dyn.eom, dyn.V, d0, d1, u, v, fx, fy)
        if gs <= 0.0:
            return False
        out[k, FLOWN.t] = t0 + t
        out[k, FLOWN.x] = x
        out[k, FLOWN.y] = y
        out[k, FLOWN.psi] = track_heading(dyn.eom, dyn.V, d0, d1, gs, u, v, fx, fy)
        out[k, FLOWN.J] = j0 + cost
        if k == n:
            break
        dt, xm, ym, f = _piece(x0, y0, seg0, seg1, length, k, n, dyn, fld)  # as straight_leg
        if dt < 0.0:
            return False
        t += dt
        cost += dt * cost_rate_over(f, xm, ym, t0 + t - 0.5 * dt, dyn.K, fld)
    return True


@kernel()
def _leg_to(x0, y0, t0, T, goal, n, dyn, fld):
    """The straight leg from (x0, y0) at t0 to the target's position at t0 + T:
    ``(time, cost)``, (-1, -1) if it cannot be flown or ends outside the goal's box."""
    target, box = goal
    px = target[0] + target[2] * (t0 + T)
    py = target[1] + target[3] * (t0 + T)
    if not (box[0] <= px <= box[1] and box[2] <= py <= box[3]):
        return -1.0, -1.0
    if px == x0 and py == y0:
        return 0.0, 0.0
    return straight_leg(x0, y0, t0, px - x0, py - y0, n, dyn, fld)


@kernel()
def intercept_leg(x0, y0, t0, goal, n, dyn, fld):
    """Fly a straight ground track from (x0, y0) at t0 to where it meets the target.

    The meeting time T solves g(T) = (time of the straight leg to the target's position at
    t0 + T) - T = 0, found by the secant method from T = 0 (a fixed target needs none: the
    leg to where it is at t0). Returns ``(time, cost)``, or (-1, -1) if there is no such leg
    (no positive ground speed, no convergence, or the meeting point outside the goal's box).
    """
    ta, ca = _leg_to(x0, y0, t0, 0.0, goal, n, dyn, fld)
    if ta < 0.0:
        return -1.0, -1.0
    if goal.target[2] == 0.0 and goal.target[3] == 0.0:
        return ta, ca  # a fixed target: that leg (the secant's step would fly it again)
    Ta, ga = 0.0, ta
    Tb = ta
    for _ in range(30):
        tb, cb = _leg_to(x0, y0, t0, Tb, goal, n, dyn, fld)
        if tb < 0.0:
            return -1.0, -1.0
        gb = tb - Tb
        if abs(gb) <= 1e-10 * max(1.0, tb):
            return tb, cb
        if gb == ga:
            return -1.0, -1.0
        Ta, ga, Tb = Tb, gb, Tb - gb * (Tb - Ta) / (gb - ga)
        if not Tb >= 0.0:
            return -1.0, -1.0
    return -1.0, -1.0


@kernel()
def two_leg_bound(x0, y0, t0, waypoints, goal, n, dyn, fld):
    """The cheapest flyable path of two straight ground legs: to a waypoint (rows [x, y] of
    ``waypoints``, inside the box of ``goal``, a :class:`~tfopt.core.layout.Goal`), then to
    where it meets the target.

    Each leg is flown at airspeed V with the heading that holds the track in the wind (the
    midpoint rule over ``n`` pieces, as :func:`straight_leg`), so the cost is that of an
    admissible path: an upper bound of the optimal J. Returns ``(cost, waypoint index,
    arrival time)``, (inf, -1, nan) if no such path exists.
    """
    best = np.inf
    which = -1
    arrival = np.nan
    for k in range(waypoints.shape[0]):
        wx = waypoints[k, 0]
        wy = waypoints[k, 1]
        if wx == x0 and wy == y0:
            continue
        t1, c1 = straight_leg(x0, y0, t0, wx - x0, wy - y0, n, dyn, fld)
        if t1 < 0.0:
            continue
        t2, c2 = intercept_leg(wx, wy, t0 + t1, goal, n, dyn, fld)
        if t2 < 0.0:
            continue
        if c1 + c2 < best:
            best, which, arrival = c1 + c2, k, t0 + t1 + t2
    return best, which, arrival


@kernel()
def _heading_at(t, tk, psik):
    """psi(t) linear between the samples (tk, psik), held beyond them."""
    n = tk.shape[0]
    if t <= tk[0]:
        return psik[0]
    if t >= tk[n - 1]:
        return psik[n - 1]
    lo, hi = 0, n - 1
    while hi - lo > 1:
        mid = (lo + hi) >> 1
        if t < tk[mid]:
            hi = mid
        else:
            lo = mid
    w = (t - tk[lo]) / (tk[hi] - tk[lo])
    return psik[lo] + w * (psik[hi] - psik[lo])


@kernel()
def _flight_rate(t, x, y, tk, psik, dyn, fld):
    psi = _heading_at(t, tk, psik)
    f, fx, fy = terrain(x, y, fld)[:3]
    u, v = wind(x, y, fld)[:2]
    xdot, ydot = velocity(dyn.eom, dyn.V, psi, fx, fy, u, v)
    return xdot, ydot, cost_rate_over(f, x, y, t, dyn.K, fld)


@kernel()
def fly_headings(tk, psik, x0, y0, tf, dt, dyn, fld, out):
    """Fly the heading schedule psi(t) (linear between the samples ``(tk, psik)``) from
    (x0, y0) at tk[0] to tf, by RK4 with steps of at most ``dt``.

    Rows ``[t, x, y, psi, J]`` (:data:`~tfopt.core.layout.FLOWN`) are written to ``out``;
    returns how many. The path of a
    direct transcription, flown through the same equations of motion as the extremals.
    """
    n = max(1, int(math.ceil((tf - tk[0]) / dt)))
    n = min(n, out.shape[0] - 1)
    h = (tf - tk[0]) / n
    t, x, y, J = tk[0], x0, y0, 0.0
    for i in range(n + 1):
        out[i, FLOWN.t] = t
        out[i, FLOWN.x] = x
        out[i, FLOWN.y] = y
        out[i, FLOWN.psi] = _heading_at(t, tk, psik)
        out[i, FLOWN.J] = J
        if i == n:
            break
        k1 = _flight_rate(t, x, y, tk, psik, dyn, fld)
        k2 = _flight_rate(t + 0.5 * h, x + 0.5 * h * k1[0], y + 0.5 * h * k1[1], tk, psik,
                          dyn, fld)
        k3 = _flight_rate(t + 0.5 * h, x + 0.5 * h * k2[0], y + 0.5 * h * k2[1], tk, psik,
                          dyn, fld)
        k4 = _flight_rate(t + h, x + h * k3[0], y + h * k3[1], tk, psik, dyn, fld)
        x += h / 6.0 * (k1[0] + 2.0 * k2[0] + 2.0 * k3[0] + k4[0])
        y += h / 6.0 * (k1[1] + 2.0 * k2[1] + 2.0 * k3[1] + k4[1])
        J += h / 6.0 * (k1[2] + 2.0 * k2[2] + 2.0 * k3[2] + k4[2])
        t = tk[0] + (i + 1) * h
    return n + 1
