"""A fitted bicubic spline as one polynomial per cell (the layout of
:mod:`tfopt.core.spline`), made with numpy alone so that loading a DEM compiles nothing."""

from __future__ import annotations

import numpy as np

# samples at u = 0, 1/3, 2/3, 1 determine a cubic; this inverts the Vandermonde matrix
_U = np.arange(4) / 3.0
_VINV = np.linalg.inv(np.vander(_U, 4, increasing=True))


def piecewise_from_spline(spline):
    """``(bx, by, c)`` for a fitted :class:`~scipy.interpolate.RectBivariateSpline`."""
    tx, ty = spline.get_knots()
    bx, by = np.unique(tx), np.unique(ty)
    m, n = bx.size - 1, by.size - 1
    xs = (bx[:-1, None] + np.diff(bx)[:, None] * _U[None, :]).ravel()
    ys = (by[:-1, None] + np.diff(by)[:, None] * _U[None, :]).ravel()
    # scipy wants increasing points; per-cell samples repeat at shared edges, so sort/unique
    ux, ix = np.unique(xs, return_inverse=True)
    uy, iy = np.unique(ys, return_inverse=True)
    vals = spline(ux, uy)[np.ix_(ix, iy)].reshape(m, 4, n, 4).transpose(0, 2, 1, 3)
    # P = Vinv S Vinv^T on each cell: c[a, b] multiplies u^a v^b
    c = np.einsum("ak,ijkl,bl->ijab", _VINV, vals, _VINV)
    return bx, by, np.ascontiguousarray(c)
