"""Waypoints an autopilot can fly safely: chosen in three dimensions, every leg checked.

An autopilot flies a straight leg between two waypoints with its altitude interpolated
linearly. :func:`select` keeps the stations of a vertical profile by Douglas-Peucker in three
dimensions (every station within ``tolerance`` of its leg across the track and within
``vertical_tolerance`` of the leg's altitude), then checks every leg against the raw ground
(:meth:`tfopt.scenario.ground.RawGround.along`, a rigorous lower bound of the clearance) and adds
the station nearest a leg's lowest point until every leg keeps ``min_clearance``.
:func:`check_legs` is the last check before any file is written.
"""

from __future__ import annotations

import numpy as np

from tfopt.scenario.ground import GroundError


class UnsafeLegError(ValueError):
    """A leg cannot be made to keep the minimum clearance; the message says where."""


def _deviation(x, y, h, i, k):
    """max(cross-track, vertical) deviation of stations i+1..k-1 from the leg i -> k, each
    as ``(horizontal distance, |altitude - leg altitude|)``."""
    px, py, ph = x[i + 1:k], y[i + 1:k], h[i + 1:k]
    dx, dy = x[k] - x[i], y[k] - y[i]
    d2 = dx * dx + dy * dy
    u = np.zeros(len(px)) if d2 == 0 else np.clip(((px - x[i]) * dx + (py - y[i]) * dy) / d2,
                                                  0.0, 1.0)
    across = np.hypot(px - (x[i] + u * dx), py - (y[i] + u * dy))
    vertical = np.abs(ph - (h[i] + u * (h[k] - h[i])))
    return across, vertical


def douglas_peucker_3d(x, y, h, tolerance: float, vertical_tolerance: float) -> np.ndarray:
    """Indices kept: first, last and every split point, so that each station between two
    kept ones lies within ``tolerance`` of their segment across the track and within
    ``vertical_tolerance`` of its linearly interpolated altitude."""
    x, y, h = (np.asarray(a, float) for a in (x, y, h))
    n = len(x)
    if n < 3:
        return np.arange(n)
    keep = np.zeros(n, dtype=bool)
    keep[[0, n - 1]] = True
    stack = [(0, n - 1)]
    while stack:
        i, k = stack.pop()
        if k <= i + 1:
            continue
        across, vertical = _deviation(x, y, h, i, k)
        score = np.maximum(across / tolerance, vertical / vertical_tolerance)
        j = int(np.argmax(score))
        if score[j] > 1.0:
            m = i + 1 + j
            keep[m] = True
            stack += [(i, m), (m, k)]
    return np.flatnonzero(keep)


def leg_clearance(ground, x, y, h, idx) -> tuple[np.ndarray, np.ndarray]:
    """Per leg ``idx[m] -> idx[m + 1]``: a lower bound of its clearance over the raw ground
    and where along the leg (distance from its start) the bound is smallest."""
    a, b = idx[:-1], idx[1:]
    try:
        samples = ground.along(x[a], y[a], x[b], y[b])
    except GroundError as err:
        raise UnsafeLegError(f"a leg cannot be checked: {err}") from None
    return samples.min_clearance(h[a], h[b])


def select(ground, x, y, h, tolerance: float, vertical_tolerance: float,
           min_clearance: float) -> tuple[np.ndarray, np.ndarray]:
    """Waypoints among the stations ``(x, y, h)``: indices, and each leg's clearance bound.

    Raises :class:`UnsafeLegError` when a leg between two neighbouring stations does not
    keep ``min_clearance`` (the profile itself is unsafe there).
    """
    x, y, h = (np.asarray(a, float) for a in (x, y, h))
    idx = douglas_peucker_3d(x, y, h, tolerance, vertical_tolerance)
    along = np.concatenate([[0.0], np.cumsum(np.hypot(np.diff(x), np.diff(y)))])
    for _ in range(len(x)):
        low, at = leg_clearance(ground, x, y, h, idx)
        bad = np.flatnonzero(low < min_clearance)
        if not len(bad):
            return idx, low
        added = []
        for m in bad:
            i, k = idx[m], idx[m + 1]
            if k == i + 1:
                raise UnsafeLegError(
                    f"the leg from station {i} to {i + 1} keeps only {low[m]:.3f} of the "
                    f"{min_clearance:g} clearance over {ground.source}")
            # the station whose along-track position is nearest the leg's lowest point
            leg = np.hypot(x[k] - x[i], y[k] - y[i])
            frac = at[m] / leg if leg > 0 else 0.5
            target = along[i] + frac * (along[k] - along[i])
            j = i + 1 + int(np.argmin(np.abs(along[i + 1:k] - target)))
            added.append(j)
        idx = np.union1d(idx, added)
    raise UnsafeLegError("no safe set of waypoints found")  # unreachable: adds one per pass


def check_legs(ground, x, y, h, idx, min_clearance: float, what: str) -> float:
    """The last check before writing: every leg of ``idx`` keeps ``min_clearance`` over the
    raw ground. Returns the smallest clearance bound; raises :class:`UnsafeLegError`."""
    low, at = leg_clearance(ground, np.asarray(x, float), np.asarray(y, float),
                            np.asarray(h, float), np.asarray(idx))
    m = int(np.argmin(low))
    if low[m] < min_clearance:
        raise UnsafeLegError(f"{what}: leg {m + 1} keeps only {low[m]:.3f} of the "
                             f"{min_clearance:g} clearance over {ground.source} "
                             f"({at[m]:.1f} along it)")
    return float(low[m])
