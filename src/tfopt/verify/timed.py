"""An independent reference where things move: grid seeds for the sparse verifier.

The grid search (:mod:`tfopt.verify.grid`) is static: a fixed target, no moving threat. For a
moving target or moving threats its paths are seeds, not bounds: each is refined by the
sparse collocation (:mod:`tfopt.verify.sparse`, the target and the threats moving), and the
reference is the cheapest that converges. The seeds are chosen from the problem alone, not
from any solver's answer:

* a moving target: fine grid paths to where the target is at :data:`SEED_TIMES` times the
  still-air intercept time;
* moving threats: a fine grid path blind to them, and one with each moving threat frozen
  where it comes closest to that blind path (timed at the airspeed) when the vehicle is
  there.

Both sets are used when both move.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

SEED_TIMES = (1.0, 1.1)  # of the still-air intercept time
GRID_CELLS = 240
NODES = 401


def seed_problems(problem) -> list:
    """The static problems whose grid paths seed the reference (see the module docstring):
    for each target position its threat-blind problem, followed, when threats move, by
    ``("frozen", that problem, the moving threats)`` (frozen on the blind problem's path)."""
    fld = problem.fields
    moves = np.any(fld.threats[:, 4:6] != 0.0, axis=1)
    targets = [problem.target[:2]]
    if np.any(problem.target[2:]):
        T = problem.still_air_intercept()[0]
        targets = [problem.target_position(problem.t0 + f * T) for f in SEED_TIMES]
    out = []
    for at in targets:
        fixed = dataclasses.replace(problem, target=np.array([*at, 0.0, 0.0]))
        blind = dataclasses.replace(fixed, fields=fld._replace(threats=fld.threats[~moves]))
        out.append(blind)
        if moves.any():
            out.append(("frozen", blind, fld.threats[moves]))
    return out


def _frozen(problem, blind_path, moving):
    """``problem`` with each ``moving`` threat frozen where it comes closest to
    ``blind_path`` when that path, flown at the airspeed from t0, is there."""
    t = problem.t0 + np.concatenate(
        [[0.0], np.cumsum(np.hypot(*np.diff(blind_path, axis=0).T))]) / problem.V
    frozen = moving.copy()
    for row in frozen:
        centres = row[:2] + np.outer(t, row[4:6])
        k = int(np.argmin(np.hypot(*(blind_path - centres).T)))
        row[:2] = centres[k]
        row[4:6] = 0.0
    fld = problem.fields
    return dataclasses.replace(problem, fields=fld._replace(
        threats=np.vstack([fld.threats, frozen])))


def seed_paths(problem, cells: int = GRID_CELLS) -> list:
    """The fine grid paths (``cells`` along the longer side of the box) of
    :func:`seed_problems`, in their order: the seeds of the references."""
    from tfopt.verify.grid import grid_search

    paths = []
    blind_path = None
    for seed in seed_problems(problem):
        frozen = isinstance(seed, tuple)  # (after its target's blind seed)
        path = grid_search(_frozen(seed[1], blind_path, seed[2]) if frozen else seed,
                           cells=cells).path
        if not frozen:
            blind_path = path
        paths.append(path)
    return paths


def timed_reference(problem, nodes: int = NODES):
    """The reference J of ``problem`` (the cheapest converged collocation on ``nodes``
    knots over the seeds; nan if none converged) and the collocations, one per seed."""
    from tfopt.verify.sparse import sparse_refine

    results = [sparse_refine(problem, path, nodes=(nodes,))[-1]
               for path in seed_paths(problem)]
    costs = [r.cost for r in results if r.success]
    return (min(costs) if costs else math.nan), results
