"""Solutions against closed forms, symmetries and their own claims."""

import math

import numpy as np
import pytest

import tfopt
from tfopt.core.eom import EOM_CODES
from tfopt.core.fields import make_fields
from tfopt.core.layout import STATUS_ARRIVED
from tfopt.problem import ShootingProblem
from tfopt.solvers import auto, polish
from tfopt.solvers.auto import solve_auto

from .conftest import PAPER_HILL, scenario
from .helpers import EXAMPLES, check_honest

COST_RTOL = 1e-8  # analytic cases: RK4 is exact to round-off on straight lines
ZERMELO_TIME_RTOL = 1e-7

FLAT = {k: v for k, v in PAPER_HILL.items() if k != "terrain"}


@pytest.mark.parametrize("eom", ["tangent", "simplified"])
@pytest.mark.parametrize("K, base", [(0.0, 0.0), (0.3, 40.0), (1.0, 25.0)])
def test_flat_terrain_no_wind_is_the_straight_line(eom, K, base):
    sc = scenario(FLAT, vehicle={"speed": 100.0, "eom": eom}, cost={"K": K},
                  terrain={"base": base})
    r = tfopt.solve(sc)
    D = 1600.0
    assert r.success
    assert r.final_time == pytest.approx(D / 100.0, rel=COST_RTOL)
    assert r.cost == pytest.approx((1 - K + K * base) * D / 100.0, rel=COST_RTOL)
    assert r.initial_heading_deg == pytest.approx(-90.0, abs=1e-6)
    np.testing.assert_allclose(r.trajectory["x"], 500.0, atol=1e-6)


def zermelo_closed_form(th0, thf, V, h):
    """x, y at th0 for a path ending at the origin with heading thf (Bryson & Ho, Applied
    Optimal Control, sec. 2.7)."""
    sec = 1 / math.cos(th0)
    secf = 1 / math.cos(thf)
    y = h * (secf - sec)
    x = 0.5 * h * (secf * (math.tan(thf) - math.tan(th0))
                   - math.tan(th0) * (secf - sec)
                   + math.log((math.tan(thf) + secf) / (math.tan(th0) + sec)))
    return x, y, (h / V) * (math.tan(th0) - math.tan(thf))


def zermelo_problem(x0, y0, V, shear):
    """Flat terrain, K = 0, simplified EOM, wind u = shear * y, target at the origin."""
    fld = make_fields(wind_gradient=((0.0, shear), (0.0, 0.0)))
    return ShootingProblem(V=V, K=0.0, eom=EOM_CODES["simplified"], fields=fld,
                           target=np.zeros(4), x0=x0, y0=y0)


@pytest.mark.parametrize("th0, thf", [(0.9, -0.6), (1.2, 0.1), (-0.4, -1.1)])
def test_zermelo_linear_shear_closed_form(th0, thf):
    """Every extremal found obeys the closed form, and the constructed one is among them."""
    V, h = 1.0, 4.0
    x0, y0, tf = zermelo_closed_form(th0, thf, V, h)
    problem = zermelo_problem(x0, y0, V, V / h)
    out = solve_auto(problem)
    assert out.success
    for ev in out.candidates:
        _, rows = problem.trajectory(ev.h0, ev.psi0, ev.branch)
        psi_f = rows[-1, 4]
        # the navigation law tan th = tan th0 - (V/h) t along the whole extremal, written as
        # sin th = cos th * T / sqrt(1 + T^2)-normalised so it holds through th = +-90 deg
        T = math.tan(ev.psi0) - V / h * rows[:, 0]
        law = (np.cos(rows[:, 4]) * T - np.sin(rows[:, 4])) / np.sqrt(1 + T * T)
        assert np.max(np.abs(law)) < 1e-7
        cx, cy, ctf = zermelo_closed_form(ev.psi0, psi_f, V, h)
        assert (cx, cy) == pytest.approx((x0, y0), abs=1e-6)
        assert ev.final_time == pytest.approx(ctf, rel=ZERMELO_TIME_RTOL)
    assert min(abs(ev.psi0 - th0) for ev in out.candidates) < 1e-7
    assert out.best.final_time <= tf * (1 + ZERMELO_TIME_RTOL)


def test_zermelo_betts_published_value():
    """Betts, Practical Methods for Optimal Control, Example 10.148: t_f = 5.26493205."""
    problem = zermelo_problem(3.5, -1.8, 1.0, -1.0)
    out = solve_auto(problem)
    assert out.success
    assert out.best.final_time == pytest.approx(5.26493205, abs=2e-7)


def mirrored(d, x_axis=500.0):
    """The scenario reflected in the line x = x_axis (north-south mirror)."""
    out = dict(d)
    flip = {"clockwise": "counterclockwise", "counterclockwise": "clockwise"}

    def pt(p):
        q = {**p, "x": 2 * x_axis - p["x"]}
        if "heading_deg" in p:
            q["heading_deg"] = 180.0 - p["heading_deg"]
        if "direction" in p:
            q["direction"] = flip[p["direction"]]
        return q

    out["start"], out["target"] = pt(d["start"]), pt(d["target"])
    out["terrain"] = {**d["terrain"], "hills": [pt(h) for h in d["terrain"]["hills"]]}
    out["threats"] = [pt(t) for t in d.get("threats", [])]
    w = d.get("wind", {})
    out["wind"] = {"uniform": [-w.get("uniform", [0, 0])[0], w.get("uniform", [0, 0])[1]],
                   "vortices": [pt(v) for v in w.get("vortices", [])]}
    return out


ASYMMETRIC = {
    **PAPER_HILL,
    "vehicle": {"speed": 100.0, "eom": "tangent"},
    "terrain": {"hills": [{"x": 560.0, "y": 1000.0, "height": 300.0, "area": 1e5},
                          {"x": 300.0, "y": 700.0, "height": 120.0, "area": 3e4}]},
    "threats": [{"x": 620.0, "y": 300.0, "height": 200.0, "area": 2e4}],
    "wind": {"uniform": [5.0, -4.0],
             "vortices": [{"x": 500.0, "y": 1000.0, "strength": 15.0, "area": 5e5,
                           "direction": "clockwise"}]},
}


def test_mirrored_scenarios_give_mirrored_paths():
    a = tfopt.solve(tfopt.scenario_from_dict(ASYMMETRIC))
    b = tfopt.solve(tfopt.scenario_from_dict(mirrored(ASYMMETRIC)))
    assert a.success and b.success
    assert b.cost == pytest.approx(a.cost, rel=1e-9)
    assert math.remainder(b.initial_heading_deg - (180.0 - a.initial_heading_deg), 360.0) == (
        pytest.approx(0.0, abs=1e-6))
    np.testing.assert_allclose(b.trajectory["x"], 1000.0 - a.trajectory["x"], atol=1e-6)
    np.testing.assert_allclose(b.trajectory["y"], a.trajectory["y"], atol=1e-6)


def test_tangent_plane_on_flat_terrain_equals_simplified():
    d = {**ASYMMETRIC, "terrain": {"base": 30.0}}
    d["target"] = {"x": 900.0, "y": 200.0, "speed": 10.0, "heading_deg": 180.0}
    d["threats"] = [{"x": 600.0, "y": 900.0, "height": 400.0, "area": 2e4, "speed": 20.0,
                     "heading_deg": 135.0}]
    a = tfopt.solve(scenario(d, vehicle={"speed": 100.0, "eom": "tangent"}))
    b = tfopt.solve(scenario(d, vehicle={"speed": 100.0, "eom": "simplified"}))
    assert a.success and b.success
    assert a.cost == pytest.approx(b.cost, rel=1e-12)
    for key in ("t", "x", "y", "heading_deg", "hamiltonian"):
        np.testing.assert_allclose(a.trajectory[key], b.trajectory[key], rtol=1e-10, atol=1e-9)


@pytest.mark.parametrize("example", ["hill", "hill_wind_clockwise", "hill_wind_counterclockwise",
                                     "moving_target_tangent", "moving_target_simplified"])
def test_examples_are_honest(example):
    r = tfopt.solve(tfopt.load_scenario(EXAMPLES / f"{example}.toml"))
    assert r.success
    check_honest(r)


def test_wind_direction_picks_the_side():
    """The paper's Fig. 5: the optimal path goes with the circulating wind."""
    cw = tfopt.solve(tfopt.load_scenario(EXAMPLES / "hill_wind_clockwise.toml"))
    ccw = tfopt.solve(tfopt.load_scenario(EXAMPLES / "hill_wind_counterclockwise.toml"))
    # clockwise about the hill (map view): from the east the vehicle passes south of it
    assert np.min(cw.trajectory["x"]) < 500.0 - 300 and np.max(cw.trajectory["x"]) <= 500.0 + 1
    assert np.max(ccw.trajectory["x"]) > 500.0 + 300
    # the same vehicle (tangent plane) without the wind
    no_wind = tfopt.solve(tfopt.load_scenario(EXAMPLES / "hill.toml").model_copy(
        update={"vehicle": tfopt.load_scenario(EXAMPLES / "hill_wind_clockwise.toml").vehicle}))
    assert no_wind.scenario["vehicle"]["eom"] == "tangent"
    assert cw.cost < no_wind.cost


def test_default_method_escapes_the_straight_line_trap(monkeypatch):
    problem = ShootingProblem.from_scenario(scenario())
    straight = problem.evaluate(0.0, -math.pi / 2)
    assert straight.status == STATUS_ARRIVED and abs(straight.miss) < 1e-9  # an extremal
    out = solve_auto(problem)
    assert out.best.cost < 0.7 * straight.cost
    # the straight extremal costs more than a two-leg path: it is cut short, and the two
    # around either side are left
    assert straight.cost > problem.cost_bound * (1 + auto.CUT_SLACK)
    assert len(out.candidates) == 2
    monkeypatch.setattr(auto, "CUT_SLACK", math.inf)  # without the cut, all three are found
    uncut = solve_auto(ShootingProblem.from_scenario(scenario()))
    assert uncut.info["extremals_found"] == 3  # over the top, and around either side
    # ... and the straight one, far costlier at the scan's step, is not re-solved
    assert uncut.info["extremals_not_resolved"] == 1 and len(uncut.candidates) <= 2
    monkeypatch.setattr(auto, "COARSE_COST_ERROR", math.inf)  # unless every root is
    monkeypatch.setattr(polish, "PREDICTION_SAFETY", math.inf)
    every = solve_auto(ShootingProblem.from_scenario(scenario()))
    assert len(every.candidates) == 3
    assert every.best.cost == pytest.approx(out.best.cost, rel=1e-9)


def test_paper_method_reproducible_from_seed():
    sc = scenario()
    a = tfopt.solve(sc, method="paper", seed=7)
    b = tfopt.solve(sc, method="paper", seed=7)
    assert a.to_dict()["trajectory"] == b.to_dict()["trajectory"]
    assert a.solver["plans"] [0]["ga_best_score"] == b.solver["plans"][0]["ga_best_score"]
    c = tfopt.solve(sc, method="paper", seed=8)
    assert c.solver["plans"][0]["ga_best_score"] != a.solver["plans"][0]["ga_best_score"]


def test_unknown_method_is_refused_with_the_valid_names():
    with pytest.raises(ValueError, match="auto, paper"):
        tfopt.solve(scenario(), method="newton")
