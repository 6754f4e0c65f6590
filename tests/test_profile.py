"""The vertical profile (tfopt.flight.profile) against closed forms and its own constraints.

Closed form over a knife-edge ridge of height H on flat ground (small-angle model of the LP:
curvature d2h/ds2 bounded by (n - 1) g / V^2): a pull-up parabola at n_max until the climb
angle, a straight climb at gamma_max, a push-over at n_min, peak H + min_clearance; half-width
2 tan(gamma) / k + (H - tan(gamma)^2 / k) / tan(gamma) with k = (n_max - 1) g / V^2 (V 50 m/s,
n 0..2, gamma 20 deg, H 100 m: 367.5 m).
"""

import math

import numpy as np
import pytest

from tfopt.flight.kinematics import G_M_S2
from tfopt.flight.profile import Limits, ProfileError, vertical_profile
from tfopt.scenario.ground import RawDem, RawGround

V = 50.0
RIDGE_M = 100.0
C_MIN = 30.0
GAMMA_DEG = 20.0


def strip(cell, height_at):
    """A DEM strip along x (north): rows every ``cell`` m, heights ``height_at(x)``."""
    xs = np.arange(-1500.0, 1500.0 + cell, cell)
    z = np.repeat(height_at(xs)[:, None], 3, axis=1)

    def to_index(x, y):
        return (np.asarray(x) - xs[0]) / cell, np.asarray(y) * 0.0 + 1.0

    return RawGround(0.0, np.zeros((0, 4)), RawDem(z, to_index, cell), "m")


def ridge(cell):
    return strip(cell, lambda xs: np.where(np.abs(xs) < cell / 2, RIDGE_M, 0.0))


def closed_form(s):
    k = G_M_S2 / V ** 2
    tg = math.tan(math.radians(GAMMA_DEG))
    arc = tg / k  # horizontal extent of each parabola
    half = 2 * arc + (RIDGE_M - tg ** 2 / k) / tg
    a = np.abs(s)
    d = half - a  # distance from the foot of the climb
    h = np.where(a >= half, 0.0,
                 np.where(d <= arc, k * d ** 2 / 2,
                          np.where(a <= arc, RIDGE_M - k * a ** 2 / 2,
                                   tg ** 2 / (2 * k) + (d - arc) * tg)))
    return h + C_MIN, half


def track(ds):
    x = np.arange(-1400.0, 1400.0 + ds, ds)
    return (x - x[0]) / V, x, np.zeros_like(x)


LIMITS = Limits(clearance=C_MIN, min_clearance=C_MIN, max_climb_deg=GAMMA_DEG,
                max_dive_deg=GAMMA_DEG, load_factor=(0.0, 2.0))


@pytest.mark.parametrize("ds, tol_m", [(10.0, 0.25), (1.0, 0.0025)])
def test_knife_edge_ridge_gives_the_bang_bang_closed_form(ds, tol_m):
    t, x, y = track(ds)
    p = vertical_profile(ridge(ds), t, x, y, V, LIMITS, spacing=ds)
    expected, half = closed_form(p.x)
    assert half == pytest.approx(367.5, abs=0.05)
    assert np.abs(p.altitude - expected).max() <= tol_m
    assert p.altitude.max() == pytest.approx(RIDGE_M + C_MIN, abs=tol_m)
    assert all(p.active.values())
    assert p.min_clearance_bound >= C_MIN - 1e-6


def test_constraints_hold_on_rough_ground():
    rng = np.random.default_rng(3)
    ground = strip(10.0, lambda xs: np.cumsum(rng.normal(0.0, 4.0, len(xs))))
    t, x, y = track(10.0)
    p = vertical_profile(ground, t, x, y, V, LIMITS, spacing=10.0)
    dt = np.diff(p.t)
    rate = np.diff(p.altitude) / dt
    tol = 1e-6
    assert np.all(rate <= V * math.tan(math.radians(GAMMA_DEG)) + tol)
    assert np.all(rate >= -V * math.tan(math.radians(GAMMA_DEG)) - tol)
    hdd = 2 * np.diff(rate) / (dt[:-1] + dt[1:])
    assert np.all(hdd <= (2.0 - 1.0) * G_M_S2 + tol) and np.all(hdd >= -G_M_S2 - tol)
    # never below the minimum over the raw ground, at the stations and between them
    z = ground.height(p.x, p.y)
    assert np.all(p.altitude - z >= C_MIN - tol)
    assert p.min_clearance_bound >= C_MIN - tol
    assert np.abs(p.flight_path_deg).max() <= GAMMA_DEG + 1e-6


def test_without_coupling_limits_the_profile_is_the_closed_form():
    ground = strip(10.0, lambda xs: 50.0 * np.sin(xs / 120.0))
    t, x, y = track(10.0)
    lim = Limits(clearance=40.0, min_clearance=25.0)
    p = vertical_profile(ground, t, x, y, V, lim, spacing=10.0)
    z = ground.height(p.x, p.y)
    assert np.all(p.altitude >= z + 40.0 - 1e-9)
    assert np.all(p.altitude - z <= 40.0 + 1.0)  # only the legs' envelope lifts it
    assert not p.active["max_climb_deg"] and not p.active["load_factor"]


def test_tighter_limits_cost_more_deviation():
    ground = ridge(10.0)
    t, x, y = track(10.0)
    dev = []
    for gamma in (40.0, 20.0, 10.0):
        lim = Limits(C_MIN, C_MIN, gamma, gamma, (0.0, 2.0))
        p = vertical_profile(ground, t, x, y, V, lim, spacing=10.0)
        dev.append(float(np.sum(np.abs(p.agl - C_MIN))))
    assert dev[0] < dev[1] < dev[2]


@pytest.mark.parametrize("kwargs, needle", [
    ({"clearance": 10.0, "min_clearance": 20.0}, "min_clearance 20"),
    ({"clearance": 10.0, "min_clearance": 5.0, "max_climb_deg": 90.0}, "max_climb_deg 90"),
    ({"clearance": 10.0, "min_clearance": 5.0, "load_factor": (1.0, 2.0)}, "n_min < 1"),
])
def test_invalid_limits_are_refused(kwargs, needle):
    with pytest.raises(ProfileError, match=needle):
        Limits(**kwargs)
