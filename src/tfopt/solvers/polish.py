"""The scan's roots re-solved at the full integration step.

The scan works at a coarser step, which ranks sensitive extremals poorly: every root it
finds is re-solved at the full step, and only then ranked. A root that has no counterpart
nearby at the full step is dropped. Each root's secant, bracket search and Illinois run in
one compiled loop (:func:`tfopt.core.roots.polished_headings`); the prediction of which
roots may be the cheapest stays here.
"""

from __future__ import annotations

import numpy as np

from tfopt.core.layout import SUMMARY_COLUMNS
from tfopt.core.roots import polished_headings
from tfopt.problem import COARSE_STEP, Evaluation
from tfopt.solvers import MISS_TOLERANCE, converged
from tfopt.solvers.roots import wrap

MISS = SUMMARY_COLUMNS.index("miss")
COST = SUMMARY_COLUMNS.index("J")

# a root re-solved at the full step may move this far (rad) from the scan's root, no further;
# secant iterations are trusted this far, and only so many are taken
POLISH_REACH = 0.01
SECANT_REACH = 1e-3
SECANT_STEPS = 8
SLOPE_STEP = 1e-7  # (rad) the offset of the first slope's difference
POLISH_MISS = 1e-3 * MISS_TOLERANCE  # the full-step roots' miss, relative to the distance
BRACKET_DOUBLINGS = 64  # the first secant step is doubled at most this often (to the reach)
# ... which is first tried this much longer, to bracket the root despite the slope's error
BRACKET_OVERSHOOT = 1.5
# a root is re-solved only if its predicted full-step cost, less PREDICTION_SAFETY times the
# prediction's correction, may be below the best (see polish_headings)
PREDICTION_SAFETY = 4.0
# ... and less this fraction of it (the prediction's second-order error: the first step is at
# most SECANT_REACH)
PREDICTION_FLOOR = 1e-6


def _coarse_slopes(problem, a, branch):
    """``(d miss / d psi0, d J / d psi0)`` at the headings ``a``, by forward differences at
    the scan's step (a fraction of the cost of one full-step extremal; the secant corrects
    them)."""
    both = problem.evaluate_batch(0.0, np.concatenate([a, a + SLOPE_STEP]), COARSE_STEP,
                                  np.tile(branch, 2))
    d = (both[a.size:] - both[:a.size]) / SLOPE_STEP
    return d[:, MISS], d[:, COST]


def _solve(problem, a, rows, slope, branch, idx, tol):
    """The full-step roots near ``a[idx]`` and the summaries there (NaN where none is found),
    from the summaries ``rows`` at ``a`` and the slopes ``slope``
    (:func:`tfopt.core.roots.polished_headings`: secant iterations trusted within
    :data:`SECANT_REACH`, else a bracket from the first secant step, made
    :data:`BRACKET_OVERSHOOT` longer and doubled up to :data:`POLISH_REACH`, refined by
    Illinois; each root on its own in one compiled loop)."""
    limits = (SECANT_REACH, POLISH_REACH, SECANT_STEPS, BRACKET_OVERSHOOT, BRACKET_DOUBLINGS)
    root, at, n = polished_headings(np.zeros(a.size), a, rows, slope, branch, idx, tol,
                                    limits, problem.origin, problem._stepping(1),
                                    problem.dynamics, problem.fields, problem.goal)
    problem.evaluations += n
    return root, at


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
    a = np.array([ev.psi0 for ev in evs])
    tol = POLISH_MISS * problem.distance
    rows = problem.evaluate_batch(0.0, a, 1, branch)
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
    root, at = _solve(problem, a, rows, slope, branch, first, tol)
    met = [i for i in first if np.isfinite(root[i]) and converged(
        problem, Evaluation.from_summary(0.0, root[i], at[i], branch[i]))]
    best = min((at[i, COST] for i in met), default=np.inf)
    rest = np.setdiff1d(np.flatnonzero(low <= best), first)
    if rest.size:
        more, more_at = _solve(problem, a, rows, slope, branch, rest, tol)
        root[rest], at[rest] = more[rest], more_at[rest]
    k = np.flatnonzero(np.isfinite(root))
    # (the same extremal as at root[k]: the heading enters by cos, sin)
    out = [Evaluation.from_summary(0.0, p, row, b)
           for p, row, b in zip(wrap(root[k]), at[k], branch[k])]
    return [ev for ev in out if converged(problem, ev)]
