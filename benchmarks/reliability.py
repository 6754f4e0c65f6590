"""Does the default solver find the global optimum? Random scenarios against a dense reference.

Run from the repository root::

    python -m benchmarks.reliability                 # 200 fixed-target + 200 moving-target cases
    python -m benchmarks.reliability --cases 20 --seed 7 --kind moving
    python -m benchmarks.reliability --kind dem       # 200 routes over the Jacksboro DEM
    python -m benchmarks.reliability --reference-cache /tmp/ref.json   # references once
    python -m benchmarks.reliability --set auto.HEADING_SAMPLES=120    # try a setting

Each case is a random scenario on the paper's geometry (start (500, 1800) ft, target
(500, 200) ft or a moving one): one to three hills, up to two threats (static for the
fixed-target cases, moving for the others), a uniform wind or a vortex, either EOM; or, for
``--kind dem``, a fixed-target route of 2-7 km over the Jacksboro DEM (real terrain, 75 m
cells after reprojection) in any direction, up to two static threats near the straight line,
sometimes a uniform wind, either EOM, K = 0.002, 0.005 or 0.01 (:func:`random_dem_case`). It is
solved by ``tfopt.solve`` with the shipped settings and by the *reference*: the same
shooting problem searched far more densely (:data:`REFERENCE`: 8x the headings, 3x the
levels of H0, 5x the Newton starts, one more refinement round; over the DEM also at half
the scan's step). A case *misses* when the
shipped solver's J exceeds by more than 0.1 % (the issue's tolerance) the best J known:
the reference's, or the cost of the cheapest flyable two-leg path
(``ShootingProblem.cost_bound``: an independent upper bound, which exposes cases where
shooting itself fails, the reference included); or if it fails where a path is known.
Speed must never buy a miss: every change to the solver's settings is checked here before
it lands.

This is a sampled check, not a proof; it prints every miss with its seed so it can be
replayed. Nothing here is a test (it takes minutes).
"""

from __future__ import annotations

import argparse
import contextlib
import json
import math
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
if not __package__:
    sys.path.insert(0, str(ROOT))

TOLERANCE = 1e-3
# the reference's settings, by module of tfopt.solvers
REFERENCE = {"auto": {"HEADING_SAMPLES": 1440},
             "scan": {"SCAN_ROUNDS": 6},
             "levels": {"GRID_HEADINGS": 960, "GRID_HAMILTONIANS": 63, "NEWTON_STARTS": 200,
                        "FALLBACK_STARTS": 50, "FALLBACK_EVERY_ROOT": True,
                        "LEVEL_MISS": 1e-6}}
# over a DEM the scan's step is set by the cells (tfopt.problem.COARSE_STEPS_PER_FEATURE):
# the reference also scans at a step half as long
REFERENCE_DEM = {**REFERENCE, "problem": {"COARSE_STEPS_PER_FEATURE": 4}}


def random_case(rng: np.random.Generator, moving: bool) -> dict:
    """A random scenario dict on the paper's geometry."""
    hills = [{"x": float(rng.uniform(200, 800)), "y": float(rng.uniform(500, 1500)),
              "height": float(rng.uniform(50, 400)), "area": float(rng.uniform(2e4, 2e5))}
             for _ in range(int(rng.integers(1, 4)))]
    threats = []
    for _ in range(int(rng.integers(0, 3))):
        th = {"x": float(rng.uniform(200, 800)), "y": float(rng.uniform(300, 1700)),
              "height": float(rng.uniform(100, 600)), "area": float(rng.uniform(1e4, 6e4))}
        if moving:
            th.update(speed=float(rng.uniform(0, 25)), heading_deg=float(rng.uniform(0, 360)))
        threats.append(th)
    data = {"name": "random", "units": "ft",
            "vehicle": {"speed": 100.0,
                        "eom": str(rng.choice(["tangent", "simplified"]))},
            "cost": {"K": float(rng.choice([0.003, 0.01, 0.03]))},
            "start": {"x": 500.0, "y": 1800.0},
            "target": {"x": 500.0, "y": 200.0},
            "terrain": {"hills": hills}, "threats": threats}
    if moving:
        data["target"] = {"x": float(rng.uniform(300, 900)), "y": float(rng.uniform(100, 600)),
                          "speed": float(rng.uniform(5, 40)),
                          "heading_deg": float(rng.uniform(0, 360))}
    wind = rng.integers(0, 3)
    if wind == 1:
        data["wind"] = {"uniform": [float(rng.uniform(-15, 15)), float(rng.uniform(-15, 15))]}
    elif wind == 2:
        data["wind"] = {"vortices": [{"x": float(rng.uniform(300, 700)),
                                      "y": float(rng.uniform(600, 1400)),
                                      "strength": float(rng.uniform(5, 25)),
                                      "area": float(rng.uniform(1e5, 6e5)),
                                      "direction": str(rng.choice(["clockwise",
                                                                   "counterclockwise"]))}]}
    return data


# the DEM cases: Jacksboro (matplotlib's sample DEM, lat 36.446-36.733, lon -84.414 to
# -84.078), start and target this far inside its edges and this far apart
DEM_INSET_DEG = 0.03
DEM_ROUTE_M = (2000.0, 7000.0)
M_PER_DEG_LAT = 111_000.0


def random_dem_case(rng: np.random.Generator) -> dict:
    """A random fixed-target scenario over the Jacksboro DEM: a 2-7 km route, either EOM,
    up to two static threats near the straight line, sometimes a uniform wind."""
    lat0, lat1, lon0, lon1 = 36.446, 36.733, -84.414, -84.078
    m_per_deg_lon = M_PER_DEG_LAT * math.cos(math.radians(36.6))
    while True:
        lat = float(rng.uniform(lat0 + DEM_INSET_DEG, lat1 - DEM_INSET_DEG))
        lon = float(rng.uniform(lon0 + DEM_INSET_DEG, lon1 - DEM_INSET_DEG))
        d, a = float(rng.uniform(*DEM_ROUTE_M)), float(rng.uniform(0, 2 * math.pi))
        tlat, tlon = lat + d * math.cos(a) / M_PER_DEG_LAT, lon + d * math.sin(a) / m_per_deg_lon
        if (lat0 + DEM_INSET_DEG < tlat < lat1 - DEM_INSET_DEG
                and lon0 + DEM_INSET_DEG < tlon < lon1 - DEM_INSET_DEG):
            break
    threats = []
    for _ in range(int(rng.integers(0, 3))):
        f, off = float(rng.uniform(0.2, 0.8)), float(rng.uniform(-800, 800))
        threats.append({"lat": lat + f * (tlat - lat) - off * math.sin(a) / M_PER_DEG_LAT,
                        "lon": lon + f * (tlon - lon) + off * math.cos(a) / m_per_deg_lon,
                        "height": float(rng.uniform(100, 400)),
                        "area": float(rng.uniform(3e4, 2e5))})
    data = {"name": "random-dem", "units": "m",
            "vehicle": {"speed": 60.0, "eom": str(rng.choice(["tangent", "simplified"]))},
            "cost": {"K": float(rng.choice([0.002, 0.005, 0.01]))},
            "start": {"lat": lat, "lon": lon}, "target": {"lat": tlat, "lon": tlon},
            "terrain": {"dem": "mpl-sample:jacksboro_fault_dem.npz", "crs": "EPSG:4326",
                        "smoothing": 1.0},
            "threats": threats}
    if rng.integers(0, 2):
        data["wind"] = {"uniform": [float(rng.uniform(-8, 8)), float(rng.uniform(-8, 8))]}
    return data


@contextlib.contextmanager
def settings(values: dict):
    """tfopt.solvers with ``values`` (``{module: {name: value}}``, modules of
    tfopt.solvers, or ``problem`` for tfopt.problem), restored afterwards."""
    import importlib

    modules = {m: importlib.import_module("tfopt.problem" if m == "problem"
                                          else f"tfopt.solvers.{m}") for m in values}
    saved = {(m, k): getattr(modules[m], k) for m, kv in values.items() for k in kv}
    for m, kv in values.items():
        for k, v in kv.items():
            if not hasattr(modules[m], k):
                raise SystemExit(f"--set: tfopt.solvers.{m} has no setting {k}")
            setattr(modules[m], k, v)
    try:
        yield
    finally:
        for (m, k), v in saved.items():
            setattr(modules[m], k, v)


def reference_settings(kind: str = "fixed"):
    """tfopt.solvers with the dense :data:`REFERENCE` settings (:data:`REFERENCE_DEM` for
    the DEM cases), restored afterwards."""
    return settings(REFERENCE_DEM if kind == "dem" else REFERENCE)


def parse_settings(items: list[str]) -> dict:
    """``["scan.SCAN_ROUNDS=4", ...]`` as ``{"scan": {"SCAN_ROUNDS": 4}}`` (numbers)."""
    out: dict = {}
    for item in items:
        name, _, value = item.partition("=")
        module, _, key = name.partition(".")
        if not (module and key and value):
            raise SystemExit(f"--set {item!r}: expected module.NAME=number")
        out.setdefault(module, {})[key] = float(value) if "." in value or "e" in value \
            else int(value)
    return out


def run(kind: str, cases: int, seed: int, cache: dict | None = None,
        shipped_settings: dict | None = None) -> list[dict]:
    """Solve the cases; ``cache`` maps ``"kind-seed"`` to reference costs already known
    (read and extended: the reference is the slow part); ``shipped_settings`` (as
    :func:`settings`) change the shipped solver's."""
    import tfopt
    from tfopt.problem import ShootingProblem
    from tfopt.scenario import scenario_from_dict

    cache = {} if cache is None else cache
    rows = []
    for i in range(cases):
        case_seed = seed * 100_000 + i
        rng = np.random.default_rng(case_seed)
        data = random_dem_case(rng) if kind == "dem" else random_case(rng, kind == "moving")
        sc = scenario_from_dict(data, f"random-{kind}-{case_seed}")
        with settings(shipped_settings or {}):
            t = time.perf_counter()
            shipped = tfopt.solve(sc)
            elapsed = time.perf_counter() - t
        key = f"{kind}-{case_seed}"
        if key not in cache:
            with reference_settings(kind):
                ref = tfopt.solve(sc)
            cache[key] = ref.cost if ref.success else math.inf
        j, jr = shipped.cost if shipped.success else math.inf, cache[key]
        bound = ShootingProblem.from_scenario(sc).cost_bound
        best = min(jr, bound)  # what is known to be flyable
        rel = j / best - 1.0 if math.isfinite(best) else math.nan
        miss = (math.isfinite(best) and not math.isfinite(j)) or rel > TOLERANCE
        evaluations = int(shipped.solver.get("evaluations", 0))
        rows.append({"kind": kind, "seed": case_seed, "J": j, "J_ref": jr, "bound": bound,
                     "rel": rel, "ms": 1e3 * elapsed, "evaluations": evaluations, "miss": miss,
                     "both": miss and bound < jr * (1 - TOLERANCE)})
        flag = ("MISS (the reference too: a two-leg path is cheaper)" if rows[-1]["both"]
                else "MISS" if miss else "ok")
        print(f"{kind:7s} seed {case_seed:8d}: J {j:12.6f}  ref {jr:12.6f}  two-leg "
              f"{bound:12.6f}  rel {rel:+.2e}  {1e3 * elapsed:7.1f} ms  {evaluations:6d} "
              f"extremals  {flag}", flush=True)
    return rows


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cases", type=int, default=200)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--kind", choices=["fixed", "moving", "dem", "both", "all"], default="both",
                    help="both: fixed and moving; all: also the DEM cases")
    ap.add_argument("--reference-cache", type=Path, metavar="JSON",
                    help="reuse (and extend) the reference costs kept in this file")
    ap.add_argument("--set", nargs="*", default=[], metavar="MODULE.NAME=VALUE",
                    help="change a setting of tfopt.solvers.MODULE for the shipped solver")
    ap.add_argument("--rows", type=Path, metavar="JSON", help="write every case's row here")
    args = ap.parse_args(argv)
    shipped = parse_settings(args.set)
    kinds = {"both": ["fixed", "moving"], "all": ["fixed", "moving", "dem"]}.get(args.kind,
                                                                              [args.kind])
    path = args.reference_cache
    cache = json.loads(path.read_text()) if path and path.exists() else {}
    try:
        rows = [r for k in kinds for r in run(k, args.cases, args.seed, cache, shipped)]
    finally:
        if path:
            path.write_text(json.dumps(cache, indent=1))
    if args.rows:
        args.rows.write_text(json.dumps(rows, indent=1))
    for k in kinds:
        sub = [r for r in rows if r["kind"] == k]
        misses = [r["seed"] for r in sub if r["miss"]]
        worst = max((r["rel"] for r in sub if math.isfinite(r["rel"])), default=math.nan)
        both = [r["seed"] for r in sub if r["both"]]
        print(f"{k}: {len(sub) - len(misses)}/{len(sub)} within {TOLERANCE:.0e} of the best "
              f"known J (worst {worst:+.1e}); median {np.median([r['ms'] for r in sub]):.1f} "
              f"ms, {sum(r['evaluations'] for r in sub)} extremals in all; misses: "
              f"{misses or 'none'}; of them the reference missed too (a two-leg path is "
              f"cheaper): {both or 'none'}")
    return 1 if any(r["miss"] for r in rows) else 0


if __name__ == "__main__":
    sys.exit(main())
