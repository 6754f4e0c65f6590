"""The paper's method: a genetic algorithm, then a conjugate-gradient search (Section II.C).

Chromosomes are nine decimal digits: five encode H0 on the search range of H0, four encode
psi0 on [-180, 180) deg. Ten random chromosomes and twenty mutants of them form a population
of thirty; each is scored by eq. 74,

    C = c1 * dist + c2 * J + c3 * err,

(dist: final distance to the target over the start-target distance; J: the run's cost over
the direct path's cost; err: |H(tf) - H_required| over L at the start), the ten best survive,
for thirty generations. The best chromosome starts a Polak-Ribiere conjugate-gradient search
(:func:`scipy.optimize.minimize`, ``method="CG"``) "to find the actual desired initial
conditions". C itself has a kink at dist = 0 (the root it is after), where a gradient method
stalls, so the search runs on its smooth residual part, c1 dist^2 + c3 err^2 (signed miss and
H error): the GA, which weighs J, has chosen the basin; the gradient search finds its root.
When H is known (fixed target, static threats, so H = 0; the paper notes this case) only the
heading digits matter.

The result is accepted only if it meets the target within :data:`MISS_TOLERANCE` of the
start-target distance: the method minimises a weighted sum, not the terminal conditions.
"""

from __future__ import annotations

import math
import sys

import numpy as np
from scipy.optimize import minimize
from tqdm import tqdm

from tfopt.core.layout import STATUS_SINGULAR, SUMMARY
from tfopt.solvers import SolverOutcome
from tfopt.solvers.levels import hamiltonian_range

POPULATION = 10
MUTANTS = 20
GENERATIONS = 30
H_DIGITS = 5
PSI_DIGITS = 4
# the paper's method accepts a miss of 0.1% of the start-target distance (its own criterion)
MISS_TOLERANCE = 1e-3
HAMILTONIAN_TOLERANCE = 1e-3


def _decode(chromosomes, h_lo, h_hi, h_known):
    h_part = chromosomes[:, :H_DIGITS] @ (10 ** np.arange(H_DIGITS - 1, -1, -1))
    p_part = chromosomes[:, H_DIGITS:] @ (10 ** np.arange(PSI_DIGITS - 1, -1, -1))
    h0 = np.zeros(len(chromosomes)) if h_known else h_lo + (h_hi - h_lo) * h_part / (
        10**H_DIGITS - 1)
    psi0 = -math.pi + 2 * math.pi * p_part / 10**PSI_DIGITS
    return h0, psi0


class _Score:
    """eq. 74 for the problem, on a batch of (H0, psi0)."""

    def __init__(self, problem, c1, c2, c3):
        self.problem = problem
        self.c = (c1, c2, c3)

    def __call__(self, h0, psi0):
        p = self.problem
        out = p.evaluate_batch(h0, psi0, branch=0)  # the first pass, as the paper
        # arrivals report |miss|; runs that never turned back are scored at t_max
        dist = np.abs(out[:, SUMMARY.miss]) / p.distance
        err = np.abs(out[:, SUMMARY.h_error]) / p.L0
        cost = out[:, SUMMARY.J] / p.direct_cost
        c1, c2, c3 = self.c
        score = c1 * dist + c2 * cost + c3 * err
        score[~np.isfinite(score)] = np.inf
        score[out[:, SUMMARY.status] == STATUS_SINGULAR] = np.inf
        return score, out


def solve_paper(problem, rng=None, options=None):
    """Genetic algorithm + conjugate gradients; see the module docstring."""
    rng = np.random.default_rng(0) if rng is None else rng
    c1, c2, c3 = (1.0, 0.1, 1.0) if options is None else (options.c1, options.c2, options.c3)
    score = _Score(problem, c1, c2, c3)
    h_known = problem.hamiltonian_known
    h_lo, h_hi = (0.0, 0.0) if h_known else hamiltonian_range(problem)
    ndig = H_DIGITS + PSI_DIGITS
    parents = rng.integers(0, 10, size=(POPULATION, ndig))
    history = []
    for _ in tqdm(range(GENERATIONS), desc="GA", unit="gen", leave=False,
                  disable=not sys.stderr.isatty()):
        mutants = parents[rng.integers(0, POPULATION, size=MUTANTS)].copy()
        first = H_DIGITS if h_known else 0
        for m in mutants:
            # mutate one to three digits of the parent's copy
            for pos in rng.choice(np.arange(first, ndig), size=rng.integers(1, 4),
                                  replace=False):
                m[pos] = (m[pos] + rng.integers(1, 10)) % 10
        population = np.vstack([parents, mutants])
        s, _ = score(*_decode(population, h_lo, h_hi, h_known))
        order = np.argsort(s, kind="stable")[:POPULATION]
        parents = population[order]
        history.append(float(s[order[0]]))
    h0, psi0 = _decode(parents[:1], h_lo, h_hi, h_known)
    h_scale = max(abs(h_lo), abs(h_hi), problem.L0)

    def objective(z):
        hh = 0.0 if h_known else z[0] * h_scale
        r = problem.residual(hh, z[-1])
        v = c1 * r[0] ** 2 + c3 * r[1] ** 2
        return v if math.isfinite(v) else 1e6

    z0 = np.array([psi0[0]]) if h_known else np.array([h0[0] / h_scale, psi0[0]])
    cg = minimize(objective, z0, method="CG", options={"eps": 1e-9, "gtol": 1e-14})
    h_best = 0.0 if h_known else float(cg.x[0] * h_scale)
    best = problem.evaluate(h_best, math.remainder(float(cg.x[-1]), 2 * math.pi))
    info = {"generations": GENERATIONS, "ga_best_score": history, "cg_iterations": int(cg.nit),
            "cg_message": str(cg.message), "score": float(cg.fun)}
    ok = (best.arrived and abs(best.miss) <= MISS_TOLERANCE * problem.distance
          and abs(best.h_error) <= HAMILTONIAN_TOLERANCE * problem.L0)
    if ok:
        return SolverOutcome(True, "GA + conjugate gradients met the target", best, [best], info)
    why = ("the extremal did not arrive" if not best.arrived else
           f"miss {abs(best.miss):.3g} and H error {abs(best.h_error):.3g} exceed the tolerance")
    return SolverOutcome(False, f"GA + conjugate gradients did not converge: {why}", best,
                         [best], info)
