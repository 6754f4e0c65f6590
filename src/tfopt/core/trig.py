"""sin and cos of one angle together, compiled inline.

The right-hand side of the reduced system needs cos psi and sin psi four times an RK4 step.
Here the angle is reduced once to r in [-pi/4, pi/4] (Cody and Waite's two-part pi/2, exact
for the headings an extremal turns through) and both are Taylor polynomials in r^2, within
2.2e-16 of the C library's (tested); beyond :data:`REDUCED_RANGE` the library's functions
are called. Instead of the library's two calls, a 360-heading scan over Jacksboro takes
4.6 % fewer instructions (valgrind: 40.7 M against 38.8 M).
"""

from __future__ import annotations

import math

from tfopt.core.jit import kernel

TWO_OVER_PI = 2.0 / math.pi
# pi/2 in two parts: the first has 33 significant bits, so k * PIO2_HI is exact for
# |k| < 2**20, and PIO2_LO holds the next 53 bits
PIO2_HI = 1.57079632673412561417e+00
PIO2_LO = 6.07710050650619224932e-11
REDUCED_RANGE = 1.0e5  # |x| (rad) beyond which the library's sin and cos are used

# Taylor coefficients: (-1)^k / (2k + 1)! and (-1)^k / (2k)!, k = 1..7 and 1..8; on
# |r| <= pi/4 the first neglected terms are below 5e-17
S1, S2, S3 = -1.0 / 6.0, 1.0 / 120.0, -1.0 / 5040.0
S4, S5, S6 = 1.0 / 362880.0, -1.0 / 39916800.0, 1.0 / 6227020800.0
S7 = -1.0 / 1307674368000.0
C1, C2, C3 = -0.5, 1.0 / 24.0, -1.0 / 720.0
C4, C5, C6 = 1.0 / 40320.0, -1.0 / 3628800.0, 1.0 / 479001600.0
C7, C8 = -1.0 / 87178291200.0, 1.0 / 20922789888000.0


@kernel(inline="always")
def sincos(x):
    """``(sin x, cos x)``."""
    if not abs(x) < REDUCED_RANGE:  # (and NaN)
        return math.sin(x), math.cos(x)
    k = math.floor(x * TWO_OVER_PI + 0.5)
    r = (x - k * PIO2_HI) - k * PIO2_LO
    z = r * r
    s = r + r * z * (S1 + z * (S2 + z * (S3 + z * (S4 + z * (S5 + z * (S6 + z * S7))))))
    c = 1.0 + z * (C1 + z * (C2 + z * (C3 + z * (C4 + z * (C5 + z * (C6 + z * (C7
                                                                               + z * C8)))))))
    q = int(k) & 3
    if q == 0:
        return s, c
    if q == 1:
        return c, -s
    if q == 2:
        return -s, -c
    return -c, s
