"""Paths that are not extremals, flown: a heading schedule through the equations of motion.

A direct transcription's path is a local optimum of the direct method, not an extremal of the
reduced-order system: it is flown through the same equations of motion as the extremals (its
headings interpolated in time, a linear correction a + b s of them found by Newton so that the
flown path meets the target at the schedule's arrival time), so that the plan is a real path
with a real cost; H along it is what the Hamiltonian would be there (transversality at the
arrival, H' = K g_t).
"""

from __future__ import annotations

import math

import numpy as np

from tfopt.core.fields import penalties
from tfopt.core.optimality import terminal_hamiltonian
from tfopt.core.paths import fly_headings

CORRECTIONS = 8  # Newton steps of the heading correction


def fly_schedule(problem, tk, psik, final_time):
    """The heading schedule ``psik`` at times ``tk`` (increasing, from the problem's t0 to
    ``final_time``) flown from the start: rows [t, x, y, H, psi, J]."""
    psik = np.unwrap(np.asarray(psik, float))
    tk = np.asarray(tk, float)
    s = (tk - tk[0]) / (tk[-1] - tk[0])
    out = np.empty((int(math.ceil((final_time - problem.t0) / problem.dt)) + 2, 5))

    def fly(correction):
        """The headings plus a + b s, flown: rows in ``out`` and the miss vector."""
        n = fly_headings(tk, psik + correction[0] + correction[1] * s, problem.x0,
                         problem.y0, final_time, problem.dt, problem.dynamics,
                         problem.fields, out)
        return n, out[n - 1, 1:3] - problem.target_position(final_time)

    corr = np.zeros(2)
    n, miss = fly(corr)
    for _ in range(CORRECTIONS):
        if math.hypot(*miss) <= 1e-9 * problem.distance:
            break
        jac = np.column_stack([(fly(corr + e)[1] - miss) / 1e-7 for e in np.eye(2) * 1e-7])
        try:
            corr = corr - np.linalg.solve(jac, miss)
        except np.linalg.LinAlgError:
            break
        n, miss = fly(corr)
    n, miss = fly(corr)  # the rows in ``out`` are those of the last trial: fly the answer
    out = out[:n].copy()
    return np.column_stack([out[:, :3], hamiltonian_along(problem, out), out[:, 3:]])


def hamiltonian_along(problem, out):
    """H(t) on flown rows ``[t, x, y, psi, J]``: transversality at the last row, then
    H(t) = H(tf) - int_t^tf K g_t dt (trapezoid rule)."""
    t, x, y = (np.ascontiguousarray(out[:, c]) for c in range(3))
    h_end = terminal_hamiltonian(x[-1], y[-1], t[-1], out[-1, 3], problem.target[2],
                                 problem.target[3], problem.V, problem.K, problem.eom,
                                 problem.fields)
    gt = problem.K * penalties(x, y, t, problem.fields, 3)
    steps = 0.5 * (gt[1:] + gt[:-1]) * np.diff(t)
    return h_end - np.concatenate([np.cumsum(steps[::-1])[::-1], [0.0]])


def miss_of(problem, rows) -> float:
    """Distance from a path's last row (rows [t, x, y, ...]) to the target then."""
    end = rows[-1]
    return math.hypot(*(end[1:3] - problem.target_position(end[0])))
