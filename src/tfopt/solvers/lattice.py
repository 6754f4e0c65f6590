"""Global corridors: a wide-stencil Dijkstra over the whole planning region.

The region (the terrain's domain box, or :func:`tfopt.verify.grid.default_box` for analytic
terrain) is covered by a square lattice of spacing

    h = max(finest, sqrt(region area / LATTICE_NODES)),

finest being the DEM's cell (half the feature length) over a DEM and an eighth of the
narrowest feature over analytic fields,

and each node is joined to the nodes at offsets ``(i, j) h``, ``max(|i|, |j|) <= R``,
``gcd(|i|, |j|) = 1`` (:func:`tfopt.verify.grid.stencil`; R = 4: 48 directions). An edge is a
straight ground track flown at airspeed V (in the wind, on the tangent plane for that EOM);
its time cost is the Simpson rule of ``L / ground speed`` along it, the real problem's cost
J = int L dt. The field values are sampled on the half-lattice (every edge's midpoint is a
half-lattice node) and averaged over the half-lattice cell around each sample, so terrain
finer than the lattice enters as its mean over the lattice's resolution instead of being
aliased.

One Dijkstra from the start and one to the target (edges computed on the fly, no graph is
stored) give, at every node v, the cost of the best path through v: d_s(v) + d_t(v). The best
path and its *competitors* come from the plateau method of alternative routes: an edge that
lies on both shortest-path trees belongs to a plateau, and the path through a plateau is
locally optimal along all of it, so a long plateau away from the best path is a corridor of
its own (another valley, the other side of a ridge), not a detour of the best path.
:func:`corridors` returns the best path and up to ``count - 1`` such paths, cheapest first,
each overlapping the ones before it by at most :data:`MAX_OVERLAP` of its length.

A *re-plan* of the same static problem with more threats (a pop-up threat: same region,
target and fields, the vehicle somewhere else) reuses what the first search computed
(:class:`LatticeState`). A threat only adds a non-negative penalty to the running cost, so the
first search's cost-to-go d_t^0 is a lower bound of the new one, and a consistent one
(d_t^0(a) <= c^0(a, b) + d_t^0(b) <= c(a, b) + d_t^0(b)): an A* search from the new start
with it (:func:`bounded_search`) returns the new d_s exactly, at every node with
d_s + d_t^0 <= (1 + :data:`ALTERNATIVE_SLACK`) times the best cost, and a backward search
bounded by d_s the new d_t at every node with d_s + d_t within that bound. Every node the
competitors' rule can keep lies there, and so does every node of the paths it walks (along a
best path through v, d_s + d_t never exceeds its value at v), so the corridors are those of a
search from scratch, found by expanding only the nodes near the best path. The new table of
fields is the old one plus the added threats' penalty averaged the same way.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numpy as np

from tfopt.core.eom import ground_speed
from tfopt.core.fields import cost_rate, terrain, threat_penalty, wind
from tfopt.core.jit import kernel
from tfopt.verify.grid import default_box, path_cost, stencil

LATTICE_NODES = 40_000  # the lattice's resolution: about this many nodes over the region
STENCIL_RADIUS = 4  # 48 directions: a straight line costs at most 0.76 % more on the lattice
SUBSAMPLES_MAX = 4  # field samples per axis averaged into one half-lattice value
# competing corridors: a plateau path costing at most this much more than the best one (the
# lattice paths' costs on the real fields came within 0.16-0.5 % of the extremals refined
# from them: Jacksboro 28 km, fractal 30 km; each refinement costs seconds), whose plateau
# is at least PLATEAU_FRACTION of its cost, overlapping the corridors already chosen (within
# SEPARATION lattice spacings) by at most MAX_OVERLAP of its nodes
ALTERNATIVE_SLACK = 0.02
PLATEAU_FRACTION = 0.2
SEPARATION = 3
MAX_OVERLAP = 0.5
# a re-plan's bounded searches reach this much (relative) beyond the competitors' bound, so
# that rounding (sums in another order) cannot leave out a node the rule would keep
SEARCH_PAD = 1e-9


@dataclass
class Corridor:
    """One lattice path from the start to the target."""

    # J along the lattice path on the real fields, by Simpson's rule per lattice edge: an
    # estimate, not an upper bound, since an edge spans several DEM cells (100 km fractal
    # route: 4258.13, against 4301.71 with 5 m pieces; the extremal refined from it 4269.89)
    cost: float
    path: np.ndarray  # (n, 2) points (x, y), start and target included
    plateau: float  # the cost of its longest locally optimal stretch (the whole path: best)


@dataclass
class LatticeInfo:
    spacing: float
    shape: tuple
    directions: int
    wall_time: float
    state: LatticeState | None = None  # what a re-plan of this problem can reuse
    expanded: int = 0  # nodes expanded, both searches
    replanned: bool = False  # searched with a previous state's cost-to-go as heuristic


@dataclass
class LatticeState:
    """What a corridor search computed that a re-plan with more threats can reuse: the
    lattice, the half-lattice table with the threats costed then, and the cost-to-go to the
    target on it (a consistent lower bound of the cost-to-go with more threats)."""

    box: tuple  # (xmin, xmax, ymin, ymax)
    spacing: float
    shape: tuple  # (nx, ny)
    sub: int  # samples per half-lattice cell and axis
    target_node: int
    K: float
    V: float
    eom: int
    threats: np.ndarray  # (m, 6) the threats costed into ``table``
    table: np.ndarray  # the half-lattice (L, f_x, f_y, u, v), see _half_lattice
    cost_to_go: np.ndarray  # (nx * ny,) lattice cost from every node to the target

    def added_threats(self, problem, box, spacing, shape, sub, target_node):
        """The threats ``problem`` has beyond this state's (an (k, 6) array), or None when
        the state cannot bound ``problem``'s costs as a search from scratch would cost them:
        another lattice or sampling, target, K, airspeed or EOM, or a threat of the state's
        missing from the problem."""
        if (tuple(box) != tuple(self.box) or spacing != self.spacing
                or tuple(shape) != tuple(self.shape) or sub != self.sub
                or target_node != self.target_node
                or float(problem.K) != self.K or float(problem.V) != self.V
                or int(problem.eom) != self.eom):
            return None
        return extra_threats(self.threats, problem.fields.threats)


def extra_threats(old, new):
    """The rows of the threat table ``new`` beyond those of ``old`` ((k, 6), each row of
    ``old`` matched to one equal row of ``new``), or None when a row of ``old`` is not in
    ``new``."""
    left = [tuple(r) for r in np.asarray(new, float).reshape(-1, 6)]
    for row in np.asarray(old, float).reshape(-1, 6):
        row = tuple(row)
        if row not in left:
            return None
        left.remove(row)
    return np.array(left, float).reshape(-1, 6)


def region(problem) -> tuple[float, float, float, float]:
    """The box searched: the terrain's domain, or the grid verifier's default box when the
    terrain is analytic (infinite domain)."""
    b = problem.box
    if np.all(np.isfinite(b)):
        return tuple(float(v) for v in b)
    return default_box(problem)


def finest_spacing(problem) -> float:
    """The finest lattice spacing worth having (see the module docstring); 0: no limit."""
    if not math.isfinite(problem.feature_length):
        return 0.0
    return problem.feature_length * (0.5 if problem.fields.dem is not None else 0.125)


@kernel(inline="always")
def _sample(lo, h, k, a, sub):
    """Coordinate of sample a (of ``sub``) along one axis of half-lattice cell k (spacing
    h / 2 from ``lo``): the one placement :func:`_half_lattice` and :func:`_penalty_table`
    share, so that a re-plan's added penalty is averaged over the table's own samples."""
    return lo + 0.5 * h * (k + (a + 0.5) / sub - 0.5)


@kernel()
def _half_lattice(xmin, ymin, h, nx, ny, sub, t, K, fld):
    """(L, f_x, f_y, u, v) on the lattice of spacing h / 2, each the mean of ``sub`` x ``sub``
    samples over the half-lattice cell around the node."""
    mx = 2 * nx - 1
    my = 2 * ny - 1
    out = np.zeros((5, mx, my))
    w = 1.0 / (sub * sub)
    for i in range(mx):
        for j in range(my):
            for a in range(sub):
                x = _sample(xmin, h, i, a, sub)
                for b in range(sub):
                    y = _sample(ymin, h, j, b, sub)
                    fx, fy = terrain(x, y, fld)[1:3]
                    u, v = wind(x, y, fld)[:2]
                    out[0, i, j] += w * cost_rate(x, y, t, K, fld)
                    out[1, i, j] += w * fx
                    out[2, i, j] += w * fy
                    out[3, i, j] += w * u
                    out[4, i, j] += w * v
    return out


@kernel()
def _penalty_table(xmin, ymin, h, nx, ny, sub, t, K, fld):
    """K times the threat penalty of ``fld``'s threats on the half-lattice, averaged as in
    :func:`_half_lattice` (the same samples)."""
    mx = 2 * nx - 1
    my = 2 * ny - 1
    out = np.zeros((mx, my))
    w = K / (sub * sub)
    for i in range(mx):
        for j in range(my):
            for a in range(sub):
                x = _sample(xmin, h, i, a, sub)
                for b in range(sub):
                    y = _sample(ymin, h, j, b, sub)
                    out[i, j] += w * threat_penalty(x, y, t, fld)[0]
    return out


@kernel(inline="always")
def _speed(hi, hj, d0, d1, V, eom, tab):
    """Ground speed along (d0, d1) at half-lattice node (hi, hj)."""
    return ground_speed(eom, V, d0, d1, tab[3, hi, hj], tab[4, hi, hj], tab[1, hi, hj],
                        tab[2, hi, hj])


@kernel(inline="always")
def edge_speeds(i, j, oi, oj, h, V, eom, tab):
    """The lattice edge from node (i, j) along offset (oi, oj): ``(length, s0, s1, s2)``, the
    ground speeds at its three Simpson points (its ends and midpoint, half-lattice nodes);
    s0 = -1 if it cannot be flown (some speed not positive)."""
    ell = h * math.sqrt(oi * oi + oj * oj)
    d0 = h * oi / ell
    d1 = h * oj / ell
    s0 = _speed(2 * i, 2 * j, d0, d1, V, eom, tab)
    s1 = _speed(2 * i + oi, 2 * j + oj, d0, d1, V, eom, tab)
    s2 = _speed(2 * i + 2 * oi, 2 * j + 2 * oj, d0, d1, V, eom, tab)
    if s0 <= 0.0 or s1 <= 0.0 or s2 <= 0.0:
        return ell, -1.0, 0.0, 0.0
    return ell, s0, s1, s2


@kernel(inline="always")
def _edge_cost(i, j, oi, oj, h, V, eom, tab):
    """Simpson cost of the lattice edge from node (i, j) along offset (oi, oj); -1 if it
    cannot be flown."""
    ell, s0, s1, s2 = edge_speeds(i, j, oi, oj, h, V, eom, tab)
    if s0 <= 0.0:
        return -1.0
    return ell / 6.0 * (tab[0, 2 * i, 2 * j] / s0 + 4.0 * tab[0, 2 * i + oi, 2 * j + oj] / s1
                        + tab[0, 2 * i + 2 * oi, 2 * j + 2 * oj] / s2)


@kernel()
def _heap_push(hk, hv, n, key, val):
    i = n
    hk[i] = key
    hv[i] = val
    while i > 0:
        parent = (i - 1) >> 1
        if hk[parent] <= hk[i]:
            break
        hk[parent], hk[i] = hk[i], hk[parent]
        hv[parent], hv[i] = hv[i], hv[parent]
        i = parent
    return n + 1


@kernel(inline="always")
def heap_room(hk, hv, n):
    """The heap's arrays (keys ``hk``, values ``hv``, ``n`` entries), doubled if full."""
    if n < hk.shape[0]:
        return hk, hv
    hk2 = np.empty(2 * hk.shape[0])
    hv2 = np.empty(2 * hv.shape[0], np.int64)
    hk2[:n] = hk[:n]
    hv2[:n] = hv[:n]
    return hk2, hv2


@kernel()
def _heap_pop(hk, hv, n):
    key, val = hk[0], hv[0]
    n -= 1
    hk[0] = hk[n]
    hv[0] = hv[n]
    i = 0
    while True:
        left = 2 * i + 1
        if left >= n:
            break
        c = left
        if left + 1 < n and hk[left + 1] < hk[left]:
            c = left + 1
        if hk[i] <= hk[c]:
            break
        hk[c], hk[i] = hk[i], hk[c]
        hv[c], hv[i] = hv[i], hv[c]
        i = c
    return key, val, n


def dijkstra(tab, nx, ny, offs, h, V, eom, source, forward):
    """Costs from node ``source`` (forward) or to it (backward) over the implicit lattice.

    Node a = i * ny + j. Returns ``(dist, link)``: ``link[a]`` is the predecessor of a on its
    best path from the source (forward) or its successor on its best path to it (backward),
    -1 at the source and at unreached nodes. It is :func:`bounded_search` with a zero bound
    and no goal: every reachable node is expanded, in order of cost.
    """
    return bounded_search(tab, nx, ny, offs, h, V, eom, source, forward,
                          np.zeros(nx * ny), -1, 0.0)


def both_ways(tab, args, s_node, t_node):
    """:func:`dijkstra` from ``s_node`` and to ``t_node`` (``args``: its arguments between
    the table and the source), on two threads: ``((d_s, pred), (d_t, succ))``."""
    from tfopt.core.shooting import parallel_items

    out = [None, None]

    def run(k):
        out[k] = dijkstra(tab, *args, (s_node, t_node)[k], k == 0)

    parallel_items(run, 2)
    return out[0], out[1]


@kernel(nogil=True)
def bounded_search(tab, nx, ny, offs, h, V, eom, source, forward, lower, goal, slack):
    """A* from node ``source`` (forward: costs from it; backward: costs to it) toward node
    ``goal``, continued until every node with cost + ``lower`` up to (1 + ``slack``) times
    the goal's cost has been expanded.

    ``lower[a]`` must be a consistent lower bound of the cost between a and ``goal``
    (infinite: a is never entered). Returns ``(dist, link)`` as :func:`dijkstra`, exact at the
    expanded nodes and infinite (link -1) at all others.
    """
    n = nx * ny
    dist = np.full(n, np.inf)
    link = np.full(n, -1, np.int64)
    done = np.zeros(n, np.bool_)
    hk = np.empty(1024)
    hv = np.empty(1024, np.int64)
    size = 0
    limit = np.inf
    if math.isfinite(lower[source]):
        dist[source] = 0.0
        size = _heap_push(hk, hv, size, lower[source], source)
    no = offs.shape[0]
    while size > 0:
        f, a, size = _heap_pop(hk, hv, size)
        if done[a]:
            continue
        if f > limit:
            break
        done[a] = True
        if a == goal:
            limit = (1.0 + slack) * dist[a] * (1.0 + SEARCH_PAD)
        d = dist[a]
        i = a // ny
        j = a % ny
        for k in range(no):
            oi = offs[k, 0]
            oj = offs[k, 1]
            ii = i + oi
            jj = j + oj
            if ii < 0 or ii >= nx or jj < 0 or jj >= ny:
                continue
            b = ii * ny + jj
            if done[b] or not math.isfinite(lower[b]):
                continue
            c = (_edge_cost(i, j, oi, oj, h, V, eom, tab) if forward
                 else _edge_cost(ii, jj, -oi, -oj, h, V, eom, tab))
            if c < 0.0:
                continue
            nd = d + c
            if nd < dist[b]:
                dist[b] = nd
                link[b] = a
                hk, hv = heap_room(hk, hv, size)
                size = _heap_push(hk, hv, size, nd + lower[b], b)
    for a in range(n):
        if not done[a]:
            dist[a] = np.inf
            link[a] = -1
    return dist, link


@kernel()
def _plateaus(order, pred, succ, dist_s):
    """Chains of edges on both trees: ``(chain id per node or -1, chain lengths in cost)``.

    ``order`` lists the nodes by increasing cost from the start, so a node's predecessor is
    labelled before it.
    """
    n = pred.shape[0]
    chain = np.full(n, -1, np.int64)
    length = np.zeros(n)
    count = 0
    for a in order:
        u = pred[a]
        if u < 0 or succ[u] != a:
            continue
        if chain[u] < 0:
            chain[u] = count
            count += 1
        chain[a] = chain[u]
        length[chain[a]] += dist_s[a] - dist_s[u]
    return chain, length[:count]


def geometry(problem, nodes: int = LATTICE_NODES, box=None):
    """The lattice over ``box`` (default: ``problem``'s region; see the module docstring):
    ``(box, spacing, nx, ny, samples per half-lattice cell and axis, stencil offsets)``."""
    box = region(problem) if box is None else tuple(float(v) for v in box)
    area = (box[1] - box[0]) * (box[3] - box[2])
    finest = finest_spacing(problem)
    h = max(finest, math.sqrt(area / nodes))
    nx = int(math.floor((box[1] - box[0]) / h)) + 1
    ny = int(math.floor((box[3] - box[2]) / h)) + 1
    sub = min(SUBSAMPLES_MAX, max(1, math.ceil(0.5 * h / finest))) if finest > 0 else 1
    return box, h, nx, ny, sub, stencil(STENCIL_RADIUS)


def nearest_nodes(px, py, xmin, ymin, h, nx, ny):
    """The lattice nodes (a = i * ny + j) nearest the points (px, py), clamped to the
    lattice."""
    i = np.clip(np.rint((np.asarray(px) - xmin) / h).astype(np.int64), 0, nx - 1)
    j = np.clip(np.rint((np.asarray(py) - ymin) / h).astype(np.int64), 0, ny - 1)
    return i * ny + j


def walk(start, link):
    nodes = [start]
    while link[nodes[-1]] >= 0:
        nodes.append(int(link[nodes[-1]]))
    return nodes


def dilated(nodes, nx, ny, radius):
    mask = np.zeros((nx, ny), bool)
    i, j = np.divmod(np.asarray(nodes), ny)
    for di in range(-radius, radius + 1):
        for dj in range(-radius, radius + 1):
            mask[np.clip(i + di, 0, nx - 1), np.clip(j + dj, 0, ny - 1)] = True
    return mask


def corridors(problem, count: int = 3, nodes: int = LATTICE_NODES,
              previous: LatticeState | None = None):
    """The best lattice path and up to ``count - 1`` competing corridors (see the module
    docstring), cheapest first, and a :class:`LatticeInfo` (its ``state`` is what a re-plan
    can reuse).

    The problem must be static (fixed target, no moving threats). Costs are re-evaluated
    along each path on the real fields (Simpson per edge), for ranking. ``previous``: the
    state of an earlier search of the same problem with fewer threats; when it fits (same
    lattice, target, K, airspeed, EOM; its threats among the problem's), the searches are the
    bounded ones of a re-plan, with the same corridors; otherwise it is ignored.
    """
    from tfopt.verify.grid import check_static

    check_static(problem, "the corridor search")
    wall = time.perf_counter()
    box, h, nx, ny, sub, offs = geometry(problem, nodes)
    tx, ty = (float(v) for v in problem.target[:2])
    s_node = int(nearest_nodes(problem.x0, problem.y0, box[0], box[2], h, nx, ny))
    t_node = int(nearest_nodes(tx, ty, box[0], box[2], h, nx, ny))
    added = (None if previous is None
             else previous.added_threats(problem, box, float(h), (nx, ny), sub, t_node))
    args = (nx, ny, offs, h, problem.V, problem.eom)
    if added is None:
        tab = _half_lattice(box[0], box[2], h, nx, ny, sub, problem.t0, problem.K,
                            problem.fields)
        (d_s, pred), (d_t, succ) = both_ways(tab, args, s_node, t_node)
        state = LatticeState(box, float(h), (nx, ny), sub, t_node, float(problem.K),
                             float(problem.V), int(problem.eom),
                             np.array(problem.fields.threats, float), tab, d_t)
    else:
        tab = previous.table
        if added.shape[0]:
            tab = tab.copy()
            tab[0] += _penalty_table(box[0], box[2], h, nx, ny, sub, problem.t0,
                                     problem.K, problem.fields._replace(threats=added))
        slack = ALTERNATIVE_SLACK if count > 1 else 0.0
        d_s, pred = bounded_search(tab, *args, s_node, True, previous.cost_to_go, t_node, slack)
        d_t, succ = bounded_search(tab, *args, t_node, False, d_s, s_node, slack)
        state = previous  # its cost-to-go bounds any later re-plan's as well
    if not math.isfinite(d_s[t_node]):
        raise ValueError("the target cannot be reached on the corridor lattice")
    via = d_s + d_t
    best = via[t_node]
    chain, length = _plateaus(np.argsort(d_s), pred, succ, d_s)

    def points(nodes):
        i, j = np.divmod(np.asarray(nodes), ny)
        inner = np.column_stack([box[0] + i * h, box[2] + j * h])
        return np.vstack([(problem.x0, problem.y0), inner, (tx, ty)])

    best_nodes = walk(t_node, pred)[::-1]
    first = points(best_nodes)
    chosen = [Corridor(path_cost(problem, first, None), first, best)]
    taken = dilated(best_nodes, nx, ny, SEPARATION)
    # one candidate per plateau: its node of least total cost
    labelled = np.flatnonzero(chain >= 0)
    if labelled.size and count > 1:
        order = np.lexsort((via[labelled], chain[labelled]))
        lab = labelled[order]
        first = np.concatenate([[True], np.diff(chain[lab]) != 0])
        reps = lab[first]
        keep = ((via[reps] <= (1.0 + ALTERNATIVE_SLACK) * best)
                & (length[chain[reps]] >= PLATEAU_FRACTION * via[reps]))
        for v in reps[keep][np.argsort(via[reps[keep]])]:
            if len(chosen) >= count:
                break
            nodes_v = walk(int(v), pred)[::-1][:-1] + walk(int(v), succ)
            i, j = np.divmod(np.asarray(nodes_v), ny)
            if taken[i, j].mean() > MAX_OVERLAP:
                continue
            path = points(nodes_v)
            chosen.append(Corridor(path_cost(problem, path, None), path, float(length[chain[v]])))
            taken |= dilated(nodes_v, nx, ny, SEPARATION)
    chosen.sort(key=lambda c: c.cost)
    expanded = int(np.isfinite(d_s).sum() + np.isfinite(d_t).sum())
    info = LatticeInfo(float(h), (nx, ny), int(offs.shape[0]), time.perf_counter() - wall,
                       state, expanded, added is not None)
    return chosen, info
