"""The one-shot entry point, :func:`solve` (``tfopt.solve``).

The re-plan loop behind it (plan a stretch, fly it until a pop-up threat, re-plan, bank
limit, assemble the result) is :mod:`tfopt.planning`.
"""

from __future__ import annotations

from tfopt.planning import solve

__all__ = ["solve"]
