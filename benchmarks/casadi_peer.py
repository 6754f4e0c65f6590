"""A direct-collocation peer: the same optimal control problem in CasADi, solved by IPOPT.

:func:`solve_casadi` transcribes a :class:`tfopt.problem.ShootingProblem` (one planning
problem: start, start time, fields, target) with separated Hermite-Simpson collocation on a
uniform mesh of ``nodes`` knots:

* unknowns: positions and headings at the knots and at the interval midpoints, and the free
  flight time ``T`` (positions scaled by the start-target distance D, time by D / V);
* dynamics ``(x', y') = V M(f_x, f_y) (cos psi, sin psi) + w(x, y)`` (``M`` the tangent-plane
  matrix of :mod:`tfopt.core.eom`, the identity for the simplified EOM);
* ``z_m = (z_k + z_{k+1}) / 2 + h / 8 (F_k - F_{k+1})``,
  ``z_{k+1} - z_k = h / 6 (F_k + 4 F_m + F_{k+1})``;
* cost ``J = sum h / 6 (L_k + 4 L_m + L_{k+1})``, ``L = (1 - K) + K (f + p(x, y, t))``;
* start fixed, ``z_N = target(t0 + T)`` (moving targets allowed), inside the DEM's box.

The physics is :mod:`tfopt.core.symbolic`, the CasADi form of the arrays of
:class:`tfopt.core.fields.FieldArrays` (hills, moving threats, affine wind, vortices with
the same core regularisation ``VORTEX_CORE``), so the peer and tfopt solve the same problem.
A DEM is evaluated *exactly as tfopt does*: its per-cell bicubic polynomials are converted
back to the tensor-product cubic B-spline they came from (interpolation at the Greville
points; exact up to rounding) and evaluated by ``casadi.Function.bspline``. With
``dem="interpolant"`` CasADi's own ``interpolant('bspline')`` through the grid samples is
used instead (a different spline: the J it gives differs slightly, see the benchmark notes).

Analytic terrain is built in SX and expanded; CasADi's B-spline node has no SX form, so a DEM
problem stays an MX graph (slower to evaluate, as any CasADi user would get).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

import casadi as ca
import numpy as np

from tfopt.core import symbolic
from tfopt.verify.sparse import bspline_from_piecewise, piecewise_eval  # noqa: F401

IPOPT_OPTIONS = {"ipopt.print_level": 0, "ipopt.sb": "yes", "print_time": False,
                 "ipopt.max_iter": 3000, "ipopt.tol": 1e-10, "record_time": True}


@dataclass
class CasadiResult:
    cost: float
    final_time: float
    nodes: int
    success: bool
    status: str
    iterations: int
    setup_s: float  # building the NLP and the solver (first call's extra work included)
    solve_s: float  # wall time of one IPOPT solve (opti.solve())
    ipopt_s: float  # IPOPT's own t_wall_total
    terminal_miss: float  # |z_N - target(tf)|, length units
    x: np.ndarray  # positions at the knots
    y: np.ndarray
    times_s: np.ndarray  # every timed solve (the first excluded when repeated)


# -- the DEM ---------------------------------------------------------------------------------
def dem_function(dem, mode, grid=None):
    """A CasADi function (x, y) -> DEM height (MX only)."""
    if mode == "exact":
        tx, ty, coef = bspline_from_piecewise(*dem)
        return ca.Function.bspline("dem", [list(tx), list(ty)],
                                   list(coef.ravel(order="F")), [3, 3], 1, {})
    if mode == "interpolant":
        if grid is None:
            raise ValueError("dem='interpolant' needs the DEM grid (tfopt.scenario.dem.DemGrid)")
        return ca.interpolant("dem", "bspline", [grid.north, grid.east],
                              np.asarray(grid.z).ravel(order="F"))
    raise ValueError(f"unknown dem mode {mode!r}; choose 'exact' or 'interpolant'")


# -- the physics: tfopt.core.symbolic, the one CasADi copy of the fields and EOMs ---------
def point_function(problem, dem_fn=None):
    """``(x, y, psi, t) -> (x', y', L)``: the EOM and the running cost at one point."""
    sym = ca.MX if dem_fn is not None else ca.SX
    x, y, psi, t = (sym.sym(n) for n in ("x", "y", "psi", "t"))
    dem_height = dem_fn(ca.vertcat(x, y)) if dem_fn is not None else 0
    xdot, ydot, L = symbolic.point_expressions(ca, x, y, psi, t, problem.eom, problem.V,
                                               problem.K, problem.fields, dem_height)
    return ca.Function("point", [x, y, psi, t], [xdot, ydot, L])


# -- initial guess ---------------------------------------------------------------------------
def _intercept(problem):
    T, seg = problem.still_air_intercept()
    return np.array([problem.x0, problem.y0]) + seg, T


def initial_guess(problem, path, n_intervals):
    """Positions and headings at knots and midpoints, and T, along a polyline (default: the
    straight line to the still-air intercept point), flown at airspeed (wind ignored)."""
    if path is None:
        end, T = _intercept(problem)
        path = np.array([[problem.x0, problem.y0], end])
    else:
        path = np.asarray(path, float)
        T = None
    seg = np.diff(path, axis=0)
    ell = np.hypot(*seg.T)
    keep = ell > 0
    seg, ell = seg[keep], ell[keep]
    s_cum = np.concatenate([[0.0], np.cumsum(ell)])
    length = s_cum[-1]
    if T is None:
        T = length / problem.V
    tau = np.linspace(0.0, 1.0, 2 * n_intervals + 1)  # knots and midpoints interleaved
    s = tau * length
    pts = path[np.concatenate([[True], keep])]
    x = np.interp(s, s_cum, pts[:, 0])
    y = np.interp(s, s_cum, pts[:, 1])
    k = np.clip(np.searchsorted(s_cum, s, side="right") - 1, 0, seg.shape[0] - 1)
    psi = np.unwrap(np.arctan2(seg[k, 1], seg[k, 0]))
    return x, y, psi, T


# -- the NLP ---------------------------------------------------------------------------------
def build(problem, nodes, initial_path=None, dem="exact", dem_grid=None):
    """The Opti problem on ``nodes`` knots, with its initial guess set."""
    N = int(nodes) - 1
    D = max(problem.distance, 1e-12)
    Tref = D / problem.V
    dem_fn = None
    if problem.fields.dem is not None:
        dem_fn = dem_function(problem.fields.dem, dem, dem_grid)
    point = point_function(problem, dem_fn)
    opti = ca.Opti()
    # scaled unknowns: (x - x0) / D etc., T / Tref; knots and midpoints interleaved (2N + 1)
    X = opti.variable(2 * N + 1)
    Y = opti.variable(2 * N + 1)
    P = opti.variable(2 * N + 1)
    Ts = opti.variable()
    T = Ts * Tref
    xs = problem.x0 + D * X
    ys = problem.y0 + D * Y
    ts = problem.t0 + T * np.linspace(0.0, 1.0, 2 * N + 1)
    mapped = point.map(2 * N + 1)
    F1, F2, L = mapped(xs.T, ys.T, P.T, ts.T)
    F1, F2, L = F1.T / problem.V, F2.T / problem.V, L.T  # scaled velocities (D / Tref)
    h = Ts / N  # scaled interval
    k, m, k1 = slice(0, 2 * N - 1, 2), slice(1, 2 * N, 2), slice(2, 2 * N + 1, 2)
    for Z, F in ((X, F1), (Y, F2)):
        opti.subject_to(Z[m] == 0.5 * (Z[k] + Z[k1]) + h / 8 * (F[k] - F[k1]))
        opti.subject_to(Z[k1] - Z[k] == h / 6 * (F[k] + 4 * F[m] + F[k1]))
    opti.subject_to(X[0] == 0)
    opti.subject_to(Y[0] == 0)
    tx, ty, tvx, tvy = (float(a) for a in problem.target)
    tf = problem.t0 + T
    opti.subject_to(xs[-1] == tx + tvx * tf)
    opti.subject_to(ys[-1] == ty + tvy * tf)
    opti.subject_to(Ts >= 1e-3)
    box = problem.box
    if np.all(np.isfinite(box)):
        opti.subject_to(opti.bounded(box[0], xs, box[1]))
        opti.subject_to(opti.bounded(box[2], ys, box[3]))
    J = Tref * h / 6 * ca.sum1(L[k] + 4 * L[m] + L[k1])
    opti.minimize(J / max(problem.direct_cost, 1e-300))
    gx, gy, gpsi, gT = initial_guess(problem, initial_path, N)
    opti.set_initial(X, (gx - problem.x0) / D)
    opti.set_initial(Y, (gy - problem.y0) / D)
    opti.set_initial(P, gpsi)
    opti.set_initial(Ts, gT / Tref)
    opti.solver("ipopt", {**IPOPT_OPTIONS, "expand": dem_fn is None})
    return opti, dict(J=J, X=X, Y=Y, T=T, xs=xs, ys=ys, tf=tf)


def solve_casadi(problem, nodes, initial_path=None, dem="exact", dem_grid=None,
                 repeats=1) -> CasadiResult:
    """Solve ``problem`` on ``nodes`` knots from ``initial_path`` (None: the straight line).

    ``repeats`` > 1 re-solves the same NLP from the same guess and reports the median solve
    time; the first solve's excess over it (creating the nlpsol) is counted as setup.
    """
    t_build = time.perf_counter()
    opti, v = build(problem, nodes, initial_path, dem, dem_grid)
    setup = time.perf_counter() - t_build
    times, ipopt_times = [], []
    for _ in range(max(1, repeats)):
        t = time.perf_counter()
        try:
            sol = opti.solve()
            ok = True
        except RuntimeError:  # IPOPT failed: keep its last iterate
            sol = opti.debug
            ok = False
        times.append(time.perf_counter() - t)
        ipopt_times.append(float(sol.stats().get("t_wall_total", math.nan)))
    if len(times) > 1:
        solve_s, ipopt_s = float(np.median(times[1:])), float(np.median(ipopt_times[1:]))
        setup += times[0] - solve_s
    else:
        solve_s, ipopt_s = times[0], ipopt_times[0]
    stats = sol.stats()
    xs = np.asarray(sol.value(v["xs"])).ravel()
    ys = np.asarray(sol.value(v["ys"])).ravel()
    tf = float(sol.value(v["tf"]))
    miss = float(math.hypot(*(np.array([xs[-1], ys[-1]]) - problem.target_position(tf))))
    return CasadiResult(cost=float(sol.value(v["J"])), final_time=tf, nodes=int(nodes),
                        success=ok and bool(stats.get("success", ok)),
                        status=str(stats.get("return_status", "?")),
                        iterations=int(stats.get("iter_count", -1)), setup_s=setup,
                        solve_s=solve_s, ipopt_s=ipopt_s, terminal_miss=miss,
                        x=xs[::2], y=ys[::2], times_s=np.array(times[1:] or times))


MESHES = (11, 21, 41, 81, 161, 321)
MATCH_TOLERANCE = 1e-4  # |J_casadi / J_tfopt - 1| at "matched accuracy"
CONVERGED_TOLERANCE = 1e-5  # successive meshes this close: converged (to another answer)


def matched_mesh(problem, j_ref, initial_path=None, meshes=MESHES, repeats=1, dem="exact",
                 dem_grid=None):
    """Refine the mesh until J matches ``j_ref`` within MATCH_TOLERANCE.

    Stops early, without a match, once two successive meshes agree within
    CONVERGED_TOLERANCE (the peer has converged to a different J). Returns
    ``(result, history, matched)``; ``result`` is re-solved ``repeats`` times for timing.
    """
    history = []
    for n in meshes:
        res = solve_casadi(problem, n, initial_path, dem, dem_grid)
        history.append(res)
        match = res.success and abs(res.cost / j_ref - 1.0) <= MATCH_TOLERANCE
        converged = (len(history) > 1 and res.success and history[-2].success
                     and abs(res.cost / history[-2].cost - 1.0) <= CONVERGED_TOLERANCE)
        if match or converged:
            break
    if repeats > 1:
        res = solve_casadi(problem, res.nodes, initial_path, dem, dem_grid, repeats=repeats)
        history[-1] = res
    return res, history, match
