"""The compiled reduced-order kernels against the symbolic derivation the paper's way.

``derivation/reduced_order.py`` derives the costates, the heading equation (by differentiating
the costate expressions in time and equating with lambda' = -H_x) and the terminal Hamiltonian
with sympy; :mod:`tfopt.core.optimality` gets psi' by differentiating lambda . F_psi = 0 instead.
Here both are evaluated at random points of a busy scenario (hills, moving threats, uniform
wind and a vortex) and must agree to ``RTOL``.
"""

import importlib.util
import math
from pathlib import Path

import numpy as np
import pytest
import sympy as sp

from tfopt.core.eom import EOM_CODES
from tfopt.core.fields import make_fields, terrain, threat_penalty, wind
from tfopt.core.optimality import costates, reduced_rhs, terminal_hamiltonian

RTOL = 1e-9  # relative agreement of symbolic and compiled values
N_POINTS = 50
SEED = 20240611
V = 250.0
K = 0.6
TARGET_VELOCITY = (-12.0, 7.0)
# the psi' of the lambda_i route is -B / (d lambda_i / d psi); where that derivative is small
# compared with |lambda| the route loses digits to cancellation, so such points are skipped
# for that route (the other route covers them)
CONDITIONING = 0.05

FIELDS = make_fields(
    base=10.0,
    hills=[[3000.0, 4000.0, 900.0, 3.0e6],
           [6500.0, 2500.0, 600.0, 1.5e6],
           [5000.0, 7500.0, 1200.0, 4.0e6]],
    threats=[[4000.0, 6000.0, 700.0, 2.0e6, 15.0, -20.0],
             [7000.0, 3000.0, 500.0, 1.0e6, -10.0, 5.0]],
    wind_uniform=(18.0, -11.0),
    vortices=[[5500.0, 4500.0, 35.0, 5.0e6, 1.0]],
)

FIELD_NAMES = ("g", "g_x", "g_y", "g_t", "f_x", "f_y", "f_xx", "f_xy", "f_yy",
               "u", "v", "u_x", "u_y", "v_x", "v_y")


def _load_derivation():
    path = Path(__file__).resolve().parents[1] / "derivation" / "reduced_order.py"
    spec = importlib.util.spec_from_file_location("reduced_order", path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


@pytest.fixture(scope="module")
def ro():
    return _load_derivation()


def field_values(x, y, t):
    """The field values and derivatives the symbolic callables take, from the kernels."""
    f, fx, fy, fxx, fxy, fyy = terrain(x, y, FIELDS)
    p, px, py, pt = threat_penalty(x, y, t, FIELDS)
    u, v, ux, uy, vx, vy = wind(x, y, FIELDS)
    vals = (f + p, fx + px, fy + py, pt, fx, fy, fxx, fxy, fyy, u, v, ux, uy, vx, vy)
    return dict(zip(FIELD_NAMES, vals, strict=True))


def sample_points():
    """(x, y, t, H, psi, fields) with H < L, i.e. mu = (H - L) / n.F < 0."""
    rng = np.random.default_rng(SEED)
    points = []
    for _ in range(N_POINTS):
        x, y = rng.uniform(0.0, 10000.0, size=2)
        t = rng.uniform(0.0, 120.0)
        psi = rng.uniform(-math.pi, math.pi)
        fv = field_values(x, y, t)
        L = 1.0 - K + K * fv["g"]
        H = L - rng.uniform(0.05, 2.0) * L
        points.append((x, y, t, H, psi, fv))
    return points


POINTS = sample_points()


def heading_args(ro, x, y, t, H, psi, fv):
    point = {"x": x, "y": y, "t": t, "H": H, "psi": psi, "V": V, "K": K, **fv}
    return [point[name] for name in ro.HEADING_ARGS]


def kernel_heading_rate(eom, x, y, t, H, psi):
    out = np.empty(5)
    nF = reduced_rhs(t, np.array([x, y, H, psi, 0.0]), V, K, EOM_CODES[eom], FIELDS, out)
    assert nF > 0.0
    return out[3]


def relerr(a, b):
    return abs(a - b) / max(abs(a), abs(b))


def test_scenario_is_not_degenerate():
    """Every term has something to test: slopes, curvature, threats moving, wind shear."""
    vals = np.array([[p[5][n] for n in FIELD_NAMES] for p in POINTS])
    typical = np.median(np.abs(vals), axis=0)
    assert np.all(typical > 1e-6), dict(zip(FIELD_NAMES, typical, strict=True))
    assert np.max(np.hypot(vals[:, 1], vals[:, 2])) > 0.3  # real slopes (tangent plane)


@pytest.mark.parametrize("eom", ["tangent", "simplified"])
@pytest.mark.parametrize("which", ["x", "y"])
def test_heading_rate_matches_kernel(ro, eom, which):
    rate = ro.heading_rate_function(eom, which)
    lam = ro.costates_function(eom)
    dlam_dpsi = ro.lambdify_args(ro.HEADING_ARGS,
                             sp.diff(ro.to_plain(ro.costates(eom)["xy".index(which)]), ro.psi))
    checked = 0
    for x, y, t, H, psi, fv in POINTS:
        args = heading_args(ro, x, y, t, H, psi, fv)
        if abs(dlam_dpsi(*args)) < CONDITIONING * math.hypot(*lam(*args)):
            continue
        expected = kernel_heading_rate(eom, x, y, t, H, psi)
        got = rate(*args)
        assert relerr(got, expected) <= RTOL, (eom, which, x, y, t, H, psi, got, expected)
        checked += 1
    assert checked >= N_POINTS // 2, checked


@pytest.mark.parametrize("eom", ["tangent", "simplified"])
def test_costates_match_kernel(ro, eom):
    lam = ro.costates_function(eom)
    for x, y, t, H, psi, fv in POINTS:
        lx, ly = lam(*heading_args(ro, x, y, t, H, psi, fv))
        kx, ky, _ = costates(x, y, t, H, psi, V, K, EOM_CODES[eom], FIELDS)
        assert relerr(lx, kx) <= RTOL and relerr(ly, ky) <= RTOL, (eom, x, y, psi, lx, kx, ly, ky)
        assert (lx, ly) != (0.0, 0.0)


@pytest.mark.parametrize("eom", ["tangent", "simplified"])
def test_terminal_hamiltonian_matches_kernel(ro, eom):
    th = ro.terminal_hamiltonian_function(eom)
    vtx, vty = TARGET_VELOCITY
    for x, y, t, _, psi, fv in POINTS:
        point = {"x": x, "y": y, "t": t, "psi": psi, "vTx": vtx, "vTy": vty, "V": V, "K": K,
                 **fv}
        got = th(*[point[n] for n in ro.TERMINAL_ARGS])
        expected = terminal_hamiltonian(x, y, t, psi, vtx, vty, V, K, EOM_CODES[eom], FIELDS)
        assert relerr(got, expected) <= RTOL, (eom, x, y, t, psi, got, expected)
        # and a fixed target gives H(tf) = 0 (eqs. 23, 63)
        point["vTx"] = point["vTy"] = 0.0
        assert th(*[point[n] for n in ro.TERMINAL_ARGS]) == 0.0


# g_t is left out: it cancels from psi' (see test_time_dependence_cancels); the simplified EOM
# does not involve the terrain slope and curvature (the terrain enters only through g)
PERTURBED = [(eom, name) for eom in ("tangent", "simplified") for name in FIELD_NAMES
             if name != "g_t" and not (eom == "simplified" and name.startswith("f_"))]


@pytest.mark.parametrize("eom, name", PERTURBED)
def test_every_term_matters(ro, eom, name):
    """Negative control: perturbing any one input of the symbolic psi' breaks the agreement.

    Guards against the comparison being vacuous (e.g. a term that never reaches the result).
    """
    rate = ro.heading_rate_function(eom, "y")
    names = ro.HEADING_ARGS
    failures = 0
    for x, y, t, H, psi, fv in POINTS:
        expected = kernel_heading_rate(eom, x, y, t, H, psi)
        args = heading_args(ro, x, y, t, H, psi, fv)
        i = names.index(name)
        args[i] = args[i] * (1.0 + 1e-6) + 1e-6
        if relerr(rate(*args), expected) > RTOL:
            failures += 1
    assert failures >= N_POINTS // 2, failures


@pytest.mark.parametrize("eom", ["tangent", "simplified"])
def test_time_dependence_cancels(ro, eom):
    """With H' = K g_t (eq. 15) the explicit time dependence of lambda(x, y, psi, H, t) through
    L drops out of psi': d lambda/dH K g_t + d lambda/dt = 0 identically."""
    expr = ro.heading_rate(eom, "x")
    assert not expr.has(ro.g_t)
    assert not expr.has(ro.t)


@pytest.mark.parametrize("eom", ["tangent", "simplified"])
def test_both_costate_routes_agree(ro, eom):
    """d(lambda_x)/dt = -H_x and d(lambda_y)/dt = -H_y give the same psi' at generic points."""
    fx = ro.heading_rate_function(eom, "x")
    fy = ro.heading_rate_function(eom, "y")
    rng = np.random.default_rng(SEED + 1)
    for _ in range(N_POINTS):
        args = rng.uniform(-1.0, 1.0, size=len(ro.HEADING_ARGS))
        point = dict(zip(ro.HEADING_ARGS, args, strict=True))
        point["V"] = 3.0  # keep n.F > 0
        vals = [point[n] for n in ro.HEADING_ARGS]
        assert relerr(fx(*vals), fy(*vals)) <= 1e3 * RTOL


def test_simplified_routes_agree_symbolically(ro):
    assert ro.vanishes_identically(ro.heading_rate("simplified", "x")
                                   - ro.heading_rate("simplified", "y"))


def test_simplified_no_wind_static_closed_form(ro):
    """Hand derivation, simplified EOM, no wind, static threats (g_t = 0).

    lambda = mu (cos psi, sin psi), mu = (H - L) / V (eqs. 61-62). Then
    lambda_x = mu cos psi, lambda_x' = mu' cos psi - mu sin psi psi' with mu' = -K g' / V
    (H constant), g' = g_x V cos psi + g_y V sin psi; and lambda_x' = -K g_x (eq. 64).
    Eliminating: -K (g_x cos psi + g_y sin psi) cos psi - mu sin psi psi' = -K g_x, i.e.
    mu sin psi psi' = K g_x sin^2 psi - K g_y sin psi cos psi, so

        psi' = K V (g_y cos psi - g_x sin psi) / (L - H).
    """
    calm = {ro.u_s: 0, ro.v_s: 0, ro.u_x: 0, ro.u_y: 0, ro.v_x: 0, ro.v_y: 0, ro.g_t: 0}
    L = 1 - ro.K + ro.K * ro.g_s
    hand = ro.K * ro.V * (ro.g_y * sp.cos(ro.psi) - ro.g_x * sp.sin(ro.psi)) / (L - ro.H)
    for which in ("x", "y"):
        derived = ro.heading_rate("simplified", which).subs(calm)
        assert sp.simplify(derived - hand) == 0


def test_simplified_matches_paper_eqs_66_to_73(ro):
    """The full simplified-EOM heading equation, with wind, is the paper's eq. 66."""
    assert ro.vanishes_identically(ro.heading_rate("simplified")
                                   - ro.paper_simplified_heading_rate())
    # and the check itself can fail: drop the u_y term of eq. 66
    wrong = ro.paper_simplified_heading_rate().subs(ro.u_y, 0)
    assert not ro.vanishes_identically(ro.heading_rate("simplified") - wrong)


def test_flat_tangent_plane_is_simplified(ro):
    """On level terrain the tangent-plane heading equation reduces to the simplified one."""
    flat = {ro.f_x: 0, ro.f_y: 0, ro.f_xx: 0, ro.f_xy: 0, ro.f_yy: 0}
    for which in ("x", "y"):
        diff = ro.heading_rate("tangent", which).subs(flat) - ro.heading_rate("simplified", which)
        assert ro.vanishes_identically(diff)
