"""A fitted bicubic spline as one polynomial per cell (the layout of
:mod:`tfopt.core.spline`), made with numpy alone so that loading a DEM compiles nothing."""

from __future__ import annotations

import numpy as np

# samples at u = 0, 1/3, 2/3, 1 determine a cubic; this inverts the Vandermonde matrix
_U = np.arange(4) / 3.0
_VINV = np.linalg.inv(np.vander(_U, 4, increasing=True))
# cell rows converted at a time: a block's samples and coefficients take about
# 3 * 16 * n * 8 bytes a row (1.4 MB for a 3600-column region), so 64 rows stay near 90 MB
BLOCK_ROWS = 64


def _samples(b: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The sorted distinct sample points ``u`` (4 a cell, shared edges once) of breakpoints
    ``b`` and, per cell, the index into them of its 4 samples, shape ``(cells, 4)``."""
    points = (b[:-1, None] + np.diff(b)[:, None] * _U[None, :]).ravel()
    # scipy wants increasing points; per-cell samples repeat at shared edges, so sort/unique
    u, inverse = np.unique(points, return_inverse=True)
    return u, inverse.reshape(-1, 4)


def piecewise_from_spline(spline, block_rows: int = BLOCK_ROWS):
    """``(bx, by, c)`` for a fitted :class:`~scipy.interpolate.RectBivariateSpline`.

    ``c[i, j, a, b]`` multiplies ``u**a * v**b`` on cell ``(i, j)``, ``u`` and ``v`` the
    offsets from its lower-left corner as fractions of its sides. The spline is sampled at
    4 x 4 points a cell and the Vandermonde inverse applied on both sides, ``block_rows``
    rows of cells at a time into the one output array, so the memory beyond ``c`` is one
    block's samples.
    """
    if block_rows < 1:
        raise ValueError(f"block_rows must be at least 1, not {block_rows}")
    tx, ty = spline.get_knots()
    bx, by = np.unique(tx), np.unique(ty)
    m, n = bx.size - 1, by.size - 1
    ux, ix = _samples(bx)
    uy, iy = _samples(by)
    c = np.empty((m, n, 4, 4))
    for r0 in range(0, m, block_rows):
        r1 = min(r0 + block_rows, m)
        rows = ix[r0:r1]  # (cells in the block, 4), ascending and contiguous in ux
        lo, hi = int(rows.min()), int(rows.max()) + 1
        block = spline(ux[lo:hi], uy)  # (points, all y points)
        # vals[i, j, k, l]: the sample at x point k and y point l of cell (r0 + i, j), a
        # transposed view as in a whole-array conversion, and einsum's own output copied in:
        # einsum's summation order follows these layouts, so the coefficients are the same
        # to the last bit whatever the block size
        vals = block[np.ix_((rows - lo).ravel(), iy.ravel())]
        vals = vals.reshape(r1 - r0, 4, n, 4).transpose(0, 2, 1, 3)
        del block
        # P = Vinv S Vinv^T on each cell
        c[r0:r1] = np.einsum("ak,ijkl,bl->ijab", _VINV, vals, _VINV)
    return bx, by, c
