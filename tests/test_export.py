"""Exports (CSV, GeoJSON, KML, QGroundControl .plan) and the animated GIF.

The georeferenced results here are a test fixture, not tfopt's georeferencing: ``lat``/``lon``
are added to a solved trajectory from x (north) and y (east) by a local tangent-plane
approximation about an arbitrary origin, which is all the exports read.
"""

import csv
import dataclasses
import io
import json
import math
import xml.etree.ElementTree as ET

import numpy as np
import pytest
from click.testing import CliRunner
from PIL import Image

import tfopt
from tfopt.cli.export import export_command
from tfopt.outputs.animation import animate
from tfopt.outputs.export import FORMAT_NAMES, M_PER_FT, ExportError, export, to_csv
from tfopt.outputs.waypoints import douglas_peucker_3d

from .conftest import scenario

EARTH_RADIUS_M = 6371008.8
ORIGIN = (36.6, -84.2)  # lat, lon of the fixture's x = y = 0
FLOAT_TOL = 1e-9  # round-off allowed in geometric checks (scenario units)
KML = "{http://www.opengis.net/kml/2.2}"
GX = "{http://www.google.com/kml/ext/2.2}"


def georeference(result):
    """Fixture: add lat/lon (deg) from x, y by a local tangent plane about ORIGIN."""
    m = M_PER_FT if result.scenario["units"] == "ft" else 1.0
    lat0, lon0 = ORIGIN
    tr = result.trajectory
    tr["lat"] = lat0 + np.degrees(tr["x"] * m / EARTH_RADIUS_M)
    tr["lon"] = lon0 + np.degrees(tr["y"] * m / (EARTH_RADIUS_M * math.cos(math.radians(lat0))))
    return result


@pytest.fixture(scope="module")
def plain():
    """The paper's hill, solved: a curved path over non-flat terrain, in feet."""
    return tfopt.solve(scenario(name="hill <&> test"))


@pytest.fixture(scope="module")
def geo(plain, tmp_path_factory):
    """``plain`` read back from its JSON file (as the command line does), georeferenced."""
    p = tmp_path_factory.mktemp("geo") / "r.json"
    plain.to_json(p)
    return georeference(tfopt.Result.from_json(p))


@pytest.fixture(scope="module")
def popup():
    """A pop-up threat at t = 8 s: the vehicle re-plans, the path repeats that sample."""
    return tfopt.solve(scenario(threats=[dict(x=300.0, y=700.0, height=400.0, area=1.5e4,
                                              appears_at=8.0)]))


def run(args):
    return CliRunner().invoke(export_command, [str(a) for a in args], catch_exceptions=False)


def seg_dist(px, py, ax, ay, bx, by):
    """Distance of points to one segment (independent of the module's own helper)."""
    d = np.array([bx - ax, by - ay])
    p = np.stack([px - ax, py - ay], axis=-1)
    L2 = float(d @ d)
    s = np.zeros(len(p)) if L2 == 0 else np.clip(p @ d / L2, 0.0, 1.0)
    return np.linalg.norm(p - s[:, None] * d, axis=1)


def polyline_dist(x, y, wx, wy):
    return np.min([seg_dist(x, y, wx[i], wy[i], wx[i + 1], wy[i + 1])
                   for i in range(len(wx) - 1)], axis=0)


def hill_ground(result, x, y):
    """The analytic hill's height (independent of tfopt.scenario.ground)."""
    h = result.scenario["terrain"]["hills"][0]
    return h["height"] * np.exp(-((x - h["x"]) ** 2 + (y - h["y"]) ** 2) / h["area"])


def stations_of(result, **options):
    """The stations every format writes (as the CSV gives them), by column name."""
    rows = list(csv.DictReader(io.StringIO(to_csv(result, **options))))
    return {k: np.array([float(r[k]) if r[k] != "" else np.nan for r in rows])
            for k in rows[0]}


def dense_leg_clearance(ground, x0, y0, h0, x1, y1, h1, n=4001):
    """min over n points of (altitude linear along the leg - ground), by brute force."""
    u = np.linspace(0.0, 1.0, n)
    return float(np.min(h0 + u * (h1 - h0) - ground(x0 + u * (x1 - x0), y0 + u * (y1 - y0))))


# -- CSV ----------------------------------------------------------------------------------

def test_csv_rows_are_stations_with_the_samples_exact(tmp_path, geo, plain):
    out = tmp_path / "t.csv"
    export(geo, "csv", out)
    header = out.read_text().splitlines()[0].split(",")
    assert header == ["t_s", "x_ft", "y_ft", "lat_deg", "lon_deg", "altitude_ft", "ground_ft",
                      "agl_ft", "terrain_height_ft", "heading_deg", "hamiltonian",
                      "running_cost", "plan", "sample"]
    st = stations_of(geo)
    tr = geo.trajectory
    k = st["sample"] >= 0
    samples = st["sample"][k].astype(int)
    assert sorted(set(samples)) == list(range(len(tr["t"])))  # every sample is a station
    for col, key in [("t_s", "t"), ("x_ft", "x"), ("y_ft", "y"), ("lat_deg", "lat"),
                     ("lon_deg", "lon"), ("terrain_height_ft", "z"),
                     ("running_cost", "running_cost")]:
        np.testing.assert_allclose(st[col][k], tr[key][samples], rtol=1e-12, atol=1e-9,
                                   err_msg=col)
    # stations between samples: no two more than the sampling step apart
    gap = np.hypot(np.diff(st["x_ft"]), np.diff(st["y_ft"]))
    area = geo.scenario["terrain"]["hills"][0]["area"]
    assert gap.max() <= math.sqrt(area) / 20 + FLOAT_TOL
    # the raw ground is the analytic hill; altitude 30 m above it (the default)
    np.testing.assert_allclose(st["ground_ft"], hill_ground(geo, st["x_ft"], st["y_ft"]),
                               rtol=1e-12, atol=1e-9)
    np.testing.assert_allclose(st["agl_ft"], st["altitude_ft"] - st["ground_ft"], atol=1e-9)
    assert st["agl_ft"].min() >= 0.5 * 30.0 / M_PER_FT
    assert np.median(st["agl_ft"]) == pytest.approx(30.0 / M_PER_FT, rel=1e-9)
    # not georeferenced: no lat/lon columns, still exported
    out2 = tmp_path / "plain.csv"
    export(plain, "csv", out2)
    assert "lat_deg" not in out2.read_text().splitlines()[0]


# -- GeoJSON and KML ----------------------------------------------------------------------

def test_geojson_is_a_lonlat_linestring_of_the_profile(tmp_path, geo):
    out = tmp_path / "t.geojson"
    res = run([_json(tmp_path, geo), "-o", out, "--clearance", 100.0,
               "--start-time", "2024-05-01T12:00:00+02:00"])
    assert res.exit_code == 0, res.output
    f = json.loads(out.read_text())
    assert f["type"] == "Feature" and f["geometry"]["type"] == "LineString"
    c = np.array(f["geometry"]["coordinates"])
    st = stations_of(geo, clearance=100.0)
    assert c.shape == (len(st["t_s"]), 3)
    np.testing.assert_array_equal(c[:, 0], st["lon_deg"])
    np.testing.assert_array_equal(c[:, 1], st["lat_deg"])
    np.testing.assert_allclose(c[:, 2], st["altitude_ft"] * M_PER_FT, rtol=1e-12)
    ground = hill_ground(geo, st["x_ft"], st["y_ft"])
    assert np.all(c[:, 2] / M_PER_FT - ground >= 50.0 - 1e-9)  # min clearance: half of 100
    p = f["properties"]
    assert p["times"] == list(st["t_s"]) and len(p["coordTimes"]) == len(st["t_s"])
    assert p["coordTimes"][0] == "2024-05-01T10:00:00.000Z"  # UTC
    assert p["start_time"] == "2024-05-01T10:00:00.000Z"
    assert p["cost"] == geo.cost and p["final_time"] == geo.final_time
    assert p["name"] == "hill <&> test"
    assert p["clearance_m"] == pytest.approx(30.48) and p["min_clearance_m"] == pytest.approx(
        15.24)
    assert 15.24 <= p["checked_min_clearance_m"] <= 30.48


def test_kml_track_has_one_when_per_coord(tmp_path, geo):
    out = tmp_path / "t.kml"
    export(geo, "kml", out, clearance=0.0)
    root = ET.parse(out).getroot()  # well-formed XML, despite "<&>" in the name
    track = root.find(f"{KML}Document/{KML}Placemark/{GX}Track")
    assert track is not None and track.find(f"{KML}altitudeMode").text == "absolute"
    whens = [w.text for w in track.findall(f"{KML}when")]
    coords = np.array([c.text.split() for c in track.findall(f"{GX}coord")], dtype=float)
    st = stations_of(geo, clearance=0.0)
    assert len(whens) == len(coords) == len(st["t_s"])
    assert whens[0] == "2000-01-01T00:00:00.000Z"
    k = len(whens) - 1
    assert whens[k] == (np.datetime64("2000-01-01T00:00:00.000")
                        + np.timedelta64(round(st["t_s"][k] * 1000), "ms")).astype(str) + "Z"
    np.testing.assert_array_equal(coords[:, 0], st["lon_deg"])
    np.testing.assert_array_equal(coords[:, 1], st["lat_deg"])
    # clearance 0: on the ground's upper envelope, never below the ground
    ground = hill_ground(geo, st["x_ft"], st["y_ft"])
    assert np.all(coords[:, 2] / M_PER_FT >= ground - 1e-9)
    assert np.max(coords[:, 2] / M_PER_FT - ground) < 1.0
    assert root.find(f"{KML}Document/{KML}name").text == "hill <&> test"


# -- QGroundControl .plan and WPL 110 -----------------------------------------------------

def _no_nan(text):
    def refuse(name):
        raise AssertionError(f"{name} in a .plan file: QGC writes null")
    return json.loads(text, parse_constant=refuse)


def _station_indices(items_latlon, st):
    """Map each waypoint back to the station it came from (exact lat/lon)."""
    idx = []
    for lat, lon in items_latlon:
        hit = np.flatnonzero((st["lat_deg"] == lat) & (st["lon_deg"] == lon))
        assert len(hit) >= 1
        idx.append(int(hit[0]))
    return np.array(idx)


@pytest.mark.parametrize("tolerance_ft", [None, 2.0, 30.0])
def test_plan_fields_tolerance_and_altitudes_amsl(tmp_path, geo, tolerance_ft):
    out = tmp_path / "t.plan"
    opts = {} if tolerance_ft is None else {"tolerance": tolerance_ft}
    export(geo, "plan", out, **opts)
    plan = _no_nan(out.read_text())
    assert {k: plan[k] for k in ("fileType", "version", "groundStation")} == {
        "fileType": "Plan", "version": 1, "groundStation": "QGroundControl"}
    assert plan["geoFence"] == {"version": 2, "circles": [], "polygons": []}
    assert plan["rallyPoints"] == {"version": 2, "points": []}
    m = plan["mission"]
    assert set(m) >= {"version", "firmwareType", "vehicleType", "cruiseSpeed", "hoverSpeed",
                      "globalPlanAltitudeMode", "plannedHomePosition", "items"}
    assert m["version"] == 2 and m["firmwareType"] == 12 and m["vehicleType"] == 1
    assert m["cruiseSpeed"] == pytest.approx(100.0 * M_PER_FT)
    tr = geo.trajectory
    assert m["plannedHomePosition"] == pytest.approx([tr["lat"][0], tr["lon"][0],
                                                      tr["z"][0] * M_PER_FT])
    items = m["items"]
    for n, it in enumerate(items, start=1):
        assert it["type"] == "SimpleItem" and it["command"] == 16 and it["frame"] == 0
        assert it["autoContinue"] is True and it["doJumpId"] == n
        assert it["params"][:4] == [0, 0, 0, None] and len(it["params"]) == 7
    st = stations_of(geo)
    idx = _station_indices([it["params"][4:6] for it in items], st)
    assert idx[0] == 0 and idx[-1] == len(st["t_s"]) - 1  # the path's start and end
    assert np.all(np.diff(idx) > 0)
    tol = 10.0 / M_PER_FT if tolerance_ft is None else tolerance_ft
    d = polyline_dist(tr["x"], tr["y"], st["x_ft"][idx], st["y_ft"][idx])
    assert d.max() <= tol + FLOAT_TOL
    assert 2 < len(items) < len(tr["t"]) / 4  # the curved path needs some, not all
    alts = np.array([it["params"][6] for it in items])
    np.testing.assert_allclose(alts, st["altitude_ft"][idx] * M_PER_FT, rtol=1e-12)
    assert [it["Altitude"] for it in items] == list(alts)
    # every leg, flown straight with the altitude linear, keeps the minimum clearance
    for a, b in zip(idx[:-1], idx[1:]):
        low = dense_leg_clearance(lambda x, y: hill_ground(geo, x, y), st["x_ft"][a],
                                  st["y_ft"][a], st["altitude_ft"][a], st["x_ft"][b],
                                  st["y_ft"][b], st["altitude_ft"][b])
        assert low >= 0.5 * 30.0 / M_PER_FT - 1e-9


def test_plan_smaller_tolerance_more_waypoints(tmp_path, geo):
    counts = []
    for tol in (50.0, 10.0, 1.0):
        export(geo, "plan", tmp_path / "p.plan", tolerance=tol)
        counts.append(len(json.loads((tmp_path / "p.plan").read_text())["mission"]["items"]))
    assert counts[0] < counts[1] < counts[2]


def test_plan_terrain_frame_is_ardupilot_clearance_in_metres(tmp_path, geo):
    out = tmp_path / "t.plan"
    res = run([_json(tmp_path, geo), "-o", out, "--frame", "terrain", "--clearance", 50.0])
    assert res.exit_code == 0, res.output
    m = _no_nan(out.read_text())["mission"]
    assert m["firmwareType"] == 3
    for it in m["items"]:
        assert it["frame"] == 10 and it["params"][6] == pytest.approx(50.0 * M_PER_FT)
    res = run([_json(tmp_path, geo), "-o", tmp_path / "x.plan", "--frame", "terrain",
               "--firmware", "px4"])
    assert res.exit_code == 2 and "ArduPilot only" in res.output
    assert not (tmp_path / "x.plan").exists()


def test_plan_of_a_replanned_path(tmp_path, popup):
    assert len(popup.plans) == 2
    r = georeference(dataclasses.replace(popup, trajectory=dict(popup.trajectory)))
    tr = r.trajectory
    assert np.any((np.diff(tr["x"]) == 0) & (np.diff(tr["y"]) == 0))  # the repeated sample
    out = tmp_path / "p.plan"
    export(r, "plan", out, tolerance=5.0)
    items = _no_nan(out.read_text())["mission"]["items"]
    ll = [tuple(it["params"][4:6]) for it in items]
    assert all(a != b for a, b in zip(ll, ll[1:]))  # the repeated sample gives one waypoint
    st = stations_of(r)
    idx = _station_indices(ll, st)
    d = polyline_dist(tr["x"], tr["y"], st["x_ft"][idx], st["y_ft"][idx])
    assert d.max() <= 5.0 + FLOAT_TOL


def test_waypoints_file_loads_in_pymavlink_and_matches_the_plan(tmp_path, geo):
    from pymavlink import mavwp

    out = tmp_path / "t.waypoints"
    res = run([_json(tmp_path, geo), "-o", out, "--tolerance", 5.0])
    assert res.exit_code == 0, res.output
    lines = out.read_text().splitlines()
    assert lines[0] == "QGC WPL 110"
    loader = mavwp.MAVWPLoader()
    assert loader.load(str(out)) == len(lines) - 1
    export(geo, "plan", tmp_path / "t.plan", tolerance=5.0)
    items = json.loads((tmp_path / "t.plan").read_text())["mission"]["items"]
    home = loader.wp(0)
    tr = geo.trajectory
    assert (home.seq, home.current, home.frame, home.command) == (0, 1, 0, 16)
    assert home.x == pytest.approx(tr["lat"][0], abs=1e-8)
    assert loader.count() == len(items) + 1
    for k, it in enumerate(items, start=1):
        w = loader.wp(k)
        assert (w.seq, w.current, w.frame, w.command, w.autocontinue) == (k, 0, 0, 16, 1)
        assert w.x == pytest.approx(it["params"][4], abs=1e-8)
        assert w.y == pytest.approx(it["params"][5], abs=1e-8)
        assert w.z == pytest.approx(it["params"][6], abs=1e-3)


def test_douglas_peucker_3d_guarantee_on_a_wiggly_path():
    rng = np.random.default_rng(0)
    s = np.linspace(0.0, 10.0, 400)
    x, y = s + 0.02 * rng.standard_normal(400), np.sin(s) + 0.02 * rng.standard_normal(400)
    h = np.cos(3 * s) + 0.02 * rng.standard_normal(400)
    for tol, vtol in ((0.01, 0.05), (0.1, 0.1), (0.5, 0.02)):
        idx = douglas_peucker_3d(x, y, h, tol, vtol)
        assert idx[0] == 0 and idx[-1] == 399
        assert polyline_dist(x, y, x[idx], y[idx]).max() <= tol + FLOAT_TOL
        for a, b in zip(idx[:-1], idx[1:]):  # vertical: the leg's altitude at each station
            d = np.array([b - a, 0])
            px, py = x[a:b + 1] - x[a], y[a:b + 1] - y[a]
            dx, dy = x[b] - x[a], y[b] - y[a]
            u = np.clip((px * dx + py * dy) / (dx * dx + dy * dy), 0, 1)
            assert np.abs(h[a:b + 1] - (h[a] + u * (h[b] - h[a]))).max() <= vtol + FLOAT_TOL
            assert d[0] > 0
    assert list(douglas_peucker_3d([0, 1, 2, 3], [0, 0, 0, 0], [0, 1, 2, 3], 1e-6, 1e-6)) == [
        0, 3]  # a straight climbing line


def test_an_unsafe_leg_is_refused():
    from tfopt.outputs.waypoints import UnsafeLegError, check_legs, select
    from tfopt.scenario.ground import RawGround

    ground = RawGround(0.0, np.array([[0.0, 50.0, 100.0, 100.0]]), None, "m")  # a 100 m hill
    x, y = np.zeros(101), np.linspace(0.0, 100.0, 101)
    h = np.full(101, 120.0)  # 20 m over the top at y = 50: below a 30 m minimum there
    with pytest.raises(UnsafeLegError, match="of the 30 clearance") as err:
        check_legs(ground, x, y, h, np.arange(101), 30.0, "test")
    # the bound is below the true 20 m by at most the hill's curvature bound (2 H / w) over
    # the sampling step: 2 * (sqrt(w) / 20)^2 / 8
    low = float(str(err.value).split("keeps only ")[1].split()[0])
    assert 20.0 - 2.0 * 0.5 ** 2 / 8 - 1e-3 <= low <= 20.0
    with pytest.raises(UnsafeLegError,
                       match=r"the leg from station \d+ to \d+ keeps only 2\d\.\d{3} of the 30"):
        select(ground, x, y, h, 1.0, 1.0, 30.0)
    bound = check_legs(ground, x, y, h + 10.1, np.arange(101), 30.0, "test")
    assert 30.1 - 2.0 * 0.5 ** 2 / 8 - 1e-3 <= bound <= 30.1


def test_a_result_whose_dem_is_gone_is_refused(tmp_path, geo):
    data = json.loads(geo.to_json())
    data["scenario"]["terrain"]["dem"] = str(tmp_path / "gone.tif")
    src = tmp_path / "r.json"
    src.write_text(json.dumps(data))
    res = run([src, "-o", tmp_path / "o.plan"])
    assert res.exit_code == 2 and "clearance cannot be checked" in res.output, res.output
    assert sorted(p.name for p in tmp_path.iterdir()) == ["r.json"]


# -- refusals -----------------------------------------------------------------------------

def _json(tmp_path, result, name="r.json"):
    p = tmp_path / name
    if not p.exists():
        result.to_json(p)
    return p


@pytest.mark.parametrize("fmt", ["geojson", "kml", "plan"])
def test_not_georeferenced_is_refused(tmp_path, plain, fmt):
    src = _json(tmp_path, plain)
    out = tmp_path / f"o.{fmt}"
    res = run([src, "-o", out, "--format", fmt])
    assert res.exit_code == 2
    assert str(src) in res.output and "not georeferenced" in res.output
    with pytest.raises(ExportError, match="not georeferenced"):
        export(plain, fmt, out)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["r.json"]


BAD = [
    (["--format", "shp"], "o.shp", "csv, geojson, kml, plan, waypoints"),
    ([], "o.xyz", "csv, geojson, kml, plan, waypoints"),
    (["--tolerance", 0.0], "o.plan", "tolerance 0: must be finite and > 0"),
    (["--tolerance", -5.0], "o.plan", "tolerance -5"),
    (["--tolerance", "nan"], "o.plan", "tolerance nan"),
    (["--clearance", -1.0], "o.plan", "clearance -1"),
    (["--frame", "agl"], "o.plan", "amsl, terrain"),
    (["--firmware", "inav"], "o.plan", "px4, ardupilot"),
    (["--tolerance", 5.0], "o.csv", "--tolerance: not used by --format csv"),
    (["--start-time", "yesterday"], "o.kml", "not an ISO 8601 time"),
    (["--start-time", "2000-01-01T00:00:00"], "o.kml", "time zone"),
]


@pytest.mark.parametrize("args, name, needle", BAD, ids=[b[2][:24] for b in BAD])
def test_bad_options_exit_2_and_write_nothing(tmp_path, geo, args, name, needle):
    src = _json(tmp_path, geo)
    res = run([src, "-o", tmp_path / name, *args])
    assert res.exit_code == 2 and needle in res.output, res.output
    assert sorted(p.name for p in tmp_path.iterdir()) == ["r.json"]


def test_api_refusals(tmp_path, geo):
    with pytest.raises(ExportError, match="csv, geojson, kml, plan, waypoints"):
        export(geo, "gpx", tmp_path / "o.gpx")
    with pytest.raises(ExportError, match="csv takes no option tolerance"):
        export(geo, "csv", tmp_path / "o.csv", tolerance=1.0)
    with pytest.raises(ExportError, match="does not exist"):
        export(geo, "csv", tmp_path / "no" / "o.csv")
    assert list(tmp_path.iterdir()) == []
    assert FORMAT_NAMES == ("csv", "geojson", "kml", "plan", "waypoints")


def test_missing_or_bad_result_file(tmp_path):
    res = run([tmp_path / "nope.json", "-o", tmp_path / "o.csv"])
    assert res.exit_code == 2 and "nope.json: file not found" in res.output
    bad = tmp_path / "bad.json"
    bad.write_text("{}")
    res = run([bad, "-o", tmp_path / "o.csv"])
    assert res.exit_code == 2 and "not a tfopt result" in res.output
    assert sorted(p.name for p in tmp_path.iterdir()) == ["bad.json"]


# -- animation ----------------------------------------------------------------------------

def test_animation_writes_a_gif_with_the_frames_asked(tmp_path, popup):
    out = tmp_path / "a.gif"
    animate(popup, out, fps=10, frames=12)
    with Image.open(out) as im:
        assert im.format == "GIF" and im.n_frames == 12
        assert im.info["duration"] == 100
    with pytest.raises(ValueError, match="gif"):
        animate(popup, tmp_path / "a.png")
    with pytest.raises(ValueError, match="frames"):
        animate(popup, tmp_path / "b.gif", frames=1)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.gif"]
