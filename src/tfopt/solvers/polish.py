"""The scan's roots re-solved at the full integration step.

The scan works at a coarser step, which ranks sensitive extremals poorly: every root it
finds is re-solved at the full step, and only then ranked. A root that has no counterpart
nearby at the full step is dropped. Where the scan's step is set by the narrowest field
feature (one step a feature, :data:`tfopt.problem.COARSE_STEPS_PER_FEATURE`), the roots are
first re-solved at the middle step (:data:`tfopt.problem.MIDDLE_STEPS_PER_FEATURE`), at a
fraction of a full-step extremal's cost: from there the full step's secant is short.
"""

from __future__ import annotations

import numpy as np

import tfopt.problem as _problem
from tfopt.core.layout import SUMMARY_COLUMNS
from tfopt.problem import COARSE_STEP, Evaluation
from tfopt.solvers import MISS_TOLERANCE, converged
from tfopt.solvers.roots import illinois_batch, wrap

MISS = SUMMARY_COLUMNS.index("miss")
COST = SUMMARY_COLUMNS.index("J")

# a root re-solved at the full step may move this far (rad) from the scan's root, no further;
# secant iterations are trusted this far, and only so many are taken
POLISH_REACH = 0.01
SECANT_REACH = 1e-3
SECANT_STEPS = 8
SLOPE_STEP = 1e-7  # (rad) the offset of the first slope's difference
POLISH_MISS = 1e-3 * MISS_TOLERANCE  # the full-step roots' miss, relative to the distance
# two roots of one pass closer than this (rad) are one
DUPLICATE = 1e-6
# the middle step's roots need only start the full step's secant: they are this exact (the
# miss relative to the distance; between the middle and the full step a root's miss changes
# by 1e-3 of the distance on the Jacksboro example, 1e-9 took 16 batches there, this 7)
MIDDLE_MISS = 1e-5
BRACKET_DOUBLINGS = 64  # the first secant step is doubled at most this often (to the reach)
# ... which is first tried this much longer, to bracket the root despite the slope's error
BRACKET_OVERSHOOT = 1.5
# a root is re-solved only if its predicted full-step cost, less PREDICTION_SAFETY times the
# prediction's correction, may be below the best (see polish_headings)
PREDICTION_SAFETY = 4.0
# ... and less this fraction of it (the prediction's second-order error: the first step is at
# most SECANT_REACH)
PREDICTION_FLOOR = 1e-6


class _FullStep:
    """The full-step miss of the roots being polished (or, with ``middle``, the miss at the
    middle step), remembering each root's last evaluation (the root's summary, if its
    iteration stopped there)."""

    def __init__(self, problem, branch, middle=False):
        self.problem, self.branch = problem, branch
        self.step = ((COARSE_STEP, _problem.MIDDLE_STEPS_PER_FEATURE) if middle
                     else (1, None))
        self.last_psi = np.full(branch.size, np.nan)
        self.last_rows = np.full((branch.size, len(SUMMARY_COLUMNS)), np.nan)

    def rows(self, psi, idx):
        psi = np.asarray(psi, float)
        step, per_feature = self.step
        out = self.problem.evaluate_batch(0.0, psi, step, self.branch[idx], per_feature)
        self.last_psi[idx], self.last_rows[idx] = psi, out
        return out

    def miss(self, psi, idx):
        return self.rows(psi, idx)[:, MISS]


class _Subset:
    """The full-step miss of the roots ``idx`` of a :class:`_FullStep`, numbered from 0."""

    def __init__(self, fs, idx):
        self.fs, self.idx = fs, idx

    def miss(self, psi, i):
        return self.fs.miss(psi, self.idx[i])


def _coarse_slopes(problem, a, branch):
    """``(d miss / d psi0, d J / d psi0)`` at the headings ``a``, by forward differences at
    the scan's step (a fraction of the cost of one full-step extremal; the secant corrects
    them)."""
    both = problem.evaluate_batch(0.0, np.concatenate([a, a + SLOPE_STEP]), COARSE_STEP,
                                  np.tile(branch, 2))
    d = (both[a.size:] - both[:a.size]) / SLOPE_STEP
    return d[:, MISS], d[:, COST]


def _secant(fs, a, fa, slope, tol):
    """Secant iterations from the roots ``a`` (misses ``fa``), the first step along
    ``slope``; returns the roots, NaN where the iteration stepped beyond
    :data:`SECANT_REACH` or lost the arrival."""
    root = np.where(np.abs(fa) <= tol, a, np.nan)  # already a root here
    x0, f0 = a.copy(), fa.copy()
    x1 = a - fa / slope
    f1 = np.full(a.size, np.nan)
    act = np.isnan(root) & np.isfinite(fa) & np.isfinite(x1) & (np.abs(x1 - a) <= SECANT_REACH)
    i = np.flatnonzero(act)
    if i.size:
        f1[i] = fs.miss(x1[i], i)
        conv = np.isfinite(f1[i]) & (np.abs(f1[i]) <= tol)
        root[i[conv]] = x1[i[conv]]
    act &= np.isnan(root) & np.isfinite(f1) & (f1 != fa)
    for _ in range(SECANT_STEPS):
        i = np.flatnonzero(act)
        if i.size == 0:
            break
        x2 = x1[i] - f1[i] * (x1[i] - x0[i]) / (f1[i] - f0[i])
        ok = np.isfinite(x2) & (np.abs(x2 - a[i]) <= SECANT_REACH)
        act[i[~ok]] = False
        i, x2 = i[ok], x2[ok]
        f2 = fs.miss(x2, i)
        good = np.isfinite(f2) & (f2 != f1[i])
        act[i[~good]] = False
        x0[i], f0[i], x1[i], f1[i] = x1[i], f1[i], x2, f2
        conv = np.isfinite(f2) & (np.abs(f2) <= tol)
        root[i[conv]] = x2[conv]
        act[i[conv]] = False
    return root


def _bracketed(fs, a, fa, step, todo, tol):
    """For the roots ``todo`` the secant did not find: a bracket from the first step
    ``step`` (a secant step, :data:`BRACKET_OVERSHOOT` longer), doubled until the miss
    changes sign (the last try at :data:`POLISH_REACH` itself), refined by Illinois. Returns the
    roots of ``todo`` (NaN where no bracket was found)."""
    search = np.isfinite(step) & (step != 0.0)
    hi = np.full(todo.size, np.nan)
    fb = np.full(todo.size, np.nan)
    for _ in range(BRACKET_DOUBLINGS):
        if not search.any():
            break
        i = np.flatnonzero(search)
        f = fs.miss(a[i] + step[i], todo[i])
        ok = np.isfinite(f) & (np.sign(f) != np.sign(fa[i]))
        hi[i[ok]], fb[i[ok]] = a[i[ok]] + step[i[ok]], f[ok]
        search[i[ok]] = False
        last = np.abs(step) >= POLISH_REACH  # the reach itself was tried
        step[i[~ok]] *= 2.0
        # a doubling past the reach tries the reach itself, once
        step = np.where(np.abs(step) > POLISH_REACH, np.sign(step) * POLISH_REACH, step)
        search &= ~last
    root = np.full(todo.size, np.nan)
    br = np.flatnonzero(np.isfinite(hi))
    if br.size:
        root[br] = illinois_batch(lambda idx, x: fs.miss(x, todo[br[idx]]), a[br], hi[br],
                                  fa[br], fb[br], ftol=tol)
    return root


def _solve(fs, a, fa, slope, idx, tol):
    """The full-step roots near ``a[idx]`` (NaN where none is found), see
    :func:`polish_headings`."""
    root = np.full(a.size, np.nan)
    if idx.size:
        root[idx] = _secant(_Subset(fs, idx), a[idx], fa[idx], slope[idx], tol)
    todo = idx[np.isnan(root[idx])]
    if todo.size:
        step = -BRACKET_OVERSHOOT * fa[todo] / slope[todo]
        root[todo] = _bracketed(fs, a[todo], fa[todo], step, todo, tol)
    return root


def _middle(problem, a, branch):
    """The scan's roots ``a`` re-solved at the middle step, where the scan's step is coarser
    (:meth:`tfopt.problem.ShootingProblem.has_middle_step`), as :func:`polish_headings`
    re-solves them at the full step; a root not found there stays as it was."""
    if not problem.has_middle_step():
        return a
    fs = _FullStep(problem, branch, middle=True)
    fa = fs.miss(a, np.arange(a.size))
    slope, _ = _coarse_slopes(problem, a, branch)
    root = _solve(fs, a, fa, slope, np.arange(a.size), MIDDLE_MISS * problem.distance)
    return np.where(np.isfinite(root), root, a)


def polish_headings(problem, evs):
    """The scan's roots ``evs`` (H = 0) that may be the cheapest, re-solved at the full
    step, at once.

    Secant iterations from each root (the first slope a difference at the scan's step)
    converge in a few full-step evaluations. Where they do not (a step beyond
    :data:`SECANT_REACH`, or no arrival), the first secant step is doubled (up to
    :data:`POLISH_REACH`) until it brackets the root, which the Illinois method then finds.
    Returns the evaluations that meet the target; a root with no counterpart nearby is
    dropped.

    The full-step cost at the scan's root, corrected along the first secant step by the
    scan-step slope of the cost, predicts the full-step root's cost. A root whose
    prediction, less :data:`PREDICTION_SAFETY` times its correction and
    :data:`PREDICTION_FLOOR` of itself, exceeds the cheapest prediction plus as much, is
    re-solved only if no cheaper root converges; nor is it then if it exceeds the cheapest
    converged root's cost. Roots whose first step is beyond the
    secant's reach (the prediction does not hold) are always re-solved.
    """
    branch = np.array([ev.branch for ev in evs], np.int64)
    scan_roots = np.array([ev.psi0 for ev in evs])
    a = _middle(problem, scan_roots, branch)
    out, failed = _polish(problem, a, branch)
    # a root the middle step moved but the full step did not find, or found where another
    # root's iteration ended: again from the scan's root, as without the middle step (where
    # the miss is steep, the scan step's slope may point the full step's secant the wrong
    # way from the middle step's root: random DEM cases 100051 and 100162)
    again = failed[a[failed] != scan_roots[failed]]
    if again.size:
        out += _polish(problem, scan_roots[again], branch[again])[0]
    return out


def _polish(problem, a, branch):
    """:func:`polish_headings` from the headings ``a`` (of passes ``branch``): ``(the
    evaluations that meet the target, the indices of the roots tried and not found)``."""
    tol = POLISH_MISS * problem.distance
    fs = _FullStep(problem, branch)
    rows = fs.rows(a, np.arange(a.size))
    fa = rows[:, MISS]
    slope, cost_slope = _coarse_slopes(problem, a, branch)
    # the predicted cost of each full-step root and the uncertainty of that prediction
    with np.errstate(divide="ignore", invalid="ignore"):  # (not finite: not sure)
        move = -fa / slope
        spread = (PREDICTION_SAFETY * np.abs(cost_slope * move)
                  + PREDICTION_FLOOR * np.abs(rows[:, COST]))
        low = rows[:, COST] + cost_slope * move - spread
        high = low + 2 * spread
    sure = np.isfinite(low) & np.isfinite(high) & (np.abs(move) <= SECANT_REACH)
    low[~sure], high[~sure] = -np.inf, np.inf
    first = np.flatnonzero(low <= high.min())
    root = _solve(fs, a, fa, slope, first, tol)
    best = np.inf
    ok = first[np.isfinite(root[first])]
    if ok.size:
        again = ok[root[ok] != fs.last_psi[ok]]
        if again.size:
            fs.rows(root[again], again)
        met = [i for i in ok if converged(problem, Evaluation.from_summary(
            0.0, root[i], fs.last_rows[i], branch[i]))]
        best = min((fs.last_rows[i, COST] for i in met), default=np.inf)
    rest = np.setdiff1d(np.flatnonzero(low <= best), first)
    if rest.size:
        root[rest] = _solve(fs, a, fa, slope, rest, tol)[rest]
    tried = np.union1d(first, rest)
    failed = [i for i in tried if np.isnan(root[i]) or any(  # ... or found another's root
        branch[j] == branch[i] and abs(root[j] - root[i]) <= DUPLICATE for j in tried if j < i)]
    failed = np.array(failed, np.int64)
    k = np.flatnonzero(np.isfinite(root))
    if k.size == 0:
        return [], failed
    again = k[root[k] != fs.last_psi[k]]
    if again.size:
        fs.rows(root[again], again)
    psi = wrap(root[k])  # the same extremal as at root[k]: the heading enters by cos, sin
    out = [Evaluation.from_summary(0.0, p, row, b)
           for p, row, b in zip(psi, fs.last_rows[k], branch[k])]
    return [ev for ev in out if converged(problem, ev)], failed
