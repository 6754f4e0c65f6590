"""Gridded terrain (DEM files) and the coordinates they define.

Contract (see the README):

* One sample per cell, at the cell centre. Formats: GeoTIFF (``.tif``/``.tiff``), Arc/Info ASCII
  grid (``.asc``) and SRTM (``.hgt``) through rasterio, and ``.npz`` with ``elevation, dx, dy,
  xmin, ymin`` (matplotlib's sample-DEM layout: ``xmin``/``ymin`` are the outer edges of the
  first column/row; ``xmax``/``ymax``, when present, give the direction of the columns/rows,
  otherwise columns run east and rows north; the file's x is east and its y north).
* A projected DEM: tfopt's ``x`` is the northing and ``y`` the easting of the DEM's own CRS;
  its linear unit must be the scenario's ``units``; heights are taken in that unit.
* A geographic DEM (degrees): reprojected (cubic) to the UTM zone of its centre, in metres
  (converted to feet when ``units = "ft"``); heights are taken in metres.
* No CRS (an ``.asc`` without ``.prj``, an ``.npz``) unless ``[terrain] crs`` gives one: the
  grid's own coordinates, heights as they are.
* ``smoothing = SIGMA`` (cells): ``scipy.ndimage.gaussian_filter(z, SIGMA, mode="nearest")``
  (where a grid has nodata cells, as a reprojected one has at its edges: the same filter as a
  normalised convolution that leaves nodata out).
* f and its derivatives: the bicubic interpolating spline through the samples
  (``RectBivariateSpline(north, east, z, kx=3, ky=3, s=0)``), over the planning region: the box
  around start and target grown by ``margin`` (default half their distance, at least 10 cells),
  clipped to the DEM. Nodata inside that region is an error; paths leaving it fail.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

FT_PER_M = 1.0 / 0.3048
RASTER_SUFFIXES = {".tif", ".tiff", ".asc", ".hgt"}
MIN_MARGIN_CELLS = 10


class DemError(ValueError):
    """A DEM that cannot be used; the message says why (the caller names the key)."""


@dataclass(frozen=True, eq=False)
class DemGrid:
    """Heights on a regular grid of cell centres, in the scenario's frame and units.

    ``z[i, j]`` is the height at northing ``north[i]`` and easting ``east[j]`` (both
    ascending); NaN marks nodata. ``crs`` is the local frame's CRS (WKT) or None; ``scale``
    converts that CRS's linear unit to scenario units.
    """

    north: np.ndarray
    east: np.ndarray
    z: np.ndarray
    crs: str | None
    scale: float = 1.0
    geographic_source: bool = False

    @property
    def cell(self) -> float:
        return float(min(np.diff(self.north[:2])[0], np.diff(self.east[:2])[0]))

    @property
    def bounds(self) -> tuple[float, float, float, float]:
        return (float(self.north[0]), float(self.north[-1]), float(self.east[0]),
                float(self.east[-1]))

    def contains(self, x, y) -> bool:
        n0, n1, e0, e1 = self.bounds
        return n0 <= x <= n1 and e0 <= y <= e1

    @functools.cached_property
    def _to_lonlat(self):
        from pyproj import CRS, Transformer

        return Transformer.from_crs(CRS.from_wkt(self.crs), "EPSG:4326", always_xy=True)

    @functools.cached_property
    def _from_lonlat(self):
        from pyproj import CRS, Transformer

        return Transformer.from_crs("EPSG:4326", CRS.from_wkt(self.crs), always_xy=True)

    @property
    def georeferenced(self) -> bool:
        return self.crs is not None

    def latlon(self, x, y):
        """(lat, lon) in degrees (WGS 84) of frame points (x north, y east)."""
        lon, lat = self._to_lonlat.transform(np.asarray(y) / self.scale,
                                             np.asarray(x) / self.scale)
        return lat, lon

    def xy(self, lat, lon):
        """Frame (x north, y east) of WGS 84 (lat, lon) in degrees."""
        e, n = self._from_lonlat.transform(lon, lat)
        return np.asarray(n) * self.scale, np.asarray(e) * self.scale

    def crop(self, x0, x1, y0, y1) -> DemGrid:
        """The part of the grid covering [x0, x1] x [y0, y1] (plus one cell)."""
        i0 = max(int(np.searchsorted(self.north, x0)) - 2, 0)
        i1 = min(int(np.searchsorted(self.north, x1)) + 2, self.north.size)
        j0 = max(int(np.searchsorted(self.east, y0)) - 2, 0)
        j1 = min(int(np.searchsorted(self.east, y1)) + 2, self.east.size)
        return DemGrid(self.north[i0:i1], self.east[j0:j1], self.z[i0:i1, j0:j1], self.crs,
                       self.scale, self.geographic_source)

    def spline(self):
        """The bicubic interpolating spline (see the module docstring) in the kernels' form:
        ``(bx, by, c)`` of :func:`tfopt.physics.spline.piecewise_from_spline`."""
        from scipy.interpolate import RectBivariateSpline

        from tfopt.physics.spline import piecewise_from_spline

        if self.north.size < 4 or self.east.size < 4:
            raise DemError("the planning region covers fewer than 4 x 4 DEM cells")
        spl = RectBivariateSpline(self.north, self.east, self.z, kx=3, ky=3, s=0)
        return piecewise_from_spline(spl)


def _unit_scale(crs, units: str) -> float:
    """Scenario units per linear unit of a projected CRS; DemError if they disagree."""
    unit = (crs.axis_info[0].unit_name if crs.axis_info else "").lower()
    if units == "m" and unit in ("metre", "meter"):
        return 1.0
    if units == "ft" and "foot" in unit:
        return 1.0 if unit == "foot" else 1200.0 / 3937.0 * FT_PER_M
    raise DemError(f"the DEM's CRS is in {unit or 'unknown units'} but the scenario's units "
                   f"are {units!r}; set units to match the DEM")


def _utm_for(lon, lat):
    from pyproj import CRS

    zone = int((lon + 180.0) // 6.0) + 1
    return CRS.from_dict({"proj": "utm", "zone": zone, "south": lat < 0, "datum": "WGS84"})


def _read_npz(path: Path):
    from affine import Affine  # rasterio's transform type, without importing rasterio

    try:
        d = np.load(path)
        z = np.asarray(d["elevation"], dtype=float)
        dx, dy = float(d["dx"]), float(d["dy"])
        xmin, ymin = float(d["xmin"]), float(d["ymin"])
    except KeyError as err:
        raise DemError(f"the .npz lacks the array {err.args[0]!r} (needs elevation, dx, dy, "
                       "xmin, ymin)") from None
    except (OSError, ValueError) as err:
        raise DemError(f"cannot read the .npz: {err}") from None
    sx = -1.0 if "xmax" in d.files and float(d["xmax"]) < xmin else 1.0
    sy = -1.0 if "ymax" in d.files and float(d["ymax"]) < ymin else 1.0
    if z.ndim != 2 or dx <= 0 or dy <= 0:
        raise DemError("elevation must be 2-D and dx, dy positive")
    transform = Affine(sx * dx, 0.0, xmin, 0.0, sy * dy, ymin)
    return z, transform, None


def _read_raster(path: Path):
    import rasterio

    try:
        with rasterio.open(path) as src:
            band = src.read(1, masked=True)
            transform, crs = src.transform, src.crs
    except rasterio.errors.RasterioIOError as err:
        raise DemError(f"cannot read the DEM: {err}") from None
    z = np.ma.filled(band.astype(float), np.nan)
    return z, transform, crs


def _grid_from(z, transform, crs, units):
    if transform.b != 0 or transform.d != 0:
        raise DemError("rotated rasters are not supported")
    scale = 1.0
    geographic = False
    if crs is not None:
        from pyproj import CRS

        crs = CRS.from_user_input(crs)
        if crs.is_geographic:
            z, transform, crs = _reproject_to_utm(z, transform, crs)
            geographic = True
            scale = FT_PER_M if units == "ft" else 1.0
            z = z * scale
        else:
            scale = _unit_scale(crs, units)
    rows, cols = z.shape
    east = transform.c + (np.arange(cols) + 0.5) * transform.a
    north = transform.f + (np.arange(rows) + 0.5) * transform.e
    if transform.a < 0:
        east, z = east[::-1], z[:, ::-1]
    if transform.e < 0:
        north, z = north[::-1], z[::-1, :]
    return DemGrid(np.ascontiguousarray(north * scale), np.ascontiguousarray(east * scale),
                   np.ascontiguousarray(z), None if crs is None else crs.to_wkt(), scale,
                   geographic)


def _reproject_to_utm(z, transform, crs):
    from rasterio.warp import Resampling, reproject

    rows, cols = z.shape
    lon_c, lat_c, _ = transform @ (cols / 2.0, rows / 2.0, 1.0)
    utm = _utm_for(lon_c, lat_c)
    left, top, _ = transform @ (0, 0, 1.0)
    right, bottom, _ = transform @ (cols, rows, 1.0)
    bounds = (min(left, right), min(top, bottom), max(left, right), max(top, bottom))
    # square cells of the source's finer ground spacing
    res_m = min(abs(transform.a) * 111_320.0 * math.cos(math.radians(lat_c)),
                abs(transform.e) * 110_574.0)
    from affine import Affine
    from pyproj import Transformer

    e0, n0, e1, n1 = Transformer.from_crs(crs, utm, always_xy=True).transform_bounds(
        *bounds, densify_pts=21)
    w = int(math.ceil((e1 - e0) / res_m))
    h = int(math.ceil((n1 - n0) / res_m))
    dst_transform = Affine(res_m, 0.0, e0, 0.0, -res_m, n1)
    out = np.full((h, w), np.nan)
    reproject(z, out, src_transform=transform, src_crs=crs, dst_transform=dst_transform,
              dst_crs=utm, resampling=Resampling.cubic, src_nodata=np.nan, dst_nodata=np.nan)
    return out, dst_transform, utm


def read_source(path: Path):
    """The file's own samples (NaN for nodata), affine transform and CRS (None without one),
    before any reprojection, smoothing or unit conversion."""
    suffix = path.suffix.lower()
    if suffix == ".npz":
        return _read_npz(path)
    if suffix in RASTER_SUFFIXES:
        return _read_raster(path)
    raise DemError(f"unsupported DEM format {suffix!r}; use .tif, .asc, .hgt or .npz")


@functools.lru_cache(maxsize=8)
def _load(path: str, mtime: float, smoothing: float, crs: str | None, units: str) -> DemGrid:
    z, transform, file_crs = read_source(Path(path))
    grid = _grid_from(z, transform, crs if crs is not None else file_crs, units)
    if smoothing > 0:
        from scipy.ndimage import gaussian_filter

        z = grid.z
        bad = np.isnan(z)
        if not bad.any():
            zs = gaussian_filter(z, smoothing, mode="nearest")
        else:
            # normalised convolution: nodata neither spreads nor counts; it stays nodata
            w = gaussian_filter((~bad).astype(float), smoothing, mode="nearest")
            num = gaussian_filter(np.where(bad, 0.0, z), smoothing, mode="nearest")
            zs = np.full_like(z, np.nan)
            np.divide(num, w, out=zs, where=~bad)
        grid = DemGrid(grid.north, grid.east, zs, grid.crs, grid.scale, grid.geographic_source)
    return grid


def resolve_path(dem: str, base_dir: Path) -> Path:
    """A DEM path relative to the scenario file; ``mpl-sample:NAME`` is matplotlib's data."""
    if dem.startswith("mpl-sample:"):  # found without importing matplotlib (slow to load)
        import importlib.util

        package = Path(importlib.util.find_spec("matplotlib").submodule_search_locations[0])
        return package / "mpl-data" / "sample_data" / dem.split(":", 1)[1]
    p = Path(dem)
    return p if p.is_absolute() else (base_dir / p)


def load(path: str | Path, smoothing: float = 0.0, crs: str | None = None,
         units: str = "m") -> DemGrid:
    """Read a DEM (cached by path, modification time and options)."""
    p = Path(path).resolve()
    if not p.is_file():
        raise DemError(f"file not found: {p}")
    return _load(str(p), p.stat().st_mtime, float(smoothing), crs, units)


@functools.lru_cache(maxsize=32)
def planning_spline(grid: DemGrid, x0: float, x1: float, y0: float, y1: float):
    """Crop, check for nodata, fit: ``(dem arrays, box, height floor)`` for the kernels."""
    part = grid.crop(x0, x1, y0, y1)
    bad = int(np.isnan(part.z).sum())
    if bad:
        raise DemError(f"{bad} nodata cells lie in the planning region; fill them or move the "
                       "start, target or margin")
    pieces = part.spline()
    n0, n1, e0, e1 = part.bounds
    return pieces, np.array([n0, n1, e0, e1]), float(part.z.min())
