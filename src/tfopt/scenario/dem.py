"""Gridded terrain (DEM files): reading, georeferencing, and the planning region.

Contract (the README's "Real terrain (DEM files)" says the same for users):

* Formats: ``.npz`` with ``elevation, dx, dy, xmin, ymin`` (matplotlib's sample-DEM layout:
  ``xmin``/``ymin`` are the outer edges of the first column/row; ``xmax``/``ymax``, when
  present, give the direction of the columns/rows, otherwise columns run east and rows north;
  the file's x is east and its y north), and band 1 of any raster GDAL reads (GeoTIFF,
  ``.vrt``, Arc/Info ASCII grid ``.asc`` with an optional ``.prj``, SRTM ``.hgt`` named like
  ``N36W085.hgt``, ...). One sample per cell, at the cell centre; the band's nodata value, NaN
  and +-inf are no data.
* CRS: the file's own CRS always wins; ``[terrain] crs`` only declares one for a file without
  it, and one that differs from the file's is an error naming both.
* Frame (tfopt's ``x`` north, ``y`` east):

  - a projected CRS whose map distances are ground distances over the DEM (the scale factors
    h and k within ``1 +- GROUND_SCALE_TOL`` and meridians crossing parallels at right angles
    within ``GROUND_SCALE_TOL`` rad, measured with PROJ's factors at ``SCALE_SAMPLES``^2
    points): its own northing and easting; its linear unit must be the scenario's ``units``;
  - a geographic CRS (degrees), or a projected one that fails that test (Web Mercator, whose
    scale is 1/cos(lat)): reprojected (cubic) to the UTM zone of the DEM's centre, in metres
    (feet with ``units = "ft"``); :attr:`DemGrid.reprojected` says why;
  - no CRS: the grid's own coordinates.
* Heights: the band's values times GDAL's scale plus its offset, in the unit of the vertical
  CRS (a compound or 3-D CRS) or of the band's unit (GDAL's unit type), which must agree when
  both are given; otherwise assumed: the horizontal linear unit for a projected CRS, metres for
  a geographic one, the scenario's units without a CRS. Converted to the scenario's ``units``.
* ``smoothing = SIGMA`` (cells): ``scipy.ndimage.gaussian_filter(z, SIGMA, mode="nearest")``
  (where a grid has gaps: the same filter as a normalised convolution that leaves them out).
* Meridian convergence (:meth:`DemGrid.convergence_deg`): the true azimuth of grid north, so
  true heading = grid heading + convergence.
* f and its derivatives: the bicubic interpolating spline through the samples
  (``RectBivariateSpline(north, east, z, kx=3, ky=3, s=0)``) over the planning rectangle of
  :func:`planning_cells`: the smallest rectangle of cells holding start and target, which must
  be all data, grown one row or column a side at a time up to the requested region or the
  first gap. Paths leaving it fail.
"""

from __future__ import annotations

import functools
import math
import re
import warnings
from dataclasses import dataclass, replace
from pathlib import Path
from typing import NamedTuple

import numpy as np

FT_PER_M = 1.0 / 0.3048
M_PER_UNIT = {"m": 1.0, "ft": 0.3048}
M_PER_US_FOOT = 1200.0 / 3937.0
MIN_MARGIN_CELLS = 10
MIN_SPLINE_CELLS = 4  # a bicubic spline needs 4 samples a side
# A projected CRS is used as ground distance when h, k = 1 +- this and meridians meet parallels
# at 90 deg +- this (rad) over the DEM: UTM (0.9996 .. 1.0010 inside its zone) passes, Web
# Mercator (1/cos(lat), 1.24 at 36 N) does not. 0.1% is the tolerance tfopt's own optimality
# checks use (tests/test_dem.py GLOBAL_RTOL).
GROUND_SCALE_TOL = 1e-3
SCALE_SAMPLES = 9  # points a side of the DEM where the scale factors are measured
# a reprojected grid has square cells of the source's finer spacing; more cells than this
# many times the source's means a CRS or geotransform far from the DEM's real extent
MAX_REPROJECT_GROWTH = 16
SRTM_NAME = re.compile(r"[NS]\d{2}[EW]\d{3}\.hgt", re.IGNORECASE)
SRTM_SIDES = (1201, 3601)  # 3 and 1 arc-second tiles
SRTM_DATUM = "EGM96 geoid (SRTM)"  # SRTM heights are metres above EGM96 (NASA SRTM docs)
# GDAL band unit types (GetUnitType) understood as lengths, in metres
BAND_UNITS_M = {
    "m": 1.0, "metre": 1.0, "meter": 1.0, "metres": 1.0, "meters": 1.0,
    "ft": 0.3048, "foot": 0.3048, "feet": 0.3048, "international foot": 0.3048,
    "us-ft": M_PER_US_FOOT, "ftus": M_PER_US_FOOT, "us survey foot": M_PER_US_FOOT,
    "foot_us": M_PER_US_FOOT,
}
FOOT_RTOL = 1e-5  # international and US survey feet differ by 2e-6
NPZ_KEYS = ("elevation", "dx", "dy", "xmin", "ymin")


class DemError(ValueError):
    """A DEM that cannot be used; the message says why.

    ``key`` is the scenario key at fault: ``"terrain.dem"`` (the file) or ``"terrain.crs"``.
    """

    def __init__(self, message: str, key: str = "terrain.dem"):
        super().__init__(message)
        self.key = key


@dataclass(frozen=True, eq=False)
class DemGrid:
    """Heights on a regular grid of cell centres, in the scenario's frame and units.

    ``z[i, j]`` is the height at northing ``north[i]`` and easting ``east[j]`` (both
    ascending); NaN marks no data. ``crs`` is the frame's horizontal CRS (WKT) or None;
    ``scale`` converts that CRS's linear unit to scenario units. ``source_crs`` is the file's
    CRS (or the declared one), ``reprojected`` why tfopt reprojected it to UTM (None: used as
    it is). ``outside`` marks the cells the reprojection made that lie outside the file's
    extent (None without reprojection): they are NaN but not the file's nodata.
    ``vertical_datum`` names the heights' datum when the file states it (None: unknown) and
    ``height_unit`` says the unit the file's heights were read in and where it came from.
    """

    north: np.ndarray
    east: np.ndarray
    z: np.ndarray
    crs: str | None
    scale: float = 1.0
    source_crs: str | None = None
    reprojected: str | None = None
    outside: np.ndarray | None = None
    vertical_datum: str | None = None
    height_unit: str = ""

    @property
    def cell(self) -> float:
        return float(min(self.north[1] - self.north[0], self.east[1] - self.east[0]))

    @property
    def bounds(self) -> tuple[float, float, float, float]:
        return (float(self.north[0]), float(self.north[-1]), float(self.east[0]),
                float(self.east[-1]))

    def contains(self, x, y) -> bool:
        n0, n1, e0, e1 = self.bounds
        return n0 <= x <= n1 and e0 <= y <= e1

    @property
    def georeferenced(self) -> bool:
        return self.crs is not None

    @functools.cached_property
    def _crs(self):
        from pyproj import CRS

        if self.crs is None:
            raise DemError("the DEM has no CRS, so it has no latitude, longitude or true north "
                           "(set terrain.crs)")
        return CRS.from_wkt(self.crs)

    @functools.cached_property
    def _to_lonlat(self):
        from pyproj import Transformer

        return Transformer.from_crs(self._crs, "EPSG:4326", always_xy=True)

    @functools.cached_property
    def _from_lonlat(self):
        from pyproj import Transformer

        return Transformer.from_crs("EPSG:4326", self._crs, always_xy=True)

    def latlon(self, x, y):
        """(lat, lon) in degrees (WGS 84) of frame points (x north, y east)."""
        lon, lat = self._to_lonlat.transform(np.asarray(y) / self.scale,
                                             np.asarray(x) / self.scale)
        return lat, lon

    def xy(self, lat, lon):
        """Frame (x north, y east) of WGS 84 (lat, lon) in degrees."""
        e, n = self._from_lonlat.transform(lon, lat)
        return np.asarray(n) * self.scale, np.asarray(e) * self.scale

    def convergence_deg(self, x, y):
        """Meridian convergence at frame points (x north, y east), in degrees.

        The true azimuth (clockwise from true north) of grid north: a heading measured from
        the frame's x axis (tfopt's ``heading_deg``) is ``heading_deg + convergence_deg`` from
        true north. Positive east of a UTM zone's central meridian in the northern
        hemisphere. PROJ's ``meridian_convergence`` of ``Proj.get_factors`` at the points'
        latitude and longitude on the CRS's own datum.
        """
        to_geodetic, proj = self._factors
        lon, lat = to_geodetic.transform(np.asarray(y, float) / self.scale,
                                         np.asarray(x, float) / self.scale)
        return np.asarray(proj.get_factors(lon, lat).meridian_convergence)

    @functools.cached_property
    def _factors(self):
        """(frame to the CRS's own latitude and longitude, the projection) for PROJ's factors."""
        from pyproj import Proj, Transformer

        return (Transformer.from_crs(self._crs, self._crs.geodetic_crs, always_xy=True),
                Proj(self._crs))

    def cells(self, i0: int, i1: int, j0: int, j1: int) -> DemGrid:
        """Rows ``i0:i1`` and columns ``j0:j1`` of the grid."""
        out = None if self.outside is None else self.outside[i0:i1, j0:j1]
        return replace(self, north=self.north[i0:i1], east=self.east[j0:j1],
                       z=self.z[i0:i1, j0:j1], outside=out)

    def crop(self, x0, x1, y0, y1) -> DemGrid:
        """The part of the grid covering [x0, x1] x [y0, y1] (plus one cell)."""
        return self.cells(*self._index_box(x0, x1, y0, y1))

    def _index_box(self, x0, x1, y0, y1) -> tuple[int, int, int, int]:
        i0 = max(int(np.searchsorted(self.north, x0)) - 2, 0)
        i1 = min(int(np.searchsorted(self.north, x1)) + 2, self.north.size)
        j0 = max(int(np.searchsorted(self.east, y0)) - 2, 0)
        j1 = min(int(np.searchsorted(self.east, y1)) + 2, self.east.size)
        return i0, i1, j0, j1

    def spline(self):
        """The bicubic interpolating spline (see the module docstring) in the kernels' form:
        ``(bx, by, c)`` of :func:`tfopt.core.pieces.piecewise_from_spline`."""
        from scipy.interpolate import RectBivariateSpline

        from tfopt.core.pieces import piecewise_from_spline

        if self.north.size < MIN_SPLINE_CELLS or self.east.size < MIN_SPLINE_CELLS:
            raise DemError(f"the planning region covers {self.north.size} x {self.east.size} "
                           f"DEM cells; the spline needs at least {MIN_SPLINE_CELLS} x "
                           f"{MIN_SPLINE_CELLS}")
        spl = RectBivariateSpline(self.north, self.east, self.z, kx=3, ky=3, s=0)
        return piecewise_from_spline(spl)


# --------------------------------------------------------------------------- reading files

class _Raster(NamedTuple):
    """A file's band as read: heights (scale and offset applied, NaN for no data) in the
    file's height unit, its geotransform, its CRS (pyproj) or None, its band unit and driver."""

    z: np.ndarray
    transform: object  # affine.Affine
    crs: object
    band_unit: str
    driver: str


def _read_npz(path: Path) -> _Raster:
    import zipfile
    import zlib

    from affine import Affine  # rasterio's transform type, without importing rasterio

    broken = (OSError, ValueError, EOFError, KeyError, zipfile.BadZipFile, zlib.error)
    try:
        d = np.load(path, allow_pickle=False)
    except broken as err:
        raise DemError(f"cannot read the .npz: {err}") from None
    if not isinstance(d, np.lib.npyio.NpzFile):
        raise DemError(f"not an .npz archive but one array; an .npz DEM holds the arrays "
                       f"{', '.join(NPZ_KEYS)}")
    with d:
        missing = [k for k in NPZ_KEYS if k not in d.files]
        if missing:
            raise DemError(f"the .npz lacks the array {missing[0]!r} (needs "
                           f"{', '.join(NPZ_KEYS)})")
        try:
            z = d["elevation"]
            numbers = {k: d[k] for k in ("dx", "dy", "xmin", "ymin", "xmax", "ymax")
                       if k in d.files}
        except broken as err:
            raise DemError(f"cannot read the .npz: {err}") from None
    for key, v in numbers.items():
        if v.size != 1 or not _real(v) or not np.isfinite(v).all():
            raise DemError(f"the .npz's {key} must be one finite number")
    v = {k: float(a.reshape(())) for k, a in numbers.items()}
    if z.ndim != 2 or not _real(z):
        raise DemError("the .npz's elevation must be a 2-D array of numbers")
    if v["dx"] <= 0 or v["dy"] <= 0:
        raise DemError("the .npz's dx and dy must be positive")
    sx = -1.0 if v.get("xmax", math.inf) < v["xmin"] else 1.0
    sy = -1.0 if v.get("ymax", math.inf) < v["ymin"] else 1.0
    transform = Affine(sx * v["dx"], 0.0, v["xmin"], 0.0, sy * v["dy"], v["ymin"])
    return _Raster(_heights(z, 1.0, 0.0), transform, None, "", "npz")


def _real(a: np.ndarray) -> bool:
    return (np.issubdtype(a.dtype, np.integer) or np.issubdtype(a.dtype, np.floating)
            or a.dtype == bool)


def _heights(values, scale: float, offset: float) -> np.ndarray:
    """Float heights ``values * scale + offset``; masked and non-finite values become NaN."""
    with np.errstate(over="ignore", invalid="ignore"):
        z = np.ma.filled(np.ma.asarray(values).astype(np.float64), np.nan) * scale + offset
    z[~np.isfinite(z)] = np.nan
    return z


def _read_raster(path: Path) -> _Raster:
    import rasterio
    from rasterio._err import CPLE_BaseError  # GDAL's errors, raised as such by rasterio
    from rasterio.errors import CRSError, NotGeoreferencedWarning, RasterioError

    if path.suffix.lower() == ".hgt" and not SRTM_NAME.fullmatch(path.name):
        raise DemError(f"GDAL reads an SRTM .hgt tile only under its tile name, which says "
                       f"where it lies: like N36W085.hgt, the latitude (N or S, 2 digits) and "
                       f"longitude (E or W, 3 digits) of its south-west corner; rename "
                       f"{path.name} after its tile")
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", NotGeoreferencedWarning)
        try:
            with rasterio.open(path) as src:
                if src.count < 1:
                    raise DemError(f"GDAL reads it ({src.driver}) but it has no bands")
                if np.issubdtype(np.dtype(src.dtypes[0]), np.complexfloating):
                    raise DemError("band 1 holds complex numbers, not heights")
                driver, transform, file_crs = src.driver, src.transform, src.crs
                scale, offset = src.scales[0], src.offsets[0]
                unit = src.units[0] or ""
                band = src.read(1, masked=True)
        except (RasterioError, CPLE_BaseError, CRSError) as err:
            raise DemError(_gdal_problem(path, err)) from None
    if any(issubclass(w.category, NotGeoreferencedWarning) for w in caught):
        raise DemError(f"GDAL reads it ({driver}) but it has no geotransform, so its cells "
                       "have no positions; add one (a world file, or gdal_translate -a_ullr) "
                       "or warp it to a grid (gdalwarp)")
    if not (math.isfinite(scale) and math.isfinite(offset)) or scale == 0:
        raise DemError(f"band 1's scale {scale:g} and offset {offset:g} do not map its values "
                       "to heights")
    crs = None
    if file_crs is not None:
        from pyproj import CRS
        from pyproj.exceptions import CRSError as ProjCRSError

        try:
            crs = CRS.from_wkt(file_crs.to_wkt())
        except (ProjCRSError, CRSError) as err:
            raise DemError(f"PROJ cannot read the file's CRS: {err}") from None
    return _Raster(_heights(band, scale, offset), transform, crs, unit, driver)


def _gdal_problem(path: Path, err: Exception) -> str:
    """GDAL's reasons (rasterio chains them) for not reading ``path``, as one message."""
    reasons: list[str] = []
    seen: set[int] = set()
    e: BaseException | None = err
    while e is not None and id(e) not in seen:
        seen.add(id(e))
        text = str(e).strip()
        if text and "see previous exception" not in text.lower() and not any(
                text in r for r in reasons):
            reasons.append(text)
        e = e.__cause__ or e.__context__
    reason = "; ".join(reasons) or type(err).__name__
    if "not recognized as" in reason or "not recognised as" in reason:
        if path.suffix.lower() == ".hgt":
            sides = " or ".join(f"{n} x {n}" for n in SRTM_SIDES)
            sizes = " or ".join(str(2 * n * n) for n in SRTM_SIDES)
            return (f"not an SRTM tile: an .hgt holds {sides} big-endian 16-bit samples "
                    f"({sizes} bytes); {path.name} has {path.stat().st_size} bytes")
        return (f"unsupported DEM format: GDAL does not recognise {path.name} as a raster "
                f"({reason}); use a GeoTIFF (.tif), .vrt, Arc/Info ASCII grid (.asc), SRTM "
                ".hgt, .npz or any other raster GDAL reads")
    return f"GDAL cannot read it (truncated or corrupt?): {reason}"


# --------------------------------------------------------------------------- CRS and units

def _declared_crs(declared: str):
    from pyproj import CRS
    from pyproj.exceptions import CRSError

    try:
        return CRS.from_user_input(declared)
    except CRSError as err:
        raise DemError(f"{declared!r} is not a CRS that PROJ knows ({err}); give one like "
                       "'EPSG:4326' or 'EPSG:32616'", key="terrain.crs") from None


def _describe(crs) -> str:
    code = crs.to_authority(min_confidence=90)
    return f"{':'.join(code)} ({crs.name})" if code else repr(crs.name)


def _crs_of(file_crs, declared: str | None):
    """The DEM's CRS: the file's own; the declared one for a file without it."""
    if declared is None:
        return file_crs
    want = _declared_crs(declared)
    if file_crs is not None and not _same_crs(file_crs, want):
        raise DemError(f"crs = {declared!r} is {_describe(want)} but the file's own CRS is "
                       f"{_describe(file_crs)}; a file's CRS always wins, so remove "
                       "terrain.crs (it only declares a CRS for a file without one) or correct "
                       "the file", key="terrain.crs")
    return file_crs if file_crs is not None else want


def _same_crs(a, b) -> bool:
    """The same horizontal CRS (axis order aside) and, when both have one, the same
    vertical CRS."""
    def same(p, q):
        if p.equals(q, ignore_axis_order=True):
            return True
        code_p, code_q = p.to_authority(min_confidence=90), q.to_authority(min_confidence=90)
        return code_p is not None and code_p == code_q

    if not same(_horizontal(a), _horizontal(b)):
        return False
    va, vb = _vertical(a), _vertical(b)
    return va is None or vb is None or same(va, vb)


def _horizontal(crs):
    """The horizontal part of a compound or 3-D CRS (the CRS itself otherwise)."""
    if crs.is_compound:
        return crs.sub_crs_list[0]
    if any(a.direction == "up" for a in crs.axis_info):
        return crs.to_2d()
    return crs


def _vertical(crs):
    """The vertical CRS of a compound CRS, a 3-D CRS itself, or None."""
    if crs is None:
        return None
    if crs.is_compound:
        return next((c for c in crs.sub_crs_list[1:] if c.is_vertical), None)
    if any(a.direction == "up" for a in crs.axis_info):
        return crs
    return None


def _height_unit(crs, raster: _Raster, units: str) -> tuple[float, str, str | None]:
    """``(metres per height unit, that unit and its source, vertical datum or None)``."""
    sources = []
    datum = None
    vertical = _vertical(crs)
    if vertical is not None:
        axis = next((a for a in vertical.axis_info if a.direction == "up"), None)
        if axis is None:
            raise DemError(f"the file's vertical CRS {vertical.name!r} measures depths, not "
                           "heights (its axis points down)")
        sources.append((axis.unit_conversion_factor,
                        f"{axis.unit_name} (the vertical CRS {vertical.name!r})"))
        if vertical.is_vertical:
            datum = vertical.datum.name if vertical.datum is not None else vertical.name
        else:
            ellipsoid = vertical.ellipsoid.name if vertical.ellipsoid is not None else "?"
            datum = f"ellipsoidal height ({ellipsoid})"
    if raster.band_unit.strip():
        m = BAND_UNITS_M.get(raster.band_unit.strip().lower())
        if m is None:
            raise DemError(f"band 1's unit {raster.band_unit!r} is not a length tfopt knows "
                           f"({', '.join(sorted(BAND_UNITS_M))}); correct it, e.g. "
                           "gdal_edit.py -units m")
        sources.append((m, f"{raster.band_unit} (the band's unit)"))
    # agreeing within FOOT_RTOL: a band's "ft" is taken as the vertical CRS's US survey foot
    if len(sources) == 2 and not math.isclose(sources[0][0], sources[1][0], rel_tol=FOOT_RTOL):
        raise DemError(f"the heights' unit is {sources[0][1]} but also {sources[1][1]}; "
                       "correct one of them")
    if raster.driver == "SRTMHGT" and datum is None:
        datum = SRTM_DATUM
    if sources:
        return sources[0][0], sources[0][1], datum
    if crs is None:
        return M_PER_UNIT[units], f"{units} (assumed: no CRS, heights as they are)", datum
    h = _horizontal(crs)
    if h.is_projected:
        axis = h.axis_info[0]
        return (axis.unit_conversion_factor,
                f"{axis.unit_name} (assumed: the CRS's linear unit)", datum)
    return 1.0, "metre (assumed for a geographic CRS)", datum


def _unit_scale(crs, units: str) -> float:
    """Scenario units per linear unit of a projected CRS; DemError if they disagree."""
    axis = crs.axis_info[0] if crs.axis_info else None
    name = axis.unit_name if axis is not None else ""
    kind = "m" if name.lower() in ("metre", "meter") else "ft" if "foot" in name.lower() \
        or "feet" in name.lower() else None
    if kind != units:
        raise DemError(f"the DEM's CRS is in {name or 'unknown units'} but the scenario's "
                       f"units are {units!r}; set units to match the DEM")
    return axis.unit_conversion_factor / M_PER_UNIT[units]


def _utm_for(lon, lat):
    from pyproj import CRS

    zone = min(max(int((lon + 180.0) // 6.0) + 1, 1), 60)
    return CRS.from_epsg((32700 if lat < 0 else 32600) + zone)  # WGS 84 / UTM zone


def _sample_points(transform, shape, n: int):
    """``n`` x ``n`` cell centres spread over a raster, in its CRS (x, y arrays)."""
    rows, cols = shape
    c, r = np.meshgrid(np.linspace(0.5, cols - 0.5, n), np.linspace(0.5, rows - 0.5, n))
    return (transform.c + c * transform.a).ravel(), (transform.f + r * transform.e).ravel()


def _why_reproject(h, transform, shape) -> str | None:
    """Why a horizontal CRS is not tfopt's frame over the DEM (None: it is)."""
    if h.is_geographic:
        return "geographic (degrees): reprojected to UTM so that x, y are ground distances"
    if not h.is_projected:
        raise DemError(f"the DEM's CRS {_describe(h)} is a {h.type_name}, neither geographic "
                       "nor projected")
    from pyproj import Proj, Transformer

    x, y = _sample_points(transform, shape, SCALE_SAMPLES)
    lon, lat = Transformer.from_crs(h, h.geodetic_crs, always_xy=True).transform(x, y)
    f = Proj(h).get_factors(lon, lat)
    k = np.concatenate([np.ravel(f.meridional_scale), np.ravel(f.parallel_scale)])
    skew = np.abs(np.radians(np.ravel(f.meridian_parallel_angle) - 90.0))
    if not (np.isfinite(k).all() and np.isfinite(skew).all()):
        raise DemError(f"the DEM's extent reaches beyond where its CRS {_describe(h)} is "
                       "defined (PROJ cannot place it on the Earth)")
    if max(np.abs(k - 1.0).max(), skew.max()) <= GROUND_SCALE_TOL:
        return None
    skewed = (f" and meridians meet parallels up to {math.degrees(skew.max()):.2g} deg off 90"
              if skew.max() > GROUND_SCALE_TOL else "")
    return (f"{_describe(h)}: its scale factor is {k.min():.4f} .. {k.max():.4f} over the DEM"
            f"{skewed}, not 1 within {GROUND_SCALE_TOL:.1%}, so its distances are not ground "
            "distances: reprojected to UTM")


def _reproject_to_utm(z, transform, crs):
    """``(heights, transform, UTM CRS, outside mask)`` on square cells in the UTM zone of the
    DEM's centre; ``outside`` marks cells beyond the source's extent."""
    from affine import Affine
    from pyproj import Transformer
    from rasterio._err import CPLE_BaseError
    from rasterio.errors import RasterioError
    from rasterio.warp import Resampling, reproject

    rows, cols = z.shape
    c = np.array([cols / 2.0, cols / 2.0 + 1.0, cols / 2.0, 0.0, cols])
    r = np.array([rows / 2.0, rows / 2.0, rows / 2.0 + 1.0, 0.0, rows])
    x, y = transform.c + c * transform.a, transform.f + r * transform.e  # north-up: b = d = 0
    lon_c, lat_c = Transformer.from_crs(crs, "EPSG:4326", always_xy=True).transform(x[0], y[0])
    if not (math.isfinite(lon_c) and math.isfinite(lat_c)):
        raise DemError("the DEM's centre has no latitude and longitude in its CRS "
                       f"{_describe(crs)}; check its CRS and geotransform")
    utm = _utm_for(lon_c, lat_c)
    to_utm = Transformer.from_crs(crs, utm, always_xy=True)
    # square cells of the source's finer ground spacing, at its centre
    e, n = to_utm.transform(x[:3], y[:3])
    e0, n0, e1, n1 = to_utm.transform_bounds(x[3:].min(), y[3:].min(), x[3:].max(),
                                             y[3:].max(), densify_pts=21)
    if not (np.isfinite(e).all() and np.isfinite(n).all()
            and all(math.isfinite(v) for v in (e0, n0, e1, n1))):
        raise DemError(f"the DEM's extent cannot be reprojected to {utm.name}; check its CRS "
                       "and geotransform")
    res = min(math.hypot(e[1] - e[0], n[1] - n[0]), math.hypot(e[2] - e[0], n[2] - n[0]))
    if res <= 0:
        raise DemError("the DEM's cells have no extent on the ground")
    w, h = math.ceil((e1 - e0) / res), math.ceil((n1 - n0) / res)
    if w * h > MAX_REPROJECT_GROWTH * rows * cols + 10**6:
        raise DemError(f"reprojecting the DEM to {utm.name} would make {w} x {h} cells from "
                       f"{cols} x {rows}; check its CRS and geotransform")
    dst = Affine(res, 0.0, e0, 0.0, -res, n1)
    out, footprint = np.full((h, w), np.nan), np.full((h, w), np.nan)
    try:
        for src, dest in ((z, out), (np.ones_like(z), footprint)):
            reproject(src, dest, src_transform=transform, src_crs=crs, dst_transform=dst,
                      dst_crs=utm, resampling=Resampling.cubic, src_nodata=np.nan,
                      dst_nodata=np.nan)
    except (RasterioError, CPLE_BaseError) as err:
        raise DemError(f"GDAL cannot reproject the DEM to {utm.name}: {err}") from None
    return out, dst, utm, np.isnan(footprint)


def _check_raster(r: _Raster) -> None:
    t = r.transform
    if not all(math.isfinite(v) for v in tuple(t)[:6]):
        raise DemError("the geotransform is not finite")
    if t.b != 0 or t.d != 0:
        raise DemError("rotated or sheared rasters are not supported; warp it north-up first "
                       "(gdalwarp)")
    if t.a == 0 or t.e == 0:
        raise DemError("the geotransform has a zero cell size")
    rows, cols = r.z.shape
    if rows < MIN_SPLINE_CELLS or cols < MIN_SPLINE_CELLS:
        raise DemError(f"the DEM has {rows} x {cols} samples; the bicubic spline needs at "
                       f"least {MIN_SPLINE_CELLS} x {MIN_SPLINE_CELLS}")
    if np.isnan(r.z).all():
        raise DemError("the DEM holds no heights (every sample is nodata)")


def _grid_from(r: _Raster, declared: str | None, units: str) -> DemGrid:
    """The DEM in tfopt's frame and the scenario's units (see the module docstring)."""
    _check_raster(r)
    crs = _crs_of(r.crs, declared)
    m_per_height, height_unit, datum = _height_unit(crs, r, units)
    z = r.z * (m_per_height / M_PER_UNIT[units])
    transform, frame, scale, reason, outside = r.transform, None, 1.0, None, None
    if crs is not None:
        frame = _horizontal(crs)
        reason = _why_reproject(frame, transform, z.shape)
        if reason is None:
            scale = _unit_scale(frame, units)
        else:
            z, transform, frame, outside = _reproject_to_utm(z, transform, frame)
            scale = 1.0 / M_PER_UNIT[units]
    rows, cols = z.shape
    east = transform.c + (np.arange(cols) + 0.5) * transform.a
    north = transform.f + (np.arange(rows) + 0.5) * transform.e
    if transform.a < 0:
        east, z = east[::-1], z[:, ::-1]
        outside = None if outside is None else outside[:, ::-1]
    if transform.e < 0:
        north, z = north[::-1], z[::-1, :]
        outside = None if outside is None else outside[::-1, :]
    return DemGrid(np.ascontiguousarray(north * scale), np.ascontiguousarray(east * scale),
                   np.ascontiguousarray(z), None if frame is None else frame.to_wkt(), scale,
                   source_crs=None if crs is None else crs.to_wkt(), reprojected=reason,
                   outside=None if outside is None else np.ascontiguousarray(outside),
                   vertical_datum=datum, height_unit=height_unit)


def _smoothed(z: np.ndarray, sigma: float) -> np.ndarray:
    from scipy.ndimage import gaussian_filter

    bad = np.isnan(z)
    if not bad.any():
        return gaussian_filter(z, sigma, mode="nearest")
    # normalised convolution: gaps neither spread nor count; they stay gaps
    w = gaussian_filter((~bad).astype(float), sigma, mode="nearest")
    num = gaussian_filter(np.where(bad, 0.0, z), sigma, mode="nearest")
    out = np.full_like(z, np.nan)
    np.divide(num, w, out=out, where=~bad)
    return out


def read_source(path: Path, crs: str | None = None, units: str = "m"):
    """The file's own samples before any reprojection or smoothing: ``(z, transform,
    horizontal CRS or None)``, heights in the scenario's ``units`` (NaN for nodata), the
    affine transform of the file's grid, its horizontal CRS (pyproj; ``crs`` declares one
    for a file without it, as :func:`load`)."""
    p = Path(path)
    raster = _read_npz(p) if p.suffix.lower() == ".npz" else _read_raster(p)
    _check_raster(raster)
    c = _crs_of(raster.crs, crs)
    m_per_height, _, _ = _height_unit(c, raster, units)
    z = raster.z * (m_per_height / M_PER_UNIT[units])
    return z, raster.transform, None if c is None else _horizontal(c)


@functools.lru_cache(maxsize=8)
def _load(path: str, stamp: tuple[int, int], smoothing: float, crs: str | None,
          units: str) -> DemGrid:
    from pyproj.exceptions import ProjError

    p = Path(path)
    try:
        raster = _read_npz(p) if p.suffix.lower() == ".npz" else _read_raster(p)
        grid = _grid_from(raster, crs, units)
    except ProjError as err:  # a CRS PROJ reads but cannot transform with
        raise DemError(f"PROJ cannot use the DEM's CRS: {err}") from None
    if smoothing > 0:
        grid = replace(grid, z=_smoothed(grid.z, smoothing))
    return grid


def resolve_path(dem: str, base_dir: Path) -> Path:
    """A DEM path relative to the scenario file; ``mpl-sample:NAME`` is matplotlib's data."""
    if dem.startswith("mpl-sample:"):  # found without importing matplotlib (slow to load)
        import importlib.util

        package = Path(importlib.util.find_spec("matplotlib").submodule_search_locations[0])
        return package / "mpl-data" / "sample_data" / dem.split(":", 1)[1]
    p = Path(dem)
    return p if p.is_absolute() else (Path(base_dir) / p)


def load(path: str | Path, smoothing: float = 0.0, crs: str | None = None,
         units: str = "m") -> DemGrid:
    """Read a DEM (cached by path, modification time, size and options)."""
    if not str(path).strip():
        raise DemError("no file named: give the DEM file's path")
    p = Path(path).resolve()
    if p.is_dir():
        raise DemError(f"{p} is a directory, not a DEM file")
    if not p.is_file():
        raise DemError(f"file not found: {p}")
    st = p.stat()
    return _load(str(p), (st.st_mtime_ns, st.st_size), float(smoothing), crs, units)


# --------------------------------------------------------------------------- planning region

def _where(grid: DemGrid, x: float, y: float) -> str:
    text = f"x {x:.7g}, y {y:.7g}"
    if grid.georeferenced:
        lat, lon = grid.latlon(x, y)
        text += f" (lat {float(lat):.5f}, lon {float(lon):.5f})"
    return text


def _gap(grid: DemGrid, i: int, j: int) -> str:
    """What a NaN cell is: the file's nodata, or beyond the file after reprojection."""
    if grid.outside is not None and grid.outside[i, j]:
        return ("cells beyond the file's extent (in the empty corners tfopt's reprojection "
                "to UTM leaves)")
    return "nodata cells of the file"


def _support(grid: DemGrid, x, y):
    """Row and column of the lower-left of the 2 x 2 cells around points (x, y)."""
    i = np.clip(np.searchsorted(grid.north, x, side="right") - 1, 0, grid.north.size - 2)
    j = np.clip(np.searchsorted(grid.east, y, side="right") - 1, 0, grid.east.size - 2)
    return i, j


def _first_gap(valid: np.ndarray, i, j):
    """The first of the points with lower-left support cells (i, j) whose 2 x 2 cells hold a
    gap: ``(its index, a gap cell)``, or None."""
    corners = [(i + di, j + dj) for di in (0, 1) for dj in (0, 1)]
    bad = np.array([~valid[a, b] for a, b in corners])  # (4, points)
    hit = bad.any(axis=0)
    if not hit.any():
        return None
    k = int(np.argmax(hit))
    a, b = corners[int(np.argmax(bad[:, k]))]
    return k, (int(a[k]), int(b[k]))


def _route_cells(grid: DemGrid, valid: np.ndarray, route) -> tuple[int, int, int, int]:
    """The smallest cell rectangle holding the route's points and the straight lines from
    the first to each other; DemError naming the cause when a gap lies on them."""
    (name0, x0, y0), rest = route[0], route[1:]
    xs, ys = [np.array([x0])], [np.array([y0])]
    for name, x, y in route:
        if not grid.contains(x, y):
            n0, n1, e0, e1 = grid.bounds
            raise DemError(f"the {name} ({_where(grid, x, y)}) lies outside the DEM (x "
                           f"{n0:.7g}..{n1:.7g}, y {e0:.7g}..{e1:.7g})")
        hit = _first_gap(valid, *_support(grid, np.array([x]), np.array([y])))
        if hit is not None:
            raise DemError(f"the {name} ({_where(grid, x, y)}) lies on "
                           f"{_gap(grid, *hit[1])}")
    for name, x, y in rest:
        steps = max(2, math.ceil(2.0 * math.hypot(x - x0, y - y0) / grid.cell) + 1)
        s = np.linspace(0.0, 1.0, steps)
        lx, ly = x0 + s * (x - x0), y0 + s * (y - y0)
        hit = _first_gap(valid, *_support(grid, lx, ly))
        if hit is not None:
            k, cell = hit
            raise DemError(f"the straight line from the {name0} to the {name} crosses "
                           f"{_gap(grid, *cell)} near {_where(grid, lx[k], ly[k])}; move the "
                           f"{name0} or the {name}")
        xs.append(lx)
        ys.append(ly)
    i, j = _support(grid, np.concatenate(xs), np.concatenate(ys))
    return int(i.min()), int(i.max()) + 2, int(j.min()), int(j.max()) + 2


def _grow(valid: np.ndarray, rect, limit) -> tuple[int, int, int, int]:
    """``rect`` grown a row or column at a time on each side in turn (south, north, west,
    east), each side stopping at ``limit`` or before the first row or column with a gap."""
    i0, i1, j0, j1 = rect
    l0, l1, m0, m1 = limit
    grew = True
    while grew:
        grew = False
        if i0 > l0 and valid[i0 - 1, j0:j1].all():
            i0, grew = i0 - 1, True
        if i1 < l1 and valid[i1, j0:j1].all():
            i1, grew = i1 + 1, True
        if j0 > m0 and valid[i0:i1, j0 - 1].all():
            j0, grew = j0 - 1, True
        if j1 < m1 and valid[i0:i1, j1].all():
            j1, grew = j1 + 1, True
    return i0, i1, j0, j1


def planning_cells(grid: DemGrid, box, route=()) -> tuple[int, int, int, int]:
    """The planning rectangle of cells ``(i0, i1, j0, j1)`` (rows ``i0:i1``, columns
    ``j0:j1``) for the region ``box = (xmin, xmax, ymin, ymax)``.

    ``route`` is ``((name, x, y), ...)``, the start first. The rule: the smallest rectangle
    of cells holding the route's points and the straight lines from the first to each other
    must be all data (else DemError naming the point or line and what lies there); it is
    grown one row or column a side at a time, each side stopping at ``box`` (clipped to the
    DEM, plus two cells) or before the first row or column with a gap, so that it is the
    largest such rectangle with about equal room on each side. Without a route, all of
    ``box`` must be data.
    """
    limit = grid._index_box(*box)
    valid = ~np.isnan(grid.z)
    if not route:
        i0, i1, j0, j1 = limit
        if not valid[i0:i1, j0:j1].all():
            k = np.argwhere(~valid[i0:i1, j0:j1])[0]
            raise DemError(f"the planning region holds {_gap(grid, i0 + k[0], j0 + k[1])}")
        return limit
    need = _route_cells(grid, valid, route)
    i0, i1, j0, j1 = need
    gaps = np.argwhere(~valid[i0:i1, j0:j1])
    if gaps.size:
        kinds = {}
        for a, b in gaps:
            kinds.setdefault(_gap(grid, i0 + a, j0 + b), []).append((i0 + a, j0 + b))
        what, cells = max(kinds.items(), key=lambda kv: len(kv[1]))
        ci, cj = cells[0]
        names = " and the ".join(name for name, _, _ in route)
        raise DemError(f"the rectangle spanned by the {names}, which the terrain's spline "
                       f"needs whole, holds {len(cells)} {what} (one near "
                       f"{_where(grid, grid.north[ci], grid.east[cj])}); fill them "
                       "(gdal_fillnodata.py) or move the points")
    limit = (min(limit[0], i0), max(limit[1], i1), min(limit[2], j0), max(limit[3], j1))
    return _grow(valid, need, limit)


@functools.lru_cache(maxsize=32)
def planning_spline(grid: DemGrid, x0: float, x1: float, y0: float, y1: float, route=()):
    """``(dem arrays, domain box, height floor)`` for the kernels over the planning rectangle
    of :func:`planning_cells`."""
    part = grid.cells(*planning_cells(grid, (x0, x1, y0, y1), route))
    pieces = part.spline()
    n0, n1, e0, e1 = part.bounds
    return pieces, np.array([n0, n1, e0, e1]), float(part.z.min())
