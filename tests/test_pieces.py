"""The per-cell polynomials of :func:`tfopt.core.pieces.piecewise_from_spline`.

A bicubic spline with ``s = 0`` is one bicubic polynomial on each knot cell (de Boor, *A
Practical Guide to Splines*, ch. XVII; scipy's RectBivariateSpline docs), so 4 x 4 samples
a cell determine it exactly. The block-by-block conversion must give the coefficients of a
per-cell solve of the 4 x 4 Vandermonde systems, whatever the block size, and the pieces
must reproduce scipy's values and derivatives at random points.
"""

import numpy as np
import pytest
from scipy.interpolate import RectBivariateSpline

from tfopt.core.pieces import piecewise_from_spline
from tfopt.core.spline import bicubic_eval

RTOL = 1e-12


def random_spline(seed: int, rows: int = 23, cols: int = 17) -> RectBivariateSpline:
    """An interpolating bicubic spline through random heights on an uneven grid."""
    rng = np.random.default_rng(seed)
    x = np.cumsum(rng.uniform(0.5, 2.0, rows)) * 30.0
    y = np.cumsum(rng.uniform(0.5, 2.0, cols)) * 30.0
    z = rng.normal(0.0, 100.0, (rows, cols))
    return RectBivariateSpline(x, y, z, kx=3, ky=3, s=0)


def per_cell(spline: RectBivariateSpline) -> np.ndarray:
    """Coefficients cell by cell: the spline at u, v = 0, 1/3, 2/3, 1 of each cell, then
    V c V^T = S solved for c (V the Vandermonde matrix of those points)."""
    tx, ty = spline.get_knots()
    bx, by = np.unique(tx), np.unique(ty)
    u = np.arange(4) / 3.0
    v = np.vander(u, 4, increasing=True)
    out = np.empty((bx.size - 1, by.size - 1, 4, 4))
    for i in range(bx.size - 1):
        for j in range(by.size - 1):
            s = spline(bx[i] + u * (bx[i + 1] - bx[i]), by[j] + u * (by[j + 1] - by[j]))
            out[i, j] = np.linalg.solve(v, np.linalg.solve(v, s).T).T
    return out


@pytest.mark.parametrize("block_rows", [1, 3, 7, 20, 1000])
def test_blocks_give_the_per_cell_coefficients(block_rows):
    spline = random_spline(1)
    bx, by, c = piecewise_from_spline(spline, block_rows=block_rows)
    assert c.shape == (bx.size - 1, by.size - 1, 4, 4) == (20, 14, 4, 4)
    assert c.flags.c_contiguous
    ref = per_cell(spline)
    scale = np.abs(ref).max()
    np.testing.assert_allclose(c, ref, rtol=RTOL, atol=RTOL * scale)


def test_block_sizes_agree_exactly():
    spline = random_spline(2)
    _, _, whole = piecewise_from_spline(spline, block_rows=10**6)
    for block_rows in (1, 6, 19):  # 6 and 19 do not divide the 20 rows of cells
        _, _, c = piecewise_from_spline(spline, block_rows=block_rows)
        # the same arithmetic on each cell, so the same bits (the kernels' results, and the
        # optimiser's path through rough terrain, must not depend on the block size)
        np.testing.assert_array_equal(c, whole)


def test_pieces_reproduce_the_spline():
    spline = random_spline(3)
    bx, by, c = piecewise_from_spline(spline, block_rows=7)
    rng = np.random.default_rng(4)
    px = rng.uniform(bx[0], bx[-1], 200)
    py = rng.uniform(by[0], by[-1], 200)
    got = np.array([bicubic_eval(bx, by, c, a, b) for a, b in zip(px, py)])
    orders = [(0, 0), (1, 0), (0, 1), (2, 0), (1, 1), (0, 2)]
    for k, (dx, dy) in enumerate(orders):
        want = spline.ev(px, py, dx=dx, dy=dy)
        np.testing.assert_allclose(got[:, k], want, rtol=1e-9,
                                   atol=1e-9 * np.abs(want).max(), err_msg=f"d{dx},{dy}")


def test_block_rows_must_be_positive():
    with pytest.raises(ValueError, match="block_rows"):
        piecewise_from_spline(random_spline(5), block_rows=0)
