"""The gridded terrain type (:class:`DemGrid`), its error, and the constants the DEM
modules share."""

from __future__ import annotations

import functools
import re
from dataclasses import dataclass, replace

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
