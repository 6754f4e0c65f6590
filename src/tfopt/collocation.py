"""What the direct transcriptions share (the SLSQP and IPOPT verifiers, the long-route
solver): a start from a path, timed as flown at its ground speed, and the scaled unknowns'
start and bounds. Neither a solver nor a verifier: both layers import it."""

from __future__ import annotations

import math

import numpy as np

from tfopt.core.eom import EOM_SIMPLIFIED, ground_speed
from tfopt.core.fields import terrain, wind


def heading_for_track(problem, x, y, gx, gy):
    """Heading that flies the ground direction (gx, gy) at (x, y), allowing for the wind."""
    psi = np.empty(x.size)
    for i in range(x.size):
        n = math.hypot(gx[i], gy[i])
        d0, d1 = (gx[i] / n, gy[i] / n) if n > 0 else (1.0, 0.0)
        fx, fy = terrain(x[i], y[i], problem.fields)[1:3]
        u, v = wind(x[i], y[i], problem.fields)[:2]
        s = ground_speed(problem.eom, problem.V, d0, d1, u, v, fx, fy)
        if not s > 0.0:
            s = problem.V
        ax, ay = s * d0 - u, s * d1 - v  # air-relative horizontal velocity
        if problem.eom == EOM_SIMPLIFIED:
            psi[i] = math.atan2(ay, ax)
        else:  # invert M = [[1/A1, m12], [0, A1/A2]]
            A1 = math.sqrt(1 + fx * fx)
            A2 = math.sqrt(1 + fx * fx + fy * fy)
            sn = ay * A2 / A1
            cs = (ax + fx * fy / (A1 * A2) * sn) * A1
            psi[i] = math.atan2(sn, cs)
    return psi


def straight_path(problem, n=33):
    """The straight line from the start to the still-air intercept point of the target."""
    s = np.linspace(0.0, 1.0, n)[:, None]
    return np.array([problem.x0, problem.y0]) + s * problem.still_air_intercept()[1]


def initial_guess(problem, initial, tau, tau_mid):
    """(x, y, psi at knots, psi at midpoints, duration) from a path or a previous result."""
    if initial is None:
        initial = straight_path(problem)
    if hasattr(initial, "path") and not hasattr(initial, "psi"):  # a GridResult
        initial = initial.path
    if hasattr(initial, "psi"):  # a previous DirectResult: interpolate in normalised time
        s = (initial.t - initial.t[0]) / initial.duration
        s_mid = 0.5 * (s[:-1] + s[1:])
        ps = np.unwrap(np.concatenate([initial.psi, initial.psi_mid]))
        order = np.argsort(np.concatenate([s, s_mid]))
        ss, ps = np.concatenate([s, s_mid])[order], ps[order]
        return (np.interp(tau, s, initial.x), np.interp(tau, s, initial.y),
                np.interp(tau, ss, ps), np.interp(tau_mid, ss, ps), initial.duration)
    pts = np.asarray(initial, dtype=float)
    keep = np.concatenate([[True], np.hypot(*np.diff(pts, axis=0).T) > 0])
    pts = pts[keep]
    if pts.shape[0] < 2:
        raise ValueError("the initial path needs at least two distinct points")
    # time along the path: each segment flown straight at its midpoint's ground speed
    seg = np.diff(pts, axis=0)
    ell = np.hypot(*seg.T)
    dt = np.empty(ell.size)
    for i in range(ell.size):
        xm, ym = pts[i] + 0.5 * seg[i]
        u, v = wind(xm, ym, problem.fields)[:2]
        fx, fy = terrain(xm, ym, problem.fields)[1:3]
        gs = ground_speed(problem.eom, problem.V, seg[i, 0] / ell[i], seg[i, 1] / ell[i], u, v,
                          fx, fy)
        dt[i] = ell[i] / (gs if gs > 0 else problem.V)
    tcum = np.concatenate([[0.0], np.cumsum(dt)])
    T = tcum[-1]
    tt = np.concatenate([tau, tau_mid]) * T
    xs = np.interp(tt, tcum, pts[:, 0])
    ys = np.interp(tt, tcum, pts[:, 1])
    # ground direction: the path's segment direction at each sample
    k = np.clip(np.searchsorted(tcum, tt, side="right") - 1, 0, ell.size - 1)
    psi = np.unwrap(heading_for_track(problem, xs, ys, seg[k, 0], seg[k, 1]))
    n = tau.size
    return xs[:n], ys[:n], psi[:n], psi[n:], T


def scaled_start_and_bounds(problem, xs, ys, psi, T):
    """The unknowns ``[x (M), y (M), psi (M), T]`` scaled as the IPOPT transcriptions take
    them (positions relative to the start over the start-target distance D, time over D/V)
    from a start ``(xs, ys, psi, T)``, with their bounds: positions inside the terrain's
    box, a positive duration. Returns ``(w0, lbx, ubx)``."""
    M = len(xs)
    D = max(problem.distance, 1e-12)
    Tref = D / problem.V
    w0 = np.concatenate([(xs - problem.x0) / D, (ys - problem.y0) / D, psi, [T / Tref]])
    lbx = np.full(w0.size, -np.inf)
    ubx = np.full(w0.size, np.inf)
    b = problem.box
    lbx[:M], ubx[:M] = (b[0] - problem.x0) / D, (b[1] - problem.x0) / D
    lbx[M:2 * M], ubx[M:2 * M] = (b[2] - problem.y0) / D, (b[3] - problem.y0) / D
    lbx[-1] = MIN_SCALED_DURATION
    return w0, lbx, ubx


MIN_SCALED_DURATION = 1e-3  # of D/V: the flight time stays positive
