"""The result figure stays readable: threat labels, plain coordinates."""

import matplotlib.pyplot as plt
import numpy as np

import tfopt
from tfopt.outputs.plotting import MAX_THREAT_LABELS, draw_map

from .conftest import scenario

NORTHING = 4.05e6  # UTM-sized coordinates, where matplotlib would show "1e6" offsets


def _threats(n):
    rng = np.random.default_rng(0)
    return [dict(x=float(rng.uniform(0, 1000)), y=float(rng.uniform(0, 2000)), height=5.0,
                 area=1.0e3) for _ in range(n)]


def test_many_threats_get_one_legend_entry_not_a_label_each():
    for n, labels in ((3, 3), (MAX_THREAT_LABELS + 30, 0)):
        r = tfopt.solve(scenario(threats=_threats(n)))
        fig, ax = plt.subplots()
        draw_map(ax, r)
        texts = [t.get_text() for t in ax.texts if t.get_text().startswith("threat ")]
        assert len(texts) == labels
        legend = [t.get_text() for t in ax.get_legend().get_texts()]
        assert any(t.startswith(f"{n} threats") for t in legend) == (labels == 0)
        plt.close(fig)


def test_map_coordinates_have_no_offset():
    r = tfopt.solve(scenario(start={"x": NORTHING + 500.0, "y": 1800.0},
                             target={"x": NORTHING + 500.0, "y": 200.0},
                             terrain={"hills": [{"x": NORTHING + 500.0, "y": 1000.0,
                                                 "height": 300.0, "area": 1.0e5}]}))
    fig, ax = plt.subplots()
    draw_map(ax, r)
    fig.canvas.draw()
    assert ax.xaxis.get_major_formatter().get_offset() == ""
    assert ax.yaxis.get_major_formatter().get_offset() == ""
    plt.close(fig)


def test_a_dem_map_stays_inside_the_planning_region():
    # the 28 km Jacksboro diagonal with a 1000 m margin: the route's box plus the map's
    # margin (15 % of 28 km) reaches far beyond the DEM's planning region, where the spline's
    # end pieces extrapolate (striped bands, and a colour scale stretched by them)
    from types import SimpleNamespace

    from tfopt.outputs.plotting import _extent
    from tfopt.scenario import model

    from .test_long_routes import JACKSBORO_28KM

    sc = tfopt.scenario_from_dict(JACKSBORO_28KM)
    route = SimpleNamespace(trajectory={"x": np.array([sc.start.x, sc.target.x]),
                                        "y": np.array([sc.start.y, sc.target.y])},
                            final_time=0.0)
    x0, x1, y0, y1 = _extent(route, sc)
    bx, by = model.field_arrays(sc).dem[:2]
    assert bx[0] <= x0 < x1 <= bx[-1] and by[0] <= y0 < y1 <= by[-1]
    # and it still holds the route
    assert x0 <= min(sc.start.x, sc.target.x) and max(sc.start.x, sc.target.x) <= x1
