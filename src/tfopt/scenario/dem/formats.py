"""Reading DEM files: band 1 of a raster GDAL reads, or an ``.npz``, as a :class:`_Raster`
(heights with scale and offset applied, NaN for no data, the geotransform, the CRS, the band's
unit)."""

from __future__ import annotations

import math
import warnings
from pathlib import Path
from typing import NamedTuple

import numpy as np

from tfopt.scenario.dem.grid import NPZ_KEYS, SRTM_NAME, SRTM_SIDES, DemError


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
    z = np.array(np.ma.getdata(values), dtype=np.float64)  # the one full-size copy
    with np.errstate(over="ignore", invalid="ignore"):
        if scale != 1.0:
            z *= scale
        if offset != 0.0:
            z += offset
    z[np.ma.getmaskarray(values) | ~np.isfinite(z)] = np.nan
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
