"""Rendezvous on mission-scale routes: a moving target over static threats.

With static threats the running cost L = (1 - K) + K g does not depend on time; only the
target moves. Along an extremal the Hamiltonian is then constant (H' = K g_t = 0), and
H = L + lambda . F says that the extremal is one of the *static* problem with running cost
L - H = c + K g, c = 1 - K - H: the time weight c is the multiplier of the flight time, and
transversality (H(tf) = lambda(tf) . v_T, eqs. 14, 23, 63) picks its value. Hence a bound:
for any c and any path P from the start to a point q, flown in tau,

    J(P) = C_c(P) + (1 - K - c) tau >= C*_c(q) + (1 - K - c) tau,

C*_c(q) the least c-cost of any path to q (its running cost c + K g). Every path meeting
the target at T costs at least D_c(T) = C*_c(p(T)) + (1 - K - c)(T - t0), for every c, and
the c-optimal path to p(T) attains it when it takes exactly T - t0: it is then the best path
meeting the target at T.

The method (:func:`solve_rendezvous`):

1. the lattice of :mod:`tfopt.solvers.lattice` over the planning region, one Dijkstra from
   the start for each time weight c of :data:`TIME_WEIGHTS` (times 1 - K; more, up to
   :data:`MAX_TIME_WEIGHT`, while none meets the target), with the flight time along its
   tree of best paths to every node;
2. along the target's track, sampled every half lattice spacing of its motion, the
   *interceptions* of each c: where the flight time of the c-optimal path to the target's
   position crosses T - t0. Each is a lattice path that meets the target (at the lattice's
   resolution), with its J;
3. the cheapest of them that differ (other corridors, or arrival times more than
   :data:`DISTINCT_TIME` apart), up to :data:`CANDIDATES`, are refined as
   :mod:`tfopt.solvers.corridor` refines a corridor: a transcription with the target moving
   (:func:`tfopt.solvers.transcription.transcribe`), block refinement keeping each inner
   block's duration (:func:`tfopt.solvers.transcription.transcribe_blocks`), and multiple
   shooting of the reduced-order system, whose terminal conditions are the moving target's
   (:mod:`tfopt.solvers.multishoot`); a candidate whose lattice J exceeds the best
   extremal's by more than :data:`tfopt.solvers.corridor.LATTICE_ERROR` is dropped;
4. the cheapest extremal is the answer, with its necessary conditions.

The bound D_c itself is not used to prune: on the lattice it holds only up to the lattice's
errors (direction, quadrature, the target's position rounded to a node), which are larger
than the differences between candidates.
"""

from __future__ import annotations

import math
import time

import numpy as np

from tfopt.core.jit import kernel
from tfopt.core.layout import ROW
from tfopt.solvers import SolverOutcome
from tfopt.solvers.lattice import _edge_cost

# time weights c / (1 - K) of the Dijkstras (a factor 2 apart: a candidate from either side of
# the optimal weight lies in its basin); while none meets the target (a chase: only paths near
# the fastest do) the weight is raised fourfold, up to MAX_TIME_WEIGHT
TIME_WEIGHTS = (0.125, 0.25, 0.5, 1.0, 2.0, 4.0, 8.0, 16.0)
MAX_TIME_WEIGHT = 4096.0
CANDIDATES = 3
DISTINCT_TIME = 0.1  # of the flight time: interceptions this far apart are distinct anyway
TRACK_SAMPLES_MAX = 4000
KIND = "multiple-shooting extremal seeded by the global rendezvous search"


def takes(problem) -> bool:
    """Whether this method applies: a moving target and no moving threat."""
    return bool(np.any(problem.target[2:])) and not np.any(problem.fields.threats[:, 4:6])


@kernel(nogil=True)
def _tree_times(order, pred, ny, h, V, eom, tab):
    """Flight time from the source to every node along its tree of best paths (``pred``;
    ``order``: the reached nodes, the source first and every node after its predecessor),
    each edge's time by Simpson's rule on the half-lattice ``tab`` (whose first row is 1);
    infinite where not reached."""
    tau = np.full(pred.shape[0], np.inf)
    for a in order:
        u = pred[a]
        if u < 0:
            tau[a] = 0.0
            continue
        i = u // ny
        j = u % ny
        tau[a] = tau[u] + _edge_cost(i, j, a // ny - i, a % ny - j, h, V, eom, tab)
    return tau


def interceptions(problem, nodes=None):
    """The lattice search of steps 1-2 (see the module docstring): ``(candidates, info,
    lattice shape)``,
    candidates dicts with ``cost`` (J of the lattice path), ``T`` (the meeting time),
    ``weight`` (c / (1 - K)), ``path`` ((n, 2) points, start to the target's position at T)
    and ``nodes``, cheapest first; ``info`` with the lattice's shape, the weights searched
    and the wall time."""
    from tfopt.core.shooting import parallel_items
    from tfopt.solvers.lattice import (
        LATTICE_NODES,
        _half_lattice,
        _nearest_node,
        dijkstra,
        geometry,
        nearest_nodes,
    )

    wall = time.perf_counter()
    box, h, nx, ny, sub, offs = geometry(problem, LATTICE_NODES if nodes is None else nodes)
    tab = _half_lattice(box[0], box[2], h, nx, ny, sub, problem.t0, problem.K, problem.fields)
    times = tab.copy()
    times[0] = 1.0
    nominal = 1.0 - problem.K
    floor = nominal - float(tab[0].min())  # c + K g > 0 everywhere: positive edge costs
    s_node = _nearest_node(problem.x0, problem.y0, box[0], box[2], h, nx, ny)
    # the target's track, every half lattice spacing of its motion, while inside the region
    speed = float(np.hypot(*problem.target[2:]))
    horizon = float(problem.t_max - problem.t0)
    dT = max(0.5 * h / speed, horizon / TRACK_SAMPLES_MAX)
    T = problem.t0 + dT * np.arange(1, int(horizon / dT) + 1)
    pos = problem.target[:2] + np.outer(T, problem.target[2:])
    inside = ((pos[:, 0] >= box[0]) & (pos[:, 0] <= box[1]) & (pos[:, 1] >= box[2])
              & (pos[:, 1] <= box[3]))
    T, pos = T[inside], pos[inside]
    q = nearest_nodes(pos[:, 0], pos[:, 1], box[0], box[2], h, nx, ny)

    def search(w):
        """One time weight's Dijkstra from the start: (c-costs, predecessors, flight times)."""
        c = w * nominal
        tab_c = tab.copy()
        tab_c[0] += c - nominal
        d_s, pred = dijkstra(tab_c, nx, ny, offs, h, problem.V, problem.eom, s_node, True)
        reached = np.flatnonzero(np.isfinite(d_s))
        tau = _tree_times(reached[np.argsort(d_s[reached], kind="stable")], pred, ny, h,
                          problem.V, problem.eom, times)
        return d_s, pred, tau

    found, weights = [], []
    batch = [w for w in TIME_WEIGHTS if w * nominal > floor]
    while batch:
        out = [None] * len(batch)

        def run(k, batch=batch, out=out):
            out[k] = search(batch[k])

        parallel_items(run, len(batch))  # (the searches release the GIL)
        for w, (d_s, pred, tau) in zip(batch, out, strict=True):
            weights.append(w)
            found += _crossings(problem, w * nominal - nominal, d_s, pred, tau, T, q,
                                (box, h, nx, ny))
        top = max(batch)
        batch = [4.0 * top] if not found and top < MAX_TIME_WEIGHT else []
    found.sort(key=lambda f: f["cost"])
    info = {"spacing": float(h), "shape": [nx, ny], "directions": int(offs.shape[0]),
            "time_weights": weights, "interceptions": len(found),
            "track_samples": int(T.size), "wall_time_s": time.perf_counter() - wall}
    return found, info, (nx, ny)


def _crossings(problem, extra, d_s, pred, tau, T, q, grid):
    """The interceptions of one time weight (c = 1 - K + ``extra``): where the flight time
    ``tau`` of the best path to the node ``q`` nearest the target's position at T crosses
    T - t0 (candidates as :func:`interceptions` returns them)."""
    from tfopt.solvers.lattice import nearest_nodes, walk

    box, h, nx, ny = grid
    late = tau[q] - (T - problem.t0)  # > 0: the c-optimal path arrives after the target
    ok = np.isfinite(late)
    out = []
    for k in np.flatnonzero(ok[:-1] & ok[1:] & (np.sign(late[:-1]) != np.sign(late[1:]))):
        Tm = T[k] + late[k] / (late[k] - late[k + 1]) * (T[k + 1] - T[k])
        pm = problem.target_position(Tm)
        node = int(nearest_nodes(pm[0], pm[1], box[0], box[2], h, nx, ny))
        chain = walk(node, pred)[::-1]
        i, j = np.divmod(np.asarray(chain), ny)
        path = np.vstack([(problem.x0, problem.y0),
                          np.column_stack([box[0] + i * h, box[2] + j * h])[1:], pm])
        # J of the lattice path: its c-cost less the extra weight on its flight time
        out.append({"cost": float(d_s[node] - extra * tau[node]), "T": float(Tm),
                    "weight": 1.0 + extra / (1.0 - problem.K), "path": path, "nodes": chain})
    return out


def _distinct(found, shape, flight_time):
    """Up to :data:`CANDIDATES` of the cheapest interceptions, each through other lattice
    cells than the ones before it (overlapping them by at most the corridor search's
    MAX_OVERLAP) or meeting the target more than :data:`DISTINCT_TIME` of the flight time
    apart from each."""
    from tfopt.solvers.lattice import MAX_OVERLAP, SEPARATION, dilated

    nx, ny = shape
    kept, masks = [], []
    for f in found:
        if len(kept) >= CANDIDATES:
            break
        i, j = np.divmod(np.asarray(f["nodes"]), ny)
        same = [m[i, j].mean() > MAX_OVERLAP
                and abs(f["T"] - g["T"]) <= DISTINCT_TIME * flight_time
                for g, m in zip(kept, masks, strict=True)]
        if any(same):
            continue
        kept.append(f)
        masks.append(dilated(f["nodes"], nx, ny, SEPARATION))
    return kept


def solve_rendezvous(problem, rng=None, options=None, below: float = math.inf) -> SolverOutcome:
    """The cheapest extremal meeting the moving target over the candidates of the lattice
    search (see the module docstring); the outcome's ``trajectory`` is the recorded
    extremal. ``below``: refine only if the cheapest interception costs less (a check of
    another method's answer of that cost); otherwise the outcome is unsuccessful, with that
    cost in ``info["lattice_best"]``."""
    from tfopt.solvers.corridor import (
        LATTICE_ERROR,
        describe_refinement,
        extremal_outcome,
        refine,
    )

    wall = time.perf_counter()
    if not takes(problem):
        raise ValueError("the rendezvous search needs a moving target and static threats")
    found, lattice, shape = interceptions(problem)
    info = {"lattice": lattice, "candidates": [],
            "lattice_best": found[0]["cost"] if found else math.inf}
    if found and not found[0]["cost"] < below:
        info["wall_time_s"] = time.perf_counter() - wall
        return SolverOutcome(False, f"{KIND}: no interception costs less than {below:.6g}",
                             None, [], info)
    if not found:
        info["wall_time_s"] = time.perf_counter() - wall
        return SolverOutcome(False, f"{KIND}: no lattice path meets the target inside the "
                             "planning region (it may leave the region first: enlarge "
                             "terrain.margin)", None, [], info)
    flight = min(f["T"] for f in found) - problem.t0
    best = None
    for f in _distinct(found, shape, flight):
        entry = {"lattice_cost": f["cost"], "meeting_time": f["T"], "time_weight": f["weight"]}
        info["candidates"].append(entry)
        if best is not None and f["cost"] > (1.0 + LATTICE_ERROR) * best[0][-1, ROW.J]:
            entry["dropped"] = True
            continue
        rows, ms = refine(problem, f["path"], entry)
        if rows is None:
            continue
        entry["cost"] = float(rows[-1, ROW.J])
        if best is None or rows[-1, ROW.J] < best[0][-1, ROW.J]:
            best = (rows, ms, describe_refinement(entry))
    if best is None:
        info["wall_time_s"] = time.perf_counter() - wall
        return SolverOutcome(False, f"{KIND}: no candidate gave an extremal (transcriptions: "
                             + ", ".join(e.get("ipopt_status", "dropped")
                                         for e in info["candidates"]) + ")", None, [], info)
    rows, ms, how = best
    head = (f"{KIND}: cheapest of {len(info['candidates'])} interceptions (lattice "
            f"{lattice['spacing']:.4g} units, {lattice['directions']} directions, "
            f"{len(lattice['time_weights'])} time weights), {how}")
    return extremal_outcome(problem, rows, ms, head, info, wall)
