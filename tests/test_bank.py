"""Bank-limited plans (tfopt.flight.bank) against closed forms, tfopt's kernels and themselves.

* Dubins (L. E. Dubins, Am. J. Math. 79(3), 1957, 497-516): with the path's curvature at most
  1/R, the shortest path from a given position and heading to a point outside both turn
  circles (free final heading) turns at the full rate and then flies straight (CS). On flat
  terrain without wind and with K = 0, J is the flight time, the length over V; a
  coordinated level turn at bank phi turns at g tan(phi) / V, so R = V^2 / (g tan phi_max).
  The length, in complex notation z = x + i y (x north, y east; heading psi flies
  V e^{i psi}): turning with sense s (+1: psi increasing) from z0 at psi0, the circle's
  centre is C = z0 + i s R e^{i psi0} and the position on it C - i s R e^{i psi}. Leaving it
  at psi_T and flying l straight reaches Q = C + e^{i psi_T} (l - i s R): so
  l = sqrt(d_c^2 - R^2) with d_c = |Q - C|, psi_T = arg(Q - C) + s atan2(R, l), the turn
  theta = s (psi_T - psi0) mod 2 pi and the length R theta + l; the shorter sense wins.
* A moving target Q(t) (flat, no wind, K = 0): the minimum time is the first T at which the
  Dubins length to Q(T) equals V T (before it the target is out of reach, at it on the
  reachable set's boundary).
* The paper's hill (tests/conftest.py PAPER_HILL): a limit the plan never reaches leaves the
  unconstrained extremal's J; a tighter limit admits a subset of the paths, so J cannot fall.
* tfopt's compiled kernels (tfopt.core) recompute the EOM and J from the returned samples,
  independently of the CasADi formulas; the bank is recomputed from the heading samples.
"""

import math
from types import SimpleNamespace

import numpy as np
import pytest
from scipy.optimize import brentq

import tfopt
from tfopt.core.eom import EOM_SIMPLIFIED, EOM_TANGENT, velocity
from tfopt.core.fields import cost_rate, make_fields, terrain, wind
from tfopt.flight.bank import Counts, bank_limited, field_parameters, point_function
from tfopt.flight.kinematics import gravity
from tfopt.problem import ShootingProblem
from tfopt.scenario import model
from tfopt.solvers.auto import solve_auto

from .conftest import PAPER_HILL, scenario

V_FT_S = 100.0
# measured at the default 121 knots: Dubins within 2.1e-7, the hill's unconstrained J within
# 5e-10, the tangent-plane Jacksboro DEM within 6e-9
DUBINS_RTOL = 1e-6
UNCONSTRAINED_RTOL = 1e-7
# the bank limit holds exactly at the knots (IPOPT's final point is projected on the bounds)
# and the heading is quadratic between them: only rounding is left
BANK_TOL_DEG = 1e-6
KERNEL_RTOL = 1e-12  # the same formulas in CasADi and in tfopt's kernels
MISS_RTOL = 1e-9  # of the start-target distance

FLAT = {**PAPER_HILL, "cost": {"K": 0.0}, "terrain": {"hills": []}}


def turn_radius(max_bank_deg, units="ft"):
    return V_FT_S ** 2 / (gravity(units) * math.tan(math.radians(max_bank_deg)))


def dubins_cs(start, psi0, target, R):
    """``(length, sense)`` of the shorter turn-then-straight path (see the docstring)."""
    z0, q = complex(*start), complex(*target)
    best = (math.inf, 0)
    for s in (1, -1):
        centre = z0 + 1j * s * R * complex(math.cos(psi0), math.sin(psi0))
        dc = abs(q - centre)
        assert dc > R, "the CS closed form needs the target outside both turn circles"
        ell = math.sqrt(dc * dc - R * R)
        psi_t = math.atan2((q - centre).imag, (q - centre).real) + s * math.atan2(R, ell)
        theta = (s * (psi_t - psi0)) % (2.0 * math.pi)
        best = min(best, (R * theta + ell, s))
    return best


def bank_from_headings(tr, units="ft"):
    """Bank from the heading samples alone: forward differences of the heading (each one
    the turn rate at some instant of its step), phi = atan(V psi_dot / g)."""
    rate = np.diff(np.unwrap(np.radians(tr["heading_deg"]))) / np.diff(tr["t"])
    return np.degrees(np.arctan(V_FT_S * rate / gravity(units)))


def kernel_cost(sc, tr, known_at=0.0):
    """J of the samples by the transcription's Simpson rule, with tfopt's own cost rate."""
    fld = model.field_arrays(sc, known_at)
    L = np.array([cost_rate(x, y, t, sc.cost.K, fld)
                  for x, y, t in zip(tr["x"], tr["y"], tr["t"])])
    h = (tr["t"][-1] - tr["t"][0]) / ((len(L) - 1) // 2)
    return h / 6 * np.sum(L[0:-1:2] + 4 * L[1::2] + L[2::2])


def meets(sc, b):
    tg = sc.target
    tx, ty = np.array([tg.x, tg.y]) + np.array(tg.velocity) * b.final_time
    d = math.hypot(tg.x - sc.start.x, tg.y - sc.start.y)
    return math.hypot(b.trajectory["x"][-1] - tx, b.trajectory["y"][-1] - ty) <= MISS_RTOL * d


@pytest.fixture(scope="module")
def flat():
    sc = scenario(FLAT)
    return sc, tfopt.solve(sc)


@pytest.mark.parametrize("heading_deg, max_bank_deg", [(-45.0, 20.0), (-135.0, 30.0),
                                                       (180.0, 30.0)])
def test_turn_then_straight_is_dubins(flat, heading_deg, max_bank_deg):
    sc, res = flat
    psi0 = math.radians(heading_deg)
    length, sense = dubins_cs((sc.start.x, sc.start.y), psi0, (sc.target.x, sc.target.y),
                              turn_radius(max_bank_deg))
    b = bank_limited(sc, res, max_bank_deg, initial_heading_deg=heading_deg)
    assert b.success and b.active
    assert b.cost == pytest.approx(length / V_FT_S, rel=DUBINS_RTOL)
    assert b.final_time == pytest.approx(b.cost, rel=1e-12)  # K = 0: J is the time
    tr = b.trajectory
    assert math.remainder(tr["heading_deg"][0] - heading_deg, 360.0) == pytest.approx(
        0.0, abs=1e-9)
    # it turns the way the closed form does, at the limit
    assert np.sign(tr["heading_deg"][2] - tr["heading_deg"][0]) == sense
    assert np.abs(tr["bank_deg"][:3]) == pytest.approx(max_bank_deg, rel=1e-9)
    assert meets(sc, b)


def test_moving_target_is_met_at_the_dubins_time(flat):
    sc = scenario(FLAT, target={"x": 900.0, "y": 200.0, "speed": 30.0, "heading_deg": 180.0})
    res = tfopt.solve(sc)
    heading_deg, max_bank_deg = -45.0, 20.0
    R = turn_radius(max_bank_deg)
    start = (sc.start.x, sc.start.y)
    vt = np.array(sc.target.velocity)

    def gap(T):
        q = np.array([sc.target.x, sc.target.y]) + vt * T
        return dubins_cs(start, math.radians(heading_deg), q, R)[0] - V_FT_S * T

    grid = np.linspace(1e-3, 60.0, 601)
    first = int(np.flatnonzero(np.array([gap(T) for T in grid]) <= 0.0)[0])
    T_star = brentq(gap, grid[first - 1], grid[first], xtol=1e-12)
    b = bank_limited(sc, res, max_bank_deg, initial_heading_deg=heading_deg)
    assert b.success and b.active
    assert b.final_time == pytest.approx(T_star, rel=DUBINS_RTOL)
    assert b.cost == pytest.approx(T_star, rel=DUBINS_RTOL)
    assert meets(sc, b)


@pytest.fixture(scope="module")
def hill():
    sc = scenario()
    return sc, tfopt.solve(sc)


def test_a_limit_the_plan_never_reaches_costs_nothing(hill):
    sc, res = hill
    needed = float(np.abs(res.trajectory["bank_deg"]).max())
    b = bank_limited(sc, res, needed + 5.0)
    assert b.success and not b.active
    assert b.cost == pytest.approx(res.cost, rel=UNCONSTRAINED_RTOL)
    assert abs(b.limit_cost) <= UNCONSTRAINED_RTOL * res.cost
    assert np.abs(bank_from_headings(b.trajectory)).max() < needed + 5.0


def test_tighter_limits_cost_more_and_are_never_exceeded(hill):
    sc, res = hill
    assert np.abs(res.trajectory["bank_deg"]).max() > 25.0  # so that every limit binds
    costs = [res.cost]
    for limit in (25.0, 15.0, 10.0):
        b = bank_limited(sc, res, limit)
        assert b.success and b.active, (limit, b.message)
        flown = np.abs(bank_from_headings(b.trajectory))
        assert flown.max() <= limit + BANK_TOL_DEG
        assert np.abs(b.trajectory["bank_deg"]).max() <= limit + BANK_TOL_DEG
        assert b.limit_cost == pytest.approx(b.cost - res.cost, abs=1e-12)
        assert b.cost == pytest.approx(kernel_cost(sc, b.trajectory), rel=KERNEL_RTOL)
        assert meets(sc, b)
        costs.append(b.cost)
    assert costs[1] >= costs[0] * (1 - UNCONSTRAINED_RTOL)
    assert costs[1] < costs[2] < costs[3]


def test_tangent_plane_in_wind_and_the_kernels_agree():
    """The hill in a circulating wind, tangent-plane EOM: the path flown at airspeed V
    through tfopt's EOM kernel, J by tfopt's cost kernel."""
    sc = tfopt.load_scenario("examples/hill_wind_clockwise.toml")
    res = tfopt.solve(sc)
    loose = bank_limited(sc, res, 80.0)
    assert loose.cost == pytest.approx(res.cost, rel=UNCONSTRAINED_RTOL)
    b = bank_limited(sc, res, 15.0)
    assert b.success and b.active and b.cost > res.cost * (1 + 1e-3)
    assert np.abs(bank_from_headings(b.trajectory)).max() <= 15.0 + BANK_TOL_DEG
    assert b.cost == pytest.approx(kernel_cost(sc, b.trajectory), rel=KERNEL_RTOL)


EVERYTHING = make_fields(base=12.0, hills=[[500, 1000, 300, 1e5], [200, 300, -80, 4e4]],
                         threats=[[600, 100, 400, 2e4, -14.1, 14.1]], wind_uniform=(3.0, -2.0),
                         wind_gradient=((0.001, -0.002), (0.0005, 0.003)),
                         vortices=[[500, 1000, 20, 5e5, 1.0], [100, 200, 5, 1e5, -1.0]])


@pytest.mark.parametrize("eom", [EOM_TANGENT, EOM_SIMPLIFIED])
def test_point_function_is_tfopts_physics(eom):
    V, K = 100.0, 0.3
    fn = point_function(eom, Counts.of(EVERYTHING))
    p = field_parameters(V, K, EVERYTHING)
    rng = np.random.default_rng(3)
    for x, y, psi, t in rng.uniform([0, 0, -4, 0], [1000, 2000, 4, 20], size=(25, 4)):
        fx, fy = terrain(x, y, EVERYTHING)[1:3]
        u, v = wind(x, y, EVERYTHING)[:2]
        xdot, ydot, L = (float(a) for a in fn(x, y, psi, t, p, np.zeros(3)))
        assert (xdot, ydot) == pytest.approx(velocity(eom, V, psi, fx, fy, u, v),
                                             rel=KERNEL_RTOL, abs=1e-12)
        assert L == pytest.approx(cost_rate(x, y, t, K, EVERYTHING), rel=KERNEL_RTOL)


def test_real_terrain_through_the_dem_interpolant():
    """Jacksboro (tangent plane over a DEM): the interpolant is tfopt's spline, so J by the
    kernels matches, and a limit above the plan's bank leaves its J."""
    sc = tfopt.load_scenario("examples/jacksboro.toml")
    res = tfopt.solve(sc)
    b = bank_limited(sc, res, 30.0)
    assert b.success and not b.active
    assert b.cost == pytest.approx(res.cost, rel=UNCONSTRAINED_RTOL)
    assert b.cost == pytest.approx(kernel_cost(sc, b.trajectory), rel=1e-10)
    assert meets(sc, b)


POPUP = {**PAPER_HILL, "threats": [{"x": 40.0, "y": 1000.0, "height": 300.0, "area": 3e4,
                                    "appears_at": 6.0}]}


def unconstrained_plan(sc, t0, position):
    """tfopt's plan from ``position`` at ``t0`` (the threats known then), as a plan's
    trajectory and cost."""
    problem = ShootingProblem.from_scenario(sc, t0=t0, position=position)
    outcome = solve_auto(problem, rng=np.random.default_rng(0), options=sc.solver)
    best = outcome.best
    status, rows = problem.trajectory(best.h0, best.psi0, best.branch)
    assert status == 0
    return SimpleNamespace(trajectory={"t": rows[:, 0], "x": rows[:, 1], "y": rows[:, 2],
                                       "heading_deg": np.degrees(rows[:, 4])},
                           cost=float(rows[-1, 5]), message=outcome.message)


def test_each_plan_can_be_limited_from_where_the_last_left_off():
    """A pop-up re-plan made from the bank-limited flight: the position and heading it has
    when the threat appears."""
    sc = tfopt.scenario_from_dict(POPUP)
    flown = tfopt.solve(sc)
    tp = flown.plans[1].time_made
    with pytest.raises(ValueError, match="several plans"):
        bank_limited(sc, flown, 15.0)
    first = bank_limited(sc, flown.plans[0], 15.0)
    x, y, heading_deg = first.state_at(tp)
    replan = unconstrained_plan(sc, tp, (x, y))
    second = bank_limited(sc, replan, 15.0, initial_heading_deg=heading_deg)
    assert first.success and second.success and second.active
    tr = second.trajectory
    assert (tr["t"][0], tr["x"][0], tr["y"][0]) == (tp, x, y)
    assert math.remainder(tr["heading_deg"][0] - heading_deg, 360.0) == pytest.approx(
        0.0, abs=1e-9)
    assert np.abs(bank_from_headings(tr)).max() <= 15.0 + BANK_TOL_DEG
    # the threat that popped up is in the second plan's cost, not in the first's
    assert second.cost == pytest.approx(kernel_cost(sc, tr, known_at=tp), rel=KERNEL_RTOL)
    assert first.cost == pytest.approx(kernel_cost(sc, first.trajectory), rel=KERNEL_RTOL)
    assert second.cost >= replan.cost * (1 - UNCONSTRAINED_RTOL)
    assert meets(sc, second)


@pytest.mark.parametrize("kwargs, field", [({"max_bank_deg": 0.0}, "max_bank_deg"),
                                           ({"max_bank_deg": 90.0}, "max_bank_deg"),
                                           ({"max_bank_deg": math.nan}, "max_bank_deg"),
                                           ({"initial_heading_deg": math.inf},
                                            "initial_heading_deg"),
                                           ({"nodes": 3}, "nodes")])
def test_bad_arguments_are_refused_by_name(hill, kwargs, field):
    sc, res = hill
    with pytest.raises(ValueError, match=field):
        bank_limited(sc, res, **{"max_bank_deg": 15.0, **kwargs})
