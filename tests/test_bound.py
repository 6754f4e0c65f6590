"""The two-leg upper bound of the optimal cost, and the flag it raises on a worse answer."""

import numpy as np
import pytest

import tfopt
from tfopt.problem import ShootingProblem
from tfopt.solvers.auto import global_search, solve_auto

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
    # the global search alone (solve_auto would then fall back to the corridor search)
    p = ShootingProblem.from_scenario(scenario())
    honest = global_search(p, None, None)
    assert "WARNING" not in honest.message
    p.cost_bound = 0.9 * honest.best.cost  # pretend a flyable path were cheaper
    flagged = global_search(p, None, None)
    assert flagged.best.cost == pytest.approx(honest.best.cost)
    assert "WARNING" in flagged.message and "not the global optimum" in flagged.message


# a random moving-target case (benchmarks/reliability.py, seed 300028) whose optimum waits
# for the target to leave a threat: its extremal is too sensitive to shoot, and the scan's
# cheapest extremal costs 62.38 while a two-leg path costs 46.13
SENSITIVE = {
    "units": "ft", "vehicle": {"speed": 100.0, "eom": "simplified"}, "cost": {"K": 0.03},
    "start": {"x": 500.0, "y": 1800.0},
    "target": {"x": 478.1687472741855, "y": 464.7258918958965, "speed": 10.270529490497543,
               "heading_deg": 245.76851550023304},
    "terrain": {"hills": [{"x": 680.434858226957, "y": 1337.9131659114375,
                           "height": 216.7328250004534, "area": 175674.4194877839}]},
    "threats": [{"x": 207.01823044407342, "y": 514.4692136961482, "height": 587.5648633916182,
                 "area": 19556.291432621605, "speed": 14.368378608011318,
                 "heading_deg": 290.42253513974293},
                {"x": 469.7416528629963, "y": 491.18011157714136, "height": 419.80370158923796,
                 "area": 19871.113083752272, "speed": 6.6537138240089,
                 "heading_deg": 319.2447034498779}],
    "wind": {"vortices": [{"x": 442.4005573263197, "y": 1050.963211028568,
                           "strength": 21.057092569899424, "area": 258859.45863078604,
                           "direction": "counterclockwise"}]},
}


def test_direct_fallback_beats_the_missed_extremal_and_is_honest():
    from .helpers import check_honest

    sc = tfopt.scenario_from_dict(SENSITIVE)
    p = ShootingProblem.from_scenario(sc)
    scan = global_search(p, None, None)
    assert scan.best.cost > 1.2 * p.cost_bound  # the premise: shooting misses this one
    r = tfopt.solve(sc)
    assert r.success and "direct transcription" in r.message
    assert r.cost < p.cost_bound
    # the fallback is the auto method's own: the method returns the flown direct path
    own = solve_auto(ShootingProblem.from_scenario(sc))
    assert own.direct and own.success and "direct transcription" in own.message
    assert own.trajectory[-1, 5] == pytest.approx(r.cost, rel=1e-12)
    check_honest(r)  # flown through the EOM, meets the target, J is the path's integral
    # an independent, finer transcription from the same start agrees with the flown path
    from tfopt.verify import direct_transcription

    fine = direct_transcription(p, p.bound_path, nodes=60)
    assert fine.success
    assert r.cost == pytest.approx(fine.cost, rel=1e-3)


def test_a_direct_path_from_the_lattice_method_stays_a_direct_path(monkeypatch):
    # the lattice method can answer with a direct path (along the planning region's edge,
    # tfopt.solvers.corridor.edge_answer): the fallback that takes it must not label it an
    # extremal (the result's status 1, not 0)
    from tfopt.solvers import SolverOutcome, fallback

    p = ShootingProblem.from_scenario(tfopt.scenario_from_dict(SENSITIVE))
    rows = fallback.two_leg_plan(p).copy()
    rows[:, 5] *= 0.95  # a stand-in cheaper than the scan's answer and the bound
    monkeypatch.setattr(fallback, "solve_long", lambda problem: SolverOutcome(
        True, "direct path along the planning region's edge (a stand-in)", None, [], {},
        trajectory=rows, direct=True))
    out = solve_auto(p)
    assert out.trajectory is rows and out.direct and out.success


def test_a_lattice_answer_the_bound_beats_does_not_end_the_fallback(monkeypatch):
    # the lattice method's answer replaces the scan's only where it is cheaper; if the
    # two-leg bound beats it too, the direct plan and the two-leg path are still tried (on
    # random moving case 300140 the search in time once answered with an extremal 2.4 times
    # the two-leg path, and that was returned)
    from tfopt.solvers import SolverOutcome, fallback

    p = ShootingProblem.from_scenario(tfopt.scenario_from_dict(SENSITIVE))
    dear = fallback.two_leg_plan(p).copy()
    dear[:, 5] *= 1.2  # a stand-in cheaper than the scan's answer, dearer than the bound
    assert p.beaten_by_bound(dear[-1, 5])
    assert dear[-1, 5] < global_search(p, None, None).best.cost
    monkeypatch.setattr(fallback, "solve_long", lambda problem: SolverOutcome(
        True, "an extremal of the lattice method (a stand-in)", None, [], {},
        trajectory=dear))
    out = solve_auto(p)
    assert out.success and out.direct and out.trajectory is not dear
    assert out.trajectory[-1, 5] <= p.cost_bound * (1.0 + 1e-3)
    assert f"the lattice method's answer costs {dear[-1, 5]:.6g}" in out.message


def test_a_lattice_answer_the_bound_beats_is_kept_with_a_warning_when_nothing_beats_it(
        monkeypatch):
    # as above, but neither the direct plan nor the two-leg path can be flown: the lattice
    # method's answer stays (it is cheaper than the scan's), and its message says that a
    # two-leg path costs less, as the scan's own outcome says of a beaten extremal
    from tfopt.solvers import SolverOutcome, fallback

    p = ShootingProblem.from_scenario(tfopt.scenario_from_dict(SENSITIVE))
    dear = fallback.two_leg_plan(p).copy()
    dear[:, 5] *= 1.2
    monkeypatch.setattr(fallback, "solve_long", lambda problem: SolverOutcome(
        True, "an extremal of the lattice method (a stand-in)", None, [], {},
        trajectory=dear))
    monkeypatch.setattr(fallback, "direct_plan", lambda problem: (None, None))
    monkeypatch.setattr(fallback, "two_leg_plan", lambda problem: None)
    out = solve_auto(p)
    assert out.trajectory is dear and out.success
    assert f"WARNING: a two-leg path costs {p.cost_bound:.6g}" in out.message


# random moving case 300140 of benchmarks/reliability.py: no extremal meets the target (the
# dense reference finds none either) and SLSQP's direct transcription from the two-leg path
# stops at its iteration limit with headings that, flown, miss the target
NO_EXTREMAL = {
    "name": "random", "units": "ft", "vehicle": {"speed": 100.0, "eom": "simplified"},
    "cost": {"K": 0.03}, "start": {"x": 500.0, "y": 1800.0},
    "target": {"x": 720.2330829238432, "y": 235.8777127641641, "speed": 39.036300193381535,
               "heading_deg": 111.57274173953395},
    "terrain": {"hills": [{"x": 266.1521039999309, "y": 899.0412356894279,
                           "height": 224.6994394069155, "area": 178982.52391590454},
                          {"x": 792.2342863364438, "y": 888.2784871956832,
                           "height": 332.7466100254321, "area": 142886.45337842702}]},
    "wind": {"uniform": [-8.114056958750218, -8.215686578672425]},
}


def test_the_two_leg_path_is_the_answer_when_nothing_else_meets_the_target():
    from .helpers import check_honest

    sc = tfopt.scenario_from_dict(NO_EXTREMAL)
    p = ShootingProblem.from_scenario(sc)
    assert global_search(p, None, None).best is None  # the premise: shooting finds nothing
    r = tfopt.solve(sc)
    assert r.success and r.message.startswith("two-leg path")
    # the bound's own path, flown leg by leg on its tracks: it costs what the bound says (to
    # the bound's quadrature error) and meets the target
    assert r.cost == pytest.approx(p.cost_bound, rel=1e-3)
    check_honest(r)  # airspeed V along the path, meets the target, J is the path's integral
    tr = r.trajectory
    corner = np.argmin(np.hypot(tr["x"] - p.bound_path[1, 0], tr["y"] - p.bound_path[1, 1]))
    assert np.hypot(tr["x"][corner] - p.bound_path[1, 0],
                    tr["y"][corner] - p.bound_path[1, 1]) < 1e-9 * p.distance


@pytest.mark.parametrize("eom", ["tangent", "simplified"])
def test_the_two_leg_path_is_flown_on_its_tracks(eom):
    # fallback.two_leg_plan: at every row the heading flies the ground velocity along the
    # leg's track (the tangent-plane EOM: V M (cos, sin) + w, M from the terrain's slopes),
    # the legs join at the waypoint and the path ends on the moving target
    from tfopt.core.eom import EOM_CODES, velocity
    from tfopt.core.fields import terrain, wind
    from tfopt.solvers.fallback import two_leg_plan

    sc = scenario(MOVING, vehicle={"speed": 100.0, "eom": eom}, wind={"uniform": [15.0, -10.0]})
    p = ShootingProblem.from_scenario(sc)
    rows = two_leg_plan(p)
    t, x, y, psi, J = rows[:, 0], rows[:, 1], rows[:, 2], rows[:, 4], rows[:, 5]
    way = int(np.argmin(np.hypot(x - p.bound_path[1, 0], y - p.bound_path[1, 1])))
    assert np.hypot(x[way] - p.bound_path[1, 0], y[way] - p.bound_path[1, 1]) < 1e-9
    end = p.target_position(t[-1])
    assert np.hypot(x[-1] - end[0], y[-1] - end[1]) < 1e-6 * p.distance
    assert np.all(np.diff(t) > 0) and np.all(np.diff(J) > 0)
    # (the waypoint's row is the first leg's last: its heading is that leg's)
    for a, b, rows_of_leg in ((0, way, range(0, way + 1)), (way, len(t) - 1,
                                                            range(way + 1, len(t)))):
        d = np.array([x[b] - x[a], y[b] - y[a]])
        d /= np.hypot(*d)
        for k in rows_of_leg:  # the heading at each row holds the leg's track there
            fx, fy = terrain(x[k], y[k], p.fields)[1:3]
            u, v = wind(x[k], y[k], p.fields)[:2]
            vx, vy = velocity(EOM_CODES[eom], p.V, psi[k], fx, fy, u, v)
            assert abs(vx * d[1] - vy * d[0]) < 1e-9 * p.V  # along the track ...
            assert vx * d[0] + vy * d[1] > 0.0  # ... forward


def test_direct_plan_cut_at_a_popup_time():
    from tfopt.planning import fly_until

    rows = np.column_stack([np.linspace(0, 10, 11), np.arange(11.0), np.zeros(11),
                            np.zeros(11), np.linspace(3.0, 3.4, 11), np.linspace(0, 5, 11)])
    part = fly_until(None, None, rows, True, 4.5)
    np.testing.assert_array_equal(part[:5], rows[:5])
    np.testing.assert_allclose(part[-1], [4.5, 4.5, 0.0, 0.0, 3.18, 2.25])


def test_paper_method_keeps_its_own_answer():
    # the paper's GA falls into the straight-line trap over the hill; the two-leg fallback
    # belongs to "auto" only, so "paper" still reproduces the paper's method
    p = ShootingProblem.from_scenario(scenario())
    r = tfopt.solve(scenario(), method="paper", seed=0)
    assert r.cost > p.cost_bound  # a two-leg path is cheaper ...
    assert "direct transcription" not in r.message  # ... and still no fallback


def test_cost_limit_cuts_extremals_and_is_restored():
    # the kernel stops an extremal once its cost so far plus a lower bound of the cost to
    # come exceeds j_max (tfopt.core.shooting.shoot): an arrival costing J is cut below J
    problem = ShootingProblem.from_scenario(scenario())
    ev = problem.evaluate(0.0, -np.pi / 2)
    assert ev.arrived
    limits = problem.j_max, problem.t_max
    with problem.cost_limit(0.9 * ev.cost) as tighter:
        assert tighter and problem.j_max == pytest.approx(0.9 * ev.cost)
        assert not problem.evaluate(0.0, -np.pi / 2).arrived
    assert (problem.j_max, problem.t_max) == limits
    with problem.cost_limit(2.0 * problem.j_max) as tighter:  # looser: nothing changes
        assert not tighter and (problem.j_max, problem.t_max) == limits
    assert problem.evaluate(0.0, -np.pi / 2).cost == pytest.approx(ev.cost, rel=1e-12)


def test_a_cut_below_the_optimum_is_searched_again_without_it(monkeypatch):
    from tfopt.solvers import auto

    best = solve_auto(ShootingProblem.from_scenario(scenario())).best
    monkeypatch.setattr(auto, "CUT_SLACK", -0.5)  # cuts every extremal meeting the target
    out = solve_auto(ShootingProblem.from_scenario(scenario()))
    assert out.info["cut_search"]["extremals_found"] == 0
    assert out.best.cost == pytest.approx(best.cost, rel=1e-12)
