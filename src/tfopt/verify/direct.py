"""Direct verification: Hermite-Simpson collocation of the same optimal control problem.

Unknowns: the positions ``(x_k, y_k)`` at the knots ``tau_k`` of a mesh of [0, 1] (the start
is fixed), the heading ``psi`` at the knots and at the interval midpoints, and the free flight
time ``T``; times are ``t = t0 + T tau``. With ``F = V a(psi; f_x, f_y) + w`` and
``h_k = T (tau_{k+1} - tau_k)``, the compressed Hermite-Simpson scheme imposes on every
interval

    z_m = (z_k + z_{k+1}) / 2 + h_k / 8 (F_k - F_{k+1}),
    z_{k+1} - z_k - h_k / 6 (F_k + 4 F(z_m, psi_m) + F_{k+1}) = 0,

plus the terminal condition ``z_N = target(t0 + T)``, and minimises the Simpson rule of the
running cost, ``J = sum_k h_k / 6 (L_k + 4 L_m + L_{k+1})`` with ``L`` evaluated at the node
times (so moving threats are handled). The scheme is fourth order: the cost converges as
``nodes^-4`` for smooth problems.

The NLP is scaled (positions by the start-target distance, time by distance / V, cost by the
straight-line cost) and solved by SLSQP with exact first derivatives, assembled from compiled
evaluations of the dynamics and running cost at all nodes.
"""

from __future__ import annotations

import ctypes
import time
from contextlib import contextmanager
from dataclasses import dataclass

import numpy as np
from scipy.optimize import minimize

from tfopt.collocation import initial_guess
from tfopt.core.jit import kernel
from tfopt.core.optimality import flow_jacobian, local_values

DEFAULT_NODES = 60
MAX_ITERATIONS = 1000
FTOL = 1e-12  # SLSQP's goal on the scaled cost (order one)
NCOL = 12  # columns of a node evaluation, see _evaluate


@dataclass
class DirectResult:
    """A solution of the collocation NLP, sampled at the mesh knots."""

    cost: float
    final_time: float  # absolute arrival time, t0 + duration
    duration: float
    x: np.ndarray
    y: np.ndarray
    psi: np.ndarray
    t: np.ndarray
    psi_mid: np.ndarray  # headings at the interval midpoints
    success: bool
    message: str
    iterations: int
    max_defect: float  # largest collocation or terminal residual, length units
    wall_time: float

    @property
    def nodes(self) -> int:
        return int(self.x.size)

    @property
    def path(self) -> np.ndarray:
        return np.column_stack([self.x, self.y])


@kernel()
def _evaluate(x, y, psi, t, V, K, eom, fld, out):
    """Dynamics, running cost and their partials at many points.

    Row i of ``out``: ``F1, F2, F1_x, F1_y, F2_x, F2_y, F1_psi, F2_psi, L, L_x, L_y, L_t``.
    """
    for i in range(x.shape[0]):
        loc = local_values(x[i], y[i], t[i], psi[i], V, K, eom, fld)
        F1x, F2x, F1y, F2y = flow_jacobian(V, loc)
        out[i, 0] = loc.F1
        out[i, 1] = loc.F2
        out[i, 2] = F1x
        out[i, 3] = F1y
        out[i, 4] = F2x
        out[i, 5] = F2y
        out[i, 6] = V * loc.b1
        out[i, 7] = V * loc.b2
        out[i, 8] = loc.L
        out[i, 9] = loc.Lx
        out[i, 10] = loc.Ly
        out[i, 11] = loc.Lt


def _openblas_thread_controls():
    """(get, set) ctypes pairs of every OpenBLAS loaded in this process (Linux only)."""
    paths = set()
    try:
        with open("/proc/self/maps") as maps:
            for line in maps:
                name = line.rsplit(None, 1)[-1]
                base = name.rsplit("/", 1)[-1].lower()
                if name.startswith("/") and "openblas" in base and ".so" in base:
                    paths.add(name)
    except OSError:
        return []
    pairs = []
    for path in sorted(paths):
        try:
            lib = ctypes.CDLL(path)
        except OSError:
            continue
        for get, put in (("scipy_openblas_get_num_threads", "scipy_openblas_set_num_threads"),
                         ("scipy_openblas_get_num_threads64_",
                          "scipy_openblas_set_num_threads64_"),
                         ("openblas_get_num_threads", "openblas_set_num_threads"),
                         ("openblas_get_num_threads64_", "openblas_set_num_threads64_")):
            if hasattr(lib, get) and hasattr(lib, put):
                getter, setter = getattr(lib, get), getattr(lib, put)
                getter.restype = ctypes.c_int
                setter.argtypes = [ctypes.c_int]
                pairs.append((getter, setter))
                break
    return pairs


@contextmanager
def single_threaded_blas():
    """Run SLSQP's small dense algebra on one BLAS thread.

    SLSQP's linear algebra is a few hundred unknowns wide: OpenBLAS threads only contend
    there, and on a busy two-core machine they slow it down twenty-fold. Restores the
    previous thread counts; does nothing where OpenBLAS cannot be found.
    """
    pairs = _openblas_thread_controls()
    saved = [get() for get, _ in pairs]
    for _, put in pairs:
        put(1)
    try:
        yield
    finally:
        for (_, put), n in zip(pairs, saved, strict=True):
            put(n)


class _Transcription:
    """The scaled NLP: objective, constraints and their exact gradients."""

    def __init__(self, problem, tau):
        self.p = problem
        self.tau = tau
        self.dtau = np.diff(tau)
        self.tau_mid = 0.5 * (tau[:-1] + tau[1:])
        self.N = tau.size - 1
        self.D = max(problem.distance, 1e-12)
        self.Tref = self.D / problem.V
        self.Jref = max(problem.direct_cost, 1e-300)
        self.cache_key = None

    # variable layout: X[1..N], Y[1..N], psi[0..N], psi_mid[0..N-1], T (scaled)
    def pack(self, x, y, psi, psi_mid, T):
        return np.concatenate([(x[1:] - self.p.x0) / self.D, (y[1:] - self.p.y0) / self.D,
                               psi, psi_mid, [T / self.Tref]])

    def unpack(self, v):
        N = self.N
        x = np.concatenate([[self.p.x0], self.p.x0 + self.D * v[:N]])
        y = np.concatenate([[self.p.y0], self.p.y0 + self.D * v[N:2 * N]])
        psi = v[2 * N:3 * N + 1]
        psi_mid = v[3 * N + 1:4 * N + 1]
        return x, y, psi, psi_mid, v[-1] * self.Tref

    def _eval(self, x, y, psi, t):
        out = np.empty((x.size, NCOL))
        p = self.p
        _evaluate(np.ascontiguousarray(x), np.ascontiguousarray(y), np.ascontiguousarray(psi),
                  np.ascontiguousarray(t), p.V, p.K, p.eom, p.fields, out)
        return out

    def compute(self, v):
        """Everything at the point v (cached): values and physical-unit Jacobians."""
        key = v.tobytes()
        if key == self.cache_key:
            return self.cache
        x, y, psi, psi_mid, T = self.unpack(v)
        t0 = self.p.t0
        h = T * self.dtau
        ek = self._eval(x, y, psi, t0 + T * self.tau)
        Fk = ek[:, 0:2]
        Ak = ek[:, 2:6].reshape(-1, 2, 2)  # [[F1x, F1y], [F2x, F2y]]
        Bk = ek[:, 6:8]
        zk = np.column_stack([x, y])
        hh = h[:, None]
        zm = 0.5 * (zk[:-1] + zk[1:]) + hh / 8.0 * (Fk[:-1] - Fk[1:])
        em = self._eval(zm[:, 0], zm[:, 1], psi_mid, t0 + T * self.tau_mid)
        Fm = em[:, 0:2]
        Am = em[:, 2:6].reshape(-1, 2, 2)
        Bm = em[:, 6:8]
        Lk, Lzk, Ltk = ek[:, 8], ek[:, 9:11], ek[:, 11]
        Lm, Lzm, Ltm = em[:, 8], em[:, 9:11], em[:, 11]
        N = self.N
        eye = np.eye(2)
        # midpoint state sensitivities
        dzm_dza = 0.5 * eye + h[:, None, None] / 8.0 * Ak[:-1]
        dzm_dzb = 0.5 * eye - h[:, None, None] / 8.0 * Ak[1:]
        dzm_dpa = hh / 8.0 * Bk[:-1]
        dzm_dpb = -hh / 8.0 * Bk[1:]
        dzm_dT = self.dtau[:, None] / 8.0 * (Fk[:-1] - Fk[1:])
        # objective
        J = float(np.sum(h / 6.0 * (Lk[:-1] + 4.0 * Lm + Lk[1:])))
        gz = np.zeros((N + 1, 2))
        gz[:-1] += hh / 6.0 * (Lzk[:-1] + 4.0 * np.einsum("ki,kij->kj", Lzm, dzm_dza))
        gz[1:] += hh / 6.0 * (Lzk[1:] + 4.0 * np.einsum("ki,kij->kj", Lzm, dzm_dzb))
        gp = np.zeros(N + 1)
        gp[:-1] += h / 6.0 * 4.0 * np.einsum("ki,ki->k", Lzm, dzm_dpa)
        gp[1:] += h / 6.0 * 4.0 * np.einsum("ki,ki->k", Lzm, dzm_dpb)
        gT = float(np.sum(self.dtau / 6.0 * (Lk[:-1] + 4.0 * Lm + Lk[1:]))
                   + np.sum(h / 6.0 * (Ltk[:-1] * self.tau[:-1] + Ltk[1:] * self.tau[1:]
                                       + 4.0 * (Ltm * self.tau_mid
                                                + np.einsum("ki,ki->k", Lzm, dzm_dT)))))
        # defects (N, 2) and their blocks
        defect = zk[1:] - zk[:-1] - hh / 6.0 * (Fk[:-1] + 4.0 * Fm + Fk[1:])
        c6 = h[:, None, None] / 6.0
        AmZa = np.einsum("kij,kjl->kil", Am, dzm_dza)
        AmZb = np.einsum("kij,kjl->kil", Am, dzm_dzb)
        d_za = -eye - c6 * (Ak[:-1] + 4.0 * AmZa)
        d_zb = eye - c6 * (Ak[1:] + 4.0 * AmZb)
        d_pa = -hh / 6.0 * (Bk[:-1] + 4.0 * np.einsum("kij,kj->ki", Am, dzm_dpa))
        d_pb = -hh / 6.0 * (Bk[1:] + 4.0 * np.einsum("kij,kj->ki", Am, dzm_dpb))
        d_pm = -hh / 6.0 * 4.0 * Bm
        d_T = (-self.dtau[:, None] / 6.0 * (Fk[:-1] + 4.0 * Fm + Fk[1:])
               - hh / 6.0 * 4.0 * np.einsum("kij,kj->ki", Am, dzm_dT))
        terminal = zk[-1] - self.p.target_position(t0 + T)
        self.cache_key = key
        self.cache = dict(J=J, gz=gz, gp=gp, gT=gT, defect=defect, d_za=d_za, d_zb=d_zb,
                          d_pa=d_pa, d_pb=d_pb, d_pm=d_pm, d_T=d_T, terminal=terminal,
                          T=T)
        return self.cache

    # -- scaled NLP functions ------------------------------------------------------------
    def objective(self, v):
        return self.compute(v)["J"] / self.Jref

    def gradient(self, v):
        c = self.compute(v)
        N = self.N
        g = np.empty(v.size)
        g[:N] = c["gz"][1:, 0] * self.D
        g[N:2 * N] = c["gz"][1:, 1] * self.D
        g[2 * N:3 * N + 1] = c["gp"]
        g[3 * N + 1:4 * N + 1] = 0.0
        g[-1] = c["gT"] * self.Tref
        return g / self.Jref

    def constraints(self, v):
        c = self.compute(v)
        return np.concatenate([c["defect"][:, 0], c["defect"][:, 1],
                               c["terminal"]]) / self.D

    def jacobian(self, v):
        c = self.compute(v)
        N = self.N
        nv = v.size
        jac = np.zeros((2 * N + 2, nv))
        k = np.arange(N)
        for comp in range(2):  # defect component (x or y)
            r = comp * N + k
            for zc in range(2):  # state component
                col0 = zc * N  # X_j at column j - 1, Y_j at N + j - 1
                # z_k (k >= 1 are variables)
                m = k >= 1
                jac[r[m], col0 + k[m] - 1] += c["d_za"][m, comp, zc] * self.D
                jac[r, col0 + k] += c["d_zb"][:, comp, zc] * self.D
            jac[r, 2 * N + k] = c["d_pa"][:, comp]
            jac[r, 2 * N + k + 1] = c["d_pb"][:, comp]
            jac[r, 3 * N + 1 + k] = c["d_pm"][:, comp]
            jac[r, -1] = c["d_T"][:, comp] * self.Tref
        vt = self.p.target[2:]
        jac[2 * N, N - 1] = self.D
        jac[2 * N + 1, 2 * N - 1] = self.D
        jac[2 * N, -1] = -vt[0] * self.Tref
        jac[2 * N + 1, -1] = -vt[1] * self.Tref
        return jac / self.D


def direct_transcription(problem, initial_path=None, nodes: int = DEFAULT_NODES, mesh=None,
                         maxiter: int = MAX_ITERATIONS, ftol: float = FTOL) -> DirectResult:
    """Solve the collocation NLP of ``problem`` (see the module docstring).

    ``initial_path``: an (n, 2) array of points from the start to the target (e.g. a
    :func:`~tfopt.verify.grid.grid_search` path, or its result; default the straight line
    to the still-air intercept point), resampled in flight time to the knots, with headings from its
    direction corrected for the wind; or a previous :class:`DirectResult` (mesh
    refinement). ``nodes`` knots on a uniform mesh of [0, 1], or an explicit ``mesh``.
    """
    wall = time.perf_counter()
    tau = np.linspace(0.0, 1.0, nodes) if mesh is None else np.asarray(mesh, dtype=float)
    if tau.size < 3 or tau[0] != 0.0 or tau[-1] != 1.0 or np.any(np.diff(tau) <= 0):
        raise ValueError("the mesh must increase from 0 to 1 with at least 3 knots")
    nlp = _Transcription(problem, tau)
    x, y, psi, psi_mid, T = initial_guess(problem, initial_path, tau, nlp.tau_mid)
    v0 = nlp.pack(x, y, psi, psi_mid, T)
    bounds = [(None, None)] * (v0.size - 1) + [(1e-6, None)]
    with single_threaded_blas():
        sol = minimize(nlp.objective, v0, jac=nlp.gradient, method="SLSQP", bounds=bounds,
                       constraints=[{"type": "eq", "fun": nlp.constraints,
                                     "jac": nlp.jacobian}],
                       options={"maxiter": maxiter, "ftol": ftol})
    x, y, psi, psi_mid, T = nlp.unpack(sol.x)
    c = nlp.compute(sol.x)
    max_defect = float(max(np.abs(c["defect"]).max(), np.abs(c["terminal"]).max()))
    return DirectResult(cost=float(c["J"]), final_time=float(problem.t0 + T), duration=float(T),
                        x=x, y=y, psi=psi.copy(), t=problem.t0 + T * tau,
                        psi_mid=psi_mid.copy(), success=bool(sol.success),
                        message=str(sol.message), iterations=int(sol.nit),
                        max_defect=max_defect, wall_time=time.perf_counter() - wall)


def direct_refine(problem, initial_path=None, nodes=(40, 80, 160), **options):
    """Solve on successively finer uniform meshes, each warm-started from the last."""
    results = []
    guess = initial_path
    for n in nodes:
        res = direct_transcription(problem, guess, nodes=n, **options)
        results.append(res)
        guess = res
    return results
