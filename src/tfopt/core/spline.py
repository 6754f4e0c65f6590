"""Compiled evaluation of a bicubic spline held as one polynomial per cell.

The spline is the one :class:`scipy.interpolate.RectBivariateSpline` builds (``kx = ky = 3``,
``s = 0``). Inside each knot interval it is exactly a bicubic polynomial, so
:func:`tfopt.core.pieces.piecewise_from_spline` converts it once into per-cell
coefficients: with breakpoints ``bx`` (length m + 1), ``by`` (length n + 1) and ``c`` of
shape (m, n, 4, 4),

    s(x, y) = sum_ab c[i, j, a, b] u^a v^b,   u = (x - bx[i]) / hx_i,  v = (y - by[j]) / hy_j,

for bx[i] <= x <= bx[i + 1]. Evaluation is then allocation-free Horner arithmetic. Outside the
breakpoints the end polynomials extend; callers that must not extrapolate check bounds first.
"""

from __future__ import annotations

from tfopt.core.jit import kernel


@kernel(inline="always")
def _interval(b, x):
    """Index i of the interval [b[i], b[i + 1]] holding x, clamped to the end intervals.

    A DEM's breakpoints are uniform but for the end intervals (the spline's not-a-knot
    ends), so a guess from the mean spacing followed by a short walk finds the interval in
    a step or two; any increasing breakpoints are handled correctly.
    """
    last = b.shape[0] - 2
    if x <= b[0]:
        return 0
    if x >= b[last + 1]:
        return last
    i = int((x - b[0]) / (b[last + 1] - b[0]) * (last + 1))
    i = min(max(i, 0), last)
    while x < b[i]:
        i -= 1
    while x > b[i + 1]:
        i += 1
    return i


@kernel(inline="always")
def _cubic(c, i, j, a, v):
    """Row a of cell (i, j) in v: ``(q, q_v, q_vv)`` of q(v) = sum_b c[i, j, a, b] v^b."""
    c0 = c[i, j, a, 0]
    c1 = c[i, j, a, 1]
    c2 = c[i, j, a, 2]
    c3 = c[i, j, a, 3]
    return (c0 + v * (c1 + v * (c2 + v * c3)), c1 + v * (2.0 * c2 + v * 3.0 * c3),
            2.0 * c2 + 6.0 * c3 * v)


@kernel(inline="always")
def bicubic_eval(bx, by, c, x, y):
    """Spline value and derivatives ``(s, s_x, s_y, s_xx, s_xy, s_yy)`` at (x, y)."""
    i = _interval(bx, x)
    j = _interval(by, y)
    rx = 1.0 / (bx[i + 1] - bx[i])  # (two divisions, the rest products)
    ry = 1.0 / (by[j + 1] - by[j])
    u = (x - bx[i]) * rx
    v = (y - by[j]) * ry
    # q_a(v) = sum_b c[a, b] v^b and its first two v-derivatives, for a = 0..3
    q0, q0v, q0vv = _cubic(c, i, j, 0, v)
    q1, q1v, q1vv = _cubic(c, i, j, 1, v)
    q2, q2v, q2vv = _cubic(c, i, j, 2, v)
    q3, q3v, q3vv = _cubic(c, i, j, 3, v)
    # then in u: p(u) = sum_a q_a u^a, p' and p''
    s = q0 + u * (q1 + u * (q2 + u * q3))
    su = q1 + u * (2.0 * q2 + u * 3.0 * q3)
    suu = 2.0 * q2 + 6.0 * q3 * u
    sv = q0v + u * (q1v + u * (q2v + u * q3v))
    suv = q1v + u * (2.0 * q2v + u * 3.0 * q3v)
    svv = q0vv + u * (q1vv + u * (q2vv + u * q3vv))
    return s, su * rx, sv * ry, suu * (rx * rx), suv * (rx * ry), svv * (ry * ry)
