"""The two-leg upper bound of the optimal cost, and the flag it raises on a worse answer."""

import numpy as np
import pytest

import tfopt
from tfopt.problem import ShootingProblem
from tfopt.solvers.auto import solve_auto

from .conftest import PAPER_HILL, scenario

FLAT = {k: v for k, v in PAPER_HILL.items() if k != "terrain"}
MOVING = {**PAPER_HILL, "target": {"x": 900.0, "y": 200.0, "speed": 30.0,
                                   "heading_deg": 180.0}}


@pytest.mark.parametrize("K, base", [(0.0, 0.0), (0.3, 40.0)])
def test_flat_bound_is_the_straight_line(K, base):
    # on flat terrain in still air the waypoint on the line makes the straight path
    p = ShootingProblem.from_scenario(scenario(FLAT, cost={"K": K}, terrain={"base": base}))
    assert p.cost_bound == pytest.approx((1 - K + K * base) * 1600.0 / 100.0, rel=1e-12)


@pytest.mark.parametrize("base", [PAPER_HILL, MOVING])
def test_bound_is_flyable_and_not_below_the_optimum(base):
    sc = scenario(base)
    p = ShootingProblem.from_scenario(sc)
    r = tfopt.solve(sc)
    assert r.success and "WARNING" not in r.message
    # the hill makes the straight line the trap; a two-leg detour is close to the optimum
    assert r.cost <= p.cost_bound < p.direct_cost
    assert p.cost_bound < 1.15 * r.cost
    start, corner, meet = p.bound_path
    np.testing.assert_allclose(start, (p.x0, p.y0))
    # the last corner is on the target's track, reached after the start: an interception
    v = p.target[2:]
    t_meet = (meet - p.target[:2]) @ v / (v @ v) if v.any() else p.t0
    assert t_meet >= p.t0
    np.testing.assert_allclose(meet, p.target_position(t_meet), atol=1e-6)


def test_answer_costlier_than_a_flyable_path_is_flagged():
    p = ShootingProblem.from_scenario(scenario())
    honest = solve_auto(p)
    assert "WARNING" not in honest.message
    p.cost_bound = 0.9 * honest.best.cost  # pretend a flyable path were cheaper
    flagged = solve_auto(p)
    assert flagged.best.cost == pytest.approx(honest.best.cost)
    assert "WARNING" in flagged.message and "not the global optimum" in flagged.message
