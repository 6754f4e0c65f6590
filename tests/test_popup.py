"""Pop-up threats: the flown path is the initial plan until discovery, then the re-plan."""


import numpy as np
import pytest

import tfopt
from tfopt.problem import ShootingProblem
from tfopt.solvers.auto import solve_auto
from tfopt.verify import direct_transcription

from .conftest import PAPER_HILL, scenario
from .helpers import check_honest

GLOBAL_RTOL = 1e-3

POPUP = {**PAPER_HILL, "vehicle": {"speed": 100.0, "eom": "tangent"},
         "wind": {"vortices": [{"x": 500.0, "y": 1000.0, "strength": 20.0, "area": 5e5,
                                "direction": "clockwise"}]},
         # on the initial (southern) path, discovered after 6 s
         "threats": [{"x": 40.0, "y": 1000.0, "height": 300.0, "area": 3e4,
                      "appears_at": 6.0},
                     {"x": 150.0, "y": 500.0, "height": 300.0, "area": 2e4,
                      "appears_at": 11.0}]}


@pytest.fixture(scope="module")
def flown():
    return tfopt.solve(tfopt.scenario_from_dict(POPUP))


def test_initial_plan_ignores_unknown_threats(flown):
    unaware = tfopt.solve(scenario(POPUP, threats=[]))
    first = flown.plans[0]
    assert first.cost == pytest.approx(unaware.cost, rel=1e-12)
    before = flown.trajectory["t"] < 6.0  # the same RK4 steps as the unaware plan
    n = int(before.sum())
    np.testing.assert_allclose(flown.trajectory["x"][:n], unaware.trajectory["x"][:n], atol=1e-9)
    np.testing.assert_allclose(flown.trajectory["y"][:n], unaware.trajectory["y"][:n], atol=1e-9)


def test_each_replan_is_optimal_from_the_state_at_discovery(flown):
    assert flown.success and [p.time_made for p in flown.plans] == [0.0, 6.0, 11.0]
    sc = tfopt.scenario_from_dict(POPUP)
    tr = flown.trajectory
    for plan in flown.plans[1:]:
        tp = plan.time_made
        k = int(np.flatnonzero(tr["t"] == tp)[-1])  # the new plan's first sample
        problem = ShootingProblem.from_scenario(sc, t0=tp, position=(tr["x"][k], tr["y"][k]))
        assert problem.fields.threats.shape[0] == sum(th.appears_at <= tp for th in sc.threats)
        own = solve_auto(problem)
        assert plan.cost == pytest.approx(own.best.cost, rel=1e-9)
        # independently: a direct transcription from the same state, seeded by a straight line
        # and by the re-plan itself, finds nothing cheaper
        for seed in (None, np.column_stack([plan.trajectory["x"], plan.trajectory["y"]])):
            d = direct_transcription(problem, initial_path=seed, nodes=50)
            assert d.cost >= plan.cost * (1 - GLOBAL_RTOL)
        assert d.cost == pytest.approx(plan.cost, rel=GLOBAL_RTOL)


def test_flown_path_is_continuous_with_heading_jumps_only_at_discovery(flown):
    tr = flown.trajectory
    t, x, y, h = tr["t"], tr["x"], tr["y"], tr["heading_deg"]
    same_t = np.flatnonzero(np.diff(t) == 0)
    np.testing.assert_allclose(t[same_t], [6.0, 11.0])
    np.testing.assert_array_equal(x[same_t], x[same_t + 1])  # position continuous
    np.testing.assert_array_equal(y[same_t], y[same_t + 1])
    jumps = np.abs(np.angle(np.exp(1j * np.radians(np.diff(h)))))
    elsewhere = np.delete(jumps, same_t)
    assert jumps[same_t].min() > 10 * elsewhere.max()
    # the flown cost is J of the flown path: the running cost accumulates across plans
    assert flown.cost == pytest.approx(tr["running_cost"][-1])
    assert np.all(np.diff(tr["running_cost"]) >= 0)


def test_flown_path_is_honest(flown):
    check_honest(flown)
