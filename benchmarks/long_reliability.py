"""Random long routes: the corridor pipeline against two independent references.

Routes of 10-30 km in random directions over the fractal DEM of :mod:`benchmarks.long_routes`
(30 m cells) and over the Jacksboro DEM (75 m cells after reprojection), drawn from one seed.
For each: ``tfopt.solve``'s J against

* the best path of a fine wide-stencil lattice (:func:`tfopt.verify.grid_search`, 240 cells
  a side), its cost evaluated again on edges cut to a quarter of a DEM cell (the lattice's
  own three-point Simpson rule over edges of several 30 m cells undercut the fractal routes'
  optima by up to 0.8 %): a flyable path, so an upper bound of the optimum, and
* a 401-knot IPOPT collocation (:func:`tfopt.verify.sparse_refine`, the DEM as one B-spline)
  started from that lattice path, the better of starting directly and after a 101-knot mesh.

A route passes when it succeeds, J <= grid J (1 + 1e-4) and J <= reference J (1 + 1e-3) (the
issue's 0.1 %; the reference is a local method started from the grid path, and can end in a
dearer local optimum than the corridor search's). Writes a markdown table (``--output``).

With ``--moving`` the targets move (at 0.1-0.35 V in a random direction; the rendezvous
search of :mod:`tfopt.solvers.rendezvous`). The grid path then ends on a point, not on the
moving target, so it bounds nothing; the reference is :func:`tfopt.verify.timed_reference`
(the best of the 401-knot collocations with the target moving, started from fine grid paths
to where the target is at 1.0 and 1.1 times the still-air intercept time), and a route
passes when it succeeds and J <= reference J (1 + 1e-3).

    python -m benchmarks.long_reliability [--routes 10] [--seed 1] [--moving]
"""

from __future__ import annotations

import argparse
import math
import os
import sys
import time

import numpy as np

GRID_UNDERCUT = 1e-4
REFERENCE_RTOL = 1e-3
LENGTH_KM = (10.0, 30.0)
JACKSBORO_BOX = (36.50, 36.68, -84.36, -84.14)  # lat, lat, lon, lon of the routes' ends
TARGET_SPEED = (0.1, 0.35)  # of the airspeed, with --moving


def fractal_route(rng, dem):
    """A route of random length and direction inside the fractal DEM's usable strip."""
    from benchmarks.long_routes import DEM_KM, MARGIN_M
    from tfopt.testing import ORIGIN_M

    north_m, east_m = (1000.0 * v for v in DEM_KM)
    while True:
        length = 1000.0 * rng.uniform(*LENGTH_KM)
        angle = rng.uniform(-0.35, 0.35) + (math.pi if rng.random() < 0.5 else 0.0)
        dx, dy = length * math.cos(angle), length * math.sin(angle)
        lo_x, hi_x = MARGIN_M - min(dx, 0.0), north_m - MARGIN_M - max(dx, 0.0)
        lo_y, hi_y = MARGIN_M - min(dy, 0.0), east_m - MARGIN_M - max(dy, 0.0)
        if lo_x < hi_x and lo_y < hi_y:
            break
    x0 = ORIGIN_M[0] + rng.uniform(lo_x, hi_x)
    y0 = ORIGIN_M[1] + rng.uniform(lo_y, hi_y)
    return {"units": "m", "vehicle": {"speed": 60.0, "eom": "tangent"}, "cost": {"K": 0.005},
            "start": {"x": x0, "y": y0}, "target": {"x": x0 + dx, "y": y0 + dy},
            "terrain": {"dem": str(dem), "margin": MARGIN_M, "smoothing": 1.0}}


def jacksboro_route(rng):
    """A route of 10 km or more between random points of the Jacksboro DEM's box."""
    lat0, lat1, lon0, lon1 = JACKSBORO_BOX
    while True:
        a = (rng.uniform(lat0, lat1), rng.uniform(lon0, lon1))
        b = (rng.uniform(lat0, lat1), rng.uniform(lon0, lon1))
        km = math.hypot((a[0] - b[0]) * 111.0, (a[1] - b[1]) * 111.0 * math.cos(0.637))
        if LENGTH_KM[0] <= km <= LENGTH_KM[1]:
            break
    return {"units": "m", "vehicle": {"speed": 60.0, "eom": "tangent"}, "cost": {"K": 0.005},
            "start": {"lat": a[0], "lon": a[1]}, "target": {"lat": b[0], "lon": b[1]},
            "terrain": {"dem": "mpl-sample:jacksboro_fault_dem.npz", "crs": "EPSG:4326",
                        "smoothing": 1.0, "margin": 1000.0}}


def moving(rng, spec):
    """``spec`` with its target moving (see the module docstring), or None when the target
    leaves the planning region before the still-air intercept."""
    import tfopt
    from tfopt.problem import ShootingProblem
    from tfopt.verify.timed import SEED_TIMES

    V = spec["vehicle"]["speed"]
    spec = {**spec, "target": {**spec["target"], "speed": V * rng.uniform(*TARGET_SPEED),
                               "heading_deg": rng.uniform(0.0, 360.0)}}
    p = ShootingProblem.from_scenario(tfopt.scenario_from_dict(spec))
    T = p.still_air_intercept()[0]
    at = p.target_position(p.t0 + max(SEED_TIMES) * T)  # (the reference's last seed)
    b = p.box
    return spec if b[0] < at[0] < b[1] and b[2] < at[1] < b[3] else None


def check(spec):
    """Solve one route and its references; a row of the table."""
    import tfopt
    from tfopt.problem import ShootingProblem
    from tfopt.verify import grid_search, sparse_refine, timed_reference
    from tfopt.verify.grid import path_cost

    sc = tfopt.scenario_from_dict(spec)
    p = ShootingProblem.from_scenario(sc)
    t = time.perf_counter()
    r = tfopt.solve(sc)
    solve_s = time.perf_counter() - t
    if np.any(p.target[2:]):
        ref = timed_reference(p)[0]
        return {"km": p.distance / 1000.0, "J": r.cost, "grid": math.nan, "ref": ref,
                "solve_s": solve_s, "kind": r.message.split(":")[0],
                "ok": bool(r.success and r.cost <= ref * (1.0 + REFERENCE_RTOL))}
    grid = grid_search(p, cells=240)
    grid_cost = path_cost(p, grid.path)
    refs = [sparse_refine(p, grid.path, nodes=n)[-1] for n in ((401,), (101, 401))]
    good = [d for d in refs if d.success]
    ref = min(good, key=lambda d: d.cost).cost if good else math.nan
    ok = bool(r.success and r.cost <= grid_cost * (1.0 + GRID_UNDERCUT)
              and r.cost <= ref * (1.0 + REFERENCE_RTOL))
    return {"km": p.distance / 1000.0, "J": r.cost, "grid": grid_cost, "ref": ref,
            "solve_s": solve_s, "kind": r.message.split(":")[0], "ok": ok}


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--routes", type=int, default=10, help="routes per DEM")
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--moving", action="store_true", help="moving targets (rendezvous)")
    ap.add_argument("--output", default=None,
                    help="default benchmarks/long_reliability.md, or long_rendezvous.md with "
                    "--moving")
    args = ap.parse_args(argv)
    output = args.output or ("benchmarks/long_rendezvous.md" if args.moving
                             else "benchmarks/long_reliability.md")
    from benchmarks.long_routes import DEM_DIR, DEM_KM, SEED
    from tfopt.io import write_text_atomic
    from tfopt.testing import write_fractal_geotiff

    DEM_DIR.mkdir(parents=True, exist_ok=True)
    dem = DEM_DIR / f"fractal_{DEM_KM[0]:g}x{DEM_KM[1]:g}km_seed{SEED}.tif"
    if not dem.exists():
        write_fractal_geotiff(dem, *DEM_KM, seed=SEED)
    rng = np.random.default_rng(args.seed)
    draws = {"fractal": lambda: fractal_route(rng, dem), "Jacksboro": lambda: jacksboro_route(rng)}
    specs = []
    for name, draw in draws.items():
        while sum(n == name for n, _ in specs) < args.routes:
            spec = draw()
            spec = moving(rng, spec) if args.moving else spec
            if spec is not None:
                specs.append((name, spec))
    lines = ["| DEM | route (km) | answer | J | grid path J (fine) | reference J | J / ref - 1 "
             "| solve (s) | pass |", "|---|---|---|---|---|---|---|---|---|"]
    passed = 0
    for name, spec in specs:
        print(f"{name} route {len(lines) - 1} ...", file=sys.stderr, flush=True)
        row = check(spec)
        passed += row["ok"]
        lines.append(f"| {name} | {row['km']:.1f} | {row['kind']} | {row['J']:.6f} | "
                     f"{row['grid']:.6f} | {row['ref']:.6f} | {row['J'] / row['ref'] - 1:+.2e} | "
                     f"{row['solve_s']:.2f} | {'yes' if row['ok'] else 'NO'} |")
    rule = (f"J <= reference J (1 + {REFERENCE_RTOL:g}); the targets move at "
            f"{TARGET_SPEED[0]:g}-{TARGET_SPEED[1]:g} V" if args.moving else
            f"J <= grid J (1 + {GRID_UNDERCUT:g}), J <= reference J (1 + {REFERENCE_RTOL:g})")
    title = ("# Random long rendezvous routes against a sparse collocation" if args.moving
             else "# Random long routes against the grid search and a sparse collocation")
    head = [title, "",
            f"{time.strftime('%Y-%m-%d %H:%M')}, load average {os.getloadavg()[0]:.1f}; "
            f"`python -m benchmarks.long_reliability --routes {args.routes} --seed "
            f"{args.seed}{' --moving' if args.moving else ''}`: {passed} of {len(specs)} pass "
            f"({rule}).", ""]
    write_text_atomic(output, "\n".join(head + lines) + "\n")
    print("\n".join(head + lines))


if __name__ == "__main__":
    main()
