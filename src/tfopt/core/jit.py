"""The one compilation policy of tfopt's kernels.

Every compiled function is cached on disk (compiled once per installation) and uses numpy's
floating-point error model: a division by zero gives inf or NaN, as in numpy, instead of a
Python exception. The kernels already treat a non-finite state as leaving the domain of the
reduced formulation, and the check-free divisions are about three times faster on the
reduced-order right-hand side (measured: 190 ns against 64 ns per evaluation on the hill).
IEEE semantics are kept (no fastmath): NaN and infinity tests must stay meaningful.
"""

from __future__ import annotations

from numba import njit


def kernel(*, inline: str = "never", nogil: bool = False):
    """Decorator: compile a kernel with tfopt's policy (see the module docstring)."""
    return njit(cache=True, error_model="numpy", inline=inline, nogil=nogil)
