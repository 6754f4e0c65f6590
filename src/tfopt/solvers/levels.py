"""The unknown Hamiltonian: the miss = 0 curves psi0(H0) followed across levels of H0.

With a moving target or moving threats H0 is unknown too. The scan of psi0
(:mod:`tfopt.solvers.scan`) runs at levels of H0 (:func:`hamiltonian_grid`); its roots form
curves psi0(H0), along which the transversality error changes sign where an extremal meets
both terminal conditions. Those sign changes start a damped Newton iteration on both unknowns
(:func:`tfopt.core.roots.solve_starts`).
"""

from __future__ import annotations

import math

import numpy as np

from tfopt.core.layout import BRANCHES, SUMMARY_COLUMNS
from tfopt.core.roots import solve_starts
from tfopt.problem import COARSE_STEP, Evaluation
from tfopt.solvers.roots import nearest, wrap
from tfopt.solvers.scan import bracketed_roots, scan
from tfopt.solvers.trace import add_root, trace_curves

MISS = SUMMARY_COLUMNS.index("miss")
H_ERROR = SUMMARY_COLUMNS.index("h_error")
COST = SUMMARY_COLUMNS.index("J")

GRID_HEADINGS = 120
GRID_HAMILTONIANS = 21  # levels of H0 (over hamiltonian_range) the curves are sampled at
# ... of which every LEVEL_STRIDE-th is scanned; the curves are followed to the others (a few
# extremals a curve and level, against hundreds for a scan)
LEVEL_STRIDE = 4
NEWTON_STARTS = 40
FALLBACK_STARTS = 10  # Newton's fallback starts at most (grid_roots, _fallback_starts)
# ... taken from every level root by increasing transversality error instead (a denser,
# costlier search: benchmarks/reliability.py's reference)
FALLBACK_EVERY_ROOT = False
# a Newton start whose extremal (at the scan's step) costs more than the two-leg bound by this
# fraction is not started (grid_roots' cost_limit): its root lies on the same miss = 0 curve
# close by, and the optimum costs no more than the bound
SEED_SLACK = 0.05
LINK_HEADINGS = 8  # roots on adjacent H0 levels this many scan steps apart may be linked
# a level scanned because the curves of its scanned neighbours differ is scanned only within
# this many scan steps of their roots (the curves it must tell apart), unless that covers
# more than WINDOW_COVER of the circle
WINDOW_HEADINGS = 12
WINDOW_COVER = 0.6
WINDOW_HALF = WINDOW_HEADINGS * 2 * math.pi / GRID_HEADINGS  # (rad)
ROOT_TOLERANCE = 1e-10  # on the dimensionless residual
COARSE_ROOT_TOLERANCE = 1e-7  # ... of roots at the scan's step, which are re-solved
# the roots of the scan at each level of H0 are refined until their miss is this small
# (relative to the distance), enough to link the levels and start Newton
LEVEL_MISS = 1e-5
# the transversality scale s of the H0 grid is at least this fraction of L0 (fixed targets)
MIN_GRID_SCALE = 0.05
# the range of H0 is widened by this fraction of its span and this fraction of L (margins
# for n . F differing from V), and ends this fraction below L0 (H < L for a minimum)
RANGE_WIDENING = 0.25
RANGE_PAD = 0.05
LEGENDRE_MARGIN = 1e-3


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
    pad = drift + RANGE_WIDENING * (hi - lo) + RANGE_PAD * L_scale
    return lo - pad, min(hi + pad, problem.L0 * (1.0 - LEGENDRE_MARGIN))


def hamiltonian_grid(problem, n):
    """``n`` values of H0 over :func:`hamiltonian_range`, dense where extremals usually are.

    H0 = s sinh(u) with u uniform: spacing ~ s near H0 = 0, where the transversality
    condition puts H for targets slower than the vehicle, with s the scale of that condition
    (L v_T / (V - v_T)), growing geometrically towards the range's ends, which only strong
    moving threats reach.
    """
    lo, hi = hamiltonian_range(problem)
    vt = math.hypot(*problem.target[2:])
    s = problem.L0 * max(vt / (problem.V - vt), MIN_GRID_SCALE)
    return s * np.sinh(np.linspace(math.asinh(lo / s), math.asinh(hi / s), n)), (lo, hi)


def solve_pairs(problem, starts, h_scale, step=COARSE_STEP, branch=None, tol=ROOT_TOLERANCE,
                careful=None):
    """Damped Newton on the two dimensionless residuals (miss / distance, H error / L0) from
    many ``starts`` (rows (H0, psi0)), in the unknowns z = (H0 / h_scale, psi0), integrating
    at ``step`` (:func:`tfopt.core.roots.solve_starts`, compiled: start after start, the
    threads sharing them). Below the scan's step the Jacobians are differences at the scan's
    step (a small fraction of the cost, and enough for Newton's convergence but where the
    extremal is sensitive: the starts that fail are run again with Jacobians at ``step``).
    Returns an :class:`Evaluation` per start, or None where Newton gave up."""
    starts = np.asarray(starts, float)
    branch = (np.zeros(len(starts), np.int64) if branch is None
              else np.asarray(branch, np.int64))
    z0 = np.column_stack([starts[:, 0] / h_scale, starts[:, 1]])
    steps = problem._stepping(step)
    jac_steps = problem._stepping(COARSE_STEP) if step < COARSE_STEP else steps
    z, ok, rows, n = solve_starts(z0, branch, tol, (h_scale, problem.distance, problem.L0),
                               problem.origin, steps, jac_steps, problem.dynamics,
                               problem.fields, problem.goal, careful)
    problem.evaluations += n
    return [Evaluation.from_summary(zi[0] * h_scale, wrap(zi[1]), row, b) if good else None
            for zi, good, row, b in zip(z, ok, rows, branch)]


def level_roots(problem, hs, windows=None):
    """The roots psi0 of the miss at each level of ``hs``, with their transversality errors:
    ``[{branch: (psi0s, errors / L0)} for each level]``, and the scan's info. ``windows``:
    ``{index into hs: [(lo, hi), ...]}``, the heading intervals a level's scan is limited
    to (:func:`tfopt.solvers.scan.scan`).

    The roots need only be exact enough to link the levels and to place Newton's starts
    (:data:`LEVEL_MISS`): Newton solves them properly."""
    brackets, info = scan(problem, hs, GRID_HEADINGS, windows)
    roots = bracketed_roots(problem, hs, brackets, LEVEL_MISS, jumps=True)  # every level's
    found = {(h, b): ([], []) for h in hs for b in range(BRANCHES)}
    for ev in roots:
        found[ev.h0, ev.branch][0].append(ev.psi0)
        found[ev.h0, ev.branch][1].append(ev.h_error / problem.L0)
    return [{b: tuple(np.array(v) for v in found[h, b]) for b in range(BRANCHES)}
            for h in hs], info


def _scanned_levels(n):
    """Indices of the levels scanned first out of ``n``: every :data:`LEVEL_STRIDE`-th, and
    the last."""
    return sorted(set(range(0, n, LEVEL_STRIDE)) | {n - 1})


def _same_curves(pa, pb, reach):
    """Whether the roots ``pa`` and ``pb`` (headings, rad) of one branch at two levels of H0
    may lie on the same curves: as many at both, each the other's nearest, within
    ``reach``."""
    if pa.size != pb.size:
        return False
    if pa.size == 0:
        return True
    gap = np.abs(wrap(pb[None, :] - pa[:, None]))
    ab, ba = np.argmin(gap, axis=1), np.argmin(gap, axis=0)
    return bool(np.all(ba[ab] == np.arange(pa.size))
                and gap[np.arange(pa.size), ab].max() <= reach)


def _changing(levels, scanned, reach):
    """The levels midway between neighbouring scanned ones whose curves differ (a curve
    appears, vanishes or moves far between them: a scan sees more there than tracing),
    with the heading windows their scans are limited to (:func:`_windows`)."""
    mids = [(a, c) for a, c in zip(scanned, scanned[1:]) if c - a > 1
            and not all(_same_curves(levels[a].get(b, _EMPTY)[0], levels[c].get(b, _EMPTY)[0],
                                     reach) for b in range(BRANCHES))]
    new = [(a + c) // 2 for a, c in mids]
    return new, {j: w for j, (a, c) in zip(new, mids)
                 if (w := _windows(levels, (a, c), WINDOW_HALF))}


def _windows(levels, around, half):
    """Heading intervals within ``half`` (rad) of every root at the levels ``around`` (any
    branch), overlapping ones merged; None when they would cover most of the circle (a
    whole scan is then as cheap)."""
    roots = np.sort(np.concatenate([np.zeros(0)] + [pa for k in around
                                                    for pa, _ in levels[k].values()]))
    if roots.size == 0:
        return None
    spans = []
    for p in roots:
        if spans and p - half <= spans[-1][1]:
            spans[-1][1] = p + half
        else:
            spans.append([p - half, p + half])
    if len(spans) > 1 and spans[-1][1] - 2 * math.pi >= spans[0][0]:  # wraps onto the first
        spans[0][0] = spans.pop()[0] - 2 * math.pi
    covered = sum(hi - lo for lo, hi in spans)
    return None if covered > WINDOW_COVER * 2 * math.pi else [tuple(sp) for sp in spans]


_EMPTY = (np.zeros(0), np.zeros(0))


def _scan_levels(problem, hs, new, levels, info, windows=None):
    """Scan the levels ``new`` (indices into ``hs``; those in ``windows`` only inside its
    heading intervals), adding their roots to ``levels`` and their counts to ``info``."""
    windows = windows or {}
    found, part = level_roots(problem, hs[new],
                              {i: windows[j] for i, j in enumerate(new) if j in windows})
    info["scan_points"] += part["scan_points"]
    for what, n in part["scan_status"].items():
        info["scan_status"][what] = info["scan_status"].get(what, 0) + n
    for j, roots in zip(new, found):
        levels.setdefault(j, {})
        for b, (pa, ea) in roots.items():
            for psi, err in zip(pa, ea):
                add_root(levels, j, b, psi, err)


def _curves(problem, hs):
    """The roots of the miss at every level of ``hs``. Levels are scanned at
    :func:`_scanned_levels`, then midway between two scanned levels whose curves differ
    (:func:`_same_curves`), there only near the two levels' roots (:func:`_windows`), until
    they agree or are neighbours; the curves are followed
    from the scanned levels to the others (:func:`tfopt.solvers.trace.trace_curves`), and
    a level where a curve is lost is scanned too, and followed from, until none is lost.
    Returns ``({index: {branch: (psi0s, errors / L0)}}, info)``."""
    levels, scanned = {}, []
    info = {"scan_points": 0, "scan_status": {}}
    reach = LINK_HEADINGS * 2 * math.pi / GRID_HEADINGS
    new, windows = _scanned_levels(hs.size), {}
    while new:
        while new:
            _scan_levels(problem, hs, new, levels, info, windows)
            scanned = sorted(scanned + new)
            new, windows = _changing(levels, scanned, reach)
        lost = trace_curves(problem, hs, levels, scanned, LEVEL_MISS * problem.distance)
        new = sorted(lost - set(scanned))
        # a curve was lost there: scanned near the roots of the levels beside it
        windows = {j: w for j in new if (w := _windows(
            levels, [k for k in (j - 1, j + 1) if k in levels], WINDOW_HALF))}
    info["scanned_levels"] = len(scanned)
    return {k: {b: levels.get(k, {}).get(b, _EMPTY) for b in range(BRANCHES)}
            for k in range(hs.size)}, info


def _linked(levels, k, b, psi, reach):
    """The index of the root of branch ``b`` at level ``k`` that a root at heading ``psi``
    on a neighbouring level links to (the nearest within ``reach``), or None."""
    if k not in levels:
        return None
    n, gap = nearest(levels[k][b][0], psi)
    return n if gap <= reach else None


def _link_starts(hs, levels, reach):
    """Newton's starts where the transversality error changes sign between two neighbouring
    levels along a curve (roots linked by the nearest heading within ``reach``):
    ``(|error| nearest zero, H0, psi0, branch, ends)``, H0 and psi0 interpolated to the
    zero, ``ends`` the two linked roots ``(|error|, H0, psi0, branch)``."""
    starts = []
    done = sorted(levels)
    for ka, kb in zip(done, done[1:]):
        for b in range(BRANCHES):
            (pa, ea), (pb, eb) = levels[ka][b], levels[kb][b]
            for psi, err in zip(pa, ea):
                n = _linked(levels, kb, b, psi, reach)
                if n is not None and np.sign(err) != np.sign(eb[n]):
                    w = err / (err - eb[n])
                    ends = ((abs(err), hs[ka], psi, b), (abs(eb[n]), hs[kb], pb[n], b))
                    starts.append((min(abs(err), abs(eb[n])), hs[ka] + w * (hs[kb] - hs[ka]),
                                   psi + w * math.remainder(pb[n] - psi, 2 * math.pi), b,
                                   ends))
    return starts


def _fallback_starts(hs, levels, reach, every=False):
    """Newton's starts where a root may hide that no sign change of the transversality error
    along a curve shows: ``(|error|, H0, psi0, branch, ())`` of the level roots (no link's
    ends, unlike :func:`_link_starts`' rows) whose error heads
    for zero without crossing it. A root is linked to the nearest root within ``reach`` on
    each neighbouring level (as :func:`_link_starts` links them); it is a start if it is
    linked on neither side, if it ends its curve (linked on one side only) with its error
    nearer zero than the linked neighbour's, of the same sign (the curve is lost to the
    scans, not the error's trend: the root may lie beyond), or if its error is nearer zero
    than both neighbours', all of one sign (the error may cross zero and back in between).
    A root whose error moves away from zero, or that lies beside a sign change, is none:
    a start there goes the way of the linked starts, at the cost of many extremals (on the
    moving example 310 of Newton's 360). With ``every``, every level root is one."""
    out = []
    for k, roots in levels.items():
        for b, (pa, ea) in roots.items():
            for psi, err in zip(pa, ea):
                near = [levels[j][b][1][n] for j in (k - 1, k + 1)
                        if (n := _linked(levels, j, b, psi, reach)) is not None]
                if every or all(np.sign(e) == np.sign(err) and abs(err) < abs(e)
                                for e in near):
                    out.append((abs(err), hs[k], psi, b, ()))
    return out


def grid_roots(problem, cost_limit=math.inf):
    """All (H0, psi0) roots found by following the miss = 0 curves across levels of H0.

    At every :data:`LEVEL_STRIDE`-th H0 on :func:`hamiltonian_grid` a scan of psi0 brackets
    the headings that meet the target (sign changes of the signed miss, as in the
    one-unknown case). Those roots form curves psi0(H0), followed by continuation to the
    levels in between (:mod:`tfopt.solvers.trace`); along each curve the
    transversality error changes sign where an extremal satisfies both conditions. Roots are
    linked level to level by the nearest heading, every sign change of the error along a link
    starts a damped Newton iteration on both unknowns, and so, with the cheap pass only, do
    the roots whose error heads for zero without a sign change showing
    (:func:`_fallback_starts`) and the two roots of a link whose start Newton gave up; a
    start whose extremal at the scan's step costs more than ``cost_limit`` is not started.
    """
    hs, (lo, hi) = hamiltonian_grid(problem, GRID_HAMILTONIANS)
    h_scale = max(abs(lo), abs(hi), 1e-12)
    reach = LINK_HEADINGS * 2 * math.pi / GRID_HEADINGS
    levels, info = _curves(problem, hs)
    seeds = sorted(_link_starts(hs, levels, reach))[:NEWTON_STARTS]
    # the fallback starts (where the error heads for zero unseen, :func:`_fallback_starts`)
    # get Newton's cheap pass only: on the moving example one of them failed both passes at
    # the cost of 352 extremals; over 400 random moving cases the same J
    fallback = sorted(_fallback_starts(hs, levels, reach, FALLBACK_EVERY_ROOT))
    found, failed, dropped, started = _newton(problem, seeds, fallback[:FALLBACK_STARTS],
                                              h_scale, cost_limit)
    # a linked start that Newton gave up: the two roots of its link start the cheap pass
    # (random moving case 100161: the optimum's linked start failed, the root beside it
    # converged); those that are fallback starts already are not started again
    tried = {s[1:4] for s in fallback[:FALLBACK_STARTS]}
    rescue = sorted({e + ((),) for s in failed for e in s[4] if e[1:4] not in tried})
    if rescue:
        more, _, n_dropped, n_started = _newton(problem, [], rescue, h_scale, cost_limit)
        found += more
        dropped += n_dropped
        started += n_started
    info.update({"hamiltonian_levels": len(levels), "hamiltonian_range": [lo, hi],
                 "newton_starts": started, "newton_starts_too_costly": dropped})
    return found, info


def _newton(problem, linked, fallback, h_scale, cost_limit):
    """Newton from the ``linked`` starts (both passes) and the ``fallback`` ones (the cheap
    pass), rows ``(|error|, H0, psi0, branch, ends)``, but those whose extremal at the scan's
    step costs more than ``cost_limit``: ``(roots found, linked starts Newton gave up,
    starts dropped, starts made)``."""
    seeds = linked + fallback
    careful = np.arange(len(seeds)) < len(linked)
    dropped = 0
    if seeds and math.isfinite(cost_limit):
        rows = problem.evaluate_batch(np.array([s[1] for s in seeds]),
                                      np.array([s[2] for s in seeds]), step=COARSE_STEP,
                                      branch=np.array([s[3] for s in seeds], np.int64))
        # a start whose extremal does not arrive on its pass is kept, also one the cost cut
        # stopped (its own cost is then unknown)
        keep = ~(rows[:, COST] > cost_limit)
        dropped = int(np.sum(~keep))
        seeds = [s for s, k in zip(seeds, keep) if k]
        careful = careful[keep]
    if not seeds:
        return [], [], dropped, 0
    evs = solve_pairs(problem, np.array([s[1:3] for s in seeds], float), h_scale,
                      branch=np.array([s[3] for s in seeds], np.int64),
                      tol=COARSE_ROOT_TOLERANCE, careful=careful)
    failed = [s for s, ev, c in zip(seeds, evs, careful) if c and ev is None]
    return [ev for ev in evs if ev is not None], failed, dropped, len(seeds)
