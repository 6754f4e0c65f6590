"""Long routes in time: a moving target (rendezvous) or moving threats, over the lattice.

The corridor search (:mod:`tfopt.solvers.corridor`) costs a lattice edge without knowing when
it is flown. Here the searches run forward from the start only, and every node carries the
flight time of its best path, so an edge is costed when it is flown and the target is met
where it is then.

**The time weight.** Where the running cost does not depend on time (static threats), the
Hamiltonian is constant along an extremal (H' = K g_t = 0), and H = L + lambda . F says that
the extremal is one of the *static* problem with running cost L - H = c + K g,
c = 1 - K - H: the time weight c is the multiplier of the flight time, and transversality
(H(tf) = lambda(tf) . v_T, eqs. 14, 23, 63) picks its value. Hence, for any c and any path P
from the start to a point q, flown in tau,

    J(P) = C_c(P) + (1 - K - c) tau >= C*_c(q) + (1 - K - c) tau,

C*_c(q) the least c-cost of any path to q, attained by the c-optimal path to p(T) when it
takes exactly T - t0: it is then the best path meeting the target at T. Moving threats make
H vary (H' = K g_t), and the weights are then a family of seeds, no longer a bound.

**The method** (:func:`solve_timed`):

1. the lattice of :mod:`tfopt.solvers.lattice` over the planning region, its half-lattice
   table of the time-independent fields (terrain, wind, static threats), and for each time
   weight c of :data:`TIME_WEIGHTS` (times 1 - K, or the mean running cost when K = 1;
   more, up to :data:`MAX_TIME_WEIGHT`, while none meets the target) one Dijkstra from the
   start (:func:`timed_search`, two weights at a time on two threads): each edge's c-cost
   from the table plus K times the moving threats' penalty where and when it is flown
   (from its tail's time, by Simpson's rule), with the flight time of every node's best
   path;
2. a moving target is *intercepted* along its track (sampled from t0 every half lattice
   spacing of its motion, at least twice) where the flight time of the best path to the
   target's position crosses T - t0; a fixed target is reached by every weight's best path
   to it. Each is a lattice path meeting the target (at the lattice's resolution), with
   its J;
3. the cheapest of them that differ (other corridors, or arrival times more than
   :data:`DISTINCT_TIME` apart), up to :data:`CANDIDATES`, are refined as the corridor
   search refines a corridor: a transcription with the target moving and the threats moving
   (:func:`tfopt.solvers.transcription.transcribe`), block refinement keeping each inner
   block's duration (:func:`tfopt.solvers.transcription.transcribe_blocks`), and multiple
   shooting of the reduced-order system (:mod:`tfopt.solvers.multishoot`, whose terminal
   conditions are the moving target's); a candidate whose lattice J exceeds the best
   extremal's by more than :data:`tfopt.solvers.corridor.LATTICE_ERROR` is dropped;
4. the cheapest extremal is the answer, with its necessary conditions.

With moving threats a best path to a node is chosen once, at the time it reaches the node
(label setting): a dearer path that reaches it when a threat has left is not kept. The
weights' family of paths (slower and faster ones) makes up for part of it; the answer is an
extremal, but its global claim is that of the seeds.
"""

from __future__ import annotations

import math
import time

import numpy as np

from tfopt.core.fields import threat_penalty
from tfopt.core.jit import kernel
from tfopt.core.layout import ROW
from tfopt.solvers import SolverOutcome
from tfopt.solvers.lattice import _heap_pop, _heap_push, edge_speeds, heap_room

# time weights c / (1 - K) of the Dijkstras (a factor 2 apart: a candidate from either side of
# the optimal weight lies in its basin); while none meets the target (a chase: only paths near
# the fastest do) the weight is raised fourfold, up to MAX_TIME_WEIGHT
TIME_WEIGHTS = (0.125, 0.25, 0.5, 1.0, 2.0, 4.0, 8.0, 16.0)
MAX_TIME_WEIGHT = 4096.0
CANDIDATES = 3
DISTINCT_TIME = 0.1  # of the flight time: candidates this far apart are distinct anyway
TRACK_SAMPLES_MAX = 4000
KIND = "multiple-shooting extremal seeded by the global search in time"


@kernel(inline="always")
def _timed_edge(i, j, oi, oj, h, V, eom, tab, extra, xmin, ymin, t, K, moving):
    """The lattice edge from node (i, j) along (oi, oj) flown from time t: ``(cost, time)``
    by Simpson's rule, its cost the table's part, ``extra`` times its time (the weight's
    change of the time's price) and K times the penalty of the threats of ``moving`` (a
    FieldArrays) where and when each point is flown; cost -1 if it cannot be flown."""
    ell, s0, s1, s2 = edge_speeds(i, j, oi, oj, h, V, eom, tab)
    if s0 <= 0.0:
        return -1.0, 0.0
    cost = (tab[0, 2 * i, 2 * j] / s0 + 4.0 * tab[0, 2 * i + oi, 2 * j + oj] / s1
            + tab[0, 2 * i + 2 * oi, 2 * j + 2 * oj] / s2)
    dt = ell / 6.0 * (1.0 / s0 + 4.0 / s1 + 1.0 / s2)
    if moving.threats.shape[0] > 0:
        x0 = xmin + h * i
        y0 = ymin + h * j
        p0 = threat_penalty(x0, y0, t, moving)[0]
        p1 = threat_penalty(x0 + 0.5 * h * oi, y0 + 0.5 * h * oj, t + 0.5 * dt, moving)[0]
        p2 = threat_penalty(x0 + h * oi, y0 + h * oj, t + dt, moving)[0]
        cost += K * (p0 / s0 + 4.0 * p1 / s1 + p2 / s2)
    return ell / 6.0 * cost + extra * dt, dt


@kernel(nogil=True)
def timed_search(tab, nx, ny, offs, h, V, eom, source, extra, xmin, ymin, t0, K, moving,
                 goal, cost, dt):
    """Dijkstra from node ``source`` at time t0 over the implicit lattice (node a = i * ny +
    j), edges costed by :func:`_timed_edge` (``extra``: the weight's extra price of a
    second), or without moving threats read from the tables ``cost``, ``dt`` of
    :func:`edge_table` (an edge costs ``cost + extra * dt``; empty tables: costed here):
    ``(cost, predecessor, flight time)`` of every node's best path (infinite, -1 where not
    reached), final for the nodes of the mask ``goal`` and those settled before them: the
    search stops once all of ``goal`` are settled."""
    n = nx * ny
    dist = np.full(n, np.inf)
    tau = np.full(n, np.inf)
    link = np.full(n, -1, np.int64)
    done = np.zeros(n, np.bool_)
    hk = np.empty(1024)
    hv = np.empty(1024, np.int64)
    dist[source] = 0.0
    tau[source] = 0.0
    size = _heap_push(hk, hv, 0, 0.0, source)
    no = offs.shape[0]
    tabled = cost.shape[0] > 0
    left = np.count_nonzero(goal)
    while size > 0 and left > 0:
        _, a, size = _heap_pop(hk, hv, size)
        if done[a]:
            continue
        done[a] = True
        if goal[a]:
            left -= 1
        i = a // ny
        j = a % ny
        for k in range(no):
            ii = i + offs[k, 0]
            jj = j + offs[k, 1]
            if ii < 0 or ii >= nx or jj < 0 or jj >= ny:
                continue
            b = ii * ny + jj
            if done[b]:
                continue
            if tabled:
                c = cost[a, k]
                step = dt[a, k]
                if c >= 0.0:
                    c += extra * step
            else:
                c, step = _timed_edge(i, j, offs[k, 0], offs[k, 1], h, V, eom, tab, extra,
                                      xmin, ymin, t0 + tau[a], K, moving)
            if c < 0.0:
                continue
            if dist[a] + c < dist[b]:
                dist[b] = dist[a] + c
                tau[b] = tau[a] + step
                link[b] = a
                hk, hv = heap_room(hk, hv, size)
                size = _heap_push(hk, hv, size, dist[b], b)
    return dist, link, tau


@kernel(nogil=True)
def edge_table(tab, nx, ny, offs, h, V, eom, first, last, none, cost, dt):
    """:func:`_timed_edge` of the edges out of nodes ``first`` to ``last - 1`` without
    threats (``none``: fields without any) and without the time's extra price: their cost
    and time into ``cost``, ``dt`` (rows: the nodes, columns: the offsets; cost -1 where the
    edge leaves the lattice or cannot be flown). Without moving threats that is all of an
    edge, the same at any time and for every time weight."""
    no = offs.shape[0]
    for a in range(first, last):
        i = a // ny
        j = a % ny
        for k in range(no):
            oi = offs[k, 0]
            oj = offs[k, 1]
            if i + oi < 0 or i + oi >= nx or j + oj < 0 or j + oj >= ny:
                cost[a, k] = -1.0
                continue
            cost[a, k], dt[a, k] = _timed_edge(i, j, oi, oj, h, V, eom, tab, 0.0, 0.0, 0.0,
                                               0.0, 0.0, none)


def _edge_tables(tab, nx, ny, offs, h, V, eom, none):
    """:func:`edge_table` for every node, its halves on the batch threads."""
    from tfopt.core.shooting import parallel_items

    n = nx * ny
    cost = np.empty((n, offs.shape[0]))
    dt = np.zeros((n, offs.shape[0]))
    cuts = np.linspace(0, n, 3).astype(np.int64)

    def run(k):
        edge_table(tab, nx, ny, offs, h, V, eom, cuts[k], cuts[k + 1], none, cost, dt)

    parallel_items(run, 2)
    return cost, dt


def candidates(problem, nodes=None):
    """The lattice search of steps 1-2 (see the module docstring): ``(candidates, info,
    lattice shape)``, candidates dicts with ``cost`` (J of the lattice path), ``T`` (when it
    meets the target), ``weight`` (c / (1 - K)), ``path`` ((n, 2) points, start to the
    target's position at T) and ``nodes``, cheapest first; ``info`` with the lattice's
    shape, the weights searched and the wall time."""
    from tfopt.core.shooting import parallel_items
    from tfopt.solvers.lattice import LATTICE_NODES, _half_lattice, geometry, nearest_nodes

    wall = time.perf_counter()
    box, h, nx, ny, sub, offs = geometry(problem, LATTICE_NODES if nodes is None else nodes,
                                         _region(problem))
    fld = problem.fields
    moves = np.any(fld.threats[:, 4:6] != 0.0, axis=1)
    tab = _half_lattice(box[0], box[2], h, nx, ny, sub, problem.t0, problem.K,
                        fld._replace(threats=fld.threats[~moves]))
    moving = fld._replace(threats=np.ascontiguousarray(fld.threats[moves]), dem=None)
    nominal = 1.0 - problem.K
    # the weights' unit: 1 - K, or where time costs nothing (K = 1) the mean running cost
    unit = nominal if nominal > 0.0 else float(np.mean(tab[0]))
    floor = nominal - float(tab[0].min())  # c + K g > 0 everywhere: positive edge costs
    s_node = int(nearest_nodes(problem.x0, problem.y0, box[0], box[2], h, nx, ny))
    track = _track(problem, box, h, nx, ny)
    grid = (box, h, nx, ny)

    goal = _goal(problem, track, grid)
    # without moving threats every edge is the same at any time: tabled once for all weights
    cost, dt = (_edge_tables(tab, nx, ny, offs, h, problem.V, problem.eom, moving)
                if not moves.any() else (np.empty((0, 0)), np.empty((0, 0))))

    def search(w):
        return timed_search(tab, nx, ny, offs, h, problem.V, problem.eom, s_node,
                            w * unit - nominal, box[0], box[2], problem.t0, problem.K,
                            moving, goal, cost, dt)

    found, weights = [], []
    batch = [w for w in TIME_WEIGHTS if w * unit > floor]
    while batch:
        out = [None] * len(batch)

        def run(k, batch=batch, out=out):
            out[k] = search(batch[k])

        parallel_items(run, len(batch))  # (the searches release the GIL)
        for w, (d_s, pred, tau) in zip(batch, out, strict=True):
            weights.append(w)
            found += _meetings(problem, w, w * unit - nominal, d_s, pred, tau, track, grid)
        top = max(batch)
        batch = [4.0 * top] if not found and top < MAX_TIME_WEIGHT else []
    found.sort(key=lambda f: f["cost"])
    info = {"spacing": float(h), "shape": [nx, ny], "directions": int(offs.shape[0]),
            "time_weights": weights, "candidates": len(found),
            "moving_threats": int(moves.sum()), "wall_time_s": time.perf_counter() - wall}
    return found, info, (nx, ny)


def _region(problem):
    """The box searched: the terrain's domain, or over analytic terrain (no domain) the box
    around the start, the target now and where it is met in still air, grown by the grid
    verifier's margin times their largest distance (the corridor search's box holds only
    the start and the target's first position, which a receding target leaves)."""
    from tfopt.verify.grid import BOX_MARGIN

    if np.all(np.isfinite(problem.box)):
        return None
    points = [(problem.x0, problem.y0), problem.target_position(problem.t0)]
    try:
        T, seg = problem.still_air_intercept()
    except (ValueError, ZeroDivisionError):  # (not met in still air)
        T = math.nan
    if math.isfinite(T) and T > 0.0:
        points.append((problem.x0 + seg[0], problem.y0 + seg[1]))
    pts = np.array(points, float)
    d = float(np.max(np.hypot(*(pts[:, None, :] - pts[None, :, :]).reshape(-1, 2).T)))
    lo, hi = pts.min(axis=0) - BOX_MARGIN * d, pts.max(axis=0) + BOX_MARGIN * d
    return lo[0], hi[0], lo[1], hi[1]


def _goal(problem, track, grid):
    """The nodes :func:`_meetings` reads (the searches stop once they are settled): the
    target's node, or the track's nodes and their neighbours (a meeting between two samples
    ends at the node nearest its own point)."""
    from tfopt.solvers.lattice import dilated, nearest_nodes

    box, h, nx, ny = grid
    if track is None:
        goal = np.zeros(nx * ny, bool)
        at = problem.target[:2]
        goal[int(nearest_nodes(at[0], at[1], box[0], box[2], h, nx, ny))] = True
        return goal
    T = track[0]
    # a meeting lies between two samples, at most half their spacing from one of them: its
    # node within that many lattice spacings (and one more for rounding) of that sample's
    step = float(np.hypot(*problem.target[2:])) * (float(np.max(np.diff(T))) if T.size > 1
                                                   else 0.0)
    return dilated(track[1], nx, ny, 1 + math.ceil(0.5 * step / h)).ravel()


def _track(problem, box, h, nx, ny):
    """The target's track inside the region: ``(T, nodes nearest p(T))`` every half lattice
    spacing of its motion, or None for a fixed target."""
    from tfopt.solvers.lattice import nearest_nodes

    speed = float(np.hypot(*problem.target[2:]))
    if speed == 0.0:
        return None
    horizon = float(problem.t_max - problem.t0)
    n = int(min(max(math.ceil(horizon * speed / (0.5 * h)), 2), TRACK_SAMPLES_MAX))
    T = problem.t0 + horizon * np.arange(n + 1) / n  # (from t0: an early meeting is seen)
    pos = problem.target[:2] + np.outer(T, problem.target[2:])
    inside = ((pos[:, 0] >= box[0]) & (pos[:, 0] <= box[1]) & (pos[:, 1] >= box[2])
              & (pos[:, 1] <= box[3]))
    T, pos = T[inside], pos[inside]
    return T, nearest_nodes(pos[:, 0], pos[:, 1], box[0], box[2], h, nx, ny)


def _meetings(problem, weight, extra, d_s, pred, tau, track, grid):
    """One time weight's paths meeting the target (c = 1 - K + ``extra``; candidates as
    :func:`candidates` returns them): where the flight time of the best path to the node
    nearest the moving target's position at T crosses T - t0, or the best path to a fixed
    target."""
    from tfopt.solvers.lattice import nearest_nodes, walk

    box, h, nx, ny = grid
    if track is None:
        at = problem.target[:2]
        node = int(nearest_nodes(at[0], at[1], box[0], box[2], h, nx, ny))
        meets = [(problem.t0 + tau[node], at, node)] if math.isfinite(tau[node]) else []
    else:
        T, q = track
        late = tau[q] - (T - problem.t0)  # > 0: the best path arrives after the target
        ok = np.isfinite(late)
        meets = []
        for k in np.flatnonzero(ok[:-1] & ok[1:] & (np.sign(late[:-1]) != np.sign(late[1:]))):
            Tm = T[k] + late[k] / (late[k] - late[k + 1]) * (T[k + 1] - T[k])
            pm = problem.target_position(Tm)
            meets.append((Tm, pm, int(nearest_nodes(pm[0], pm[1], box[0], box[2], h, nx, ny))))
    out = []
    for Tm, pm, node in meets:
        chain = walk(node, pred)[::-1]
        i, j = np.divmod(np.asarray(chain), ny)
        path = np.vstack([(problem.x0, problem.y0),
                          np.column_stack([box[0] + i * h, box[2] + j * h])[1:], pm])
        # J of the lattice path: its c-cost less the extra weight on its flight time
        out.append({"cost": float(d_s[node] - extra * tau[node]), "T": float(Tm),
                    "weight": weight, "path": path, "nodes": chain})
    return out


def _distinct(found, shape, flight_time):
    """Up to :data:`CANDIDATES` of the cheapest candidates, each through other lattice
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


def solve_timed(problem, rng=None, options=None, below: float = math.inf) -> SolverOutcome:
    """The cheapest extremal meeting the target over the candidates of the lattice search
    (see the module docstring); the outcome's ``trajectory`` is the recorded extremal.
    ``below``: refine only if the cheapest candidate costs less (a check of another method's
    answer of that cost); otherwise the outcome is unsuccessful, with that cost in
    ``info["lattice_best"]``."""
    from tfopt.solvers.corridor import (
        LATTICE_ERROR,
        describe_refinement,
        edge_answer,
        extremal_outcome,
        is_edge_candidate,
        is_static,
        refine,
    )

    wall = time.perf_counter()
    if is_static(problem):
        raise ValueError("the search in time is for a moving target or moving threats")
    found, lattice, shape = candidates(problem)
    info = {"lattice": lattice, "candidates": [],
            "lattice_best": found[0]["cost"] if found else math.inf}
    if found and not found[0]["cost"] < below:
        info["wall_time_s"] = time.perf_counter() - wall
        return SolverOutcome(False, f"{KIND}: no lattice path costs less than {below:.6g}",
                             None, [], info)
    if not found:
        info["wall_time_s"] = time.perf_counter() - wall
        return SolverOutcome(False, f"{KIND}: no lattice path meets the target inside the "
                             "planning region (it may leave the region first: enlarge "
                             "terrain.margin)", None, [], info)
    flight = min(f["T"] for f in found) - problem.t0
    best = edge = None
    for f in _distinct(found, shape, flight):
        entry = {"lattice_cost": f["cost"], "meeting_time": f["T"], "time_weight": f["weight"]}
        info["candidates"].append(entry)
        if best is not None and f["cost"] > (1.0 + LATTICE_ERROR) * best[0][-1, ROW.J]:
            entry["dropped"] = True
            continue
        rows, ms, tr = refine(problem, f["path"], entry)
        if rows is None:
            if is_edge_candidate(problem, tr, edge):
                edge = tr  # (see corridor.edge_answer)
            continue
        entry["cost"] = float(rows[-1, ROW.J])
        if best is None or rows[-1, ROW.J] < best[0][-1, ROW.J]:
            best = (rows, ms, describe_refinement(entry))
    flown = edge_answer(problem, edge, best[0] if best is not None else None,
                        "seeded by the global search in time: cheapest of "
                        f"{len(info['candidates'])} lattice paths meeting the target", info,
                        wall)
    if flown is not None:
        return flown
    if best is None:
        info["wall_time_s"] = time.perf_counter() - wall
        return SolverOutcome(False, f"{KIND}: no candidate gave an extremal (transcriptions: "
                             + ", ".join(e.get("ipopt_status", "dropped")
                                         for e in info["candidates"]) + ")", None, [], info)
    rows, ms, how = best
    head = (f"{KIND}: cheapest of {len(info['candidates'])} lattice paths meeting the target "
            f"(lattice {lattice['spacing']:.4g} units, {lattice['directions']} directions, "
            f"{len(lattice['time_weights'])} time weights), {how}")
    return extremal_outcome(problem, rows, ms, head, info, wall)
