"""Solve time and cost against route length: 1 to 100 km over rough terrain.

Routes fly north along the middle of a synthetic fractal DEM (:mod:`tfopt.testing`: spectral
synthesis, k^-3.5 power spectrum, 100 m relief, 30 m cells, fixed seed, written once to
``$TMPDIR/tfopt-bench-dem/`` as a GeoTIFF in UTM zone 16N, never committed), 120 km x 24 km,
smoothed by one cell as the Jacksboro example; both EOMs, V = 60 m/s, K = 0.005, a 6 km
margin (with 3 km the 100 km optimum runs along the planning region's edge). A second series
flies the diagonal of the Jacksboro DEM that matplotlib ships (the issue's reproduction, 1.4
to 28 km, tangent EOM). Every static route is checked against :func:`transcription_reference` (a
fine grid path, and the transcription started from it alone, converged under mesh
refinement).

For each route: the kind of answer ``tfopt.solve`` returns (scanned extremal, multiple-shooting
extremal seeded by the global search, local direct path), its J, the first solve's time
(NLPs built, the DEM's spline fitted: "cold") and the median of ``--repeats`` further solves
("warm"), the stages of a corridor solve, and the largest heading residual against the full
costate system. Writes a markdown table (``--output``, default ``benchmarks/long_routes.md``)
and a PNG plot of time and cost per km against length (``--plot``).

Pop-up threats on the 30 km route and on the Jacksboro diagonal time the re-plan, from
scratch and with what the first plan left (``--popup-only`` runs only those, printed), and a
100 km route across a 3601 x 3601 tile the peak memory (in a fresh process; ``--memory``
alone runs only that).

A series in time (``--rendezvous-only`` runs only that, printed) times the same fractal routes
of 10, 30 and 100 km and the Jacksboro diagonal with the target flying at 12 m/s, and the
30 km fractal route and the diagonal with a threat moving across the path, against
:func:`tfopt.verify.timed_reference`.

    python -m benchmarks.long_routes [--repeats 3] [--lengths 1 3 10 30 100] [--no-jacksboro]
        [--no-popup] [--popup-only] [--no-memory] [--memory] [--no-rendezvous]
        [--rendezvous-only]
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import tempfile
import time
from pathlib import Path

DEM_DIR = Path(tempfile.gettempdir()) / "tfopt-bench-dem"
SEED = 20261215
LENGTHS_KM = (1.0, 3.0, 10.0, 30.0, 100.0)
JACKSBORO_FRACTIONS = (0.05, 0.2, 0.4, 0.7, 1.0)  # of the diagonal 36.50,-84.36 -> 36.68,-84.14
TARGETS_S = {30.0: 1.0, 100.0: 5.0}  # the issue's warm targets
DEM_KM = (120.0, 24.0)  # north x east
MARGIN_M = 6000.0


def kind_of(message: str) -> str:
    for kind in ("scanned extremal",
                 "multiple-shooting extremal seeded by the global search in time",
                 "multiple-shooting extremal seeded by the global search", "local direct path"):
        if message.startswith(kind):
            return kind
    return "failed" if not message else message.split(":")[0]


def jacksboro(frac: float):
    import tfopt

    lat = 36.50 + frac * 0.18
    lon = -84.36 + frac * 0.22
    return tfopt.scenario_from_dict({
        "units": "m", "vehicle": {"speed": 60.0, "eom": "tangent"}, "cost": {"K": 0.005},
        "start": {"lat": 36.50, "lon": -84.36}, "target": {"lat": lat, "lon": lon},
        "terrain": {"dem": "mpl-sample:jacksboro_fault_dem.npz", "crs": "EPSG:4326",
                    "smoothing": 1.0, "margin": 1000.0}})


def measure(sc, repeats):
    import tfopt
    from tfopt.problem import ShootingProblem

    distance_km = ShootingProblem.from_scenario(sc).distance / 1000.0
    t = time.perf_counter()
    r = tfopt.solve(sc)
    cold = time.perf_counter() - t
    warm = []
    for _ in range(repeats):
        t = time.perf_counter()
        r = tfopt.solve(sc)
        warm.append(time.perf_counter() - t)
    info = r.solver["plans"][0]
    stages = ""
    if {"corridors", "corridor", "candidates"} & set(info):
        c = info.get("corridor", info)
        parts = [f"lattice {c['lattice']['wall_time_s']:.2f} s "
                 f"({c['lattice']['shape'][0]}x{c['lattice']['shape'][1]}"
                 + (f", {len(c['lattice']['time_weights'])} time weights"
                    if "time_weights" in c["lattice"] else "") + ")"]
        for e in c.get("corridors", c.get("candidates", [])):
            if e.get("dropped"):
                parts.append(f"corridor dropped (lattice J {e['lattice_cost']:.6g})")
                continue
            parts.append(f"IPOPT {e['transcription_s']:.2f} s ({e['intervals']}"
                         + (f"+{e['blocks']}x{e['block_intervals']} at "
                            f"{e['refined_cells_per_interval']:g} cells" if "blocks" in e
                            else f"+{e['refined_intervals']}" if "refined_intervals" in e
                            else "")
                         + " int, "
                         f"{e['ipopt_iterations']} it, {e['trust_rounds']} rounds)"
                         + (f" + shooting {e['shooting_s']:.2f} s ({e['segments']} seg)"
                            if "shooting_s" in e else ""))
        stages = "; ".join(parts)
        heading = c.get("necessary_conditions", {}).get("heading_rad", float("nan"))
    else:
        heading = float("nan")
    return {"km": distance_km, "kind": kind_of(r.message), "J": r.cost, "success": r.success,
            "cold_s": cold, "warm_s": statistics.median(warm) if warm else float("nan"),
            "stages": stages, "heading_rad": heading}


# rendezvous: the fractal routes with the target flying toward the start at RENDEZVOUS_SPEED
# (met after about 5/6 of the route), and the Jacksboro diagonal with the target of
# tests/test_timed.py; the reference (routes up to REFERENCE_KM) is
# tfopt.verify.timed_reference
RENDEZVOUS_SPEED = 12.0  # m/s
RENDEZVOUS_KM = (10.0, 30.0, 100.0)
REFERENCE_KM = 30.0


def rendezvous_route(sc):
    """``sc`` with its target moving toward the start at :data:`RENDEZVOUS_SPEED`."""
    import tfopt

    d = sc.model_dump(mode="json", exclude_none=True)
    d["target"] = {**d["target"], "speed": RENDEZVOUS_SPEED, "heading_deg": 180.0}
    return tfopt.scenario_from_dict(d)


def jacksboro_rendezvous():
    import tfopt

    d = jacksboro(1.0).model_dump(mode="json", exclude_none=True)
    d["target"] = {**d["target"], "speed": RENDEZVOUS_SPEED, "heading_deg": 200.0}
    return tfopt.scenario_from_dict(d)


CROSSING = {"height": 300.0, "area": 4.0e5, "speed": 8.0, "heading_deg": 90.0}


def crossing_threat(sc):
    """``sc`` with a threat (:data:`CROSSING`) moving east that crosses the middle of its
    threat-free optimum when the vehicle gets there (as in tests/test_timed.py)."""
    import numpy as np

    import tfopt

    free = tfopt.solve(sc).trajectory
    mid = len(free["t"]) // 2
    v = np.array([0.0, CROSSING["speed"]])  # (north, east): east in the planning frame
    centre = np.array([free["x"][mid], free["y"][mid]]) - v * free["t"][mid]
    d = sc.model_dump(mode="json", exclude_none=True)
    d["threats"] = [{"x": float(centre[0]), "y": float(centre[1]), **CROSSING}]
    return tfopt.scenario_from_dict(d)


def with_reference(sc, row):
    """``row`` (of :func:`measure`) with the moving reference's J (nan beyond
    :data:`REFERENCE_KM`)."""
    from tfopt.problem import ShootingProblem
    from tfopt.verify import timed_reference

    row["ref"] = (timed_reference(ShootingProblem.from_scenario(sc))[0]
                  if row["km"] <= REFERENCE_KM * 1.01 else float("nan"))
    _, row["tref"], row["tref_change"] = transcription_reference(sc)
    return row


# the references of routes beyond the sparse verifier's reach: fine grid paths of
# tfopt.verify.grid_search (cells along the longer side of the box; where things move, the
# seeds of tfopt.verify.timed_reference), the static one's cost on quarter-cell edges (a
# flyable path: an upper bound), and the transcription started from each path alone, refined
# to one interval per DEM cell and then to two (converged under mesh refinement: the change
# between them is reported); the cheapest is the reference
REFERENCE_GRID_CELLS = 1200


def transcription_reference(sc):
    """``(grid J, reference J, its change from the mesh before)`` of route ``sc`` (grid J nan
    where things move): the Hermite-Simpson transcription of the problem (tfopt's compiled
    NLP; the sparse verifier of :mod:`tfopt.verify` did not finish 1601 knots at 100 km in 8
    minutes) started from each grid path of :data:`REFERENCE_GRID_CELLS` cells, solved at 4
    DEM cells per interval, then at 1 and at 0.5; the cheapest that converges."""
    import math

    import numpy as np

    from tfopt.problem import ShootingProblem
    from tfopt.solvers.corridor import is_static
    from tfopt.solvers.transcription import MESH_QUANTUM, REFINE_TOL, transcribe
    from tfopt.verify import grid_search
    from tfopt.verify.grid import path_cost
    from tfopt.verify.timed import seed_paths

    p = ShootingProblem.from_scenario(sc)
    if is_static(p):
        paths = [grid_search(p, cells=REFERENCE_GRID_CELLS).path]
        bound = path_cost(p, paths[0])
    else:
        paths = seed_paths(p, REFERENCE_GRID_CELLS)
        bound = float("nan")
    best = (float("nan"), float("nan"))
    for path in paths:
        tr = transcribe(p, path)
        costs = []
        for cells in (1.0, 0.5):  # DEM cells per interval (a cell: half a feature length)
            if not tr.success:
                break
            length = float(np.sum(np.hypot(*np.diff(tr.path, axis=0).T)))
            n = MESH_QUANTUM * math.ceil(length / (cells * 0.5 * p.feature_length)
                                         / MESH_QUANTUM)
            tr = transcribe(p, tr, coarse_stage=False, n_intervals=n, tol=REFINE_TOL)
            costs.append(tr.cost)
        if tr.success and len(costs) == 2 and not costs[-1] >= best[0]:
            best = (costs[-1], costs[-1] / costs[0] - 1.0)
    return bound, *best


def rendezvous_table(rows):
    out = ["### In time: a moving target, a moving threat", "",
           f"Rendezvous: the fractal routes with the target flying toward the start at "
           f"{RENDEZVOUS_SPEED:g} m/s, and the Jacksboro diagonal with it flying at "
           f"{RENDEZVOUS_SPEED:g} m/s on heading 200 deg. Moving threat: a 300 m threat "
           "(area 4e5 m^2) flying east at 8 m/s that crosses the middle of the threat-free "
           "optimum when the vehicle gets there (fixed target). Reference: "
           "`tfopt.verify.timed_reference`, the best of the sparse verifier's 401-knot "
           "collocations (target and threats moving) from fine grid paths chosen from the "
           "problem alone (to the target's positions at 1.0 and 1.1 times the still-air "
           "intercept time; blind to the moving threat and with it frozen where it meets the "
           f"blind path); routes up to {REFERENCE_KM:g} km (401 knots do not resolve "
           "100 km). Transcription reference: the transcription started from each of those "
           f"seeds' grid paths at {REFERENCE_GRID_CELLS} cells, refined to 1 and 0.5 DEM "
           "cells per interval (in brackets the change between them), the cheapest.", "",
           "| case | route to the target's start (km) | answer | J | reference J | "
           "J / ref - 1 | transcription reference J | J / it - 1 | cold (s) | warm (s) | "
           "heading residual (rad) | stages (warm) |",
           "|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for name, r in rows:
        out.append(f"| {name} | {r['km']:.1f} | {r['kind']}{'' if r['success'] else ' (FAILED)'}"
                   f" | {r['J']:.6f} | {r['ref']:.6f} | {r['J'] / r['ref'] - 1:+.1e} | "
                   f"{r['tref']:.6f} ({r['tref_change']:+.0e}) | "
                   f"{r['J'] / r['tref'] - 1:+.1e} | "
                   f"{r['cold_s']:.2f} | {r['warm_s']:.2f} | {r['heading_rad']:.1e} | "
                   f"{r['stages']} |")
    return out


POPUP_KM = 30.0
POPUP_THREAT = {"along_km": 15.0, "height": 300.0, "area": 9.0e4, "appears_at": 100.0}
POPUP_TARGET_S = 0.2  # the issue's target for the re-plan (warm)


def replan_stats(sc, repeats):
    """Warm medians of the whole solve and of its last plan (the re-plan, its method's wall
    time) of scenario ``sc`` with one pop-up threat: re-planned with what the first plan left
    (:mod:`tfopt.solvers.corridor`'s memory) and from scratch (memory off); the re-plan's
    split, cost and necessary conditions."""
    import tfopt
    from tfopt.solvers import corridor

    out = {}
    kept = corridor.REPLAN_MEMORY
    try:
        for how, memory in (("scratch", 0), ("replan", kept)):
            corridor.REPLAN_MEMORY = memory
            corridor.forget_plans()
            tfopt.solve(sc)  # builds the NLPs
            total, replan = [], []
            for _ in range(max(repeats, 1)):
                t = time.perf_counter()
                r = tfopt.solve(sc)
                total.append(time.perf_counter() - t)
                replan.append(r.solver["plans"][-1]["wall_time_s"])
            info = r.solver["plans"][-1]
            done = [e for e in info["corridors"] if not e.get("dropped")]
            out[how] = {
                "plans": len(r.plans), "J": r.cost, "replan_J": r.plans[-1].cost,
                "success": r.success, "total_s": statistics.median(total),
                "replan_s": statistics.median(replan),
                "lattice_s": info["lattice"]["wall_time_s"],
                "expanded": info["lattice"]["expanded_nodes"],
                "nodes": info["lattice"]["shape"][0] * info["lattice"]["shape"][1],
                "ipopt_s": sum(e.get("transcription_s", 0.0) for e in done),
                # a failed attempt from the previous extremal included
                "shooting_s": sum(e.get("shooting_s", 0.0) + (0.0 if e.get("reused") else
                                  e.get("reuse_shooting_s", 0.0)) for e in done),
                "seeded": info["seeded_by_previous_plan"], "corridors": len(info["corridors"]),
                "heading_rad": info["necessary_conditions"]["heading_rad"],
                "miss": info["necessary_conditions"]["miss"]}
    finally:
        corridor.REPLAN_MEMORY = kept
        corridor.forget_plans()
    return out


def on_path(sc_without, appears_at_s):
    """A 300 m threat (as :data:`POPUP_THREAT`) over the middle of the path the route
    ``sc_without`` (no threats) is flown on, appearing at ``appears_at_s``: the scenario."""
    import tfopt

    traj = tfopt.solve(sc_without).trajectory
    mid = len(traj["x"]) // 2
    threat = {"x": float(traj["x"][mid]), "y": float(traj["y"][mid]),
              "height": POPUP_THREAT["height"], "area": POPUP_THREAT["area"],
              "appears_at": appears_at_s}
    d = sc_without.model_dump(mode="json", exclude_none=True)
    d["threats"] = [threat]
    return tfopt.scenario_from_dict(d)


def measure_popup(dem, repeats, jacksboro_too=True):
    """Pop-up re-plans (:func:`replan_stats`): the 30 km fractal route with a threat over
    the straight line's middle appearing 100 s (6 km) in (the issue's case; the path passes
    2.3 km from it), the same route with the threat on its path, and the Jacksboro 28 km
    diagonal with one on its path."""
    from tfopt.testing import long_route_scenario

    cases = {"fractal 30 km, threat on the straight line's middle":
             long_route_scenario(dem, POPUP_KM, margin_m=MARGIN_M, threats=[POPUP_THREAT]),
             "fractal 30 km, threat on the path's middle":
             on_path(long_route_scenario(dem, POPUP_KM, margin_m=MARGIN_M), 100.0)}
    if jacksboro_too:
        cases["Jacksboro 28 km, threat on the path's middle"] = on_path(jacksboro(1.0), 100.0)
    return {name: replan_stats(sc, repeats) for name, sc in cases.items()}


def popup_table(popups):
    out = ["| case | re-plan | J of the re-plan | whole solve (s) | re-plan (s) | lattice (s, "
           "nodes expanded) | IPOPT (s) | shooting (s) | seeded by the previous plan | "
           "heading residual (rad) |", "|---|---|---|---|---|---|---|---|---|---|"]
    for name, runs in popups.items():
        for how, r in runs.items():
            out.append(f"| {name} | {'from scratch' if how == 'scratch' else 'with memory'} | "
                       f"{r['replan_J']:.10g}{'' if r['success'] else ' (FAILED)'} | "
                       f"{r['total_s']:.3f} | {r['replan_s']:.3f} | {r['lattice_s']:.3f} "
                       f"({r['expanded']} of 2 x {r['nodes']}) | {r['ipopt_s']:.3f} | "
                       f"{r['shooting_s']:.3f} | {'yes' if r['seeded'] else 'no'} | "
                       f"{r['heading_rad']:.1e} |")
    return out


def table(title, rows):
    out = [f"### {title}", "",
           "| route (km) | answer | J | J / km | cold (s) | warm (s) | grid J | reference J "
           "(its change from 1 to 0.5 cells) | J / ref - 1 | heading residual (rad) | "
           "stages (warm) |", "|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        out.append(f"| {r['km']:.1f} | {r['kind']}{'' if r['success'] else ' (FAILED)'} | "
                   f"{r['J']:.6f} | {r['J'] / r['km']:.4g} | {r['cold_s']:.2f} | "
                   f"{r['warm_s']:.2f} | {r['grid']:.6f} | {r['ref']:.6f} "
                   f"({r['ref_change']:+.0e}) | {r['J'] / r['ref'] - 1:+.1e} | "
                   f"{r['heading_rad']:.1e} | {r['stages']} |")
    return out


def with_static_reference(sc, row):
    """``row`` (of :func:`measure`) with :func:`transcription_reference`'s numbers."""
    row["grid"], row["ref"], row["ref_change"] = transcription_reference(sc)
    return row


def plot(series, path):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(10, 4))
    colours = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    for k, (name, rows) in enumerate(series.items()):
        km = [r["km"] for r in rows]
        c = colours[k % len(colours)]  # one colour a series: warm solid, cold dashed
        ax1.loglog(km, [r["warm_s"] for r in rows], "o-", color=c, label=f"{name}, warm")
        ax1.loglog(km, [r["cold_s"] for r in rows], "x--", color=c, alpha=0.6,
                   label=f"{name}, cold")
        ax2.semilogx(km, [r["J"] / r["km"] for r in rows], "o-", color=c, label=name)
    for km, s in TARGETS_S.items():
        ax1.plot([km], [s], "k*", ms=10)
    ax1.plot([], [], "k*", label="target (warm)")
    ax1.set_xlabel("route length (km)")
    ax1.set_ylabel("solve time (s)")
    ax1.legend(fontsize=7, loc="upper left")
    ax1.grid(True, which="both", alpha=0.3)
    ax2.set_xlabel("route length (km)")
    ax2.set_ylabel("J per km")
    ax2.legend(fontsize=7)
    ax2.grid(True, which="both", alpha=0.3)
    fig.suptitle("tfopt solve: time and cost against route length")
    fig.tight_layout()
    fig.savefig(path, dpi=110)


TILE_CELLS = 3601  # an SRTM 1-arc-second tile's size, here at 30 m: 108 km a side
MEMORY_ROUTE_KM = 100.0
MEMORY_LIMIT_GB = 2.0


def memory_route():
    """Solve a 100 km route (north-east across a 3601 x 3601 fractal tile, 3 km margin) in
    this process; print the peak resident memory (:func:`benchmarks.run.peak_rss_mb`) and
    the solve's result."""
    import tfopt
    from benchmarks.run import peak_rss_mb
    from tfopt.testing import CELL_M, ORIGIN_M, write_fractal_geotiff

    DEM_DIR.mkdir(parents=True, exist_ok=True)
    km = TILE_CELLS * CELL_M / 1000.0
    tile = DEM_DIR / f"fractal_tile_{TILE_CELLS}_seed{SEED}.tif"
    if not tile.exists():
        write_fractal_geotiff(tile, km, km, seed=SEED)
    side = MEMORY_ROUTE_KM * 1000.0 / 2 ** 0.5
    x0, y0 = ORIGIN_M[0] + 3000.0, ORIGIN_M[1] + 3000.0
    sc = tfopt.scenario_from_dict({
        "units": "m", "vehicle": {"speed": 60.0, "eom": "tangent"}, "cost": {"K": 0.005},
        "start": {"x": x0, "y": y0}, "target": {"x": x0 + side, "y": y0 + side},
        "terrain": {"dem": str(tile), "margin": 3000.0, "smoothing": 1.0}})
    t = time.perf_counter()
    r = tfopt.solve(sc)
    wall = time.perf_counter() - t
    peak_gb = peak_rss_mb() / 1024  # (VmHWM: ru_maxrss would carry the parent's peak)
    print(f"peak {peak_gb:.2f} GB; {r.message.split(';')[0]}; J {r.cost:.6g}; {wall:.1f} s")


def measure_memory():
    """:func:`memory_route` in a fresh process; its printed line."""
    import subprocess

    out = subprocess.run([sys.executable, "-c",
                          "from benchmarks.long_routes import memory_route; memory_route()"],
                         capture_output=True, text=True, check=True)
    return out.stdout.strip().splitlines()[-1]


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--lengths", type=float, nargs="*", default=list(LENGTHS_KM))
    ap.add_argument("--no-jacksboro", action="store_true")
    ap.add_argument("--output", default="benchmarks/long_routes.md")
    ap.add_argument("--plot", default="benchmarks/long_routes.png")
    ap.add_argument("--no-popup", action="store_true")
    ap.add_argument("--popup-only", action="store_true",
                    help="only the pop-up re-plans (Jacksboro's too unless --no-jacksboro), "
                    "printed")
    ap.add_argument("--no-memory", action="store_true")
    ap.add_argument("--no-rendezvous", action="store_true")
    ap.add_argument("--rendezvous-only", action="store_true",
                    help="only the rendezvous routes, printed")
    ap.add_argument("--memory", action="store_true",
                    help="only the peak memory of a 100 km route over a 3601 x 3601 tile")
    args = ap.parse_args(argv)
    if args.memory:
        print(measure_memory())
        return
    from tfopt.io import write_text_atomic
    from tfopt.testing import long_route_scenario, write_fractal_geotiff

    DEM_DIR.mkdir(parents=True, exist_ok=True)
    dem = DEM_DIR / f"fractal_{DEM_KM[0]:g}x{DEM_KM[1]:g}km_seed{SEED}.tif"
    if not dem.exists():
        write_fractal_geotiff(dem, *DEM_KM, seed=SEED)
    def rendezvous():
        cases = [("fractal, target moving", rendezvous_route(
            long_route_scenario(dem, km, margin_m=MARGIN_M))) for km in RENDEZVOUS_KM]
        cases.append(("fractal, threat moving",
                      crossing_threat(long_route_scenario(dem, 30.0, margin_m=MARGIN_M))))
        if not args.no_jacksboro:
            cases += [("Jacksboro, target moving", jacksboro_rendezvous()),
                      ("Jacksboro, threat moving", crossing_threat(jacksboro(1.0)))]
        rows = []
        for name, sc in cases:
            print(f"{name} ...", file=sys.stderr, flush=True)
            rows.append((name, with_reference(sc, measure(sc, args.repeats))))
        return rows

    if args.rendezvous_only:  # printed, not written
        print("\n".join(rendezvous_table(rendezvous())))
        return
    if args.popup_only:  # printed, not written: the report needs every part
        print("\n".join(popup_table(measure_popup(dem, args.repeats, not args.no_jacksboro))))
        return
    series = {"fractal DEM, tangent": [], "fractal DEM, simplified": []}
    for km in args.lengths:
        print(f"fractal {km:g} km ...", file=sys.stderr, flush=True)
        for eom in ("tangent", "simplified"):
            sc = long_route_scenario(dem, km, eom=eom, margin_m=MARGIN_M)
            series[f"fractal DEM, {eom}"].append(with_static_reference(
                sc, measure(sc, args.repeats)))
    if not args.no_jacksboro:
        series["Jacksboro"] = []
        for f in JACKSBORO_FRACTIONS:
            print(f"Jacksboro {f:g} of the diagonal ...", file=sys.stderr, flush=True)
            sc = jacksboro(f)
            series["Jacksboro"].append(with_static_reference(sc, measure(sc, args.repeats)))
    popup = (None if args.no_popup
             else measure_popup(dem, args.repeats, not args.no_jacksboro))
    meeting = None if args.no_rendezvous else rendezvous()
    memory = None if args.no_memory else measure_memory()
    load = os.getloadavg()[0]
    lines = ["# Long routes: solve time and cost against route length", "",
             f"{time.strftime('%Y-%m-%d %H:%M')}, {os.cpu_count()} cores, load average at the "
             f"end {load:.1f}; `python -m benchmarks.long_routes --repeats {args.repeats}`. "
             "Warm targets: 30 km <= 1 s, 100 km <= 5 s.", ""]
    lines += ["Reference of a static route: the fine grid path of `tfopt.verify.grid_search` "
              f"({REFERENCE_GRID_CELLS} cells along its box; grid J: its cost on quarter-cell "
              "edges, a flyable path, an upper bound), and the Hermite-Simpson transcription "
              "started from that path alone, at 4 DEM cells per interval, then 1, then 0.5 "
              "(reference J, and in brackets its change from 1 to 0.5 cells: converged under "
              "mesh refinement).", ""]
    for eom in ("tangent", "simplified"):
        lines += table(f"Synthetic fractal DEM (30 m cells, {eom} EOM)",
                       series[f"fractal DEM, {eom}"]) + [""]
    if "Jacksboro" in series:
        lines += table("Jacksboro DEM diagonal (75 m cells after reprojection, tangent EOM)",
                       series["Jacksboro"])
    if meeting is not None:
        lines += [""] + rendezvous_table(meeting)
    if popup is not None:
        lines += ["", "### Pop-up threat re-plans", "",
                  "A 300 m threat (area 9e4 m^2) appears 100 s in; the re-plan from where the "
                  "vehicle is, warm (NLPs built), from scratch and with what the first plan "
                  "left (the lattice's cost-to-go as an A* bound; the same corridor polished "
                  "from the previous extremal). Re-plan: the method's wall time, necessary "
                  f"conditions included; target {POPUP_TARGET_S:g} s (30 km).", ""]
        lines += popup_table(popup)
    if memory is not None:
        lines += ["", "### Peak memory", "",
                  f"A {MEMORY_ROUTE_KM:g} km route across a {TILE_CELLS} x {TILE_CELLS} fractal "
                  f"tile (30 m cells), fresh process (`--memory`): {memory} (limit "
                  f"{MEMORY_LIMIT_GB:g} GB)."]
    write_text_atomic(args.output, "\n".join(lines) + "\n")
    if meeting is not None:  # the rendezvous routes join the plot
        series["fractal DEM, target moving"] = [r for name, r in meeting
                                                if name == "fractal, target moving"]
    plot(series, args.plot)
    print("\n".join(lines))


if __name__ == "__main__":
    main()
