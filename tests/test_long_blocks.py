"""The block refinement of long routes: a route re-solved stretch by stretch.

References: Bellman's principle of optimality (Bellman, Dynamic Programming, 1957, ch. III):
the problem is static with a free final time, so its cost does not depend on when a stretch
is flown, and every sub-arc of the optimal route is the optimal route between its own end
points; the whole-route transcription on the same mesh density, and Pontryagin's necessary
conditions solved by multiple shooting (:mod:`tfopt.solvers.multishoot`), as the independent
references.
"""

from __future__ import annotations

import numpy as np
import pytest

import tfopt
from tfopt.problem import ShootingProblem
from tfopt.solvers.lattice import corridors
from tfopt.solvers.multishoot import polish
from tfopt.solvers.transcription import (
    REFINE_TOL,
    Transcript,
    block_problem,
    transcribe,
    transcribe_blocks,
)

from .test_long_routes import HEADING_TOLERANCE_RAD, MISS_TOLERANCE

# 11.2 km on the Jacksboro DEM (75 m cells): long enough for several blocks of 32 cells, short
# enough for the whole route's NLP at one interval per cell (192 intervals)
ROUTE = {
    "units": "m", "vehicle": {"speed": 60.0, "eom": "tangent"}, "cost": {"K": 0.005},
    "start": {"lat": 36.50, "lon": -84.36}, "target": {"lat": 36.572, "lon": -84.272},
    "terrain": {"dem": "mpl-sample:jacksboro_fault_dem.npz", "crs": "EPSG:4326",
                "smoothing": 1.0, "margin": 1000.0},
}
BLOCK_INTERVALS = 32  # small blocks: 7 of them on this route
# two transcriptions of one optimum at one interval per DEM cell on meshes that are not
# aligned differ by their discretization errors (measured: 0.009 cells apart)
PATH_GAP_CELLS = 0.05
# multiple shooting solves the junction conditions to 1e-10 (scaled): two seeds in one
# basin give one extremal to about that
SAME_EXTREMAL_RTOL = 1e-9
# a 64-interval transcription of a stretch of an extremal against the extremal (RK4 at the
# problem's step): measured 3e-6 in cost and duration, 3e-4 cells in position
STRETCH_RTOL = 1e-5
STRETCH_GAP_CELLS = 0.01
END_TOLERANCE = 1e-9  # of the block's length: its end points are equality constraints


@pytest.fixture(scope="module")
def route():
    p = ShootingProblem.from_scenario(tfopt.scenario_from_dict(ROUTE))
    found, _ = corridors(p, 1)
    coarse = transcribe(p, found[0].path)
    assert coarse.success, coarse.status
    return p, coarse


def cells(p, distance):
    return distance / (0.5 * p.feature_length)


def test_block_sweep_matches_the_whole_route_nlp(route):
    p, coarse = route
    whole = transcribe(p, coarse, cells_per_interval=1, coarse_stage=False, tol=REFINE_TOL)
    blocks = transcribe_blocks(p, coarse, cells_per_interval=1, intervals=BLOCK_INTERVALS)
    assert whole.success and blocks.success, (whole.status, blocks.status)
    assert blocks.intervals >= 5 * BLOCK_INTERVALS  # several blocks, not one
    assert np.all(np.diff(blocks.t) > 0.0)
    assert (blocks.x[0], blocks.y[0]) == (p.x0, p.y0)
    np.testing.assert_allclose([blocks.x[-1], blocks.y[-1]], p.target[:2],
                               atol=END_TOLERANCE * p.distance)
    gap = np.hypot(np.interp(whole.t, blocks.t, blocks.x) - whole.x,
                   np.interp(whole.t, blocks.t, blocks.y) - whole.y)
    assert cells(p, gap.max()) <= PATH_GAP_CELLS
    # both seed multiple shooting into one extremal of the paper's system
    rows_whole, _ = polish(p, whole.t, whole.x, whole.y, whole.psi)
    rows_blocks, _ = polish(p, blocks.t, blocks.x, blocks.y, blocks.psi)
    assert rows_whole is not None and rows_blocks is not None
    assert rows_blocks[-1, 5] == pytest.approx(rows_whole[-1, 5], rel=SAME_EXTREMAL_RTOL)
    assert rows_blocks[-1, 0] == pytest.approx(rows_whole[-1, 0], rel=SAME_EXTREMAL_RTOL)


def test_a_block_of_the_optimum_is_the_optimum_between_its_ends(route):
    # the extremal's stretch from 30 % to 60 % of its flight time, re-solved as a problem of
    # its own between its end points (free duration) from the coarse transcript's stretch
    # pushed sideways by up to two cells, must come back onto the extremal: same end
    # points, duration, cost and path
    p, coarse = route
    rows, _ = polish(p, coarse.t, coarse.x, coarse.y, coarse.psi)
    assert rows is not None
    t = rows[:, 0]

    def at(time_s, column):
        return np.interp(time_s, t, rows[:, column])

    ta, tb = t[0] + 0.3 * (t[-1] - t[0]), t[0] + 0.6 * (t[-1] - t[0])
    sub = block_problem(p, at(ta, 1), at(ta, 2), ta, at(tb, 1), at(tb, 2))
    inside = (coarse.t >= ta) & (coarse.t <= tb)
    ts, psi = coarse.t[inside], coarse.psi[inside]
    push = 2.0 * 0.5 * p.feature_length * np.sin(np.pi * (ts - ts[0]) / np.ptp(ts))
    seed = Transcript(cost=np.nan, duration=np.ptp(ts), t=ts,
                      x=coarse.x[inside] - push * np.sin(psi),
                      y=coarse.y[inside] + push * np.cos(psi), psi=psi, intervals=0,
                      success=True, status="seed", iterations=0, rounds=0, wall_time=0.0)
    seed_gap = np.hypot(seed.x - at(seed.t, 1), seed.y - at(seed.t, 2))
    assert cells(p, seed_gap.max()) > 10 * STRETCH_GAP_CELLS  # the NLP has work to do
    block = transcribe(sub, seed, coarse_stage=False, n_intervals=64, tol=REFINE_TOL)
    assert block.success, block.status
    # its end conditions
    length = sub.distance
    assert block.t[0] == ta
    np.testing.assert_allclose([block.x[0], block.y[0]], [at(ta, 1), at(ta, 2)],
                               atol=END_TOLERANCE * length)
    np.testing.assert_allclose([block.x[-1], block.y[-1]], [at(tb, 1), at(tb, 2)],
                               atol=END_TOLERANCE * length)
    # and the extremal's stretch between them
    assert block.duration == pytest.approx(tb - ta, rel=STRETCH_RTOL)
    assert block.cost == pytest.approx(at(tb, 5) - at(ta, 5), rel=STRETCH_RTOL)
    gap = np.hypot(block.x - at(block.t, 1), block.y - at(block.t, 2))
    assert cells(p, gap.max()) <= STRETCH_GAP_CELLS


@pytest.mark.parametrize(("failures", "refinement", "cells"),
                         [(1, "blocks", 2.0), (2, "blocks", 1.0), (3, "whole route", 1.0)])
def test_a_corridor_newton_cannot_polish_is_refined(route, monkeypatch, failures, refinement,
                                                    cells):
    # the corridor method's path when multiple shooting fails from the coarse transcript (as
    # on the 100 km fractal route), and from the refinements after it: refined block by block
    # at two cells per interval, then at one, then as a whole, and polished again, it must
    # give the extremal that the coarse transcript gives directly here, with its necessary
    # conditions
    from tfopt.solvers import corridor, multishoot

    p, _ = route
    path = corridors(p, 1)[0][0].path
    direct = {}
    rows, _, _ = corridor.refine(p, path, direct)
    assert rows is not None and "refinement" not in direct
    real_polish = multishoot.polish
    calls = []

    def fails_first(*args, **kwargs):
        calls.append(kwargs)
        if len(calls) <= failures:
            return None, {"wall_time_s": 0.0}
        return real_polish(*args, **kwargs)

    monkeypatch.setattr(multishoot, "polish", fails_first)
    entry = {}
    refined, ms, _ = corridor.refine(p, path, entry)
    assert len(calls) == failures + 1 and refined is not None
    assert entry["refinement"] == refinement
    assert entry["refined_cells_per_interval"] == cells
    assert ("blocks" in entry) == (refinement == "blocks")
    assert refined[-1, 5] == pytest.approx(rows[-1, 5], rel=SAME_EXTREMAL_RTOL)
    nc = multishoot.necessary_conditions(p, refined, ms["junction_rows"])
    assert nc["heading_rad"] <= HEADING_TOLERANCE_RAD and nc["miss"] <= MISS_TOLERANCE


def test_a_corridor_whose_transcription_fails_gives_no_extremal(route, monkeypatch):
    # _refine's early exit: an IPOPT failure on the coarse mesh is reported, not polished
    import dataclasses

    from tfopt.solvers import corridor, transcription

    p, _ = route
    path = corridors(p, 1)[0][0].path
    real = transcription.transcribe

    def fails(*args, **kwargs):
        return dataclasses.replace(real(*args, **kwargs), success=False,
                                   status="Maximum_Iterations_Exceeded")

    monkeypatch.setattr(transcription, "transcribe", fails)
    entry = {}
    rows, ms, last = corridor.refine(p, path, entry)
    assert rows is None and ms == {} and last is None  # (no transcript to fly either)
    assert entry["ipopt_status"] == "Maximum_Iterations_Exceeded"
