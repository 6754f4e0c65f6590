"""The root finders: the batched Illinois (tfopt.solvers.roots) and the continuation of the
miss = 0 curves (tfopt.solvers.trace) on functions whose roots are known in closed form; the
compiled ones (tfopt.core.roots) on extremals, against scipy's solvers."""

import math
from pathlib import Path

import hypothesis
import hypothesis.strategies as strategies
import numpy as np
import pytest
import scipy.optimize

import tfopt
from tfopt.core.layout import (
    BRANCHES,
    NROW,
    ROW,
    STATUS_ARRIVED,
    STATUS_SINGULAR,
    SUMMARY_COLUMNS,
)
from tfopt.core.roots import bracketed_headings, corrected_headings
from tfopt.core.shooting import BATCH_THREADS, MAX_TURN, set_batch_threads, shoot
from tfopt.problem import COARSE_STEP, ShootingProblem
from tfopt.solvers.auto import solve_auto
from tfopt.solvers.levels import (
    LEVEL_MISS,
    _fallback_starts,
    _same_curves,
    _windows,
    hamiltonian_range,
    level_roots,
    solve_pairs,
)
from tfopt.solvers.trace import trace_curves

from .conftest import scenario

ROOT_TOL = 1e-10


EXAMPLES = Path(__file__).resolve().parents[1] / "examples"


def _moving_problem():
    return ShootingProblem.from_scenario(
        tfopt.load_scenario(EXAMPLES / "moving_target_simplified.toml"))


def _kernel_args(problem, step=COARSE_STEP):
    return (problem.origin, problem._stepping(step), problem.dynamics, problem.fields,
            problem.goal)


def test_compiled_newton_meets_both_conditions_where_scipy_does():
    problem = _moving_problem()
    best = solve_auto(problem).best
    h_scale = max(abs(v) for v in hamiltonian_range(problem))
    rng = np.random.default_rng(7)
    starts = np.column_stack([best.h0 + rng.uniform(-3e-4, 3e-4, 5) * h_scale,
                              best.psi0 + rng.uniform(-3e-4, 3e-4, 5)])
    # one at a time: together they would merge into the first one's root
    found = [solve_pairs(problem, s[None], h_scale, step=1, tol=1e-11)[0] for s in starts]
    for start, ev in zip(starts, found):
        assert ev is not None
        assert np.abs(problem.residual(ev.h0, ev.psi0, 1)).max() < 1e-10
        # an independent solver from the same start reaches the same extremal
        ref = scipy.optimize.root(lambda z: problem.residual(z[0] * h_scale, z[1], 1),
                                  [start[0] / h_scale, start[1]], tol=1e-10)
        assert np.abs(ref.fun).max() < 1e-8  # (its own test stalls at the residual's noise)
        assert abs(ev.h0 - ref.x[0] * h_scale) < 1e-7 * h_scale
        assert abs(math.remainder(ev.psi0 - ref.x[1], 2 * math.pi)) < 1e-7


def test_compiled_newton_gives_up_where_no_extremal_arrives():
    problem = _moving_problem()
    with problem.cost_limit(1e-6):  # every extremal is cut at once: nothing arrives
        found = solve_pairs(problem, np.array([[0.0, 0.0], [0.1, 1.0]]), 1.0)
    assert found == [None, None]


def _hill_bracket():
    """A problem with H0 = 0 known, and a bracket of a root of its scan-step miss."""
    problem = ShootingProblem.from_scenario(scenario())
    psi = np.linspace(-math.pi, math.pi, 720, endpoint=False)
    miss = problem.evaluate_batch(0.0, psi, COARSE_STEP, 0)[:, SUMMARY_COLUMNS.index("miss")]
    i = next(k for k in range(psi.size - 1) if np.isfinite(miss[k:k + 2]).all()
             and np.sign(miss[k]) != np.sign(miss[k + 1]))

    def f(x):
        return problem.evaluate(0.0, x, COARSE_STEP).miss

    root = scipy.optimize.brentq(f, psi[i], psi[i + 1], xtol=1e-14)
    return problem, psi[i], psi[i + 1], miss[i], miss[i + 1], root


def test_compiled_illinois_finds_the_root_brent_finds():
    problem, lo, hi, mlo, mhi, root = _hill_bracket()
    roots, rows, n = bracketed_headings(np.zeros(1), [lo], [hi], [mlo], [mhi], [0], 1e-13,
                                        0.0, 60, False, *_kernel_args(problem))
    assert 2 <= n <= 61  # a few secant steps from a one-degree bracket, at most the cap
    assert abs(roots[0] - root) < 1e-11
    assert rows[0, SUMMARY_COLUMNS.index("status")] == STATUS_ARRIVED
    assert abs(rows[0, SUMMARY_COLUMNS.index("miss")]) < 1e-6


def test_the_corrector_finds_a_root_near_its_prediction_and_no_other():
    problem, _, _, _, _, root = _hill_bracket()
    reach = math.radians(4.0)
    pred = np.array([root + 0.01, root - 0.03, root + 1.0])  # the last: no root within reach
    near = problem.evaluate_batch(0.0, np.linspace(root + 1.0 - reach, root + 1.0 + reach, 64),
                                  COARSE_STEP, 0)[:, SUMMARY_COLUMNS.index("miss")]
    assert not (np.isfinite(near).all() and np.ptp(np.sign(near)) > 0)  # (none there)
    found, _, _ = corrected_headings(np.zeros(3), pred, np.zeros(3, np.int64), math.radians(0.5),
                                  reach, 1e-13, 0.0, 60, *_kernel_args(problem))
    assert abs(found[0] - root) < 1e-11 and abs(found[1] - root) < 1e-11
    assert math.isnan(found[2])


def test_the_corrector_finds_a_root_beside_the_edge_of_the_arriving_headings():
    # the moving example's curve near psi0 = -0.72 runs along the edge of the headings that
    # arrive (beyond it the cost cut stops them): predicted a little off the root, the
    # bracket [pred - w, pred + w] has an end that does not arrive however wide it grows, and
    # the corrector lost the curve there (then a windowed scan of that level was needed).
    # The half [pred, pred + w] brackets the root
    from tfopt.solvers.auto import CUT_SLACK
    from tfopt.solvers.levels import GRID_HAMILTONIANS, hamiltonian_grid

    problem = _moving_problem()
    hs = hamiltonian_grid(problem, GRID_HAMILTONIANS)[0]
    width = math.radians(0.5)
    with problem.cost_limit(problem.cost_bound * (1.0 + CUT_SLACK)):
        (roots,), _ = level_roots(problem, hs[[12]])
        root = min(roots[0][0], key=lambda r: abs(r + 0.72))
        assert abs(root + 0.72) < 0.01
        pred = root - 0.3 * width
        miss = problem.evaluate_batch(hs[12], [pred - width, pred + width], COARSE_STEP,
                                      0)[:, SUMMARY_COLUMNS.index("miss")]
        assert math.isnan(miss[0]) and math.isfinite(miss[1])  # (the edge)
        found, _, _ = corrected_headings(hs[[12]], np.array([pred]), np.zeros(1, np.int64),
                                         width, math.radians(4.0), 1e-13, 0.0, 60,
                                         *_kernel_args(problem))
    assert abs(found[0] - root) < 1e-6


def test_curves_followed_between_scanned_levels_are_roots_there():
    # the moving-target case: scan two levels of H0 and follow their curves to the levels
    # between: every root found there meets the target at that level, with the stated
    # transversality error, and most are roots the scans there find too
    problem = _moving_problem()
    hs = np.linspace(0.30, 0.45, 6)  # about the optimum's H0 (0.377)
    scanned, _ = level_roots(problem, hs[[0, 5]])
    levels = {0: scanned[0], 5: scanned[1]}
    trace_curves(problem, hs, levels, [0, 5], LEVEL_MISS * problem.distance)
    direct, _ = level_roots(problem, hs[1:5])
    seen = both = 0
    for k in range(1, 5):
        for b, (pa, ea) in levels.get(k, {}).items():
            pd = direct[k - 1][b][0]
            for psi, err in zip(pa, ea):
                ev = problem.evaluate(hs[k], psi, COARSE_STEP, b)
                assert ev.arrived and abs(ev.miss) <= LEVEL_MISS * problem.distance
                assert abs(err - ev.h_error / problem.L0) < 1e-9  # (psi0 re-wrapped)
                seen += 1
                # (both refined only to LEVEL_MISS: a few microradians apart)
                both += bool(pd.size) and np.abs(np.angle(np.exp(1j * (pd - psi)))).min() < 1e-4
    assert seen >= 20 and both >= 0.8 * seen


def test_curves_that_appear_between_levels_do_not_agree():
    reach = 0.2
    assert _same_curves(np.array([0.1, 1.0]), np.array([0.15, 1.05]), reach)
    assert not _same_curves(np.array([0.1]), np.array([0.15, 1.05]), reach)  # one appears
    assert not _same_curves(np.array([0.1]), np.array([0.5]), reach)  # moved too far
    assert not _same_curves(np.array([0.1, 0.12]), np.array([0.11, 1.0]), reach)


def test_a_start_that_reaches_a_root_found_before_is_merged_into_it():
    problem = _moving_problem()
    best = solve_auto(problem).best
    h_scale = max(abs(v) for v in hamiltonian_range(problem))
    starts = np.array([[best.h0, best.psi0]] * 3)
    set_batch_threads(1)  # one thread: every start begins after the one before ended
    try:
        found = solve_pairs(problem, starts, h_scale, tol=1e-9)
    finally:
        set_batch_threads(BATCH_THREADS)
    assert found[0] is not None and abs(found[0].cost - best.cost) < 1e-3 * best.cost
    assert found[1] is None and found[2] is None


def test_fallback_starts_are_where_the_error_heads_for_zero_unseen():
    """Newton's fallback starts: curve ends approached by an error nearing zero, isolated
    roots and dips of |error|, and nowhere the error moves away from zero or crosses it."""
    empty = (np.zeros(0), np.zeros(0))
    hs = np.arange(6.0)
    # branch 0: a curve ending at level 3 with its error nearing zero (-0.4, -0.2, -0.1)
    # and one at levels 0-5 crossing zero between 2 and 3, whose ends move away from zero
    # branch 1: a dip of |error| at level 2, an isolated root at level 5
    a = {k: (np.array([0.1 * k]), np.array([e])) for k, e in {1: -0.4, 2: -0.2, 3: -0.1}.items()}
    b = {k: (np.array([2.0 + 0.1 * k]), np.array([e]))
         for k, e in enumerate([-0.5, -0.3, -0.1, 0.1, 0.3, 0.5])}
    c = {1: (np.array([-1.0]), np.array([0.3])), 2: (np.array([-1.0]), np.array([0.05])),
         3: (np.array([-1.0]), np.array([0.2])), 5: (np.array([1.5]), np.array([-0.7]))}
    levels = {}
    for k in range(6):
        pa = [a[k][0]] if k in a else []
        ea = [a[k][1]] if k in a else []
        levels[k] = {0: (np.concatenate(pa + [b[k][0]]), np.concatenate(ea + [b[k][1]])),
                     1: c.get(k, empty)}
    got = sorted((round(h), round(p, 6), br) for _, h, p, br, _ends in
                 _fallback_starts(hs, levels, reach=0.3))
    assert got == [(2, -1.0, 1), (3, 0.3, 0), (5, 1.5, 1)]


# random moving case 100161 (benchmarks/reliability.py): the linked start of the optimum's
# curve fails both of Newton's passes; the level root beside that sign change converges
FAILED_LINK = {
    "units": "ft", "vehicle": {"speed": 100.0, "eom": "simplified"}, "cost": {"K": 0.03},
    "start": {"x": 500.0, "y": 1800.0},
    "target": {"x": 342.3845130283888, "y": 157.75085963673354, "speed": 8.234653422088199,
               "heading_deg": 4.005401562559943},
    "terrain": {"hills": [
        {"x": 576.6644220001988, "y": 817.2169246054675, "height": 345.5704084375044,
         "area": 46676.96333606192},
        {"x": 341.99533931389743, "y": 1045.4160725757279, "height": 300.38417897018144,
         "area": 102840.57323690606},
        {"x": 584.89559068841, "y": 908.2751848112412, "height": 297.5692006550325,
         "area": 79558.66000499736}]},
    "threats": [{"x": 643.9187148216542, "y": 317.80308647732085, "height": 319.34342445456195,
                 "area": 37649.07639499295, "speed": 3.68717261726586,
                 "heading_deg": 71.70317807124226}],
    "wind": {"vortices": [{"x": 444.22304724695664, "y": 1202.9700932552405,
                           "strength": 22.39530378985114, "area": 144305.04877611474,
                           "direction": "counterclockwise"}]},
}


def test_a_linked_start_newton_gives_up_hands_over_to_the_roots_of_its_link(monkeypatch):
    from benchmarks.reliability import reference_settings

    from tfopt.solvers import levels

    sc = tfopt.scenario_from_dict(FAILED_LINK)
    rounds = []
    newton = levels._newton

    def recorded(problem, linked, fallback, *args):
        out = newton(problem, linked, fallback, *args)
        rounds.append((len(linked), [ev.cost for ev in out[0]], len(out[1])))
        return out

    monkeypatch.setattr(levels, "_newton", recorded)
    r = tfopt.solve(sc)
    monkeypatch.undo()
    assert r.success
    # the premise: a linked start failed, and the second round started from its link only
    assert len(rounds) == 2 and rounds[0][2] > 0 and rounds[1][0] == 0
    # the hand-over found a root cheaper than every root of the first round, and it is the
    # answer: the dense reference search (a 960-heading scan at 63 levels of H0) agrees
    assert min(rounds[1][1]) < 0.99 * min(rounds[0][1])
    with reference_settings("moving"):
        ref = tfopt.solve(sc)
    assert r.cost == pytest.approx(ref.cost, rel=1e-6)


def test_scan_windows_cover_the_neighbouring_roots_and_merge_across_pi():
    half = 0.3
    levels = {2: {0: (np.array([0.0, 3.0]), np.zeros(2)), 1: (np.zeros(0), np.zeros(0))},
              4: {0: (np.array([0.2, -3.1]), np.zeros(2))}}
    spans = _windows(levels, (2, 4), half)
    # 0.0 and 0.2 overlap into one span; 3.0 and -3.1 (= 3.18) into one across +-pi
    assert len(spans) == 2
    (c, d), (a, b) = sorted(spans)
    assert abs(a + half) < 1e-12 and abs(b - (0.2 + half)) < 1e-12
    assert abs(c - (3.0 - half - 2 * math.pi)) < 1e-12 and abs(d - (-3.1 + half)) < 1e-12
    assert _windows({1: {0: (np.zeros(0), np.zeros(0))}}, (1,), half) is None  # no roots
    many = {3: {0: (np.linspace(-3.0, 3.0, 12), np.zeros(12))}}
    assert _windows(many, (3,), half) is None  # most of the circle: a whole scan


def test_the_compiled_searches_count_the_extremals_they_integrate():
    # solve_pairs adds its Newton's integrations to the problem's count: a start on a root
    # costs one evaluation; one whose pass never arrives one per pass (cheap, careful)
    problem = _moving_problem()
    best = solve_auto(problem).best
    h_scale = max(abs(v) for v in hamiltonian_range(problem))
    before = problem.evaluations
    solve_pairs(problem, np.array([[best.h0, best.psi0]]), h_scale, tol=1.0)
    assert problem.evaluations - before == 1
    before = problem.evaluations
    with problem.cost_limit(1e-6):
        solve_pairs(problem, np.array([[best.h0, best.psi0]]), h_scale)
    assert problem.evaluations - before == 2
    before = problem.evaluations
    found = solve_pairs(problem, np.array([[best.h0, best.psi0 + 1e-4]]), h_scale, tol=1e-9)
    assert found[0] is not None
    assert problem.evaluations - before >= 3  # the start, a Jacobian's two differences, ...


def test_a_start_that_is_not_careful_gets_the_cheap_pass_only():
    # grid_roots' fallback starts (the roots with the smallest transversality errors) get the
    # cheap Newton pass only: a start whose pass never arrives then costs one extremal
    # instead of two (cheap, careful), and a start near a root still converges
    problem = _moving_problem()
    best = solve_auto(problem).best
    h_scale = max(abs(v) for v in hamiltonian_range(problem))
    start = np.array([[best.h0, best.psi0]])
    with problem.cost_limit(1e-6):  # nothing arrives
        for careful, cost in ((np.array([True]), 2), (np.array([False]), 1)):
            before = problem.evaluations
            assert solve_pairs(problem, start, h_scale, careful=careful)[0] is None
            assert problem.evaluations - before == cost
    near = np.array([[best.h0, best.psi0 + 1e-4]])
    cheap = solve_pairs(problem, near, h_scale, tol=1e-9, careful=np.array([False]))[0]
    assert cheap is not None and cheap.miss <= 1e-6 * problem.distance


def test_the_answer_does_not_depend_on_the_threads():
    # the Newton starts go to whichever thread is free, so which starts have finished when
    # another begins varies; the answer must not (bit for bit, one thread or two, run again)
    sc = tfopt.load_scenario(EXAMPLES / "moving_target_simplified.toml")
    answers = set()
    try:
        for threads in (1, 2, 2, 2, 1):
            set_batch_threads(threads)
            best = solve_auto(ShootingProblem.from_scenario(sc)).best
            answers.add((best.cost, best.h0, best.psi0))
    finally:
        set_batch_threads(BATCH_THREADS)
    assert len(answers) == 1


def test_newton_starts_dearer_than_the_bound_are_dropped_without_losing_the_optimum():
    # grid_roots' cost_limit: on the moving example several starts lead to the roots
    # costing about 5 % more than the two-leg bound; dropping them keeps the optimum, which
    # costs less than the bound (an upper bound of J*)
    import tfopt.solvers.levels as levels

    sc = tfopt.load_scenario(EXAMPLES / "moving_target_simplified.toml")
    problem = ShootingProblem.from_scenario(sc)
    bound = problem.cost_bound
    with problem.cost_limit(bound * 1.1):
        every, info_all = levels.grid_roots(problem)
        cheap, info = levels.grid_roots(problem, cost_limit=bound)
    assert info_all["newton_starts_too_costly"] == 0
    assert info["newton_starts_too_costly"] >= 1
    assert info["newton_starts"] < info_all["newton_starts"]
    best_all = min(ev.cost for ev in every)
    assert best_all < bound
    assert min(ev.cost for ev in cheap) == best_all
    assert any(ev.cost > 1.02 * bound for ev in every)  # what was dropped: the dearer roots
    # the whole solve, with and without the limit, gives the same answer
    with_limit = solve_auto(ShootingProblem.from_scenario(sc)).best
    saved = levels.SEED_SLACK
    try:
        levels.SEED_SLACK = math.inf
        without = solve_auto(ShootingProblem.from_scenario(sc)).best
    finally:
        levels.SEED_SLACK = saved
    assert (with_limit.cost, with_limit.h0, with_limit.psi0) == (without.cost, without.h0,
                                                                 without.psi0)


def test_extremals_that_spin_near_h_equal_l_are_singular_not_arrivals():
    # At the top of the range of H0, just below L0, the Legendre-Clebsch margin
    # H_psi,psi = -V mu (n . a) vanishes with mu = (H - L) / n . F, and the heading spins: an
    # RK4 step at the scan's step turns it by radians. The passes such an integration reports
    # right after the start (a miss of about the whole distance, its sign at random from one
    # heading to the next) are no extremals, and on the moving example they were a third of
    # the search. They are singular; every extremal that arrives turned by at most MAX_TURN
    # in a step
    problem = _moving_problem()
    top = hamiltonian_range(problem)[1]
    assert top > 0.99 * problem.L0
    steps = problem._stepping(COARSE_STEP)
    rows = int((steps.t_max - problem.t0) / steps.dt) + 8
    statuses = []
    for psi0 in np.linspace(-math.pi, math.pi, 120, endpoint=False):
        traj = np.empty((rows, NROW))
        status, n, _ = shoot(np.array([problem.x0, problem.y0, top, psi0, 0.0]), problem.t0,
                             steps, problem.dynamics, problem.fields, problem.goal, traj,
                             np.empty((BRANCHES, NROW)), 0)
        if status == STATUS_ARRIVED:
            assert np.abs(np.diff(traj[:n, ROW.psi])).max() <= MAX_TURN
        statuses.append(int(status))
    assert statuses.count(STATUS_SINGULAR) >= 10
    assert STATUS_ARRIVED in statuses


@pytest.mark.parametrize("name", ["hill", "moving_target_simplified", "jacksboro"])
def test_a_pass_is_the_root_of_the_range_rate_on_partial_rk4_steps(name):
    # the pass located from the step's Hermite (then Newton and secant steps) against
    # brentq on the same partial steps, from the step's start; and it is a closest approach
    from tfopt.core.optimality import reduced_rhs

    problem = ShootingProblem.from_scenario(tfopt.load_scenario(EXAMPLES / f"{name}.toml"))
    best = solve_auto(problem).best
    steps = problem._stepping(COARSE_STEP)
    rows = int((steps.t_max - problem.t0) / steps.dt) + 8
    target = problem.goal.target
    dyn, fld = problem.dynamics, problem.fields
    for dpsi in (0.0, 0.01, -0.02):
        traj = np.empty((rows, NROW))
        status, n, _ = shoot(np.array([problem.x0, problem.y0, best.h0, best.psi0 + dpsi, 0.0]),
                             problem.t0, steps, dyn, fld, problem.goal, traj,
                             np.empty((BRANCHES, NROW)), 0)
        assert status == STATUS_ARRIVED
        t, st, tp = traj[n - 2, ROW.t], traj[n - 2, ROW.x:].copy(), traj[n - 1, ROW.t]
        k1 = np.empty(st.size)
        reduced_rhs(t, st, dyn.V, dyn.K, dyn.eom, fld, k1)
        step = (t, st, k1, dyn, fld, target)
        root = scipy.optimize.brentq(lambda tau, s=step: _partial_step(tau, *s)[2], 0.0,
                                     steps.dt, xtol=1e-14)
        assert tp - t == pytest.approx(root, abs=1e-11 * steps.dt)
        rx, ry, _ = _partial_step(tp - t, *step)
        np.testing.assert_allclose(traj[n - 1, ROW.x:ROW.y + 1],
                                   [rx + target[0] + target[2] * tp,
                                    ry + target[1] + target[3] * tp],
                                   rtol=0, atol=1e-9 * problem.distance)
        dist = [math.hypot(*_partial_step(tau, *step)[:2])
                for tau in np.linspace(0, steps.dt, 41)]
        assert math.hypot(rx, ry) <= min(dist) + 1e-9 * problem.distance


@pytest.mark.parametrize("name", ["hill_wind_clockwise", "moving_target_tangent", "jacksboro"])
def test_the_integration_loop_takes_the_rk4_step(name):
    # shoot runs the RK4 stages in its own loop (rk4_stage, so that the field's reference
    # counts are pruned): every step it records is rk4_step from the row before
    from tfopt.core.optimality import reduced_rhs
    from tfopt.core.shooting import rk4_step

    problem = ShootingProblem.from_scenario(tfopt.load_scenario(EXAMPLES / f"{name}.toml"))
    best = solve_auto(problem).best
    steps = problem._stepping(COARSE_STEP)
    dyn, fld = problem.dynamics, problem.fields
    traj = np.empty((int((steps.t_max - problem.t0) / steps.dt) + 8, NROW))
    _, n, _ = shoot(np.array([problem.x0, problem.y0, best.h0, best.psi0, 0.0]), problem.t0,
                    steps, dyn, fld, problem.goal, traj, np.empty((BRANCHES, NROW)), -1)
    assert n > 20
    k1, out, dout = np.empty(5), np.empty(5), np.empty(5)
    checked = 0
    for i in range(n - 1):
        t, st = traj[i, ROW.t], traj[i, ROW.x:].copy()
        if traj[i + 1, ROW.t] - t != pytest.approx(steps.dt, rel=1e-12):
            continue  # (a last, shorter step to t_max)
        reduced_rhs(t, st, dyn.V, dyn.K, dyn.eom, fld, k1)
        rk4_step(t, st, steps.dt, dyn, fld, k1, out, dout)
        np.testing.assert_allclose(traj[i + 1, ROW.x:], out, rtol=1e-10, atol=1e-10)
        checked += 1
    assert checked >= n - 2


@hypothesis.settings(max_examples=300, deadline=None, derandomize=True)
@hypothesis.given(
    headings=strategies.lists(
        strategies.one_of(strategies.floats(-10.0, 10.0),
                          strategies.sampled_from([math.pi, -math.pi, 0.0, math.nan])),
        max_size=6),
    psi=strategies.floats(-10.0, 10.0))
def test_nearest_heading_is_numpy_s_argmin_of_the_wrapped_gaps(headings, psi):
    # the plain-float search of the curves' bookkeeping against the numpy formula it
    # replaced: the same index (ties and NaN gaps as argmin) and the same gap, bit for bit
    from tfopt.solvers.roots import nearest, wrap

    pa = np.array(headings, float)
    gaps = np.abs(np.remainder(pa - psi + math.pi, 2 * math.pi) - math.pi)
    i, gap = nearest(pa, psi)
    if pa.size == 0:
        assert (i, gap) == (-1, math.inf)
        return
    assert i == int(np.argmin(gaps))
    assert gap == gaps[i] or (math.isnan(gap) and math.isnan(gaps[i]))
    assert wrap(float(pa[0] - psi)) == wrap(np.array([pa[0] - psi]))[0] or math.isnan(pa[0])


def _partial_step(tau, t, st, k1, dyn, fld, target):
    """The position relative to the target after an RK4 step of tau from (t, st), and the
    range rate there: ``(rx, ry, range rate)``."""
    from tfopt.core.shooting import rk4_step

    out, dout = np.empty(st.size), np.empty(st.size)
    rk4_step(t, st, tau, dyn, fld, k1, out, dout)
    rx = out[0] - (target[0] + target[2] * (t + tau))
    ry = out[1] - (target[1] + target[3] * (t + tau))
    return rx, ry, rx * (dout[0] - target[2]) + ry * (dout[1] - target[3])


def test_illinois_gives_up_on_a_jump_of_the_miss_only_when_asked():
    # a bracket of the moving example's scan (120 headings at 9 levels of H0, level 7) over
    # which the miss changes sign across a jump (a pass of the target vanishing): no root
    problem = _moving_problem()
    h0, lo, hi, mlo, mhi = (-0.29361733504139664, -0.7395832705325969, -0.7379470243588524,
                            -81.5470246606437, 302.2445569660416)
    args = (np.array([h0]), [lo], [hi], [mlo], [mhi], [0], 1e-12, 1e-9 * problem.distance, 60)
    plain, rows, n_plain = bracketed_headings(*args, False, *_kernel_args(problem)[:5])
    given_up, _, n_jumps = bracketed_headings(*args, True, *_kernel_args(problem)[:5])
    assert lo <= plain[0] <= hi  # converged onto the jump ...
    assert abs(rows[0, SUMMARY_COLUMNS.index("miss")]) > 0.01 * problem.distance  # no root
    assert np.isnan(given_up[0]) and n_jumps < n_plain  # ... given up early when asked
