"""DEM terrain: formats, coordinates, faults, and optimal paths over real terrain."""

import math

import numpy as np
import pytest
import rasterio
from pyproj import CRS
from rasterio.transform import Affine

import tfopt
from tfopt.core.layout import STATUS_OUTSIDE
from tfopt.problem import ShootingProblem
from tfopt.scenario import dem
from tfopt.solvers.auto import solve_auto
from tfopt.verify import direct_transcription, grid_search

from .helpers import EXAMPLES, check_honest

GLOBAL_RTOL = 1e-3  # within 0.1% of the independent global reference (grid seed + transcription)
ROUND_TRIP_M = 1.0


def heights(rows, cols, seed=0):
    rng = np.random.default_rng(seed)
    y, x = np.mgrid[0:rows, 0:cols]
    return (200 + 50 * np.sin(x / 5.0) * np.cos(y / 7.0) + rng.normal(0, 2, (rows, cols))).round(2)


def write_asc(path, z, x0, y0, cell, nodata=-9999):
    rows, cols = z.shape
    lines = [f"ncols {cols}", f"nrows {rows}", f"xllcorner {x0}", f"yllcorner {y0}",
             f"cellsize {cell}", f"NODATA_value {nodata}"]
    lines += [" ".join(f"{v:.2f}" for v in row) for row in z]
    path.write_text("\n".join(lines) + "\n")


def write_tif(path, z, transform, crs=None, nodata=None):
    with rasterio.open(path, "w", driver="GTiff", height=z.shape[0], width=z.shape[1], count=1,
                       dtype=z.dtype, transform=transform, crs=crs, nodata=nodata) as dst:
        dst.write(z, 1)


def write_npz(path, z, xmin, ymax_edge, cell):
    """matplotlib's layout: xmin/ymin are the first column's/row's outer edges; row 0 north."""
    rows, cols = z.shape
    np.savez(path, elevation=z, dx=cell, dy=cell, xmin=xmin, xmax=xmin + cols * cell,
             ymin=ymax_edge, ymax=ymax_edge - rows * cell)


def test_formats_agree_on_the_same_grid(tmp_path):
    """tif, asc and npz without a CRS: the same cell centres and heights (rows north first)."""
    z = heights(30, 40)
    x0, y0, cell = 1000.0, 5000.0, 25.0  # lower-left corner (east, north)
    top = y0 + 30 * cell
    write_asc(tmp_path / "d.asc", z, x0, y0, cell)
    write_tif(tmp_path / "d.tif", z, Affine(cell, 0, x0, 0, -cell, top))
    write_npz(tmp_path / "d.npz", z, x0, top, cell)
    grids = [dem.load(tmp_path / f"d.{ext}") for ext in ("asc", "tif", "npz")]
    for g in grids:
        np.testing.assert_allclose(g.east, x0 + (np.arange(40) + 0.5) * cell)
        np.testing.assert_allclose(g.north, y0 + (np.arange(30) + 0.5) * cell)
        np.testing.assert_allclose(g.z, z[::-1], atol=1e-9)  # north ascending
        assert not g.georeferenced


def test_srtm_tile_and_geotiff_agree(tmp_path):
    """An SRTM .hgt (1201^2, big-endian int16) and a GeoTIFF of the same samples in EPSG:4326."""
    n = 1201
    z = heights(n, n, seed=1).astype(np.int16)
    (tmp_path / "N36W085.hgt").write_bytes(z.astype(">i2").tobytes())
    with rasterio.open(tmp_path / "N36W085.hgt") as src:
        assert src.crs.is_geographic and src.shape == (n, n)
        transform = src.transform
        np.testing.assert_array_equal(src.read(1), z)
    # SRTM samples are pixel-is-point on whole arc-seconds: row 0 is at 37 N
    assert transform.f == pytest.approx(37 + 0.5 / 1200)
    write_tif(tmp_path / "same.tif", z, transform, crs="EPSG:4326")
    a = dem.load(tmp_path / "N36W085.hgt", units="m")
    b = dem.load(tmp_path / "same.tif", units="m")
    np.testing.assert_array_equal(a.north, b.north)
    np.testing.assert_array_equal(np.isnan(a.z), np.isnan(b.z))
    np.testing.assert_allclose(a.z, b.z, equal_nan=True)
    assert a.reprojected and "UTM zone 16" in CRS.from_wkt(a.crs).name


def test_geographic_dem_is_utm_and_latlon_round_trips():
    sc = tfopt.load_scenario(EXAMPLES / "jacksboro.toml")
    grid = dem.load(dem.resolve_path(sc.terrain.dem, "."), sc.terrain.smoothing,
                    sc.terrain.crs, sc.units)
    from pyproj import Transformer

    utm = Transformer.from_crs("EPSG:4326", "EPSG:32616", always_xy=True)
    east, north = utm.transform(-84.300, 36.555)
    assert (sc.start.x, sc.start.y) == pytest.approx((north, east), abs=0.01)
    lat, lon = grid.latlon(sc.start.x, sc.start.y)
    metres = math.hypot((lat - 36.555) * 111_000, (lon + 84.300) * 89_000)
    assert metres < ROUND_TRIP_M * 1e-3
    r = tfopt.solve(sc)
    assert r.success
    tr = r.trajectory
    start_err = math.hypot((tr["lat"][0] - 36.555) * 111_000, (tr["lon"][0] + 84.3) * 89_000)
    end_err = math.hypot((tr["lat"][-1] - 36.600) * 111_000, (tr["lon"][-1] + 84.255) * 89_000)
    assert start_err < ROUND_TRIP_M and end_err < ROUND_TRIP_M
    # heights are metres from the DEM (236 .. 1076 m in the file)
    assert 236 - 1 < tr["z"].min() and tr["z"].max() < 1076 + 1


JACKSBORO = None


def jacksboro(**changes):
    d = tfopt.load_scenario(EXAMPLES / "jacksboro.toml").model_dump(exclude_none=True)
    for k, v in changes.items():
        d[k] = {**d[k], **v} if isinstance(d.get(k), dict) and isinstance(v, dict) else v
    return tfopt.scenario_from_dict(d)


CASES = {
    "tangent": {},
    # a tight region (80 x 64 cells): most scanned headings leave the terrain, and an earlier
    # scan never bracketed the optimal heading here
    "tangent, small region": {"terrain": {"margin": 400.0}},
    "simplified": {"vehicle": {"speed": 60.0, "eom": "simplified"}},
    "tangent+threat": {"threats": [{"x": 4051000.0, "y": 743000.0, "height": 600.0,
                                    "area": 2.5e5}]},
    "simplified+threat": {"vehicle": {"speed": 60.0, "eom": "simplified"},
                          "threats": [{"x": 4051000.0, "y": 743000.0, "height": 600.0,
                                       "area": 2.5e5}]},
}


@pytest.mark.parametrize("case", list(CASES))
def test_real_terrain_paths_are_honest_and_globally_optimal(case):
    sc = jacksboro(**CASES[case])
    r = tfopt.solve(sc)
    assert r.success, r.message
    check_honest(r)
    problem = ShootingProblem.from_scenario(sc)
    grid = grid_search(problem, cells=200)
    # the grid's path is globally optimal on its lattice, and costs a little more
    assert grid.cost > r.cost * (1 - 1e-4)
    assert grid.cost < r.cost * (1 + 1e-2)
    direct = direct_transcription(problem, initial_path=grid, nodes=60)
    assert direct.cost == pytest.approx(r.cost, rel=GLOBAL_RTOL)


def write_geotiff_m(tmp_path, z, nodata=None, crs="EPSG:32616", cell=30.0, name="p.tif"):
    t = Affine(cell, 0, 500000.0, 0, -cell, 4000000.0 + z.shape[0] * cell)
    write_tif(tmp_path / name, z, t, crs=crs, nodata=nodata)
    return tmp_path / name


def scenario_text(dem_path, start=(4000300.0, 500300.0), target=(4000900.0, 501000.0),
                  units="m", extra=""):
    return f"""
units = "{units}"
[vehicle]
speed = 50.0
eom = "tangent"
[cost]
K = 0.01
[start]
x = {start[0]}
y = {start[1]}
[target]
x = {target[0]}
y = {target[1]}
[terrain]
dem = "{dem_path.name}"
{extra}
"""


def test_projected_dem_is_read_in_its_own_coordinates(tmp_path):
    z = heights(40, 50).astype(np.float32)
    path = write_geotiff_m(tmp_path, z)
    (tmp_path / "s.toml").write_text(scenario_text(path))
    sc = tfopt.load_scenario(tmp_path / "s.toml")
    r = tfopt.solve(sc)
    assert r.success, r.message
    # the height under the start is the sample of the cell it is in (bicubic interpolation)
    row = int((4000000.0 + 40 * 30 - sc.start.x) // 30)
    col = int((sc.start.y - 500000.0) // 30)
    assert abs(r.trajectory["z"][0] - z[row, col]) < 15.0
    assert "lat" in r.trajectory


def run_cli(args):
    from click.testing import CliRunner

    from tfopt.cli import main

    return CliRunner().invoke(main, args, catch_exceptions=False)


def bad_dem_cases(tmp_path):
    z = heights(40, 50).astype(np.float32)
    holes = z.copy()
    holes[15:20, 10:20] = -9999
    cases = {
        "nodata in the region": (write_geotiff_m(tmp_path, holes, nodata=-9999, name="h.tif"),
                                 {}, "nodata"),
        "start outside": (write_geotiff_m(tmp_path, z), {"start": (3990000.0, 500300.0)},
                          "outside the DEM"),
        "unit mismatch": (write_geotiff_m(tmp_path, z), {"units": "ft"}, "units"),
    }
    (tmp_path / "x.png").write_bytes(b"not a dem")
    cases["unsupported format"] = (tmp_path / "x.png", {}, "unsupported DEM format")
    cases["missing file"] = (tmp_path / "gone.tif", {}, "not found")
    return cases


@pytest.mark.parametrize("what", ["nodata in the region", "start outside", "unit mismatch",
                                  "unsupported format", "missing file"])
def test_bad_dem_inputs_exit_2_and_write_nothing(tmp_path, what):
    dem_path, kw, needle = bad_dem_cases(tmp_path)[what]
    (tmp_path / "s.toml").write_text(scenario_text(dem_path, **kw))
    before = sorted(p.name for p in tmp_path.iterdir())
    res = run_cli(["solve", str(tmp_path / "s.toml"), "-o", str(tmp_path / "r.json"),
                   "--plot", str(tmp_path / "r.png")])
    assert res.exit_code == 2
    assert "s.toml" in res.stderr and needle in res.stderr
    key = "start" if what == "start outside" else "terrain.dem"
    assert key in res.stderr
    assert sorted(p.name for p in tmp_path.iterdir()) == before


def test_latlon_needs_a_georeferenced_dem(tmp_path):
    z = heights(30, 40)
    write_asc(tmp_path / "d.asc", z, 0.0, 0.0, 10.0)
    text = scenario_text(tmp_path / "d.asc", start=(50.0, 50.0), target=(250.0, 350.0))
    text = text.replace("x = 50.0\ny = 50.0", "lat = 36.5\nlon = -84.2")
    (tmp_path / "s.toml").write_text(text)
    with pytest.raises(tfopt.ScenarioError, match="start.lat: lat/lon need a georeferenced"):
        tfopt.load_scenario(tmp_path / "s.toml")


def test_leaving_the_dem_is_reported_not_extrapolated():
    problem = ShootingProblem.from_scenario(jacksboro())
    away = problem.evaluate(0.0, math.pi + 0.18)  # the optimum's heading is about 0.18 rad
    assert away.status == STATUS_OUTSIDE
    # a domain holding the start but not the target: every extremal leaves it
    x0, y0 = problem.x0, problem.y0
    problem.box = np.array([x0 - 500, x0 + 500, y0 - 500, y0 + 500])
    out = solve_auto(problem)
    assert not out.success and "left the terrain's domain" in out.message


def test_a_relative_dem_path_is_read_from_the_working_directory_of_each_call(tmp_path,
                                                                             monkeypatch):
    # load() remembers resolved paths (a planning problem loads its DEM several times); the
    # working directory is part of that memory, so the same relative name in two folders
    # gives each folder's file
    from tfopt.scenario.dem import load

    for name, height in (("a", 100.0), ("b", 300.0)):
        (tmp_path / name).mkdir()
        rows = "\n".join(" ".join([f"{height:g}"] * 8) for _ in range(8))
        (tmp_path / name / "d.asc").write_text(
            "ncols 8\nnrows 8\nxllcorner 0\nyllcorner 0\ncellsize 30\n"
            f"NODATA_value -9999\n{rows}\n")
    monkeypatch.chdir(tmp_path / "a")
    first = load("d.asc", crs="EPSG:32616")
    monkeypatch.chdir(tmp_path / "b")
    second = load("d.asc", crs="EPSG:32616")
    assert np.nanmax(first.z) == pytest.approx(100.0)
    assert np.nanmax(second.z) == pytest.approx(300.0)
    (tmp_path / "b" / "d.asc").unlink()
    with pytest.raises(dem.DemError, match="file not found"):
        load("d.asc", crs="EPSG:32616")
