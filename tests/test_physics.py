"""The fields' derivatives and the EOMs against finite differences and their definitions."""

import math

import numpy as np
import pytest
from scipy.interpolate import RectBivariateSpline

from tfopt.core.eom import EOM_SIMPLIFIED, EOM_TANGENT, airspeed, velocity
from tfopt.core.fields import VORTEX_CORE, make_fields, terrain, threat_penalty, wind
from tfopt.core.pieces import piecewise_from_spline
from tfopt.core.spline import bicubic_eval

FD_STEP = 1e-4
FD_RTOL = 1e-6  # central differences with h = 1e-4 on fields of scale ~ 100

FIELDS = make_fields(
    base=12.0,
    hills=[[500, 1000, 300, 1e5], [200, 300, -80, 4e4]],
    threats=[[600, 100, 400, 2e4, -14.1, 14.1]],
    wind_uniform=(3.0, -2.0),
    wind_gradient=((0.001, -0.002), (0.0005, 0.003)),
    vortices=[[500, 1000, 20, 5e5, 1.0], [100, 200, 5, 1e5, -1.0]],
)
POINTS = np.random.default_rng(1).uniform([0, 0], [1000, 2000], size=(20, 2))


def central(fun, x, y, k):
    h = FD_STEP * 100
    if k == 0:
        return (np.array(fun(x + h, y)) - np.array(fun(x - h, y))) / (2 * h)
    return (np.array(fun(x, y + h)) - np.array(fun(x, y - h))) / (2 * h)


def close(a, b, scale):
    np.testing.assert_allclose(a, b, rtol=0, atol=FD_RTOL * scale)


@pytest.mark.parametrize("x, y", POINTS)
def test_terrain_derivatives(x, y):
    f = terrain(x, y, FIELDS)
    dx = central(lambda a, b: terrain(a, b, FIELDS), x, y, 0)
    dy = central(lambda a, b: terrain(a, b, FIELDS), x, y, 1)
    close([f[1], f[3], f[4]], [dx[0], dx[1], dx[2]], 1.0)
    close([f[2], f[4], f[5]], [dy[0], dy[1], dy[2]], 1.0)


@pytest.mark.parametrize("x, y", POINTS)
def test_wind_and_threat_derivatives(x, y):
    w = wind(x, y, FIELDS)
    close([w[2], w[4]], central(lambda a, b: wind(a, b, FIELDS)[:2], x, y, 0), 1.0)
    close([w[3], w[5]], central(lambda a, b: wind(a, b, FIELDS)[:2], x, y, 1), 1.0)
    t = 3.0
    p = threat_penalty(x, y, t, FIELDS)
    close(p[1], central(lambda a, b: threat_penalty(a, b, t, FIELDS)[0], x, y, 0), 1.0)
    close(p[2], central(lambda a, b: threat_penalty(a, b, t, FIELDS)[0], x, y, 1), 1.0)
    h = 1e-3
    pt = (threat_penalty(x, y, t + h, FIELDS)[0] - threat_penalty(x, y, t - h, FIELDS)[0]) / (2 * h)
    close(p[3], pt, 1.0)


def test_vortex_sense_on_the_map():
    """Clockwise on a north-up map: north of the centre the wind blows east."""
    cw = make_fields(vortices=[[0, 0, 10, 1e4, 1.0]])
    ccw = make_fields(vortices=[[0, 0, 10, 1e4, -1.0]])
    u, v = wind(50.0, 0.0, cw)[:2]
    assert u == pytest.approx(0.0, abs=1e-12) and v > 0
    u, v = wind(0.0, 50.0, cw)[:2]  # east of the centre: blows south
    assert u < 0 and v == pytest.approx(0.0, abs=1e-12)
    assert wind(50.0, 0.0, ccw)[1] < 0
    # tangential speed strength * exp(-r^2 / area), times the documented core factor
    core = VORTEX_CORE * math.sqrt(1e4)
    want = 10 * math.exp(-2500 / 1e4) * 50 / math.hypot(50, core)
    assert math.hypot(*wind(30.0, 40.0, cw)[:2]) == pytest.approx(want, rel=1e-12)


@pytest.mark.parametrize("eom", [EOM_TANGENT, EOM_SIMPLIFIED])
def test_eom_flies_at_the_airspeed(eom):
    rng = np.random.default_rng(2)
    for _ in range(50):
        psi, fx, fy = rng.uniform(-math.pi, math.pi), *rng.normal(0, 0.8, 2)
        u, v = rng.normal(0, 10, 2)
        xd, yd = velocity(eom, 100.0, psi, fx, fy, u, v)
        assert airspeed(eom, xd, yd, u, v, fx, fy) == pytest.approx(100.0, rel=1e-12)


def test_tangent_plane_heading_is_measured_in_the_plane():
    """On a slope f = 0.5 x, heading 0 climbs the slope at V, so the ground speed is V/A1."""
    xd, yd = velocity(EOM_TANGENT, 100.0, 0.0, 0.5, 0.0, 0.0, 0.0)
    assert xd == pytest.approx(100 / math.sqrt(1.25)) and yd == pytest.approx(0.0)
    xd, yd = velocity(EOM_TANGENT, 100.0, math.pi / 2, 0.5, 0.0, 0.0, 0.0)
    assert xd == pytest.approx(0.0, abs=1e-12) and yd == pytest.approx(100.0)


def test_bicubic_spline_matches_scipy():
    rng = np.random.default_rng(3)
    x = np.linspace(0, 700, 15)
    y = np.linspace(-100, 900, 21)
    z = rng.normal(0, 50, (15, 21))
    spl = RectBivariateSpline(x, y, z, kx=3, ky=3, s=0)
    bx, by, c = piecewise_from_spline(spl)
    pts = np.vstack([rng.uniform([0, -100], [700, 900], size=(40, 2)), [[0, -100], [700, 900]],
                     np.column_stack([x[3:7], y[5:9]])])  # corners and knots too
    for px, py in pts:
        got = bicubic_eval(bx, by, c, px, py)
        want = [spl(px, py, dx=a, dy=b)[0, 0] for a, b in
                [(0, 0), (1, 0), (0, 1), (2, 0), (1, 1), (0, 2)]]
        np.testing.assert_allclose(got, want, rtol=1e-10, atol=1e-9)


def test_sincos_is_the_library_s_sin_and_cos_to_about_an_ulp():
    from numba import njit

    from tfopt.core.trig import REDUCED_RANGE, sincos

    @njit
    def both(x):
        s, c = np.empty(x.size), np.empty(x.size)
        for i in range(x.size):
            s[i], c[i] = sincos(x[i])
        return s, c

    rng = np.random.default_rng(3)
    x = np.concatenate([rng.uniform(-4, 4, 200_000), rng.uniform(-200, 200, 200_000),
                        np.arange(-64, 65) * (math.pi / 4),  # the reduction's boundaries
                        [0.0, 1e-300, 5e-9, REDUCED_RANGE * 0.999, REDUCED_RANGE * 3]])
    s, c = both(x)
    # within an ulp of 1 (2.2e-16) everywhere ...
    assert np.max(np.abs(s - np.sin(x))) <= 2.0 ** -52
    assert np.max(np.abs(c - np.cos(x))) <= 2.0 ** -52
    # ... and within an ulp of the result where no reduction is needed
    r = rng.uniform(-math.pi / 4, math.pi / 4, 200_000)
    s, c = both(r)
    assert np.max(np.abs(s - np.sin(r)) / np.spacing(np.abs(np.sin(r)))) <= 1
    assert np.max(np.abs(c - np.cos(r)) / np.spacing(np.cos(r))) <= 1
    assert all(math.isnan(v) for v in both(np.array([math.nan, math.inf]))[0])
