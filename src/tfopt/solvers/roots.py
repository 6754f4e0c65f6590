"""Batched root finders: many independent problems advanced together, one batch per step.

Each function here advances every active problem by one iteration per call of the residual
function, so that a call evaluates all of them at once (a batch of extremals shares the
cores). Nothing here knows about extremals: the callers pass the residuals.

* :func:`illinois_batch`: bracketed scalar roots (the Illinois variant of regula falsi).
* :func:`newton_batch`: damped (quasi-)Newton on two unknowns from many starts, a cheap
  pass and a careful one for the starts the cheap pass gives up on.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

NEWTON_ITERATIONS = 40
# the Newton step is halved at most five times in the cheap pass ... and down to this in the
# careful one
CHEAP_DAMPING = 1.0 / 32
CAREFUL_DAMPING = 1e-4
# step lengths tried in one batch by the line search once the full step failed: the
# sequential halving's answer (the longest step that descends) in fewer batches
LINE_SEARCH_TRIALS = 4
MERGE_DISTANCE = 1e-4  # Newton iterates this close (in the scaled unknowns) are merged
MAX_STEP = 0.5  # a Newton step longer than this (scaled unknowns) is shortened to it
DIFFERENCE_STEP = 1e-7  # relative step of the forward-difference Jacobians
# a bracket shrunk to this fraction of its width with |f| at both ends still above this
# fraction of the smaller at the start is a jump (measured on 30 random moving-target cases:
# the roots found had at most 0.3 there, nine in ten jumps more than 0.66)
JUMP_SHRINK = 1e-3
JUMP_KEEP = 0.9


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


class NewtonState(NamedTuple):
    """The iterates of one batched Newton pass, updated in place.

    ``z`` (n, 2) the scaled unknowns, ``r`` (n, 2) the residuals there, ``jac`` (n, 2, 2)
    the Jacobians (NaN until first computed), ``fresh`` whether ``jac[i]`` is a difference
    Jacobian at ``z[i]``, ``alive`` not failed nor merged, ``failed`` given up on, ``group``
    which problems may merge (the same pass of the target)."""

    z: np.ndarray
    r: np.ndarray
    jac: np.ndarray
    fresh: np.ndarray
    alive: np.ndarray
    failed: np.ndarray
    group: np.ndarray


def _differences(residual, st, idx, base=True):
    """Forward-difference Jacobians at z[idx], shape (idx.size, 2, 2), in one batch. With
    ``base`` the residuals at z[idx] are evaluated by ``residual`` too (when it is not the
    function whose residuals ``st.r`` holds)."""
    za = st.z[idx]
    dz = DIFFERENCE_STEP * np.maximum(1.0, np.abs(za))
    points = [za + dz * [1, 0], za + dz * [0, 1]] + ([za] if base else [])
    out = residual(np.concatenate(points), np.tile(idx, len(points)))
    r0 = out[2 * idx.size:] if base else st.r[idx]
    return np.stack([(out[:idx.size] - r0) / dz[:, :1],
                     (out[idx.size:2 * idx.size] - r0) / dz[:, 1:]], axis=2)


def _refresh(jacobian, st, idx):
    if idx.size:
        st.jac[idx], st.fresh[idx] = jacobian(idx), True


def _merge(st, act):
    """Drop the active iterates that reached a live one of the same group listed before
    them (that one's root is theirs); returns the active ones left."""
    live = np.flatnonzero(st.alive)
    gap = np.abs(st.z[act, None, :] - st.z[None, live, :]).max(axis=2)
    same = ((gap < MERGE_DISTANCE) & (st.group[act, None] == st.group[None, live])
            & (live[None, :] < act[:, None])).any(axis=1)
    st.alive[act[same]] = False
    return act[~same]


def _newton_steps(jacobian, st, act, broyden):
    """``(act, steps)``: the Newton steps of the active iterates whose Jacobian is usable,
    shortened to :data:`MAX_STEP`. A singular stale Jacobian is recomputed for the next
    iteration; a singular fresh one fails its iterate."""
    stale = act[np.isnan(st.jac[act, 0, 0])] if broyden else act[~st.fresh[act]]
    _refresh(jacobian, st, stale)
    ja = st.jac[act]
    det = ja[:, 0, 0] * ja[:, 1, 1] - ja[:, 0, 1] * ja[:, 1, 0]
    ok = np.isfinite(det) & (det != 0.0)
    dead = act[~ok & st.fresh[act]]
    st.failed[dead] = True
    st.alive[dead] = False
    _refresh(jacobian, st, act[~ok & ~st.fresh[act]])
    act, ja, det = act[ok], ja[ok], det[ok]
    ra = st.r[act]
    move = -np.column_stack([(ja[:, 1, 1] * ra[:, 0] - ja[:, 0, 1] * ra[:, 1]) / det,
                             (-ja[:, 1, 0] * ra[:, 0] + ja[:, 0, 0] * ra[:, 1]) / det])
    norm = np.linalg.norm(move, axis=1)
    move *= np.minimum(1.0, MAX_STEP / np.maximum(norm, 1e-300))[:, None]
    return act, move


def _accept(st, idx, trial, rt, broyden):
    """Move the iterates ``idx`` to ``trial`` (residuals ``rt``), with Broyden's (good)
    update of their Jacobians from the step when ``broyden``."""
    if broyden:
        dz = trial - st.z[idx]
        corr = rt - st.r[idx] - np.einsum("nij,nj->ni", st.jac[idx], dz)
        st.jac[idx] += corr[:, :, None] * dz[:, None, :] / np.sum(dz * dz, axis=1)[:, None, None]
    st.fresh[idx] = False
    st.z[idx], st.r[idx] = trial, rt


def _line_search(residual, st, act, move, broyden, min_damping):
    """Halve each step until the residual norm decreases (at most down to ``min_damping``):
    the full step first, then :data:`LINE_SEARCH_TRIALS` step lengths per batch; returns the
    iterates that found no descent."""
    lam = np.ones(act.size)
    pending = np.arange(act.size)
    stuck = np.zeros(act.size, bool)
    norm0 = np.linalg.norm(st.r[act], axis=1)
    trials = 1
    while pending.size:
        k = np.repeat(pending, trials)
        scale = lam[k] * 0.5 ** np.tile(np.arange(trials), pending.size)
        tried = scale >= min_damping
        k, scale = k[tried], scale[tried]
        trial = st.z[act[k]] + scale[:, None] * move[k]
        rt = residual(trial, act[k])
        better = np.all(np.isfinite(rt), axis=1) & (np.linalg.norm(rt, axis=1) < norm0[k])
        # the longest descending step of each iterate: the first one in order
        first = np.flatnonzero(better)
        first = first[np.unique(k[first], return_index=True)[1]]
        if first.size:
            _accept(st, act[k[first]], trial[first], rt[first], broyden)
        found = np.zeros(act.size, bool)
        found[k[first]] = True
        lam[pending] *= 0.5 ** trials
        trials = LINE_SEARCH_TRIALS
        left = pending[~found[pending]]
        give_up = left[lam[left] < min_damping]
        stuck[give_up] = True
        pending = left[lam[left] >= min_damping]
    return act[stuck]


def newton_pass(residual, starts, group, tol, broyden, min_damping, jacobian_residual=None):
    """One batched damped (quasi-)Newton iteration from every start.

    ``residual(z, idx)`` gives the residuals (m, 2) of problems ``idx`` at the points ``z``
    (m, 2). Forward-difference Jacobians, kept between differences by Broyden's update when
    ``broyden``; the step is halved (until ``min_damping``) until the residual norm
    decreases, and where no step descends a stale Jacobian is recomputed once before the
    start is given up; converged when the residual norm is below ``tol``. An iterate that
    reaches another start's point (same ``group``) is merged into it. The Jacobians are
    differences of ``jacobian_residual`` when given (a cheaper approximation of
    ``residual``: the residuals at a coarser integration step). Returns ``(z, ok,
    failed)``: the final points, a mask of the converged starts, and of those given up.
    """
    z = np.array(starts, float)
    n = z.shape[0]
    r = residual(z, np.arange(n))
    alive = np.all(np.isfinite(r), axis=1)
    st = NewtonState(z, r, np.full((n, 2, 2), np.nan), np.zeros(n, bool), alive, ~alive,
                     np.asarray(group))
    done = np.zeros(n, bool)

    def jacobian(idx):
        if jacobian_residual is None:
            return _differences(residual, st, idx, base=False)
        return _differences(jacobian_residual, st, idx)

    for _ in range(NEWTON_ITERATIONS):
        done |= st.alive & (np.linalg.norm(st.r, axis=1) < tol)
        act = np.flatnonzero(st.alive & ~done)
        if act.size == 0:
            break
        act, move = _newton_steps(jacobian, st, _merge(st, act), broyden)
        bad = _line_search(residual, st, act, move, broyden, min_damping)
        # no descent: a stale Jacobian is recomputed once, a fresh one means giving up
        dead = bad[st.fresh[bad]]
        st.failed[dead] = True
        st.alive[dead] = False
        _refresh(jacobian, st, bad[~st.fresh[bad]])
    return st.z, st.alive, st.failed


def newton_batch(residual, starts, group, tol, jacobian_residual=None):
    """Damped Newton from many starts: a cheap pass (Broyden updates, few step halvings),
    then a careful pass (a difference Jacobian every iteration, many halvings) for the starts
    the cheap one gave up on (not those merged into another). Each alone lost the optimum of
    one random moving-target case where the residuals change fast (roots next to a fold of
    the extremal field). Returns ``(z, ok)`` as :func:`newton_pass`."""
    z, ok, failed = newton_pass(residual, starts, group, tol, True, CHEAP_DAMPING,
                                jacobian_residual)
    again = np.flatnonzero(failed)
    if again.size:
        def sub(zz, idx):
            return residual(zz, again[idx])

        def sub_jacobian(zz, idx):
            return jacobian_residual(zz, again[idx])

        z2, ok2, _ = newton_pass(sub, starts[again], np.asarray(group)[again], tol, False,
                                 CAREFUL_DAMPING,
                                 None if jacobian_residual is None else sub_jacobian)
        z[again], ok[again] = z2, ok2
    return z, ok
