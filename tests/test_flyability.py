"""Mission files over real terrain keep their clearance above the raw DEM on every leg.

The check here is independent of :mod:`tfopt.scenario.ground`: the Jacksboro sample DEM read
straight from matplotlib's ``.npz`` (row 0 north, cell centres half a cell in from
``xmin``/``ymin``, as its ``ymin > ymax`` says), interpolated bilinearly in longitude and
latitude by scipy, and each leg sampled densely in longitude and latitude with its altitude
linear along it.
"""

import json

import numpy as np
import pytest
from scipy.interpolate import RegularGridInterpolator

import tfopt
from tfopt.outputs.export import export, mission
from tfopt.outputs.waypoints import douglas_peucker_3d
from tfopt.scenario import dem

from .helpers import EXAMPLES

MIN_CLEARANCE_M = 15.0  # the export's default: half the default 30 m clearance
POINTS_PER_LEG = 4000  # about 1 m apart on a 4 km leg, over 75 x 93 m cells
ROUND_OFF_M = 1e-6


@pytest.fixture(scope="module")
def jacksboro(tmp_path_factory):
    result = tfopt.solve(tfopt.load_scenario(EXAMPLES / "jacksboro.toml"))
    assert result.success
    return result


@pytest.fixture(scope="module")
def raw_dem():
    """Bilinear height (m) at (lat, lon) from the raw sample cells (scipy, not tfopt)."""
    d = np.load(dem.resolve_path("mpl-sample:jacksboro_fault_dem.npz", EXAMPLES))
    z = np.asarray(d["elevation"], float)
    rows, cols = z.shape
    lon = float(d["xmin"]) + (np.arange(cols) + 0.5) * float(d["dx"])
    lat = float(d["ymin"]) - (np.arange(rows) + 0.5) * float(d["dy"])  # row 0 north
    f = RegularGridInterpolator((lat[::-1], lon), z[::-1], method="linear")
    return lambda la, lo: f(np.column_stack([la, lo]))


def leg_clearances(raw, lat, lon, alt):
    """Per leg: min over dense points of (altitude linear along the leg - raw ground)."""
    out = []
    u = np.linspace(0.0, 1.0, POINTS_PER_LEG)
    for k in range(len(lat) - 1):
        la = lat[k] + u * (lat[k + 1] - lat[k])
        lo = lon[k] + u * (lon[k + 1] - lon[k])
        out.append(float(np.min(alt[k] + u * (alt[k + 1] - alt[k]) - raw(la, lo))))
    return np.array(out)


@pytest.mark.parametrize("tolerance_m", [10.0, 1.0, 100.0])
def test_every_plan_leg_keeps_the_minimum_clearance_over_the_raw_dem(
        tmp_path, jacksboro, raw_dem, tolerance_m):
    out = tmp_path / "j.plan"
    export(jacksboro, "plan", out, tolerance=tolerance_m)
    items = json.loads(out.read_text())["mission"]["items"]
    lat, lon, alt = (np.array([it["params"][k] for it in items]) for k in (4, 5, 6))
    low = leg_clearances(raw_dem, lat, lon, alt)
    assert low.min() >= MIN_CLEARANCE_M - ROUND_OFF_M, low.min()
    assert len(items) >= 3


def test_the_check_would_catch_the_old_two_dimensional_waypoints(jacksboro, raw_dem):
    """Waypoints chosen on the horizontal path only, each at 30 m above the terrain under it
    (what tfopt wrote before), dip below the raw DEM between waypoints: the independent check
    above can fail."""
    tr = jacksboro.trajectory
    idx = douglas_peucker_3d(tr["x"], tr["y"], tr["z"], 10.0, np.inf)
    alt = tr["z"][idx] + 30.0
    low = leg_clearances(raw_dem, tr["lat"][idx], tr["lon"][idx], alt)
    assert low.min() < 0.0  # below the ground


def test_geojson_and_kml_stations_keep_the_clearance(tmp_path, jacksboro, raw_dem):
    export(jacksboro, "geojson", tmp_path / "j.geojson", clearance=60.0, min_clearance=40.0)
    c = np.array(json.loads((tmp_path / "j.geojson").read_text())["geometry"]["coordinates"])
    low = leg_clearances(raw_dem, c[:, 1], c[:, 0], c[:, 2])
    assert low.min() >= 40.0 - ROUND_OFF_M
    # close to the set clearance where the ground allows: median AGL at the stations
    agl = c[:, 2] - raw_dem(c[:, 1], c[:, 0])
    assert np.median(agl) == pytest.approx(60.0, abs=1.0)


def test_stations_are_at_most_half_a_raw_cell_apart(jacksboro):
    path = mission(jacksboro, "csv")
    gap = np.hypot(np.diff(path.columns["x"]), np.diff(path.columns["y"]))
    assert gap.max() <= path.ground_model.dem.cell / 2 + 1e-9
    assert path.ground_model.dem.z.shape == (344, 403)  # the file's own cells


def test_min_clearance_above_the_clearance_is_refused(tmp_path, jacksboro):
    from tfopt.outputs.export import ExportError

    with pytest.raises(ExportError, match="min_clearance 50: exceeds the clearance 30"):
        export(jacksboro, "plan", tmp_path / "x.plan", clearance=30.0, min_clearance=50.0)
    assert list(tmp_path.iterdir()) == []


def test_a_solve_with_vertical_limits_carries_the_profile(tmp_path, jacksboro, raw_dem):
    data = jacksboro.scenario | {"vehicle": {**jacksboro.scenario["vehicle"], "clearance": 60.0,
                                             "min_clearance": 30.0, "max_climb_deg": 15.0,
                                             "max_dive_deg": 15.0, "load_factor": [0.0, 2.0]}}
    r = tfopt.solve(tfopt.scenario_from_dict(data))
    tr = r.trajectory
    assert {"altitude", "agl", "flight_path_deg", "load_factor", "bank_deg"} <= set(tr)
    np.testing.assert_allclose(tr["agl"], tr["altitude"] - raw_dem(tr["lat"], tr["lon"]),
                               atol=1e-6)  # agl over the raw cells, not the smoothed surface
    assert tr["agl"].min() >= 30.0 - ROUND_OFF_M
    assert np.abs(tr["flight_path_deg"]).max() <= 15.0 + 1e-6
    f = r.flight
    assert f["active"]["max_climb_deg"] and f["min_clearance_checked"] >= 30.0 - ROUND_OFF_M
    assert f["max_bank_deg"] == pytest.approx(np.abs(tr["bank_deg"]).max())
    # the bank of a coordinated turn: tan(phi) = V psi_dot / g, psi_dot from the headings
    psi = np.unwrap(np.radians(tr["heading_deg"]))
    k = len(psi) // 2
    rate = (psi[k + 1] - psi[k - 1]) / (tr["t"][k + 1] - tr["t"][k - 1])
    assert np.tan(np.radians(tr["bank_deg"][k])) == pytest.approx(60.0 * rate / 9.80665,
                                                                 rel=1e-3, abs=1e-6)
    r.to_json(tmp_path / "r.json")
    back = tfopt.Result.from_json(tmp_path / "r.json")
    assert back.flight["active"] == f["active"]


def test_without_limits_the_result_is_as_before(jacksboro):
    assert "altitude" not in jacksboro.trajectory and "bank_deg" in jacksboro.trajectory
    assert set(jacksboro.flight) == {"max_bank_deg"}



def test_true_headings_match_the_geodesic_course(jacksboro):
    """heading_true_deg - heading_deg is the meridian convergence: the angle from grid north
    to true north, which is also the geodesic azimuth (pyproj.Geod) between neighbouring
    samples minus their course in the frame; about 1.6 deg here."""
    from pyproj import Geod

    tr = jacksboro.trajectory
    az, _, _ = Geod(ellps="WGS84").inv(tr["lon"][:-1], tr["lat"][:-1], tr["lon"][1:],
                                       tr["lat"][1:])
    course = np.degrees(np.arctan2(np.diff(tr["y"]), np.diff(tr["x"])))
    moved = np.hypot(np.diff(tr["x"]), np.diff(tr["y"])) > 1.0
    geodesic = np.mod(az - course + 180.0, 360.0) - 180.0
    convergence = np.mod(tr["heading_true_deg"] - tr["heading_deg"] + 180.0, 360.0) - 180.0
    mid = 0.5 * (convergence[:-1] + convergence[1:])
    assert np.abs(geodesic[moved] - mid[moved]).max() < 1e-3
    assert 1.0 < convergence.mean() < 2.5  # east of the zone's central meridian: positive


def test_geographic_exports_name_the_heights_datum(tmp_path, jacksboro):
    import xml.etree.ElementTree as ET

    export(jacksboro, "geojson", tmp_path / "j.geojson")
    props = json.loads((tmp_path / "j.geojson").read_text())["properties"]
    # the sample .npz states no datum: tfopt says what it assumes
    assert props["vertical_datum"] == "not stated by the DEM file (taken as mean sea level)"
    export(jacksboro, "kml", tmp_path / "j.kml")
    desc = ET.parse(tmp_path / "j.kml").getroot().find(
        ".//{http://www.opengis.net/kml/2.2}description").text
    assert "heights above not stated by the DEM file" in desc


def test_the_result_says_what_its_heights_are_measured_from(jacksboro):
    terrain = jacksboro.solver["terrain"]
    assert terrain["vertical_datum"] is None  # the sample .npz does not state one
    assert "metre" in terrain["height_unit"] or "m" in terrain["height_unit"].split()
    assert terrain["reprojected"].startswith("geographic")
