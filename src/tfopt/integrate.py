"""Compiled integration of extremals to their closest approaches to the target.

A fixed-step classical Runge-Kutta (RK4) scheme integrates the reduced-order system from
(x0, y0, H0, psi0) at t0. The final time is free: every local minimum of the distance to the
(moving) target is located inside its step by the Illinois method on partial RK4 steps, and
pass k of the target is arrival *branch* k, with the signed miss there as the shooting
residual. Extremals are followed up to a time and a cost beyond which none can be optimal.

Status codes (``STATUS_*``): arrived, no closest approach before ``t_max``, left the domain of
the reduced formulation (n . F <= 0 or a non-finite state), left the terrain's domain.
"""

from __future__ import annotations

import math
import os
from concurrent.futures import ThreadPoolExecutor

import numpy as np

from tfopt.optimality import reduced_rhs, reduced_rhs_inline, terminal_hamiltonian
from tfopt.physics.eom import direction, ground_speed
from tfopt.physics.fields import cost_rate, terrain, wind
from tfopt.physics.jit import kernel

STATUS_ARRIVED = 0
STATUS_TIMEOUT = 1
STATUS_SINGULAR = 2
STATUS_OUTSIDE = 3
STATUS_MESSAGES = {
    STATUS_ARRIVED: "reached its closest approach to the target",
    STATUS_TIMEOUT: "found no closest approach to the target before the time limit",
    STATUS_SINGULAR: "left the domain of the reduced formulation (wind not slower than the "
    "airspeed along the heading, or a singular costate)",
    STATUS_OUTSIDE: "left the terrain's domain",
}
NSTATE = 5
# columns of a batch summary row
SUMMARY_COLUMNS = ("status", "final_time", "miss", "h_error", "J", "H_final", "psi_final")
# passes of the target followed as separate arrival branches
BRANCHES = 3


@kernel()
def _rk4_step(t, st, dt, V, K, eom, fld, k1, k2, k3, k4, tmp, out, dout):
    """One RK4 step from (t, st), with k1 = f(t, st) given.

    Writes the new state to ``out`` and f there to ``dout`` (the next step's k1); returns the
    smallest n . F met. The four evaluations share one inlined right-hand side.
    """
    m = np.inf
    for stage in range(4):
        if stage == 0:
            for i in range(NSTATE):
                tmp[i] = st[i] + 0.5 * dt * k1[i]
            ts, kout = t + 0.5 * dt, k2
        elif stage == 1:
            for i in range(NSTATE):
                tmp[i] = st[i] + 0.5 * dt * k2[i]
            ts, kout = t + 0.5 * dt, k3
        elif stage == 2:
            for i in range(NSTATE):
                tmp[i] = st[i] + dt * k3[i]
            ts, kout = t + dt, k4
        else:
            for i in range(NSTATE):
                tmp[i] = st[i] + dt / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i])
                out[i] = tmp[i]
            ts, kout = t + dt, dout
        m = min(m, reduced_rhs_inline(ts, tmp, V, K, eom, fld, kout))
    return m


@kernel(inline="always")
def _record(rows, k, t, st):
    """rows[k] = [t, *st]. Element by element: a slice assignment compiles a shape check
    whose error message (string formatting) takes seconds to compile."""
    rows[k, 0] = t
    for i in range(NSTATE):
        rows[k, 1 + i] = st[i]


@kernel(inline="always")
def _copy(dst, src):
    for i in range(NSTATE):
        dst[i] = src[i]


@kernel()
def _range_rate(t, st, d, target):
    """(p - p_T) . (p' - v_T): negative while closing on the target."""
    rx = st[0] - (target[0] + target[2] * t)
    ry = st[1] - (target[1] + target[3] * t)
    return rx * (d[0] - target[2]) + ry * (d[1] - target[3])


@kernel()
def _inside(st, box):
    return box[0] <= st[0] <= box[1] and box[2] <= st[1] <= box[3]


@kernel()
def _locate_minimum(t, st, h, rr, rrnew, V, K, eom, fld, target, k1, k2, k3, k4, tmp, out):
    """Closest approach inside (t, t + h]: Illinois on partial RK4 steps from (t, st).

    Writes the state there to ``out`` and returns its time offset from t.
    """
    dnew = np.empty(NSTATE)
    a, fa, b, fb = 0.0, rr, h, rrnew
    side = 0
    tau = h
    for _ in range(60):
        tau = (a * fb - b * fa) / (fb - fa)
        _rk4_step(t, st, tau, V, K, eom, fld, k1, k2, k3, k4, tmp, out, dnew)
        ftau = _range_rate(t + tau, out, dnew, target)
        if ftau < 0.0:
            a, fa = tau, ftau
            if side == -1:
                fb *= 0.5
            side = -1
        else:
            b, fb = tau, ftau
            if side == 1:
                fa *= 0.5
            side = 1
        if b - a <= 1e-13 * h or ftau == 0.0:
            break
    return tau


@kernel()
def _distance(t, st, target):
    return math.hypot(st[0] - (target[0] + target[2] * t), st[1] - (target[1] + target[3] * t))


@kernel()
def shoot(s0, t0, dt, limits, V, K, eom, fld, target, box, traj, events, branch):
    """Integrate one extremal from ``s0 = [x, y, H, psi, J]`` at ``t0``.

    ``limits = [t_max, j_max, c]``: the extremal is followed until ``t_max``, or until its
    cost so far plus ``c`` times its distance to the target (a lower bound of the cost still
    to come: ``c`` = L_min / the fastest closing speed) exceeds ``j_max``.

    Every local minimum of the distance to the target (a pass of the target) is an arrival
    candidate: pass k is *branch* k. Branch by branch the signed miss is continuous in the
    initial conditions, which the root finding needs (an extremal may meet the target only
    on a later pass). The states at the first ``events.shape[0]`` passes are written to
    ``events`` rows ``[t, x, y, H, psi, J]``; with ``branch >= 0`` integration stops at
    that pass.

    ``target`` is ``[x0, y0, vx, vy]`` (position at t = 0 and velocity); ``box`` is
    ``[xmin, xmax, ymin, ymax]`` of the terrain's domain. When ``traj`` has more than one row
    each step is recorded there as ``[t, x, y, H, psi, J]`` (ending at the pass ``branch``).
    Returns ``(status, number of recorded rows, number of passes)``: the status is arrived
    if pass ``branch`` (any pass, when ``branch < 0``) was reached.
    """
    record = traj.shape[0] > 1
    nmax = traj.shape[0] - 2 if record else 1 << 30
    nev = events.shape[0]
    st = s0.copy()
    new = np.empty(NSTATE)
    k1 = np.empty(NSTATE)
    k2 = np.empty(NSTATE)
    k3 = np.empty(NSTATE)
    k4 = np.empty(NSTATE)
    tmp = np.empty(NSTATE)
    dnew = np.empty(NSTATE)
    here = np.empty(NSTATE)
    t = t0
    nrow = 0
    passes = 0
    if record:
        _record(traj, 0, t, st)
        nrow = 1
    m = reduced_rhs(t, st, V, K, eom, fld, k1)
    rr = _range_rate(t, st, k1, target)
    status = STATUS_TIMEOUT
    t_max, j_max, c_go = limits[0], limits[1], limits[2]
    while t < t_max - 1e-12 * abs(t_max) and st[4] + c_go * _distance(t, st, target) <= j_max:
        if m <= 0.0:
            status = STATUS_SINGULAR
            break
        h = min(dt, t_max - t)
        m = _rk4_step(t, st, h, V, K, eom, fld, k1, k2, k3, k4, tmp, new, dnew)
        finite = True
        for i in range(NSTATE):
            if not math.isfinite(new[i]):
                finite = False
        if not finite or m <= 0.0:
            status = STATUS_SINGULAR
            break
        if not _inside(new, box):
            status = STATUS_OUTSIDE
            break
        rrnew = _range_rate(t + h, new, dnew, target)
        if rr < 0.0 and rrnew >= 0.0:
            tau = _locate_minimum(t, st, h, rr, rrnew, V, K, eom, fld, target,
                                  k1, k2, k3, k4, tmp, here)
            if passes < nev:
                _record(events, passes, t + tau, here)
            if passes == branch:
                if record and nrow <= nmax:
                    _record(traj, nrow, t + tau, here)
                    nrow += 1
                return STATUS_ARRIVED, nrow, passes + 1
            passes += 1
            if branch < 0 and passes >= nev:
                break  # every pass that is followed has been recorded
        _copy(st, new)
        _copy(k1, dnew)
        t += h
        rr = rrnew
        if record:
            if nrow > nmax:
                break
            _record(traj, nrow, t, st)
            nrow += 1
    if branch < 0 and passes > 0 and status != STATUS_SINGULAR:
        status = STATUS_ARRIVED
    return status, nrow, passes


@kernel()
def arrival(tf, st, V, K, eom, fld, target):
    """Shooting residuals at arrival: ``(signed miss, H - H_required)``.

    The signed miss is the cross product of the relative position with the unit relative
    velocity: at a closest approach its magnitude is the miss distance and its sign tells on
    which side the target was passed, so it is continuous in the initial conditions.
    """
    d = np.empty(NSTATE)
    reduced_rhs(tf, st, V, K, eom, fld, d)
    rx = st[0] - (target[0] + target[2] * tf)
    ry = st[1] - (target[1] + target[3] * tf)
    wx = d[0] - target[2]
    wy = d[1] - target[3]
    miss = (rx * wy - ry * wx) / math.sqrt(wx * wx + wy * wy)
    h_req = terminal_hamiltonian(st[0], st[1], tf, st[3], target[2], target[3], V, K, eom, fld)
    return miss, st[2] - h_req


@kernel(nogil=True)
def _shoot_strided(first, stride, h0, psi0, branch, x0, y0, t0, dt, limits, V, K, eom, fld,
                   target, box, out):
    dummy = np.empty((1, 6))
    s0 = np.empty(NSTATE)
    events = np.empty((out.shape[1], 6))
    for i in range(first, h0.shape[0], stride):
        s0[0] = x0
        s0[1] = y0
        s0[2] = h0[i]
        s0[3] = psi0[i]
        s0[4] = 0.0
        status, _, passes = shoot(s0, t0, dt, limits, V, K, eom, fld, target, box, dummy,
                                  events, branch[i])
        for k in range(out.shape[1]):
            reached = k < passes and (branch[i] < 0 or k == branch[i])
            out[i, k, 0] = STATUS_ARRIVED if reached else (
                status if status != STATUS_ARRIVED else STATUS_TIMEOUT)
            if reached:
                tf = events[k, 0]
                miss, herr = arrival(tf, events[k, 1:], V, K, eom, fld, target)
                out[i, k, 1] = tf
                out[i, k, 2] = miss
                out[i, k, 3] = herr
                out[i, k, 4] = events[k, 5]
                out[i, k, 5] = events[k, 3]
                out[i, k, 6] = events[k, 4]
            else:
                for c in range(1, 7):
                    out[i, k, c] = np.nan


@kernel()
def straight_path(x0, y0, t0, seg0, seg1, n, V, K, eom, fld):
    """Fly the straight segment (x0, y0) + s (seg0, seg1), s in [0, 1], at airspeed V.

    Midpoint rule over ``n`` pieces; returns ``(time, cost)``, or (-1, -1) where some piece
    has no positive ground speed (wind too strong along the track).
    """
    length = math.hypot(seg0, seg1)
    d0 = seg0 / length
    d1 = seg1 / length
    t = 0.0
    cost = 0.0
    for k in range(n):
        s = (k + 0.5) / n
        x = x0 + s * seg0
        y = y0 + s * seg1
        fx, fy = terrain(x, y, fld)[1:3]
        u, v = wind(x, y, fld)[:2]
        gs = ground_speed(eom, V, d0, d1, u, v, fx, fy)
        if gs <= 0.0:
            return -1.0, -1.0
        dt = length / n / gs
        t += dt
        cost += dt * cost_rate(x, y, t0 + t - 0.5 * dt, K, fld)
    return t, cost


@kernel()
def _leg_to(x0, y0, t0, T, target, box, n, V, K, eom, fld):
    """The straight leg from (x0, y0) at t0 to the target's position at t0 + T:
    ``(time, cost)``, (-1, -1) if it cannot be flown or ends outside ``box``."""
    px = target[0] + target[2] * (t0 + T)
    py = target[1] + target[3] * (t0 + T)
    if not (box[0] <= px <= box[1] and box[2] <= py <= box[3]):
        return -1.0, -1.0
    if px == x0 and py == y0:
        return 0.0, 0.0
    return straight_path(x0, y0, t0, px - x0, py - y0, n, V, K, eom, fld)


@kernel()
def _intercept_leg(x0, y0, t0, target, box, n, V, K, eom, fld):
    """Fly a straight ground track from (x0, y0) at t0 to where it meets the target.

    The meeting time T solves g(T) = (time of the straight leg to the target's position at
    t0 + T) - T = 0, found by the secant method from T = 0 (a fixed target needs one
    step). Returns ``(time, cost)``, or (-1, -1) if there is no such leg (no positive ground
    speed, no convergence, or the meeting point outside ``box``).
    """
    ta, _ = _leg_to(x0, y0, t0, 0.0, target, box, n, V, K, eom, fld)
    if ta < 0.0:
        return -1.0, -1.0
    Ta, ga = 0.0, ta
    Tb = ta
    for _ in range(30):
        tb, cb = _leg_to(x0, y0, t0, Tb, target, box, n, V, K, eom, fld)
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
def two_leg_bound(x0, y0, t0, waypoints, target, box, n, V, K, eom, fld):
    """The cheapest flyable path of two straight ground legs: to a waypoint (rows [x, y] of
    ``waypoints``, inside ``box``), then to where it meets the target.

    Each leg is flown at airspeed V with the heading that holds the track in the wind (the
    midpoint rule over ``n`` pieces, as :func:`straight_path`), so the cost is that of an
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
        t1, c1 = straight_path(x0, y0, t0, wx - x0, wy - y0, n, V, K, eom, fld)
        if t1 < 0.0:
            continue
        t2, c2 = _intercept_leg(wx, wy, t0 + t1, target, box, n, V, K, eom, fld)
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
def _flight_rate(t, x, y, tk, psik, V, K, eom, fld):
    psi = _heading_at(t, tk, psik)
    fx, fy = terrain(x, y, fld)[1:3]
    u, v = wind(x, y, fld)[:2]
    a1, a2 = direction(eom, math.cos(psi), math.sin(psi), fx, fy)[:2]
    return V * a1 + u, V * a2 + v, cost_rate(x, y, t, K, fld)


@kernel()
def fly_headings(tk, psik, x0, y0, tf, dt, V, K, eom, fld, out):
    """Fly the heading schedule psi(t) (linear between the samples ``(tk, psik)``) from
    (x0, y0) at tk[0] to tf, by RK4 with steps of at most ``dt``.

    Rows ``[t, x, y, psi, J]`` are written to ``out``; returns how many. The path of a
    direct transcription, flown through the same equations of motion as the extremals.
    """
    n = max(1, int(math.ceil((tf - tk[0]) / dt)))
    n = min(n, out.shape[0] - 1)
    h = (tf - tk[0]) / n
    t, x, y, J = tk[0], x0, y0, 0.0
    for i in range(n + 1):
        out[i, 0] = t
        out[i, 1] = x
        out[i, 2] = y
        out[i, 3] = _heading_at(t, tk, psik)
        out[i, 4] = J
        if i == n:
            break
        k1 = _flight_rate(t, x, y, tk, psik, V, K, eom, fld)
        k2 = _flight_rate(t + 0.5 * h, x + 0.5 * h * k1[0], y + 0.5 * h * k1[1], tk, psik,
                          V, K, eom, fld)
        k3 = _flight_rate(t + 0.5 * h, x + 0.5 * h * k2[0], y + 0.5 * h * k2[1], tk, psik,
                          V, K, eom, fld)
        k4 = _flight_rate(t + h, x + h * k3[0], y + h * k3[1], tk, psik, V, K, eom, fld)
        x += h / 6.0 * (k1[0] + 2.0 * k2[0] + 2.0 * k3[0] + k4[0])
        y += h / 6.0 * (k1[1] + 2.0 * k2[1] + 2.0 * k3[1] + k4[1])
        J += h / 6.0 * (k1[2] + 2.0 * k2[2] + 2.0 * k3[2] + k4[2])
        t = tk[0] + (i + 1) * h
    return n + 1


_POOL = None
BATCH_THREADS = min(os.cpu_count() or 1, 8)


def set_batch_threads(n: int) -> None:
    """Threads that share a batch of extremals (default: one per core, at most 8)."""
    global BATCH_THREADS, _POOL
    BATCH_THREADS = max(1, int(n))
    if _POOL is not None:
        _POOL.shutdown()
        _POOL = None


def shoot_batch(h0, psi0, branch, x0, y0, t0, dt, limits, V, K, eom, fld, target, box, out):
    """Integrate many extremals (one per (h0[i], psi0[i])) and summarise their passes.

    ``out[i, k]`` summarises pass k of extremal i (columns :data:`SUMMARY_COLUMNS`; NaN
    where that pass was not reached). ``branch[i] >= 0`` stops extremal i at that pass and
    fills only ``out[i, branch[i]]``; -1 follows it to its end. The compiled loop releases
    the GIL, so threads share the batch (interleaved, since neighbouring initial conditions
    have similar lengths).
    """
    global _POOL
    args = (h0, psi0, branch, x0, y0, t0, dt, limits, V, K, eom, fld, target, box, out)
    n = min(BATCH_THREADS, max(1, h0.shape[0] // 8))
    if n == 1:
        _shoot_strided(0, 1, *args)
        return
    if _POOL is None:
        _POOL = ThreadPoolExecutor(BATCH_THREADS, thread_name_prefix="tfopt-shoot")
    for f in [_POOL.submit(_shoot_strided, k, n, *args) for k in range(n)]:
        f.result()
