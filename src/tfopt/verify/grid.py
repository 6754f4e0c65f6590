"""Global verification: a shortest-path search over a fine lattice (Dijkstra).

The plane is covered by a regular square lattice (spacing ``h``) over a box around the start
and the target. Every lattice node is joined to the nodes at the offsets ``(i, j) h`` with
``max(|i|, |j|) <= R`` and ``gcd(|i|, |j|) = 1`` (R = 3 gives 32 directions, R = 4 gives 48).
The start and the target are extra nodes, joined to every lattice node within ``R h`` in
each axis by straight segments (so neither is snapped).

An edge is flown as a straight segment at constant airspeed ``V``: the ground speed ``s``
along the segment's unit direction ``d`` in the wind ``w`` is the positive root of

* simplified EOM: ``|s d - w|^2 = V^2``;
* tangent plane: ``|s d - w|^2 + (grad f . (s d - w))^2 = V^2`` (the air-relative horizontal
  velocity lifted onto the terrain's tangent plane has magnitude V),

and an edge with no positive root is impassable. The edge's time and cost are the Simpson
rules of ``1 / s`` and ``L / s`` over its length. Each edge is an admissible path, so the
lattice optimum is the cost of a flyable path (up to the quadrature error): it bounds the
true optimum from above. Its excess is the lattice's discretisation error, at most
``1 / cos(gap / 2) - 1`` relative for the largest angular gap between stencil directions
(0.76 % for R = 4) plus an O(h) term where the path bends; see
:attr:`GridResult.direction_error`.

Only static problems (fixed target, no moving threats) can be searched this way: the cost of
an edge must not depend on when it is flown.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numpy as np
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import dijkstra

from tfopt.core.eom import ground_speed
from tfopt.core.fields import cost_rate, terrain, wind
from tfopt.core.jit import kernel

DEFAULT_CELLS = 240  # lattice cells along the longer side of the box
DEFAULT_STENCIL_RADIUS = 4
BOX_MARGIN = 0.6  # default box: start-target bounding box grown by this x distance


@dataclass
class GridResult:
    """The cheapest lattice path from the start to the target."""

    cost: float
    final_time: float  # absolute arrival time, t0 + flight time
    path: np.ndarray  # (n, 2) points (x, y), start and target included
    spacing: float  # lattice spacing h
    box: tuple  # (xmin, xmax, ymin, ymax) of the lattice
    shape: tuple  # (nodes along x, nodes along y)
    directions: int  # stencil directions
    direction_error: float  # worst relative excess of a straight line on the stencil
    edges: int
    wall_time: float

    @property
    def length(self) -> float:
        return float(np.sum(np.hypot(*np.diff(self.path, axis=0).T)))


def stencil(radius: int) -> np.ndarray:
    """Offsets (i, j), max(|i|, |j|) <= radius, gcd(|i|, |j|) = 1, sorted by angle."""
    offs = [(i, j) for i in range(-radius, radius + 1) for j in range(-radius, radius + 1)
            if (i, j) != (0, 0) and math.gcd(abs(i), abs(j)) == 1]
    offs.sort(key=lambda o: math.atan2(o[1], o[0]))
    return np.array(offs, dtype=np.int64)


def direction_error(offsets: np.ndarray) -> float:
    """Worst relative excess length of a straight line approximated by stencil directions."""
    ang = np.sort(np.arctan2(offsets[:, 1], offsets[:, 0]))
    gaps = np.diff(np.append(ang, ang[0] + 2 * math.pi))
    return float(1.0 / math.cos(0.5 * gaps.max()) - 1.0)


def default_box(problem, margin: float = BOX_MARGIN):
    """The start-target bounding box grown by ``margin`` x their distance on every side."""
    tx, ty = problem.target[:2]
    d = math.hypot(tx - problem.x0, ty - problem.y0)
    return (min(problem.x0, tx) - margin * d, max(problem.x0, tx) + margin * d,
            min(problem.y0, ty) - margin * d, max(problem.y0, ty) + margin * d)


@kernel()
def _rate(x, y, t, d0, d1, V, K, eom, fld):
    """(1 / s, L / s) at one point of a segment with direction (d0, d1); (-1, -1) if none."""
    fx, fy = terrain(x, y, fld)[1:3]
    u, v = wind(x, y, fld)[:2]
    s = ground_speed(eom, V, d0, d1, u, v, fx, fy)
    if s <= 0.0:
        return -1.0, -1.0
    return 1.0 / s, cost_rate(x, y, t, K, fld) / s


@kernel()
def segment(xa, ya, xb, yb, t, V, K, eom, fld):
    """Simpson (time, cost) of the straight segment a -> b; (-1, -1) if impassable.

    ``t`` is the (fixed) time at which the static fields are evaluated.
    """
    dx = xb - xa
    dy = yb - ya
    ell = math.sqrt(dx * dx + dy * dy)
    if ell == 0.0:
        return 0.0, 0.0
    d0 = dx / ell
    d1 = dy / ell
    ta, ca = _rate(xa, ya, t, d0, d1, V, K, eom, fld)
    tm, cm = _rate(0.5 * (xa + xb), 0.5 * (ya + yb), t, d0, d1, V, K, eom, fld)
    tb, cb = _rate(xb, yb, t, d0, d1, V, K, eom, fld)
    if ta < 0.0 or tm < 0.0 or tb < 0.0:
        return -1.0, -1.0
    return ell / 6.0 * (ta + 4.0 * tm + tb), ell / 6.0 * (ca + 4.0 * cm + cb)


def path_cost(problem, path, pieces_per_cell: float | None = 4.0) -> float:
    """J of the polyline ``path`` ((n, 2) points) flown straight between its points, each
    edge cut into pieces of at most ``1 / pieces_per_cell`` DEM cell (half a feature
    length) and costed by Simpson's rule on each (:func:`segment`): a flyable path's cost,
    free of the lattice's own three-point rule over edges of several cells (which on the
    fractal benchmark routes undercut the optimum by up to 0.8 %); with ``pieces_per_cell``
    None each edge whole (the lattice's own rule); inf if impassable."""
    step = math.inf if pieces_per_cell is None else 0.5 * problem.feature_length / pieces_per_cell
    path = np.asarray(path, float)
    cost = 0.0
    for a, b in zip(path[:-1], path[1:], strict=True):
        n = max(1, math.ceil(math.hypot(*(b - a)) / step)) if math.isfinite(step) else 1
        pts = a + (b - a) * (np.arange(n + 1) / n)[:, None]
        for (xa, ya), (xb, yb) in zip(pts[:-1], pts[1:], strict=True):
            c = segment(xa, ya, xb, yb, problem.t0, problem.V, problem.K, problem.eom,
                        problem.fields)[1]
            if c < 0.0:
                return math.inf
            cost += c
    return float(cost)


@kernel()
def _half_lattice(xmin, ymin, h, nx, ny, t, K, fld):
    """(L, f_x, f_y, u, v) at every node of the lattice of spacing h / 2.

    Lattice node (i, j) is half-lattice node (2 i, 2 j); the midpoint of any lattice edge is
    a half-lattice node, so these tables hold every field value an edge's Simpson rule needs.
    """
    mx = 2 * nx - 1
    my = 2 * ny - 1
    out = np.empty((5, mx, my))
    for i in range(mx):
        x = xmin + 0.5 * h * i
        for j in range(my):
            y = ymin + 0.5 * h * j
            fx, fy = terrain(x, y, fld)[1:3]
            u, v = wind(x, y, fld)[:2]
            out[0, i, j] = cost_rate(x, y, t, K, fld)
            out[1, i, j] = fx
            out[2, i, j] = fy
            out[3, i, j] = u
            out[4, i, j] = v
    return out


@kernel()
def _lattice_edges(h, nx, ny, offs, V, eom, tab, cols, data):
    """Costs of the edges from lattice node a = i * ny + j along each stencil offset.

    Edge k of node a goes to ``cols[a, k]`` at cost ``data[a, k]``; -1 marks an edge that
    leaves the lattice or cannot be flown.
    """
    no = offs.shape[0]
    for i in range(nx):
        for j in range(ny):
            a = i * ny + j
            for k in range(no):
                oi = offs[k, 0]
                oj = offs[k, 1]
                ii = i + oi
                jj = j + oj
                cols[a, k] = -1
                data[a, k] = -1.0
                if ii < 0 or ii >= nx or jj < 0 or jj >= ny:
                    continue
                ell = h * math.sqrt(oi * oi + oj * oj)
                d0 = h * oi / ell
                d1 = h * oj / ell
                total = 0.0
                ok = True
                for p in range(3):
                    hi = 2 * i + p * oi
                    hj = 2 * j + p * oj
                    s = ground_speed(eom, V, d0, d1, tab[3, hi, hj], tab[4, hi, hj],
                                      tab[1, hi, hj], tab[2, hi, hj])
                    if s <= 0.0:
                        ok = False
                        break
                    total += (4.0 if p == 1 else 1.0) * tab[0, hi, hj] / s
                if ok:
                    cols[a, k] = ii * ny + jj
                    data[a, k] = ell / 6.0 * total


def _terminal_edges(px, py, node, xmin, ymin, h, nx, ny, radius, outgoing, problem):
    """Edges joining the free point (px, py) (graph index ``node``) to nearby lattice nodes."""
    i0 = max(0, math.ceil((px - xmin) / h - radius))
    i1 = min(nx - 1, math.floor((px - xmin) / h + radius))
    j0 = max(0, math.ceil((py - ymin) / h - radius))
    j1 = min(ny - 1, math.floor((py - ymin) / h + radius))
    rows, cols, data = [], [], []
    for i in range(i0, i1 + 1):
        for j in range(j0, j1 + 1):
            qx, qy = xmin + i * h, ymin + j * h
            a, b = ((px, py), (qx, qy)) if outgoing else ((qx, qy), (px, py))
            _, c = segment(*a, *b, problem.t0, problem.V, problem.K, problem.eom,
                           problem.fields)
            if c < 0.0:
                continue
            rows.append(node if outgoing else i * ny + j)
            cols.append(i * ny + j if outgoing else node)
            data.append(max(c, 1e-300))  # an explicit zero would not be an edge
    return rows, cols, data


def check_static(problem, what="the grid search"):
    """Raise ValueError unless the target is fixed and no threat moves."""
    if np.any(problem.target[2:] != 0.0):
        raise ValueError(f"{what} needs a fixed target (this one moves)")
    if np.any(problem.fields.threats[:, 4:6] != 0.0):
        raise ValueError(f"{what} needs static threats (a threat moves)")


def grid_search(problem, cells: int = DEFAULT_CELLS,
                stencil_radius: int = DEFAULT_STENCIL_RADIUS, box=None,
                margin: float = BOX_MARGIN) -> GridResult:
    """Cheapest path on a lattice over ``box`` (default :func:`default_box`).

    ``cells`` lattice cells span the longer side of the box (the spacing is equal in x and
    y). Raises ValueError for a moving target or moving threats.
    """
    check_static(problem)
    wall = time.perf_counter()
    if box is None:
        box = default_box(problem, margin)
    xmin, xmax, ymin, ymax = (float(b) for b in box)
    pb = problem.box
    xmin, xmax = max(xmin, pb[0]), min(xmax, pb[1])
    ymin, ymax = max(ymin, pb[2]), min(ymax, pb[3])
    tx, ty = (float(v) for v in problem.target[:2])
    for name, (px, py) in (("start", (problem.x0, problem.y0)), ("target", (tx, ty))):
        if not (xmin <= px <= xmax and ymin <= py <= ymax):
            raise ValueError(f"the {name} ({px:g}, {py:g}) is outside the search box")
    h = max(xmax - xmin, ymax - ymin) / cells
    nx = int(math.floor((xmax - xmin) / h + 1e-9)) + 1
    ny = int(math.floor((ymax - ymin) / h + 1e-9)) + 1
    n = nx * ny
    offs = stencil(stencil_radius)
    tab = _half_lattice(xmin, ymin, h, nx, ny, problem.t0, problem.K, problem.fields)
    cols = np.empty((n, offs.shape[0]), dtype=np.int64)
    data = np.empty((n, offs.shape[0]))
    _lattice_edges(h, nx, ny, offs, problem.V, problem.eom, tab, cols, data)
    keep = cols.ravel() >= 0
    rows = np.repeat(np.arange(n, dtype=np.int64), offs.shape[0])[keep]
    cols = cols.ravel()[keep]
    data = data.ravel()[keep]
    s_node, t_node = n, n + 1
    extra = [_terminal_edges(problem.x0, problem.y0, s_node, xmin, ymin, h, nx, ny,
                             stencil_radius, True, problem),
             _terminal_edges(tx, ty, t_node, xmin, ymin, h, nx, ny, stencil_radius,
                             False, problem)]
    rows = np.concatenate([rows] + [np.asarray(e[0], np.int64) for e in extra])
    cols = np.concatenate([cols] + [np.asarray(e[1], np.int64) for e in extra])
    data = np.concatenate([data] + [np.asarray(e[2], float) for e in extra])
    graph = csr_matrix((data, (rows, cols)), shape=(n + 2, n + 2))
    dist, pred = dijkstra(graph, directed=True, indices=s_node, return_predecessors=True)
    if not np.isfinite(dist[t_node]):
        raise ValueError("the target cannot be reached on the lattice")
    chain = [t_node]
    while chain[-1] != s_node:
        chain.append(int(pred[chain[-1]]))
    chain.reverse()
    pts = []
    for k in chain:
        if k == s_node:
            pts.append((problem.x0, problem.y0))
        elif k == t_node:
            pts.append((tx, ty))
        else:
            pts.append((xmin + (k // ny) * h, ymin + (k % ny) * h))
    path = np.array(pts, dtype=float)
    flight = cost = 0.0
    for (xa, ya), (xb, yb) in zip(path[:-1], path[1:], strict=True):
        dt, dc = segment(xa, ya, xb, yb, problem.t0, problem.V, problem.K, problem.eom,
                         problem.fields)
        flight += dt
        cost += dc
    return GridResult(cost=float(cost), final_time=float(problem.t0 + flight), path=path,
                      spacing=float(h), box=(xmin, xmin + (nx - 1) * h, ymin,
                                             ymin + (ny - 1) * h),
                      shape=(nx, ny), directions=int(offs.shape[0]),
                      direction_error=direction_error(offs), edges=int(data.size),
                      wall_time=time.perf_counter() - wall)
