"""The default method: a global scan of the unknowns, then Newton on every candidate root.

The terminal conditions have several roots (extremals): the straight line over a symmetric hill
and the two paths around it, the paths with and against a circulating wind, the paths that
pass a moving threat ahead or behind. A local search from one guess finds whichever root is
nearest; this method finds them all and keeps the cheapest.

* H known (fixed target, static threats): one unknown, psi0. Scan psi0 over the full circle,
  every pass of the target a branch of its own, refine the scan where roots may hide,
  bracket every sign change of the signed miss and refine each bracket (batched Illinois).
* H unknown: the same scan at levels of H0; the miss = 0 curves psi0(H0) are followed across
  the levels, and where the transversality error changes sign along one a batched, damped
  Newton iteration on both unknowns starts.

Scans run at a coarser integration step; a root is accepted only if it truly meets the
terminal conditions (a sign change across a jump of the miss is rejected). Every root is
then re-solved at the full step, and the cheapest is the answer.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from tfopt.core.jit import kernel
from tfopt.core.layout import BRANCHES, STATUS_ARRIVED, STATUS_MESSAGES, SUMMARY_COLUMNS
from tfopt.problem import COARSE_STEP, Evaluation
from tfopt.solvers import MISS_TOLERANCE, SolverOutcome, converged

HEADING_SAMPLES = 180
SCAN_ROUNDS = 5  # refinements of the scans where roots may hide
JUMP_RATIO = 2.0  # an interval whose change of the miss exceeds a neighbour's this much
STEEP_CHANGE = 0.05  # ... and this fraction of the start-target distance is refined
NEAR_ZERO = 0.05  # a sample beside a sign change this much nearer zero than its other side
GRID_HEADINGS = 120
GRID_HAMILTONIANS = 21
NEWTON_STARTS = 40
LINK_HEADINGS = 8  # roots on adjacent H0 levels this many scan steps apart may be linked
NEWTON_ITERATIONS = 40
CHEAP_DAMPING = 1.0 / 32  # the Newton step is halved at most five times in the cheap pass
CAREFUL_DAMPING = 1e-4  # ... and down to this in the careful one
MERGE_DISTANCE = 1e-4  # Newton iterates this close (in H0 / h_scale and psi0) are merged
ROOT_TOLERANCE = 1e-10  # on the dimensionless residual
COARSE_ROOT_TOLERANCE = 1e-7  # ... of roots at the scan's step, which are re-solved
# roots at the scan's step are re-solved at the full step: they need be only this exact (rad)
COARSE_XTOL = 1e-9
COARSE_MISS = 1e-9  # ... or to this miss, relative to the distance
# ... in at most this many Illinois iterations: a smooth root takes about ten, a sign change
# across a jump of the miss (no root) as many as the cap allows
COARSE_ITERATIONS = 20
# the roots of the scan at each level of H0 are refined until their miss is this small
# (relative to the distance), enough to link the levels and start Newton
LEVEL_MISS = 1e-5


def _wrap(psi):
    """Headings (rad) wrapped into [-pi, pi)."""
    return np.remainder(np.asarray(psi) + math.pi, 2 * math.pi) - math.pi


def _illinois_batch(fun, a, b, fa, fb, xtol=1e-12, maxiter=60, ftol=0.0):
    """Roots of many bracketed scalar functions at once, by the Illinois method.

    ``fun(idx, x)`` evaluates the functions numbered ``idx`` at ``x`` (arrays). An iterate
    is a root when its bracket is narrower than ``xtol`` (relative) or ``|f| <= ftol``.
    Returns the roots, NaN where a function turned non-finite inside its bracket.
    """
    a, b, fa, fb = (np.array(v, float) for v in (a, b, fa, fb))
    side = np.zeros(a.size)
    root = np.full(a.size, np.nan)
    act = np.arange(a.size)
    for _ in range(maxiter):
        if act.size == 0:
            break
        c = (a[act] * fb[act] - b[act] * fa[act]) / (fb[act] - fa[act])
        fc = fun(act, c)
        bad = ~np.isfinite(fc)
        fin = ((np.abs(fc) <= ftol)
               | (np.abs(b[act] - a[act]) < xtol * np.maximum(1.0, np.abs(c))))
        root[act[fin & ~bad]] = c[fin & ~bad]
        left = (fc < 0) == (fa[act] < 0)
        i = act[left & ~bad]
        a[i], fa[i] = c[left & ~bad], fc[left & ~bad]
        fb[i[side[i] == -1]] *= 0.5
        side[i] = -1
        j = act[~left & ~bad]
        b[j], fb[j] = c[~left & ~bad], fc[~left & ~bad]
        fa[j[side[j] == 1]] *= 0.5
        side[j] = 1
        act = act[~(fin | bad)]
    if act.size:
        root[act] = (a[act] * fb[act] - b[act] * fa[act]) / (fb[act] - fa[act])
    return root


class Brackets(NamedTuple):
    """Heading intervals [lo, hi] over which the signed miss of pass ``branch`` changes sign
    at level ``level`` of H0, with the misses ``mlo``, ``mhi`` at their ends."""

    level: np.ndarray
    branch: np.ndarray
    lo: np.ndarray
    hi: np.ndarray
    mlo: np.ndarray
    mhi: np.ndarray


def _bracketed_roots(problem, hs, br, miss_tolerance=MISS_TOLERANCE):
    """Refine the :class:`Brackets` ``br`` (at the H0 levels ``hs``) at the scan's step.

    Returns the evaluations at the roots that truly meet the target (a sign change across a
    jump of the miss, where a pass appears or vanishes, is not a root). With a
    ``miss_tolerance`` (relative to the distance) looser than the default, the refinement
    stops once the miss is that small and accepts such roots.
    """
    if br.lo.size == 0:
        return []
    h0 = hs[br.level]
    last_psi = np.full(br.lo.size, np.nan)
    last_rows = np.full((br.lo.size, len(SUMMARY_COLUMNS)), np.nan)

    def miss(idx, psi):
        rows = problem.evaluate_batch(h0[idx], psi, COARSE_STEP, br.branch[idx])
        last_psi[idx], last_rows[idx] = psi, rows
        return rows[:, 2]

    ftol = max(COARSE_MISS, miss_tolerance) * problem.distance
    roots = _illinois_batch(miss, br.lo, br.hi, br.mlo, br.mhi, xtol=COARSE_XTOL,
                            maxiter=COARSE_ITERATIONS, ftol=ftol)
    # the root is where Illinois evaluated last, but where it stopped on its iteration cap
    again = np.flatnonzero(np.isfinite(roots) & (roots != last_psi))
    if again.size:
        miss(again, roots[again])
    good = np.flatnonzero(np.isfinite(roots))
    psi = _wrap(roots[good])
    return [Evaluation.from_summary(h0[i], p, last_rows[i], br.branch[i])
            for i, p in zip(good, psi)
            if last_rows[i, 0] == STATUS_ARRIVED
            and abs(last_rows[i, 2]) <= max(MISS_TOLERANCE, miss_tolerance) * problem.distance]


@kernel(inline="always")
def _sign(v):
    return (v > 0.0) - (v < 0.0)


@kernel(inline="always")
def _nan_inf(v):
    """NaN as +inf (a neighbouring change that is unknown does not count)."""
    return v if math.isfinite(v) else math.inf


@kernel()
def _dips(psi, m):
    """Intervals that may hide a pair of roots of the miss: a mask over the intervals
    [psi[i], psi[i + 1]] (the last one wraps round to psi[0] + 2 pi).

    ``m`` has one column per branch; an interval is flagged if any branch flags it. A pair
    of nearby roots shows in the samples as a local minimum of |m| without a sign change.
    Such a minimum is suspect if the parabola through it and its neighbours crosses zero, or
    if it is much deeper than its neighbours; both intervals beside it are flagged. So is an
    interval over which m changes far more than over a neighbour: a fold of the extremal
    field, or a jump of the arrival from one pass of the target to another, which can both
    hide roots; an interval from an arrival to a non-arrival (a root can sit right at the
    edge of the headings that arrive); and an interval whose ends have one sign, one of
    them far nearer zero and beside a sign change (the miss may cross zero and come back,
    close to a fold, before the sign change that was seen).
    """
    n = psi.shape[0]
    flag = np.zeros(n, np.bool_)
    if n < 3:
        return flag
    for b in range(m.shape[1]):
        for i in range(n):
            il = (i - 1) % n
            ir = (i + 1) % n
            xl = psi[il] - (2 * math.pi if i == 0 else 0.0)
            xr = psi[ir] + (2 * math.pi if i == n - 1 else 0.0)
            ml, mi, mr, mrr = m[il, b], m[i, b], m[ir, b], m[(i + 2) % n, b]
            if math.isfinite(mi) != math.isfinite(mr):
                flag[i] = True  # the edge of the headings that arrive
            # change over the interval to the right of sample i against its neighbours'
            d = abs(mr - mi)
            near = min(_nan_inf(abs(mi - ml)), _nan_inf(abs(mrr - mr)))
            if math.isfinite(d) and d > STEEP_CHANGE and math.isfinite(near) \
                    and d > JUMP_RATIO * near:
                flag[i] = True
            if not (math.isfinite(ml) and math.isfinite(mi) and math.isfinite(mr)):
                continue
            sm = _sign(mi)
            # a sample next to a sign change, far closer to zero than its neighbour on the
            # other side: the miss may dip across zero and back between the two
            if _sign(ml) == sm and _sign(mr) != sm and abs(mi) < NEAR_ZERO * abs(ml):
                flag[il] = True
            if _sign(mr) == sm and _sign(ml) != sm and abs(mi) < NEAR_ZERO * abs(mr):
                flag[i] = True
            if not (_sign(ml) == sm and _sign(mr) == sm and abs(mi) < abs(ml)
                    and abs(mi) < abs(mr)):
                continue
            deep = abs(mi) < 0.25 * min(abs(ml), abs(mr))
            # vertex value of the parabola through the three samples (divided differences)
            d1 = (mi - ml) / (psi[i] - xl)
            d2 = ((mr - mi) / (xr - psi[i]) - d1) / (xr - xl)
            crosses = False
            if d2 != 0.0:
                xv = 0.5 * (xl + psi[i]) - d1 / (2 * d2)
                vertex = ml + d1 * (xv - xl) + d2 * (xv - xl) * (xv - psi[i])
                crosses = _sign(vertex) != sm and xl < xv < xr
            if deep or crosses:
                flag[i] = True
                flag[il] = True
    return flag


def _scan(problem, hs, n):
    """Scan psi0 at every H0 in ``hs``, every pass of the target a branch of its own.

    The scan starts uniform (``n`` headings) and is refined where :func:`_dips` suspects
    hidden roots, :data:`SCAN_ROUNDS` times, each time halving the suspect intervals.
    Returns the :class:`Brackets` of the miss's roots and scan info.
    """
    ps = np.linspace(-math.pi, math.pi, n, endpoint=False)
    out = problem.evaluate_batch(np.repeat(hs, n), np.tile(ps, hs.size), step=COARSE_STEP)
    statuses = [out[:, 0, 0]]
    # per level: headings (sorted) and the miss of each branch there, shape (m, BRANCHES)
    levels = [[ps.copy(), out[k * n:(k + 1) * n, :, 2] / problem.distance]
              for k in range(hs.size)]
    for _ in range(SCAN_ROUNDS):
        new = []
        for k, (psi, m) in enumerate(levels):
            i = np.flatnonzero(_dips(psi, np.ascontiguousarray(m)))
            right = np.where(i + 1 < psi.size, psi[(i + 1) % psi.size], psi[0] + 2 * math.pi)
            new += [(k, c) for c in _wrap(0.5 * (psi[i] + right))]
        if not new:
            break
        kk = np.array([k for k, _ in new])
        pp = np.array([c for _, c in new])
        o = problem.evaluate_batch(hs[kk], pp, step=COARSE_STEP)
        statuses.append(o[:, 0, 0])
        for k in np.unique(kk):
            psi = np.concatenate([levels[k][0], pp[kk == k]])
            m = np.concatenate([levels[k][1], o[kk == k, :, 2] / problem.distance])
            order = np.argsort(psi)
            levels[k] = [psi[order], m[order]]
    br = []
    for k, (psi_all, m_all) in enumerate(levels):
        for b in range(m_all.shape[1]):
            # sign changes between consecutive arrivals (a non-arrival between two samples
            # that bracket a root must not hide it)
            fin = np.isfinite(m_all[:, b])
            psi, m = psi_all[fin], m_all[fin, b]
            if psi.size < 2:
                continue
            j = np.flatnonzero(np.sign(m) != np.sign(np.roll(m, -1)))
            right = np.where(j + 1 < psi.size, psi[(j + 1) % psi.size], psi[0] + 2 * math.pi)
            br += list(zip([k] * j.size, [b] * j.size, psi[j], right, m[j],
                           m[(j + 1) % psi.size]))
    k, b, lo, hi, mlo, mhi = (np.array(v) for v in zip(*br)) if br else (np.zeros(0),) * 6
    info = {"scan_points": int(sum(len(st) for st in statuses)),
            "scan_status": _status_counts(np.concatenate(statuses))}
    brackets = Brackets(k.astype(int), b.astype(np.int64), lo, hi,
                        mlo * problem.distance, mhi * problem.distance)
    return brackets, info


def _heading_roots(problem):
    """All psi0 that meet a fixed target with H = 0 (one unknown)."""
    brackets, info = _scan(problem, np.zeros(1), HEADING_SAMPLES)
    return _bracketed_roots(problem, np.zeros(1), brackets), info


def hamiltonian_range(problem):
    """A range of H0 that holds the extremals meeting the target.

    Transversality puts H(tf) / L(tf) between -v_T / (V + v_T) and v_T / (V - v_T) (eq. 63
    with n . F near V); moving threats then shift H along the path by K int g_t dt, bounded
    here by the threats' penalty heights. The range is clipped below L0: H < L is required
    for a minimum (the Legendre-Clebsch condition, mu < 0).
    """
    vt = math.hypot(*problem.target[2:])
    V = problem.V
    L_scale = max(problem.L0, problem.direct_cost / max(problem.direct_time, 1e-12))
    lo = -vt / (V + vt) * L_scale
    hi = vt / (V - vt) * L_scale
    th = problem.fields.threats
    drift = problem.K * float(np.sum(th[:, 2] * (np.hypot(th[:, 4], th[:, 5]) > 0)))
    span = hi - lo
    lo -= drift + 0.25 * span + 0.05 * L_scale
    hi = min(hi + drift + 0.25 * span + 0.05 * L_scale, problem.L0 * (1.0 - 1e-3))
    return lo, hi


def _newton_batch(problem, starts, h_scale, step=COARSE_STEP, branch=None,
                  tol=ROOT_TOLERANCE):
    """Damped Newton on the two dimensionless residuals, from many starts at once.

    Unknowns z = (H0 / h_scale, psi0). A cheap pass first (:func:`_newton_pass` with
    Broyden updates and few step halvings); the starts it gives up on (not those merged
    into another) are run again by a careful pass (a difference Jacobian every iteration,
    many halvings). Each alone lost the optimum of one random moving-target case where the
    residuals change fast (roots next to a fold of the extremal field). Returns an
    :class:`Evaluation` per start, or None where both passes failed or it was merged.
    """
    branch = np.zeros(len(starts), np.int64) if branch is None else np.asarray(branch, np.int64)
    found, failed = _newton_pass(problem, starts, h_scale, step, branch, tol, True,
                                 CHEAP_DAMPING)
    again = np.flatnonzero(failed)
    if again.size:
        more, _ = _newton_pass(problem, starts[again], h_scale, step, branch[again], tol,
                               False, CAREFUL_DAMPING)
        for i, ev in zip(again, more):
            found[i] = ev
    return found


def _newton_pass(problem, starts, h_scale, step, branch, tol, broyden, min_damping):
    """One batched damped (quasi-)Newton iteration from every start; see
    :func:`_newton_batch`.

    Forward-difference Jacobians, kept between differences by Broyden's update when
    ``broyden``; the step is halved (until ``min_damping``) until the residual norm
    decreases, and where no step descends a stale Jacobian is recomputed once before the
    start is given up; converged when the residual norm is below ``tol``. An iterate that
    reaches another start's point (same pass of the target) is merged into it. Every
    evaluation of all active starts is one batch (so the starts share the cores). Returns
    ``(evaluations, failed)``: an :class:`Evaluation` per start that is still alive (None
    where it failed or merged), and a mask of the starts that failed.
    """
    z = np.column_stack([starts[:, 0] / h_scale, starts[:, 1]]).astype(float)
    n = z.shape[0]
    rows = np.arange(n)

    def res(zz, idx=rows):
        out = problem.evaluate_batch(zz[:, 0] * h_scale, zz[:, 1], step, branch[idx])
        return np.column_stack([out[:, 2] / problem.distance, out[:, 3] / problem.L0])

    def differences(idx):
        """Forward-difference Jacobians at z[idx], shape (idx.size, 2, 2)."""
        za = z[idx]
        dz = 1e-7 * np.maximum(1.0, np.abs(za))
        both = res(np.concatenate([za + dz * [1, 0], za + dz * [0, 1]]), np.tile(idx, 2))
        return np.stack([(both[:idx.size] - r[idx]) / dz[:, :1],
                         (both[idx.size:] - r[idx]) / dz[:, 1:]], axis=2)

    r = res(z)
    alive = np.all(np.isfinite(r), axis=1)
    failed = ~alive
    done = np.zeros(n, bool)
    jac = np.full((n, 2, 2), np.nan)
    fresh = np.zeros(n, bool)  # jac[i] is a difference Jacobian at z[i]
    for _ in range(NEWTON_ITERATIONS):
        done |= alive & (np.linalg.norm(r, axis=1) < tol)
        act = np.flatnonzero(alive & ~done)
        if act.size == 0:
            break
        # a start that has joined another (same pass, same point) is that start's root
        live = np.flatnonzero(alive)
        gap = np.abs(z[act, None, :] - z[None, live, :]).max(axis=2)
        same = ((gap < MERGE_DISTANCE) & (branch[act, None] == branch[None, live])
                & (live[None, :] < act[:, None])).any(axis=1)
        alive[act[same]] = False
        act = act[~same]
        # Broyden keeps its Jacobian once there is one; otherwise it is new at every step
        stale = act[np.isnan(jac[act, 0, 0])] if broyden else act[~fresh[act]]
        if stale.size:
            jac[stale], fresh[stale] = differences(stale), True
        ja = jac[act]
        det = ja[:, 0, 0] * ja[:, 1, 1] - ja[:, 0, 1] * ja[:, 1, 0]
        ok = np.isfinite(det) & (det != 0.0)
        retry = act[~ok & ~fresh[act]]
        failed[act[~ok & fresh[act]]] = True
        alive[act[~ok & fresh[act]]] = False
        if retry.size:
            jac[retry], fresh[retry] = differences(retry), True
        act, ja, det = act[ok], ja[ok], det[ok]
        ra = r[act]
        move = -np.column_stack([(ja[:, 1, 1] * ra[:, 0] - ja[:, 0, 1] * ra[:, 1]) / det,
                                 (-ja[:, 1, 0] * ra[:, 0] + ja[:, 0, 0] * ra[:, 1]) / det])
        norm = np.linalg.norm(move, axis=1)
        move *= np.minimum(1.0, 0.5 / np.maximum(norm, 1e-300))[:, None]
        lam = np.ones(act.size)
        pending = np.ones(act.size, bool)
        stuck = np.zeros(act.size, bool)
        while pending.any():
            k = np.flatnonzero(pending)
            trial = z[act[k]] + lam[k, None] * move[k]
            rt = res(trial, act[k])
            better = (np.all(np.isfinite(rt), axis=1)
                      & (np.linalg.norm(rt, axis=1) < np.linalg.norm(ra[k], axis=1)))
            kb, ib = k[better], act[k[better]]
            if broyden:  # Broyden's (good) update from the accepted step
                dzb = trial[better] - z[ib]
                corr = rt[better] - r[ib] - np.einsum("nij,nj->ni", jac[ib], dzb)
                jac[ib] += (corr[:, :, None] * dzb[:, None, :]
                            / np.sum(dzb * dzb, axis=1)[:, None, None])
            fresh[ib] = False
            z[ib], r[ib] = trial[better], rt[better]
            pending[kb] = False
            lam[k[~better]] *= 0.5
            give_up = k[~better][lam[k[~better]] < min_damping]
            stuck[give_up] = True
            pending[give_up] = False
        # no descent: a stale Jacobian is recomputed once, a fresh one means giving up
        bad = act[stuck]
        failed[bad[fresh[bad]]] = True
        alive[bad[fresh[bad]]] = False
        stale = bad[~fresh[bad]]
        if stale.size:
            jac[stale], fresh[stale] = differences(stale), True
    ok = np.flatnonzero(alive)
    found = [None] * n
    if ok.size:
        h0 = z[ok, 0] * h_scale
        psi0 = _wrap(z[ok, 1])
        summary = problem.evaluate_batch(h0, psi0, step, branch[ok])
        for i, h, p, row in zip(ok, h0, psi0, summary):
            found[i] = Evaluation.from_summary(h, p, row, branch[i])
    return found, failed


# a root re-solved at the full step may move this far (rad) from the scan's root, no further;
# secant iterations are trusted this far, and only so many are taken
POLISH_REACH = 0.01
SECANT_REACH = 1e-3
SECANT_STEPS = 8


def _polish_headings(problem, evs):
    """The scan's roots ``evs`` (H = 0) re-solved at the full step, all at once.

    Secant iterations from each root (the first slope from a tiny offset) converge in a few
    full-step evaluations. Where they do not (a step beyond :data:`SECANT_REACH`, or no
    arrival), the first secant step is doubled (up to :data:`POLISH_REACH`) until it
    brackets the root, which the Illinois method then finds. Returns the evaluations that
    meet the target; a root with no counterpart nearby is dropped.
    """
    branch = np.array([ev.branch for ev in evs], np.int64)
    tol = 1e-3 * MISS_TOLERANCE * problem.distance
    everyone = np.arange(branch.size)
    # the last evaluation of each root's iteration: the root's summary, if it stopped there
    last_psi = np.full(branch.size, np.nan)
    last_rows = np.full((branch.size, len(SUMMARY_COLUMNS)), np.nan)

    def rows(psi, idx=everyone):
        psi = np.asarray(psi, float)
        out = problem.evaluate_batch(0.0, psi, 1, branch[idx])
        last_psi[idx], last_rows[idx] = psi, out
        return out

    def miss(psi, idx=everyone):
        return rows(psi, idx)[:, 2]

    a = np.array([ev.psi0 for ev in evs])
    fa = miss(a)
    root = np.where(np.abs(fa) <= tol, a, np.nan)  # already a root here
    h = 1e-7
    x0, f0 = a.copy(), fa.copy()
    x1 = a + h
    f1 = miss(x1)
    slope = (f1 - fa) / h
    act = np.isnan(root) & np.isfinite(fa) & np.isfinite(f1) & (f1 != fa)
    for _ in range(SECANT_STEPS):
        i = np.flatnonzero(act)
        if i.size == 0:
            break
        x2 = x1[i] - f1[i] * (x1[i] - x0[i]) / (f1[i] - f0[i])
        ok = np.isfinite(x2) & (np.abs(x2 - a[i]) <= SECANT_REACH)
        act[i[~ok]] = False
        i, x2 = i[ok], x2[ok]
        f2 = miss(x2, i)
        good = np.isfinite(f2) & (f2 != f1[i])
        act[i[~good]] = False
        x0[i], f0[i], x1[i], f1[i] = x1[i], f1[i], x2, f2
        conv = np.isfinite(f2) & (np.abs(f2) <= tol)
        root[i[conv]] = x2[conv]
        act[i[conv]] = False
    # the rest: bracket from the first secant step, doubled, then Illinois
    step = -fa / slope
    search = np.isnan(root) & np.isfinite(step) & (step != 0.0)
    hi = np.full(a.size, np.nan)
    fb = np.full(a.size, np.nan)
    for _ in range(64):
        if not search.any():
            break
        i = np.flatnonzero(search)
        f = miss(a[i] + step[i], i)
        ok = np.isfinite(f) & (np.sign(f) != np.sign(fa[i]))
        hi[i[ok]], fb[i[ok]] = a[i[ok]] + step[i[ok]], f[ok]
        search[i[ok]] = False
        step[i[~ok]] *= 2.0
        search &= np.abs(step) <= POLISH_REACH
    br = np.flatnonzero(np.isfinite(hi))
    if br.size:
        root[br] = _illinois_batch(lambda idx, x: miss(x, br[idx]), a[br], hi[br], fa[br],
                                   fb[br])
    k = np.flatnonzero(np.isfinite(root))
    if k.size == 0:
        return []
    again = k[root[k] != last_psi[k]]
    if again.size:
        rows(root[again], again)
    psi = _wrap(root[k])  # the same extremal as at root[k]: the heading enters by cos, sin
    out = [Evaluation.from_summary(0.0, p, row, b)
           for p, row, b in zip(psi, last_rows[k], branch[k])]
    return [ev for ev in out if converged(problem, ev)]


def hamiltonian_grid(problem, n):
    """``n`` values of H0 over :func:`hamiltonian_range`, dense where extremals usually are.

    H0 = s sinh(u) with u uniform: spacing ~ s near H0 = 0, where the transversality
    condition puts H for targets slower than the vehicle, with s the scale of that condition
    (L v_T / (V - v_T)), growing geometrically towards the range's ends, which only strong
    moving threats reach.
    """
    lo, hi = hamiltonian_range(problem)
    vt = math.hypot(*problem.target[2:])
    s = problem.L0 * max(vt / (problem.V - vt), 0.05)
    return s * np.sinh(np.linspace(math.asinh(lo / s), math.asinh(hi / s), n)), (lo, hi)


def _level_roots(problem, hs):
    """The roots psi0 of the miss at each level of ``hs``, with their transversality errors:
    ``{(h0, branch): (psi0s, errors / L0)}``, and the scan's info.

    The roots need only be exact enough to link the levels and to place Newton's starts
    (:data:`LEVEL_MISS`): Newton solves them properly."""
    brackets, info = _scan(problem, hs, GRID_HEADINGS)
    roots = _bracketed_roots(problem, hs, brackets, LEVEL_MISS)  # every level's roots
    found = {(h, b): ([], []) for h in hs for b in range(BRANCHES)}
    for ev in roots:
        found[ev.h0, ev.branch][0].append(ev.psi0)
        found[ev.h0, ev.branch][1].append(ev.h_error / problem.L0)
    return {k: (np.array(p), np.array(e)) for k, (p, e) in found.items()}, info


def _grid_roots(problem):
    """All (H0, psi0) roots found by following the miss = 0 curves across levels of H0.

    For each H0 on :func:`hamiltonian_grid` a scan of psi0 brackets the headings that meet
    the target (sign changes of the signed miss, as in the one-unknown case). Those roots
    form curves psi0(H0); along each curve the transversality error changes sign where an
    extremal satisfies both conditions. Roots are linked level to level by the nearest
    heading, every sign change of the error along a link (and the roots with the smallest
    error) starts a damped Newton iteration on both unknowns.
    """
    hs, (lo, hi) = hamiltonian_grid(problem, GRID_HAMILTONIANS)
    h_scale = max(abs(lo), abs(hi), 1e-12)
    reach = LINK_HEADINGS * 2 * math.pi / GRID_HEADINGS
    levels, info = _level_roots(problem, hs)
    starts = []
    for k, b in [(i, b) for i in range(hs.size - 1) for b in range(BRANCHES)]:
        (pa, ea), (pb, eb) = levels[hs[k], b], levels[hs[k + 1], b]
        for psi, err in zip(pa, ea):
            if pb.size == 0:
                break
            gap = np.abs(np.angle(np.exp(1j * (pb - psi))))
            n = int(np.argmin(gap))
            if gap[n] <= reach and np.sign(err) != np.sign(eb[n]):
                w = err / (err - eb[n])
                starts.append((min(abs(err), abs(eb[n])), hs[k] + w * (hs[k + 1] - hs[k]),
                               psi + w * math.remainder(pb[n] - psi, 2 * math.pi), b))
    flat = [(abs(err), h, psi, b) for (h, b), (pa, ea) in levels.items()
            for psi, err in zip(pa, ea)]
    seeds = sorted(starts)[:NEWTON_STARTS] + sorted(flat)[:NEWTON_STARTS // 4]
    found = []
    if seeds:
        evs = _newton_batch(problem, np.array([(h0, p0) for _, h0, p0, _ in seeds]), h_scale,
                            branch=np.array([b for *_, b in seeds], np.int64),
                            tol=COARSE_ROOT_TOLERANCE)
        found = [ev for ev in evs if ev is not None]
    info.update({"hamiltonian_levels": int(hs.size), "hamiltonian_range": [lo, hi],
                 "newton_starts": len(seeds)})
    return found, info


def _status_counts(status):
    return {STATUS_MESSAGES[int(k)]: int(n) for k, n in zip(*np.unique(status, return_counts=True))}


def _distinct(evs, tol=1e-6):
    out = []
    for ev in sorted(evs, key=lambda e: e.cost):
        if all(abs(ev.psi0 - o.psi0) > tol or abs(ev.h0 - o.h0) > tol * (1 + abs(o.h0))
               or ev.branch != o.branch for o in out):
            out.append(ev)
    return out


def solve_auto(problem, rng=None, options=None):
    """Global scan + refinement; see the module docstring. A static route longer than
    :data:`tfopt.solvers.corridor.LONG_ROUTE_FEATURES` feature lengths goes to
    :func:`tfopt.solvers.corridor.solve_corridor` instead."""
    from tfopt.solvers.corridor import is_long_route, solve_corridor

    if is_long_route(problem):
        return solve_corridor(problem, rng, options)
    if problem.hamiltonian_known:
        roots, info = _heading_roots(problem)
    else:
        roots, info = _grid_roots(problem)
    scan = _distinct([ev for ev in roots if converged(problem, ev)])
    info["extremals_found"] = len(scan)
    if not scan:
        seen = "; ".join(f"{n} {what}" for what, n in info["scan_status"].items())
        return SolverOutcome(False, "no extremal meeting the target was found by the global "
                             f"scan (of its trajectories: {seen})", None, [], info)
    # the scan's coarser step ranks sensitive extremals poorly: every root is re-solved at
    # the full step, and only then ranked
    if problem.hamiltonian_known:
        full = _polish_headings(problem, scan)
    else:
        h_scale = max(abs(c.h0) for c in scan) + problem.L0
        starts = np.array([(ev.h0, ev.psi0) for ev in scan])
        full = [ev for ev in _newton_batch(problem, starts, h_scale, step=1,
                                           branch=[ev.branch for ev in scan])
                if ev is not None and converged(problem, ev)]
    full = _distinct(full)
    info["extremals_confirmed"] = len(full)
    if not full:
        return SolverOutcome(False, "the extremals found by the scan did not converge at the "
                             "full integration step", None, scan, info)
    message = f"scanned extremal: cheapest of {len(full)} extremals meeting the target"
    info["two_leg_bound"] = problem.cost_bound
    if problem.beaten_by_bound(full[0].cost):
        # a flyable path is cheaper: the optimum's extremal was not found (the scan missed
        # it, or it is too sensitive to its initial conditions to be shot)
        message += (f"; WARNING: a two-leg path costs {problem.cost_bound:.6g}, less than "
                    "this extremal, which is therefore not the global optimum (a direct "
                    "transcription from that path, tfopt.verify.direct_transcription(problem, "
                    "problem.bound_path), can find a better one)")
    return SolverOutcome(True, message, full[0], full, info)
