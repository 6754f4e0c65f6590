"""Compiled root finders on the shooting residuals: one item after another in one compiled
loop (threads share the items), no Python between the extremals of one item.

* :func:`bracketed_headings`: the roots psi0 of the signed miss inside brackets (at given
  H0 and pass of the target), by the Illinois variant of regula falsi, given up early on a
  jump of the miss when asked (a pass that appears or vanishes: no root).
* :func:`corrected_headings`: the corrector of the curves psi0(H0): a bracket about a
  predicted root, widened until the miss changes sign across it, then Illinois.
* :func:`solve_starts`: damped Newton on both residuals of an unknown Hamiltonian.
* :func:`polished_headings`: the scan's roots re-solved at a finer step, by secant steps from
  each, or a bracket from the first secant step refined by Illinois
  (:mod:`tfopt.solvers.polish`).

With a moving target or moving threats both initial values are unknown, z = (H0 / h_scale,
psi0), and an extremal meets the target where both dimensionless residuals vanish:
r = (signed miss / distance, (H - H_required) / L0) at its pass ``branch`` of the target
(:func:`tfopt.core.shooting.arrival`).

One Newton pass (:func:`newton_pass`) is a damped (quasi-)Newton iteration: forward-difference
Jacobians, kept between differences by Broyden's (good) update when ``broyden``; the step,
shortened to :data:`MAX_STEP`, is halved (down to ``min_damping``) until the residual norm
decreases; where no step descends, a stale Jacobian is recomputed once before the start is
given up. :func:`solve_starts` runs a cheap pass (Broyden, :data:`CHEAP_DAMPING`) and a
careful one (a difference Jacobian every iteration, :data:`CAREFUL_DAMPING`) for the starts
the cheap one gives up on: each alone lost the optimum of one random moving-target case
where the residuals change fast (roots next to a fold of the extremal field). A start that
reaches a root found already stops there (merged).

Starts that crawl are not cut short: on random moving-target case 100161 the optimum's
start crawls for 30 iterations (|r| from 4e-2 to 2e-2) before it converges, and giving up
a pass whose |r| had not halved in 8 iterations lost that optimum and another (reliability
harness, 197 of 200 against 199).
"""

from __future__ import annotations

import math
import threading

import numpy as np

from tfopt.core.jit import kernel
from tfopt.core.layout import BRANCHES, NROW, NSTATE, NSUMMARY, SUMMARY
from tfopt.core.shooting import parallel_items, parallel_strided, shoot, summarise

NEWTON_ITERATIONS = 40
# the step is halved at most five times in the cheap pass ... and down to this in the careful
CHEAP_DAMPING = 1.0 / 32
CAREFUL_DAMPING = 1e-4
MAX_STEP = 0.5  # a Newton step longer than this (scaled unknowns) is shortened to it
DIFFERENCE_STEP = 1e-7  # relative step of the forward-difference Jacobians
MERGE_DISTANCE = 1e-4  # an iterate this close (scaled unknowns) to a root found is that root
# what a pass ends in
FAILED = 0
ALIVE = 1  # converged, or out of iterations
MERGED = 2  # reached a root another start had found
# a bracket shrunk to this fraction of its width with |miss| at both ends still above this
# fraction of the smaller at the start is a jump (measured on 30 random moving-target cases:
# the roots found had at most 0.3 there, nine in ten jumps more than 0.66)
JUMP_SHRINK = 1e-3
JUMP_KEEP = 0.9


@kernel(inline="always")
def workspace():
    """Scratch arrays of one thread's evaluations (state, recorded trajectory, events,
    summaries), as :func:`evaluate` takes them."""
    return (np.empty(NSTATE), np.empty((1, NROW)), np.empty((BRANCHES, NROW)),
            np.empty((1, BRANCHES, NSUMMARY)))


@kernel()
def evaluate(h0, psi0, branch, origin, steps, dyn, fld, goal, ws, row):
    """Integrate the extremal (h0, psi0) to its pass ``branch`` of the target and write that
    pass's summary (:data:`~tfopt.core.layout.SUMMARY_COLUMNS`, NaN if not reached) to
    ``row``. ``ws``: a :func:`workspace`."""
    s0, dummy, events, out = ws
    s0[0] = origin.x
    s0[1] = origin.y
    s0[2] = h0
    s0[3] = psi0
    s0[4] = 0.0
    status, _, passes = shoot(s0, origin.t, steps, dyn, fld, goal, dummy, events, branch)
    summarise(out, 0, status, passes, branch, events, dyn, fld, goal.target)
    for c in range(NSUMMARY):
        row[c] = out[0, min(branch, BRANCHES - 1), c]
    return row[SUMMARY.miss]


@kernel(inline="always")
def illinois(h0, a, b, fa, fb, branch, xtol, ftol, maxiter, jumps, origin, steps, dyn, fld,
             goal, ws, row):
    """The root psi0 of the miss at ``h0`` inside [a, b] (misses ``fa``, ``fb`` of opposite
    signs), by Illinois: converged when the bracket is narrower than ``xtol`` (relative) or
    |miss| <= ``ftol``; NaN if the miss turns non-finite inside the bracket or, with
    ``jumps``, the bracket shrinks below :data:`JUMP_SHRINK` of its width while |miss| at
    both its ends stays above :data:`JUMP_KEEP` of the smaller at the start. ``row``
    receives the summary at the root (also after ``maxiter`` iterations). Returns ``(root,
    extremals integrated)``."""
    width0 = abs(b - a)
    near0 = min(abs(fa), abs(fb))
    end_a, end_b = abs(fa), abs(fb)
    side = 0
    for it in range(maxiter):
        c = (a * fb - b * fa) / (fb - fa)
        fc = evaluate(h0, c, branch, origin, steps, dyn, fld, goal, ws, row)
        if not math.isfinite(fc):
            return np.nan, it + 1
        if abs(fc) <= ftol or abs(b - a) < xtol * max(1.0, abs(c)):
            return c, it + 1
        if (fc < 0.0) == (fa < 0.0):
            a, fa, end_a = c, fc, abs(fc)
            if side == -1:
                fb *= 0.5  # the Illinois modification: the stale end counts less
            side = -1
        else:
            b, fb, end_b = c, fc, abs(fc)
            if side == 1:
                fa *= 0.5
            side = 1
        if jumps and abs(b - a) < JUMP_SHRINK * width0 and min(end_a, end_b) > JUMP_KEEP * near0:
            return np.nan, it + 1
    c = (a * fb - b * fa) / (fb - fa)
    evaluate(h0, c, branch, origin, steps, dyn, fld, goal, ws, row)
    return c, maxiter + 1


@kernel(nogil=True)
def _bracketed_strided(first, stride, h0, lo, hi, mlo, mhi, branch, xtol, ftol, maxiter,
                       jumps, origin, steps, dyn, fld, goal, root, rows, count):
    ws = workspace()
    for i in range(first, h0.shape[0], stride):
        root[i], count[i] = illinois(h0[i], lo[i], hi[i], mlo[i], mhi[i], branch[i], xtol,
                                     ftol, maxiter, jumps, origin, steps, dyn, fld, goal, ws,
                                     rows[i])


def bracketed_headings(h0, lo, hi, mlo, mhi, branch, xtol, ftol, maxiter, jumps, origin,
                       steps, dyn, fld, goal):
    """:func:`illinois` on every bracket [lo[i], hi[i]] at H0 ``h0[i]``, pass ``branch[i]``:
    ``(roots, summaries there, extremals integrated)``, NaN roots where none was found."""
    n = h0.shape[0]
    root = np.full(n, np.nan)
    rows = np.full((n, NSUMMARY), np.nan)
    count = np.zeros(n, np.int64)
    args = (np.ascontiguousarray(h0, float), np.ascontiguousarray(lo, float),
            np.ascontiguousarray(hi, float), np.ascontiguousarray(mlo, float),
            np.ascontiguousarray(mhi, float), np.ascontiguousarray(branch, np.int64),
            float(xtol), float(ftol), int(maxiter), bool(jumps), origin, steps, dyn, fld, goal,
            root, rows, count)
    parallel_strided(_bracketed_strided, n, args, per_thread=2)
    return root, rows, int(count.sum())


@kernel(inline="always")
def _sign(v):
    return (v > 0.0) - (v < 0.0)


@kernel(inline="always")
def _secant(h0, a, fa, slope, branch, tol, reach, nsteps, origin, steps, dyn, fld, goal, ws,
            row):
    """Secant iterations from ``a`` (miss ``fa``), the first step along ``slope``: the root
    (NaN where an iterate stepped beyond ``reach`` of ``a``, lost the arrival, or stalled)
    and the extremals integrated; ``row`` holds the summary at the last iterate."""
    if abs(fa) <= tol:
        return a, 0
    x0, f0 = a, fa
    x1 = a - fa / slope
    if not (math.isfinite(fa) and math.isfinite(x1) and abs(x1 - a) <= reach):
        return np.nan, 0
    f1 = evaluate(h0, x1, branch, origin, steps, dyn, fld, goal, ws, row)
    if math.isfinite(f1) and abs(f1) <= tol:
        return x1, 1
    if not (math.isfinite(f1) and f1 != fa):
        return np.nan, 1
    for it in range(nsteps):
        x2 = x1 - f1 * (x1 - x0) / (f1 - f0)
        if not (math.isfinite(x2) and abs(x2 - a) <= reach):
            return np.nan, it + 1
        f2 = evaluate(h0, x2, branch, origin, steps, dyn, fld, goal, ws, row)
        if math.isfinite(f2) and abs(f2) <= tol:
            return x2, it + 2
        if not (math.isfinite(f2) and f2 != f1):
            return np.nan, it + 2
        x0, f0, x1, f1 = x1, f1, x2, f2
    return np.nan, nsteps + 1


@kernel(nogil=True)
def _polished_strided(first, stride, idx, h0, a, rows_a, slope, branch, tol, limits, origin,
                      steps, dyn, fld, goal, root, rows, count):
    reach, polish_reach, nsteps, overshoot, doublings = limits
    ws = workspace()
    for j in range(first, idx.shape[0], stride):
        i = idx[j]
        fa = rows_a[i, SUMMARY.miss]
        for c in range(NSUMMARY):
            rows[i, c] = rows_a[i, c]
        r, k = _secant(h0[i], a[i], fa, slope[i], branch[i], tol, reach, nsteps, origin,
                       steps, dyn, fld, goal, ws, rows[i])
        count[i] += k
        if math.isfinite(r):
            root[i] = r
            continue
        # a bracket from the first secant step, made longer by ``overshoot`` and doubled
        # until the miss changes sign (the last try at ``polish_reach`` itself), then Illinois
        step = -overshoot * fa / slope[i]
        found = False
        hi = fb = 0.0
        if math.isfinite(step) and step != 0.0:
            for _ in range(doublings):
                count[i] += 1
                f = evaluate(h0[i], a[i] + step, branch[i], origin, steps, dyn, fld, goal, ws,
                             rows[i])
                if math.isfinite(f) and _sign(f) != _sign(fa):
                    hi, fb, found = a[i] + step, f, True
                    break
                if abs(step) >= polish_reach:
                    break
                step = max(-polish_reach, min(polish_reach, 2.0 * step))
        if found:
            root[i], k = illinois(h0[i], a[i], hi, fa, fb, branch[i], 1e-12, tol, 60, False,
                                  origin, steps, dyn, fld, goal, ws, rows[i])
            count[i] += k


def polished_headings(h0, a, rows_a, slope, branch, idx, tol, limits, origin, steps, dyn, fld,
                      goal):
    """The roots of the miss near ``a[i]`` for i in ``idx`` (at H0 ``h0[i]``, pass
    ``branch[i]``; ``rows_a``: the summaries at ``a``, ``slope``: an estimate of the miss's
    slope there): secant iterations (:func:`_secant`), and where they fail a bracket from
    the first secant step, refined by :func:`illinois` to the miss ``tol``. ``limits`` are
    ``(secant reach, bracket reach, secant steps, overshoot, doublings)`` (see
    :mod:`tfopt.solvers.polish`). Returns ``(roots, summaries there, extremals
    integrated)``, NaN where none was found (and for the items not in ``idx``)."""
    n = a.shape[0]
    root = np.full(n, np.nan)
    rows = np.full((n, NSUMMARY), np.nan)
    count = np.zeros(n, np.int64)
    lim = (float(limits[0]), float(limits[1]), int(limits[2]), float(limits[3]),
           int(limits[4]))
    args = (np.ascontiguousarray(idx, np.int64), np.ascontiguousarray(h0, float),
            np.ascontiguousarray(a, float), np.ascontiguousarray(rows_a, float),
            np.ascontiguousarray(slope, float), np.ascontiguousarray(branch, np.int64),
            float(tol), lim, origin, steps, dyn, fld, goal, root, rows, count)
    parallel_strided(_polished_strided, len(idx), args, per_thread=1)
    return root, rows, int(count.sum())


@kernel(nogil=True)
def _corrected_strided(first, stride, h0, pred, branch, width, reach, xtol, ftol, maxiter,
                       origin, steps, dyn, fld, goal, root, rows, count):
    ws = workspace()
    lo_row = np.empty(NSUMMARY)
    for i in range(first, h0.shape[0], stride):
        w = width
        found = False
        fmid = np.nan
        mid = False  # whether fmid, the miss at the prediction, is known
        a = b = fa = fb = 0.0
        while w <= reach:
            count[i] += 2
            flo = evaluate(h0[i], pred[i] - w, branch[i], origin, steps, dyn, fld, goal, ws,
                           lo_row)
            fhi = evaluate(h0[i], pred[i] + w, branch[i], origin, steps, dyn, fld, goal, ws,
                           rows[i])
            if math.isfinite(flo) and math.isfinite(fhi) and _sign(flo) != _sign(fhi):
                a, b, fa, fb = pred[i] - w, pred[i] + w, flo, fhi
                found = True
                break
            # no sign change across the whole bracket, or an end that does not arrive (a
            # root beside the edge of the arriving headings): the half on either side of the
            # prediction
            if not mid:
                count[i] += 1
                fmid = evaluate(h0[i], pred[i], branch[i], origin, steps, dyn, fld, goal, ws,
                                rows[i])
                mid = True
            if math.isfinite(fmid):
                if math.isfinite(flo) and _sign(flo) != _sign(fmid):
                    a, b, fa, fb = pred[i] - w, pred[i], flo, fmid
                    found = True
                    break
                if math.isfinite(fhi) and _sign(fhi) != _sign(fmid):
                    a, b, fa, fb = pred[i], pred[i] + w, fmid, fhi
                    found = True
                    break
            w *= 2.0
        if not found:
            root[i] = np.nan
            continue
        root[i], k = illinois(h0[i], a, b, fa, fb, branch[i], xtol, ftol, maxiter, True,
                              origin, steps, dyn, fld, goal, ws, rows[i])
        count[i] += k


def corrected_headings(h0, pred, branch, width, reach, xtol, ftol, maxiter, origin, steps,
                       dyn, fld, goal):
    """The roots of the miss at ``h0[i]`` near ``pred[i]`` (pass ``branch[i]``): a bracket
    [pred - w, pred + w], w doubled from ``width`` up to ``reach`` until the miss changes
    sign across it, or across one of its halves [pred - w, pred], [pred, pred + w] (a root
    beside the edge of the arriving headings, where the bracket's other end does not
    arrive, or a second root on the other side), refined by :func:`illinois` (given up on a
    jump of the miss). Returns ``(roots, summaries there, extremals integrated)``, NaN where
    the corrector failed."""
    n = h0.shape[0]
    root = np.full(n, np.nan)
    rows = np.full((n, NSUMMARY), np.nan)
    count = np.zeros(n, np.int64)
    args = (np.ascontiguousarray(h0, float), np.ascontiguousarray(pred, float),
            np.ascontiguousarray(branch, np.int64), float(width), float(reach), float(xtol),
            float(ftol), int(maxiter), origin, steps, dyn, fld, goal, root, rows, count)
    parallel_strided(_corrected_strided, n, args, per_thread=2)
    return root, rows, int(count.sum())


@kernel(inline="always")
def _residual(z0, z1, branch, scale, origin, steps, dyn, fld, goal, ws, row):
    """The residuals at z = (z0, z1): ``(arrived, r_miss, r_H)``; the summary of the
    extremal's pass ``branch`` is written to ``row``. ``scale`` is (h_scale, distance, L0)."""
    evaluate(z0 * scale[0], z1, branch, origin, steps, dyn, fld, goal, ws, row)
    r0 = row[SUMMARY.miss] / scale[1]
    r1 = row[SUMMARY.h_error] / scale[2]
    return math.isfinite(r0) and math.isfinite(r1), r0, r1


@kernel(inline="always")
def _merged(z, branch, known, known_branch):
    """Whether ``z`` lies within :data:`MERGE_DISTANCE` of a root in ``known`` of the same
    pass of the target."""
    for k in range(known.shape[0]):
        if known_branch[k] == branch and abs(z[0] - known[k, 0]) < MERGE_DISTANCE \
                and abs(z[1] - known[k, 1]) < MERGE_DISTANCE:
            return True
    return False


@kernel()
def newton_pass(z, branch, tol, broyden, min_damping, scale, origin, steps, jac_steps,
                own_base, dyn, fld, goal, ws, best, known, known_branch, calls):
    """One damped Newton pass from ``z`` (updated in place) on the residuals integrated
    with ``steps``. The Jacobians are forward differences integrated with ``jac_steps``,
    taken from the residuals at z, or with ``own_base`` from residuals at z integrated with
    ``jac_steps`` too.

    ``best`` receives the summary at the final z. Returns :data:`ALIVE` (converged when its
    residual norm is below ``tol``, or out of iterations), :data:`FAILED` (given up) or
    :data:`MERGED` (it reached one of the roots ``known`` found before on its
    pass). ``calls[0]`` counts the extremals integrated. (One call site per integration:
    each one the compiler must inline or link costs seconds of compilation.)"""
    row = np.empty(NSUMMARY)
    r = np.empty(2)
    jac = np.full((2, 2), np.nan)
    ok, r[0], r[1] = _residual(z[0], z[1], branch, scale, origin, steps, dyn, fld, goal, ws,
                               best)
    calls[0] += 1
    if not ok:
        return FAILED
    have = False
    fresh = False
    refresh = False  # recompute the Jacobian before the next step
    for _ in range(NEWTON_ITERATIONS):
        norm = math.hypot(r[0], r[1])
        if norm < tol:
            return ALIVE
        if _merged(z, branch, known, known_branch):
            return MERGED
        if refresh or ((not have) if broyden else (not fresh)):  # Broyden keeps a stale one
            b0, b1 = r[0], r[1]
            for k in range(-1, 2):  # the base (with own_base), then each unknown's step
                if k < 0 and not own_base:
                    continue
                dz = DIFFERENCE_STEP * max(1.0, abs(z[max(k, 0)]))
                _, ra, rb = _residual(z[0] + (dz if k == 0 else 0.0),
                                      z[1] + (dz if k == 1 else 0.0), branch, scale, origin,
                                      jac_steps, dyn, fld, goal, ws, row)
                calls[0] += 1
                if k < 0:
                    b0, b1 = ra, rb
                else:
                    jac[0, k] = (ra - b0) / dz
                    jac[1, k] = (rb - b1) / dz
            have = fresh = True
            refresh = False
        det = jac[0, 0] * jac[1, 1] - jac[0, 1] * jac[1, 0]
        if not (math.isfinite(det) and det != 0.0):
            if fresh:
                return FAILED
            refresh = True
            continue
        m0 = -(jac[1, 1] * r[0] - jac[0, 1] * r[1]) / det
        m1 = -(-jac[1, 0] * r[0] + jac[0, 0] * r[1]) / det
        shorten = min(1.0, MAX_STEP / max(math.hypot(m0, m1), 1e-300))
        m0 *= shorten
        m1 *= shorten
        # the longest step of the halving sequence that descends
        lam = 1.0
        found = False
        while lam >= min_damping:
            t0 = z[0] + lam * m0
            t1 = z[1] + lam * m1
            ok, q0, q1 = _residual(t0, t1, branch, scale, origin, steps, dyn, fld, goal, ws,
                                   row)
            calls[0] += 1
            if ok and math.hypot(q0, q1) < norm:
                found = True
                break
            lam *= 0.5
        if not found:
            if fresh:
                return FAILED
            refresh = True
            continue
        if broyden:  # J += (dr - J dz) dz^T / |dz|^2
            d0, d1 = t0 - z[0], t1 - z[1]
            c0 = q0 - r[0] - (jac[0, 0] * d0 + jac[0, 1] * d1)
            c1 = q1 - r[1] - (jac[1, 0] * d0 + jac[1, 1] * d1)
            dd = d0 * d0 + d1 * d1
            jac[0, 0] += c0 * d0 / dd
            jac[0, 1] += c0 * d1 / dd
            jac[1, 0] += c1 * d0 / dd
            jac[1, 1] += c1 * d1 / dd
        fresh = False
        z[0], z[1], r[0], r[1] = t0, t1, q0, q1
        for c in range(NSUMMARY):
            best[c] = row[c]
    return ALIVE


@kernel(nogil=True)
def _solve_one(i, z0, branch, careful, tol, scale, origin, steps, jac_steps, dyn, fld, goal,
               z, ok, rows, count, known, known_branch):
    """Start i (see :func:`solve_starts`); ``known`` are the roots (and ``known_branch``
    their passes) found so far; ``count[i]`` receives the extremals it integrated. Returns
    whether it converged to a new root.

    Up to four passes from the start, until one does not give up: the cheap one, then the
    careful one (unless ``careful[i]`` is false), with Jacobians at ``jac_steps`` (a coarser
    step: a small fraction of the cost, and enough but where the extremal is sensitive),
    then both again with Jacobians at the residuals' own step when that differs."""
    ws = workspace()
    coarser = jac_steps.dt != steps.dt
    zi = z[i]
    best = rows[i]
    end = FAILED
    for attempt in range(4 if coarser else 2):
        if end != FAILED:
            break
        cheap = attempt % 2 == 0
        if not (cheap or careful[i]):
            continue
        zi[0], zi[1] = z0[i, 0], z0[i, 1]
        end = newton_pass(zi, branch[i], tol, cheap, CHEAP_DAMPING if cheap else CAREFUL_DAMPING,
                          scale, origin, steps, jac_steps if attempt < 2 else steps,
                          coarser and attempt < 2, dyn, fld, goal, ws, best, known,
                          known_branch, count[i:i + 1])
    ok[i] = end == ALIVE
    norm = math.hypot(best[SUMMARY.miss] / scale[1], best[SUMMARY.h_error] / scale[2])
    return ok[i] and norm < tol


def solve_starts(z0, branch, tol, scale, origin, steps, jac_steps, dyn, fld, goal,
                 careful=None):
    """Damped Newton from every start ``z0[i]`` (scaled unknowns (H0 / h_scale, psi0)) on
    the residuals of pass ``branch[i]``, integrated with ``steps`` (a
    :class:`~tfopt.core.layout.Stepping`), Jacobians from ``jac_steps``: where these
    differ (a coarser step) a start that fails is run again with Jacobians at ``steps``
    (one random case lost its optimum without this). ``scale`` is (h_scale, distance, L0).
    A start whose ``careful`` entry is false (default: all true) is given the cheap passes
    only.

    A start that reaches a root an earlier start has found (by any thread, when it began)
    stops there, and of two starts that both converge onto one root only the earlier one is
    kept (merged: not ok), so that the answer does not depend on the threads' timing.
    Returns ``(z, ok, rows, evaluations)``: the final points, whether each start was not
    given up (nor merged), the summary (:data:`~tfopt.core.layout.SUMMARY_COLUMNS`) of its
    pass ``branch[i]`` at its final point, and the number of extremals integrated.
    """
    z0 = np.ascontiguousarray(z0, float)
    n = z0.shape[0]
    z = np.empty((n, 2))
    ok = np.zeros(n, np.bool_)
    rows = np.full((n, NSUMMARY), np.nan)

    count = np.zeros(n, np.int64)
    careful = np.ones(n, np.bool_) if careful is None else np.asarray(careful, np.bool_)
    args = (z0, np.ascontiguousarray(branch, np.int64), careful, float(tol),
            np.asarray(scale, float),
            origin, steps, jac_steps, dyn, fld, goal, z, ok, rows, count)
    found, lock = [], threading.Lock()  # (start, z0, z1, branch) of the roots found so far

    def run(i):
        with lock:  # only the roots of earlier starts: see below
            earlier = [r for r in found if r[0] < i]
        known = np.array([r[1:3] for r in earlier]).reshape(-1, 2)
        known_branch = np.array([r[3] for r in earlier], np.int64)
        if _solve_one(i, *args, known, known_branch):
            with lock:
                found.append((i, z[i, 0], z[i, 1], int(branch[i])))

    parallel_items(run, n)
    # Which earlier starts have finished when a start begins depends on the threads' timing,
    # so a start may converge itself onto a root an earlier one also reaches. Keeping only
    # the earliest start's copy of each root makes the answer independent of that timing:
    # the earliest start that reaches a root never merges into it.
    for i, zi0, zi1, bi in sorted(found):
        for j, zj0, zj1, bj in found:
            if j < i and bj == bi and abs(zi0 - zj0) < MERGE_DISTANCE \
                    and abs(zi1 - zj1) < MERGE_DISTANCE:
                ok[i] = False
                break
    return z, ok, rows, int(count.sum())
