"""Long routes in time: a moving target, moving threats (tfopt.solvers.timed).

References: Pontryagin's necessary conditions with the moving target's transversality
H(tf) = lambda(tf) . v_T (Menon & Kim, eqs. 14, 23, 63; :mod:`tfopt.core.optimality`),
checked along the answer against the full state-costate system; optimality against the
independent sparse verifier (:mod:`tfopt.verify.sparse`, its own NLP and its own B-spline
DEM) started from fine grid paths chosen from the problem alone
(:func:`tfopt.verify.timed_reference`).
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

import tfopt
from tfopt.problem import ShootingProblem
from tfopt.solvers.timed import KIND, candidates
from tfopt.solvers.transcription import transcribe
from tfopt.verify import sparse_refine, sparse_transcription, timed_reference

from .conftest import scenario
from .helpers import check_honest
from .test_long_routes import (
    HEADING_TOLERANCE_RAD,
    JUNCTION_TOLERANCE,
    MISS_TOLERANCE,
    REFERENCE_RTOL,
    TRANSVERSALITY_TOLERANCE,
)

# the Jacksboro 28 km diagonal with the target moving at 12 m/s toward the south-west: it is
# met about 24 km from the start, 400 s in
RENDEZVOUS_28KM = {
    "units": "m", "vehicle": {"speed": 60.0, "eom": "tangent"}, "cost": {"K": 0.005},
    "start": {"lat": 36.50, "lon": -84.36},
    "target": {"lat": 36.68, "lon": -84.14, "speed": 12.0, "heading_deg": 200.0},
    "terrain": {"dem": "mpl-sample:jacksboro_fault_dem.npz", "crs": "EPSG:4326",
                "smoothing": 1.0, "margin": 1000.0},
}


@pytest.mark.parametrize("eom", ["tangent", "simplified"])
def test_a_long_rendezvous_is_a_global_extremal(eom):
    sc = scenario(RENDEZVOUS_28KM, vehicle={"speed": 60.0, "eom": eom})
    p = ShootingProblem.from_scenario(sc)
    r = tfopt.solve(sc)
    assert r.success, r.message
    assert r.message.startswith(KIND)
    check_honest(r)  # airspeed V, meets the moving target, J the path's integral
    nc = r.solver["plans"][0]["necessary_conditions"]
    assert nc["heading_rad"] <= HEADING_TOLERANCE_RAD
    assert nc["transversality"] <= TRANSVERSALITY_TOLERANCE  # H(tf) = lambda . v_T
    assert nc["hamiltonian_rate"] <= TRANSVERSALITY_TOLERANCE
    assert nc["miss"] <= MISS_TOLERANCE
    for key in ("junction_position", "junction_hamiltonian", "junction_heading_rad"):
        assert nc[key] <= JUNCTION_TOLERANCE, key
    # H is a non-zero constant: the target's motion prices the flight time
    H = r.trajectory["hamiltonian"]
    assert np.ptp(H) <= 1e-9 * abs(p.L0) and abs(H[0]) > 1e-3 * abs(p.L0)
    # the independent reference: the best of the sparse verifier's 401-knot solutions with
    # the target moving, each started from a fine grid path to where the target is at a
    # multiple of the still-air intercept time
    ref, runs = timed_reference(p)
    assert len(runs) == 2 and any(d.success for d in runs)
    assert abs(r.cost / ref - 1.0) <= REFERENCE_RTOL
    # and far below the flyable two-leg bound (what such a route got before)
    assert r.cost < p.cost_bound


def test_transcription_meets_a_moving_target_as_the_sparse_verifier_does():
    # hills and a target moving across: the solvers' transcription (per-cell windows, its own
    # NLP) and the verifier's, on the same mesh from the same straight path, reach the same
    # optimum, and its last knot is where the target is then
    sc = scenario(target={"speed": 20.0, "heading_deg": 135.0})
    p = ShootingProblem.from_scenario(sc)
    seg = p.still_air_intercept()[1]
    path = np.array([[p.x0, p.y0], [p.x0 + seg[0], p.y0 + seg[1]]])
    tr = transcribe(p, path, n_intervals=64, tol=1e-10)
    assert tr.success, tr.status
    end = p.target_position(tr.t[-1])
    assert np.hypot(tr.x[-1] - end[0], tr.y[-1] - end[1]) <= 1e-8 * p.distance
    ref = sparse_transcription(p, path, nodes=65)
    assert ref.success
    assert tr.cost == pytest.approx(ref.cost, rel=1e-7)
    assert tr.duration == pytest.approx(ref.duration, rel=1e-6)
    # a fixed duration is kept, and costs more than the free one
    longer = transcribe(p, path, n_intervals=64, tol=1e-10, duration=1.2 * tr.duration)
    assert longer.success and longer.duration == pytest.approx(1.2 * tr.duration, rel=1e-12)
    assert longer.cost > tr.cost


def flat(**changes):
    """Flat terrain 100 m up, no wind, V = 50 m/s, K = 0.01, start (0, 0); ``changes`` as
    :func:`tests.conftest.scenario` takes them."""
    base = {"units": "m", "vehicle": {"speed": 50.0, "eom": "simplified"},
            "cost": {"K": 0.01}, "start": {"x": 0.0, "y": 0.0},
            "target": {"x": 4000.0, "y": 3000.0, "speed": 10.0, "heading_deg": 0.0},
            "terrain": {"base": 100.0}}
    return ShootingProblem.from_scenario(scenario(base, **changes))


def test_interceptions_meet_the_target_and_cost_what_they_fly_on_flat_terrain():
    # over flat terrain without wind an edge is flown at V and costs L dt, L = (1 - K) + K f:
    # every interception's path ends where the target is at its meeting time, takes that
    # time, and costs L (T - t0) (each to the lattice's rounding of the last node)
    p = flat()
    found, info, _ = candidates(p, nodes=4000)
    assert found and len({f["weight"] for f in found}) > 1
    L = 1.0 - p.K + p.K * 100.0
    slack = 1.5 * info["spacing"] / p.V  # a lattice spacing's flight, and then some
    for f in found:
        length = float(np.sum(np.hypot(*np.diff(f["path"], axis=0).T)))
        assert np.hypot(*(f["path"][-2] - p.target_position(f["T"]))) <= info["spacing"]
        assert abs(length / p.V - (f["T"] - p.t0)) <= slack
        assert abs(f["cost"] - L * (f["T"] - p.t0)) <= L * slack


def test_the_lattice_costs_a_moving_threat_when_it_is_flown():
    # a strong threat flying east (10 m/s) across a straight 4 km route north, on it at
    # x = 2000 m at t = 60 s, when a vehicle leaving at t0 = 20 s gets there: the best
    # lattice path's J is its J flown from t0 (to the start's and the end's hops, 1 %), and
    # it goes round the threat. A lattice that costed the threat at another time (at t = 0
    # it is 600 m off the route) would price the straight line at about L T and miss that
    from tfopt.solvers.transcription import route_cost

    threat = {"x": 2000.0, "y": -600.0, "height": 1000.0, "area": 4e4, "speed": 10.0,
              "heading_deg": 90.0}
    p = ShootingProblem.from_scenario(scenario(
        {"units": "m", "vehicle": {"speed": 50.0, "eom": "simplified"}, "cost": {"K": 0.01},
         "start": {"x": 0.0, "y": 0.0}, "target": {"x": 4000.0, "y": 0.0},
         "terrain": {"base": 100.0}, "threats": [threat]}))
    p = dataclasses.replace(p, t0=20.0)
    best = candidates(p, nodes=4000)[0][0]
    path = best["path"]
    s = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(path, axis=0).T))])
    flown = route_cost(p, p.t0 + s / p.V, path[:, 0], path[:, 1])
    assert abs(best["cost"] / flown - 1.0) <= 0.01
    line = np.column_stack([np.linspace(0.0, 4000.0, 801), np.zeros(801)])
    straight = route_cost(p, p.t0 + np.linspace(0.0, 80.0, 801), line[:, 0], line[:, 1])
    L = 1.0 - p.K + p.K * 100.0
    assert straight > 1.05 * L * 80.0  # (the premise: the threat is there then)
    assert flown < 0.98 * straight


def test_tabled_and_stopped_searches_give_the_full_searchs_labels():
    # the edges tabled once for all the weights (no moving threat) against the edges costed
    # on the fly, and a search stopped once its goal nodes are settled against one run over
    # the whole lattice: the same cost, flight time and predecessor at every goal node
    from tfopt.solvers.lattice import _half_lattice, geometry
    from tfopt.solvers.timed import _edge_tables, timed_search

    p = ShootingProblem.from_scenario(scenario(RENDEZVOUS_28KM))
    box, h, nx, ny, sub, offs = geometry(p, 6000, None)
    fld = p.fields
    tab = _half_lattice(box[0], box[2], h, nx, ny, sub, p.t0, p.K, fld)
    none = fld._replace(threats=np.zeros((0, 6)), dem=None)
    everything = np.ones(nx * ny, bool)
    goal = np.zeros(nx * ny, bool)
    goal[np.random.default_rng(3).choice(nx * ny, 40, replace=False)] = True
    extra = 0.7 * (1.0 - p.K)
    empty = np.empty((0, 0))
    tables = _edge_tables(tab, nx, ny, offs, h, p.V, p.eom, none)

    def search(mask, cost, dt):
        return timed_search(tab, nx, ny, offs, h, p.V, p.eom, 0, extra, box[0], box[2], p.t0,
                            p.K, none, mask, cost, dt)

    full = search(everything, empty, empty)
    for out in (search(everything, *tables), search(goal, *tables), search(goal, empty, empty)):
        np.testing.assert_allclose(out[0][goal], full[0][goal], rtol=1e-12)
        np.testing.assert_allclose(out[2][goal], full[2][goal], rtol=1e-12)
        assert np.array_equal(out[1][goal], full[1][goal])
    assert np.isinf(search(goal, *tables)[0]).any()  # (the premise: it stopped early)


def test_slow_targets_receding_targets_and_k_of_one_get_candidates():
    # a target slower than half a lattice spacing over the horizon; a target receding across
    # analytic terrain, met far beyond the start-target box (126 feature lengths); K = 1
    slow = flat(target={"x": 4000.0, "y": 3000.0, "speed": 0.5, "heading_deg": 0.0})
    assert candidates(slow, nodes=4000)[0]
    far = ShootingProblem.from_scenario(scenario(
        {"units": "m", "vehicle": {"speed": 50.0, "eom": "simplified"}, "cost": {"K": 0.005},
         "start": {"x": 0.0, "y": 0.0},
         "target": {"x": 40000.0, "y": 0.0, "speed": 25.0, "heading_deg": 0.0},
         "terrain": {"hills": [{"x": 20000.0, "y": 3000.0, "height": 100.0, "area": 1e5}]}}))
    found = candidates(far, nodes=4000)[0]
    assert found and min(f["T"] for f in found) > 1.5 * 40000.0 / 50.0
    one = flat(cost={"K": 1.0})
    assert candidates(one, nodes=4000)[0]


def test_a_pop_up_threat_on_a_long_rendezvous_is_replanned_round_it():
    # a 300 m threat appears 100 s in over the middle of the first plan's path: the re-plan
    # from where the vehicle is must again be an extremal of the search in time, meet the
    # moving target, pass farther from the threat, and cost less than flying on along the
    # first plan
    from tfopt.solvers.transcription import route_cost

    first = tfopt.solve(tfopt.scenario_from_dict(RENDEZVOUS_28KM)).trajectory
    mid = len(first["x"]) // 2
    threat = {"x": float(first["x"][mid]), "y": float(first["y"][mid]), "height": 300.0,
              "area": 9e4, "appears_at": 100.0}
    sc = tfopt.scenario_from_dict({**RENDEZVOUS_28KM, "threats": [threat]})
    r = tfopt.solve(sc)
    assert r.success and len(r.plans) == 2
    assert all(p.message.startswith(KIND) for p in r.plans), [p.message for p in r.plans]
    check_honest(r)
    replan = r.plans[1].trajectory
    at = replan["x"][0], replan["y"][0]
    p = ShootingProblem.from_scenario(sc, t0=100.0, position=at)
    on = first["t"] >= 100.0
    t = np.concatenate([[100.0], first["t"][on]])
    x = np.concatenate([[at[0]], first["x"][on]])
    y = np.concatenate([[at[1]], first["y"][on]])
    assert r.plans[1].cost < route_cost(p, t, x, y)

    def closest(tr):
        return np.min(np.hypot(tr["x"] - threat["x"], tr["y"] - threat["y"]))

    assert closest(replan) > closest(first) + 500.0


def test_a_long_route_with_a_moving_threat_is_a_global_extremal():
    # the Jacksboro 28 km diagonal; a 300 m threat (area 4e5 m^2) moving east at 8 m/s crosses
    # the threat-free optimum's middle when the vehicle gets there. References (the sparse
    # verifier, 401 knots, the threat moving): from a fine grid path blind to the threat, from
    # one with the threat frozen where it meets the threat-free path, and from the answer
    # itself (its mesh-converged value)
    from .test_long_routes import JACKSBORO_28KM

    sc0 = tfopt.scenario_from_dict(JACKSBORO_28KM)
    free = tfopt.solve(sc0).trajectory
    mid = len(free["t"]) // 2
    v = np.array([0.0, 8.0])  # (north, east) in the planning frame: east
    centre = np.array([free["x"][mid], free["y"][mid]]) - v * free["t"][mid]
    threat = {"x": float(centre[0]), "y": float(centre[1]), "height": 300.0, "area": 4e5,
              "speed": 8.0, "heading_deg": 90.0}
    sc = tfopt.scenario_from_dict({**JACKSBORO_28KM, "threats": [threat]})
    p = ShootingProblem.from_scenario(sc)
    assert np.allclose(p.fields.threats[0, 4:6], v, atol=1e-9)  # (the premise)
    r = tfopt.solve(sc)
    assert r.success and r.message.startswith(KIND), r.message
    check_honest(r)
    nc = r.solver["plans"][0]["necessary_conditions"]
    assert nc["heading_rad"] <= HEADING_TOLERANCE_RAD
    assert nc["transversality"] <= TRANSVERSALITY_TOLERANCE and nc["miss"] <= MISS_TOLERANCE
    assert r.cost > tfopt.solve(sc0).cost * 1.001  # the threat costs something ...
    # ... and H varies with it (H' = K g_t)
    assert np.ptp(r.trajectory["hamiltonian"]) > 1e-6 * abs(p.L0)
    ref, runs = timed_reference(p)  # (a blind seed and a frozen one)
    assert len(runs) == 2 and any(d.success for d in runs)
    assert r.cost <= ref * (1.0 + REFERENCE_RTOL)
    own = sparse_refine(p, np.column_stack([r.trajectory["x"], r.trajectory["y"]])[::20],
                        nodes=(401,))[-1]
    assert own.success and abs(r.cost / own.cost - 1.0) <= REFERENCE_RTOL


def test_the_reference_freezes_a_moving_threat_where_it_meets_the_blind_path():
    # a straight blind path flown north (x) at V from t0 = 0 and a threat flying east (y)
    # that is on it at x = 2000 m when the vehicle gets there (t = 40 s): frozen there
    from tfopt.verify.timed import _frozen, seed_problems

    sc = scenario({"units": "m", "vehicle": {"speed": 50.0, "eom": "simplified"},
                   "cost": {"K": 0.01}, "start": {"x": 0.0, "y": 0.0},
                   "target": {"x": 4000.0, "y": 0.0}, "terrain": {"base": 100.0},
                   "threats": [{"x": 2000.0, "y": -400.0, "height": 100.0, "area": 1e4,
                                "speed": 10.0, "heading_deg": 90.0}]})
    p = ShootingProblem.from_scenario(sc)
    seeds = seed_problems(p)
    assert len(seeds) == 2 and seeds[0].fields.threats.shape[0] == 0
    blind = np.column_stack([np.linspace(0.0, 4000.0, 401), np.zeros(401)])
    frozen = _frozen(seeds[1][1], blind, seeds[1][2]).fields.threats
    assert frozen.shape == (1, 6) and np.all(frozen[0, 4:6] == 0.0)
    # the threat's velocity in the planning frame, and where it is at 40 s
    v = p.fields.threats[0, 4:6]
    assert np.allclose(frozen[0, :2], p.fields.threats[0, :2] + 40.0 * v, atol=1.0)
    assert abs(frozen[0, 1]) <= 1.0 and abs(frozen[0, 0] - 2000.0) <= 1.0


# random case 6 of `benchmarks.long_reliability --moving --seed 1`: 11.3 km over Jacksboro
# (76 feature lengths, under the long-route rule), the target moving at 0.12 V; the scan's
# cheapest extremal costs 793.75, 3 % above the optimum
CHECKED_ROUTE = {
    "units": "m", "vehicle": {"speed": 60.0, "eom": "tangent"}, "cost": {"K": 0.005},
    "start": {"lat": 36.66511358686236, "lon": -84.35128956713388},
    "target": {"lat": 36.59514606738681, "lon": -84.2589461057652,
               "speed": 6.935243687248135, "heading_deg": 230.878140890175},
    "terrain": {"dem": "mpl-sample:jacksboro_fault_dem.npz", "crs": "EPSG:4326",
                "smoothing": 1.0, "margin": 1000.0},
}


def test_the_lattice_check_replaces_a_dear_scan_answer():
    # a route of 50-100 feature lengths gets the scan, then the lattice check: here the
    # search in time's extremal replaces the scan's, which it undercuts by 3 %, and it is
    # within 0.1 % of the independent reference
    from tfopt.solvers.corridor import is_checked_route

    sc = tfopt.scenario_from_dict(CHECKED_ROUTE)
    p = ShootingProblem.from_scenario(sc)
    assert is_checked_route(p)
    r = tfopt.solve(sc)
    assert r.success and r.message.startswith(KIND), r.message
    check_honest(r)
    scan = r.solver["plans"][0]["scan"]
    assert scan["extremals_found"] > 0  # the scan found extremals, all dearer
    assert "the scan's cheapest extremal costs" in r.message
    cheapest = float(r.message.split("the scan's cheapest extremal costs ")[1].split(";")[0])
    assert r.cost < 0.99 * cheapest
    ref = timed_reference(p)[0]
    assert r.cost <= ref * (1.0 + REFERENCE_RTOL)
