"""Direct verification at scale: Hermite-Simpson collocation solved by IPOPT (CasADi).

The same optimal control problem as :mod:`tfopt.verify.direct` (free final time, moving
targets and moving threats allowed), for meshes of hundreds to thousands of knots, where the
dense SLSQP of that module does not finish. Separated Hermite-Simpson collocation: positions
and headings at the knots and at the interval midpoints, and the flight time T, are the
unknowns; on every interval

    z_m = (z_k + z_{k+1}) / 2 + h / 8 (F_k - F_{k+1}),
    z_{k+1} - z_k = h / 6 (F_k + 4 F_m + F_{k+1}),

the start is fixed, the last knot meets the target at t0 + T, and
J = sum h / 6 (L_k + 4 L_m + L_{k+1}) is minimised by IPOPT with CasADi's exact derivatives.

It shares nothing with the solvers' transcription (:mod:`tfopt.solvers.transcription`) but the
CasADi mirror of the physics (:mod:`tfopt.core.symbolic`): the DEM is not split into cells
here but evaluated as one tensor-product cubic B-spline, the one tfopt's per-cell polynomials
came from (recovered by :func:`bspline_from_piecewise`, exact up to rounding), through
``casadi.Function.bspline``; the mesh and the start are the caller's.
"""

from __future__ import annotations

import time

import numpy as np

from tfopt.collocation import initial_guess, scaled_start_and_bounds, straight_path
from tfopt.core.symbolic import point_expressions
from tfopt.verify.direct import DirectResult

IPOPT_OPTIONS = {"ipopt.print_level": 0, "ipopt.sb": "yes", "print_time": False,
                 "ipopt.max_iter": 3000, "ipopt.tol": 1e-10}


def piecewise_eval(bx, by, c, x, y):
    """tfopt's per-cell spline (see tfopt.core.spline) at arrays of points, in numpy."""
    i = np.clip(np.searchsorted(bx, x, side="right") - 1, 0, bx.size - 2)
    j = np.clip(np.searchsorted(by, y, side="right") - 1, 0, by.size - 2)
    u = (x - bx[i]) / (bx[i + 1] - bx[i])
    v = (y - by[j]) / (by[j + 1] - by[j])
    up = u[:, None] ** np.arange(4)
    vp = v[:, None] ** np.arange(4)
    return np.einsum("ka,kab,kb->k", up, c[i, j], vp)


def bspline_from_piecewise(bx, by, c):
    """Knots and coefficients of the cubic tensor B-spline equal to tfopt's per-cell form.

    The per-cell polynomials are C2 across the breakpoints (they came from one B-spline), so
    they lie in the spline space with simple interior knots at the breakpoints; interpolating
    them at the Greville abscissae recovers the coefficients. Returns ``(tx, ty, coef)`` with
    ``coef`` of shape (len(tx) - 4, len(ty) - 4).
    """
    from scipy.interpolate import BSpline

    tx = np.concatenate([[bx[0]] * 3, bx, [bx[-1]] * 3])
    ty = np.concatenate([[by[0]] * 3, by, [by[-1]] * 3])
    # Greville abscissae, clipped: the end ones equal the end knots up to rounding
    gx = np.clip([tx[k + 1:k + 4].mean() for k in range(tx.size - 4)], bx[0], bx[-1])
    gy = np.clip([ty[k + 1:k + 4].mean() for k in range(ty.size - 4)], by[0], by[-1])
    X, Y = np.meshgrid(gx, gy, indexing="ij")
    S = piecewise_eval(bx, by, c, X.ravel(), Y.ravel()).reshape(X.shape)
    Bx = BSpline.design_matrix(gx, tx, 3)
    By = BSpline.design_matrix(gy, ty, 3)
    from scipy.sparse.linalg import splu

    coef = splu(Bx.tocsc()).solve(splu(By.tocsc()).solve(S.T).T)
    return tx, ty, coef


def dem_bspline(ca, dem):
    """A CasADi function (x, y) -> the DEM's height, tfopt's spline exactly (MX only)."""
    tx, ty, coef = bspline_from_piecewise(*dem)
    return ca.Function.bspline("dem", [list(tx), list(ty)], list(coef.ravel(order="F")),
                               [3, 3], 1, {})


def _guess(problem, initial, M):
    """Positions, headings and duration at M points evenly spaced in time along a path, or
    from a previous :class:`DirectResult` / transcription (resampled in time)."""
    s = np.linspace(0.0, 1.0, M)
    if initial is not None and hasattr(initial, "psi") and hasattr(initial, "t"):
        tt = (np.asarray(initial.t) - initial.t[0]) / (initial.t[-1] - initial.t[0])
        if hasattr(initial, "psi_mid"):  # a DirectResult: knots and midpoints interleaved
            tm = 0.5 * (tt[:-1] + tt[1:])
            order = np.argsort(np.concatenate([tt, tm]))
            ps = np.unwrap(np.concatenate([initial.psi, initial.psi_mid])[order])
            ts = np.concatenate([tt, tm])[order]
        else:
            ts, ps = tt, np.unwrap(initial.psi)
        dur = initial.t[-1] - initial.t[0]
        return (np.interp(s, tt, initial.x), np.interp(s, tt, initial.y), np.interp(s, ts, ps),
                dur)
    path = straight_path(problem) if initial is None else np.asarray(
        initial.path if hasattr(initial, "path") else initial, float)
    xs, ys, psi, _, T = initial_guess(problem, path, s, s[:1])
    return xs, ys, np.unwrap(psi), T


def sparse_transcription(problem, initial_path=None, nodes: int = 401) -> DirectResult:
    """Solve the collocation NLP of ``problem`` on ``nodes`` knots (see the module docstring).

    ``initial_path``: (n, 2) points from the start to the target (a grid search's path or
    result), a previous :class:`DirectResult`, or None (the straight line to the still-air
    intercept point). Returns a :class:`DirectResult` (knots, and headings at the midpoints).
    """
    import casadi as ca

    wall = time.perf_counter()
    N = int(nodes) - 1
    if N < 2:
        raise ValueError("the mesh needs at least 3 knots")
    M = 2 * N + 1
    fld = problem.fields
    D = max(problem.distance, 1e-12)
    Tref = D / problem.V
    dem_fn = dem_bspline(ca, fld.dem) if fld.dem is not None else None
    sym = ca.MX if dem_fn is not None else ca.SX
    x, y, psi, t = (sym.sym(n) for n in ("x", "y", "psi", "t"))
    dem = dem_fn(ca.vertcat(x, y)) if dem_fn is not None else 0
    point = ca.Function("point", [x, y, psi, t],
                        list(point_expressions(ca, x, y, psi, t, problem.eom, problem.V,
                                               problem.K, fld, dem)))
    X, Y, P = ca.MX.sym("X", M), ca.MX.sym("Y", M), ca.MX.sym("P", M)
    Ts = ca.MX.sym("T")
    tau = np.linspace(0.0, 1.0, M)
    F1, F2, L = point.map(M)(problem.x0 + D * X.T, problem.y0 + D * Y.T, P.T,
                             problem.t0 + Ts * Tref * tau[None, :])
    F1, F2, L = F1.T * Tref / D, F2.T * Tref / D, L.T
    h = Ts / N
    k, m, k1 = slice(0, 2 * N - 1, 2), slice(1, 2 * N, 2), slice(2, 2 * N + 1, 2)
    cons = []
    for Z, F in ((X, F1), (Y, F2)):
        cons.append(Z[m] - 0.5 * (Z[k] + Z[k1]) - h / 8 * (F[k] - F[k1]))
        cons.append(Z[k1] - Z[k] - h / 6 * (F[k] + 4 * F[m] + F[k1]))
    tx, ty, vx, vy = (float(v) for v in problem.target)
    tf = problem.t0 + Ts * Tref
    cons.append(ca.vertcat(X[0], Y[0], X[-1] - (tx + vx * tf - problem.x0) / D,
                           Y[-1] - (ty + vy * tf - problem.y0) / D))
    J = Tref * h / 6 * ca.sum1(L[k] + 4 * L[m] + L[k1])
    Jref = max(problem.direct_cost, 1e-300)
    w = ca.vertcat(X, Y, P, Ts)
    solver = ca.nlpsol("verify", "ipopt", {"x": w, "f": J / Jref, "g": ca.vertcat(*cons)},
                       {**IPOPT_OPTIONS, "expand": dem_fn is None})
    gx, gy, gpsi, gT = _guess(problem, initial_path, M)
    w0, lbx, ubx = scaled_start_and_bounds(problem, gx, gy, gpsi, gT)
    sol = solver(x0=np.clip(w0, lbx, ubx), lbx=lbx, ubx=ubx, lbg=0.0, ubg=0.0)
    stats = solver.stats()
    v = np.asarray(sol["x"]).ravel()
    g = np.asarray(sol["g"]).ravel()
    T = v[-1] * Tref
    xs, ys, ps = problem.x0 + D * v[:M], problem.y0 + D * v[M:2 * M], v[2 * M:3 * M]
    return DirectResult(cost=float(sol["f"]) * Jref, final_time=float(problem.t0 + T),
                        duration=float(T), x=xs[::2].copy(), y=ys[::2].copy(),
                        psi=ps[::2].copy(), t=problem.t0 + T * tau[::2],
                        psi_mid=ps[1::2].copy(), success=bool(stats.get("success", False)),
                        message=str(stats.get("return_status", "?")),
                        iterations=int(stats.get("iter_count", -1)),
                        max_defect=float(np.abs(g).max() * D), wall_time=time.perf_counter() - wall)


def sparse_refine(problem, initial_path=None, nodes=(201, 401, 801)):
    """Solve on successively finer meshes, each started from the last."""
    results = []
    guess = initial_path
    for n in nodes:
        res = sparse_transcription(problem, guess, nodes=n)
        results.append(res)
        guess = res
    return results

