"""The full-step re-solve of the scan's roots (tfopt.solvers.polish, compiled in
tfopt.core.roots.polished_headings): the bracket search's last try at the reach, the middle
step in between after a coarser DEM scan than the default, and the roots the middle step
leads astray."""

import math

import numpy as np
import pytest

import tfopt
from tfopt import problem as problem_module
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
        rows = polish._rows(problem, a, branch)
        # a slope that makes the first try 0.3 of the reach: doubled, 0.6 and then the
        # reach itself, beyond the root at 0.95 (a second doubling, 1.2, would be cut)
        slope = np.array([-polish.BRACKET_OVERSHOOT * rows[0, polish.MISS] / (0.3 * reach)])
        found.append(polish._solve(problem, a, rows, slope, branch, np.arange(1), tol)[0][0])
    assert found[0] == pytest.approx(best.psi0, abs=1e-9)
    assert np.isnan(found[1])  # a root beyond the reach is not looked for


def _jacksboro():
    return ShootingProblem.from_scenario(tfopt.load_scenario(EXAMPLES / "jacksboro.toml"))


def test_a_coarser_dem_scan_s_roots_are_re_solved_at_the_middle_step_first(monkeypatch):
    assert not _jacksboro().has_middle_step()  # not at the default scan step
    monkeypatch.setattr(problem_module, "COARSE_STEPS_PER_FEATURE", 1)  # a coarser scan
    problem = _jacksboro()
    assert problem.has_middle_step()
    hill = ShootingProblem.from_scenario(tfopt.load_scenario(EXAMPLES / "hill.toml"))
    assert not hill.has_middle_step()  # its scan step is not set by the features
    calls = []
    middle = polish._middle

    def recorded(problem, a, branch):
        out = middle(problem, a, branch)
        calls.append((a.copy(), out.copy(), branch.copy()))
        return out

    monkeypatch.setattr(polish, "_middle", recorded)
    out = solve_auto(problem)
    (scan_roots, mid_roots, branch), = calls
    full = {round(ev.psi0, 4): ev.psi0 for ev in out.candidates}
    # every middle-step root lies nearer its full-step root than the scan's root does
    near = 0
    for s, m in zip(scan_roots, mid_roots):
        f = min(full.values(), key=lambda v: abs(v - m))
        if abs(f - m) < 1e-3:
            near += 1
            assert abs(f - m) < abs(f - s)
    assert near >= 1 and abs(out.best.psi0 - mid_roots).min() < 1e-3
    # and the answer is the one without the middle step
    monkeypatch.setattr(polish, "_middle", middle)
    monkeypatch.setattr(problem_module, "MIDDLE_STEPS_PER_FEATURE", 1)
    direct = _jacksboro()
    assert not direct.has_middle_step()
    assert solve_auto(direct).best.cost == pytest.approx(out.best.cost, rel=1e-9)


def test_a_root_the_middle_step_leads_astray_is_re_solved_from_the_scan_s_root(monkeypatch):
    # random DEM case 100162 of benchmarks.reliability, scanned at one step a feature: the
    # optimum's scan root and another's both reach one full-step root from the middle step
    # (the miss is so steep there, 4e7 m a radian, that the scan step's slope points the
    # secant the wrong way)
    from benchmarks.reliability import random_dem_case, reference_settings

    monkeypatch.setattr(problem_module, "COARSE_STEPS_PER_FEATURE", 1)
    sc = tfopt.scenario_from_dict(random_dem_case(np.random.default_rng(100162)))
    runs = []
    once = polish._polish

    def recorded(problem, a, branch):
        out = once(problem, a, branch)
        runs.append((a.copy(), [ev.cost for ev in out[0]], out[1].copy()))
        return out

    monkeypatch.setattr(polish, "_polish", recorded)
    out = solve_auto(ShootingProblem.from_scenario(sc))
    monkeypatch.undo()
    # the premise: a root of the first run was a duplicate, and the second run found the
    # cheapest root from its scan root
    assert len(runs) == 2 and runs[0][2].size >= 1
    assert min(runs[1][1]) < 0.99 * min(runs[0][1])
    with reference_settings("dem"):
        ref = solve_auto(ShootingProblem.from_scenario(sc))
    assert out.best.cost == pytest.approx(ref.best.cost, rel=1e-6)
    assert math.isfinite(out.best.cost)
