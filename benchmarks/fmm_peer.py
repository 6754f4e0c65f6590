"""A fast-marching peer (scikit-fmm) for the isotropic case only.

With the simplified EOM, no wind and static fields, the cost of flying a path is
``int L / V ds``: an isotropic eikonal problem ``|grad J| = L(x, y) / V`` whose value at the
target is the optimal cost. :func:`solve_fmm` solves it on a square lattice over the grid
search's default box by ``skfmm.travel_time`` (second order) from a small disc about the start
(radius ``SOURCE_CELLS`` cells, its interior charged at the start's rate) and interpolates
bilinearly at the target. Wind or the tangent-plane EOM make the speed depend on the
direction of flight, which fast marching cannot handle, and time-dependent fields make the
problem non-stationary: :func:`applies` says when the peer is valid.

The value converges roughly first order with the lattice spacing (the point source limits
it) and, unlike the Dijkstra lattice, is not an upper bound: it approaches the optimum from
below here.
"""

from __future__ import annotations

import time

import numpy as np
import skfmm
from scipy.interpolate import RegularGridInterpolator

from tfopt.core.eom import EOM_SIMPLIFIED
from tfopt.verify.grid import default_box

SOURCE_CELLS = 2.0


def applies(problem) -> bool:
    """True when the problem is an isotropic, static eikonal problem."""
    return (problem.eom == EOM_SIMPLIFIED and problem.fields.dem is None
            and not np.any(problem.fields.wind_affine) and problem.fields.vortices.shape[0] == 0
            and not np.any(problem.target[2:]) and not np.any(problem.fields.threats[:, 4:6]))


def solve_fmm(problem, cells: int):
    """``(J, wall_s)``: the fast-marching cost at the target on ``cells`` cells a side."""
    if not applies(problem):
        raise ValueError("fast marching needs the simplified EOM, no wind, static fields")
    wall = time.perf_counter()
    xmin, xmax, ymin, ymax = default_box(problem)
    h = max(xmax - xmin, ymax - ymin) / cells
    xs = np.arange(xmin, xmax + 0.5 * h, h)
    ys = np.arange(ymin, ymax + 0.5 * h, h)
    X, Y = np.meshgrid(xs, ys, indexing="ij")
    fld = problem.fields
    g = np.full(X.shape, fld.base[0])
    for table in (fld.hills, fld.threats):
        for row in table:
            g += row[2] * np.exp(-((X - row[0]) ** 2 + (Y - row[1]) ** 2) / row[3])
    L = 1.0 - problem.K + problem.K * g
    r0 = SOURCE_CELLS * h
    phi = np.hypot(X - problem.x0, Y - problem.y0) - r0
    T = np.asarray(skfmm.travel_time(phi, problem.V / L, dx=[h, h], order=2))
    tx, ty = (float(v) for v in problem.target[:2])
    J = float(RegularGridInterpolator((xs, ys), T)((tx, ty))) + r0 * problem.L0 / problem.V
    return J, time.perf_counter() - wall


def matched(problem, j_ref, rel_tol=5e-3, series=(100, 200, 400, 800)):
    """The coarsest lattice of ``series`` whose J is within ``rel_tol`` of ``j_ref``."""
    history = []
    for cells in series:
        J, wall = solve_fmm(problem, cells)
        history.append((cells, J, wall))
        if abs(J / j_ref - 1.0) <= rel_tol:
            break
    return history[-1], history

