"""Named columns and argument bundles: what each number the kernels pass is.

The compiled kernels pass plain arrays; these names say where each quantity sits, so that
callers read ``rows[:, ROW.J]`` rather than a bare index. The bundles (:class:`Dynamics`,
:class:`Stepping`, :class:`Goal`) are NamedTuples, which numba passes to a kernel as one
argument and reads by attribute.

=========  =====================================================================
``STATE``  a reduced-order state ``[x, y, H, psi, J]`` (length units, H in cost per
           second, psi in rad from north toward east, J the running cost so far)
``ROW``    a recorded trajectory row ``[t, x, y, H, psi, J]``: the time (s), then the state
``FLOWN``  a row of a flown heading schedule ``[t, x, y, psi, J]``
           (:func:`tfopt.core.paths.fly_headings`)
``SUMMARY`` a batch summary row ``[status, final_time, miss, h_error, J, H_final,
           psi_final]`` of one pass of the target (:func:`tfopt.core.shooting.shoot_batch`)
=========  =====================================================================
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

STATUS_ARRIVED = 0
STATUS_TIMEOUT = 1
STATUS_SINGULAR = 2
STATUS_OUTSIDE = 3
STATUS_MESSAGES = {
    STATUS_ARRIVED: "reached its closest approach to the target",
    STATUS_TIMEOUT: "found no closest approach to the target before the time limit",
    STATUS_SINGULAR: "left the domain of the reduced formulation (wind not slower than the "
    "airspeed along the heading, or a singular costate: a heading that spins)",
    STATUS_OUTSIDE: "left the terrain's domain",
}


class StateColumns(NamedTuple):
    x: int = 0
    y: int = 1
    H: int = 2
    psi: int = 3
    J: int = 4


class RowColumns(NamedTuple):
    t: int = 0
    x: int = 1
    y: int = 2
    H: int = 3
    psi: int = 4
    J: int = 5


class FlownColumns(NamedTuple):
    t: int = 0
    x: int = 1
    y: int = 2
    psi: int = 3
    J: int = 4


class SummaryColumns(NamedTuple):
    status: int = 0
    final_time: int = 1
    miss: int = 2  # signed, in length units
    h_error: int = 3
    J: int = 4
    H_final: int = 5
    psi_final: int = 6


STATE = StateColumns()
ROW = RowColumns()
FLOWN = FlownColumns()
SUMMARY = SummaryColumns()
NSTATE = len(STATE)
NROW = len(ROW)
NSUMMARY = len(SUMMARY)
# columns of a batch summary row, by name
SUMMARY_COLUMNS = SummaryColumns._fields
# passes of the target followed as separate arrival branches
BRANCHES = 3


class Dynamics(NamedTuple):
    """The vehicle and the cost: airspeed ``V`` (units/s), ``K`` of L = (1 - K) + K g, and
    the equation of motion's code (:data:`tfopt.core.arrays.EOM_CODES`)."""

    V: float
    K: float
    eom: int


class Stepping(NamedTuple):
    """How an extremal is integrated and how far it is followed: RK4 steps of ``dt`` (s)
    until ``t_max`` (s), or until its cost so far plus ``cost_to_go_rate`` times its distance
    to the target (a lower bound of the cost still to come) exceeds ``j_max``."""

    dt: float
    t_max: float
    j_max: float
    cost_to_go_rate: float


class Goal(NamedTuple):
    """Where an extremal goes and where it may fly: ``target`` ``[x0, y0, vx, vy]`` (position
    at t = 0 and velocity) and the terrain's domain ``box`` ``[xmin, xmax, ymin, ymax]``."""

    target: np.ndarray
    box: np.ndarray


class Origin(NamedTuple):
    """Where and when a batch of extremals starts: position (x, y) at time t (s)."""

    x: float
    y: float
    t: float


def dynamics(V, K, eom) -> Dynamics:
    """:class:`Dynamics` with one numba type per field (float, float, int): a Python int
    speed would otherwise compile every kernel once more."""
    return Dynamics(float(V), float(K), int(eom))
