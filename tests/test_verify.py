"""Independent verification of the indirect solver: grid search and direct transcription."""

from __future__ import annotations

import math

import numpy as np
import pytest

from tfopt.core.fields import terrain
from tfopt.problem import ShootingProblem
from tfopt.scenario import scenario_from_dict
from tfopt.solvers.auto import solve_auto
from tfopt.verify import direct_refine, direct_transcription, grid_search
from tfopt.verify.grid import stencil

# the grid's discretisation error: its cost is that of a flyable path, so it may exceed the
# optimum by up to this much (relative) and undercut it only by the quadrature error
GRID_TOLERANCE = 1e-2
GRID_UNDERCUT = 1e-4
# direct transcription against an exact answer, and against the indirect cost
DIRECT_EXACT_TOLERANCE = 1e-6
DIRECT_VS_INDIRECT = 1e-3
# change of the direct cost between successive meshes on a smooth problem
MESH_CONVERGENCE = 1e-4
MESHES = (40, 80, 160)
HILL = {"x": 500.0, "y": 1000.0, "height": 300.0, "area": 1e5}
# the indirect costs of the hill case: tfopt auto at commit 304c491 (21.642518 and 21.645666),
# each agreeing with the direct transcription within DIRECT_VS_INDIRECT
# (test_hill_direct_agrees_with_indirect); held to a tighter tolerance to catch drift
HILL_COST = {"simplified": 21.6425, "tangent": 21.6457}
HILL_COST_ABS = 1e-4


def problem_of(**data):
    base = {"units": "ft", "vehicle": {"speed": 100.0, "eom": "simplified"},
            "cost": {"K": 0.01}, "start": {"x": 500.0, "y": 1800.0},
            "target": {"x": 500.0, "y": 200.0}}
    base.update(data)
    return ShootingProblem.from_scenario(scenario_from_dict(base))


def hill_problem(eom, **extra):
    return problem_of(vehicle={"speed": 100.0, "eom": eom}, terrain={"hills": [HILL]},
                      **extra)


def relative(a, b):
    return (a - b) / abs(b)


# -- the stencil ------------------------------------------------------------------------------
@pytest.mark.parametrize("radius, count", [(1, 8), (2, 16), (3, 32), (4, 48)])
def test_stencil_directions(radius, count):
    offs = stencil(radius)
    assert offs.shape == (count, 2)
    assert len({math.atan2(j, i) for i, j in offs}) == count  # no two collinear


# -- (a) flat terrain, no wind: the straight line ----------------------------------------------
@pytest.mark.parametrize("eom", ["simplified", "tangent"])
def test_flat_terrain_straight_line(eom):
    K, base = 0.3, 150.0
    p = problem_of(vehicle={"speed": 100.0, "eom": eom}, cost={"K": K},
                   start={"x": 0.0, "y": 0.0}, target={"x": 2300.0, "y": 1300.0},
                   terrain={"base": base})
    exact = math.hypot(2300.0, 1300.0) / 100.0 * (1.0 - K + K * base)
    grid = grid_search(p, cells=120)
    assert -1e-12 <= relative(grid.cost, exact) <= min(GRID_TOLERANCE, grid.direction_error)
    direct = direct_transcription(p, grid.path, nodes=30)
    assert direct.success, direct.message
    assert abs(relative(direct.cost, exact)) <= DIRECT_EXACT_TOLERANCE
    assert abs(relative(direct.final_time, exact / (1.0 - K + K * base))) \
        <= DIRECT_EXACT_TOLERANCE
    assert np.allclose(direct.psi, math.atan2(1300.0, 2300.0), atol=1e-6)


def test_grid_refuses_time_dependent_problems():
    with pytest.raises(ValueError, match="fixed target"):
        grid_search(problem_of(target={"x": 500.0, "y": 200.0, "speed": 10.0}))
    moving = {"x": 0.0, "y": 1000.0, "height": 10.0, "area": 1e4, "speed": 5.0}
    with pytest.raises(ValueError, match="static threats"):
        grid_search(problem_of(threats=[moving]))


# -- (b) a single hill between start and target -----------------------------------------------
@pytest.fixture(scope="module", params=["simplified", "tangent"])
def hill_case(request):
    p = hill_problem(request.param)
    outcome = solve_auto(p)
    assert outcome.success, outcome.message
    grid = grid_search(p)
    meshes = direct_refine(p, grid.path, nodes=MESHES)
    return request.param, p, outcome.best, grid, meshes


def test_hill_indirect_cost(hill_case):
    eom, _, indirect, _, _ = hill_case
    assert indirect.cost == pytest.approx(HILL_COST[eom], abs=HILL_COST_ABS)


def test_hill_grid_goes_around(hill_case):
    _, p, indirect, grid, _ = hill_case
    assert -GRID_UNDERCUT <= relative(grid.cost, indirect.cost) <= GRID_TOLERANCE
    side = np.abs(grid.path[:, 0] - HILL["x"])
    assert side.max() > math.sqrt(HILL["area"])  # well off the ridge line
    heights = [terrain(x, y, p.fields)[0] for x, y in grid.path]
    assert max(heights) < 0.25 * HILL["height"]


def test_hill_direct_agrees_with_indirect(hill_case):
    _, _, indirect, _, meshes = hill_case
    finest = meshes[-1]
    assert finest.success, finest.message
    assert finest.max_defect < 1e-6
    assert abs(relative(finest.cost, indirect.cost)) <= DIRECT_VS_INDIRECT
    assert abs(relative(finest.final_time, indirect.final_time)) <= DIRECT_VS_INDIRECT


def test_hill_direct_mesh_convergence(hill_case):
    _, _, _, _, meshes = hill_case
    assert all(m.success for m in meshes)
    changes = [abs(relative(b.cost, a.cost)) for a, b in zip(meshes[:-1], meshes[1:],
                                                               strict=True)]
    assert max(changes) < MESH_CONVERGENCE
    assert changes[1] < changes[0]  # converging, not wandering


# -- (c) a moving target in a uniform wind ----------------------------------------------------
def test_moving_target_flat_intercept():
    """Flat terrain: the optimum is the minimum-time intercept, known in closed form."""
    K, V = 0.2, 100.0
    rel, vt, w = np.array([3000.0, 1000.0]), np.array([0.0, 30.0]), np.array([10.0, -15.0])
    p = problem_of(cost={"K": K}, start={"x": 0.0, "y": 0.0},
                   target={"x": 3000.0, "y": 1000.0, "speed": 30.0, "heading_deg": 90.0},
                   wind={"uniform": tuple(w)})
    q = vt - w  # |rel + q T| = V T
    a, b, c = V**2 - q @ q, -2.0 * rel @ q, -(rel @ rel)
    T = (-b + math.sqrt(b * b - 4 * a * c)) / (2 * a)
    exact = T * (1.0 - K)
    direct = direct_transcription(p, nodes=30)
    assert direct.success, direct.message
    assert abs(relative(direct.cost, exact)) <= DIRECT_EXACT_TOLERANCE
    outcome = solve_auto(p)
    assert outcome.success, outcome.message
    assert abs(relative(outcome.best.cost, exact)) <= DIRECT_EXACT_TOLERANCE


@pytest.mark.parametrize("eom", ["simplified", "tangent"])
def test_moving_target_hill_wind(eom):
    p = hill_problem(eom, target={"x": 500.0, "y": 200.0, "speed": 20.0, "heading_deg": 45.0},
                     wind={"uniform": (10.0, -15.0)})
    outcome = solve_auto(p)
    assert outcome.success, outcome.message
    direct = direct_refine(p, None, nodes=(40, 80))[-1]  # from the straight line
    assert direct.success, direct.message
    assert relative(direct.cost, outcome.best.cost) >= -DIRECT_VS_INDIRECT
    # arrival where the target is
    end = np.array([direct.x[-1], direct.y[-1]])
    assert np.allclose(end, p.target_position(direct.final_time), atol=1e-6 * p.distance)


# -- time-dependent running cost: a moving threat ---------------------------------------------
def test_moving_threat():
    threat = {"x": 1000.0, "y": -600.0, "height": 200.0, "area": 1e5, "speed": 40.0,
              "heading_deg": 90.0}
    p = problem_of(cost={"K": 0.05}, start={"x": 0.0, "y": 0.0},
                   target={"x": 2000.0, "y": 0.0}, threats=[threat])
    outcome = solve_auto(p)
    assert outcome.success, outcome.message
    direct = direct_refine(p, None, nodes=(40, 80))[-1]
    assert direct.success, direct.message
    assert relative(direct.cost, outcome.best.cost) >= -DIRECT_VS_INDIRECT
