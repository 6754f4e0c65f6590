"""The raw ground (tfopt.scenario.ground): the file's own cells, and bounds that hold between
samples."""

import numpy as np
import pytest

import tfopt
from tfopt.scenario import dem
from tfopt.scenario.ground import GroundError, raw_ground

from .helpers import EXAMPLES


@pytest.fixture(scope="module")
def jacksboro():
    return tfopt.load_scenario(EXAMPLES / "jacksboro.toml")


def test_heights_at_cell_centres_are_the_files_samples(jacksboro):
    from tfopt.scenario.dem import load

    d = np.load(dem.resolve_path("mpl-sample:jacksboro_fault_dem.npz", EXAMPLES))
    z = np.asarray(d["elevation"], float)
    rng = np.random.default_rng(0)
    r = rng.integers(5, z.shape[0] - 5, 50)
    c = rng.integers(5, z.shape[1] - 5, 50)
    lon = float(d["xmin"]) + (c + 0.5) * float(d["dx"])
    lat = float(d["ymin"]) - (r + 0.5) * float(d["dy"])  # row 0 north
    t = jacksboro.terrain
    x, y = load(t.dem, t.smoothing, t.crs, jacksboro.units).xy(lat, lon)
    g = raw_ground(jacksboro)
    np.testing.assert_allclose(g.height(x, y), z[r, c], atol=1e-6)  # not smoothed


def test_bounds_hold_against_dense_sampling(jacksboro):
    g = raw_ground(jacksboro)
    rng = np.random.default_rng(1)
    n = 30
    x0 = jacksboro.start.x + rng.uniform(-2000, 2000, n)
    y0 = jacksboro.start.y + rng.uniform(-2000, 2000, n)
    x1, y1 = x0 + rng.uniform(-3000, 3000, n), y0 + rng.uniform(-3000, 3000, n)
    h0, h1 = rng.uniform(300, 900, n), rng.uniform(300, 900, n)
    samples = g.along(x0, y0, x1, y1)
    upper = samples.upper()
    lower, _ = samples.min_clearance(h0, h1)
    u = np.linspace(0.0, 1.0, 20001)
    gaps = []
    for k in range(n):
        z = g.height(x0[k] + u * (x1[k] - x0[k]), y0[k] + u * (y1[k] - y0[k]))
        clearance = h0[k] + u * (h1[k] - h0[k]) - z
        assert z.max() <= upper[k] + 1e-9
        assert clearance.min() >= lower[k] - 1e-9
        gaps.append(clearance.min() - lower[k])
    assert max(gaps) < 1.0  # and not uselessly loose (metres)


def test_a_point_off_the_dem_is_an_error(jacksboro):
    g = raw_ground(jacksboro)
    with pytest.raises(GroundError, match="outside the DEM"):
        g.height([jacksboro.start.x + 1e6], [jacksboro.start.y])
