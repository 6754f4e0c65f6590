"""Flying a plan closed-loop in JSBSim (tfopt.flight).

The guidance laws are checked against closed forms: Park, Deyst and How's L1 command on a
circle is exactly V^2 / R (their paper, AIAA GNC 2004, sec. II), a level coordinated turn
banks atan(a / g). The flights are short (60-90 s) plans over flat terrain flown by JSBSim's
c172x; their tolerances are the errors measured with the shipped gains (stated at each
constant) with a margin, small against what they guard (a light aircraft tracking a path).
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from tfopt.flight import ENVELOPES, Flight, FlightError, FlightPlan, fly
from tfopt.flight import guidance as gd
from tfopt.flight.sim import LocalMapping, check_plan

V_M_S = 45.0  # 87 KEAS at 300 m: inside the c172x's 53-105 KEAS
GROUND_M = 100.0
ALTITUDE_M = 400.0
WIND_NE_M_S = (-6.0, 8.0)  # 10 m/s, about a fifth of the airspeed

# Measured with the shipped gains (worst of the four flights below, JSBSim 1.3.3): cross-track
# rms 0.36 m, max 1.47 m (the arc's entry from a wings-level start); altitude error max
# 0.18 m; flown time within 0.06 s of the plan's; airspeed within 0.05 m/s; the arc's steady
# bank 0.16 deg under atan(V^2 / (g R)). The tolerances are 2-5 times those: a change that
# doubles an error fails, JSBSim's step-to-step noise does not.
CROSS_TRACK_RMS_TOL_M = 1.0
CROSS_TRACK_MAX_TOL_M = 3.0  # a quarter of the c172's 11 m wingspan
ALTITUDE_MAX_TOL_M = 1.0  # against a 30 m clearance
FLOWN_TIME_TOL_S = 0.5
AIRSPEED_TOL_M_S = 0.5
ARC_BANK_TOL_DEG = 0.5
# The 4 deg climb: altitude error max 1.4 m (the pull-up and the level-off), cross-track
# max 1.6 m (pitch and power changes yaw and roll a propeller aircraft), airspeed within
# 0.6 m/s.
CLIMB_ALTITUDE_TOL_M = 3.5
CLIMB_AIRSPEED_TOL_M_S = 1.5


def flat(height_m):
    def terrain(x, y):
        return np.full(np.shape(x), height_m, dtype=float)
    return terrain


def steady(north, east):
    def wind(x, y):
        return np.full(np.shape(x), north), np.full(np.shape(x), east)
    return wind


def times_along(x, y, wind_ne):
    """Plan times along a polyline flown at V_M_S through a steady wind: the ground speed
    along a track chi is w_along + sqrt(V^2 - w_cross^2)."""
    chi = np.arctan2(np.gradient(y), np.gradient(x))
    wn, we = wind_ne
    along = wn * np.cos(chi) + we * np.sin(chi)
    cross = -wn * np.sin(chi) + we * np.cos(chi)
    gs = along + np.sqrt(V_M_S**2 - cross**2)
    ds = np.hypot(np.diff(x), np.diff(y))
    return np.concatenate([[0.0], np.cumsum(ds * 2.0 / (gs[1:] + gs[:-1]))])


def straight_plan(wind_ne=(0.0, 0.0), duration_s=75.0, heading_deg=30.0):
    s = np.linspace(0.0, V_M_S * duration_s, 300)
    h = math.radians(heading_deg)
    x, y = s * math.cos(h), s * math.sin(h)
    return FlightPlan(t=times_along(x, y, wind_ne), x_north=x, y_east=y,
                      altitude=np.full(s.size, ALTITUDE_M), speed=V_M_S,
                      terrain=flat(GROUND_M), wind=steady(*wind_ne), min_clearance_m=30.0)


ARC_RADIUS_M = 1500.0


def arc_plan(wind_ne=(0.0, 0.0), duration_s=75.0):
    """A right turn of radius ARC_RADIUS_M from heading north (bank 7.8 deg in still air)."""
    th = np.linspace(0.0, V_M_S * duration_s / ARC_RADIUS_M, 600)
    x, y = ARC_RADIUS_M * np.sin(th), ARC_RADIUS_M * (1.0 - np.cos(th))
    return FlightPlan(t=times_along(x, y, wind_ne), x_north=x, y_east=y,
                      altitude=np.full(th.size, ALTITUDE_M), speed=V_M_S,
                      terrain=flat(GROUND_M), wind=steady(*wind_ne), min_clearance_m=30.0)


# --- guidance: closed forms ---------------------------------------------------------------


@pytest.mark.parametrize("radius_m, l1_m, speed", [(1500.0, 200.0, 45.0), (300.0, 150.0, 30.0),
                                                   (50.0, 99.0, 20.0)])
def test_l1_on_a_circle_commands_the_centripetal_acceleration(radius_m, l1_m, speed):
    """On the circle, moving along it, with the reference point on it at chord L1:
    a = 2 V^2 sin(eta) / L1 = V^2 / R (Park et al. 2004)."""
    half_angle = math.asin(l1_m / (2.0 * radius_m))  # the chord subtends 2 * this
    # aircraft at angle 0 on a clockwise circle about (0, R) (x north, y east): at the
    # origin, flying north, the centre to the right
    ref = (radius_m * math.sin(2.0 * half_angle), radius_m * (1.0 - math.cos(2.0 * half_angle)))
    eta = gd.eta_to(speed, 0.0, ref[0], ref[1])
    assert eta == pytest.approx(half_angle, rel=1e-12)
    assert gd.l1_lateral_accel(eta, speed, l1_m) == pytest.approx(speed**2 / radius_m,
                                                                  rel=1e-12)


def test_l1_point_on_a_sampled_circle():
    """Path.l1_point on a 3600-sided polygon of radius R: the command is V^2 / R to within
    what the polygon's sagitta does to eta: R (1 - cos(pi / 3600)) = 0.6 mm inside the
    circle at L1 = 200 m moves eta by 3e-6 rad of its 0.067, a relative 5e-5."""
    R, l1, V = 1500.0, 200.0, 45.0
    th = np.linspace(0.0, 2.0 * math.pi, 3601)
    x, y = R * np.sin(th), R * (1.0 - np.cos(th))
    path = gd.Path.from_samples(th, x, y, np.zeros_like(th))
    for k in (100, 1000, 2500):
        px, py = x[k], y[k]
        vx, vy = V * math.cos(th[k]), V * math.sin(th[k])  # along the clockwise circle
        s, cross = path.nearest(px, py, path.s[k], 50.0)
        assert s == pytest.approx(path.s[k], abs=1e-6) and abs(cross) < 1e-6
        rx, ry = path.l1_point(px, py, s, l1)
        assert math.hypot(rx - px, ry - py) == pytest.approx(l1, rel=1e-9)
        a = gd.l1_lateral_accel(gd.eta_to(vx, vy, rx - px, ry - py), V, l1)
        assert a == pytest.approx(V**2 / R, rel=1e-4)


def test_bank_of_a_coordinated_turn():
    """phi = atan(a / g), clipped to the limit, signed as the acceleration."""
    limit = math.radians(30.0)
    for a in (0.0, 1.0, -2.5, 5.0):
        assert gd.bank_for_accel(a, limit) == pytest.approx(math.atan(a / gd.G_M_S2), abs=1e-15)
    assert gd.bank_for_accel(50.0, limit) == limit
    assert gd.bank_for_accel(-50.0, limit) == -limit


def test_eta_is_positive_to_the_right():
    """x north, y east: flying north, a point to the east is to the right."""
    assert gd.eta_to(1.0, 0.0, 1.0, 1.0) == pytest.approx(math.pi / 4)
    assert gd.eta_to(1.0, 0.0, 1.0, -1.0) == pytest.approx(-math.pi / 4)
    assert gd.eta_to(0.0, 1.0, -1.0, 0.0) == pytest.approx(math.pi / 2)  # east, north-west


def test_straight_line_geometry():
    """A straight path north: the nearest point, its signed cross-track, the L1 point at
    sqrt(L1^2 - d^2) ahead, and beyond the end the extended last segment."""
    path = gd.Path.from_samples([0, 1, 2], [0.0, 100.0, 200.0], [0.0, 0.0, 0.0],
                                [0.0, 10.0, 20.0])
    s, cross = path.nearest(50.0, 30.0, 50.0, 100.0)
    assert (s, cross) == pytest.approx((50.0, 30.0))
    assert path.nearest(50.0, -30.0, 50.0, 100.0)[1] == pytest.approx(-30.0)
    assert path.l1_point(50.0, 30.0, s, 50.0) == pytest.approx((90.0, 0.0))
    assert path.nearest(260.0, 5.0, 200.0, 100.0)[0] == pytest.approx(260.0)  # past the end
    assert path.l1_point(260.0, 0.0, 260.0, 50.0) == pytest.approx((310.0, 0.0))
    assert path.altitude_at(150.0) == pytest.approx(15.0)
    assert path.slope_at(100.0, 20.0) == pytest.approx(0.1)


def test_flight_path_command_follows_the_profile():
    """On the profile the command is its slope; off it the error closes in tau; clipped."""
    up, down = math.radians(7.0), math.radians(8.0)
    assert gd.flight_path_command(100.0, 100.0, 0.05, 45.0, 3.0, up, down) == pytest.approx(
        math.atan(0.05))
    below = gd.flight_path_command(90.0, 100.0, 0.0, 45.0, 3.0, up, down)
    assert below == pytest.approx(10.0 / (45.0 * 3.0))
    assert gd.flight_path_command(0.0, 100.0, 0.0, 45.0, 3.0, up, down) == up
    assert gd.flight_path_command(200.0, 100.0, 0.0, 45.0, 3.0, up, down) == -down


def test_pi_step_freezes_its_integral_when_saturated():
    out, i = gd.pi_step(1.0, 0.0, 0.1, 1.0, 0.5, 0.0, -1.0, 1.0)
    assert (out, i) == pytest.approx((0.6, 0.5))
    out, i = gd.pi_step(1.0, 5.0, 0.1, 1.0, 0.5, 0.0, -1.0, 1.0)  # saturated high
    assert (out, i) == (1.0, 5.0)
    out, i = gd.pi_step(-1.0, 5.0, 0.1, 1.0, 0.5, 0.0, -1.0, 1.0)  # coming back: integrates
    assert i == 4.5


def test_backlash_inverse_moves_jsbsim_hysteresis_to_the_desired_value():
    """Against FGActuator::Hysteresis (JSBSim src/models/flight_control/FGActuator.cpp):
    the output holds until the input is width/2 past it."""
    width = 0.1

    def hysteresis(inp, prev):
        if inp > prev:
            return max(prev, inp - 0.5 * width)
        if inp < prev:
            return min(prev, inp + 0.5 * width)
        return prev

    actual = state = 0.0
    for desired in (0.02, 0.3, 0.29, -0.4, -0.4, 0.0, 0.01):
        inp, state = gd.backlash_inverse(desired, state, width)
        actual = hysteresis(inp, actual)
        assert actual == pytest.approx(desired, abs=1e-15)
        assert state == pytest.approx(actual, abs=1e-15)
    # without it, small commands are lost in the backlash
    assert hysteresis(0.02, 0.0) == 0.0


# --- frames and the envelope --------------------------------------------------------------


def test_local_mapping_is_exactly_inverse_and_true_to_distance():
    """Round trip to 1 um; a 10 km displacement east or north at 45 deg has WGS 84 geodesic
    length 10 km to 1e-4 (pyproj.Geod) and the right azimuth to 0.1 deg."""
    from pyproj import Geod

    m = LocalMapping(1000.0, -2000.0, 45.0, 7.0)
    lat, lon = m.latlon(np.array([1000.0, 11000.0, 1000.0, -5000.0]),
                        np.array([-2000.0, -2000.0, 8000.0, 3000.0]))
    assert (lat[0], lon[0]) == (45.0, 7.0)
    x, y = m.xy(lat, lon)
    assert np.allclose(x, [1000.0, 11000.0, 1000.0, -5000.0], atol=1e-6)
    assert np.allclose(y, [-2000.0, -2000.0, 8000.0, 3000.0], atol=1e-6)
    assert m.point_xy(lat[3], lon[3]) == pytest.approx((x[3], y[3]), abs=1e-9)
    geod = Geod(ellps="WGS84")
    for k, azimuth in ((1, 0.0), (2, 90.0)):
        az, _, dist = geod.inv(lon[0], lat[0], lon[k], lat[k])
        assert dist == pytest.approx(1e4, rel=1e-4)
        assert az == pytest.approx(azimuth, abs=0.1)


def test_a_plan_below_the_envelope_is_refused():
    """1.3 x the c172x's 40.6 KEAS stall is 53 KEAS: 25 m/s at 400 m is 48 KEAS."""
    plan = straight_plan()
    slow = FlightPlan(**{**plan.__dict__, "speed": 25.0})
    with pytest.raises(FlightError, match=r"below the c172x's minimum of 53 KEAS"):
        fly(slow)
    fast = FlightPlan(**{**plan.__dict__, "speed": 60.0})  # 114 KEAS
    with pytest.raises(FlightError, match=r"above the c172x's cruise limit of 105 KEAS"):
        fly(fast)


def test_a_climb_beyond_the_aircraft_is_refused_or_flagged():
    """A sustained 10 deg climb at 87 KEAS (7.8 m/s); the c172x trims at most 6.6 deg there."""
    plan = straight_plan(duration_s=60.0)
    s = np.hypot(plan.x_north, plan.y_east)
    steep = FlightPlan(**{**plan.__dict__,
                          "altitude": ALTITUDE_M + s * math.tan(math.radians(10.0))})
    problems, _ = check_plan(steep, ENVELOPES["c172x"], "c172x")
    assert len(problems) == 1 and "climbs at most" in problems[0]
    with pytest.raises(FlightError, match="climbs at most"):
        fly(steep)
    flown = fly(steep, refuse_infeasible=False)
    assert any("flown although beyond" in f for f in flown.summary["flags"])
    assert flown.summary["altitude_error_max_m"] > 50.0  # it could not keep up


def test_the_climb_table_is_the_models():
    """ENVELOPES' c172x climb at 70 KEAS, 1000 ft (7.08 deg) against JSBSim's trim: 0.3 deg
    less trims, 0.3 deg more does not (the table was measured so)."""
    import jsbsim

    from tfopt.flight.sim import _jsbsim_logger, _new_fdm

    def trims(gamma_deg):
        fdm = _new_fdm("c172x", 1.0 / 120.0)
        for name, value in (("ic/h-sl-ft", 1000.0), ("ic/terrain-elevation-ft", 0.0),
                            ("ic/ve-kts", 70.0), ("ic/gamma-deg", gamma_deg)):
            fdm[name] = value
        fdm.run_ic()
        fdm["propulsion/set-running"] = -1
        try:
            fdm.do_trim(1)
            return True
        except jsbsim.TrimFailureError:
            return False

    table = math.degrees(ENVELOPES["c172x"].max_climb_rad(70.0, 1000.0))
    assert table == pytest.approx(7.08)
    previous = jsbsim.get_logger()
    jsbsim.set_logger(_jsbsim_logger())
    try:
        assert trims(table - 0.3) and not trims(table + 0.3)
    finally:
        jsbsim.set_logger(previous)


# --- flights ------------------------------------------------------------------------------


def check_tracking(flight: Flight, plan: FlightPlan):
    s = flight.summary
    assert s["outcome"] == "end" and s["trim"] == "full", s["flags"]
    assert s["cross_track_rms_m"] < CROSS_TRACK_RMS_TOL_M
    assert s["cross_track_max_m"] < CROSS_TRACK_MAX_TOL_M
    assert s["altitude_error_max_m"] < ALTITUDE_MAX_TOL_M
    assert s["min_agl_m"] > ALTITUDE_M - GROUND_M - ALTITUDE_MAX_TOL_M
    assert s["flown_time_s"] == pytest.approx(s["planned_time_s"], abs=FLOWN_TIME_TOL_S)
    assert s["flags"] == []
    tr = flight.trajectory
    assert np.allclose(tr["agl"], tr["altitude"] - GROUND_M)
    assert np.abs(tr["airspeed"] - V_M_S).max() < AIRSPEED_TOL_M_S
    assert tr["t"][0] == 0.0 and np.all(np.diff(tr["t"]) > 0)


@pytest.mark.parametrize("wind", [(0.0, 0.0), WIND_NE_M_S], ids=["still", "wind"])
def test_straight_flight(wind):
    plan = straight_plan(wind)
    flight = fly(plan)
    check_tracking(flight, plan)
    assert flight.summary["max_bank_deg"] < 2.0


@pytest.mark.parametrize("wind", [(0.0, 0.0), WIND_NE_M_S], ids=["still", "wind"])
def test_turning_flight(wind):
    plan = arc_plan(wind)
    flight = fly(plan)
    check_tracking(flight, plan)
    if wind == (0.0, 0.0):
        tr = flight.trajectory
        steady_turn = tr["t"] > 30.0
        bank = np.degrees(math.atan(V_M_S**2 / (gd.G_M_S2 * ARC_RADIUS_M)))
        assert np.mean(tr["bank_deg"][steady_turn]) == pytest.approx(bank, abs=ARC_BANK_TOL_DEG)


def test_a_georeferenced_plan_is_flown_where_it_lies():
    """With ``latlon`` the aircraft starts at the plan's first point's latitude and longitude
    (36.5 N here, where east distances shrink by cos(lat)) and tracks as on the equator; the
    reported lat/lon are the plan's own mapping of the flown x, y."""
    where = LocalMapping(0.0, 0.0, 36.5, -84.3)
    plan = FlightPlan(**{**arc_plan().__dict__, "latlon": where.latlon})
    flight = fly(plan)
    check_tracking(flight, plan)
    assert flight.summary["reference_latlon"] == [36.5, -84.3]
    tr = flight.trajectory
    lat, lon = where.latlon(tr["x"], tr["y"])
    assert np.array_equal(tr["lat"], lat) and np.array_equal(tr["lon"], lon)


def test_an_untrimmable_start_is_flagged():
    """112 KEAS at 9000 ft is beyond the c172x's full throttle: refused, or flown from an
    untrimmed start that says so."""
    plan = straight_plan(duration_s=20.0)
    high = FlightPlan(**{**plan.__dict__, "altitude": np.full(plan.t.size, 2743.0),
                         "terrain": flat(2400.0), "speed": 66.0})
    with pytest.raises(FlightError, match="cruise limit"):
        fly(high)
    flight = fly(high, refuse_infeasible=False)
    assert flight.summary["trim"] == "none"
    assert any("trim failed" in f and "udot" in f for f in flight.summary["flags"])


def test_climbing_flight():
    """A 4 deg climb (3.1 m/s; the c172x sustains 6.4 deg there) between level legs."""
    plan = straight_plan(duration_s=75.0)
    s = np.hypot(plan.x_north, plan.y_east)
    profile = ALTITUDE_M + np.clip(s - 900.0, 0.0, 1350.0) * math.tan(math.radians(4.0))
    climb = FlightPlan(**{**plan.__dict__, "altitude": profile})
    assert check_plan(climb, ENVELOPES["c172x"], "c172x") == ([], [])
    flight = fly(climb)
    summary, tr = flight.summary, flight.trajectory
    assert summary["outcome"] == "end" and summary["flags"] == []
    assert summary["altitude_error_max_m"] < CLIMB_ALTITUDE_TOL_M
    assert summary["cross_track_max_m"] < CROSS_TRACK_MAX_TOL_M
    assert np.abs(tr["airspeed"] - V_M_S).max() < CLIMB_AIRSPEED_TOL_M_S
    assert tr["altitude"][-1] == pytest.approx(profile[-1], abs=CLIMB_ALTITUDE_TOL_M)


def test_a_flight_into_rising_ground_stops_at_the_crash(tmp_path, monkeypatch):
    """The plan holds 400 m while the ground rises through it: flagged before, stopped at
    the contact, reported as a crash; nothing written to the working directory."""
    monkeypatch.chdir(tmp_path)
    plan = straight_plan(duration_s=60.0)

    def ramp(x, y):
        return GROUND_M + np.clip(np.hypot(x, y) - 1000.0, 0.0, None) * 0.2
    rising = FlightPlan(**{**plan.__dict__, "terrain": ramp})
    flight = fly(rising)
    s = flight.summary
    assert s["outcome"] == "crash"
    assert any(f.startswith("CRASH") for f in s["flags"])
    assert any("the plan itself" in f for f in s["flags"])
    assert s["flown_time_s"] < s["planned_time_s"]
    assert flight.trajectory["agl"][-1] < 2.0  # a gear or the airframe touched
    # ground reached at 1000 + 300 / 0.2 m along the track
    assert np.hypot(flight.trajectory["x"][-1], flight.trajectory["y"][-1]) == pytest.approx(
        2500.0, abs=50.0)
    assert list(tmp_path.iterdir()) == []


def test_flight_json(tmp_path):
    plan = straight_plan(duration_s=20.0)
    flight = fly(plan)
    out = tmp_path / "flight.json"
    text = flight.to_json(out)
    data = json.loads(out.read_text())
    assert json.loads(text) == data
    assert data["summary"]["planned_cost"] is None  # NaN: no cost given
    assert set(data["trajectory"]) == {"t", "x", "y", "altitude", "agl", "bank_deg",
                                       "airspeed", "load_factor", "cross_track",
                                       "altitude_error"}
    assert len(data["trajectory"]["t"]) == len(flight.trajectory["t"])
    assert data["plan"]["x"] == plan.x_north.tolist()
    flight.plot(tmp_path / "flight.png")
    assert (tmp_path / "flight.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_plan_from_a_result():
    """A tfopt Result in feet: SI arrays, the terrain and wind of the scenario, the altitude
    z + clearance, the running cost (1 - K) + K g."""
    from tfopt.result import Result

    from .conftest import PAPER_HILL

    scenario = {**PAPER_HILL, "wind": {"uniform": [10.0, -5.0]}}
    t = np.linspace(0.0, 16.0, 50)
    x = np.full(t.size, 500.0)
    y = 1800.0 - 100.0 * t
    z = 300.0 * np.exp(-((x - 500.0) ** 2 + (y - 1000.0) ** 2) / 1.0e5)
    result = Result(True, "", 12.5, 16.0, 0.0, 0.0, -90.0,
                    {"t": t, "x": x, "y": y, "z": z}, [], {}, scenario)
    plan = FlightPlan.from_result(result, clearance_m=30.0)
    ft = 0.3048
    assert plan.speed == pytest.approx(100.0 * ft)
    assert np.allclose(plan.x_north, x * ft) and np.allclose(plan.y_east, y * ft)
    assert np.allclose(plan.altitude, z * ft + 30.0)
    assert np.allclose(plan.terrain(plan.x_north, plan.y_east), z * ft)
    wn, we = plan.wind(plan.x_north[:3], plan.y_east[:3])
    assert np.allclose(wn, 10.0 * ft) and np.allclose(we, -5.0 * ft)
    assert np.allclose(plan.cost_rate(plan.x_north, plan.y_east, t), 0.99 + 0.01 * z)
    assert plan.planned_cost == 12.5 and plan.min_clearance_m == 15.0 and plan.latlon is None
