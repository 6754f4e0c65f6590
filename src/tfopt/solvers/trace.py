"""Continuation of the miss = 0 curves psi0(H0) from the scanned levels of H0 to the others.

A full scan of psi0 at a level of H0 costs hundreds of extremals; following a known curve to
the next level costs a few: predict psi0 there (linear extrapolation along the curve), then
correct it by secant iterations on the miss at that H0, on the curve's pass of the target.
A curve is followed from each scanned level towards both neighbouring scanned levels, and
stops where the corrector fails (the curve folds back or leaves the arriving headings) or
wanders off its prediction (it would join another curve).
"""

from __future__ import annotations

import math

import numpy as np

from tfopt.core.layout import STATUS_ARRIVED, SUMMARY_COLUMNS
from tfopt.problem import COARSE_STEP

STATUS = SUMMARY_COLUMNS.index("status")
MISS = SUMMARY_COLUMNS.index("miss")
H_ERROR = SUMMARY_COLUMNS.index("h_error")

PROBE = 1e-3  # (rad) the corrector's second point, beside the prediction
CORRECTOR_STEPS = 8  # secant iterations of the corrector, at most
# a corrected root this far from its prediction (rad) belongs to another curve, or to none
CORRECTOR_REACH = math.radians(4.0)
SAME_ROOT = 1e-4  # (rad) a root this close to one already known at its level is that one


def _angle(d):
    return np.angle(np.exp(1j * np.asarray(d)))


def _correct(problem, h0, pred, branch, ftol):
    """Secant iterations on the miss at ``h0`` from ``pred`` (arrays, one per curve):
    ``(psi0, rows)`` of the corrected roots, NaN psi0 where the corrector failed."""
    n = pred.size
    rows = np.full((n, len(SUMMARY_COLUMNS)), np.nan)
    x0 = pred.copy()
    f0 = problem.evaluate_batch(h0, x0, COARSE_STEP, branch)[:, MISS]
    x1 = pred + PROBE
    out = problem.evaluate_batch(h0, x1, COARSE_STEP, branch)
    f1, rows[:] = out[:, MISS], out
    root = np.full(n, np.nan)
    act = np.flatnonzero(np.isfinite(f0) & np.isfinite(f1) & (f1 != f0))
    for _ in range(CORRECTOR_STEPS):
        done = act[np.abs(f1[act]) <= ftol]
        root[done] = x1[done]
        act = act[np.abs(f1[act]) > ftol]
        if act.size == 0:
            break
        x2 = x1[act] - f1[act] * (x1[act] - x0[act]) / (f1[act] - f0[act])
        ok = np.isfinite(x2) & (np.abs(x2 - pred[act]) <= CORRECTOR_REACH)
        act, x2 = act[ok], x2[ok]
        out = problem.evaluate_batch(h0[act], x2, COARSE_STEP, branch[act])
        x0[act], f0[act] = x1[act], f1[act]
        x1[act], f1[act], rows[act] = x2, out[:, MISS], out
        act = act[np.isfinite(f1[act]) & (f1[act] != f0[act])]
    good = np.isfinite(root) & (rows[:, STATUS] == STATUS_ARRIVED)
    return np.where(good, root, np.nan), rows


def _add(levels, k, b, psi, err):
    """Put the root (psi, err) into ``levels[k][b]`` unless it is known there; returns
    whether it was new."""
    pa, ea = levels.setdefault(k, {}).get(b, (np.zeros(0), np.zeros(0)))
    if pa.size and np.min(np.abs(_angle(pa - psi))) <= SAME_ROOT:
        return False
    levels[k][b] = (np.append(pa, psi), np.append(ea, err))
    return True


def trace_curves(problem, hs, levels, ftol):
    """Follow every root of the scanned levels (keys of ``levels``: ``{index: {branch:
    (psi0s, errors / L0)}}``, indices into ``hs``) to the unscanned levels between it and
    the neighbouring scanned levels, adding the roots found there to ``levels``. ``ftol``:
    the corrected roots' miss (length units). Returns the number of extremals integrated."""
    scanned = sorted(levels)
    stop = {}
    for a, c in zip(scanned, scanned[1:]):
        stop[a, 1], stop[c, -1] = c, a
    # one row per curve end: level, direction, branch, psi there, psi one level back
    curves = [(k, d, b, psi, np.nan) for (k, d) in stop for b, (pa, _) in levels[k].items()
              for psi in pa if abs(stop[k, d] - k) > 1]
    if not curves:
        return 0
    k, d, b, psi, back = (np.array(v) for v in zip(*curves))
    k, d, b = k.astype(int), d.astype(int), b.astype(np.int64)
    end = np.array([stop[ki, di] for ki, di in zip(k, d)])
    before = problem.evaluations
    while k.size:
        j = k + d
        behind = np.clip(k - d, 0, hs.size - 1)  # (only read where ``back`` is known)
        slope = np.where(np.isfinite(back), _angle(psi - back) / (hs[k] - hs[behind]), 0.0)
        pred = psi + slope * (hs[j] - hs[k])
        root, rows = _correct(problem, hs[j], pred, b, ftol)
        keep = np.isfinite(root)
        for i in np.flatnonzero(keep):
            _add(levels, int(j[i]), int(b[i]), float(_angle(root[i])),
                 rows[i, H_ERROR] / problem.L0)
        # a curve goes on until the level before the next scanned one
        keep &= j + d != end
        k, d, b, back, psi, end = j[keep], d[keep], b[keep], psi[keep], root[keep], end[keep]
    return problem.evaluations - before
