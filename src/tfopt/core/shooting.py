"""Compiled integration of extremals to their closest approaches to the target.

A fixed-step classical Runge-Kutta (RK4) scheme integrates the reduced-order system from
(x0, y0, H0, psi0) at t0. The final time is free: every local minimum of the distance to the
(moving) target is located inside its step by the Illinois method on partial RK4 steps, and
pass k of the target is arrival *branch* k, with the signed miss there as the shooting
residual. Extremals are followed up to a time and a cost beyond which none can be optimal.

Status codes (``STATUS_*``): arrived, no closest approach before ``t_max``, left the domain of
the reduced formulation (n . F <= 0, a non-finite state, or a heading that turns by more than
:data:`MAX_TURN` in one step, which the step does not resolve), left the terrain's domain.
"""

from __future__ import annotations

import math
import os
from concurrent.futures import ThreadPoolExecutor

import numpy as np

from tfopt.core.jit import kernel
from tfopt.core.layout import (  # noqa: F401 (re-exported)
    BRANCHES,
    NROW,
    NSTATE,
    NSUMMARY,
    ROW,
    STATE,
    STATUS_ARRIVED,
    STATUS_MESSAGES,
    STATUS_OUTSIDE,
    STATUS_SINGULAR,
    STATUS_TIMEOUT,
    SUMMARY,
    SUMMARY_COLUMNS,
    Dynamics,
    Goal,
    Origin,
    Stepping,
)
from tfopt.core.optimality import reduced_rates, reduced_rhs, terminal_hamiltonian

# an RK4 step over which the heading turns by more than this (rad) does not resolve the
# extremal: it is singular. Near H = L the Legendre-Clebsch margin H_psi,psi = -V mu (n . a),
# mu = (H - L) / n . F, vanishes and the heading spins; at the top level of H0 on the moving
# example such extremals "passed" the target right after the start, a distance away, the
# sign of their miss at random from one heading to the next, and their scan, refinement and
# brackets were a third of the search (benchmarks.reliability, moving, seeds 1-2: 40 % fewer
# extremals, the same answers)
MAX_TURN = 1.0
# Newton iterations on the step's cubic Hermite that give a pass's first iterate
HERMITE_NEWTON = 4


@kernel(inline="always")
def rk4_stage(stage, t, dt, x0, k, s, dyn, fld):
    """Stage ``stage`` (0 to 3) of one RK4 step of ``dt`` from (t, x0), in scalars (5-tuples
    of the state's components: arrays would be stored and reloaded at every stage, since the
    compiler cannot tell that they do not overlap).

    ``k`` is the derivative of the stage before (k1 = f(t, x0) at stage 0) and ``s`` the sum
    k1 + 2 k2 + 2 k3 so far (k1 at stage 0). Stages 0 to 2 evaluate k2, k3 and k4; stage 3
    forms the new state and evaluates f there (the next step's k1). Returns ``(point, f at
    the point, the updated sum, n . F there)``: after stage 3 the point is the new state.

    Callers run the four stages in a loop of their own (:func:`rk4_step`), so that one
    inlined right-hand side serves all four. The loop belongs where the field's arrays are
    already held: inside an inlined function that takes them as arguments, a loop keeps
    their reference counts from being pruned (20 atomic updates a step, which made the
    Jacksboro scan 7 % slower).
    """
    x, y, H, psi, J = x0
    if stage < 3:
        c = 0.5 * dt if stage < 2 else dt
        # (the running cost between stages is not needed: the new state's comes from s)
        p = (x + c * k[0], y + c * k[1], H + c * k[2], psi + c * k[3], J)
        ts = t + (0.5 * dt if stage < 2 else dt)
    else:
        p = (x + dt / 6.0 * (s[0] + k[0]), y + dt / 6.0 * (s[1] + k[1]),
             H + dt / 6.0 * (s[2] + k[2]), psi + dt / 6.0 * (s[3] + k[3]),
             J + dt / 6.0 * (s[4] + k[4]))
        ts = t + dt
    kx, ky, kh, kp, kj, nF = reduced_rates(ts, p[0], p[1], p[2], p[3], dyn.V, dyn.K, dyn.eom,
                                           fld)
    f = (kx, ky, kh, kp, kj)
    if stage < 2:  # k2 and k3 join the sum (k4 joins it as the new state is formed)
        s = (s[0] + 2.0 * kx, s[1] + 2.0 * ky, s[2] + 2.0 * kh, s[3] + 2.0 * kp,
             s[4] + 2.0 * kj)
    return p, f, s, nF


@kernel(inline="always")
def _as_tuple(a):
    """The five components of a state (or of its derivative) as a tuple."""
    return a[0], a[1], a[2], a[3], a[4]


@kernel(inline="always")
def rk4_step(t, st, dt, dyn, fld, k1, out, dout):
    """One RK4 step from (t, st), with k1 = f(t, st) given (:func:`rk4_stage`).

    Writes the new state to ``out`` and f there to ``dout`` (the next step's k1); returns the
    smallest n . F met.
    """
    x0 = _as_tuple(st)
    k = _as_tuple(k1)
    s = k
    p = x0
    m = np.inf
    for stage in range(4):
        p, k, s, nF = rk4_stage(stage, t, dt, x0, k, s, dyn, fld)
        m = min(m, nF)
    for i in range(NSTATE):
        out[i] = p[i]
        dout[i] = k[i]
    return m


@kernel(inline="always")
def _record(rows, k, t, st):
    """rows[k] = [t, *st] (a :data:`ROW`). Element by element: a slice assignment compiles a
    shape check whose error message (string formatting) takes seconds to compile."""
    rows[k, ROW.t] = t
    for i in range(NSTATE):
        rows[k, ROW.x + i] = st[i]


@kernel(inline="always")
def _copy(dst, src):
    for i in range(NSTATE):
        dst[i] = src[i]


@kernel(inline="always")
def _range_rate(t, st, d, target):
    """(p - p_T) . (p' - v_T): negative while closing on the target."""
    rx = st[STATE.x] - (target[0] + target[2] * t)
    ry = st[STATE.y] - (target[1] + target[3] * t)
    return rx * (d[STATE.x] - target[2]) + ry * (d[STATE.y] - target[3])


@kernel(inline="always")
def _inside(st, box):
    """Whether the state is inside the box [x_min, x_max, y_min, y_max]. (Without
    short-circuits: in one basic block the reference counts of the inlined arguments are
    pruned.)"""
    x, y = st[STATE.x], st[STATE.y]
    return (box[0] <= x) & (x <= box[1]) & (box[2] <= y) & (y <= box[3])


@kernel(inline="always")
def _hermite(s, h, r0, w0, r1, w1):
    """The cubic Hermite of one relative coordinate over a step of length h (positions r0,
    r1 and velocities w0, w1 at its ends), at the fraction s of it: ``(r, r', r'')``."""
    s2 = s * s
    s3 = s2 * s
    r = ((2.0 * s3 - 3.0 * s2 + 1.0) * r0 + (s3 - 2.0 * s2 + s) * h * w0
         + (3.0 * s2 - 2.0 * s3) * r1 + (s3 - s2) * h * w1)
    dr = ((6.0 * s2 - 6.0 * s) * (r0 - r1) / h + (3.0 * s2 - 4.0 * s + 1.0) * w0
          + (3.0 * s2 - 2.0 * s) * w1)
    ddr = ((12.0 * s - 6.0) * (r0 - r1) / h + (6.0 * s - 4.0) * w0 + (6.0 * s - 2.0) * w1) / h
    return r, dr, ddr


@kernel()
def _locate_minimum(t, st, h, rr, rrnew, new, dnew, dyn, fld, target, k1, out):
    """Closest approach inside (t, t + h]: the root of the range rate on partial RK4 steps
    from (t, st), whose range rates at both ends are ``rr`` < 0 <= ``rrnew`` (``new``,
    ``dnew``: the state and its derivative at t + h).

    The first iterate is the root on the step's cubic Hermite of the relative position
    (Newton from the chord's root), the next a Newton step with the Hermite's slope, then
    secant steps; an iterate outside the bracket kept is replaced by the Illinois one. Writes
    the state at the root to ``out`` and returns its time offset from t.
    """
    dout = np.empty(NSTATE)
    vx, vy = target[2], target[3]
    r0x = st[STATE.x] - (target[0] + vx * t)
    r0y = st[STATE.y] - (target[1] + vy * t)
    r1x = new[STATE.x] - (target[0] + vx * (t + h))
    r1y = new[STATE.y] - (target[1] + vy * (t + h))
    w0x, w0y = k1[STATE.x] - vx, k1[STATE.y] - vy
    w1x, w1y = dnew[STATE.x] - vx, dnew[STATE.y] - vy
    # the Hermite's range rate q = r . r' and its slope q' = r' . r' + r . r''
    s = rr / (rr - rrnew)
    slope = 0.0
    for _ in range(HERMITE_NEWTON):
        x, dx, ddx = _hermite(s, h, r0x, w0x, r1x, w1x)
        y, dy, ddy = _hermite(s, h, r0y, w0y, r1y, w1y)
        slope = dx * dx + dy * dy + x * ddx + y * ddy
        if not slope > 0.0:
            break
        s_new = s - (x * dx + y * dy) / slope / h
        if not 0.0 < s_new < 1.0:
            break
        s = s_new
    a, fa, b, fb = 0.0, rr, h, rrnew
    side = 0
    tau = s * h
    prev, fprev = np.nan, np.nan
    for it in range(60):
        rk4_step(t, st, tau, dyn, fld, k1, out, dout)
        ftau = _range_rate(t + tau, out, dout, target)
        if ftau == 0.0:
            break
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
        if b - a <= 1e-13 * h:
            break
        if it == 0:
            step = -ftau / slope if slope > 0.0 else np.nan
        else:
            step = -ftau * (tau - prev) / (ftau - fprev)
        if abs(step) <= 1e-13 * h:
            break
        nxt = tau + step
        if not a < nxt < b:  # (and NaN) the Illinois iterate instead
            nxt = (a * fb - b * fa) / (fb - fa)
        prev, fprev = tau, ftau
        tau = nxt
    else:  # out of iterations: the state at the last iterate
        rk4_step(t, st, tau, dyn, fld, k1, out, dout)
    return tau


@kernel(inline="always")
def _distance(t, st, target):
    return math.hypot(st[STATE.x] - (target[0] + target[2] * t),
                      st[STATE.y] - (target[1] + target[3] * t))


@kernel()
def shoot(s0, t0, steps, dyn, fld, goal, traj, events, branch):
    """Integrate one extremal from ``s0 = [x, y, H, psi, J]`` (a :data:`STATE`) at ``t0``.

    ``steps`` (:class:`Stepping`): RK4 steps of ``dt``, the extremal followed until
    ``t_max``, or until its cost so far plus ``cost_to_go_rate`` times its distance to the
    target (a lower bound of the cost still to come: L_min / the fastest closing speed)
    exceeds ``j_max``. ``dyn`` (:class:`Dynamics`): V, K and the EOM; ``goal``
    (:class:`Goal`): the target and the terrain's domain.

    Every local minimum of the distance to the target (a pass of the target) is an arrival
    candidate: pass k is *branch* k. Branch by branch the signed miss is continuous in the
    initial conditions, which the root finding needs (an extremal may meet the target only
    on a later pass). The states at the first ``events.shape[0]`` passes are written to
    ``events`` as :data:`ROW` rows ``[t, x, y, H, psi, J]``; with ``branch >= 0``
    integration stops at that pass.

    When ``traj`` has more than one row each step is recorded there as a :data:`ROW`
    (ending at the pass ``branch``). Returns ``(status, number of recorded rows, number of
    passes)``: the status is arrived if pass ``branch`` (any pass, when ``branch < 0``) was
    reached.
    """
    record = traj.shape[0] > 1
    nmax = traj.shape[0] - 2 if record else 1 << 30
    nev = events.shape[0]
    target = goal.target
    st = s0.copy()
    new = np.empty(NSTATE)
    dnew = np.empty(NSTATE)
    here = np.empty(NSTATE)
    k1 = np.empty(NSTATE)  # f at (t, st)
    t = t0
    nrow = 0
    passes = 0
    if record:
        _record(traj, 0, t, st)
        nrow = 1
    m = reduced_rhs(t, st, dyn.V, dyn.K, dyn.eom, fld, k1)
    rr = _range_rate(t, st, k1, target)
    status = STATUS_TIMEOUT
    # the limits are read once, and the loop's own checks below stay written out (helper
    # functions for them measured 20 % slower in 2bff864, when the step was still a call)
    t_max, j_max, c_go, dt = steps.t_max, steps.j_max, steps.cost_to_go_rate, steps.dt
    box = goal.box
    while t < t_max - 1e-12 * abs(t_max) and st[STATE.J] + c_go * _distance(t, st, target) <= j_max:
        if m <= 0.0:
            status = STATUS_SINGULAR
            break
        h = min(dt, t_max - t)
        # rk4_step(t, st, h, dyn, fld, k1, new, dnew), with the stages' loop here
        x0 = _as_tuple(st)
        k = _as_tuple(k1)
        sk = k
        p = x0
        m = np.inf
        for stage in range(4):
            p, k, sk, nF = rk4_stage(stage, t, h, x0, k, sk, dyn, fld)
            m = min(m, nF)
        for i in range(NSTATE):
            new[i] = p[i]
            dnew[i] = k[i]
        finite = True
        for i in range(NSTATE):
            if not math.isfinite(new[i]):
                finite = False
        if not finite or m <= 0.0 or abs(new[STATE.psi] - st[STATE.psi]) > MAX_TURN:
            status = STATUS_SINGULAR
            break
        if not _inside(new, box):
            status = STATUS_OUTSIDE
            break
        rrnew = _range_rate(t + h, new, dnew, target)
        if rr < 0.0 and rrnew >= 0.0:  # a pass of the target inside this step
            tau = _locate_minimum(t, st, h, rr, rrnew, new, dnew, dyn, fld, target, k1,
                                      here)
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
    rx = st[STATE.x] - (target[0] + target[2] * tf)
    ry = st[STATE.y] - (target[1] + target[3] * tf)
    wx = d[STATE.x] - target[2]
    wy = d[STATE.y] - target[3]
    miss = (rx * wy - ry * wx) / math.sqrt(wx * wx + wy * wy)
    h_req = terminal_hamiltonian(st[STATE.x], st[STATE.y], tf, st[STATE.psi], target[2],
                                 target[3], V, K, eom, fld)
    return miss, st[STATE.H] - h_req


@kernel(inline="always")
def summarise(out, i, status, passes, branch, events, dyn, fld, target):
    """``out[i, k]``: the :data:`SUMMARY` of pass k of extremal i, from its ``events``."""
    for k in range(out.shape[1]):
        reached = k < passes and (branch < 0 or k == branch)
        out[i, k, SUMMARY.status] = STATUS_ARRIVED if reached else (
            status if status != STATUS_ARRIVED else STATUS_TIMEOUT)
        if reached:
            tf = events[k, ROW.t]
            miss, herr = arrival(tf, events[k, ROW.x:], dyn.V, dyn.K, dyn.eom, fld, target)
            out[i, k, SUMMARY.final_time] = tf
            out[i, k, SUMMARY.miss] = miss
            out[i, k, SUMMARY.h_error] = herr
            out[i, k, SUMMARY.J] = events[k, ROW.J]
            out[i, k, SUMMARY.H_final] = events[k, ROW.H]
            out[i, k, SUMMARY.psi_final] = events[k, ROW.psi]
        else:
            for c in range(1, NSUMMARY):
                out[i, k, c] = np.nan


@kernel(nogil=True)
def _shoot_strided(first, stride, h0, psi0, branch, origin, steps, dyn, fld, goal, out):
    """Extremals first, first + stride, ... of a batch (see :func:`shoot_batch`)."""
    dummy = np.empty((1, NROW))
    s0 = np.empty(NSTATE)
    events = np.empty((out.shape[1], NROW))
    for i in range(first, h0.shape[0], stride):
        s0[STATE.x] = origin.x
        s0[STATE.y] = origin.y
        s0[STATE.H] = h0[i]
        s0[STATE.psi] = psi0[i]
        s0[STATE.J] = 0.0
        status, _, passes = shoot(s0, origin.t, steps, dyn, fld, goal, dummy, events, branch[i])
        summarise(out, i, status, passes, branch[i], events, dyn, fld, goal.target)


_POOL = None
BATCH_THREADS = min(os.cpu_count() or 1, 8)
# a batch is shared among threads only if each gets at least this many RK4 steps of work
# (counted to the horizon t_max, which most extremals do not reach): handing work to a
# thread costs tens of microseconds, a step about 0.4 (measured against the former rule, 8
# extremals a thread whatever their length: the pop-up re-plan 10.3 -> 8.9 ms, medians of
# four alternated runs; the others unchanged)
THREAD_STEPS = 500


def set_batch_threads(n: int) -> None:
    """Threads that share a batch of extremals (default: one per core, at most 8)."""
    global BATCH_THREADS, _POOL
    BATCH_THREADS = max(1, int(n))
    if _POOL is not None:
        _POOL.shutdown()
        _POOL = None


def parallel_strided(fn, n, args, per_thread=8):
    """Run the compiled ``fn(first, stride, *args)`` over items 0..n-1 on the batch threads,
    thread k taking items k, k + stride, ... (interleaved, since neighbouring items cost
    alike); one thread when there are fewer than ``per_thread`` items a thread. ``fn`` must
    release the GIL (``nogil``)."""
    global _POOL
    k = min(BATCH_THREADS, max(1, n // per_thread))
    if k == 1:
        fn(0, 1, *args)
        return
    if _POOL is None:
        _POOL = ThreadPoolExecutor(BATCH_THREADS, thread_name_prefix="tfopt-shoot")
    futures = [_POOL.submit(fn, i, k, *args) for i in range(1, k)]
    fn(0, k, *args)  # this thread takes a share too
    for f in futures:
        f.result()


def parallel_items(run, n):
    """Call ``run(i)`` for every item i in 0..n-1 on the batch threads, each thread taking
    the next item when it is done with one (items whose costs differ widely, such as Newton
    iterations, stay balanced). ``run`` should spend its time in a compiled function that
    releases the GIL (``nogil``)."""
    global _POOL
    items = iter(range(n))  # next() on it is atomic under the GIL

    def work():
        for i in items:
            run(i)

    k = min(BATCH_THREADS, n)
    if k <= 1:
        work()
        return
    if _POOL is None:
        _POOL = ThreadPoolExecutor(BATCH_THREADS, thread_name_prefix="tfopt-shoot")
    futures = [_POOL.submit(work) for _ in range(1, k)]
    work()
    for f in futures:
        f.result()


def shoot_batch(h0, psi0, branch, origin, steps, dyn, fld, goal, out):
    """Integrate many extremals (one per (h0[i], psi0[i]), from ``origin``, an
    :class:`Origin`; ``steps``, ``dyn`` and ``goal`` as in :func:`shoot`) and summarise their
    passes.

    ``out[i, k]`` summarises pass k of extremal i (columns :data:`SUMMARY_COLUMNS`; NaN
    where that pass was not reached). ``branch[i] >= 0`` stops extremal i at that pass and
    fills only ``out[i, branch[i]]``; -1 follows it to its end. The compiled loop releases
    the GIL, so threads share the batch (:func:`parallel_strided`).
    """
    per_item = max(1.0, (steps.t_max - origin.t) / steps.dt)
    parallel_strided(_shoot_strided, h0.shape[0],
                     (h0, psi0, branch, origin, steps, dyn, fld, goal, out),
                     max(1, math.ceil(THREAD_STEPS / per_item)))
