"""A pop-up re-plan of a long route reusing its first plan: the same answer as from scratch.

References: A* with a consistent heuristic expands every node in order of cost-plus-bound
and returns exact shortest-path costs (Hart, Nilsson & Raphael 1968, IEEE Trans. SSC 4(2),
theorems 1-3); a threat adds a non-negative penalty to the running cost J = int L dt
(Menon & Kim's cost with the threat term), so the cost-to-go without it bounds the one with
it from below; scipy's Dijkstra (``scipy.sparse.csgraph.dijkstra``) on the lattice's edges,
written out as a sparse graph, is the reference (tfopt's own ``dijkstra`` is the bounded
search with a zero bound, so it cannot be one). The re-plan's extremal against the corridor
method run from scratch, and against Pontryagin's necessary conditions
(:func:`tfopt.solvers.multishoot.necessary_conditions`).
"""

from __future__ import annotations

import numpy as np
import pytest
import scipy.sparse
import scipy.sparse.csgraph

import tfopt
from tfopt.problem import ShootingProblem
from tfopt.solvers import corridor
from tfopt.solvers.lattice import ALTERNATIVE_SLACK, _edge_cost, bounded_search, corridors
from tfopt.verify.grid import stencil

from .conftest import scenario
from .test_corridor_parts import POPUP_ROUTE
from .test_long_routes import HEADING_TOLERANCE_RAD, JUNCTION_TOLERANCE, MISS_TOLERANCE

# two sums of the same edge costs in another order (A* and Dijkstra relax in other orders)
SUM_ORDER_RTOL = 1e-12
# the re-plan against the from-scratch re-plan: the same extremal, up to Newton's tolerance
SAME_EXTREMAL_RTOL = 1e-6


def _random_tables(rng, mx, my):
    """A half-lattice table (L, f_x, f_y, u, v) of random costs on flat ground in still air,
    and the same with a random non-negative penalty added over a patch (a pop-up threat)."""
    old = np.zeros((5, mx, my))
    old[0] = rng.uniform(0.5, 2.0, (mx, my))
    new = old.copy()
    i0, j0 = mx // 3, my // 4
    new[0, i0:i0 + mx // 3, j0:j0 + my // 2] += rng.uniform(0.0, 5.0, (mx // 3, my // 2))
    return old, new


def _scipy_costs(tab, nx, ny, offs, h, V, eom, node, forward):
    """Shortest-path costs from ``node`` (forward) or to it (backward) by scipy's Dijkstra on
    the lattice's edges (each costed by the lattice's own edge rule) as an explicit graph."""
    rows, cols, costs = [], [], []
    for i in range(nx):
        for j in range(ny):
            for oi, oj in offs:
                ii, jj = i + int(oi), j + int(oj)
                if 0 <= ii < nx and 0 <= jj < ny:
                    c = _edge_cost(i, j, int(oi), int(oj), h, V, eom, tab)
                    if c >= 0.0:
                        rows.append(i * ny + j)
                        cols.append(ii * ny + jj)
                        costs.append(c)
    graph = scipy.sparse.csr_matrix((costs, (rows, cols)), shape=(nx * ny, nx * ny))
    return scipy.sparse.csgraph.dijkstra(graph if forward else graph.T.tocsr(), indices=node)


@pytest.mark.parametrize("seed", [1, 2, 3])
def test_a_star_with_the_old_cost_to_go_is_dijkstra_on_the_new_costs(seed):
    rng = np.random.default_rng(seed)
    nx, ny = 31, 23
    old, new = _random_tables(rng, 2 * nx - 1, 2 * ny - 1)
    offs = stencil(4)
    args = (nx, ny, offs, 1.0, 1.0, 1)
    source, goal = 2 * ny + 3, (nx - 3) * ny + ny - 2
    d_t_old = _scipy_costs(old, *args, goal, False)
    d_s = _scipy_costs(new, *args, source, True)
    d_t = _scipy_costs(new, *args, goal, False)
    # the heuristic is never above the true cost-to-go, and only those nodes' differ
    assert np.all(d_t_old <= d_t)
    assert np.any(d_t_old < d_t)
    for slack in (0.0, ALTERNATIVE_SLACK):
        a_s, pred = bounded_search(new, *args, source, True, d_t_old, goal, slack)
        assert a_s[goal] == pytest.approx(d_s[goal], rel=SUM_ORDER_RTOL)
        reached = np.isfinite(a_s)
        np.testing.assert_allclose(a_s[reached], d_s[reached], rtol=SUM_ORDER_RTOL)
        # every node within the slack of the best path through it is reached, and exact
        near = d_s + d_t <= (1.0 + slack) * d_s[goal]
        assert np.all(reached[near])
        assert reached.sum() < reached.size  # bounded: not the whole lattice
        # the backward search bounded by the forward one: exact on the same nodes
        b_t, _ = bounded_search(new, *args, goal, False, a_s, source, slack)
        assert np.all(np.isfinite(b_t[near]))
        np.testing.assert_allclose(b_t[near], d_t[near], rtol=SUM_ORDER_RTOL)
        # the best path walked back from the goal reaches the source, its costs falling
        node = goal
        while pred[node] >= 0:
            assert a_s[pred[node]] < a_s[node]
            node = pred[node]
        assert node == source


def _same_corridors(a, b):
    assert len(a) == len(b)
    for x, y in zip(a, b, strict=True):
        assert x.cost == pytest.approx(y.cost, rel=SUM_ORDER_RTOL)
        np.testing.assert_array_equal(x.path, y.path)


def test_replanned_corridors_round_a_hill_are_those_from_scratch():
    # the paper's hill: two corridors, either side of it (Menon & Kim, Fig. 3); a threat
    # appears on one side: the bounded searches seeded by the first search must offer the
    # corridors a search from scratch offers, expanding fewer nodes. (Over analytic terrain
    # the region searched is the box around start and target, so the re-plan starts where
    # the first plan did; a vehicle elsewhere gets another lattice, searched from scratch.
    # The threat is as wide as the hill: a narrower one would refine the lattice)
    first = ShootingProblem.from_scenario(scenario())
    _, info = corridors(first, count=3)
    threat = {"x": 250.0, "y": 1000.0, "height": 5.0, "area": 2.0e5, "appears_at": 1.0}
    later = ShootingProblem.from_scenario(scenario(threats=[threat]), t0=1.0)
    moved = ShootingProblem.from_scenario(scenario(threats=[threat]), t0=1.0,
                                          position=(520.0, 1700.0))
    assert not corridors(moved, count=3, previous=info.state)[1].replanned
    scratch, s_info = corridors(later, count=3)
    again, r_info = corridors(later, count=3, previous=info.state)
    assert r_info.replanned and not s_info.replanned
    assert len(scratch) >= 2
    _same_corridors(scratch, again)
    assert r_info.expanded < s_info.expanded


def test_replanned_corridors_over_a_dem_are_those_from_scratch():
    # 19.6 km over the Jacksboro DEM; a 300 m threat on the straight line's middle
    first = ShootingProblem.from_scenario(tfopt.scenario_from_dict(POPUP_ROUTE))
    _, info = corridors(first, count=3)
    mid = 0.5 * (np.array([first.x0, first.y0]) + first.target[:2])
    threat = {"x": float(mid[0]), "y": float(mid[1]), "height": 300.0, "area": 9.0e4,
              "appears_at": 40.0}
    sc = tfopt.scenario_from_dict({**POPUP_ROUTE, "threats": [threat]})
    later = ShootingProblem.from_scenario(sc, t0=40.0, position=(first.x0 + 1500.0,
                                                                 first.y0 + 1800.0))
    scratch, s_info = corridors(later, count=3)
    again, r_info = corridors(later, count=3, previous=info.state)
    assert r_info.replanned
    _same_corridors(scratch, again)
    assert r_info.expanded < 0.5 * s_info.expanded
    # the first search's cost-to-go is never above the one with the threat (both searched
    # over the whole lattice), and is below it where the threat is in the way
    old_to_go, new_to_go = info.state.cost_to_go, s_info.state.cost_to_go
    assert np.array_equal(np.isfinite(old_to_go), np.isfinite(new_to_go))
    finite = np.isfinite(new_to_go)
    assert np.all(old_to_go[finite] <= new_to_go[finite])
    assert np.any(old_to_go[finite] < new_to_go[finite])
    # a state of another problem (another target) is not used
    other = tfopt.scenario_from_dict({**POPUP_ROUTE, "threats": [threat],
                                      "target": {"lat": 36.62, "lon": -84.20}})
    moved = ShootingProblem.from_scenario(other, t0=40.0, position=(later.x0, later.y0))
    assert not corridors(moved, count=3, previous=info.state)[1].replanned


@pytest.mark.parametrize("off_path_m", [0.0, 700.0])
def test_replan_is_the_replan_from_scratch(monkeypatch, off_path_m):
    # the 19.6 km Jacksboro route with a 300 m threat appearing 40 s in, on the first plan's
    # path (the re-plan takes another corridor: transcribed) or 700 m off it (the same
    # corridor: polished from the first plan's extremal); the re-plan must be an extremal
    # with its necessary conditions met, at the cost of the re-plan made from scratch
    corridor.forget_plans()
    first = tfopt.solve(tfopt.scenario_from_dict(POPUP_ROUTE))
    mid = len(first.trajectory["x"]) // 2
    threat = {"x": float(first.trajectory["x"][mid]) + off_path_m,
              "y": float(first.trajectory["y"][mid]), "height": 300.0, "area": 9.0e4,
              "appears_at": 40.0}
    sc = tfopt.scenario_from_dict({**POPUP_ROUTE, "threats": [threat]})
    replanned = tfopt.solve(sc)
    monkeypatch.setattr(corridor, "REPLAN_MEMORY", 0)  # nothing remembered: from scratch
    corridor.forget_plans()
    scratch = tfopt.solve(sc)
    assert replanned.success and scratch.success
    info, ref = replanned.solver["plans"][1], scratch.solver["plans"][1]
    assert info["replan"] and not ref["replan"]
    assert info["seeded_by_previous_plan"] == (off_path_m > 0.0)
    assert not ref["seeded_by_previous_plan"]
    assert replanned.plans[1].cost == pytest.approx(scratch.plans[1].cost,
                                                    rel=SAME_EXTREMAL_RTOL)
    nc = info["necessary_conditions"]
    assert nc["heading_rad"] <= HEADING_TOLERANCE_RAD
    assert nc["miss"] <= MISS_TOLERANCE
    for key in ("junction_position", "junction_hamiltonian", "junction_heading_rad"):
        assert nc[key] <= JUNCTION_TOLERANCE, key
    assert info["lattice"]["expanded_nodes"] < ref["lattice"]["expanded_nodes"]


def test_the_replan_memory_is_bounded_and_keyed_by_the_static_problem(monkeypatch):
    # a solve remembers its plan under its static parts; a later problem with the same parts
    # and the same threats is not a re-plan, one with another target never matches, and no
    # more than REPLAN_MEMORY problems are kept
    corridor.forget_plans()
    monkeypatch.setattr(corridor, "REPLAN_MEMORY", 1)
    p = ShootingProblem.from_scenario(tfopt.scenario_from_dict(POPUP_ROUTE))
    assert corridor.solve_corridor(p).success
    key = corridor._static_key(p)
    assert corridor._recall(p, key) is None  # same threats: nothing to re-plan
    threat = {"x": p.x0 + 5000.0, "y": p.y0 + 5000.0, "height": 300.0, "area": 9.0e4,
              "appears_at": 40.0}
    q = ShootingProblem.from_scenario(
        tfopt.scenario_from_dict({**POPUP_ROUTE, "threats": [threat]}), t0=40.0)
    assert corridor._recall(q, corridor._static_key(q)) is not None
    other = ShootingProblem.from_scenario(tfopt.scenario_from_dict(
        {**POPUP_ROUTE, "threats": [threat], "target": {"lat": 36.62, "lon": -84.20}}), t0=40.0)
    assert corridor._static_key(other) != key
    assert corridor.solve_corridor(other).success
    assert len(corridor._MEMORY) == 1 and key not in corridor._MEMORY
    corridor.forget_plans()
