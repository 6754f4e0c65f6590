"""The raw ground: what an aircraft's clearance is judged against.

The planner flies over a smoothed bicubic surface (:mod:`tfopt.scenario.dem`); whatever is loaded
into an aircraft is checked against the ground as the DEM file gives it: the **raw DEM cells** (the
unsmoothed samples at the cell centres of the file's own grid, before any reprojection,
bilinear between them) plus the scenario's analytic ``base`` and ``hills``.

Heights along a straight segment come with a rigorous bound between the points sampled
(:meth:`RawGround.along`): the samples include every crossing of a grid line of the raw DEM, so
within one interval the bilinear surface is a quadratic in the distance, and the hills are
smooth; an interval of length L whose height has second derivative at most M in magnitude
lies within M L^2 / 8 of the chord through its end heights. ``lower``/``upper`` bounds of the
ground along a segment are then exact up to the one approximation stated here: a segment is
mapped to the raw grid (for a geographic DEM, through pyproj to longitude and latitude) in
pieces of at most :data:`MAP_PIECE_M` metres, each taken as straight in the grid (the
curvature of a map projection over 100 m moves a point by well under a millimetre).
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

MAP_PIECE_M = 100.0  # longest piece of a segment mapped to the raw grid as a straight line
HILL_STEPS_PER_AREA_ROOT = 20  # samples per sqrt(area) of the narrowest hill
DEM_STEPS_PER_CELL = 2  # samples per raw cell besides the grid-line crossings


class GroundError(ValueError):
    """The ground cannot be evaluated where asked (outside the DEM, nodata); says where."""


@dataclass(frozen=True, eq=False)
class RawDem:
    """Raw DEM samples and the map from tfopt's frame to fractional (row, col) of them.

    ``z[r, c]`` is the height (scenario units) of the sample at the centre of cell (r, c) of
    the file's own grid; NaN is nodata. ``to_index(x, y)`` maps frame points (x north, y east,
    scenario units) to fractional (row, col) of cell centres.
    """

    z: np.ndarray
    to_index: object
    cell: float  # the raw cell size, scenario units (the smaller side)

    def bilinear(self, r: np.ndarray, c: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Heights at fractional (row, col) and the bilinear cross term of each point's cell.

        The cross term d = z00 - z01 - z10 + z11 gives the height's second derivative along a
        straight line in index space, 2 d dr dc (dr, dc the line's index rates).
        """
        rows, cols = self.z.shape
        outside = (r < -0.5) | (r > rows - 0.5) | (c < -0.5) | (c > cols - 0.5)
        if np.any(outside):
            raise GroundError("a point lies outside the DEM's data")
        # within the outer half cell the edge sample holds (no extrapolation)
        r = np.clip(r, 0.0, rows - 1.0)
        c = np.clip(c, 0.0, cols - 1.0)
        i = np.minimum(np.floor(r).astype(np.int64), max(rows - 2, 0))
        j = np.minimum(np.floor(c).astype(np.int64), max(cols - 2, 0))
        fr, fc = r - i, c - j
        z00, z01 = self.z[i, j], self.z[i, j + 1]
        z10, z11 = self.z[i + 1, j], self.z[i + 1, j + 1]
        h = (z00 * (1 - fr) * (1 - fc) + z01 * (1 - fr) * fc + z10 * fr * (1 - fc)
             + z11 * fr * fc)
        if np.any(np.isnan(h)):
            raise GroundError("a point lies over nodata cells of the DEM")
        return h, z00 - z01 - z10 + z11


@dataclass(frozen=True, eq=False)
class Samples:
    """The raw ground sampled along many straight segments at once.

    Points are sorted by segment, then by ``s`` (distance from the segment's start): ``seg``,
    ``s``, ``z`` (heights). Interval ``i`` joins points ``i`` and ``i + 1`` where ``same[i]``
    (both on one segment); ``curvature[i]`` bounds |d^2 z / ds^2| on it.
    """

    length: np.ndarray
    seg: np.ndarray
    s: np.ndarray
    z: np.ndarray
    same: np.ndarray
    curvature: np.ndarray

    @property
    def slack(self) -> np.ndarray:
        """Per interval, how far the ground may leave the chord through its end heights."""
        return np.where(self.same, self.curvature * np.diff(self.s) ** 2 / 8.0, 0.0)

    def _per_segment(self, point_values, interval_values, reduce) -> np.ndarray:
        out = np.full(len(self.length), np.inf if reduce is np.minimum else -np.inf)
        reduce.at(out, self.seg, point_values)
        reduce.at(out, self.seg[:-1][self.same], interval_values[self.same])
        return out

    def upper(self) -> np.ndarray:
        """Per segment, an upper bound of the ground's height on it."""
        top = np.maximum(self.z[:-1], self.z[1:]) + self.slack
        return self._per_segment(self.z, top, np.maximum)

    def min_clearance(self, h0, h1) -> tuple[np.ndarray, np.ndarray]:
        """Per segment, a lower bound of (altitude - ground) for an altitude linear from
        ``h0`` to ``h1`` along it, and the distance along it where the bound is smallest."""
        h0 = np.broadcast_to(np.asarray(h0, float), self.length.shape)
        h1 = np.broadcast_to(np.asarray(h1, float), self.length.shape)
        L = self.length[self.seg]
        u = np.divide(self.s, L, out=np.zeros_like(self.s), where=L > 0)
        c = h0[self.seg] + (h1 - h0)[self.seg] * u - self.z
        low = np.minimum(c[:-1], c[1:]) - self.slack
        worst = self._per_segment(c, low, np.minimum)
        # where: the first point (or interval start) attaining each segment's bound
        value = np.minimum(c, np.append(np.where(self.same, low, np.inf), np.inf))
        idx = np.flatnonzero(value <= worst[self.seg])
        segs, first = np.unique(self.seg[idx], return_index=True)
        at = np.zeros(len(self.length))
        at[segs] = self.s[idx[first]]
        return worst, at


@dataclass(frozen=True, eq=False)
class RawGround:
    """``base`` + analytic ``hills`` (rows ``[x, y, height, area]``) + the raw DEM, if any."""

    base: float
    hills: np.ndarray
    dem: RawDem | None
    units: str

    @property
    def source(self) -> str:
        return "the raw DEM cells (bilinear)" if self.dem is not None else "the analytic terrain"

    def height(self, x, y) -> np.ndarray:
        """Raw ground height at frame points (scenario units)."""
        x, y = np.atleast_1d(np.asarray(x, float)), np.atleast_1d(np.asarray(y, float))
        z = np.full(x.shape, self.base)
        for hx, hy, hh, hw in self.hills:
            z += hh * np.exp(-((x - hx) ** 2 + (y - hy) ** 2) / hw)
        if self.dem is not None:
            r, c = self.dem.to_index(x, y)
            z += self.dem.bilinear(r, c)[0]
        return z

    def _hill_curvature(self) -> float:
        # |d2/ds2 h exp(-r^2/w)| <= 2 |h| / w along any line
        return float(np.sum(2.0 * np.abs(self.hills[:, 2]) / self.hills[:, 3]))

    def step(self) -> float:
        """The sampling step between grid-line crossings (scenario units)."""
        steps = [math.inf]
        if len(self.hills):
            steps.append(math.sqrt(self.hills[:, 3].min()) / HILL_STEPS_PER_AREA_ROOT)
        if self.dem is not None:
            steps.append(self.dem.cell / DEM_STEPS_PER_CELL)
        return min(steps)

    def along(self, x0, y0, x1, y1) -> Samples:
        """The ground along the straight segments from (x0, y0) to (x1, y1) (arrays, one
        entry per segment), sampled at every raw grid-line crossing and at most
        :meth:`step` apart, with the bounds of :class:`Samples`."""
        x0, y0, x1, y1 = (np.atleast_1d(np.asarray(v, float)) for v in (x0, y0, x1, y1))
        length = np.hypot(x1 - x0, y1 - y0)
        m = 0.3048 if self.units == "ft" else 1.0
        # pieces: short enough to be straight in the raw grid's index space
        n_pieces = np.maximum(1, np.ceil(length * m / MAP_PIECE_M)).astype(np.int64)
        piece_seg, k = _spread(n_pieces)
        a = length[piece_seg] * k / n_pieces[piece_seg]
        b = length[piece_seg] * (k + 1) / n_pieces[piece_seg]
        step = self.step()
        n_steps = (np.maximum(1, np.ceil((b - a) / step)).astype(np.int64)
                   if math.isfinite(step) else np.ones(len(a), dtype=np.int64))
        pid, j = _spread(n_steps + 1)
        s_parts, p_parts = [a[pid] + (b - a)[pid] * j / n_steps[pid]], [pid]
        if self.dem is not None:
            ra, ca = self._index_at(piece_seg, a, x0, y0, x1, y1, length)
            rb, cb = self._index_at(piece_seg, b, x0, y0, x1, y1, length)
            for p0, p1 in ((ra, rb), (ca, cb)):
                lo = np.ceil(np.minimum(p0, p1))
                cnt = np.where(p1 != p0, np.floor(np.maximum(p0, p1)) - lo + 1, 0)
                cid, off = _spread(np.maximum(cnt, 0).astype(np.int64))
                line = lo[cid] + off
                s_parts.append(a[cid] + (line - p0[cid]) / (p1 - p0)[cid] * (b - a)[cid])
                p_parts.append(cid)
        pts_piece = np.concatenate(p_parts)
        pts_s = np.clip(np.concatenate(s_parts), a[pts_piece], b[pts_piece])
        order = np.lexsort((pts_s, pts_piece))
        pts_piece, pts_s = pts_piece[order], pts_s[order]
        seg = piece_seg[pts_piece]
        keep = np.ones(len(seg), dtype=bool)
        keep[1:] = (seg[1:] != seg[:-1]) | (pts_s[1:] > pts_s[:-1])
        seg, s, pts_piece = seg[keep], pts_s[keep], pts_piece[keep]
        u = np.divide(s, length[seg], out=np.zeros_like(s), where=length[seg] > 0)
        z = self.height(x0[seg] + u * (x1 - x0)[seg], y0[seg] + u * (y1 - y0)[seg])
        same = seg[1:] == seg[:-1]
        curvature = np.full(len(s) - 1, self._hill_curvature() if len(self.hills) else 0.0)
        if self.dem is not None and len(s) > 1:
            # each interval lies in one piece (piece ends are points) and in one raw cell,
            # where the bilinear height along the line has second derivative 2 d r' c'
            ip = pts_piece[:-1]
            span = (b - a)[ip]
            mid = 0.5 * (s[:-1] + s[1:])
            t = np.divide(mid - a[ip], span, out=np.zeros_like(mid), where=span > 0)
            _, cross = self.dem.bilinear(ra[ip] + t * (rb - ra)[ip], ca[ip] + t * (cb - ca)[ip])
            rate2 = np.divide((rb - ra)[ip] * (cb - ca)[ip], span ** 2,
                              out=np.zeros_like(mid), where=span > 0)
            curvature += np.where(same, 2.0 * np.abs(cross * rate2), 0.0)
        return Samples(length, seg, s, z, same, curvature)

    def _index_at(self, piece_seg, s, x0, y0, x1, y1, length):
        L = length[piece_seg]
        u = np.divide(s, L, out=np.zeros_like(s), where=L > 0)
        r, c = self.dem.to_index(x0[piece_seg] + u * (x1 - x0)[piece_seg],
                                 y0[piece_seg] + u * (y1 - y0)[piece_seg])
        return np.asarray(r, float), np.asarray(c, float)


def _spread(counts: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``(owner, k)`` for ``counts[i]`` items of each owner i, k = 0 .. counts[i] - 1."""
    owner = np.repeat(np.arange(len(counts)), counts)
    k = np.arange(len(owner)) - np.repeat(np.cumsum(counts) - counts, counts)
    return owner, k.astype(float)


def _frame_to_index(grid, transform, source_crs):
    """The map from tfopt's frame to fractional (row, col) of the raw grid's cell centres."""
    inv = ~transform

    def apply(e, n):  # the inverse affine map, written out (affine's * on arrays is deprecated)
        return inv.a * e + inv.b * n + inv.c, inv.d * e + inv.e * n + inv.f

    if grid.reprojected is None:  # the frame is the file's own grid, scaled to our units
        scale = grid.scale

        def to_index(x, y):
            col, row = apply(np.asarray(y) / scale, np.asarray(x) / scale)
            return np.asarray(row) - 0.5, np.asarray(col) - 0.5

        return to_index

    from pyproj import CRS, Transformer

    to_source = Transformer.from_crs(CRS.from_wkt(grid.crs), source_crs, always_xy=True)

    def to_index(x, y):
        e, n = to_source.transform(np.asarray(y) / grid.scale, np.asarray(x) / grid.scale)
        col, row = apply(np.asarray(e), np.asarray(n))
        return np.asarray(row) - 0.5, np.asarray(col) - 0.5

    return to_index


@functools.lru_cache(maxsize=8)
def _raw_dem(path: str, stamp: tuple, crs: str | None, units: str) -> RawDem:
    from tfopt.scenario import dem

    grid = dem.load(path, 0.0, crs, units)
    z, transform, source_crs = dem.read_source(Path(path), crs, units)
    # the raw cell's ground size: tfopt's grid has the source's finer spacing when it
    # reprojects, the source's own otherwise
    return RawDem(np.ascontiguousarray(z, dtype=float),
                  _frame_to_index(grid, transform, source_crs), grid.cell)


def raw_ground(scenario) -> RawGround:
    """The raw ground of a scenario (a :class:`~tfopt.scenario.Scenario` or its dict)."""
    if isinstance(scenario, dict):
        from tfopt.scenario import scenario_from_dict

        scenario = scenario_from_dict(scenario)
    t = scenario.terrain
    hills = np.array([(h.x, h.y, h.height, h.area) for h in t.hills], dtype=float)
    dem_part = None
    if t.dem is not None:
        p = Path(t.dem).resolve()
        st = p.stat()
        dem_part = _raw_dem(str(p), (st.st_mtime_ns, st.st_size), t.crs, scenario.units)
    return RawGround(float(t.base), hills.reshape(-1, 4), dem_part, scenario.units)
