"""Continuation of the miss = 0 curves psi0(H0) from the scanned levels of H0 to the others.

A full scan of psi0 at a level of H0 costs hundreds of extremals; following a known curve to
the next level costs a few: predict psi0 there (linear extrapolation along the curve), then
correct it by a bracket about the prediction and Illinois on the miss at that H0, on the
curve's pass of the target.
A curve is followed from each scanned level towards both neighbouring scanned levels, and
stops where the corrector fails (the curve folds back or leaves the arriving headings) or
wanders off its prediction (it would join another curve).
"""

from __future__ import annotations

import math

import numpy as np

from tfopt.core.layout import STATUS_ARRIVED, SUMMARY_COLUMNS
from tfopt.core.roots import corrected_headings
from tfopt.problem import COARSE_STEP
from tfopt.solvers.roots import nearest, wrap
from tfopt.solvers.scan import COARSE_ITERATIONS, COARSE_XTOL

STATUS = SUMMARY_COLUMNS.index("status")
MISS = SUMMARY_COLUMNS.index("miss")
H_ERROR = SUMMARY_COLUMNS.index("h_error")

# the corrector's bracket: half a width of this (rad) about the prediction at first, doubled
# while the miss has one sign across it up to this: a root further off belongs to another
# curve, or to none
BRACKET_WIDTH = math.radians(0.5)
CORRECTOR_REACH = math.radians(4.0)
SAME_ROOT = 1e-4  # (rad) a root this close to one already known at its level is that one


def _correct(problem, h0, pred, branch, ftol):
    """Roots of the miss at ``h0`` near ``pred`` (arrays, one per curve): a bracket
    [pred - w, pred + w] with w doubled from :data:`BRACKET_WIDTH` up to
    :data:`CORRECTOR_REACH` until the miss changes sign across it, refined by Illinois
    (given up on a jump of the miss). Returns ``(psi0, rows)`` of the roots, NaN psi0 where
    the corrector failed."""
    root, rows, n = corrected_headings(h0, pred, branch, BRACKET_WIDTH, CORRECTOR_REACH,
                                    COARSE_XTOL, ftol, COARSE_ITERATIONS, problem.origin,
                                    problem._stepping(COARSE_STEP), problem.dynamics,
                                    problem.fields, problem.goal)
    problem.evaluations += n
    good = (np.isfinite(root) & (rows[:, STATUS] == STATUS_ARRIVED)
            & (np.abs(rows[:, MISS]) <= ftol))
    return np.where(good, root, np.nan), rows


def add_root(levels, k, b, psi, err):
    """Put the root (psi, err) into ``levels[k][b]`` unless it is known there; returns
    whether it was new."""
    pa, ea = levels.setdefault(k, {}).get(b, (np.zeros(0), np.zeros(0)))
    if nearest(pa, psi)[1] <= SAME_ROOT:
        return False
    levels[k][b] = (np.append(pa, psi), np.append(ea, err))
    return True


def _known(levels, j, b, pred):
    """Whether a root already known at level ``j`` on branch ``b`` lies within
    :data:`BRACKET_WIDTH` of the prediction ``pred`` (the curve was reached from the other
    side)."""
    pa = levels.get(j, {}).get(b, (np.zeros(0),))[0]
    return nearest(pa, pred)[1] <= BRACKET_WIDTH


def _follow(problem, hs, levels, curves, ftol):
    """Follow the ``curves`` (rows: level, direction, branch, psi0 there, dpsi0/dH0 there,
    the scanned level that ends it) level by level, adding their roots to ``levels``; a
    curve stops where the corrector fails, where it meets a root already known, or before
    the scanned level that ends it. Returns the levels where a corrector failed."""
    k, d, b, psi, slope, end = (np.array(v) for v in zip(*curves))
    k, d, b, end = k.astype(int), d.astype(int), b.astype(np.int64), end.astype(int)
    failed = set()
    while k.size:
        j = k + d
        pred = psi + slope * (hs[j] - hs[k])
        new = np.array([not _known(levels, int(ji), int(bi), p)
                        for ji, bi, p in zip(j, b, pred)], bool)
        k, d, b, psi, j, pred, end = (v[new] for v in (k, d, b, psi, j, pred, end))
        if k.size == 0:
            break
        root, rows = _correct(problem, hs[j], pred, b, ftol)
        keep = np.isfinite(root)
        failed.update(int(x) for x in j[~keep])
        for i in np.flatnonzero(keep):
            add_root(levels, int(j[i]), int(b[i]), float(wrap(root[i])),
                 rows[i, H_ERROR] / problem.L0)
        slope = wrap(root - psi) / (hs[j] - hs[k])
        keep &= j + d != end
        k, d, b, slope, psi, end = j[keep], d[keep], b[keep], slope[keep], root[keep], end[keep]
    return failed


def _link_slope(hs, levels, k, end, b, psi):
    """dpsi0/dH0 towards the nearest root at the scanned level ``end`` on branch ``b`` (the
    first predictor's slope), 0 if there is none."""
    pe = levels[end].get(b, (np.zeros(0),))[0]
    if pe.size == 0:
        return 0.0
    return float(wrap(float(pe[nearest(pe, psi)[0]] - psi)) / (hs[end] - hs[k]))


def trace_curves(problem, hs, levels, scanned, ftol):
    """Follow every root of the ``scanned`` levels to the levels between them, adding the
    roots found there to ``levels`` (``{index: {branch: (psi0s, errors / L0)}}``, indices
    into ``hs``): first upwards in H0, then downwards (where a curve meets a root already
    known, it is known from there on). ``ftol``: the corrected roots' miss (length units).
    Returns the levels where a curve was lost (a fold of the curves, or a corrector that
    failed), which a scan must look at."""
    failed = set()
    for d in (1, -1):
        pairs = zip(scanned, scanned[1:]) if d == 1 else zip(scanned[1:], scanned)
        curves = [(k, d, b, psi, _link_slope(hs, levels, k, end, b, psi), end)
                  for k, end in pairs if abs(end - k) > 1
                  for b, (pa, _) in levels[k].items() for psi in pa]
        if curves:
            failed |= _follow(problem, hs, levels, curves, ftol)
    return failed
