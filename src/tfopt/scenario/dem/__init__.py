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

The package, by job: :mod:`~tfopt.scenario.dem.formats` (reading the files),
:mod:`~tfopt.scenario.dem.crs` (CRS, units, reprojection), :mod:`~tfopt.scenario.dem.reading`
(a file as a :class:`DemGrid`, cached), :mod:`~tfopt.scenario.dem.region` (the planning
region); :mod:`~tfopt.scenario.dem.grid` holds the grid type and the shared constants.
"""

from __future__ import annotations

from tfopt.scenario.dem.grid import (
    BAND_UNITS_M,
    FOOT_RTOL,
    FT_PER_M,
    GROUND_SCALE_TOL,
    M_PER_UNIT,
    M_PER_US_FOOT,
    MAX_REPROJECT_GROWTH,
    MIN_MARGIN_CELLS,
    MIN_SPLINE_CELLS,
    NPZ_KEYS,
    SCALE_SAMPLES,
    SRTM_DATUM,
    SRTM_NAME,
    SRTM_SIDES,
    DemError,
    DemGrid,
)
from tfopt.scenario.dem.reading import (
    load,
    read_source,
    resolve_path,
)
from tfopt.scenario.dem.region import (
    planning_cells,
    planning_spline,
)

__all__ = [
    "BAND_UNITS_M", "DemError", "DemGrid", "FOOT_RTOL", "FT_PER_M", "GROUND_SCALE_TOL",
    "MAX_REPROJECT_GROWTH", "MIN_MARGIN_CELLS", "MIN_SPLINE_CELLS", "M_PER_UNIT",
    "M_PER_US_FOOT", "NPZ_KEYS", "SCALE_SAMPLES", "SRTM_DATUM", "SRTM_NAME", "SRTM_SIDES",
    "load", "planning_cells", "planning_spline", "read_source", "resolve_path",
]
