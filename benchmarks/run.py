"""tfopt's benchmark suite: solve times, costs and peers, in one table.

Run from the repository root (needs the ``bench`` extra: ``pip install -e '.[bench]'``)::

    python -m benchmarks.run                       # full run, about 5-8 minutes on 2 cores
    python -m benchmarks.run --quick               # fewer repeats, about 3 minutes
    python -m benchmarks.run --output benchmarks/results.md   # (the default output)
    python benchmarks/run.py --quick               # the same, as a script

It prints the tables and writes them as markdown to ``--output``. See benchmarks/README.md
for what is measured and what each column means. Nothing here is a test: no timing is
asserted, the "targets" table only reports.
"""

from __future__ import annotations

import argparse
import datetime
import json
import math
import os
import platform
import resource
import subprocess
import sys
import tempfile
import time
import tomllib
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
if not __package__:  # run as a script (python benchmarks/run.py): make `benchmarks` importable
    sys.path.insert(0, str(ROOT))
EXAMPLES = ROOT / "examples"
DEM_DIR = Path(tempfile.gettempdir()) / "tfopt-bench-dem"  # synthetic DEMs: never committed

GRID_MATCH = 5e-3  # the grid peers' accuracy: their discretisation floor is ~0.1-1 %
GRID_CELLS = (60, 120, 240, 480)
GLOBAL_TOLERANCE = 1e-3  # the issue's "within 0.1 % of the global optimum"
SCALE_SIZES = (256, 1024, 3601)
SCALE_CELL_M = 30.0
SCALE_CENTRE = (4_000_000.0, 600_000.0)  # (northing, easting), EPSG:32616
SCALE_OFFSET_M = 1400.0  # start / target at the centre -/+ this in both axes (3.96 km apart)


# -- scenarios -------------------------------------------------------------------------------
@dataclass(frozen=True)
class Case:
    key: str
    label: str
    toml: str
    overrides: dict = field(default_factory=dict)  # {"terrain.margin": 400.0}
    replan: bool = False  # time one re-plan from the pop-up time, not the whole flight
    casadi_init: str = "grid"  # "grid": the grid search's path; "straight": a straight line


CASES = (
    Case("hill", "single hill, simplified", "hill.toml"),
    Case("hill_cw", "hill, tangent, clockwise wind", "hill_wind_clockwise.toml"),
    Case("hill_ccw", "hill, tangent, counterclockwise wind", "hill_wind_counterclockwise.toml"),
    Case("moving_simplified", "moving target + 2 moving threats, simplified",
         "moving_target_simplified.toml", casadi_init="straight"),
    Case("moving_tangent", "moving target + 2 moving threats, tangent",
         "moving_target_tangent.toml", casadi_init="straight"),
    Case("jacksboro", "real DEM (Jacksboro), default region", "jacksboro.toml"),
    Case("jacksboro_small", "real DEM (Jacksboro), margin 400 m", "jacksboro.toml",
         {"terrain.margin": 400.0}),
    Case("popup", "pop-up replan at t = 35 s (Jacksboro)", "jacksboro_popup.toml", replan=True),
)
CASE_BY_KEY = {c.key: c for c in CASES}


def load_case(case: Case):
    """The validated scenario of a case (overrides applied to the TOML's dict)."""
    from tfopt.scenario import scenario_from_dict

    path = EXAMPLES / case.toml
    data = tomllib.loads(path.read_text(encoding="utf-8"))
    for dotted, value in case.overrides.items():
        node = data
        *parents, last = dotted.split(".")
        for k in parents:
            node = node.setdefault(k, {})
        node[last] = value
    return scenario_from_dict(data, str(path), base_dir=path.parent)


def replan_state(scenario):
    """``(tp, (x, y))``: the first pop-up time and where the flown path is then."""
    import tfopt

    result = tfopt.solve(scenario)
    plan = result.plans[1]
    return plan.time_made, (float(plan.trajectory["x"][0]), float(plan.trajectory["y"][0]))


def replan_problem(scenario, tp, position):
    from tfopt.problem import ShootingProblem

    return ShootingProblem.from_scenario(scenario, t0=tp, position=position)


def auto_task(case, scenario, state):
    """A zero-argument call that does one tfopt solve; returns (J, target met)."""
    import tfopt
    from tfopt.solvers.auto import solve_auto

    if case.replan:
        def run():
            out = solve_auto(replan_problem(scenario, *state))
            return (out.best.cost if out.best else math.nan), out.success
    else:
        def run():
            r = tfopt.solve(scenario)
            return r.cost, r.success
    return run


def paper_task(case, scenario, state):
    import tfopt
    from tfopt.solvers.paper import solve_paper

    if case.replan:
        def run():
            out = solve_paper(replan_problem(scenario, *state), rng=np.random.default_rng(0),
                              options=scenario.solver)
            return (out.best.cost if out.best else math.nan), out.success
    else:
        def run():
            r = tfopt.solve(scenario, method="paper", seed=0)
            return r.cost, r.success
    return run


# -- measurement helpers ---------------------------------------------------------------------
def repeat(fn, n, warmup=1):
    """``(times_s, last output)`` of n timed calls after ``warmup`` untimed ones."""
    out = None
    for _ in range(warmup):
        out = fn()
    times = []
    for _ in range(n):
        t = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - t)
    return np.array(times), out


def median_iqr_ms(times):
    q25, q50, q75 = np.percentile(np.asarray(times) * 1e3, [25, 50, 75])
    return float(q50), float(q75 - q25)


def child(args, timeout=600):
    """Run ``python -m benchmarks.run ARGS`` in a fresh process; its JSON answer."""
    env = {**os.environ, "PYTHONPATH": str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", "")}
    proc = subprocess.run([sys.executable, "-m", "benchmarks.run", *args], cwd=ROOT, env=env,
                          capture_output=True, text=True, timeout=timeout)
    if proc.returncode != 0:
        raise RuntimeError(f"child {args} failed:\n{proc.stderr[-2000:]}")
    return json.loads(proc.stdout.strip().splitlines()[-1])


def peak_rss_mb():
    """This process's peak resident memory (MB).

    VmHWM of /proc/self/status, the high-water mark of this program's own address space:
    getrusage's ru_maxrss is not used because Linux carries it over from the parent across
    fork + exec, so a child of a big parent would report the parent's peak.
    """
    try:
        for line in Path("/proc/self/status").read_text().splitlines():
            if line.startswith("VmHWM:"):
                return int(line.split()[1]) / 1024.0
    except OSError:
        pass
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0  # KiB on Linux


def cold_child(key, state):
    """In a fresh process: import tfopt, load the case, time its first solve."""
    t = time.perf_counter()
    import tfopt  # noqa: F401

    import_s = time.perf_counter() - t
    case = CASE_BY_KEY[key]
    t = time.perf_counter()
    scenario = load_case(case)
    load_s = time.perf_counter() - t
    run = auto_task(case, scenario, state)
    t = time.perf_counter()
    cost, ok = run()
    solve_s = time.perf_counter() - t
    return {"import_s": import_s, "load_s": load_s, "solve_s": solve_s, "cost": cost, "ok": ok,
            "peak_rss_mb": peak_rss_mb()}


# -- rows ------------------------------------------------------------------------------------
@dataclass
class Row:
    scenario: str
    method: str
    warm_ms: float
    iqr_ms: float
    cold_s: float
    cost: float
    ok: bool
    notes: str
    in_best: bool = True  # counts toward J_best (continuous methods on the exact physics)
    rel: float = math.nan


def fmt(x, spec):
    return "—" if x is None or (isinstance(x, float) and not math.isfinite(x)) else format(x, spec)


def fmt_rel(r):
    if not math.isfinite(r):
        return "—"
    return "0 (best)" if r == 0.0 else f"{r:+.2e}"


def bench_case(case, n_warm, n_paper, n_peer, log):
    """All rows of one scenario."""
    from benchmarks import casadi_peer, fmm_peer
    from tfopt.problem import ShootingProblem
    from tfopt.scenario import model
    from tfopt.verify import grid_search
    from tfopt.verify.grid import default_box as grid_default_box

    rows = []
    scenario = load_case(case)
    state = replan_state(scenario) if case.replan else None
    problem = (replan_problem(scenario, *state) if case.replan
               else ShootingProblem.from_scenario(scenario))
    region = ""
    d = model.dem_terrain(scenario)
    if d is not None:
        shape = d[0][2].shape
        region = f"region {shape[0]} x {shape[1]} cells; "

    # tfopt auto, warm
    times, (j_auto, ok_auto) = repeat(auto_task(case, scenario, state), n_warm)
    med, iqr = median_iqr_ms(times)
    log(f"  auto: {med:.1f} ms, J = {j_auto:.6f}")
    cold = child(["--cold", case.key] + ([json.dumps(state)] if case.replan else []))
    what = "one re-plan (problem + solve_auto)" if case.replan else "tfopt.solve"
    rows.append(Row(case.label, "tfopt auto", med, iqr, cold["solve_s"], j_auto, ok_auto,
                    f"{region}{what}; target {'met' if ok_auto else 'NOT met'}; "
                    f"cold import {cold['import_s']:.2f} s + load {cold['load_s']:.2f} s"))

    # the paper's GA + conjugate gradients
    times, (j_paper, ok_paper) = repeat(paper_task(case, scenario, state), n_paper)
    med, iqr = median_iqr_ms(times)
    log(f"  paper: {med:.1f} ms, J = {j_paper:.6f}")
    rows.append(Row(case.label, "paper GA + CG", med, iqr, math.nan, j_paper, ok_paper,
                    f"seed 0, {n_paper} runs; target {'met' if ok_paper else 'NOT met'} "
                    "(its own 0.1 % miss tolerance)"))

    # grid search (static problems only): seeds CasADi, and is a peer at ~0.5 %
    static = problem.hamiltonian_known
    grid_path = None
    if static:
        seed_times, found = repeat(lambda: grid_search(problem), max(3, n_peer // 3))
        grid_path, seed_s = found.path, float(np.median(seed_times))

    # CasADi + IPOPT at matched accuracy
    init = grid_path if case.casadi_init == "grid" else None
    cas, history, matched = casadi_peer.matched_mesh(problem, j_auto, init, repeats=n_peer)
    med, iqr = median_iqr_ms(cas.times_s)
    mesh = ", ".join(f"{h.nodes}: {h.cost / j_auto - 1:+.1e}" for h in history)
    log(f"  casadi: {cas.nodes} nodes, {med:.1f} ms, J = {cas.cost:.6f} ({mesh})")
    seeded = (f"init grid-search path (240 cells, {seed_s:.2f} s, not counted)"
              if init is not None else "init straight line")
    if init is not None:
        # what the local method finds without the global seed
        line = casadi_peer.solve_casadi(problem, cas.nodes, None)
        seeded += (f"; from a straight line instead: J/J_tfopt-1 = "
                   f"{line.cost / j_auto - 1:+.1e} in {1e3 * line.solve_s:.0f} ms"
                   + ("" if line.success else f" ({line.status})"))
    rows.append(Row(case.label, "CasADi + IPOPT (H-S)", med, iqr, cas.setup_s + cas.solve_s,
                    cas.cost, cas.success and cas.terminal_miss < 1e-6 * problem.distance,
                    f"{cas.nodes} nodes ({'matched' if matched else 'NO match, converged'}); "
                    f"{seeded}; {cas.iterations} iter; setup {cas.setup_s:.2f} s; "
                    f"J/J_tfopt-1 by nodes {mesh}"))
    if init is not None:
        # what a user must run to get CasADi's answer: its seed (a global search) and it
        rows.append(Row(case.label, "CasADi + its grid-search seed", med + 1e3 * seed_s, iqr,
                        math.nan, cas.cost, cas.success,
                        f"the CasADi row plus the median {1e3 * seed_s:.0f} ms of the grid "
                        "search (240 cells) that gives it the right basin (IQR: the CasADi "
                        "row's alone); not counted in J_best (same J)", in_best=False))
    if problem.fields.dem is not None and not case.replan:
        # the same with CasADi's own spline through the samples (not tfopt's terrain)
        grid = model.dem_grid(scenario).crop(*model.planning_region(scenario))
        other = casadi_peer.solve_casadi(problem, cas.nodes, init, dem="interpolant",
                                         dem_grid=grid, repeats=min(n_peer, 3))
        med, iqr = median_iqr_ms(other.times_s)
        bx, by, _ = problem.fields.dem
        rng = np.random.default_rng(0)
        pts = np.vstack([rng.uniform(bx[0], bx[-1], 2000), rng.uniform(by[0], by[-1], 2000)])
        fi = casadi_peer.dem_function(problem.fields.dem, "interpolant", grid)
        gap = float(np.max(np.abs(np.asarray(fi.map(pts.shape[1])(pts)).ravel()
                                  - casadi_peer.piecewise_eval(*problem.fields.dem, *pts))))
        rows.append(Row(case.label, "CasADi, casadi interpolant DEM", med, iqr,
                        other.setup_s + other.solve_s, other.cost, other.success,
                        f"{other.nodes} nodes; casadi's interpolant('bspline') through the "
                        f"same samples; it differs from tfopt's spline by at most {gap:.1e} m "
                        "(2000 random points); not counted in J_best", in_best=False))

    if static:
        j_ref = min(j_auto, cas.cost) if cas.success else j_auto
        hist = []
        box = grid_default_box(problem)
        longest = max(box[1] - box[0], box[3] - box[2])
        # the lattice must resolve the fields' shortest length scale (the edges' Simpson
        # rule is not accurate otherwise, and the lattice J is then not an upper bound)
        series = [c for c in GRID_CELLS if longest / c <= 0.5 * problem.feature_length]
        for cells in series or GRID_CELLS[-1:]:
            g = grid_search(problem, cells=cells)
            hist.append((cells, g))
            if abs(g.cost / j_ref - 1.0) <= GRID_MATCH:
                break
        times, _ = repeat(lambda: grid_search(problem, cells=cells), n_peer, warmup=0)
        med, iqr = median_iqr_ms(times)
        trail = ", ".join(f"{c}: {h.cost / j_ref - 1:+.1e}" for c, h in hist)
        log(f"  grid: {g.shape}, {med:.1f} ms, J = {g.cost:.6f}")
        rows.append(Row(case.label, "grid Dijkstra (tfopt.verify)", med, iqr, math.nan, g.cost,
                        True, f"{g.shape[0]} x {g.shape[1]} nodes, {g.directions} directions "
                        f"(floor {100 * g.direction_error:.2f} %); J/J_ref-1 by cells {trail}; "
                        "lattice error: not counted in J_best", in_best=False))
        if fmm_peer.applies(problem):
            (cells, j_fmm, _), fh = fmm_peer.matched(problem, j_ref, GRID_MATCH)
            times, _ = repeat(lambda: fmm_peer.solve_fmm(problem, cells), n_peer)
            med, iqr = median_iqr_ms(times)
            trail = ", ".join(f"{c}: {j / j_ref - 1:+.1e}" for c, j, _ in fh)
            rows.append(Row(case.label, "fast marching (scikit-fmm)", med, iqr, math.nan, j_fmm,
                            True, f"{cells} cells a side, order 2; J/J_ref-1 by cells {trail}; "
                            "value only (no path), converges from below: not counted in J_best",
                            in_best=False))
    else:
        rows.append(Row(case.label, "grid Dijkstra (tfopt.verify)", math.nan, math.nan,
                        math.nan, math.nan, False, "not applicable: moving target or threats",
                        in_best=False))

    best = min((r.cost for r in rows if r.in_best and r.ok and math.isfinite(r.cost)),
               default=math.nan)
    for r in rows:
        r.rel = r.cost / best - 1.0 if math.isfinite(r.cost) else math.nan
    return rows


# -- scale series ----------------------------------------------------------------------------
def synthetic_dems(log):
    """GeoTIFFs of the SCALE_SIZES (centred crops of one 3601^2 field) and their scenarios."""
    import rasterio
    from rasterio.transform import from_origin
    from scipy.ndimage import gaussian_filter

    DEM_DIR.mkdir(parents=True, exist_ok=True)
    tomls = {}
    big = None
    N = max(SCALE_SIZES)
    for n in SCALE_SIZES:
        tif = DEM_DIR / f"synthetic_{n}.tif"
        if not tif.exists():
            if big is None:
                log(f"  writing synthetic DEMs to {DEM_DIR} (once)")
                rng = np.random.default_rng(20240611)
                broad = gaussian_filter(rng.standard_normal((N, N), dtype=np.float32), 20.0)
                fine = gaussian_filter(rng.standard_normal((N, N), dtype=np.float32), 5.0)
                noise = rng.standard_normal((N, N), dtype=np.float32)
                big = (400.0 + 120.0 * broad / broad.std() + 25.0 * fine / fine.std()
                       + 0.3 * noise).astype(np.float32)
            o = (N - n) // 2
            west = SCALE_CENTRE[1] - N / 2 * SCALE_CELL_M + o * SCALE_CELL_M
            north = SCALE_CENTRE[0] + N / 2 * SCALE_CELL_M - o * SCALE_CELL_M
            transform = from_origin(west, north, SCALE_CELL_M, SCALE_CELL_M)
            with rasterio.open(tif, "w", driver="GTiff", height=n, width=n, count=1,
                               dtype="float32", crs="EPSG:32616", transform=transform) as dst:
                dst.write(big[o:o + n, o:o + n], 1)
        toml = DEM_DIR / f"synthetic_{n}.toml"
        cn, ce = SCALE_CENTRE
        toml.write_text(f"""name = "synthetic DEM {n}^2"
units = "m"
[vehicle]
speed = 60.0
eom = "tangent"
[cost]
K = 0.005
[start]
x = {cn - SCALE_OFFSET_M}
y = {ce - SCALE_OFFSET_M}
[target]
x = {cn + SCALE_OFFSET_M}
y = {ce + SCALE_OFFSET_M}
[terrain]
dem = "{tif}"
""", encoding="utf-8")
        tomls[n] = toml
    return tomls


def scale_child(toml, n_warm):
    """In a fresh process: import, load the DEM scenario, first solve, warm solves, peak RSS."""
    t = time.perf_counter()
    import tfopt
    from tfopt.scenario import model

    import_s = time.perf_counter() - t
    t = time.perf_counter()
    sc = tfopt.load_scenario(toml)
    load_s = time.perf_counter() - t
    t = time.perf_counter()
    r = tfopt.solve(sc)
    solve_s = time.perf_counter() - t
    rss = peak_rss_mb()
    times, _ = repeat(lambda: tfopt.solve(sc), n_warm, warmup=0)
    med, iqr = median_iqr_ms(times)
    shape = model.dem_terrain(sc)[0][2].shape
    return {"import_s": import_s, "load_s": load_s, "solve_s": solve_s, "cost": r.cost,
            "ok": r.success, "peak_rss_mb": rss, "warm_ms": med, "iqr_ms": iqr,
            "region": f"{shape[0]} x {shape[1]}"}


def bench_scale(n_warm, log):
    tomls = synthetic_dems(log)
    out = []
    for n in SCALE_SIZES:
        res = child(["--scale", str(tomls[n]), str(n_warm)])
        res["n"] = n
        res["file_mb"] = (DEM_DIR / f"synthetic_{n}.tif").stat().st_size / 1e6
        log(f"  {n}^2: load {res['load_s']:.2f} s + solve {res['solve_s']:.2f} s, "
            f"peak {res['peak_rss_mb']:.0f} MB, warm {res['warm_ms']:.1f} ms")
        out.append(res)
    return out


def bench_cli(n, log):
    cmd = [str(Path(sys.executable).with_name("tfopt")), "solve", str(EXAMPLES / "hill.toml"),
           "-o", str(Path(tempfile.gettempdir()) / "tfopt-bench-cli.json"), "-q"]
    times = []
    for k in range(n + 1):
        t = time.perf_counter()
        subprocess.run(cmd, check=True, capture_output=True, cwd=ROOT)
        if k:
            times.append(time.perf_counter() - t)
    med, iqr = median_iqr_ms(times)
    log(f"  tfopt solve examples/hill.toml: {med:.0f} ms")
    return med, iqr


# -- report ----------------------------------------------------------------------------------
def machine():
    import casadi
    import numba
    import scipy
    import skfmm

    cpu = "?"
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    try:
        commit = subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=ROOT,
                                capture_output=True, text=True).stdout.strip()
        dirty = subprocess.run(["git", "status", "--porcelain", "--untracked-files=no"],
                               cwd=ROOT, capture_output=True, text=True).stdout.strip()
        commit += " (with uncommitted changes)" if dirty else ""
    except OSError:
        commit = "?"
    load = ", ".join(f"{x:.2f}" for x in os.getloadavg())
    busy = os.getloadavg()[0] > 0.5
    return [*(["**warning: the machine was busy at the start (1-min load average "
               f"{os.getloadavg()[0]:.2f} on {os.cpu_count()} cores): tfopt's parallel "
               "timings are inflated more than the single-threaded peers'**"] if busy else []),
            f"date: {datetime.datetime.now().astimezone().isoformat(timespec='seconds')}",
            f"machine: {cpu}, {os.cpu_count()} cores, load average at start {load}",
            f"software: Python {platform.python_version()}, numpy {np.__version__}, "
            f"numba {numba.__version__}, scipy {scipy.__version__}, casadi {casadi.__version__} "
            f"(IPOPT, MUMPS), scikit-fmm {skfmm.__version__}",
            f"tfopt commit: {commit}"]


def render(header, rows, scale, cli, args, elapsed):
    L = ["# tfopt benchmarks", "", *[f"- {h}" for h in header],
         f"- command: `python -m benchmarks.run{' --quick' if args.quick else ''}` "
         f"({elapsed / 60:.1f} min); warm runs: tfopt {args.n_warm}, paper {args.n_paper}, "
         f"peers {args.n_peer}", "",
         "## Solve time and cost", "",
         "| scenario | method | warm median (ms) | IQR (ms) | cold (s) | J | J/J_best - 1 "
         "| notes |",
         "|---|---|---|---|---|---|---|---|"]
    for r in rows:
        L.append(f"| {r.scenario} | {r.method} | {fmt(r.warm_ms, '.1f')} "
                 f"| {fmt(r.iqr_ms, '.1f')} | {fmt(r.cold_s, '.2f')} | {fmt(r.cost, '.6f')} "
                 f"| {fmt_rel(r.rel)} | {r.notes} |")
    L += ["", "## DEM scale series (synthetic terrain, EPSG:32616, 30 m cells, start and target "
          f"{2 * math.sqrt(2) * SCALE_OFFSET_M / 1000:.2f} km apart)", "",
          "Fresh process per size: `tfopt.load_scenario` (DEM read + planning-region spline), "
          "first `tfopt.solve`, peak resident memory of that process, then warm solves. The "
          "three DEMs are centred crops of one field, so the planning problem is identical and "
          "only the DEM's size changes.", "",
          "| DEM (cells) | file (MB) | region (cells) | import (s) | load (s) | first solve (s) "
          "| load + solve (s) | peak RSS (MB) | warm solve median (ms) | IQR (ms) | J | target |",
          "|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for s in scale:
        L.append(f"| {s['n']}^2 | {s['file_mb']:.1f} | {s['region']} | {s['import_s']:.2f} "
                 f"| {s['load_s']:.2f} | {s['solve_s']:.2f} | {s['load_s'] + s['solve_s']:.2f} "
                 f"| {s['peak_rss_mb']:.0f} | {s['warm_ms']:.1f} | {s['iqr_ms']:.1f} "
                 f"| {s['cost']:.6f} | {'met' if s['ok'] else 'NOT met'} |")
    L += ["", f"Whole process, `tfopt solve examples/hill.toml -o /tmp/x.json`, after a first "
          f"run: median {cli[0]:.0f} ms, IQR {cli[1]:.0f} ms over {args.n_cli} runs.", ""]
    L += ["## Targets", "", "| target | measured | met |", "|---|---|---|"]
    for what, measured, met in targets(rows, scale, cli):
        L.append(f"| {what} | {measured} | {'yes' if met else '**no**'} |")
    L.append("")
    return "\n".join(L)


def targets(rows, scale, cli):
    def auto(label):
        return next((r for r in rows if r.scenario == label and r.method == "tfopt auto"),
                    None)

    lab = {c.key: c.label for c in CASES}
    out = []
    for keys, limit, what in ((["hill"], 20, "single hill simplified"),
                              (["hill_cw", "hill_ccw"], 30, "hill tangent, circulating wind"),
                              (["moving_simplified", "moving_tangent"], 50,
                               "moving target + two moving threats"),
                              (["jacksboro_small"], 50, "real DEM, ~60 x 80 cell region"),
                              (["popup"], 20, "pop-up replan from mid-flight")):
        found = [auto(lab[k]) for k in keys if auto(lab[k]) is not None]
        if not found:
            continue
        worst = max(r.warm_ms for r in found)
        out.append((f"{what} <= {limit} ms (warm median)", f"{worst:.1f} ms", worst <= limit))
    # the speed issue's targets, measured in this run: the moving target with moving threats
    # within 6x the single hill, the Jacksboro pop-up re-plan in 8 ms
    hill = auto(lab["hill"])
    moving = [r for r in (auto(lab[k]) for k in ("moving_simplified", "moving_tangent"))
              if r is not None]
    if hill is not None and moving:
        ratio = max(r.warm_ms for r in moving) / hill.warm_ms
        out.append(("moving target + two moving threats within 6x the single hill (same run)",
                    f"{ratio:.1f}x ({max(r.warm_ms for r in moving):.1f} / "
                    f"{hill.warm_ms:.1f} ms)", ratio <= 6.0))
    popup = auto(lab["popup"])
    if popup is not None:
        out.append(("pop-up re-plan on Jacksboro <= 8 ms (warm median)",
                    f"{popup.warm_ms:.1f} ms", popup.warm_ms <= 8.0))
    big = next((s for s in scale if s["n"] == 3601), None)
    if big:
        t = big["load_s"] + big["solve_s"]
        out.append(("3601^2 DEM load + solve <= 3 s", f"{t:.2f} s", t <= 3.0))
        out.append(("3601^2 peak memory <= 2 GB", f"{big['peak_rss_mb']:.0f} MB",
                    big["peak_rss_mb"] <= 2048))
    ratios = []
    for c in CASES:
        a = auto(c.label)
        if a is None:
            continue
        cas = next((r for r in rows if r.scenario == c.label
                    and r.method == "CasADi + IPOPT (H-S)"), None)
        if cas and math.isfinite(cas.warm_ms):
            ratios.append((cas.warm_ms / a.warm_ms, c.key))
    if ratios:
        out.append((">= 20x faster than CasADi at matched accuracy (warm medians)",
                    "CasADi / tfopt: " + ", ".join(f"{k} {x:.2f}x" for x, k in ratios),
                    min(ratios)[0] >= 20))
    seeded = []
    for c in CASES:
        a = auto(c.label)
        both = next((r for r in rows if r.scenario == c.label
                     and r.method in ("CasADi + its grid-search seed",)), None)
        if a is not None and both is not None and math.isfinite(both.warm_ms):
            seeded.append((both.warm_ms / a.warm_ms, c.key))
    if seeded:
        out.append(("every static case >= 20x faster than CasADi with the grid-search seed it "
                    "needs",
                    "(CasADi + seed) / tfopt: "
                    + ", ".join(f"{k} {x:.1f}x" for x, k in seeded), min(seeded)[0] >= 20))
    out.append(("`tfopt solve examples/hill.toml` whole process <= 2 s", f"{cli[0] / 1e3:.2f} s",
                cli[0] <= 2000))
    rels = [(auto(c.label).rel, c.key) for c in CASES if auto(c.label) is not None]
    worst = max(rels, default=(math.nan, "-"))
    out.append(("every tfopt result within 0.1 % of the best J found",
                f"worst J/J_best - 1 = {worst[0]:+.2e} ({worst[1]})",
                worst[0] <= GLOBAL_TOLERANCE))
    return out


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--quick", action="store_true", help="fewer repeats")
    ap.add_argument("--output", default=str(ROOT / "benchmarks" / "results.md"))
    ap.add_argument("--only", nargs="*", help="case keys to run (default: all)")
    ap.add_argument("--no-scale", action="store_true", help="skip the DEM scale series")
    ap.add_argument("--cold", nargs="+", help=argparse.SUPPRESS)
    ap.add_argument("--scale", nargs=2, help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    if args.cold:
        state = json.loads(args.cold[1]) if len(args.cold) > 1 else None
        print(json.dumps(cold_child(args.cold[0], state)))
        return
    if args.scale:
        print(json.dumps(scale_child(args.scale[0], int(args.scale[1]))))
        return
    args.n_warm, args.n_paper, args.n_peer, args.n_cli = ((7, 2, 3, 3) if args.quick
                                                          else (30, 5, 10, 5))
    start = time.perf_counter()

    def log(msg):
        print(f"[{time.perf_counter() - start:6.1f} s] {msg}", file=sys.stderr, flush=True)

    header = machine()
    rows = []
    for case in CASES:
        if args.only and case.key not in args.only:
            continue
        log(case.label)
        rows += bench_case(case, args.n_warm, args.n_paper, args.n_peer, log)
    scale = [] if args.no_scale else (log("scale series") or bench_scale(args.n_warm, log))
    log("whole process")
    cli = bench_cli(args.n_cli, log)
    text = render(header, rows, scale, cli, args, time.perf_counter() - start)
    print(text)
    Path(args.output).write_text(text, encoding="utf-8")
    log(f"written to {args.output}")


if __name__ == "__main__":
    main()
