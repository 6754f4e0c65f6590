"""A sparse direct transcription of one planning problem, solved by IPOPT (CasADi).

Separated Hermite-Simpson collocation on a uniform mesh of N intervals (knots and interval
midpoints interleaved, 2N + 1 points): unknowns the positions and headings at every point
and the free flight time T; on every interval

    z_m = (z_k + z_{k+1}) / 2 + h / 8 (F_k - F_{k+1}),
    z_{k+1} - z_k = h / 6 (F_k + 4 F_m + F_{k+1}),

with ``F = V a(psi; f_x, f_y) + w`` (:mod:`tfopt.core.eom`), the start fixed, the last knot
on the target at t0 + T (fixed, or moving at constant velocity: a rendezvous), and
J = sum h / 6 (L_k + 4 L_m + L_{k+1}) minimised. T enters as the mesh's step, through the
target's motion and, where threats move, through each point's time t0 + T tau_k in its
running cost; ``duration`` fixes it (a stretch of a route in time,
:func:`transcribe_blocks`).

The DEM enters exactly: tfopt's spline is one bicubic polynomial per cell
(:mod:`tfopt.core.spline`), and each collocation point gets as NLP parameters the
polynomials of a window of 3 x 3 cells around it, the one it lies in chosen by comparisons of
its position with the window's breakpoints. The NLP is then plain SX algebra (exact second
derivatives, no interpolation node), exact over the window. Each IPOPT solve keeps every
point inside its window (a trust region); where a point ends on its window's edge, the
windows are re-centred on the cells reached and the NLP is solved again, warm-started, until
no point is held by its window: the answer is then the NLP's optimum on the spline itself.
Hills, base height and the wind are written into the SX graph as constants; the threats
(static or moving) are NLP parameters, in :func:`threat_slots` slots, so that a re-plan at a pop-up
threat reuses the NLP.

Where a C compiler is available the NLP is the compiled one of :mod:`tfopt.solvers.compiled_nlp`
(the same NLP, written once in C around these point functions, any mesh size, 4.5-6 times
faster in IPOPT); otherwise CasADi's, one NLP (and its IPOPT instance) built per mesh size
and field structure and cached. Either way the mesh size is rounded up to a multiple of
:data:`MESH_QUANTUM` so that routes of similar length share it.

:func:`transcribe_blocks` refines a long route's transcript on a finer mesh without the
whole route's NLP: every stretch of the optimal route is the optimal route between its own
end points (flown when it is and in its own flight time, when the target or a threat
moves), and the route is re-solved stretch after stretch (overlapping blocks of
:data:`BLOCK_INTERVALS` intervals, one NLP for all of them) by :func:`transcribe` on
:func:`block_problem`.
"""

from __future__ import annotations

import dataclasses
import functools
import math
import time
import warnings
from dataclasses import dataclass

import numpy as np

from tfopt.collocation import initial_guess, scaled_start_and_bounds
from tfopt.core.symbolic import point_expressions

# mesh intervals of this many DEM cells, first on the DEM averaged over as many (measured, 30 km
# fractal route: IPOPT 1.0 s instead of 8.0 s, and the extremal polished from it 0.008 %
# cheaper: the wider windows let the path settle in a better valley)
CELLS_PER_INTERVAL = 4
THREAT_QUANTUM = 2  # threat parameters come in blocks of this many threats
# a re-plan (shorter route) reuses an NLP already built with up to this many times the
# intervals it needs instead of building one (seconds) for its own mesh
REUSE_MESH_FACTOR = 2.0
MESH_QUANTUM = 32  # intervals are rounded up to a multiple of this (shared NLPs)
MIN_INTERVALS = 32
MAX_INTERVALS = 4096
WINDOW = 3  # cells a side of each point's window of polynomials (odd)
WINDOW_NUMBERS = 2 * (WINDOW + 1) + 16 * WINDOW * WINDOW  # NLP parameters per point
HELD_FRACTION = 1e-3  # a point this close (of its window's width) to the window's edge is held
MAX_ROUNDS = 16  # trust-region rounds (re-assignments of points to cells)
# every round but the first starts next to its answer, and the first starts on a lattice path
# inside the trust region: a small barrier parameter serves both (measured: the same answer
# in 35 IPOPT iterations instead of 37 with mu_init = 0.1 on a 10 km fractal route). The
# transcription only seeds multiple shooting, which solves for the extremal itself: tol 1e-6
# (instead of 1e-9: 33 iterations instead of 57 on a 30 km fractal route, the same extremal).
# A refinement on the cells is solved to REFINE_TOL: on the 100 km fractal route Newton did
# not converge from a refinement at 1e-6 (the whole route, or blocks of 256 intervals at one
# cell), and did at 1e-9 (and from blocks at 1e-8)
REFINE_TOL = 1e-9
IPOPT_OPTIONS = {"ipopt.print_level": 0, "ipopt.sb": "yes", "print_time": False,
                 "ipopt.tol": 1e-6, "ipopt.max_iter": 500, "ipopt.mu_init": 1e-5,
                 "ipopt.warm_start_init_point": "yes", "ipopt.warm_start_bound_push": 1e-9,
                 "ipopt.warm_start_mult_bound_push": 1e-9,
                 "ipopt.warm_start_slack_bound_push": 1e-9}
# the NLP is expanded into SX: its derivatives then evaluate 6-14 times faster than through
# the mapped MX graph (a 10 km route: 0.64 s instead of 1.7 s a solve), for a longer first
# build (9 s instead of 2 s at 384 intervals; about 30 s at 1056)
EXPAND = True


@dataclass
class Transcript:
    """A collocation solution at its 2N + 1 points (knots at even indices), or the blocks of
    :func:`transcribe_blocks` joined (``t`` then uniform only within each block)."""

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


def intervals_for(problem, length: float, cells_per_interval: float = 1.0) -> int:
    """Mesh intervals for a path of ``length``: one per ``cells_per_interval`` DEM cells
    (a cell: half a feature length), rounded up to :data:`MESH_QUANTUM`."""
    cell = cells_per_interval * 0.5 * problem.feature_length if math.isfinite(
        problem.feature_length) else problem.distance / MIN_INTERVALS
    n = math.ceil(length / cell)
    n = MESH_QUANTUM * math.ceil(n / MESH_QUANTUM)
    return int(min(max(n, MIN_INTERVALS), MAX_INTERVALS))


# -- the physics in CasADi symbolics -----------------------------------------------------
def _select(ca, z, edges):
    """Indicators (0/1 expressions) of which interval of ``edges`` (WINDOW + 1 increasing
    breakpoints) holds z; the end intervals extend beyond the window (the trust region keeps
    z inside it). Their derivatives vanish: the spline's pieces are differentiated alone."""
    above = [z >= edges[k] for k in range(1, WINDOW)]
    ind = [1 - above[0]]
    ind += [above[k - 1] - above[k] for k in range(1, WINDOW - 1)]
    ind.append(above[-1])
    return ind


def _dem_window(ca, x, y, win):
    """tfopt's spline at (x, y) from a point's window ``win``: the WINDOW + 1 breakpoints in
    x, then in y, then the WINDOW^2 cells' 16 coefficients (row a of u^a v^b first)."""
    ex = [win[k] for k in range(WINDOW + 1)]
    ey = [win[WINDOW + 1 + k] for k in range(WINDOW + 1)]
    ix, iy = _select(ca, x, ex), _select(ca, y, ey)
    x_lo = sum(ix[a] * ex[a] for a in range(WINDOW))
    x_w = sum(ix[a] * (ex[a + 1] - ex[a]) for a in range(WINDOW))
    y_lo = sum(iy[b] * ey[b] for b in range(WINDOW))
    y_w = sum(iy[b] * (ey[b + 1] - ey[b]) for b in range(WINDOW))
    base = 2 * (WINDOW + 1)
    coef = [0] * 16
    for a in range(WINDOW):
        for b in range(WINDOW):
            w = ix[a] * iy[b]
            cell = base + 16 * (a * WINDOW + b)
            for q in range(16):
                coef[q] = coef[q] + w * win[cell + q]
    u = (x - x_lo) / x_w
    v = (y - y_lo) / y_w
    f = 0
    for a in range(3, -1, -1):  # Horner in u of Horner in v
        q = coef[4 * a + 3]
        for b in range(2, -1, -1):
            q = q * v + coef[4 * a + b]
        f = f * u + q
    return f


def _point_function(ca, eom, V, K, fld, with_dem, slots):
    """SX function (x, y, psi, t, window, threats) -> (x', y', L); ``threats``: ``slots``
    rows [x, y, height, width, vx, vy] (centred at (x, y) + (vx, vy) t), parameters so that
    a pop-up threat changes the numbers, not the NLP."""
    x, y, psi, t = ca.SX.sym("x"), ca.SX.sym("y"), ca.SX.sym("psi"), ca.SX.sym("t")
    win = ca.SX.sym("window", WINDOW_NUMBERS)
    thr = ca.SX.sym("threats", 6 * slots)
    dem = _dem_window(ca, x, y, win) if with_dem else 0
    rows = [tuple(thr[6 * k + c] for c in range(6)) for k in range(slots)]
    out = point_expressions(ca, x, y, psi, t, eom, V, K, fld._replace(threats=rows), dem)
    return ca.Function("point", [x, y, psi, t, win, thr], list(out))


POINT_NUMBERS = 9  # the compiled point function's own parameters: see _point_numbers


def _point_sx(ca, eom, fld, with_dem, slots):
    """The point function of the compiled NLP (:mod:`tfopt.solvers.compiled_nlp`): inputs
    those of :func:`_point_function` and :data:`POINT_NUMBERS` numbers (V, K, the base
    height and the affine wind's six), parameters there so that a new airspeed, K or wind
    does not compile a new library; a window input even without a DEM (unused). The hills
    and the vortices are constants."""
    x, y, psi, t = ca.SX.sym("x"), ca.SX.sym("y"), ca.SX.sym("psi"), ca.SX.sym("t")
    win = ca.SX.sym("window", WINDOW_NUMBERS)
    thr = ca.SX.sym("threats", 6 * slots)
    pn = ca.SX.sym("numbers", POINT_NUMBERS)
    rows = [tuple(thr[6 * k + c] for c in range(6)) for k in range(slots)]
    fld = fld._replace(threats=rows, base=[pn[2]], wind_affine=[pn[3 + k] for k in range(6)])
    out = point_expressions(ca, x, y, psi, t, eom, pn[0], pn[1], fld,
                            _dem_window(ca, x, y, win) if with_dem else 0)
    return ca.Function("point", [x, y, psi, t, win, thr, pn], list(out))


def _point_numbers(problem) -> np.ndarray:
    fld = problem.fields
    return np.concatenate([[problem.V, problem.K, fld.base[0]], fld.wind_affine])


def _physics_key(fld):
    """The compiled NLP's key of the fields: their hills and vortices (the constants)."""
    return _arrays_key(_PHYSICS, fld, (fld.hills, fld.vortices))


_PHYSICS: dict = {}


@functools.lru_cache(maxsize=16)
def _compiled(eom, physics_key, with_dem, slots, timed):
    """The compiled NLP for this physics (any mesh size), built or loaded from the cache."""
    import casadi as ca

    from tfopt.solvers import compiled_nlp

    point = _point_sx(ca, eom, _PHYSICS[physics_key], with_dem, slots)
    source = compiled_nlp.library_source(point, WINDOW_NUMBERS, 6 * slots)
    sizes = {"window": WINDOW_NUMBERS, "threats": 6 * slots, "globals": GLOBALS,
             "point": POINT_NUMBERS}
    path = compiled_nlp.build(source)
    try:
        return compiled_nlp.CompiledNLP(path, timed, sizes, IPOPT_OPTIONS)
    except compiled_nlp.BuildError:  # a cached library that does not load: built again
        path.unlink(missing_ok=True)
        return compiled_nlp.CompiledNLP(compiled_nlp.build(source), timed, sizes,
                                        IPOPT_OPTIONS)


def compiled_for(problem, slots: int | None = None):
    """The compiled NLP that :func:`transcribe` uses for ``problem`` (built now if it is not
    in the cache; ``slots``: threat slots, by default the problem's), or None where it
    cannot be built: a warning says why, once per physics, and CasADi's NLP serves."""
    from tfopt.solvers.compiled_nlp import BuildError

    fld = problem.fields
    slots = threat_slots(fld.threats.shape[0]) if slots is None else slots
    key = (problem.eom, _physics_key(fld), fld.dem is not None, slots,
           bool(np.any(fld.threats[:, 4:6])))
    if key in _UNBUILT:
        return None
    try:
        return _compiled(*key)
    except BuildError as err:
        _UNBUILT.add(key)
        warnings.warn(f"{err}; the transcription uses CasADi's NLP (the same answers, "
                      "slower)", RuntimeWarning, stacklevel=2)
        return None


_UNBUILT: set = set()  # the keys of compiled NLPs whose build failed in this process


def use_compiled() -> bool:
    """Whether transcriptions use the compiled NLP (:func:`compiled_nlp.available`)."""
    from tfopt.solvers import compiled_nlp

    return compiled_nlp.available()


def threat_slots(count: int) -> int:
    """Threat parameters of the NLP for ``count`` threats: none without threats (an unused
    slot costs as much as a used one: 4 of them doubled a solve's time), else a multiple of
    :data:`THREAT_QUANTUM` (so that a pop-up threat often reuses the NLP)."""
    return THREAT_QUANTUM * math.ceil(count / THREAT_QUANTUM)


def _threat_numbers(threats, slots):
    out = np.zeros((slots, 6))
    out[:, 3] = 1.0  # unused slots: height 0, any positive width
    out[:len(threats)] = threats
    return out.ravel()


GLOBALS = 10  # the NLP's numbers beyond the windows and the threats (see _solver)


@functools.lru_cache(maxsize=16)
def _solver(n_intervals, eom, V, K, fields_key, with_dem, slots, tol, mu_init, timed=False):
    """The IPOPT instance of the NLP on ``n_intervals`` intervals (see the module docstring).

    NLP parameters: the windows' WINDOW_NUMBERS numbers per point, then ``[x0, y0, xT, yT,
    D, Tref, Jref, vx, vy, t0]`` (the target at (xT, yT) + (vx, vy) t, met at t0 + T),
    then ``slots`` threats (:func:`_point_function`). Unknowns: X, Y (positions relative
    to the start, over D), P (headings), T / Tref. ``timed``: the threats move, and each
    point's time t0 + T tau_k enters its running cost (else the threats are evaluated at
    t = 0, where static ones are, and the NLP has no such coupling).
    """
    import casadi as ca

    fld = _FIELDS[fields_key]
    N = n_intervals
    M = 2 * N + 1
    point = _point_function(ca, eom, V, K, fld, with_dem, slots)
    X, Y, P = ca.MX.sym("X", M), ca.MX.sym("Y", M), ca.MX.sym("P", M)
    Ts = ca.MX.sym("T")
    cells = ca.MX.sym("windows", WINDOW_NUMBERS, M)
    g = ca.MX.sym("globals", GLOBALS)
    thr = ca.MX.sym("threats", 6 * slots)
    x0, y0, xT, yT, D, Tref, Jref, vx, vy, t0 = (g[i] for i in range(GLOBALS))
    tau = np.linspace(0.0, 1.0, M)[None, :]
    times = t0 + Ts * Tref * tau if timed else ca.DM.zeros(1, M)
    F1, F2, L = point.map(M)(x0 + D * X.T, y0 + D * Y.T, P.T, times, cells,
                             ca.repmat(thr, 1, M))
    F1, F2, L = F1.T * Tref / D, F2.T * Tref / D, L.T
    h = Ts / N
    k, m, k1 = slice(0, 2 * N - 1, 2), slice(1, 2 * N, 2), slice(2, 2 * N + 1, 2)
    cons = []
    for Z, F in ((X, F1), (Y, F2)):
        cons.append(Z[m] - 0.5 * (Z[k] + Z[k1]) - h / 8 * (F[k] - F[k1]))
        cons.append(Z[k1] - Z[k] - h / 6 * (F[k] + 4 * F[m] + F[k1]))
    tf = t0 + Ts * Tref
    cons.append(ca.vertcat(X[0], Y[0], X[-1] - (xT + vx * tf - x0) / D,
                           Y[-1] - (yT + vy * tf - y0) / D))
    J = Tref * h / 6 * ca.sum1(L[k] + 4 * L[m] + L[k1])
    nlp = {"x": ca.vertcat(X, Y, P, Ts), "p": ca.vertcat(ca.vec(cells), g, thr), "f": J / Jref,
           "g": ca.vertcat(*cons)}
    return ca.nlpsol("transcription", "ipopt", nlp,
                     {**IPOPT_OPTIONS, "ipopt.tol": tol, "ipopt.mu_init": mu_init,
                      "expand": EXPAND})


# the field arrays behind a cache key (FieldArrays holds unhashable arrays); the threats are
# NLP parameters, not part of it
_FIELDS: dict = {}
_BUILT: set = set()  # the keys of the NLPs built


def _fields_key(fld):
    """CasADi's NLP's key of the fields: every array it writes in as a constant."""
    return _arrays_key(_FIELDS, fld, (fld.base, fld.hills, fld.wind_affine, fld.vortices))


def _arrays_key(table, fld, parts):
    """A hashable key of the arrays ``parts`` of ``fld`` (FieldArrays holds unhashable
    arrays), ``fld`` without its DEM and threats kept under it in ``table``."""
    key = b"".join(np.ascontiguousarray(a).tobytes() + bytes(str(a.shape), "ascii")
                   for a in parts)
    table.setdefault(key, fld._replace(dem=None, threats=np.zeros((0, 6))))
    return key


def _windows(dem, x, y):
    """The windows centred on the cells holding the points (shifted inward at the DEM's
    edges): their lower-left cell indices, their extents and their NLP numbers."""
    bx, by, c = dem
    i = np.clip(np.searchsorted(bx, x, side="right") - 1 - WINDOW // 2, 0, bx.size - 1 - WINDOW)
    j = np.clip(np.searchsorted(by, y, side="right") - 1 - WINDOW // 2, 0, by.size - 1 - WINDOW)
    steps = np.arange(WINDOW + 1)
    ex, ey = bx[i[:, None] + steps], by[j[:, None] + steps]
    a = np.arange(WINDOW)
    cells = c[(i[:, None, None] + a[:, None]), (j[:, None, None] + a[None, :])]
    numbers = np.hstack([ex, ey, cells.reshape(x.size, -1)]).T
    return i, j, (ex[:, 0], ex[:, -1], ey[:, 0], ey[:, -1]), numbers


def _guess(problem, path, M):
    """Positions, headings and duration along ``path`` at M points evenly spaced in time."""
    s = np.linspace(0.0, 1.0, M)
    xs, ys, psi, _, T = initial_guess(problem, path, s, s[:1])
    return xs, ys, np.unwrap(psi), T


def _resampled(tr, M):
    """A transcript's positions, headings and duration at M points evenly spaced in time."""
    t = np.linspace(tr.t[0], tr.t[-1], M)
    return (np.interp(t, tr.t, tr.x), np.interp(t, tr.t, tr.y),
            np.interp(t, tr.t, np.unwrap(tr.psi)), tr.duration)


def _held(w, lo, hi, domain_lo, domain_hi, fraction=None):
    """Unknowns within ``fraction`` of their window's width of a bound of the window that
    is not the domain's."""
    slack = (HELD_FRACTION if fraction is None else fraction) * (hi - lo)
    at_lo = (w - lo <= slack) & (lo > domain_lo)
    at_hi = (hi - w <= slack) & (hi < domain_hi)
    return at_lo | at_hi


def coarse_dem(dem, factor: int):
    """The DEM ``(bx, by, c)`` averaged over blocks of ``factor`` x ``factor`` cells and
    fitted again by a bicubic spline on every ``factor``-th breakpoint (its ends the fine
    DEM's), in the same per-cell form: the terrain as a mesh of ``factor`` cells per
    interval resolves it, and windows ``factor`` times as wide."""
    from scipy.interpolate import RectBivariateSpline
    from scipy.ndimage import uniform_filter

    from tfopt.core.pieces import piecewise_from_spline

    bx, by, c = dem
    m, n = c.shape[:2]
    z = np.empty((m + 1, n + 1))  # the heights at the breakpoints: u, v = 0 or 1 in a cell
    z[:m, :n] = c[:, :, 0, 0]
    z[m, :n] = c[m - 1, :, :, 0].sum(axis=1)
    z[:m, n] = c[:, n - 1, 0, :].sum(axis=1)
    z[m, n] = c[m - 1, n - 1].sum()
    # averaged over a centred window (odd: an even one would shift them by half a cell),
    # beyond the edges extended by odd reflection (a plane stays a plane)
    size = factor + 1 - factor % 2
    pad = size // 2
    z = np.pad(z, pad, mode="reflect", reflect_type="odd")
    z = uniform_filter(z, size=size)[pad:-pad, pad:-pad]

    def nodes(b):
        last = b.size - 1
        return np.unique(np.round(np.linspace(0, last, max(last // factor, 3) + 1)).astype(int))

    i, j = nodes(bx), nodes(by)
    xs, ys = bx[i], by[j]
    return piecewise_from_spline(RectBivariateSpline(xs, ys, z[np.ix_(i, j)], kx=3, ky=3, s=0))


_COARSE: dict = {}  # id of a fine DEM's coefficients -> (the fine array, its coarse DEM)


def _coarse_for(dem):
    hit = _COARSE.get(id(dem[2]))
    if hit is None or hit[0] is not dem[2]:
        if len(_COARSE) >= 4:
            _COARSE.clear()
        hit = (dem[2], coarse_dem(dem, CELLS_PER_INTERVAL))
        _COARSE[id(dem[2])] = hit
    return hit[1]


def _mesh_size(problem, path, cells_per_interval, rest) -> int:
    """Intervals for ``path`` at ``cells_per_interval`` (:data:`CELLS_PER_INTERVAL` over a
    DEM, 1 over analytic terrain), or those of an NLP already built with the same ``rest``
    of its key for up to :data:`REUSE_MESH_FACTOR` times as many (``rest`` None: never)."""
    if cells_per_interval is None:
        cells_per_interval = CELLS_PER_INTERVAL if problem.fields.dem is not None else 1
    needed = intervals_for(problem, float(np.sum(np.hypot(*np.diff(path, axis=0).T))),
                           cells_per_interval)
    if rest is None:
        return needed
    built = [k[0] for k in _BUILT
             if k[1:] == rest and needed <= k[0] <= REUSE_MESH_FACTOR * needed]
    return min(built) if built else needed


def _window_bounds(problem, stage, w, lo, hi, D, M):
    """Narrow the scaled bounds ``lo``, ``hi`` (in place) of the M knots' positions to the
    DEM windows (of ``stage``) around them; returns the windows' numbers (NLP parameters)."""
    _, _, (x0w, x1w, y0w, y1w), windows = _windows(
        stage, problem.x0 + D * w[:M], problem.y0 + D * w[M:2 * M])
    lo[:M] = np.maximum(lo[:M], (x0w - problem.x0) / D)
    hi[:M] = np.minimum(hi[:M], (x1w - problem.x0) / D)
    lo[M:2 * M] = np.maximum(lo[M:2 * M], (y0w - problem.y0) / D)
    hi[M:2 * M] = np.minimum(hi[M:2 * M], (y1w - problem.y0) / D)
    return windows


def _solve_nlp(solver, w, lo, hi, params, multipliers):
    """One IPOPT solve from ``w`` within ``[lo, hi]``, warm-started from the constraint and
    bound ``multipliers`` when given: ``(w, multipliers, objective, stats)``."""
    args = {"x0": w, "p": params, "lbg": 0.0, "ubg": 0.0, "lbx": lo, "ubx": hi}
    if multipliers[0] is not None:
        args.update(lam_g0=multipliers[0], lam_x0=multipliers[1])
    sol = solver(**args)
    return (np.asarray(sol["x"]).ravel(),
            (np.asarray(sol["lam_g"]).ravel(), np.asarray(sol["lam_x"]).ravel()),
            float(sol["f"]), solver.stats())


def transcribe(problem, path, cells_per_interval: float | None = None,
               coarse_stage: bool = True, n_intervals: int | None = None,
               tol: float = IPOPT_OPTIONS["ipopt.tol"],
               mu_init: float = IPOPT_OPTIONS["ipopt.mu_init"],
               duration: float | None = None) -> Transcript:
    """Solve the collocation NLP of ``problem`` started from ``path`` ((n, 2) points, start
    to target, or a :class:`Transcript` to refine); the mesh has
    ``n_intervals``, by default :func:`intervals_for` at ``cells_per_interval``
    (:data:`CELLS_PER_INTERVAL` over a DEM, 1 over analytic terrain), or the mesh of an NLP
    already built for up to :data:`REUSE_MESH_FACTOR` times as many.

    Over a DEM, with ``coarse_stage``, the trust-region rounds run first on
    :func:`coarse_dem` (windows :data:`CELLS_PER_INTERVAL` times as wide: the path crosses
    to its valley in few rounds), then on the DEM itself, each stage until no point is held
    by its window. ``tol``, ``mu_init``: IPOPT's tolerance and initial barrier parameter
    (one NLP is built per pair). ``duration``: the flight time, fixed (None: free)."""
    wall = time.perf_counter()
    start = path if isinstance(path, Transcript) else None
    path = start.path if start is not None else np.asarray(path, float)
    fld = problem.fields
    dem = fld.dem
    slots = threat_slots(fld.threats.shape[0])
    rest = (problem.eom, float(problem.V), float(problem.K), _fields_key(fld), dem is not None,
            slots, float(tol), float(mu_init), bool(np.any(fld.threats[:, 4:6])))
    compiled = compiled_for(problem, slots) if use_compiled() else None
    # the compiled NLP takes any mesh: a route's mesh is its own, whatever was solved before
    N = int(n_intervals if n_intervals is not None
            else _mesh_size(problem, path, cells_per_interval,
                            None if compiled is not None else rest))
    key = (N, *rest)
    if compiled is None:
        _BUILT.add(key)
    M = 2 * N + 1
    D = max(problem.distance, 1e-12)
    Tref = D / problem.V
    Jref = max(problem.direct_cost, 1e-300)
    tx, ty, vx, vy = (float(v) for v in problem.target)
    g = np.concatenate([[problem.x0, problem.y0, tx, ty, D, Tref, Jref, vx, vy, problem.t0],
                        _threat_numbers(fld.threats, slots)])
    xs, ys, psi, T = _guess(problem, path, M) if start is None else _resampled(start, M)
    if duration is not None:
        T = float(duration)
    w, lbx, ubx = scaled_start_and_bounds(problem, xs, ys, psi, T)
    if duration is not None:
        lbx[-1] = ubx[-1] = T / Tref
    lam_g = lam_x = None
    iterations = rounds = 0
    status, success = "not solved", False
    windows = np.zeros((WINDOW_NUMBERS, M))
    stages = [None] if dem is None else (
        [_coarse_for(dem), dem] if coarse_stage and CELLS_PER_INTERVAL > 1 else [dem])
    for stage in stages:
        stage_rounds = 0
        while stage_rounds < MAX_ROUNDS:
            stage_rounds += 1
            rounds += 1
            lo, hi = lbx.copy(), ubx.copy()
            if stage is not None:
                windows = _window_bounds(problem, stage, w, lo, hi, D, M)
                w = np.clip(w, lo, hi)
            if compiled is not None:
                w, (lam_g, lam_x), f, stats = compiled.solve(
                    w, lo, hi, windows.ravel(order="F"), g[:GLOBALS], g[GLOBALS:],
                    _point_numbers(problem), (lam_g, lam_x),
                    {"ipopt.tol": float(tol), "ipopt.mu_init": float(mu_init)})
            else:
                w, (lam_g, lam_x), f, stats = _solve_nlp(
                    _solver(*key), w, lo, hi, np.concatenate([windows.ravel(order="F"), g]),
                    (lam_g, lam_x))
            iterations += int(stats.get("iter_count", 0))
            status = str(stats.get("return_status", "?"))
            success = bool(stats.get("success", False))
            cost = f * Jref
            if stage is None or not success:
                break
            # a point on its window's edge (and not on the domain's) is held there: re-centre
            held = _held(w[:2 * M], lo[:2 * M], hi[:2 * M], lbx[:2 * M], ubx[:2 * M])
            if not held.any():
                break
        if not success:
            break
    T = w[-1] * Tref
    return Transcript(cost=cost, duration=float(T),
                      t=problem.t0 + T * np.linspace(0.0, 1.0, M),
                      x=problem.x0 + D * w[:M], y=problem.y0 + D * w[M:2 * M],
                      psi=w[2 * M:3 * M].copy(), intervals=N, success=success, status=status,
                      iterations=iterations, rounds=rounds,
                      wall_time=time.perf_counter() - wall)


# -- block refinement --------------------------------------------------------------------
# A refinement re-solves the route block by block (see transcribe_blocks), each block one NLP
# of BLOCK_INTERVALS intervals. On the 100 km fractal route 18 blocks of 128 intervals at 2
# cells took 1.6 s (IPOPT) where the whole route at one interval per cell took 13 s and 2.4 GB
# to build; Newton converged from both, from the blocks onto a neighbouring extremal 1.6e-6
# cheaper. Newton did not converge from blocks at 4 cells per interval, nor from blocks of
# 96 intervals (overlap 0.2). The overlap: at 0.1 Newton did not converge; 0.15, 0.25, 0.3,
# 0.35 and 0.5 led it to three extremals within 2e-6 of each other, 0.25 (and 0.35, 0.5) to the
# cheapest
BLOCK_INTERVALS = 128
BLOCK_OVERLAP = 0.25  # of a block's duration, re-solved by the next block
# a block starts next to its answer: on the 100 km fractal route the blocks took 197 IPOPT
# iterations in all instead of 244 with the transcription's mu_init (1e-9: 172, but no faster)
BLOCK_MU_INIT = 1e-7


def block_problem(problem, x0, y0, t0, xT=None, yT=None):
    """``problem`` flown from (x0, y0) at t0 to the fixed point (xT, yT), or to its own
    target when they are None."""
    target = problem.target if xT is None else np.array([xT, yT, 0.0, 0.0])
    return dataclasses.replace(problem, x0=float(x0), y0=float(y0), t0=float(t0),
                               target=np.array(target, float))


def route_cost(problem, t, x, y) -> float:
    """J of a route sampled at times ``t`` (positions ``x``, ``y``) by the trapezoidal rule."""
    from tfopt.core.fields import cost_rates

    x, y, t = (np.ascontiguousarray(a, float) for a in (x, y, t))
    L = cost_rates(x, y, t, float(problem.K), problem.fields)
    return float(np.sum(0.5 * (L[1:] + L[:-1]) * np.diff(t)))


def transcribe_blocks(problem, start: Transcript, cells_per_interval: float = 2.0,
                      intervals: int = BLOCK_INTERVALS,
                      tol: float = REFINE_TOL) -> Transcript:
    """Refine the transcript ``start`` of the static ``problem`` over its DEM block by block.

    Every sub-arc of the optimal route is itself the optimal route between its end points
    (the principle of optimality): in free time for a fixed target and static threats; for a
    moving target or moving threats, flown when it is and in its own flight time (a faster
    or slower stretch would meet the target elsewhere, or the threats elsewhere), so there
    every block but the last keeps the duration of the stretch it replaces, and the last one
    ends on the target in free time. A block is the stretch of the route over
    ``intervals * cells_per_interval`` DEM cells of flight (at the airspeed) from a point of
    it; it is solved as the problem between its end points (:func:`transcribe` on
    ``intervals`` intervals, on the DEM, to ``tol``, started from the route's stretch: one
    NLP, built once, for every block), and its answer replaces that stretch. Blocks are swept
    from the start to the target, each starting :data:`BLOCK_OVERLAP` of the previous one's
    duration before its end (so its start lies on the previous block's answer, away from that
    block's end, which was the coarser route's), the last ending on the target.

    One sweep, not a fixed point of sweeps: the answer seeds multiple shooting, which solves
    the necessary conditions over the whole route itself. Returns the route as a
    :class:`Transcript` (``intervals``: all blocks' intervals; ``cost``: :func:`route_cost`;
    ``success`` False, with the failing block's status, if a block's NLP failed).
    """
    wall = time.perf_counter()
    t, x, y = start.t.copy(), start.x.copy(), start.y.copy()
    psi = np.unwrap(start.psi)
    cell = 0.5 * problem.feature_length
    span = intervals * cells_per_interval * cell / problem.V
    M = 2 * intervals + 1
    # the time a block is flown matters when the target or a threat moves
    moving = bool(np.any(problem.target[2:]) or np.any(problem.fields.threats[:, 4:6]))
    blocks = iterations = rounds = 0
    status, success = "not solved", True
    a = t[0]
    while True:
        last = a + span >= t[-1]
        if last:
            a = max(t[0], t[-1] - span)
        b = min(a + span, t[-1])
        s = np.linspace(a, b, M)
        bx, by, bpsi = np.interp(s, t, x), np.interp(s, t, y), np.interp(s, t, psi)
        sub = (block_problem(problem, bx[0], by[0], a) if last
               else block_problem(problem, bx[0], by[0], a, bx[-1], by[-1]))
        seed = Transcript(cost=math.nan, duration=b - a, t=s, x=bx, y=by, psi=bpsi,
                          intervals=intervals, success=True, status="seed", iterations=0,
                          rounds=0, wall_time=0.0)
        block = transcribe(sub, seed, coarse_stage=False, n_intervals=intervals, tol=tol,
                           mu_init=BLOCK_MU_INIT,
                           duration=None if last or not moving else b - a)
        blocks += 1
        iterations += block.iterations
        rounds += block.rounds
        status, success = block.status, block.success
        if not success:
            break
        # the block's answer replaces the stretch [a, b]; what follows is flown later or
        # earlier by the change of the stretch's duration
        before, after = t < a, t > b
        shift = block.duration - (b - a)
        t = np.concatenate([t[before], block.t, t[after] + shift])
        x = np.concatenate([x[before], block.x, x[after]])
        y = np.concatenate([y[before], block.y, y[after]])
        psi = np.unwrap(np.concatenate([psi[before], block.psi, psi[after]]))
        if last:
            break
        a += (1.0 - BLOCK_OVERLAP) * block.duration
    return Transcript(cost=route_cost(problem, t, x, y) if success else math.nan,
                      duration=float(t[-1] - t[0]), t=t, x=x, y=y, psi=psi,
                      intervals=blocks * intervals, success=success, status=status,
                      iterations=iterations, rounds=rounds,
                      wall_time=time.perf_counter() - wall)
