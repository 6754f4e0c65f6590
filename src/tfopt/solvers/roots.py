"""What the root finders' callers share: headings wrapped into one turn, and the nearest
of a level's few roots to a heading.

The root finders themselves run compiled (:mod:`tfopt.core.roots`): the scan's brackets,
the curves' corrector, Newton's iterations and the full-step polish.
"""

from __future__ import annotations

import math

import numpy as np

TWO_PI = 2 * math.pi


def wrap(psi):
    """Headings (rad) wrapped into [-pi, pi). (A float is wrapped in plain floats: Python's
    % is numpy's remainder, bit for bit, at a tenth of its cost for one value.)"""
    if isinstance(psi, float):  # (numpy's float64 too)
        return (psi + math.pi) % TWO_PI - math.pi
    return np.remainder(np.asarray(psi) + math.pi, TWO_PI) - math.pi


def nearest(headings, psi):
    """``(index, gap)`` of the heading of the array ``headings`` nearest ``psi`` around the
    circle, gap = |wrap(heading - psi)| (the first of equal ones, or of NaN gaps, as numpy's
    argmin); ``(-1, inf)`` for none. In plain floats: the callers' arrays hold a few roots
    of one level, for which numpy's cost per call is most of the work (the moving example
    asks some 150 times a solve)."""
    best, gap = -1, math.inf
    for i, p in enumerate(headings.tolist()):
        g = abs((p - psi + math.pi) % TWO_PI - math.pi)
        if g != g:
            return i, g
        if g < gap:
            best, gap = i, g
    return best, gap
