"""A batched root finder: many independent problems advanced together, one batch per step.

:func:`illinois_batch` advances every active problem by one iteration of the Illinois
variant of regula falsi per call of the function, so that a call evaluates all of them at
once (a batch of extremals shares the cores). Nothing here knows about extremals: the caller
passes the function. It serves the few full-step roots of :mod:`tfopt.solvers.polish`; the
scan's many coarse-step roots and the Newton iterations run compiled
(:mod:`tfopt.core.roots`).
"""

from __future__ import annotations

import math

import numpy as np

from tfopt.core.roots import JUMP_KEEP, JUMP_SHRINK  # the jump test of both


def wrap(psi):
    """Headings (rad) wrapped into [-pi, pi)."""
    return np.remainder(np.asarray(psi) + math.pi, 2 * math.pi) - math.pi


def illinois_batch(fun, a, b, fa, fb, xtol=1e-12, maxiter=60, ftol=0.0, jumps=False):
    """Roots of many bracketed scalar functions at once, by the Illinois method.

    ``fun(idx, x)`` evaluates the functions numbered ``idx`` at ``x`` (arrays). An iterate
    is a root when its bracket is narrower than ``xtol`` (relative) or ``|f| <= ftol``.
    With ``jumps``, a bracket that has shrunk below :data:`JUMP_SHRINK` of its width while
    |f| at both its ends stays above :data:`JUMP_KEEP` of the smaller at the start is a jump
    of the function (no root) and is given up. Returns the roots, NaN where a function
    turned non-finite inside its bracket or jumped.
    """
    a, b, fa, fb = (np.array(v, float) for v in (a, b, fa, fb))
    width0 = np.abs(b - a)
    near0 = np.minimum(np.abs(fa), np.abs(fb))
    ends = np.column_stack([np.abs(fa), np.abs(fb)])  # |f| at the ends, unmodified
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
        a[i], fa[i], ends[i, 0] = c[left & ~bad], fc[left & ~bad], np.abs(fc[left & ~bad])
        fb[i[side[i] == -1]] *= 0.5  # the Illinois modification: the stale end counts less
        side[i] = -1
        j = act[~left & ~bad]
        b[j], fb[j], ends[j, 1] = c[~left & ~bad], fc[~left & ~bad], np.abs(fc[~left & ~bad])
        fa[j[side[j] == 1]] *= 0.5
        side[j] = 1
        if jumps:
            bad |= ((np.abs(b[act] - a[act]) < JUMP_SHRINK * width0[act])
                    & (ends[act].min(axis=1) > JUMP_KEEP * near0[act]))
        act = act[~(fin | bad)]
    if act.size:
        root[act] = (a[act] * fb[act] - b[act] * fa[act]) / (fb[act] - fa[act])
    return root
