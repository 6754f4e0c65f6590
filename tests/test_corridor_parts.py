"""Parts of the long-route pipeline: the coarse DEM of the first trust rounds, the threats as
NLP parameters, a pop-up threat re-planned through the corridor search.

References: a cubic spline reproduces linear data exactly (de Boor, A Practical Guide to
Splines, ch. IV), and so does a centred moving average (with odd reflection at the edges), so
a planar DEM coarsened is the same plane; the long-route transcription against the sparse
verifier (the same separated Hermite-Simpson NLP, built independently with the threats as
constants); the re-plan against a fine wide-stencil lattice (flyable: an upper bound of the
optimum).
"""

from __future__ import annotations

import numpy as np
import pytest

import tfopt
from tfopt.problem import ShootingProblem
from tfopt.solvers.transcription import coarse_dem, transcribe
from tfopt.verify import grid_search, sparse_transcription
from tfopt.verify.sparse import piecewise_eval

from .conftest import scenario
from .test_long_routes import GRID_UNDERCUT, HEADING_TOLERANCE_RAD, MISS_TOLERANCE

# two IPOPT solutions of one NLP, the transcription's at tol 1e-6 on the scaled problem
SAME_NLP_RTOL = 1e-6


def test_coarse_dem_of_a_plane_is_the_plane():
    from scipy.interpolate import RectBivariateSpline

    from tfopt.core.pieces import piecewise_from_spline

    x = np.linspace(0.0, 3000.0, 101)
    y = np.linspace(0.0, 2100.0, 71)
    z = 400.0 + 0.02 * x[:, None] - 0.05 * y[None, :]
    fine = piecewise_from_spline(RectBivariateSpline(x, y, z, kx=3, ky=3, s=0))
    bx, by, c = coarse_dem(fine, 4)
    assert bx[0] == fine[0][0] and bx[-1] == fine[0][-1]  # the same domain
    assert by[0] == fine[1][0] and by[-1] == fine[1][-1]
    assert 20 <= bx.size <= 30  # about a quarter of the breakpoints
    # the plane, up to the edges (extended by odd reflection)
    px, py = np.meshgrid(np.linspace(0.0, 3000.0, 37), np.linspace(0.0, 2100.0, 23))
    got = piecewise_eval(bx, by, c, px.ravel(), py.ravel())
    np.testing.assert_allclose(got, 400.0 + 0.02 * px.ravel() - 0.05 * py.ravel(), atol=1e-8)


@pytest.mark.parametrize("threat_x", [500.0, 350.0])
def test_transcription_with_threat_parameters_is_the_verifiers_nlp(threat_x):
    # the paper's hill and one static threat near the straight line: the long-route
    # transcription (threats as parameters; the second case reuses the NLP of the first)
    # and the sparse verifier (threats as constants) solve the same NLP on the same mesh
    sc = scenario(vehicle={"speed": 100.0, "eom": "tangent"},
                  threats=[{"x": threat_x, "y": 600.0, "height": 200.0, "area": 2.0e4}])
    p = ShootingProblem.from_scenario(sc)
    n = 64
    ref = sparse_transcription(p, nodes=n + 1)
    assert ref.success, ref.message
    tr = transcribe(p, np.column_stack([ref.x, ref.y]), n_intervals=n)
    assert tr.success, tr.status
    assert tr.cost == pytest.approx(ref.cost, rel=SAME_NLP_RTOL)
    np.testing.assert_allclose(tr.x[::2], ref.x, atol=1e-3 * p.distance)


POPUP_ROUTE = {
    "units": "m", "vehicle": {"speed": 60.0, "eom": "tangent"}, "cost": {"K": 0.005},
    "start": {"lat": 36.50, "lon": -84.36}, "target": {"lat": 36.626, "lon": -84.206},
    "terrain": {"dem": "mpl-sample:jacksboro_fault_dem.npz", "crs": "EPSG:4326",
                "smoothing": 1.0, "margin": 1000.0},
}


def test_popup_threat_on_a_long_route_is_replanned_by_the_corridor_search():
    # 19.6 km on the Jacksboro DEM (past the long-route rule); a 300 m threat appears over the
    # route's middle 40 s into the flight: the re-plan from where the vehicle is must again be
    # an extremal of the corridor method, no dearer than a fine lattice's best path of that
    # re-planning problem, and it must avoid the threat better than the first plan did
    base = tfopt.scenario_from_dict(POPUP_ROUTE)
    first = tfopt.solve(base)
    assert first.success, first.message
    mid = len(first.trajectory["x"]) // 2
    threat = {"x": float(first.trajectory["x"][mid]), "y": float(first.trajectory["y"][mid]),
              "height": 300.0, "area": 9.0e4, "appears_at": 40.0}
    sc = tfopt.scenario_from_dict({**POPUP_ROUTE, "threats": [threat]})
    r = tfopt.solve(sc)
    assert r.success, r.message
    assert len(r.plans) == 2 and r.plans[1].time_made == 40.0
    for plan in r.plans:
        assert plan.message.startswith("multiple-shooting extremal seeded by the global search")
    info = r.solver["plans"][1]
    assert info["necessary_conditions"]["heading_rad"] <= HEADING_TOLERANCE_RAD
    assert info["necessary_conditions"]["miss"] <= MISS_TOLERANCE
    replan = r.plans[1].trajectory
    p2 = ShootingProblem.from_scenario(sc, t0=40.0, position=(replan["x"][0], replan["y"][0]))
    grid = grid_search(p2, cells=160)
    assert r.plans[1].cost <= grid.cost * (1.0 + GRID_UNDERCUT)

    def closest(traj):
        return np.min(np.hypot(traj["x"] - threat["x"], traj["y"] - threat["y"]))

    assert closest(replan) > closest(first.plans[0].trajectory)


def test_every_long_route_goes_to_a_lattice_search():
    # a static long route to the corridors, a moving target or moving threats to the search
    # in time (the lattice there carries each node's flight time); a short route to the scan
    from tfopt.solvers.corridor import is_checked_route, is_long_route, is_static

    static = ShootingProblem.from_scenario(tfopt.scenario_from_dict(POPUP_ROUTE))
    assert is_long_route(static) and is_static(static)
    moving = tfopt.scenario_from_dict(
        {**POPUP_ROUTE, "target": {**POPUP_ROUTE["target"], "speed": 5.0, "heading_deg": 90.0}})
    p = ShootingProblem.from_scenario(moving)
    assert is_long_route(p) and not is_static(p)
    threat = {"x": float(p.x0 + 0.5 * (p.target[0] - p.x0)),
              "y": float(p.y0 + 0.5 * (p.target[1] - p.y0)), "height": 300.0, "area": 9e4,
              "speed": 3.0, "heading_deg": 45.0}
    q = ShootingProblem.from_scenario(tfopt.scenario_from_dict({**POPUP_ROUTE,
                                                                "threats": [threat]}))
    assert is_long_route(q) and not is_static(q)
    short = ShootingProblem.from_scenario(scenario(target={"speed": 5.0}))
    assert not is_long_route(short) and not is_checked_route(short)
