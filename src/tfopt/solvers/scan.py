"""The global scan of psi0: every heading of the circle, refined where roots may hide.

At each level of H0 the signed miss of every pass of the target (a branch) is sampled over
the whole circle of initial headings, at the coarse integration step; the samples are
refined where :func:`dips` suspects roots that no sign change shows (a pair of nearby
roots, a fold, an edge of the arriving headings), and every sign change between consecutive
arrivals is a :class:`Brackets` entry, which :func:`bracketed_roots` refines (Illinois).
A sign change across a jump of the miss (a pass that appears or vanishes) is no root: it is
rejected because its miss does not vanish.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from tfopt.core.jit import kernel
from tfopt.core.layout import BRANCHES, STATUS_ARRIVED, STATUS_MESSAGES, SUMMARY_COLUMNS
from tfopt.core.roots import bracketed_headings
from tfopt.problem import COARSE_STEP, Evaluation
from tfopt.solvers import MISS_TOLERANCE
from tfopt.solvers.roots import wrap

# the columns of a batch summary this module reads
STATUS = SUMMARY_COLUMNS.index("status")
MISS = SUMMARY_COLUMNS.index("miss")

SCAN_ROUNDS = 5  # refinements of the scans where roots may hide
JUMP_RATIO = 2.0  # an interval whose change of the miss exceeds a neighbour's this much
STEEP_CHANGE = 0.05  # ... and this fraction of the start-target distance is refined
NEAR_ZERO = 0.05  # a sample beside a sign change this much nearer zero than its other side
DEEP_DIP = 0.25  # a local minimum of |miss| this much below both neighbours is refined
# a sign change over which the miss changes by more than this fraction of the distance is
# refined: the miss is not resolved there (where extremals thread through rough terrain it
# changes sign every tenth of a degree), and such an interval may hide three roots
UNRESOLVED_CHANGE = 0.1
# a run of arriving headings narrower than this (rad) between headings that do not arrive is
# refined throughout: extremals that thread a gap in the terrain arrive only there, and their
# miss can change sign every tenth of a degree (random Jacksboro case 300036: the optimum in
# a 1 deg island; at 1.2 deg 2 % more extremals over 600 DEM cases, at 2 deg 6 %)
ISLAND_WIDTH = math.radians(1.2)
# roots at the scan's step are re-solved at the full step: they need be only this exact (rad)
COARSE_XTOL = 1e-9
COARSE_MISS = 1e-9  # ... or to this miss, relative to the distance
# ... in at most this many Illinois iterations: a smooth root takes about ten, a sign change
# across a jump of the miss (no root) as many as the cap allows
COARSE_ITERATIONS = 20


def status_counts(status) -> dict:
    """``{status message: how many}`` of an array of status codes."""
    return {STATUS_MESSAGES[int(k)]: int(n) for k, n in zip(*np.unique(status, return_counts=True))}


class Brackets(NamedTuple):
    """Heading intervals [lo, hi] over which the signed miss of pass ``branch`` changes sign
    at level ``level`` of H0, with the misses ``mlo``, ``mhi`` at their ends."""

    level: np.ndarray
    branch: np.ndarray
    lo: np.ndarray
    hi: np.ndarray
    mlo: np.ndarray
    mhi: np.ndarray


def bracketed_roots(problem, hs, br, miss_tolerance=MISS_TOLERANCE, jumps=False):
    """Refine the :class:`Brackets` ``br`` (at the H0 levels ``hs``) at the scan's step.

    Returns the evaluations at the roots that truly meet the target (a sign change across a
    jump of the miss, where a pass appears or vanishes, is not a root). With a
    ``miss_tolerance`` (relative to the distance) looser than the default, the refinement
    stops once the miss is that small and accepts such roots. With ``jumps`` a bracket that
    closes on a jump of the miss is given up early (:func:`tfopt.core.roots.illinois`).
    """
    if br.lo.size == 0:
        return []
    h0 = hs[br.level]
    ftol = max(COARSE_MISS, miss_tolerance) * problem.distance
    roots, rows, n = bracketed_headings(h0, br.lo, br.hi, br.mlo, br.mhi, br.branch, COARSE_XTOL,
                                     ftol, COARSE_ITERATIONS, jumps, problem.origin,
                                     problem._stepping(COARSE_STEP), problem.dynamics,
                                     problem.fields, problem.goal)
    problem.evaluations += n
    good = np.flatnonzero(np.isfinite(roots))
    psi = wrap(roots[good])
    return [Evaluation.from_summary(h0[i], p, rows[i], br.branch[i])
            for i, p in zip(good, psi)
            if rows[i, STATUS] == STATUS_ARRIVED
            and abs(rows[i, MISS]) <= max(MISS_TOLERANCE, miss_tolerance) * problem.distance]


@kernel(inline="always")
def _sign(v):
    return (v > 0.0) - (v < 0.0)


@kernel(inline="always")
def _nan_inf(v):
    """NaN as +inf (a neighbouring change that is unknown does not count)."""
    return v if math.isfinite(v) else math.inf


def dips(psi, m):
    """Intervals that may hide a pair of roots of the miss: a mask over the intervals
    [psi[i], psi[i + 1]] (the last one wraps round to psi[0] + 2 pi).

    ``m`` has one column per branch; an interval is flagged if any branch flags it. A pair
    of nearby roots shows in the samples as a local minimum of |m| without a sign change.
    Such a minimum is suspect if the parabola through it and its neighbours crosses zero, or
    if it is much deeper than its neighbours; both intervals beside it are flagged. So is an
    interval over which m changes far more than over a neighbour: a fold of the extremal
    field, or a jump of the arrival from one pass of the target to another, which can both
    hide roots; an interval from an arrival to a non-arrival (a root can sit right at the
    edge of the headings that arrive); an interval whose ends have one sign, one of them
    far nearer zero and beside a sign change (the miss may cross zero and come back, close
    to a fold, before the sign change that was seen); and a sign change over which the miss
    changes by more than :data:`UNRESOLVED_CHANGE` (of the distance): the samples do not
    resolve the miss there, and the interval may hold three roots instead of one. Every
    interval of a run of arrivals narrower than :data:`ISLAND_WIDTH` between two
    non-arrivals is flagged too (:func:`_islands`).
    """
    psi = np.ascontiguousarray(psi, float)
    return _flags(psi[None], np.ascontiguousarray(m, float)[None],
                  np.array([psi.size], np.int64), np.ones(1, np.bool_))[0, :psi.size]


@kernel(inline="always")
def _islands(psi, m, n, closed, flag):
    """Flag every interval of each run of arrivals (finite ``m``) narrower than
    :data:`ISLAND_WIDTH` between two headings that do not arrive (row of n headings)."""
    start = -1  # the last heading that did not arrive
    first = -1
    for i in range(n):
        if not math.isfinite(m[i]):
            if first < 0:
                first = i
            if start >= 0 and i - start > 1 and psi[i] - psi[start] < ISLAND_WIDTH:
                for j in range(start, i):
                    flag[j] = True
            start = i
    if closed and first >= 0 and start >= 0 and (first + n) - start > 1:
        # the run wrapping round from the last non-arrival to the first
        if psi[first] + 2 * math.pi - psi[start] < ISLAND_WIDTH:
            for j in range(start, n):
                flag[j] = True
            for j in range(first):
                flag[j] = True


@kernel()
def _flags(psi, m, count, closed):
    """:func:`dips` of every row ``psi[k, :count[k]]``, ``m[k, :count[k]]``: a mask of
    shape ``psi.shape``; an open row (not ``closed``: a window of the circle) has no
    interval from its last heading back to its first."""
    flags = np.zeros(psi.shape, np.bool_)
    for k in range(psi.shape[0]):
        n = count[k]
        if n < 3:
            continue
        flag = flags[k]
        for b in range(m.shape[2]):
            _islands(psi[k], m[k, :, b], n, closed[k], flag)
            for i in range(n):
                il = (i - 1) % n
                ir = (i + 1) % n
                xl = psi[k, il] - (2 * math.pi if i == 0 else 0.0)
                xr = psi[k, ir] + (2 * math.pi if i == n - 1 else 0.0)
                ml, mi, mr, mrr = m[k, il, b], m[k, i, b], m[k, ir, b], m[k, (i + 2) % n, b]
                if math.isfinite(mi) != math.isfinite(mr):
                    flag[i] = True  # the edge of the headings that arrive
                # change over the interval to the right of sample i against its neighbours'
                d = abs(mr - mi)
                near = min(_nan_inf(abs(mi - ml)), _nan_inf(abs(mrr - mr)))
                if math.isfinite(d) and d > STEEP_CHANGE and math.isfinite(near) \
                        and d > JUMP_RATIO * near:
                    flag[i] = True
                if d > UNRESOLVED_CHANGE and _sign(mi) != _sign(mr):
                    flag[i] = True
                if not (math.isfinite(ml) and math.isfinite(mi) and math.isfinite(mr)):
                    continue
                sm = _sign(mi)
                # a sample next to a sign change, far closer to zero than its neighbour on
                # the other side: the miss may dip across zero and back between the two
                if _sign(ml) == sm and _sign(mr) != sm and abs(mi) < NEAR_ZERO * abs(ml):
                    flag[il] = True
                if _sign(mr) == sm and _sign(ml) != sm and abs(mi) < NEAR_ZERO * abs(mr):
                    flag[i] = True
                if not (_sign(ml) == sm and _sign(mr) == sm and abs(mi) < abs(ml)
                        and abs(mi) < abs(mr)):
                    continue
                deep = abs(mi) < DEEP_DIP * min(abs(ml), abs(mr))
                # vertex value of the parabola through the three samples (divided
                # differences)
                d1 = (mi - ml) / (psi[k, i] - xl)
                d2 = ((mr - mi) / (xr - psi[k, i]) - d1) / (xr - xl)
                crosses = False
                if d2 != 0.0:
                    xv = 0.5 * (xl + psi[k, i]) - d1 / (2 * d2)
                    vertex = ml + d1 * (xv - xl) + d2 * (xv - xl) * (xv - psi[k, i])
                    crosses = _sign(vertex) != sm and xl < xv < xr
                if deep or crosses:
                    flag[i] = True
                    flag[il] = True
        if not closed[k]:
            flag[n - 1] = False  # no interval from a window's end back to its start
    return flags


@kernel()
def _midpoints(psi, count, closed, flags):
    """The midpoints of every interval ``flags`` marks (:func:`_flags`), in every row:
    ``(rows, headings)``. Row k's headings are ``psi[k, :count[k]]`` (increasing); a
    ``closed`` row is the whole circle (its last interval wraps round to the first
    heading), an open one a window of it."""
    total = int(flags.sum())
    lev = np.empty(total, np.int64)
    mid = np.empty(total)
    j = 0
    for k in range(psi.shape[0]):
        c = count[k]
        for i in range(c):
            if flags[k, i]:
                right = psi[k, i + 1] if i + 1 < c else psi[k, 0] + 2 * math.pi
                lev[j] = k
                mid[j] = 0.5 * (psi[k, i] + right)
                if closed[k]:
                    mid[j] = (mid[j] + math.pi) % (2 * math.pi) - math.pi
                j += 1
    return lev, mid


@kernel()
def _merge(psi, m, count, lev, mid, new_m):
    """Insert the headings ``mid`` (in rows ``lev``, misses ``new_m``) into the rows'
    sorted arrays, in place. (Plain loops: numba compiles argsort and fancy indexing
    slowly, and the new headings of a row are few.)"""
    for k in range(psi.shape[0]):
        for j in range(lev.size):
            if lev[j] != k:
                continue
            # insertion into the sorted row: shift the larger headings up by one
            i = count[k]
            while i > 0 and psi[k, i - 1] > mid[j]:
                psi[k, i] = psi[k, i - 1]
                for b in range(m.shape[2]):
                    m[k, i, b] = m[k, i - 1, b]
                i -= 1
            psi[k, i] = mid[j]
            for b in range(m.shape[2]):
                m[k, i, b] = new_m[j, b]
            count[k] += 1


@kernel()
def _sign_change_table(psi, m, count, closed):
    """Rows ``(row, branch, lo, hi, m(lo), m(hi))`` of every sign change of every branch in
    every row, between consecutive arrivals (in a closed row the last pair wraps round)."""
    out = np.empty((0, 6))
    for sweep in range(2):  # count, then fill
        n = 0
        for k in range(psi.shape[0]):
            c = count[k]
            for b in range(m.shape[2]):
                idx = np.flatnonzero(np.isfinite(m[k, :c, b]))
                last = idx.size if closed[k] else idx.size - 1
                if idx.size < 2:
                    continue
                for j in range(last):
                    i0, i1 = idx[j], idx[(j + 1) % idx.size]
                    if _sign(m[k, i0, b]) != _sign(m[k, i1, b]):
                        if sweep == 1:
                            out[n, 0] = k
                            out[n, 1] = b
                            out[n, 2] = psi[k, i0]
                            out[n, 3] = psi[k, i1] + (2 * math.pi if j + 1 == idx.size else 0.0)
                            out[n, 4] = m[k, i0, b]
                            out[n, 5] = m[k, i1, b]
                        n += 1
        if sweep == 0:
            out = np.empty((n, 6))
    return out


def window_headings(n, lo, hi):
    """The headings of the uniform n-heading circle that lie in [lo, hi] (rad, not wrapped:
    a window may reach past +-pi), increasing."""
    h = 2 * math.pi / n
    k = np.arange(math.ceil((lo + math.pi) / h), math.floor((hi + math.pi) / h) + 1)
    return -math.pi + k * h


def scan(problem, hs, n, windows=None):
    """Scan psi0 at every H0 in ``hs``, every pass of the target a branch of its own.

    The scan starts uniform (``n`` headings over the circle, or, for a level ``k`` in
    ``windows``, those of them inside the intervals ``windows[k]``, a list of (lo, hi)) and
    is refined where :func:`dips` suspects hidden roots, :data:`SCAN_ROUNDS` times, each
    time halving the suspect intervals (one batch of extremals a round, over all levels).
    Returns the :class:`Brackets` of the miss's roots and scan info.
    """
    windows = windows or {}
    # rows: a whole level (closed) or one window of one (open)
    starts, row_level, closed = [], [], []
    for k in range(hs.size):
        for lo, hi in windows.get(k, [(None, None)]):
            starts.append(np.linspace(-math.pi, math.pi, n, endpoint=False) if lo is None
                          else window_headings(n, lo, hi))
            row_level.append(k)
            closed.append(lo is None)
    row_level, closed = np.array(row_level, np.int64), np.array(closed)
    sizes = np.array([len(p) for p in starts], np.int64)
    out = problem.evaluate_batch(np.repeat(hs[row_level], sizes), np.concatenate(starts),
                                 step=COARSE_STEP)
    statuses = [out[:, 0, STATUS]]
    # per row: headings (sorted) and the miss of each branch there, room for every round
    cap = int(sizes.max()) << SCAN_ROUNDS
    psi = np.empty((row_level.size, cap))
    m = np.empty((row_level.size, cap, BRANCHES))
    first = np.concatenate([[0], np.cumsum(sizes)])
    for r in range(row_level.size):
        psi[r, :sizes[r]] = starts[r]
        m[r, :sizes[r]] = out[first[r]:first[r + 1], :, MISS] / problem.distance
    count = sizes.copy()
    for _ in range(SCAN_ROUNDS):
        rows, mid = _midpoints(psi, count, closed, _flags(psi, m, count, closed))
        if rows.size == 0:
            break
        o = problem.evaluate_batch(hs[row_level[rows]], mid, step=COARSE_STEP)
        statuses.append(o[:, 0, STATUS])
        _merge(psi, m, count, rows, mid, np.ascontiguousarray(o[:, :, MISS] / problem.distance))
    info = {"scan_points": int(sum(len(st) for st in statuses)),
            "scan_status": status_counts(np.concatenate(statuses))}
    t = _sign_change_table(psi, m, count, closed)
    return Brackets(row_level[t[:, 0].astype(int)], t[:, 1].astype(np.int64), t[:, 2],
                    t[:, 3], t[:, 4] * problem.distance, t[:, 5] * problem.distance), info
