"""Multiple shooting of the reduced-order system: an extremal too sensitive to shoot in one go.

Over rough terrain the extremals of the reduced-order system (:mod:`tfopt.core.optimality`) diverge
from their neighbours at a rate set by the terrain's curvature, so the terminal conditions of
a long route depend on (H0, psi0) beyond what double precision resolves. Multiple shooting
cuts the route into ``S`` segments short enough to be well conditioned
(:data:`SEGMENT_FEATURES` feature lengths each) at the times t_k = t0 + T k / S and solves
for the free final time T and each segment's initial state (x, y, H, psi) (the start's x, y
fixed) so that

* every segment ends where the next one starts (4 conditions per junction),
* the last one ends on the target, with H(tf) = the transversality condition's value
  (eqs. 14, 23, 63; 0 for a fixed target): 3 conditions,

4 S - 1 equations in 4 S - 1 unknowns, by damped Newton with the block-bidiagonal Jacobian
from finite differences (one perturbed integration per unknown, all segments at once). Each
segment is integrated by RK4 at the problem's step (:mod:`tfopt.core.segments`), so the answer is
an extremal of the paper's system up to the junction defects, which are driven to ~1e-10.

:func:`necessary_conditions` measures how well a recorded answer satisfies the conditions,
with an independent check: along every segment the full state-costate system
(:func:`tfopt.core.optimality.full_rhs`, psi = argmin H, nothing of the reduced algebra) is
integrated from the costate of the segment's start and its heading compared with the
reduced system's.
"""

from __future__ import annotations

import math
import time

import numpy as np
from scipy.sparse import csc_matrix
from scipy.sparse.linalg import spsolve

from tfopt.core.fields import penalties
from tfopt.core.jit import kernel
from tfopt.core.layout import NSTATE, ROW
from tfopt.core.optimality import (
    costates,
    full_rhs,
    optimal_heading,
    terminal_hamiltonian,
)
from tfopt.core.segments import fly_arc, fly_arcs

SEGMENT_FEATURES = 8.0  # segment length in feature lengths (DEM: 16 cells)
MAX_SEGMENT_STEPS = 400  # ... and at most this many RK4 steps (analytic terrain)
NEWTON_ITERATIONS = 30
TOLERANCE = 1e-10  # on the scaled residual (positions / segment length, H / L0, psi)
FD_STEP = 1e-7  # finite-difference step on the scaled unknowns
RETRIES = 2  # on failure, the segments are halved this many times
# Newton from a start in its basin reduced the residual at least 8.8-fold in each of its
# first iterations (fractal 10, 30 and 100 km routes); from one outside it (the 100 km route's
# transcript at 4 cells per interval) 1.5-fold, then 1.1-fold, and stalled at 1e-2 after 8
# iterations. With ``patience``, Newton gives up when each of its first ``patience``
# iterations reduced it less than this
STALL_FACTOR = 2.0


class _Segments:
    """The multiple-shooting equations on ``S`` segments (see the module docstring)."""

    def __init__(self, problem, S, duration):
        self.p = problem
        self.S = S
        steps = max(1, math.ceil(duration / S / problem.dt))
        self.steps = np.full(S, steps, np.int64)
        self.T_scale = duration
        self.pos_scale = max(duration * problem.V / S, 1e-12)
        self.h_scale = max(abs(problem.L0), 1e-12)

    # unknowns z: [T / T_scale, H_0 / h_scale, psi_0, then (x, y) / pos_scale, H / h_scale,
    # psi of segments 1 .. S - 1]
    def pack(self, T, states):
        p = self.p
        rest = states[1:].copy()
        rest[:, 0] = (rest[:, 0] - p.x0) / self.pos_scale
        rest[:, 1] = (rest[:, 1] - p.y0) / self.pos_scale
        rest[:, 2] /= self.h_scale
        return np.concatenate([[T / self.T_scale, states[0, 2] / self.h_scale, states[0, 3]],
                               rest.ravel()])

    def unpack(self, z):
        p = self.p
        T = z[0] * self.T_scale
        states = np.empty((self.S, 4))
        states[0] = (p.x0, p.y0, z[1] * self.h_scale, z[2])
        rest = z[3:].reshape(-1, 4)
        states[1:, 0] = p.x0 + rest[:, 0] * self.pos_scale
        states[1:, 1] = p.y0 + rest[:, 1] * self.pos_scale
        states[1:, 2] = rest[:, 2] * self.h_scale
        states[1:, 3] = rest[:, 3]
        return T, states

    def fly(self, T, states):
        """End states [x, y, H, psi, J] of all segments, shape (S, 5)."""
        p = self.p
        ends = np.empty((self.S, NSTATE))
        t_starts = p.t0 + T * np.arange(self.S) / self.S
        fly_arcs(np.ascontiguousarray(states), t_starts, np.full(self.S, T / self.S),
                 self.steps, p.dynamics, p.fields, p.box, ends)
        return ends

    def end_residuals(self, T, states, ends):
        """Scaled residuals at each segment's end, shape (S, 4): the jump to the next
        segment's start, and for the last segment the miss and the transversality error
        (its fourth column 0)."""
        p = self.p
        out = np.zeros((self.S, 4))
        gap = ends[:-1, :4] - states[1:]
        gap[:, :2] /= self.pos_scale
        gap[:, 2] /= self.h_scale
        gap[:, 3] = np.remainder(gap[:, 3] + math.pi, 2 * math.pi) - math.pi
        out[:-1] = gap
        e = ends[-1]
        tf = p.t0 + T
        target = p.target_position(tf)
        h_req = (terminal_hamiltonian(e[0], e[1], tf, e[3], p.target[2], p.target[3], p.V,
                                      p.K, p.eom, p.fields)
                 if np.all(np.isfinite(e)) else np.nan)
        out[-1, :3] = ((e[0] - target[0]) / self.pos_scale, (e[1] - target[1]) / self.pos_scale,
                       (e[2] - h_req) / self.h_scale)
        return out

    def residual(self, z):
        T, states = self.unpack(z)
        return self.end_residuals(T, states, self.fly(T, states)).ravel()[:-1]

    def _column(self, k, c):
        """Column of the unknown for segment k's start component c (None: x0, y0 fixed)."""
        if k == 0:
            return None if c < 2 else c - 1
        return 3 + 4 * (k - 1) + c

    def jacobian(self, z):
        """The block-bidiagonal Jacobian by forward differences: segment k's end depends
        only on its own start and on T, so each of the five directions (T, x, y, H, psi) is
        flown for all segments at once; the next segment's start enters a junction with
        -1."""
        T, states = self.unpack(z)
        S = self.S
        base = self.end_residuals(T, states, self.fly(T, states))
        rows, cols, vals = [], [], []
        nres = 4 * S - 1
        scales = np.array([self.pos_scale, self.pos_scale, self.h_scale, 1.0])
        k_all = np.arange(S)
        for c in range(4):
            st = states.copy()
            st[:, c] += FD_STEP * scales[c]
            # the ends of the perturbed segments against the unperturbed next starts
            d = (self.end_residuals(T, states, self.fly(T, st)) - base) / FD_STEP
            for k in k_all:
                col = self._column(k, c)
                if col is not None:
                    rows += list(range(4 * k, min(4 * k + 4, nres)))
                    cols += [col] * (min(4 * k + 4, nres) - 4 * k)
                    vals += list(d[k, :min(4, nres - 4 * k)])
        for k in range(S - 1):
            for c in range(4):
                rows.append(4 * k + c)
                cols.append(self._column(k + 1, c))
                vals.append(-1.0)
        Tp = T * (1.0 + FD_STEP)
        dT = (self.end_residuals(Tp, states, self.fly(Tp, states)) - base).ravel()[:-1]
        rows += list(range(nres))
        cols += [0] * nres
        vals += list(dT / FD_STEP)
        return csc_matrix((vals, (rows, cols)), shape=(nres, nres))

    def record(self, T, states):
        """The extremal's rows [t, x, y, H, psi, J], segment after segment (each junction
        once: the next segment's start), and the indices of the junction rows."""
        p = self.p
        pieces, joins, offset, J = [], [], 0, 0.0
        end = np.empty(NSTATE)
        for k in range(self.S):
            n = int(self.steps[k])
            rows = np.empty((n + 1, NSTATE + 1))
            fly_arc(np.concatenate([states[k], [J]]), p.t0 + T * k / self.S, T / self.S, n,
                    p.dynamics, p.fields, p.box, end, rows)
            J = rows[-1, ROW.J]
            if k < self.S - 1:
                rows = rows[:-1]
            joins.append(offset)
            pieces.append(rows)
            offset += rows.shape[0]
        return np.vstack(pieces), np.array(joins[1:], np.int64)


def _newton(seg, z, patience=None):
    """Damped Newton on the scaled residual, given up when each of its first ``patience``
    iterations reduced it less than :data:`STALL_FACTOR`-fold (None: never);
    ``(z, residual norm, iterations)``."""
    r = seg.residual(z)
    norm = float(np.max(np.abs(r))) if np.all(np.isfinite(r)) else math.inf
    it = stalled = 0
    while it < NEWTON_ITERATIONS:
        if norm <= TOLERANCE or not math.isfinite(norm):
            break
        if it == patience and stalled == patience:
            break
        it += 1
        try:
            step = spsolve(seg.jacobian(z), -r)
        except RuntimeError:
            break
        if not np.all(np.isfinite(step)):
            break
        lam = 1.0
        while lam > 1e-4:
            zn = z + lam * step
            rn = seg.residual(zn)
            nn = float(np.max(np.abs(rn))) if np.all(np.isfinite(rn)) else math.inf
            if nn < norm:
                stalled += int(nn * STALL_FACTOR > norm)
                z, r, norm = zn, rn, nn
                break
            lam *= 0.5
        else:
            break
    return z, norm, it


def _hamiltonian_guess(problem, t, x, y, psi):
    """H along a path: the transversality value at its end, then H' = K g_t backwards
    (eqs. 15-17, 14, 63)."""
    h_end = terminal_hamiltonian(x[-1], y[-1], t[-1], psi[-1], problem.target[2],
                                 problem.target[3], problem.V, problem.K, problem.eom,
                                 problem.fields)
    gt = problem.K * penalties(np.ascontiguousarray(x), np.ascontiguousarray(y),
                               np.ascontiguousarray(t), problem.fields, 3)
    steps = 0.5 * (gt[1:] + gt[:-1]) * np.diff(t)
    return h_end - np.concatenate([np.cumsum(steps[::-1])[::-1], [0.0]])


def segments_for(problem, duration) -> int:
    """Segments of at most :data:`SEGMENT_FEATURES` feature lengths and
    :data:`MAX_SEGMENT_STEPS` RK4 steps."""
    length = duration * problem.V
    by_feature = (length / (SEGMENT_FEATURES * problem.feature_length)
                  if math.isfinite(problem.feature_length) else 1.0)
    by_steps = duration / problem.dt / MAX_SEGMENT_STEPS
    return max(1, math.ceil(max(by_feature, by_steps)))


def polish(problem, t, x, y, psi, retries: int = RETRIES, patience: int | None = None):
    """The extremal nearest a path sampled at times ``t`` (positions, headings), by
    multiple shooting, on twice as many segments after each failure (``retries`` times);
    Newton gives up when each of its first ``patience`` iterations reduced the residual less
    than :data:`STALL_FACTOR`-fold (None: it runs its :data:`NEWTON_ITERATIONS`).
    Returns ``(rows, info)``; rows None if Newton did not converge."""
    wall = time.perf_counter()
    t, x, y, psi = (np.asarray(a, float) for a in (t, x, y, psi))
    psi = np.unwrap(psi)
    H = _hamiltonian_guess(problem, t, x, y, psi)
    duration = float(t[-1] - problem.t0)
    S = segments_for(problem, duration)
    info = {}
    for attempt in range(retries + 1):
        seg = _Segments(problem, S, duration)
        tk = problem.t0 + duration * np.arange(S) / S
        states = np.column_stack([np.interp(tk, t, x), np.interp(tk, t, y),
                                  np.interp(tk, t, H), np.interp(tk, t, psi)])
        z, norm, its = _newton(seg, seg.pack(duration, states), patience)
        info = {"segments": S, "newton_iterations": its, "residual": norm,
                "attempts": attempt + 1}
        if norm <= TOLERANCE:
            T, states = seg.unpack(z)
            rows, joins = seg.record(T, states)
            info["wall_time_s"] = time.perf_counter() - wall
            info["junction_rows"] = joins
            return rows, info
        S *= 2
    info["wall_time_s"] = time.perf_counter() - wall
    return None, info


@kernel()
def _full_system_heading(rows, first, last, V, K, eom, fld):
    """Integrate the full state-costate system over rows ``first .. last`` (one segment's
    RK4 steps) from the costate of row ``first``; the largest |psi_full - psi| met, and the
    largest |H_full - H| (H_full = L + lambda . F)."""
    x, y, t, H, psi = rows[first, 1], rows[first, 2], rows[first, 0], rows[first, 3], \
        rows[first, 4]
    l1, l2, _ = costates(x, y, t, H, psi, V, K, eom, fld)
    st = np.array([x, y, l1, l2, 0.0])
    k1 = np.empty(5)
    k2 = np.empty(5)
    k3 = np.empty(5)
    k4 = np.empty(5)
    tmp = np.empty(5)
    dpsi = 0.0
    dh = 0.0
    for r in range(first, last):
        h = rows[r + 1, 0] - rows[r, 0]
        t = rows[r, 0]
        full_rhs(t, st, V, K, eom, fld, k1)
        for i in range(5):
            tmp[i] = st[i] + 0.5 * h * k1[i]
        full_rhs(t + 0.5 * h, tmp, V, K, eom, fld, k2)
        for i in range(5):
            tmp[i] = st[i] + 0.5 * h * k2[i]
        full_rhs(t + 0.5 * h, tmp, V, K, eom, fld, k3)
        for i in range(5):
            tmp[i] = st[i] + h * k3[i]
        full_rhs(t + h, tmp, V, K, eom, fld, k4)
        for i in range(5):
            st[i] += h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i])
        ps = optimal_heading(st[0], st[1], st[2], st[3], eom, fld)
        d = abs((ps - rows[r + 1, 4] + math.pi) % (2 * math.pi) - math.pi)
        dpsi = max(dpsi, d)
        hf = full_rhs(t + h, st, V, K, eom, fld, k1)
        dh = max(dh, abs(hf - rows[r + 1, 3]))
    return dpsi, dh


def necessary_conditions(problem, rows, joins=None) -> dict:
    """Residuals of Pontryagin's necessary conditions along recorded rows [t, x, y, H, psi,
    J] (``joins``: row indices where a new shooting segment starts).

    * ``heading_rad``: the largest difference between the reduced system's heading and
      the heading psi = argmin H of the full state-costate system integrated segment by
      segment from the same costate (eq. 18 with eqs. 24-26, against eqs. 38, 66);
    * ``hamiltonian_full``: the largest |L + lambda . F - H| met there, over L0;
    * ``hamiltonian_rate``: max |H(t) - H(tf) + int_t^tf K g_t dt| / L0 (eqs. 15-17);
    * ``transversality``: |H(tf) - H_required(tf)| / L0 (eqs. 14, 23, 63);
    * ``miss``: the distance from the target at tf over the start-target distance;
    * ``junction_*``: the largest jumps of position (length units), H (/ L0) and psi (rad)
      between segments, measured by flying each segment's last step again.
    """
    p = problem
    rows = np.ascontiguousarray(rows)
    joins = np.zeros(0, np.int64) if joins is None else np.asarray(joins, np.int64)
    bounds = np.concatenate([[0], joins, [rows.shape[0] - 1]])
    dpsi = dh = 0.0
    for a, b in zip(bounds[:-1], bounds[1:], strict=True):
        if b > a:
            d1, d2 = _full_system_heading(rows, int(a), int(b), p.V, p.K, p.eom, p.fields)
            dpsi, dh = max(dpsi, d1), max(dh, d2)
    t, x, y = rows[:, ROW.t], rows[:, ROW.x], rows[:, ROW.y]
    H_expected = _hamiltonian_guess(p, t, x, y, rows[:, ROW.psi])
    H_expected += rows[-1, ROW.H] - H_expected[-1]
    e = rows[-1]
    h_req = terminal_hamiltonian(e[1], e[2], e[0], e[4], p.target[2], p.target[3], p.V, p.K,
                                 p.eom, p.fields)
    miss = math.hypot(*(e[1:3] - p.target_position(e[0])))
    jumps = np.zeros((max(joins.size, 1), 3))
    end = np.empty(NSTATE)
    none = np.empty((0, NSTATE + 1))
    for q, r in enumerate(joins):
        prev = rows[r - 1]
        fly_arc(np.ascontiguousarray(prev[1:6]), prev[0], rows[r, 0] - prev[0], 1,
                p.dynamics, p.fields, p.box, end, none)
        jumps[q] = (math.hypot(*(end[:2] - rows[r, 1:3])), abs(end[2] - rows[r, 3]),
                    abs(math.remainder(end[3] - rows[r, 4], 2 * math.pi)))
    L0 = max(abs(p.L0), 1e-300)
    return {"heading_rad": float(dpsi), "hamiltonian_full": float(dh / L0),
            "hamiltonian_rate": float(np.max(np.abs(rows[:, ROW.H] - H_expected)) / L0),
            "transversality": float(abs(e[3] - h_req) / L0),
            "miss": float(miss / max(p.distance, 1e-300)),
            "junction_position": float(jumps[:, 0].max()),
            "junction_hamiltonian": float(jumps[:, 1].max() / L0),
            "junction_heading_rad": float(jumps[:, 2].max())}
