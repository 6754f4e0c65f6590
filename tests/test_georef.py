"""DEM georeferencing: CRS precedence, ground distance, vertical units, formats, meridian
convergence and the planning rectangle, checked against pyproj and closed forms.

The rasters are made here from matplotlib's Jacksboro sample (USGS 3-arc-second DEM, taken as
WGS 84 geographic, as matplotlib's sample-data notes give it) with rasterio, the way a GIS
analyst would make them.
"""

import math
import tempfile
import warnings
from pathlib import Path

import numpy as np
import pytest
import rasterio
import rasterio.shutil
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from pyproj import CRS, Geod, Proj, Transformer
from rasterio._err import CPLE_BaseError  # GDAL's errors as rasterio raises them
from rasterio.transform import Affine, array_bounds
from rasterio.warp import Resampling, calculate_default_transform, reproject
from scipy.interpolate import RegularGridInterpolator

import tfopt
from tfopt.core.layout import STATUS_OUTSIDE
from tfopt.problem import ShootingProblem
from tfopt.scenario import dem, model

M_PER_US_FT = 1200.0 / 3937.0  # US survey foot (EPSG unit 9003)
# two points of the Jacksboro area and the example's start
A_LATLON, B_LATLON = (36.52, -84.35), (36.70, -84.12)
# heights of one DEM resampled to another CRS (cubic, twice) agree to a few metres on this
# terrain (slopes up to ~30% over 75-100 m cells)
RESAMPLED_HEIGHT_M = 8.0
# tfopt's frame distance vs the geodesic: the UTM scale factor there, 1.00032 (pyproj)
UTM_SCALE_RTOL = 1e-4
CONVERGENCE_TOL_DEG = 1e-5


def sample():
    """The Jacksboro heights (row 0 north) and their geotransform in degrees."""
    d = np.load(dem.resolve_path("mpl-sample:jacksboro_fault_dem.npz", "."))
    z = np.asarray(d["elevation"], dtype=np.float32)
    t = Affine(float(d["dx"]), 0.0, float(d["xmin"]), 0.0, -float(d["dy"]), float(d["ymin"]))
    return z, t


def write(path, z, transform, crs, **profile):
    with rasterio.open(path, "w", driver=profile.pop("driver", "GTiff"), height=z.shape[0],
                       width=z.shape[1], count=1, dtype=z.dtype, transform=transform, crs=crs,
                       **profile) as dst:
        dst.write(z, 1)
    return path


def warped(crs):
    """The sample reprojected (cubic) to ``crs`` by rasterio, as the analyst made them."""
    z, t = sample()
    bounds = array_bounds(z.shape[0], z.shape[1], t)
    with warnings.catch_warnings():  # rasterio 1.4 itself uses affine's deprecated `*`
        warnings.simplefilter("ignore", PendingDeprecationWarning)
        tr, w, h = calculate_default_transform("EPSG:4326", crs, z.shape[1], z.shape[0],
                                               *bounds)
    out = np.full((h, w), np.nan, np.float32)
    reproject(z, out, src_transform=t, src_crs="EPSG:4326", dst_transform=tr, dst_crs=crs,
              resampling=Resampling.cubic, dst_nodata=np.nan)
    return out, tr


@pytest.fixture(scope="module")
def rasters(tmp_path_factory):
    d = tmp_path_factory.mktemp("jacksboro")
    z, t = sample()
    write(d / "geo.tif", z, t, "EPSG:4326")
    for name, crs in (("utm", "EPSG:32616"), ("merc", "EPSG:3857")):
        out, tr = warped(crs)
        write(d / f"{name}.tif", out, tr, crs, nodata=np.nan)
    return d


def height_at(grid, lat, lon):
    x, y = grid.xy(lat, lon)
    return float(RegularGridInterpolator((grid.north, grid.east), grid.z)((x, y)))


def frame_distance(grid, p, q):
    x, y = grid.xy([p[0], q[0]], [p[1], q[1]])
    return math.hypot(x[1] - x[0], y[1] - y[0])


def geodesic(p, q):
    return Geod(ellps="WGS84").inv(p[1], p[0], q[1], q[0])[2]


# --------------------------------------------------------------------------- 1. CRS precedence

@pytest.mark.parametrize("declared", ["EPSG:3857", "EPSG:4326", "EPSG:32617"])
def test_a_declared_crs_contradicting_the_file_is_refused_naming_both(rasters, declared):
    with pytest.raises(dem.DemError) as err:
        dem.load(rasters / "utm.tif", crs=declared)
    assert err.value.key == "terrain.crs"
    assert declared in str(err.value) and "EPSG:32616" in str(err.value)


def test_an_unknown_crs_code_is_refused_naming_it(rasters):
    z = np.zeros((8, 8), np.float32)
    path = write(rasters / "bare.tif", z, Affine(30, 0, 0, 0, -30, 240), None)
    for declared in ("EPSG:99999", "not a crs"):
        with pytest.raises(dem.DemError, match=declared) as err:
            dem.load(path, crs=declared)
        assert err.value.key == "terrain.crs"


def test_the_files_own_crs_wins_and_an_agreeing_declaration_changes_nothing(rasters, tmp_path):
    own = dem.load(rasters / "utm.tif")
    same = dem.load(rasters / "utm.tif", crs="EPSG:32616")
    np.testing.assert_array_equal(own.north, same.north)
    np.testing.assert_array_equal(own.z, same.z)
    # an .asc's CRS comes from its .prj (ESRI WKT): the same CRS by another name agrees
    z, t = warped("EPSG:32616")
    asc = write(tmp_path / "u.asc", np.nan_to_num(z, nan=-9999.0), t, "EPSG:32616",
                driver="AAIGrid", nodata=-9999.0)
    assert "PROJCS" in asc.with_suffix(".prj").read_text()
    a = dem.load(asc, crs="EPSG:32616")
    assert CRS.from_wkt(a.crs).to_epsg() == 32616
    with pytest.raises(dem.DemError, match="EPSG:32617"):
        dem.load(asc, crs="EPSG:32617")


def test_crs_declares_one_for_a_file_without(tmp_path):
    z, t = sample()
    path = write(tmp_path / "bare.tif", z, t, None)
    assert not dem.load(path).georeferenced
    declared = dem.load(path, crs="EPSG:4326")
    geo = dem.load(write(tmp_path / "geo.tif", z, t, "EPSG:4326"))
    np.testing.assert_array_equal(declared.z, geo.z)
    np.testing.assert_array_equal(declared.east, geo.east)


def jacksboro_toml(dem_path, crs=None, start=(36.555, -84.300), target=(36.600, -84.255),
                   extra=""):
    crs_line = f'crs = "{crs}"' if crs else ""
    return f"""
units = "m"
[vehicle]
speed = 60.0
[cost]
K = 0.005
[start]
lat = {start[0]}
lon = {start[1]}
[target]
lat = {target[0]}
lon = {target[1]}
[terrain]
dem = "{dem_path}"
{crs_line}
{extra}
"""


def test_a_crs_contradiction_exits_2_on_terrain_crs_and_writes_nothing(rasters, tmp_path):
    from click.testing import CliRunner

    from tfopt.cli import main

    (tmp_path / "s.toml").write_text(jacksboro_toml(rasters / "utm.tif", crs="EPSG:3857"))
    before = sorted(tmp_path.iterdir())
    res = CliRunner().invoke(main, ["solve", str(tmp_path / "s.toml"), "-o",
                                    str(tmp_path / "r.json")], catch_exceptions=False)
    assert res.exit_code == 2
    assert "terrain.crs" in res.stderr and "EPSG:3857" in res.stderr
    assert "EPSG:32616" in res.stderr
    assert sorted(tmp_path.iterdir()) == before


# --------------------------------------------------------------------------- 2. ground distance

def test_web_mercator_is_reprojected_to_utm_ground_metres(rasters):
    merc, utm = dem.load(rasters / "merc.tif"), dem.load(rasters / "utm.tif")
    assert merc.reprojected and "EPSG:3857" in merc.reprojected and utm.reprojected is None
    assert CRS.from_wkt(merc.crs).to_epsg() == 32616
    # Web Mercator's own distances are 1/cos(lat) too long (spherical closed form)...
    to_merc = Transformer.from_crs("EPSG:4326", "EPSG:3857", always_xy=True)
    (e0, e1), (n0, n1) = to_merc.transform([A_LATLON[1], B_LATLON[1]],
                                           [A_LATLON[0], B_LATLON[0]])
    lat_mid = math.radians(0.5 * (A_LATLON[0] + B_LATLON[0]))
    assert math.hypot(e1 - e0, n1 - n0) * math.cos(lat_mid) == pytest.approx(
        geodesic(A_LATLON, B_LATLON), rel=5e-3)
    # ...tfopt's frame is UTM: the geodesic times UTM's scale factor, as on the UTM file
    k = Proj("EPSG:32616").get_factors(-84.235, 36.61).meridional_scale
    d = frame_distance(merc, A_LATLON, B_LATLON)
    assert d == pytest.approx(geodesic(A_LATLON, B_LATLON) * k, rel=UTM_SCALE_RTOL)
    assert d == pytest.approx(frame_distance(utm, A_LATLON, B_LATLON), rel=1e-9)
    for p in (A_LATLON, B_LATLON):
        assert abs(height_at(merc, *p) - height_at(utm, *p)) < RESAMPLED_HEIGHT_M


def tmerc(k0, lon0=-84.25):
    return CRS.from_proj4(f"+proj=tmerc +lat_0=0 +lon_0={lon0} +k_0={k0} +x_0=500000 "
                          "+datum=WGS84 +units=m +no_defs")


@pytest.mark.parametrize(("crs", "used_as_is"), [
    (tmerc(1.0), True),
    (tmerc(1.0 - 0.5 * dem.GROUND_SCALE_TOL), True),  # a constant scale inside the tolerance
    (tmerc(1.0 - 2.0 * dem.GROUND_SCALE_TOL), False),  # and outside it
    (tmerc(1.0, lon0=-80.0), False),  # 3.7-4.4 deg off its meridian: k 1.0013-1.0019
])
def test_a_projected_crs_is_used_as_is_only_where_it_is_ground_distance(tmp_path, crs,
                                                                        used_as_is):
    out, tr = warped(crs)
    grid = dem.load(write(tmp_path / "t.tif", out, tr, crs, nodata=np.nan))
    # the scale factors PROJ gives at the DEM's corners and centre (hand check of the rule)
    z, t = sample()
    lon = [t.c, t.c + z.shape[1] * t.a, t.c + 0.5 * z.shape[1] * t.a]
    lat = [t.f, t.f + z.shape[0] * t.e, t.f + 0.5 * z.shape[0] * t.e]
    f = Proj(crs).get_factors(*np.meshgrid(lon, lat))
    off = np.abs(np.concatenate([f.meridional_scale.ravel(), f.parallel_scale.ravel()]) - 1)
    assert (off.max() <= dem.GROUND_SCALE_TOL) == used_as_is
    assert (grid.reprojected is None) == used_as_is
    if not used_as_is:
        assert CRS.from_wkt(grid.crs).to_epsg() == 32616
    k = Proj(CRS.from_wkt(grid.crs)).get_factors(-84.235, 36.61).meridional_scale
    assert frame_distance(grid, A_LATLON, B_LATLON) == pytest.approx(
        geodesic(A_LATLON, B_LATLON) * k, rel=UTM_SCALE_RTOL)


# --------------------------------------------------------------------------- 3. vertical units

def utm_heights():
    z, t = warped("EPSG:32616")
    keep = np.isfinite(z)
    return z, t, keep


@pytest.mark.parametrize(("crs", "units", "m_per_file_unit", "datum"), [
    ("EPSG:32616+6360", "m", M_PER_US_FT, "North American Vertical Datum 1988"),  # ftUS heights
    ("EPSG:2274+5703", "ft", 1.0, "North American Vertical Datum 1988"),  # metre heights
])
def test_compound_crs_heights_are_converted(tmp_path, crs, units, m_per_file_unit, datum):
    horizontal = crs.split("+")[0]
    z, t = warped(horizontal)
    keep = np.isfinite(z)
    path = write(tmp_path / "c.tif", (z / m_per_file_unit).astype(np.float64), t,
                 rasterio.crs.CRS.from_user_input(crs), nodata=np.nan)
    grid = dem.load(path, units=units)
    assert grid.vertical_datum == datum
    np.testing.assert_allclose(grid.z[::-1][keep], z[keep] / dem.M_PER_UNIT[units], rtol=1e-6)
    assert CRS.from_wkt(grid.crs).to_epsg() == int(horizontal[5:])  # the frame: horizontal


@pytest.mark.parametrize("offset", [0.0, 200.0])
def test_gdal_scale_and_offset_give_the_heights(tmp_path, offset):
    z, t, keep = utm_heights()
    dm = np.where(keep, np.round((z - offset) * 10.0), -32768).astype(np.int16)
    path = tmp_path / "dm.tif"
    with rasterio.open(path, "w", driver="GTiff", height=dm.shape[0], width=dm.shape[1],
                       count=1, dtype="int16", transform=t, crs="EPSG:32616",
                       nodata=-32768) as dst:
        dst.write(dm, 1)
        dst.scales, dst.offsets = (0.1,), (offset,)
    grid = dem.load(path)
    expected = dm * 0.1 + offset  # GDAL: value = raw * scale + offset
    np.testing.assert_allclose(grid.z[::-1][keep], expected[keep], rtol=1e-12)
    assert np.isnan(grid.z[::-1][~keep]).all()
    assert np.abs(grid.z[::-1][keep] - z[keep]).max() <= 0.05 + 1e-3  # decimetre rounding


def test_band_unit_converts_and_must_agree_with_the_vertical_crs(tmp_path):
    z, t, keep = utm_heights()

    def tif(name, crs, unit):
        path = write(tmp_path / name, z / 0.3048, t, crs, nodata=np.nan)
        with rasterio.open(path, "r+") as dst:
            dst.units = (unit,)
        return path

    grid = dem.load(tif("ft.tif", "EPSG:32616", "ft"))
    np.testing.assert_allclose(grid.z[::-1][keep], z[keep], rtol=1e-6)
    with pytest.raises(dem.DemError, match="US survey foot.*but also m"):
        dem.load(tif("clash.tif", rasterio.crs.CRS.from_user_input("EPSG:32616+6360"), "m"))
    with pytest.raises(dem.DemError, match="furlong"):
        dem.load(tif("odd.tif", "EPSG:32616", "furlong"))


def test_unknown_vertical_unit_assumptions(tmp_path):
    """Projected: the CRS's linear unit (here US survey feet, EPSG:2274); geographic:
    metres; SRTM: metres above EGM96."""
    z, t, keep = utm_heights()
    out, tr = warped("EPSG:2274")
    grid = dem.load(write(tmp_path / "sp.tif", out, tr, "EPSG:2274", nodata=np.nan),
                    units="ft")
    ok = np.isfinite(out)
    np.testing.assert_allclose(grid.z[::-1][ok], out[ok] * M_PER_US_FT / 0.3048, rtol=1e-6)
    assert "assumed" in grid.height_unit and grid.vertical_datum is None
    zg, tg = sample()
    path = write(tmp_path / "g.tif", zg, tg, "EPSG:4326")
    geo_m, geo_ft = dem.load(path), dem.load(path, units="ft")
    assert "assumed for a geographic" in geo_m.height_unit
    np.testing.assert_allclose(geo_ft.z, geo_m.z / 0.3048, rtol=1e-12)
    sample_at = RegularGridInterpolator((np.arange(zg.shape[0]), np.arange(zg.shape[1])), zg)
    for lat, lon in (A_LATLON, B_LATLON):
        row, col = (lat - tg.f) / tg.e - 0.5, (lon - tg.c) / tg.a - 0.5
        assert abs(height_at(geo_m, lat, lon) - float(sample_at((row, col)))) < \
            RESAMPLED_HEIGHT_M
    n = 1201
    (tmp_path / "N36W085.hgt").write_bytes(np.full((n, n), 300, ">i2").tobytes())
    srtm = dem.load(tmp_path / "N36W085.hgt")
    assert srtm.vertical_datum == dem.SRTM_DATUM
    assert np.nanmedian(srtm.z) == pytest.approx(300.0)


# --------------------------------------------------------------------------- 4. formats

def test_a_vrt_reads_like_its_source(rasters, tmp_path):
    with rasterio.open(rasters / "utm.tif") as src:
        t, (h, w) = src.transform, src.shape
    (tmp_path / "u.vrt").write_text(
        f'<VRTDataset rasterXSize="{w}" rasterYSize="{h}"><SRS>EPSG:32616</SRS>'
        f"<GeoTransform>{t.c!r}, {t.a!r}, 0, {t.f!r}, 0, {t.e!r}</GeoTransform>"
        '<VRTRasterBand dataType="Float32" band="1"><NoDataValue>nan</NoDataValue>'
        f"<SimpleSource><SourceFilename>{rasters / 'utm.tif'}</SourceFilename>"
        "<SourceBand>1</SourceBand></SimpleSource></VRTRasterBand></VRTDataset>")
    a, b = dem.load(tmp_path / "u.vrt"), dem.load(rasters / "utm.tif")
    np.testing.assert_array_equal(a.north, b.north)
    np.testing.assert_array_equal(a.z, b.z)


def test_hgt_naming_and_size_are_explained(tmp_path):
    tile = np.zeros((1201, 1201), ">i2").tobytes()
    (tmp_path / "tile.hgt").write_bytes(tile)
    with pytest.raises(dem.DemError, match=r"like N36W085\.hgt.*south-west corner"):
        dem.load(tmp_path / "tile.hgt")
    (tmp_path / "N36W085.hgt").write_bytes(tile[:1000])
    with pytest.raises(dem.DemError, match="1201 x 1201.*has 1000 bytes"):
        dem.load(tmp_path / "N36W085.hgt")


@pytest.mark.parametrize("keep", [100, 2000, 0.5])
def test_a_truncated_geotiff_gives_gdals_reason(rasters, tmp_path, keep):
    data = (rasters / "utm.tif").read_bytes()
    path = tmp_path / "cut.tif"
    path.write_bytes(data[:int(keep * len(data)) if keep < 1 else keep])
    innermost = None
    try:  # GDAL's own reason, from rasterio directly: the end of its exception chain
        with rasterio.open(path) as src:
            src.read(1)
    except Exception as err:  # any of GDAL's errors
        e = err
        while e is not None:
            innermost = str(e)
            e = e.__cause__ or e.__context__
    assert innermost
    with pytest.raises(dem.DemError) as err:
        dem.load(path)
    assert innermost in str(err.value)


def test_empty_dem_path_and_directories(tmp_path):
    with pytest.raises(dem.DemError, match="is a directory"):
        dem.load(tmp_path)
    with pytest.raises(dem.DemError, match="no file named"):
        dem.load("")
    (tmp_path / "s.toml").write_text(jacksboro_toml(""))
    with pytest.raises(tfopt.ScenarioError) as err:
        tfopt.load_scenario(tmp_path / "s.toml")
    assert "terrain.dem: is empty" in str(err.value)
    assert "not found" not in str(err.value) and "directory" not in str(err.value)


FLAT = {"units": "m", "vehicle": {"speed": 50}, "cost": {"K": 0},
        "start": {"x": 0, "y": 0}, "target": {"x": 1000, "y": 0}}


@pytest.mark.parametrize(("change", "key"), [
    ({"cost": {"K": "0.005"}}, "cost.K"),
    ({"vehicle": {"speed": "50"}}, "vehicle.speed"),
    ({"start": {"x": "0", "y": 0}}, "start.x"),
    ({"solver": {"seed": 1.5}}, "solver.seed"),
    ({"solver": {"seed": True}}, "solver.seed"),
    ({"cost": {"K": True}}, "cost.K"),
])
def test_scenario_numbers_are_strict(change, key):
    tfopt.scenario_from_dict(FLAT)  # ints are numbers
    with pytest.raises(tfopt.ScenarioError, match=rf"{key}: expected a (whole )?number, not"):
        tfopt.scenario_from_dict({**FLAT, **change})


# --------------------------------------------------------------------------- 5. convergence

def numeric_convergence(grid, x, y, step=1.0):
    """True azimuth of grid north from two nearby frame points (pyproj's geodesic)."""
    lat0, lon0 = grid.latlon(x, y)
    lat1, lon1 = grid.latlon(x + step, y)
    return Geod(ellps="WGS84").inv(lon0, lat0, lon1, lat1)[0]


def test_meridian_convergence_matches_a_numeric_computation(rasters, tmp_path):
    grids = {"geo": dem.load(rasters / "geo.tif")}
    out, tr = warped("EPSG:2274")
    grids["state plane (ftUS)"] = dem.load(write(tmp_path / "sp.tif", out, tr, "EPSG:2274",
                                                 nodata=np.nan), units="ft")
    for name, grid in grids.items():
        for lat, lon in (A_LATLON, B_LATLON, (36.6, -84.25)):
            x, y = grid.xy(lat, lon)
            got = float(grid.convergence_deg(x, y))
            assert got == pytest.approx(numeric_convergence(grid, x, y),
                                        abs=CONVERGENCE_TOL_DEG), name
    # UTM zone 16 (central meridian 87 W), spherical closed form atan(tan(dlon) sin(lat))
    lat, lon = 36.6, -84.25
    x, y = grids["geo"].xy(lat, lon)
    closed = math.degrees(math.atan(math.tan(math.radians(lon + 87.0))
                                    * math.sin(math.radians(lat))))
    assert float(grids["geo"].convergence_deg(x, y)) == pytest.approx(closed, abs=1e-3)
    assert closed > 1.6  # true heading = grid heading + convergence: east of the meridian
    bare = dem.load(write(tmp_path / "bare.tif", *sample(), None))
    with pytest.raises(dem.DemError, match="no CRS"):
        bare.convergence_deg(0.0, 0.0)


# --------------------------------------------------------------------------- 6. planning region

def geo_scenario(start, target, tmp_path, dem_path="mpl-sample:jacksboro_fault_dem.npz",
                 crs="EPSG:4326", extra=""):
    (tmp_path / "s.toml").write_text(jacksboro_toml(dem_path, crs=crs, start=start,
                                                    target=target, extra=extra))
    return tfopt.load_scenario(tmp_path / "s.toml")


def test_region_near_the_reprojections_empty_corners_is_clipped_to_the_data(tmp_path):
    sc = geo_scenario((36.50, -84.36), (36.68, -84.14), tmp_path)
    grid = model.dem_grid(sc)
    assert grid.outside is not None and grid.outside.any()  # the corners are there
    x0, x1, y0, y1 = model.requested_region(sc)
    i0, i1, j0, j1 = dem.planning_cells(grid, (x0, x1, y0, y1),
                                        (("start", sc.start.x, sc.start.y),
                                         ("target", sc.target.x, sc.target.y)))
    valid = ~np.isnan(grid.z)
    assert valid[i0:i1, j0:j1].all()
    # the rule: each side at the requested region's (or DEM's) edge or against a gap
    lim = grid._index_box(x0, x1, y0, y1)
    assert i0 == lim[0] or not valid[i0 - 1, j0:j1].all()
    assert i1 == lim[1] or not valid[i1, j0:j1].all()
    assert j0 == lim[2] or not valid[i0:i1, j0 - 1].all()
    assert j1 == lim[3] or not valid[i0:i1, j1].all()
    box = model.domain_box(sc)
    assert box[0] <= min(sc.start.x, sc.target.x) and box[1] >= max(sc.start.x, sc.target.x)
    assert box[2] <= min(sc.start.y, sc.target.y) and box[3] >= max(sc.start.y, sc.target.y)
    assert tuple(box) == model.planning_region(sc)
    # a path leaving the rectangle fails as leaving the terrain (heading straight south)
    problem = ShootingProblem.from_scenario(sc)
    assert problem.evaluate(0.0, math.pi).status == STATUS_OUTSIDE


def test_a_start_in_the_empty_corner_is_not_called_nodata(tmp_path):
    grid = dem.load(dem.resolve_path("mpl-sample:jacksboro_fault_dem.npz", "."),
                    crs="EPSG:4326")
    # a cell inside the grid whose neighbours are all beyond the source's extent too
    deep = grid.outside[:-2, :-2] & grid.outside[1:-1, 1:-1] & grid.outside[2:, 2:]
    i, j = np.argwhere(deep)[0] + 1
    lat, lon = grid.latlon(grid.north[i], grid.east[j])
    with pytest.raises(tfopt.ScenarioError) as err:
        geo_scenario((float(lat), float(lon)), (36.6, -84.255), tmp_path)
    msg = str(err.value)
    assert "the start" in msg and "beyond the file's extent" in msg and "nodata" not in msg


def holed_utm(tmp_path, rows, cols):
    """The UTM GeoTIFF with a hole of file nodata (-9999) at [rows, cols]."""
    z, t = warped("EPSG:32616")
    z = np.nan_to_num(z, nan=-9999.0)
    z[rows, cols] = -9999.0
    return write(tmp_path / "holed.tif", z, t, "EPSG:32616", nodata=-9999.0), t


def latlon_of(t, row, col):
    e, n = t.c + (col + 0.5) * t.a, t.f + (row + 0.5) * t.e
    lon, lat = Transformer.from_crs("EPSG:32616", "EPSG:4326", always_xy=True).transform(e, n)
    return lat, lon


@pytest.mark.parametrize(("where", "needle"), [
    ("start", "the start"),
    ("line", "the straight line from the start to the target crosses nodata cells"),
    ("rectangle", "the rectangle spanned by the start and the target"),
])
def test_gaps_on_the_route_are_refused_naming_the_cause(tmp_path, where, needle):
    # start at (row 250, col 100), target at (row 150, col 200) of the UTM raster
    hole = {"start": (slice(248, 253), slice(98, 103)),
            "line": (slice(198, 203), slice(148, 153)),
            "rectangle": (slice(160, 166), slice(110, 116))}[where]
    path, t = holed_utm(tmp_path, *hole)
    with pytest.raises(tfopt.ScenarioError) as err:
        geo_scenario(latlon_of(t, 250, 100), latlon_of(t, 150, 200), tmp_path,
                     dem_path=path, crs=None)
    assert needle in str(err.value) and "nodata cells of the file" in str(err.value)
    assert "terrain.dem" in str(err.value)


def test_a_gap_off_the_route_only_clips_the_region(tmp_path):
    path, t = holed_utm(tmp_path, slice(100, 110), slice(210, 230))  # north-east of the target
    sc = geo_scenario(latlon_of(t, 250, 100), latlon_of(t, 150, 200), tmp_path,
                      dem_path=path, crs=None)
    box = model.domain_box(sc)
    grid = model.dem_grid(sc)
    hole_n = grid.north[grid.north.size - 110: grid.north.size - 100]
    hole_e = grid.east[210:230]
    inside_n = (hole_n >= box[0]) & (hole_n <= box[1])
    inside_e = (hole_e >= box[2]) & (hole_e <= box[3])
    assert not (inside_n.any() and inside_e.any())
    # clipped, not shrunk to the route: it reaches well beyond the target
    assert box[1] - sc.target.x > 10 * grid.cell and box[3] - sc.target.y > 10 * grid.cell


# --------------------------------------------------------------------------- property test

SUFFIXES = [".tif", ".asc", ".hgt", ".npz", ".vrt", ".png"]
CRSS = [None, "EPSG:4326", "EPSG:32616", "EPSG:3857", "EPSG:2274", "EPSG:32616+6360",
        "EPSG:32616+5715", "EPSG:4979", "EPSG:4978", "EPSG:5070"]
# the valid choice repeated so that most examples are read, not refused
DECLARED = [None] * 6 + ["EPSG:4326", "EPSG:32616", "EPSG:99999", "no such crs"]


def load_or_dem_error(path, **options):
    try:
        grid = dem.load(path, **options)
    except dem.DemError:
        return None
    assert grid.z.shape == (grid.north.size, grid.east.size)
    assert np.all(np.diff(grid.north) > 0) and np.all(np.diff(grid.east) > 0)
    return grid


@settings(max_examples=60, deadline=None, derandomize=True, database=None,
          suppress_health_check=[HealthCheck.too_slow])
@given(suffix=st.sampled_from(SUFFIXES), name=st.sampled_from(["N36W085", "dem"]),
       data=st.binary(max_size=4096), declared=st.sampled_from(DECLARED),
       units=st.sampled_from(["m", "ft"]))
def test_random_bytes_give_a_grid_or_a_dem_error(suffix, name, data, declared, units):
    with tempfile.TemporaryDirectory() as d:
        path = Path(d) / f"{name}{suffix}"
        path.write_bytes(data)
        load_or_dem_error(path, crs=declared, units=units)


# where each CRS's coordinates lie (x, y ranges of a raster's corner), then a wild one
LONLAT = ((-179.0, 170.0), (-80.0, 80.0))
UTM16 = ((3e5, 7e5), (1e6, 8e6))
CRS_ORIGINS = {None: ((-1e6, 1e6), (-1e6, 1e6)), "EPSG:4326": LONLAT, "EPSG:4979": LONLAT,
               "EPSG:32616": UTM16, "EPSG:32616+6360": UTM16, "EPSG:32616+5715": UTM16,
               "EPSG:3857": ((-2e7, 2e7), (-1.5e7, 1.5e7)),
               "EPSG:2274": ((1.5e6, 2.5e6), (2e5, 8e5)),
               "EPSG:5070": ((-2e6, 2e6), (3e5, 3e6)), "EPSG:4978": ((-7e6, 7e6), (-7e6, 7e6))}


@st.composite
def rasters_of(draw):
    """A small raster that looks valid most of the time: its choices are drawn from one
    seed with stated odds (hypothesis' own choices favour the edge cases too much here)."""
    rng = np.random.default_rng(draw(st.integers(0, 2**32 - 1)))

    def pick(choices, p_first):
        rest = (1.0 - p_first) / (len(choices) - 1)
        return choices[rng.choice(len(choices), p=[p_first] + [rest] * (len(choices) - 1))]

    rows, cols = draw(st.integers(4, 12)), draw(st.integers(4, 12))
    dtype = pick(["float32", "uint8", "int16", "float64"], 0.4)
    values = pick(["smooth", "random", "special"], 0.6)
    if values == "smooth":
        z = 100 + 50 * np.sin(np.arange(rows * cols).reshape(rows, cols) / 3.0)
    elif values == "random":
        z = rng.uniform(0, 250, (rows, cols))
    else:
        z = rng.choice([0.0, 1.0, -9999.0, np.nan, np.inf, 1e30], (rows, cols))
    if np.dtype(dtype).kind in "iu":
        z = np.nan_to_num(z, nan=0.0, posinf=0.0, neginf=0.0).clip(
            np.iinfo(dtype).min, np.iinfo(dtype).max)
    crs = CRSS[rng.integers(len(CRSS))]
    (xa, xb), (ya, yb) = CRS_ORIGINS[crs] if rng.random() < 0.8 else ((-2e7, 2e7),) * 2
    geographic = crs in ("EPSG:4326", "EPSG:4979")
    cell = 10 ** rng.uniform(-4, -1.3) if geographic else 10 ** rng.uniform(-1, 3.7)
    sx, sy = pick([1.0, -1.0], 0.9), pick([-1.0, 1.0], 0.9)
    nodata = pick([None, 0.0, -9999.0, float("nan")], 0.4)
    if nodata is not None and (np.dtype(dtype).kind in "iu") and not (
            math.isfinite(nodata) and np.iinfo(dtype).min <= nodata <= np.iinfo(dtype).max):
        nodata = None
    return dict(z=z.astype(dtype),
                transform=Affine(sx * cell, 0, rng.uniform(xa, xb), 0, sy * cell,
                                 rng.uniform(ya, yb)),
                crs=crs, nodata=nodata, scale=pick([1.0, 0.1, 0.0, 1e300], 0.85),
                offset=pick([0.0, 100.0], 0.8), unit=pick(["", "m", "ft", "furlong"], 0.7))


@settings(max_examples=40, deadline=None, derandomize=True, database=None,
          suppress_health_check=[HealthCheck.too_slow])
@given(r=rasters_of(), fmt=st.sampled_from(["GTiff", "AAIGrid"]),
       declared=st.sampled_from(DECLARED), units=st.sampled_from(["m", "ft"]),
       smoothing=st.sampled_from([0.0, 1.0]))
def test_random_rasters_give_a_grid_or_a_dem_error(r, fmt, declared, units, smoothing):
    with tempfile.TemporaryDirectory() as d:
        path = Path(d) / "r.tif"
        crs = None if r["crs"] is None else rasterio.crs.CRS.from_user_input(r["crs"])
        try:
            with rasterio.open(path, "w", driver="GTiff", height=r["z"].shape[0],
                               width=r["z"].shape[1], count=1, dtype=r["z"].dtype,
                               transform=r["transform"], crs=crs, nodata=r["nodata"]) as dst:
                dst.write(r["z"], 1)
                dst.scales, dst.offsets, dst.units = (r["scale"],), (r["offset"],), (r["unit"],)
            if fmt == "AAIGrid":
                rasterio.shutil.copy(path, path.with_suffix(".asc"), driver="AAIGrid")
                path = path.with_suffix(".asc")
        except (rasterio.errors.RasterioError, CPLE_BaseError):
            return  # a raster GDAL cannot write: nothing to read
        load_or_dem_error(path, crs=declared, units=units, smoothing=smoothing)
