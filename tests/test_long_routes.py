"""Mission-scale routes: the corridor search, the sparse transcription, multiple shooting.

References: Pontryagin's necessary conditions in the paper's reduced order (Menon & Kim, eqs.
14-26, 38, 59-66; :mod:`tfopt.core.optimality`), checked along the answer against the full
state-costate system; global optimality against two independent verifiers, a fine
wide-stencil Dijkstra (whose path is flyable, so it bounds the optimum from above) and an
IPOPT collocation with many knots started from that path (:mod:`tfopt.verify`).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

import tfopt
from tfopt.problem import ShootingProblem
from tfopt.solvers.auto import solve_auto
from tfopt.solvers.lattice import corridors
from tfopt.solvers.multishoot import necessary_conditions, polish
from tfopt.verify import grid_search, sparse_refine, sparse_transcription

from .conftest import scenario
from .test_solutions import check_honest

# the tolerance between the answer and the independent reference
REFERENCE_RTOL = 1e-3
# a flyable lattice path can undercut the continuous optimum only by its quadrature error
GRID_UNDERCUT = 1e-4
# necessary conditions along a multiple-shooting extremal: the full costate system's heading
# over a segment (RK4 at the problem's step: its own error), transversality, the miss, and the
# jumps between segments (Newton's tolerance)
HEADING_TOLERANCE_RAD = 1e-3
TRANSVERSALITY_TOLERANCE = 1e-8
MISS_TOLERANCE = 1e-8
JUNCTION_TOLERANCE = 1e-6  # length units, H / L0 and rad

JACKSBORO_28KM = {
    "units": "m", "vehicle": {"speed": 60.0, "eom": "tangent"}, "cost": {"K": 0.005},
    "start": {"lat": 36.50, "lon": -84.36}, "target": {"lat": 36.68, "lon": -84.14},
    "terrain": {"dem": "mpl-sample:jacksboro_fault_dem.npz", "crs": "EPSG:4326",
                "smoothing": 1.0, "margin": 1000.0},
}


def jacksboro_28km(eom):
    return scenario(JACKSBORO_28KM, vehicle={"speed": 60.0, "eom": eom})


@pytest.mark.parametrize("eom", ["tangent", "simplified"])
def test_28_km_route_is_a_global_extremal(eom):
    sc = jacksboro_28km(eom)
    p = ShootingProblem.from_scenario(sc)
    assert p.distance > 28_000.0
    r = tfopt.solve(sc)
    assert r.success, r.message
    assert r.message.startswith("multiple-shooting extremal seeded by the global search")
    check_honest(r)
    # never above the best path of a fine global lattice (independent of the solver's own)
    grid = grid_search(p, cells=240)
    assert r.cost <= grid.cost * (1.0 + GRID_UNDERCUT)
    # within 0.1 % of a 401-knot collocation started from that lattice path (the better of
    # two: directly, and after a 101-knot mesh), or below it: IPOPT is a local method, and on
    # rough terrain either can settle in a neighbouring valley's local optimum (with the
    # tangent EOM both did, 0.19 % and 0.88 % dearer than the answer)
    refs = [sparse_refine(p, grid.path, nodes=n)[-1] for n in ((401,), (101, 401))]
    ref = min((d for d in refs if d.success), key=lambda d: d.cost)
    assert r.cost <= ref.cost * (1.0 + REFERENCE_RTOL)
    # and the same collocation started from the answer's own track stays within 0.1 % of it:
    # the answer is a local optimum of the independent NLP too, so a cost below the grid
    # path's references is no artefact of the shooting
    own = sparse_transcription(p, np.column_stack([r.trajectory["x"], r.trajectory["y"]]),
                               nodes=401)
    assert own.success and abs(own.cost / r.cost - 1.0) <= REFERENCE_RTOL
    # and it satisfies the necessary conditions
    nc = r.solver["plans"][0]["necessary_conditions"]
    assert nc["heading_rad"] <= HEADING_TOLERANCE_RAD
    assert nc["transversality"] <= TRANSVERSALITY_TOLERANCE
    assert nc["hamiltonian_rate"] <= TRANSVERSALITY_TOLERANCE
    assert nc["miss"] <= MISS_TOLERANCE
    for key in ("junction_position", "junction_hamiltonian", "junction_heading_rad"):
        assert nc[key] <= JUNCTION_TOLERANCE, key


@pytest.mark.parametrize("eom", ["tangent", "simplified"])
def test_28_km_route_in_wind_is_global(eom):
    # the diagonal in a 7 m/s wind from the south-east: the corridors' lattice and the
    # transcription fly it in the wind; below the fine grid path, and within 0.1 % of (or
    # below: IPOPT settles in a dearer valley from the grid path with the tangent EOM, -0.7 %)
    # the 401-knot collocation started from it
    from tfopt.verify.grid import path_cost

    sc = scenario({**JACKSBORO_28KM, "vehicle": {"speed": 60.0, "eom": eom},
                   "wind": {"uniform": [-6.0, 4.0]}})
    p = ShootingProblem.from_scenario(sc)
    r = tfopt.solve(sc)
    assert r.success and r.status == 0, r.message
    assert r.message.startswith("multiple-shooting extremal seeded by the global search")
    check_honest(r)  # (the airspeed V relative to the air, the ground track in the wind)
    grid = grid_search(p, cells=240)
    assert r.cost <= path_cost(p, grid.path) * (1.0 + GRID_UNDERCUT)
    refs = [sparse_refine(p, grid.path, nodes=n)[-1] for n in ((401,), (101, 401))]
    ref = min((d for d in refs if d.success), key=lambda d: d.cost)
    assert r.cost <= ref.cost * (1.0 + REFERENCE_RTOL)
    nc = r.solver["plans"][0]["necessary_conditions"]
    assert nc["heading_rad"] <= HEADING_TOLERANCE_RAD
    assert nc["transversality"] <= TRANSVERSALITY_TOLERANCE
    # the premise: the wind changes the answer (calm: J 1594.0028 with the tangent EOM)
    calm = tfopt.solve(jacksboro_28km(eom))
    assert abs(r.cost / calm.cost - 1.0) > 0.01


# a 13 km route across the Jacksboro DEM (random route 15 of benchmarks.long_reliability,
# seed 1) whose optimum, with a 1 km margin, presses against the planning region's edge: the
# corridor along the edge gives no extremal, and the cheapest extremal costs 1.1 % more than
# that corridor's path (before: that extremal was the answer, 1.0 % above the grid path)
EDGE_ROUTE = {**JACKSBORO_28KM, "start": {"lat": 36.64882855932021, "lon": -84.16518554132381},
              "target": {"lat": 36.61886396849369, "lon": -84.3059785012065}}


def test_an_optimum_against_the_regions_edge_is_a_flown_direct_path_that_says_so():
    from tfopt.verify.grid import path_cost

    sc = scenario(EDGE_ROUTE)
    p = ShootingProblem.from_scenario(sc)
    r = tfopt.solve(sc)
    assert r.success and r.status == 1  # a direct path, not an extremal
    assert r.message.startswith("direct path along the planning region's edge")
    assert "enlarge terrain.margin" in r.message
    check_honest(r)  # flown at V through the EOM, meets the target, J its integral
    # never above the best path of a fine global lattice over the same region (re-costed on
    # edges of a quarter cell: flyable, an upper bound)
    grid = grid_search(p, cells=480)
    assert r.cost <= path_cost(p, grid.path) * (1.0 + GRID_UNDERCUT)
    # the path does run along the edge
    x, y = r.trajectory["x"], r.trajectory["y"]
    b = p.box
    edge = np.minimum.reduce([x - b[0], b[1] - x, y - b[2], b[3] - y])
    assert edge.min() <= 0.05 * p.feature_length
    # and with room beyond it (a 2 km margin) the optimum is an extremal, cheaper again
    wide = tfopt.solve(scenario(EDGE_ROUTE, terrain={**EDGE_ROUTE["terrain"], "margin": 2000.0}))
    assert wide.status == 0 and wide.cost < r.cost


def test_a_rendezvous_against_the_regions_edge_is_a_flown_direct_path_too():
    # the same route with the target moving west at 6 m/s: the search in time's candidate
    # along the edge gives no extremal either, and is flown. With a 2 km margin the answer
    # is an extremal, within the 0.1 % of that path (which lies in the wider region
    # too: a bound there; measured 7e-4 above it, a neighbouring extremal)
    target = {**EDGE_ROUTE["target"], "speed": 6.0, "heading_deg": 270.0}
    r = tfopt.solve(scenario({**EDGE_ROUTE, "target": target}))
    assert r.success and r.status == 1
    assert r.message.startswith("direct path along the planning region's edge, seeded by the "
                                "global search in time")
    check_honest(r)  # (meets the moving target where it is then)
    wide = tfopt.solve(scenario({**EDGE_ROUTE, "target": target,
                                 "terrain": {**EDGE_ROUTE["terrain"], "margin": 2000.0}}))
    assert wide.status == 0 and wide.cost <= r.cost * (1.0 + REFERENCE_RTOL)


def test_multiple_shooting_reproduces_a_shot_extremal():
    # the paper's hill with the tangent EOM: single shooting finds the optimum; multiple
    # shooting (on 8 segments) from a perturbed copy of it must return the same extremal
    sc = scenario(vehicle={"speed": 100.0, "eom": "tangent"})
    p = ShootingProblem.from_scenario(sc)
    best = solve_auto(p).best
    _, rows = p.trajectory(best.h0, best.psi0, best.branch)
    t, x, y, psi = rows[:, 0], rows[:, 1], rows[:, 2], rows[:, 4]
    bump = 0.02 * np.sin(math.pi * (t - t[0]) / (t[-1] - t[0]))  # up to 0.02 rad off
    ms_rows, info = polish(p, t, x + 2.0 * bump, y, psi + bump)
    assert ms_rows is not None and info["segments"] >= 1
    assert ms_rows[-1, 5] == pytest.approx(best.cost, rel=1e-7)
    assert ms_rows[-1, 0] == pytest.approx(best.final_time, rel=1e-7)
    np.testing.assert_allclose(ms_rows[0, 4], best.psi0, atol=1e-6)


def test_necessary_conditions_reject_a_path_that_is_not_an_extremal():
    # the same extremal with its headings turned by 0.01 rad: the heading no longer follows
    # the costates (eq. 18), which the full-system check must see
    sc = scenario(vehicle={"speed": 100.0, "eom": "tangent"})
    p = ShootingProblem.from_scenario(sc)
    best = solve_auto(p).best
    _, rows = p.trajectory(best.h0, best.psi0, best.branch)
    good = necessary_conditions(p, rows)
    assert good["heading_rad"] <= 1e-6 and good["miss"] <= 1e-6
    turned = rows.copy()
    turned[:, 4] += 0.01
    assert necessary_conditions(p, turned)["heading_rad"] >= 0.005


def test_corridors_are_the_two_ways_round_a_hill():
    # the paper's hill between start and target (simplified EOM): two mirror-image optimal
    # paths, either side of it (Menon & Kim, Fig. 3). The corridor search must offer both,
    # and each, transcribed and shot, must be one of the two optima the scan finds
    from tfopt.solvers.transcription import transcribe

    p = ShootingProblem.from_scenario(scenario())
    found, _ = corridors(p, count=3)
    sides = [np.sign(np.mean(c.path[1:-1, 0]) - 500.0) for c in found[:2]]
    assert set(sides) == {-1.0, 1.0}
    optimum = solve_auto(p).best.cost
    for c in found[:2]:
        tr = transcribe(p, c.path)
        assert tr.success, tr.status
        rows, _ = polish(p, tr.t, tr.x, tr.y, tr.psi)
        assert rows[-1, 5] == pytest.approx(optimum, rel=1e-7)
        assert np.sign(np.mean(rows[:, 1]) - 500.0) == np.sign(np.mean(c.path[1:-1, 0]) - 500.0)


@pytest.mark.parametrize("eom", ["simplified", "tangent"])
def test_sparse_verifier_on_flat_terrain_is_the_straight_line(eom):
    # closed form: J = (1 - K + K base) D / V on flat ground without wind
    K, base = 0.3, 150.0
    sc = scenario(vehicle={"speed": 100.0, "eom": eom}, cost={"K": K},
                  start={"x": 0.0, "y": 0.0}, target={"x": 2300.0, "y": 1300.0},
                  terrain={"base": base, "hills": []})
    p = ShootingProblem.from_scenario(sc)
    exact = math.hypot(2300.0, 1300.0) / 100.0 * (1.0 - K + K * base)
    d = sparse_transcription(p, nodes=41)
    assert d.success, d.message
    assert d.cost == pytest.approx(exact, rel=1e-9)
    np.testing.assert_allclose(d.psi, math.atan2(1300.0, 2300.0), atol=1e-7)


def test_fractal_dem_is_reproducible_and_has_its_spectrum(tmp_path):
    from tfopt.scenario.dem import load
    from tfopt.testing import CELL_M, fractal_heights, write_fractal_geotiff

    a = fractal_heights(256, 256, seed=3)
    assert np.array_equal(a, fractal_heights(256, 256, seed=3))
    assert not np.array_equal(a, fractal_heights(256, 256, seed=4))
    # the radially averaged power spectrum falls as k^-beta (beta = 3.5) over the band the
    # roll-off leaves alone (wavelengths 60 m .. 1 km)
    z = fractal_heights(512, 512, seed=3, longest_m=1e9)
    power = np.abs(np.fft.fft2(z - z.mean())) ** 2
    k = np.hypot(*np.meshgrid(np.fft.fftfreq(512, CELL_M), np.fft.fftfreq(512, CELL_M)))
    band = (k > 1e-3) & (k < 1.0 / 60.0)
    slope = np.polyfit(np.log(k[band]), np.log(power[band]), 1)[0]
    assert slope == pytest.approx(-3.5, abs=0.15)
    # a GeoTIFF in UTM, read back through tfopt's DEM loader with 30 m cells
    path = write_fractal_geotiff(tmp_path / "f.tif", 3.0, 2.0, seed=3)
    grid = load(path, units="m")
    assert grid.georeferenced and "UTM" in grid.crs
    assert grid.cell == pytest.approx(CELL_M)
    assert grid.z.shape == (100, 67)
