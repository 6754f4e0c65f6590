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
terminal conditions (a sign change across a jump of the miss is rejected). Where the
narrowest field feature (two cells of a DEM, a small hill or threat) sets that step, it is
two RK4 steps a feature. Every root that
may be the cheapest (its scan-step cost within :data:`COARSE_COST_ERROR` of the cheapest
re-solved one's) is then re-solved at the full step, and the cheapest is the answer; the
outcome's ``candidates`` are the re-solved extremals, by increasing cost (``info`` counts
the roots not re-solved, ``extremals_not_resolved``).

The parts, one job a module: :mod:`tfopt.solvers.roots` (heading wraps and nearest-root
searches; the root finders themselves are compiled, :mod:`tfopt.core.roots`),
:mod:`tfopt.solvers.scan` (the scan of psi0 and its refinement), :mod:`tfopt.solvers.levels`
(the levels of H0 and the curves across them), :mod:`tfopt.solvers.polish` (the full-step
re-solve); this module puts them together.
"""

from __future__ import annotations

import numpy as np

from tfopt.core.layout import ROW
from tfopt.solvers import SolverOutcome, converged, levels
from tfopt.solvers.corridor import (
    CHECK_SLACK,
    is_checked_route,
    is_long_route,
    is_static,
    solve_long,
)
from tfopt.solvers.fallback import fall_back
from tfopt.solvers.levels import grid_roots, solve_pairs
from tfopt.solvers.polish import polish_headings
from tfopt.solvers.scan import bracketed_roots, scan

# the scan of psi0 when H0 = 0 is known: 1 deg steps. At 180 (2 deg) 5 of 800 random
# fixed-target cases (benchmarks/reliability.py, seeds 1-4) missed a narrow basin that
# the 1440-heading reference finds; at 360 none did, for about 25 % more scan time
HEADING_SAMPLES = 360
DISTINCT_TOLERANCE = 1e-6  # roots closer than this (rad, and relative in H0) are one
# extremals are cut once they must cost more than the two-leg bound by this fraction: the
# optimum costs at most the bound at the full step, its cost at the scan's coarser step a
# little more (by at most 4.2e-3 relative over the 1468 roots of the reliability sample's
# 400 cases), and its neighbours in the scan, which must arrive for its root to be
# bracketed, more again (at 0.05, 4 of the 200 fixed-target cases found no root under the
# cut and were searched again without it; at 0.1, 1; at 0.2, none, for 9 % more extremals
# on the moving-target cases than at 0.05; 0.1 costs 4 % more)
CUT_SLACK = 0.1
# the full-step and the scan-step costs of one extremal differ by at most this fraction (the
# largest difference over the 1468 roots of the reliability sample's 400 cases: 4.2e-3)
COARSE_COST_ERROR = 0.02


def _heading_roots(problem):
    """All psi0 that meet a fixed target with H = 0 (one unknown), at the scan's step."""
    brackets, info = scan(problem, np.zeros(1), HEADING_SAMPLES)
    return bracketed_roots(problem, np.zeros(1), brackets), info


def _distinct(evs, tol=DISTINCT_TOLERANCE):
    """The evaluations ``evs`` by increasing cost, without repeats of one extremal."""
    out = []
    for ev in sorted(evs, key=lambda e: e.cost):
        if all(abs(ev.psi0 - o.psi0) > tol or abs(ev.h0 - o.h0) > tol * (1 + abs(o.h0))
               or ev.branch != o.branch for o in out):
            out.append(ev)
    return out


def _resolved(problem, scan_roots):
    """The scan's roots ``scan_roots`` re-solved at the full step (those that converge)."""
    if problem.hamiltonian_known:
        return polish_headings(problem, scan_roots)
    h_scale = max(abs(c.h0) for c in scan_roots) + problem.L0
    starts = np.array([(ev.h0, ev.psi0) for ev in scan_roots])
    return [ev for ev in solve_pairs(problem, starts, h_scale, step=1,
                                     branch=[ev.branch for ev in scan_roots])
            if ev is not None and converged(problem, ev)]


def _full_step(problem, scan_roots):
    """The scan's roots that may be the cheapest, re-solved at the full step (the coarser
    step ranks sensitive extremals poorly): ``(re-solved by increasing cost, the scan's
    roots not re-solved)``.

    The costs at the two steps differ by at most :data:`COARSE_COST_ERROR` (relative), so
    a root whose scan cost exceeds the cheapest re-solved one's by more cannot be the
    cheapest. Roots are re-solved by increasing scan cost, in batches: those that may beat
    the cheapest scan root, then any that may still beat the cheapest re-solved one."""
    todo = sorted(scan_roots, key=lambda ev: ev.cost)
    full = []
    while todo:
        reach = (min(ev.cost for ev in full) * (1.0 + COARSE_COST_ERROR) if full
                 else todo[0].cost * (1.0 + COARSE_COST_ERROR) ** 2)
        n = sum(ev.cost <= reach for ev in todo)
        if n == 0:
            break
        full += _resolved(problem, todo[:n])
        todo = todo[n:]
    return _distinct(full), todo


def _outcome(problem, full, info):
    """The cheapest full-step extremal, warned about when a two-leg path beats it."""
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


def _solve(problem, seed_limit=np.inf):
    """Scan, refine and re-solve (see the module docstring): the outcome. Newton starts
    costing more than ``seed_limit`` are not started (:func:`grid_roots`)."""
    if problem.hamiltonian_known:
        roots, info = _heading_roots(problem)
    else:
        roots, info = grid_roots(problem, seed_limit)
    found = _distinct([ev for ev in roots if converged(problem, ev)])
    info["extremals_found"] = len(found)
    if not found:
        seen = "; ".join(f"{n} {what}" for what, n in info["scan_status"].items())
        return SolverOutcome(False, "no extremal meeting the target was found by the global "
                             f"scan (of its trajectories: {seen})", None, [], info)
    full, rest = _full_step(problem, found)
    info["extremals_confirmed"] = len(full)
    info["extremals_not_resolved"] = len(rest)  # (costlier at the scan's step)
    if not full:
        return SolverOutcome(False, "the extremals found by the scan did not converge at the "
                             "full integration step", None, found, info)
    return _outcome(problem, full, info)


def solve_auto(problem, rng=None, options=None):
    """Global scan + refinement; see the module docstring. A static route longer than
    :data:`tfopt.solvers.corridor.LONG_ROUTE_FEATURES` feature lengths goes to
    :func:`tfopt.solvers.corridor.solve_long` instead (the corridor search, or the search in
    time for a moving target or moving threats).

    Extremals are followed only while they may cost less than the two-leg bound
    (:attr:`tfopt.problem.ShootingProblem.cost_bound`) plus :data:`CUT_SLACK`: the optimum
    costs no more than the bound. If that finds no extremal, or none the bound does not beat
    (:meth:`~tfopt.problem.ShootingProblem.beaten_by_bound`), the search is run again
    without the cut, so that the costlier extremals the fallback is measured against are
    the same as without it.

    When a flyable two-leg path is cheaper than every extremal found, the method falls back
    (:func:`tfopt.solvers.fallback.fall_back`): to the lattice-seeded extremal of
    :func:`~tfopt.solvers.corridor.solve_long`, else to a direct transcription started from
    that path, flown; the outcome's ``trajectory`` is then
    that path (``direct`` says whether it is a direct transcription's) and its message says
    so.
    """
    outcome = global_search(problem, rng, options)
    fall_back(problem, outcome)
    return outcome


def global_search(problem, rng, options):
    """The scan (or, for a long route, the lattice search), before the fallback; on a route
    of :func:`~tfopt.solvers.corridor.is_checked_route` the scan's answer is checked against
    the lattice, and the lattice-seeded extremal replaces it where a lattice path costs less
    than :data:`~tfopt.solvers.corridor.CHECK_SLACK` above it and the extremal refined from
    it costs less than the scan's. A long route whose search in time finds no
    extremal (a target that leaves the lattice's region, say) gets the scan, its lattice
    search recorded in ``info["lattice_check"]``."""
    lattice = None
    if is_long_route(problem):
        out = solve_long(problem, rng, options)
        if out.trajectory is not None or is_static(problem):
            return out
        lattice = out.info  # the search in time found no extremal: the scan, as before it
    with problem.cost_limit(problem.cost_bound * (1.0 + CUT_SLACK)) as tighter:
        out = _solve(problem, problem.cost_bound * (1.0 + levels.SEED_SLACK) if tighter
                     else np.inf)
    if tighter and (out.best is None or problem.beaten_by_bound(out.best.cost)):
        first = out.info
        out = _solve(problem)
        out.info["cut_search"] = first
    if lattice is not None:
        out.info["lattice_check"] = lattice
    elif is_checked_route(problem):
        out = _checked(problem, out, rng, options)
    return out


def _checked(problem, out, rng, options):
    """The scan's outcome ``out``, or the lattice-seeded extremal where it is cheaper (see
    :func:`global_search`)."""
    cost = out.best.cost if out.best is not None else np.inf
    alt = solve_long(problem, rng, options, below=cost * (1.0 + CHECK_SLACK))
    if alt.trajectory is not None and alt.trajectory[-1, ROW.J] < cost:
        alt.message += ("; " + (f"the scan's cheapest extremal costs {cost:.6g}"
                                if np.isfinite(cost) else "the scan found no extremal"))
        alt.info["scan"] = out.info
        return alt
    out.info["lattice_check"] = alt.info
    return out
