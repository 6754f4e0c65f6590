"""The shooting problem: unknown initial conditions (H0, psi0) -> residuals and cost.

:class:`ShootingProblem` knows nothing of how its unknowns are searched for; the methods in
:mod:`tfopt.solvers` work over it. It is built for one planning instant ``t0`` from one
position, with the threats known at ``t0``, so that a re-plan is just another problem.

Unknowns: ``H0`` (the Hamiltonian at t0) and ``psi0`` (the initial heading, rad). When the
target is fixed and no known threat moves, H is constant and must vanish at arrival, so H0 = 0
and only psi0 is unknown (``hamiltonian_known``).

Residuals at the closest approach: the signed miss distance and H(tf) - H_required(tf), made
dimensionless by the start-target distance and by the running cost L at the start.
"""

from __future__ import annotations

import contextlib
import functools
import math
from dataclasses import dataclass, field

import numpy as np

from tfopt.core.fields import FieldArrays, cost_rate
from tfopt.core.layout import (
    BRANCHES,
    NROW,
    NSUMMARY,
    STATUS_ARRIVED,
    SUMMARY,
    Dynamics,
    Goal,
    Origin,
    Stepping,
    dynamics,
)
from tfopt.core.paths import straight_leg, two_leg_bound
from tfopt.core.shooting import shoot, shoot_batch
from tfopt.scenario import model

# integration resolution: steps over the direct path, and steps per feature crossing
STEPS_PER_PATH = 400
STEPS_PER_FEATURE = 10
# extremals are followed up to this multiple of the direct path's cost (and the time that
# cost allows, J / L_min)
TIME_MARGIN = 1.25
# waypoints of the two-leg paths that bound the optimal cost from above: fractions of the
# line to the intercept point along it, and of its length across it
BOUND_ALONG = np.array([0.25, 0.5, 0.75])
BOUND_ACROSS = np.array([-1.0, -0.75, -0.5, -0.3, -0.15, 0.0, 0.15, 0.3, 0.5, 0.75, 1.0])
BOUND_PIECES = 32  # midpoint-rule pieces per leg (relative error about 1e-4)
# a plan costlier than a two-leg path by more than this fraction is not the optimum: the
# issue's tolerance, well above the bound's quadrature error
BOUND_SLACK = 1e-3
# global scans and their refinement integrate with a step COARSE_STEP times the full one;
# every root is then re-solved at the full step. RK4's error grows as the step's fourth
# power: ample for finding roots (not for ranking them, hence the re-solve).
COARSE_STEP = 16
# ... but a coarser step still resolves the narrowest field feature with this many steps
# (over a DEM a feature is two cells). One step a feature halves the DEM scans' work (the
# Jacksboro example 15.4 -> 11.4 ms, its roots re-solved at two steps a feature before the
# full step: commit 9d8ea4e) but loses optima: of 1000 random DEM cases of
# benchmarks.reliability (seeds 1-5) 999 at 1 (500039 +1.7 %: a pair of roots the coarser
# step merges away), 996 at 1.5, 1000 at 2
COARSE_STEPS_PER_FEATURE = 2


@dataclass
class Evaluation:
    """One integrated extremal, summarised."""

    h0: float
    psi0: float
    status: int
    final_time: float
    miss: float  # signed, in length units
    h_error: float
    cost: float
    branch: int = 0  # which pass of the target is the arrival (0: the first)

    @property
    def arrived(self) -> bool:
        return self.status == STATUS_ARRIVED

    @classmethod
    def from_summary(cls, h0, psi0, row, branch=0) -> Evaluation:
        """From a batch summary row (:data:`tfopt.core.layout.SUMMARY_COLUMNS`)."""
        return cls(h0=float(h0), psi0=float(psi0), status=int(row[SUMMARY.status]),
                   final_time=float(row[SUMMARY.final_time]), miss=float(row[SUMMARY.miss]),
                   h_error=float(row[SUMMARY.h_error]), cost=float(row[SUMMARY.J]),
                   branch=int(branch))


def _column(v, n, dtype):
    """``v`` (one value, or n) as a new writable array of n: a read-only array
    (np.broadcast_to) is another numba type, and each type compiles the batch kernel once
    more (seconds). (np.broadcast_to alone costs 10 us, a quarter of a small batch's
    overhead.)"""
    a = np.asarray(v, dtype)
    if a.ndim == 0:
        return np.full(n, a, dtype)
    if a.shape == (n,):
        return a.copy()
    return np.array(np.broadcast_to(a, (n,)))


@dataclass
class ShootingProblem:
    """Shooting formulation of one planning problem (see the module docstring)."""

    V: float
    K: float
    eom: int
    fields: FieldArrays
    target: np.ndarray
    x0: float
    y0: float
    t0: float = 0.0
    box: np.ndarray = field(default_factory=lambda: np.array([-np.inf, np.inf, -np.inf, np.inf]))
    terrain_floor: float = 0.0  # a lower bound of the terrain height
    feature_length: float = math.inf
    evaluations: int = 0

    def __post_init__(self):
        self.distance = float(math.hypot(*(self.target_position(self.t0) - (self.x0, self.y0))))
        self.L0 = float(cost_rate(self.x0, self.y0, self.t0, self.K, self.fields))
        self.hamiltonian_known = (self.target[2] == 0.0 and self.target[3] == 0.0
                                  and not np.any(self.fields.threats[:, 4:6]))
        self.direct_time, self.direct_cost = self._direct_path()
        L_min = 1.0 - self.K + self.K * self.terrain_floor
        self.j_max = TIME_MARGIN * self.direct_cost
        self.t_max = self.t0 + self.j_max / L_min
        # the cost still to come is at least L_min * distance / (fastest closing speed)
        closing = self.V + model.wind_bound(self.fields) + math.hypot(*self.target[2:])
        self.cost_to_go_rate = L_min / closing
        self.dt = min(self.direct_time / STEPS_PER_PATH,
                      self.feature_length / (self.V * STEPS_PER_FEATURE))

    @classmethod
    def from_scenario(cls, scenario, t0=0.0, position=None, known_at=None):
        """The problem of flying ``scenario`` from ``position`` (default: its start) at t0."""
        x0, y0 = position if position is not None else (scenario.start.x, scenario.start.y)
        return cls(V=scenario.vehicle.speed, K=scenario.cost.K, eom=model.eom_code(scenario),
                   fields=model.field_arrays(scenario, t0 if known_at is None else known_at),
                   target=model.target_array(scenario), x0=float(x0), y0=float(y0),
                   t0=float(t0), box=model.domain_box(scenario),
                   terrain_floor=model.terrain_floor(scenario),
                   feature_length=model.feature_length(scenario))

    # -- geometry -------------------------------------------------------------------------
    def target_position(self, t):
        return self.target[:2] + self.target[2:] * t

    def still_air_intercept(self):
        """``(T, seg)``: the time to meet the target flying straight at V in still air, and
        the segment from the start to where it is met."""
        rel = self.target_position(self.t0) - (self.x0, self.y0)
        T = model.intercept_time(rel, self.target[2:], self.V)
        return T, rel + self.target[2:] * T

    def _direct_path(self, n=512):
        """Time and cost of flying the straight line to the intercept point.

        For a fixed target this is an admissible path, so its cost bounds the optimum and
        J / L_min bounds the optimal final time. For a moving target the intercept point is
        the one reachable in still air.
        """
        vt = self.target[2:]
        T, seg = self.still_air_intercept()
        time, cost = straight_leg(self.x0, self.y0, self.t0, seg[0], seg[1], n,
                                  self.dynamics, self.fields)
        if time < 0:
            return T, TIME_MARGIN * 4.0 * T  # no admissible direct path: a loose bound
        return (T if np.any(vt) else time), cost

    # an upper bound of the optimal J, independent of the extremals: an extremal costing more
    # is not the optimum, whatever the scan says (computed when first asked for; solve_auto
    # cuts extremals short a slack above it, with cost_limit: right at it would lose roots
    # whose neighbours are costly)
    @functools.cached_property
    def _two_leg(self):
        """The cheapest path start -> waypoint -> target among waypoints spread along and
        across the line to the (still-air) intercept point, inside the terrain's domain
        (:func:`tfopt.core.paths.two_leg_bound`): ``(cost, path)``, or ``(inf, None)``."""
        seg = self.still_air_intercept()[1]
        across = np.array([-seg[1], seg[0]])
        u, v = np.meshgrid(BOUND_ALONG, BOUND_ACROSS)
        pts = ((self.x0, self.y0) + u.reshape(-1, 1) * seg + v.reshape(-1, 1) * across)
        b = self.box
        inside = ((b[0] <= pts[:, 0]) & (pts[:, 0] <= b[1]) & (b[2] <= pts[:, 1])
                  & (pts[:, 1] <= b[3]))
        pts = np.ascontiguousarray(pts[inside])
        cost, k, arrival = two_leg_bound(self.x0, self.y0, self.t0, pts, self.goal,
                                         BOUND_PIECES, self.dynamics, self.fields)
        if k < 0:
            return math.inf, None
        return float(cost), np.array([(self.x0, self.y0), pts[k],
                                      self.target_position(arrival)])

    @functools.cached_property
    def cost_bound(self) -> float:
        """The cost of the cheapest flyable two-leg path (inf if none): J* <= cost_bound."""
        return self._two_leg[0]

    @functools.cached_property
    def bound_path(self):
        """That path's three corner points (start, waypoint, where it meets the target), an
        initial guess for :func:`tfopt.verify.direct_transcription`; None if none."""
        return self._two_leg[1]

    def beaten_by_bound(self, cost: float) -> bool:
        """Whether a two-leg path is cheaper than ``cost`` by more than :data:`BOUND_SLACK`
        (so that a plan costing that much is certainly not the global optimum)."""
        return cost > self.cost_bound * (1.0 + BOUND_SLACK)

    @contextlib.contextmanager
    def cost_limit(self, j_max: float):
        """Within this context extremals are followed only while they may still cost less
        than ``j_max`` (and for the time that cost allows), if that is tighter than
        :attr:`j_max`; yields whether it is. The limits are restored afterwards."""
        saved = self.j_max, self.t_max
        tighter = j_max < self.j_max
        if tighter:
            self.t_max = self.t0 + (self.t_max - self.t0) * j_max / self.j_max
            self.j_max = j_max
        try:
            yield tighter
        finally:
            self.j_max, self.t_max = saved

    # -- integration ----------------------------------------------------------------------
    @property
    def dynamics(self) -> Dynamics:
        """V, K and the EOM as the kernels take them."""
        return dynamics(self.V, self.K, self.eom)

    @property
    def origin(self) -> Origin:
        """Where and when the extremals start, as the kernels take it."""
        return Origin(float(self.x0), float(self.y0), float(self.t0))

    @property
    def goal(self) -> Goal:
        """The target and the terrain's domain as the kernels take them."""
        return Goal(self.target, self.box)

    def _stepping(self, step=1, t_max=None) -> Stepping:
        """Integration at ``step`` times the full step, followed up to ``t_max``; a coarser
        step than the full one still takes :data:`COARSE_STEPS_PER_FEATURE` steps over the
        narrowest field feature."""
        dt = self.dt * step
        if step > 1:
            dt = min(dt, max(self.dt, self.feature_length / (self.V * COARSE_STEPS_PER_FEATURE)))
        return Stepping(dt=float(dt), t_max=float(self.t_max if t_max is None else t_max),
                        j_max=float(self.j_max), cost_to_go_rate=float(self.cost_to_go_rate))

    def evaluate_batch(self, h0, psi0, step=1, branch=None) -> np.ndarray:
        """Summaries (columns :data:`tfopt.core.layout.SUMMARY_COLUMNS`) of many extremals,
        integrated at ``step`` times the full step.

        With ``branch=None`` every extremal is followed to its end and the result has shape
        (n, BRANCHES, NSUMMARY): one summary per pass of the target. With ``branch`` an integer or
        an array of them, extremal i stops at its pass ``branch[i]``: shape (n, NSUMMARY).
        """
        psi0 = np.array(psi0, dtype=float).ravel()
        h0 = _column(h0, psi0.size, float)
        br = np.full(psi0.size, -1, np.int64) if branch is None else _column(
            branch, psi0.size, np.int64)
        out = np.empty((psi0.size, BRANCHES, NSUMMARY))
        shoot_batch(h0, psi0, br, self.origin,
                    self._stepping(step), self.dynamics, self.fields, self.goal, out)
        self.evaluations += psi0.size
        if branch is None:
            return out
        return out[np.arange(psi0.size), np.minimum(br, BRANCHES - 1)]

    def evaluate(self, h0: float, psi0: float, step=1, branch=0) -> Evaluation:
        """One extremal, arriving at its pass ``branch`` of the target."""
        o = self.evaluate_batch(np.array([h0]), np.array([psi0]), step, np.array([branch]))[0]
        return Evaluation.from_summary(h0, psi0, o, branch)

    def residual(self, h0: float, psi0: float, step=1, branch=0) -> np.ndarray:
        """Dimensionless residuals (miss / distance, H error / L0); NaN if no arrival."""
        ev = self.evaluate(h0, psi0, step, branch)
        return np.array([ev.miss / self.distance, ev.h_error / self.L0])

    def trajectory(self, h0: float, psi0: float, branch=0, t_max: float | None = None):
        """The recorded extremal up to its pass ``branch`` (or up to time ``t_max``, e.g. a
        pop-up's, when given): ``(status, rows [t, x, y, H, psi, J])``."""
        t_max = self.t_max if t_max is None else min(t_max, self.t_max)
        nmax = int(math.ceil((t_max - self.t0) / self.dt)) + 4
        traj = np.empty((nmax + 1, NROW))
        s0 = np.array([self.x0, self.y0, h0, psi0, 0.0])
        status, nrow, _ = shoot(s0, float(self.t0), self._stepping(t_max=t_max), self.dynamics,
                                self.fields, self.goal, traj, np.empty((BRANCHES, NROW)),
                                int(branch))
        self.evaluations += 1
        return int(status), traj[:nrow].copy()
