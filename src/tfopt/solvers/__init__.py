"""Methods over a :class:`~tfopt.problem.ShootingProblem`, chosen by name from ``METHODS``.

Each method takes ``(problem, rng, options)`` and returns a :class:`SolverOutcome`.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from tfopt.problem import Evaluation

# an extremal meets the target when its miss is below this fraction of the start-target
# distance and its transversality error below this fraction of L at the start
MISS_TOLERANCE = 1e-6
HAMILTONIAN_TOLERANCE = 1e-6


@dataclass
class SolverOutcome:
    success: bool
    message: str
    best: Evaluation | None
    candidates: list[Evaluation] = field(default_factory=list)
    info: dict = field(default_factory=dict)
    # the recorded answer, rows [t, x, y, H, psi, J], when it cannot be re-integrated from
    # best's (H0, psi0) (a multiple-shooting extremal); None: integrate best
    trajectory: np.ndarray | None = None
    # whether ``trajectory`` is a direct transcription's path (not an extremal)
    direct: bool = False


def converged(problem, ev: Evaluation, miss_tol=MISS_TOLERANCE, h_tol=HAMILTONIAN_TOLERANCE):
    """Whether an evaluated extremal satisfies the terminal conditions."""
    return (ev.arrived and abs(ev.miss) <= miss_tol * problem.distance
            and abs(ev.h_error) <= h_tol * problem.L0)


def methods() -> dict:
    """``{name: method}``: the table of methods, in the order of
    :data:`tfopt.methods.METHOD_NAMES` (imported on first use: the solvers compile)."""
    from tfopt.solvers.auto import solve_auto
    from tfopt.solvers.paper import solve_paper

    return {"auto": solve_auto, "paper": solve_paper}
