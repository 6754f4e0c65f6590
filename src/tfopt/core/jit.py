"""The one compilation policy of tfopt's kernels.

Every compiled function is cached on disk (compiled once per installation) and uses numpy's
floating-point error model: a division by zero gives inf or NaN, as in numpy, instead of a
Python exception. The kernels already treat a non-finite state as leaving the domain of the
reduced formulation, and the check-free divisions are about three times faster on the
reduced-order right-hand side (measured: 190 ns against 64 ns per evaluation on the hill).

Of LLVM's fast-math flags only two are allowed: ``contract`` (a multiply and an add may fuse
into one rounding) and ``arcp`` (a division may become a product by the reciprocal, so that
one reciprocal serves several divisions). Both change results in their last bits only; the
scan's extremals over a DEM integrate about 10 % faster with them (a 360-heading scan over
Jacksboro: 9.5 ms against 8.5 ms of CPU time; the tangent-EOM moving example 6 %). The flags
that assume no NaN, no infinity or reassociation are not: the kernels' NaN and infinity
tests must stay meaningful, and sums must keep their order.
"""

from __future__ import annotations

import warnings

from numba import njit
from numba.core.errors import NumbaIRAssumptionWarning

FASTMATH = ("contract", "arcp")  # LLVM fast-math flags allowed (see the module docstring)

# numba's SSA pass warns "variable ... is not in scope" where a function inlined at the IR
# level (inline="always") inlines others whose variables are assigned more than once: the
# RK4 step, inlined into the integration loop, holds the DEM's interval search. The
# variable keeps its name and the code is right (the scan's extremals agree with those of
# the step compiled as a call to the last bit or so; the tests check the integration
# against scipy's); the warning, shown at every compilation, is not for users. (The
# inlined step saves the call's 750 bytes of arguments and 20 reference-count updates a
# step: the Jacksboro scan 40 % faster.)
INLINING_WARNING = r"variable '.*' is not in scope"
warnings.filterwarnings("ignore", message=INLINING_WARNING, category=NumbaIRAssumptionWarning)


def kernel(*, inline: str = "never", nogil: bool = False):
    """Decorator: compile a kernel with tfopt's policy (see the module docstring)."""
    return njit(cache=True, error_model="numpy", inline=inline, nogil=nogil,
                fastmath=set(FASTMATH))
