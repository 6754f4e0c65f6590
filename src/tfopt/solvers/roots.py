"""What the root finders' callers share: headings wrapped into one turn.

The root finders themselves run compiled (:mod:`tfopt.core.roots`): the scan's brackets,
the curves' corrector, Newton's iterations and the full-step polish.
"""

from __future__ import annotations

import math

import numpy as np


def wrap(psi):
    """Headings (rad) wrapped into [-pi, pi)."""
    return np.remainder(np.asarray(psi) + math.pi, 2 * math.pi) - math.pi
