"""Fixed-duration arcs of the reduced-order system, for multiple shooting.

:mod:`tfopt.core.shooting` integrates an extremal until it reaches the target (a free final
time, located by events). A multiple-shooting method needs arcs of given duration instead:
from a state [x, y, H, psi, J] at t_start, ``n`` RK4 steps of the same scheme
(:func:`tfopt.core.shooting.rk4_step`, at step ``duration / n``). An arc fails (NaN end)
where it leaves the terrain's box or the reduced formulation's domain (n . F <= 0).
"""

from __future__ import annotations

import numpy as np

from tfopt.core.jit import kernel
from tfopt.core.layout import NSTATE
from tfopt.core.optimality import reduced_rhs
from tfopt.core.shooting import rk4_step


@kernel()
def fly_arc(start, t_start, duration, n, dyn, fld, box, end, rows):
    """One arc of ``n`` RK4 steps from ``start`` ([x, y, H, psi, J]) at ``t_start``, for the
    vehicle and cost ``dyn`` (a :class:`~tfopt.core.layout.Dynamics`).

    Writes the end state to ``end`` (NaN if the arc failed) and, when ``rows`` has n + 1
    rows, every step as [t, x, y, H, psi, J] (a (0, 6) array: nothing recorded). Returns
    whether the arc stayed in the box and in the formulation's domain.
    """
    st = np.empty(NSTATE)
    new = np.empty(NSTATE)
    k1 = np.empty(NSTATE)
    dnew = np.empty(NSTATE)
    record = rows.shape[0] == n + 1
    for c in range(NSTATE):
        st[c] = start[c]
    h = duration / n
    ok = reduced_rhs(t_start, st, dyn.V, dyn.K, dyn.eom, fld, k1) > 0.0
    if record:
        rows[0, 0] = t_start
        for c in range(NSTATE):
            rows[0, c + 1] = st[c]
    for s in range(n):
        if not ok and not record:
            break
        t = t_start + s * h
        m = rk4_step(t, st, h, dyn, fld, k1, new, dnew)
        ok = ok and m > 0.0 and box[0] <= new[0] <= box[1] and box[2] <= new[1] <= box[3]
        for c in range(NSTATE):
            st[c] = new[c]
            k1[c] = dnew[c]
        if record:
            rows[s + 1, 0] = t_start + (s + 1) * h
            for c in range(NSTATE):
                rows[s + 1, c + 1] = st[c]
    for c in range(NSTATE):
        end[c] = st[c] if ok else np.nan
    return ok


@kernel()
def fly_arcs(starts, t_starts, durations, steps, dyn, fld, box, ends):
    """:func:`fly_arc` for every row: arc i from ``starts[i]`` ([x, y, H, psi], J = 0) at
    ``t_starts[i]`` over ``durations[i]`` in ``steps[i]`` steps, its end to ``ends[i]``."""
    start = np.zeros(NSTATE)
    none = np.empty((0, NSTATE + 1))
    for i in range(starts.shape[0]):
        for c in range(4):
            start[c] = starts[i, c]
        fly_arc(start, t_starts[i], durations[i], steps[i], dyn, fld, box, ends[i], none)
