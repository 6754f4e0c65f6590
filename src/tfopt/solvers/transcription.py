"""A sparse direct transcription of one static planning problem, solved by IPOPT (CasADi).

Separated Hermite-Simpson collocation on a uniform mesh of N intervals (knots and interval
midpoints interleaved, 2N + 1 points): unknowns the positions and headings at every point
and the free flight time T; on every interval

    z_m = (z_k + z_{k+1}) / 2 + h / 8 (F_k - F_{k+1}),
    z_{k+1} - z_k = h / 6 (F_k + 4 F_m + F_{k+1}),

with ``F = V a(psi; f_x, f_y) + w`` (:mod:`tfopt.physics.eom`), the start fixed, the last knot
on the (fixed) target, and J = sum h / 6 (L_k + 4 L_m + L_{k+1}) minimised.

The DEM enters exactly: tfopt's spline is one bicubic polynomial per cell
(:mod:`tfopt.physics.spline`), and each collocation point gets the coefficients of the cell
it lies in as NLP parameters, so the NLP is plain SX algebra (exact second derivatives, no
interpolation node). A polynomial is exact only on its cell, so each IPOPT solve keeps every
point within :data:`TRUST_CELLS` cells of its cell (a trust region); the points are then
re-assigned to the cells they reached and the NLP is solved again, warm-started, until no
point changes cell: the answer then uses the spline itself everywhere. Hills, base height,
static threats and the wind are written into the SX graph as constants.

One NLP (and its IPOPT instance) is built per mesh size and field structure and cached; the
mesh size is rounded up to a multiple of :data:`MESH_QUANTUM` so that routes of similar
length share it.
"""

from __future__ import annotations

import functools
import math
import time
from dataclasses import dataclass

import numpy as np

from tfopt.physics.symbolic import point_expressions

MESH_QUANTUM = 32  # intervals are rounded up to a multiple of this (shared NLPs)
MIN_INTERVALS = 32
MAX_INTERVALS = 4096
TRUST_CELLS = 1.0  # a point may leave its cell by this many cells per IPOPT solve
MAX_ROUNDS = 16  # trust-region rounds (re-assignments of points to cells)
IPOPT_OPTIONS = {"ipopt.print_level": 0, "ipopt.sb": "yes", "print_time": False,
                 "ipopt.tol": 1e-9, "ipopt.max_iter": 500,
                 "ipopt.warm_start_init_point": "yes", "ipopt.mu_init": 0.1}
# the rounds after the first start next to their answer: a small barrier parameter
WARM_OPTIONS = {"ipopt.mu_init": 1e-5, "ipopt.warm_start_bound_push": 1e-9,
                "ipopt.warm_start_mult_bound_push": 1e-9, "ipopt.warm_start_slack_bound_push": 1e-9}


@dataclass
class Transcript:
    """A collocation solution at its 2N + 1 points (knots at even indices)."""

    cost: float
    duration: float
    t: np.ndarray  # absolute times of the points
    x: np.ndarray
    y: np.ndarray
    psi: np.ndarray
    intervals: int
    success: bool
    status: str
    iterations: int  # IPOPT iterations, all rounds
    rounds: int  # trust-region rounds
    wall_time: float

    @property
    def path(self) -> np.ndarray:
        return np.column_stack([self.x, self.y])


def intervals_for(problem, length: float) -> int:
    """Mesh intervals for a path of ``length``: one per DEM cell (half a feature length),
    rounded up to :data:`MESH_QUANTUM`."""
    cell = 0.5 * problem.feature_length if math.isfinite(problem.feature_length) else (
        problem.distance / MIN_INTERVALS)
    n = math.ceil(length / cell)
    n = MESH_QUANTUM * math.ceil(n / MESH_QUANTUM)
    return int(min(max(n, MIN_INTERVALS), MAX_INTERVALS))


# -- the physics in CasADi symbolics -----------------------------------------------------
def _dem_polynomial(ca, x, y, cell):
    """tfopt's per-cell bicubic at (x, y); ``cell`` = [x_i, y_j, hx, hy, c (16, row a)]."""
    u = (x - cell[0]) / cell[2]
    v = (y - cell[1]) / cell[3]
    f = 0
    for a in range(3, -1, -1):  # Horner in u of Horner in v
        q = cell[4 + 4 * a + 3]
        for b in range(2, -1, -1):
            q = q * v + cell[4 + 4 * a + b]
        f = f * u + q
    return f


def _point_function(ca, eom, V, K, fld, with_dem):
    """SX function (x, y, psi, cell) -> (x', y', L) (threats at their fixed positions)."""
    x, y, psi = ca.SX.sym("x"), ca.SX.sym("y"), ca.SX.sym("psi")
    cell = ca.SX.sym("cell", 20)
    dem = _dem_polynomial(ca, x, y, cell) if with_dem else 0
    out = point_expressions(ca, x, y, psi, 0.0, eom, V, K, fld, dem)
    return ca.Function("point", [x, y, psi, cell], list(out))


@functools.lru_cache(maxsize=16)
def _solver(n_intervals, eom, V, K, fields_key, with_dem, warm=False):
    """The IPOPT instance of the NLP on ``n_intervals`` intervals (see the module docstring).

    NLP parameters: the cells' 20 numbers per point, then ``[x0, y0, xT, yT, D, Tref,
    Jref]``. Unknowns: X, Y (positions relative to the start, over D), P (headings), T / Tref.
    """
    import casadi as ca

    fld = _FIELDS[fields_key]
    N = n_intervals
    M = 2 * N + 1
    point = _point_function(ca, eom, V, K, fld, with_dem)
    X, Y, P = ca.MX.sym("X", M), ca.MX.sym("Y", M), ca.MX.sym("P", M)
    Ts = ca.MX.sym("T")
    cells = ca.MX.sym("cells", 20, M)
    g = ca.MX.sym("globals", 7)
    x0, y0, xT, yT, D, Tref, Jref = (g[i] for i in range(7))
    F1, F2, L = point.map(M)(x0 + D * X.T, y0 + D * Y.T, P.T, cells)
    F1, F2, L = F1.T * Tref / D, F2.T * Tref / D, L.T
    h = Ts / N
    k, m, k1 = slice(0, 2 * N - 1, 2), slice(1, 2 * N, 2), slice(2, 2 * N + 1, 2)
    cons = []
    for Z, F in ((X, F1), (Y, F2)):
        cons.append(Z[m] - 0.5 * (Z[k] + Z[k1]) - h / 8 * (F[k] - F[k1]))
        cons.append(Z[k1] - Z[k] - h / 6 * (F[k] + 4 * F[m] + F[k1]))
    cons.append(ca.vertcat(X[0], Y[0], X[-1] - (xT - x0) / D, Y[-1] - (yT - y0) / D))
    J = Tref * h / 6 * ca.sum1(L[k] + 4 * L[m] + L[k1])
    nlp = {"x": ca.vertcat(X, Y, P, Ts), "p": ca.vertcat(ca.vec(cells), g), "f": J / Jref,
           "g": ca.vertcat(*cons)}
    return ca.nlpsol("transcription", "ipopt", nlp,
                     {**IPOPT_OPTIONS, **(WARM_OPTIONS if warm else {})})


# the field arrays behind a cache key (FieldArrays holds unhashable arrays)
_FIELDS: dict = {}


def _fields_key(fld):
    parts = (fld.base, fld.hills, fld.threats, fld.wind_affine, fld.vortices)
    key = b"".join(np.ascontiguousarray(a).tobytes() + bytes(str(a.shape), "ascii")
                   for a in parts)
    _FIELDS.setdefault(key, fld._replace(dem=None))
    return key


def _cells(dem, x, y):
    """Indices of the DEM cells holding the points, and their 20 NLP numbers each."""
    bx, by, c = dem
    i = np.clip(np.searchsorted(bx, x, side="right") - 1, 0, bx.size - 2)
    j = np.clip(np.searchsorted(by, y, side="right") - 1, 0, by.size - 2)
    numbers = np.vstack([bx[i], by[j], bx[i + 1] - bx[i], by[j + 1] - by[j],
                         c[i, j].reshape(-1, 16).T])
    return i, j, numbers


def _guess(problem, path, M):
    """Positions, headings and duration along ``path`` at M points evenly spaced in time."""
    from tfopt.verify.direct import _initial_guess

    s = np.linspace(0.0, 1.0, M)
    xs, ys, psi, _, T = _initial_guess(problem, path, s, s[:1])
    return xs, ys, np.unwrap(psi), T


def transcribe(problem, path, n_intervals: int | None = None) -> Transcript:
    """Solve the collocation NLP of the static ``problem`` started from ``path`` ((n, 2)
    points, start to target); ``n_intervals`` defaults to :func:`intervals_for`."""
    wall = time.perf_counter()
    path = np.asarray(path, float)
    if n_intervals is None:
        n_intervals = intervals_for(problem, float(np.sum(np.hypot(*np.diff(path, axis=0).T))))
    N = int(n_intervals)
    M = 2 * N + 1
    fld = problem.fields
    dem = fld.dem
    key = (N, problem.eom, float(problem.V), float(problem.K), _fields_key(fld),
           dem is not None)
    D = max(problem.distance, 1e-12)
    Tref = D / problem.V
    Jref = max(problem.direct_cost, 1e-300)
    tx, ty = (float(v) for v in problem.target[:2])
    g = np.array([problem.x0, problem.y0, tx, ty, D, Tref, Jref])
    xs, ys, psi, T = _guess(problem, path, M)
    w = np.concatenate([(xs - problem.x0) / D, (ys - problem.y0) / D, psi, [T / Tref]])
    lbx = np.full(w.size, -np.inf)
    ubx = np.full(w.size, np.inf)
    b = problem.box
    lbx[:M], ubx[:M] = (b[0] - problem.x0) / D, (b[1] - problem.x0) / D
    lbx[M:2 * M], ubx[M:2 * M] = (b[2] - problem.y0) / D, (b[3] - problem.y0) / D
    lbx[-1] = 1e-3
    lam_g = lam_x = None
    iterations = rounds = 0
    status, success = "not solved", False
    cells = np.zeros((20, M))
    while rounds < MAX_ROUNDS:
        rounds += 1
        lo, hi = lbx.copy(), ubx.copy()
        if dem is not None:
            bx, by = dem[0], dem[1]
            i, j, cells = _cells(dem, problem.x0 + D * w[:M], problem.y0 + D * w[M:2 * M])
            hx, hy = bx[i + 1] - bx[i], by[j + 1] - by[j]
            lo[:M] = np.maximum(lo[:M], (bx[i] - TRUST_CELLS * hx - problem.x0) / D)
            hi[:M] = np.minimum(hi[:M], (bx[i + 1] + TRUST_CELLS * hx - problem.x0) / D)
            lo[M:2 * M] = np.maximum(lo[M:2 * M], (by[j] - TRUST_CELLS * hy - problem.y0) / D)
            hi[M:2 * M] = np.minimum(hi[M:2 * M],
                                     (by[j + 1] + TRUST_CELLS * hy - problem.y0) / D)
            w = np.clip(w, lo, hi)
        args = {"x0": w, "p": np.concatenate([cells.ravel(order="F"), g]), "lbg": 0.0,
                "ubg": 0.0, "lbx": lo, "ubx": hi}
        if lam_g is not None:
            args.update(lam_g0=lam_g, lam_x0=lam_x)
        solver = _solver(*key, warm=lam_g is not None)
        sol = solver(**args)
        stats = solver.stats()
        iterations += int(stats.get("iter_count", 0))
        status = str(stats.get("return_status", "?"))
        success = bool(stats.get("success", False))
        w = np.asarray(sol["x"]).ravel()
        lam_g, lam_x = np.asarray(sol["lam_g"]).ravel(), np.asarray(sol["lam_x"]).ravel()
        cost = float(sol["f"]) * Jref
        if dem is None or not success:
            break
        i2, j2, _ = _cells(dem, problem.x0 + D * w[:M], problem.y0 + D * w[M:2 * M])
        if np.array_equal(i, i2) and np.array_equal(j, j2):
            break
    T = w[-1] * Tref
    return Transcript(cost=cost, duration=float(T),
                      t=problem.t0 + T * np.linspace(0.0, 1.0, M),
                      x=problem.x0 + D * w[:M], y=problem.y0 + D * w[M:2 * M],
                      psi=w[2 * M:3 * M].copy(), intervals=N, success=success, status=status,
                      iterations=iterations, rounds=rounds,
                      wall_time=time.perf_counter() - wall)
