"""The full-step re-solve of the scan's roots (tfopt.solvers.polish, compiled in
tfopt.core.roots.polished_headings): the bracket search's last try at the reach."""

import numpy as np
import pytest

import tfopt
from tfopt.problem import ShootingProblem
from tfopt.solvers import polish
from tfopt.solvers.auto import solve_auto

from .helpers import EXAMPLES


def test_the_bracket_search_tries_the_reach_itself_before_giving_up(monkeypatch):
    problem = ShootingProblem.from_scenario(tfopt.load_scenario(EXAMPLES / "hill.toml"))
    best = solve_auto(problem).best
    reach = polish.POLISH_REACH
    tol = polish.POLISH_MISS * problem.distance
    branch = np.zeros(1, np.int64)
    monkeypatch.setattr(polish, "SECANT_REACH", 0.0)  # no secant step: the bracket search
    found = []
    for offset in (0.95, 1.05):  # the full-step root this far (of the reach) from the start
        a = np.array([best.psi0 - offset * reach])
        rows = problem.evaluate_batch(0.0, a, 1, branch)
        # a slope that makes the first try 0.3 of the reach: doubled, 0.6 and then the
        # reach itself, beyond the root at 0.95 (a second doubling, 1.2, would be cut)
        slope = np.array([-polish.BRACKET_OVERSHOOT * rows[0, polish.MISS] / (0.3 * reach)])
        found.append(polish._solve(problem, a, rows, slope, branch, np.arange(1), tol)[0][0])
    assert found[0] == pytest.approx(best.psi0, abs=1e-9)
    assert np.isnan(found[1])  # a root beyond the reach is not looked for
