"""The reduced-order system against the full state-costate system, and its invariants."""

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from tfopt.core.fields import cost_rate, wind
from tfopt.core.optimality import costates, full_rhs, optimal_heading, terminal_hamiltonian
from tfopt.problem import ShootingProblem

from .conftest import scenario

# the reduced system is integrated with RK4 at 1/REFINE of the default step so that its
# truncation error (~1e-6 at the default step) stays far below what a wrong term would give
REFINE = 8
POSITION_TOL = 1e-8  # of the start-target distance, vs DOP853 at rtol 1e-12
HEADING_TOL = 1e-8  # rad
HAMILTONIAN_TOL = 1e-8  # of L at the start

BUSY = {
    "terrain": {"base": 5.0, "hills": [{"x": 500.0, "y": 1000.0, "height": 300.0, "area": 1e5},
                                       {"x": 100.0, "y": 1300.0, "height": 150.0,
                                        "area": 6e4}]},
    "threats": [{"x": 600.0, "y": 100.0, "height": 400.0, "area": 2e4, "speed": 20.0,
                 "heading_deg": 135.0},
                {"x": 300.0, "y": 900.0, "height": 200.0, "area": 3e4, "speed": 15.0,
                 "heading_deg": 40.0}],
    "wind": {"uniform": [4.0, -3.0],
             "vortices": [{"x": 500.0, "y": 1000.0, "strength": 20.0, "area": 5e5,
                           "direction": "clockwise"}]},
    "target": {"x": 900.0, "y": 200.0, "speed": 10.0, "heading_deg": 180.0},
}


def full_extremal(problem, h0, psi0, t_eval):
    """Integrate (x, y, lambda) with psi = argmin H from the reduced system's initial data."""
    lx, ly, _ = costates(problem.x0, problem.y0, problem.t0, h0, psi0, problem.V, problem.K,
                         problem.eom, problem.fields)
    out = np.empty(5)

    def rhs(t, s):
        full_rhs(t, s, problem.V, problem.K, problem.eom, problem.fields, out)
        return out.copy()

    sol = solve_ivp(rhs, (t_eval[0], t_eval[-1]), [problem.x0, problem.y0, lx, ly, 0.0],
                    t_eval=t_eval, rtol=1e-12, atol=1e-12, method="DOP853")
    assert sol.success
    return sol.y


@pytest.mark.parametrize("eom", ["tangent", "simplified"])
@pytest.mark.parametrize("h0, psi0", [(-0.05, -2.2), (0.02, -0.7), (-0.2, -1.2)])
def test_reduced_order_equals_full_costate_system(eom, h0, psi0):
    problem = ShootingProblem.from_scenario(scenario(vehicle={"speed": 100.0, "eom": eom},
                                                     **BUSY))
    problem.dt /= REFINE
    status, rows = problem.trajectory(h0, psi0)
    t = rows[:, 0]
    full = full_extremal(problem, h0, psi0, t)
    D = problem.distance
    np.testing.assert_allclose(rows[:, 1], full[0], atol=POSITION_TOL * D, rtol=0)
    np.testing.assert_allclose(rows[:, 2], full[1], atol=POSITION_TOL * D, rtol=0)
    psi_full = np.array([optimal_heading(x, y, lx, ly, problem.eom, problem.fields)
                         for x, y, lx, ly in full[:4].T])
    dpsi = np.angle(np.exp(1j * (rows[:, 4] - psi_full)))
    assert np.max(np.abs(dpsi)) < HEADING_TOL
    # H = L + lambda . F of the full system is the reduced system's state H
    out = np.empty(5)
    H_full = np.array([full_rhs(tt, s, problem.V, problem.K, problem.eom, problem.fields, out)
                       for tt, s in zip(t, full.T)])
    np.testing.assert_allclose(rows[:, 3], H_full, atol=HAMILTONIAN_TOL * problem.L0, rtol=0)
    np.testing.assert_allclose(rows[:, 5], full[4], rtol=1e-7)
    # the moving threats make H vary: the check above is not a constant against a constant
    assert np.ptp(H_full) > 100 * HAMILTONIAN_TOL * problem.L0


@pytest.mark.parametrize("eom", ["tangent", "simplified"])
def test_hamiltonian_constant_when_autonomous(eom):
    """Static threats and fixed target: the full system's H stays at H0 along the extremal."""
    busy = {k: v for k, v in BUSY.items() if k not in ("threats", "target")}
    busy["threats"] = [{**th, "speed": 0.0} for th in BUSY["threats"]]
    problem = ShootingProblem.from_scenario(scenario(vehicle={"speed": 100.0, "eom": eom},
                                                     **busy))
    h0 = -0.03
    _, rows = problem.trajectory(h0, -2.0)
    full = full_extremal(problem, h0, -2.0, rows[:, 0])
    out = np.empty(5)
    H_full = np.array([full_rhs(tt, s, problem.V, problem.K, problem.eom, problem.fields, out)
                       for tt, s in zip(rows[:, 0], full.T)])
    np.testing.assert_allclose(H_full, h0, atol=HAMILTONIAN_TOL * problem.L0, rtol=0)
    np.testing.assert_array_equal(rows[:, 3], h0)


@pytest.mark.parametrize("eom", ["tangent", "simplified"])
def test_terminal_hamiltonian_is_transversality(eom):
    """H(tf) from eqs. 23/63 satisfies H = lambda . v_T with lambda from that same H."""
    problem = ShootingProblem.from_scenario(scenario(vehicle={"speed": 100.0, "eom": eom},
                                                     **BUSY))
    rng = np.random.default_rng(4)
    for x, y, t, psi in rng.uniform([0, 0, 0, -math.pi], [1000, 2000, 20, math.pi], (20, 4)):
        vt = rng.normal(0, 10, 2)
        H = terminal_hamiltonian(x, y, t, psi, vt[0], vt[1], problem.V, problem.K, problem.eom,
                                 problem.fields)
        lx, ly, _ = costates(x, y, t, H, psi, problem.V, problem.K, problem.eom, problem.fields)
        assert H == pytest.approx(lx * vt[0] + ly * vt[1], rel=1e-12, abs=1e-14)
        assert H < cost_rate(x, y, t, problem.K, problem.fields)  # mu < 0: a minimum
        assert math.hypot(*wind(x, y, problem.fields)[:2]) < problem.V
