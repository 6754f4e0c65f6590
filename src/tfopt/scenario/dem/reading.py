"""A DEM file as a :class:`DemGrid` in tfopt's frame and the scenario's units: checks,
frame, smoothing, and the cache of loaded files."""

from __future__ import annotations

import functools
import math
import os
import stat
from dataclasses import replace
from pathlib import Path

import numpy as np

from tfopt.scenario.dem.crs import (
    _crs_of,
    _height_unit,
    _horizontal,
    _reproject_to_utm,
    _unit_scale,
    _why_reproject,
)
from tfopt.scenario.dem.formats import _Raster, _read_npz, _read_raster
from tfopt.scenario.dem.grid import M_PER_UNIT, MIN_SPLINE_CELLS, DemError, DemGrid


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
    factor = m_per_height / M_PER_UNIT[units]
    z = r.z if factor == 1.0 else r.z * factor  # r.z is the reader's own array: no copy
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
    del raster  # the file's heights, converted into grid.z: not held while smoothing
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
    p = _resolved(str(path), os.getcwd())
    try:
        st = os.stat(p)  # one system call: a planning problem loads its DEM several times
    except (FileNotFoundError, NotADirectoryError):
        raise DemError(f"file not found: {p}") from None
    except OSError as err:
        raise DemError(f"cannot read {p}: {err.strerror}") from None
    if stat.S_ISDIR(st.st_mode):
        raise DemError(f"{p} is a directory, not a DEM file")
    if not stat.S_ISREG(st.st_mode):
        raise DemError(f"file not found: {p}")
    return _load(p, (st.st_mtime_ns, st.st_size), float(smoothing), crs, units)


@functools.lru_cache(maxsize=64)
def _resolved(path: str, cwd: str) -> str:
    """``path`` made absolute, symbolic links resolved (relative to ``cwd``, part of the
    cache's key)."""
    return str(Path(cwd, path).resolve())
