"""The DEM's CRS and units: the declared and the file's CRS, the height unit, whether a
projected CRS is ground distance, and the reprojection to UTM."""

from __future__ import annotations

import math

import numpy as np

from tfopt.scenario.dem.formats import _Raster
from tfopt.scenario.dem.grid import (
    BAND_UNITS_M,
    FOOT_RTOL,
    GROUND_SCALE_TOL,
    M_PER_UNIT,
    MAX_REPROJECT_GROWTH,
    SCALE_SAMPLES,
    SRTM_DATUM,
    DemError,
)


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
