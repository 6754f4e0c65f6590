"""The compiled collocation NLP against CasADi's: the same NLP, so the same numbers.

:mod:`tfopt.solvers.compiled_nlp` writes the Hermite-Simpson structure by hand (defects,
objective, their Jacobian, the Hessian of the Lagrangian, by the chain rule through the scaled
unknowns and T) around CasADi-generated point physics. CasADi's own NLP
(:func:`tfopt.solvers.transcription._solver`, algorithmic differentiation of the whole graph)
is the independent reference: every callback must agree with it at arbitrary points, and IPOPT
must take the same path on both.
"""

from __future__ import annotations

import numpy as np
import pytest

import tfopt
from tfopt.collocation import scaled_start_and_bounds
from tfopt.problem import ShootingProblem
from tfopt.solvers import transcription as tr

from .test_long_blocks import ROUTE

HILLS = [{"x": 500.0, "y": 1000.0, "height": 300.0, "area": 1.0e5},
         {"x": 800.0, "y": 600.0, "height": 150.0, "area": 4.0e4}]
WINDY = {  # every term of the point physics: hills, uniform wind, shear, a vortex, threats
    "units": "ft", "vehicle": {"speed": 100.0, "eom": "tangent"}, "cost": {"K": 0.01},
    "start": {"x": 500.0, "y": 1800.0}, "target": {"x": 700.0, "y": 200.0},
    "terrain": {"hills": HILLS},
    "wind": {"uniform": [5.0, -3.0], "gradient": [[0.002, -0.001], [0.0005, 0.001]],
             "vortices": [{"x": 500.0, "y": 1000.0, "strength": 20.0, "area": 5.0e5,
                           "direction": "clockwise"}]},
    "threats": [{"x": 600.0, "y": 900.0, "height": 200.0, "area": 2.0e4},
                {"x": 350.0, "y": 700.0, "height": 100.0, "area": 3.0e4}],
}
MOVING = {  # the timed NLP: a moving target and moving threats, simplified EOM
    **WINDY, "vehicle": {"speed": 100.0, "eom": "simplified"},
    "target": {"x": 900.0, "y": 200.0, "speed": 30.0, "heading_deg": 180.0},
    "threats": [{"x": 600.0, "y": 100.0, "height": 400.0, "area": 2.0e4, "speed": 20.0,
                 "heading_deg": 135.0},
                {"x": 600.0, "y": 400.0, "height": 400.0, "area": 2.0e4, "speed": 10.0,
                 "heading_deg": 135.0}],
}
CASES = {"Jacksboro DEM, tangent": ROUTE, "hills, wind, threats, tangent": WINDY,
         "moving target and threats, simplified": MOVING}
N = 32
# both sides evaluate the same expressions in a different order: agreement to rounding
RTOL = 1e-10


def _nlp_inputs(problem, seed):
    """A perturbed straight-line point of the NLP, its parameters and multipliers."""
    rng = np.random.default_rng(seed)
    M = 2 * N + 1
    s = np.linspace(0.0, 1.0, M)
    tx, ty = problem.target[:2]
    xs = problem.x0 + s * (tx - problem.x0)
    ys = problem.y0 + s * (ty - problem.y0)
    psi = np.full(M, np.arctan2(ty - problem.y0, tx - problem.x0)) + rng.normal(0, 0.3, M)
    w, _, _ = scaled_start_and_bounds(problem, xs, ys, psi, 1.2 * problem.distance / problem.V)
    w[:2 * M] += rng.normal(0, 0.01, 2 * M)
    fld = problem.fields
    windows = np.zeros((tr.WINDOW_NUMBERS, M))
    if fld.dem is not None:
        D = problem.distance
        _, _, _, windows = tr._windows(fld.dem, problem.x0 + D * w[:M],
                                       problem.y0 + D * w[M:2 * M])
    slots = tr.threat_slots(fld.threats.shape[0])
    D = problem.distance
    tx, ty, vx, vy = problem.target
    g = np.concatenate([[problem.x0, problem.y0, tx, ty, D, D / problem.V,
                         problem.direct_cost, vx, vy, problem.t0],
                        tr._threat_numbers(fld.threats, slots)])
    lam = rng.normal(0, 1.0, 4 * N + 4)
    return w, windows, g, slots, lam


def _casadi_side(problem, slots, w, windows, g, sigma, lam):
    import casadi as ca

    fld = problem.fields
    key = (N, problem.eom, float(problem.V), float(problem.K), tr._fields_key(fld),
           fld.dem is not None, slots, 1e-6, 1e-5, bool(np.any(fld.threats[:, 4:6])))
    solver = tr._solver(*key)
    p = np.concatenate([windows.ravel(order="F"), g])
    f, grad = (np.asarray(v).ravel() for v in solver.get_function("nlp_grad_f")(w, p))
    gv, jac = solver.get_function("nlp_jac_g")(w, p)
    hess = ca.DM(solver.get_function("nlp_hess_l")(w, p, sigma, lam)).full()
    return {"f": float(f[0]), "grad_f": grad, "g": np.asarray(gv).ravel(),
            "jac_g": ca.DM(jac).full(), "hess_l": np.tril(hess + np.triu(hess, 1).T)}


@pytest.mark.parametrize("case", list(CASES))
def test_every_callback_matches_casadis_nlp(case):
    problem = ShootingProblem.from_scenario(tfopt.scenario_from_dict(CASES[case]))
    w, windows, g, slots, lam = _nlp_inputs(problem, 1)
    ours = tr.compiled_for(problem).evaluate(w, windows.ravel(order="F"), g[:tr.GLOBALS],
                                             g[tr.GLOBALS:], tr._point_numbers(problem), 0.7,
                                             lam)
    ref = _casadi_side(problem, slots, w, windows, g, 0.7, lam)
    for name in ("f", "grad_f", "g", "jac_g", "hess_l"):
        a, b = np.asarray(ours[name]), np.asarray(ref[name])
        scale = max(float(np.max(np.abs(b))), 1e-300)
        assert float(np.max(np.abs(a - b))) <= RTOL * scale, (case, name)
    # the test can tell: the Hessian's time terms and the wind's terms are not trivial here
    assert np.count_nonzero(ref["hess_l"]) > 6 * (2 * N + 1)


@pytest.mark.parametrize("case", ["Jacksboro DEM, tangent",
                                  "moving target and threats, simplified"])
def test_ipopt_takes_the_same_path_on_both(case, monkeypatch):
    problem = ShootingProblem.from_scenario(tfopt.scenario_from_dict(CASES[case]))
    tx, ty = problem.target[:2]
    line = np.column_stack([np.linspace(problem.x0, tx, 20), np.linspace(problem.y0, ty, 20)])
    compiled = tr.transcribe(problem, line, n_intervals=64)
    monkeypatch.setattr(tr, "use_compiled", lambda: False)
    reference = tr.transcribe(problem, line, n_intervals=64)
    assert compiled.success and reference.success
    assert compiled.cost == pytest.approx(reference.cost, rel=1e-8)
    assert compiled.rounds == reference.rounds
    assert abs(compiled.iterations - reference.iterations) <= 1
    gap = np.max(np.hypot(compiled.x - reference.x, compiled.y - reference.y))
    assert gap <= 1e-5 * problem.distance


def test_a_failed_build_warns_and_leaves_casadis_nlp(tmp_path, monkeypatch):
    # no working compiler (and an empty cache): the transcription warns once and still
    # solves, through CasADi's NLP, to what the compiled NLP gives
    from tfopt.solvers import compiled_nlp

    spec = {**WINDY, "terrain": {"hills": [{"x": 510.0, "y": 990.0, "height": 290.0,
                                            "area": 1.1e5}]}}  # (a physics of its own)
    problem = ShootingProblem.from_scenario(tfopt.scenario_from_dict(spec))
    tx, ty = problem.target[:2]
    line = np.column_stack([np.linspace(problem.x0, tx, 20), np.linspace(problem.y0, ty, 20)])
    monkeypatch.setenv(compiled_nlp.ENV_CACHE, str(tmp_path / "cache"))
    monkeypatch.setattr(compiled_nlp.tempfile, "gettempdir", lambda: str(tmp_path / "tmp"))
    monkeypatch.setattr(compiled_nlp, "_compiler", lambda: "false")
    with pytest.warns(RuntimeWarning, match="compiling the collocation NLP failed"):
        fallback = tr.transcribe(problem, line, n_intervals=64)
    assert tr.compiled_for(problem) is None  # (remembered: no second attempt, no warning)
    monkeypatch.undo()
    tr._UNBUILT.clear()
    compiled = tr.transcribe(problem, line, n_intervals=64)
    assert fallback.success and compiled.success
    assert fallback.cost == pytest.approx(compiled.cost, rel=1e-8)


def test_options_ipopt_refuses_raise_instead_of_being_dropped():
    # a misspelled option, or one of the wrong type (IPOPT's max_iter is an integer), would
    # otherwise be ignored by IPOPT with a line on its output and the solve run on defaults
    problem = ShootingProblem.from_scenario(tfopt.scenario_from_dict(WINDY))
    w, windows, g, slots, _ = _nlp_inputs(problem, 2)
    nlp = tr.compiled_for(problem)
    lo, hi = np.full(w.size, -np.inf), np.full(w.size, np.inf)
    args = (w, lo, hi, windows.ravel(order="F"), g[:tr.GLOBALS], g[tr.GLOBALS:],
            tr._point_numbers(problem), (None, None))
    for bad in ({"ipopt.max_iter": 3.0}, {"ipopt.no_such_option": 1}):
        with pytest.raises(ValueError, match="IPOPT refused an option"):
            nlp.solve(*args, bad)
    assert nlp.solve(*args, {"ipopt.max_iter": np.int64(3)})[3]["iter_count"] == 3
    with pytest.raises(ValueError, match="windows"):
        nlp.solve(w, lo, hi, windows.ravel(order="F")[:-1], *args[4:])


def test_a_temporary_folder_others_may_write_is_not_used(tmp_path, monkeypatch):
    # the fallback for an unwritable cache: a library planted in a folder that another user
    # can write would run in this process
    import os

    from tfopt.solvers import compiled_nlp

    monkeypatch.setattr(compiled_nlp.tempfile, "gettempdir", lambda: str(tmp_path))
    folder = tmp_path / f"tfopt-nlp-{os.getuid()}"
    assert compiled_nlp._private_temporary_folder() == folder  # created, 0700
    assert folder.stat().st_mode & 0o777 == 0o700
    folder.chmod(0o777)
    assert compiled_nlp._private_temporary_folder() is None
