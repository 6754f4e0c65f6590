"""Compile, once per installation, every kernel a solve needs, so that no solve waits for it.

tfopt's kernels are compiled by numba on first use and cached on disk
(:mod:`tfopt.core.jit`), and so are the long routes' collocation NLPs (by the C compiler,
:mod:`tfopt.solvers.compiled_nlp`). Each kind of terrain is a separate compilation of the whole
integrator: analytic fields (hills, threats, wind) and a gridded DEM's spline, tens of
seconds in all. :func:`warmup` solves small scenarios in memory, of each kind, with a
moving target, moving threats and a pop-up threat, and the analytic one once more standing
still, so that both the one-unknown and the two-unknown searches, the re-plan, the direct
fallback and the maps' field evaluations are compiled; afterwards the first solve of any
scenario only loads the cache.

It also byte-compiles tfopt's Python modules (``compileall``, as pip does when it installs a
package, but not for an editable install), so that no command compiles them from source; with
``PYTHONDONTWRITEBYTECODE`` set, Python itself would never cache them.

The work is cut into :data:`PARTS` that compile independently. With more than one processor
they compile at the same time: this process takes the longest part and worker interpreters
the others. Then this process runs every part itself: each kernel a worker compiled is loaded
from the disk cache, and one a worker's cache write lost (two processes adding different
specialisations of one function to its cache index at the same instant, which numba does not
lock against) is compiled here, so the cache ends complete either way.
"""

from __future__ import annotations

import dataclasses
import os
import tempfile
import time
from pathlib import Path

import numpy as np

# the small DEM written for the warm-up: cells, spacing (m), and a smooth bump on it
_DEM_CELLS = 24
_DEM_SPACING_M = 100.0

# the independent parts, longest first (measured: about 60 %, 25 % and 15 % of the compile
# time): the DEM scenario's solve (search, re-plan at the pop-up, the two-leg bound), the
# analytic scenario's solve, fallback and maps, and the DEM scenario's fallback and maps
PARTS = ("dem", "analytic", "dem extras")


def _analytic_scenario() -> dict:
    """A moving target and a moving threat over one hill in a uniform wind (ft)."""
    return {"name": "warm-up, analytic", "units": "ft",
            "vehicle": {"speed": 100.0, "eom": "tangent"}, "cost": {"K": 0.01},
            "start": {"x": 500.0, "y": 1800.0},
            "target": {"x": 900.0, "y": 200.0, "speed": 30.0, "heading_deg": 180.0},
            "terrain": {"hills": [{"x": 500.0, "y": 1000.0, "height": 300.0,
                                   "area": 1.0e5}]},
            "threats": [{"x": 600.0, "y": 400.0, "height": 400.0, "area": 2.0e4,
                         "speed": 10.0, "heading_deg": 135.0}],
            "wind": {"uniform": [3.0, -2.0]}}


def _static(data: dict) -> dict:
    """``data`` with its target and threats standing still."""
    still = {"speed", "heading_deg"}
    return {**data, "target": {k: v for k, v in data["target"].items() if k not in still},
            "threats": [{k: v for k, v in th.items() if k not in still}
                        for th in data.get("threats", [])]}


def _dem_scenario(path: Path) -> dict:
    """A fixed target across the small DEM at ``path``, with a threat that pops up."""
    n = _DEM_CELLS
    u = np.linspace(-1.0, 1.0, n)
    z = 200.0 + 80.0 * np.exp(-4.0 * (u[:, None] ** 2 + u[None, :] ** 2))
    np.savez(path, elevation=z, dx=_DEM_SPACING_M, dy=_DEM_SPACING_M, xmin=0.0, ymin=0.0)
    span = (n - 1) * _DEM_SPACING_M
    return {"name": "warm-up, DEM", "units": "m",
            "vehicle": {"speed": 60.0, "eom": "tangent"}, "cost": {"K": 0.005},
            "start": {"x": 0.25 * span, "y": 0.2 * span},
            "target": {"x": 0.75 * span, "y": 0.8 * span},
            "terrain": {"dem": str(path)},
            "threats": [{"x": 0.5 * span, "y": 0.5 * span, "height": 100.0,
                         "area": (0.1 * span) ** 2, "appears_at": 5.0}]}


def _fields_for_maps(problem) -> None:
    """The kernels the maps and the fallback evaluate the fields with."""
    from tfopt.core.fields import heights, penalties, winds

    x = np.full(4, problem.x0)
    y = np.full(4, problem.y0)
    heights(x, y, problem.fields)
    winds(x, y, problem.fields)
    penalties(x, y, np.zeros(4), problem.fields)
    penalties(x, y, np.zeros(4), problem.fields, 3)


def _fallback_and_maps(sc) -> None:
    """The two-leg bound's, the direct fallback's and the maps' kernels for ``sc``."""
    from tfopt.problem import ShootingProblem
    from tfopt.solvers.fallback import direct_plan, two_leg_plan

    problem = ShootingProblem.from_scenario(sc)
    problem.cost_bound  # noqa: B018 (the two-leg bound's kernels)
    direct_plan(problem)  # the fallback's kernels
    two_leg_plan(problem)  # ... and its last resort's
    _fields_for_maps(problem)


def _compiled_nlps(sc) -> None:
    """The long routes' compiled collocation NLPs over a DEM (:mod:`tfopt.solvers.
    compiled_nlp`): both EOMs, without threats and with up to two (static or moving: one
    library), in any wind; another hill or vortex builds its own on first use."""
    from tfopt.core.arrays import EOM_SIMPLIFIED, EOM_TANGENT
    from tfopt.problem import ShootingProblem
    from tfopt.solvers import transcription

    if not transcription.use_compiled():
        return
    problem = ShootingProblem.from_scenario(sc)
    for eom in (EOM_TANGENT, EOM_SIMPLIFIED):
        for slots in (0, transcription.THREAT_QUANTUM):
            transcription.compiled_for(dataclasses.replace(problem, eom=eom), slots)


def run_part(name: str) -> float:
    """Compile (or load) the kernels of one of :data:`PARTS`; its wall time (s)."""
    import tfopt

    if name not in PARTS:
        raise ValueError(f"unknown warm-up part {name!r}; choose one of: {', '.join(PARTS)}")
    start = time.perf_counter()
    with tempfile.TemporaryDirectory(prefix="tfopt-warmup-") as tmp:
        if name == "analytic":
            data = _analytic_scenario()
        else:
            data = _dem_scenario(Path(tmp) / "warmup_dem.npz")
        sc = tfopt.scenario_from_dict(data, f"<{data['name']}>")
        if name in ("analytic", "dem"):
            tfopt.solve(sc)
        if name == "analytic":  # ... and its static twin: the one-unknown search's polish
            tfopt.solve(tfopt.scenario_from_dict(_static(data), f"<{data['name']}, static>"))
        if name in ("analytic", "dem extras"):
            _fallback_and_maps(sc)
        if name == "dem extras":
            _compiled_nlps(sc)
    return time.perf_counter() - start


def default_processes() -> int:
    """How many processes compile at once by default: the processors this process may run
    on, at most one per part."""
    try:
        cpus = len(os.sched_getaffinity(0))
    except AttributeError:  # not on Linux
        cpus = os.cpu_count() or 1
    return max(1, min(cpus, len(PARTS)))


def warmup(processes: int | None = None) -> dict[str, float]:
    """Compile (or load from numba's disk cache) every kernel a solve needs.

    Meant to run once after installing tfopt (later calls only load the cache, a second or
    two). With ``processes`` > 1 (default :func:`default_processes`) the parts compile in
    that many processes at once (this one and ``processes - 1`` fresh interpreters running
    :func:`run_part`; unlike multiprocessing's workers they do not re-import the caller's
    main script), then this process runs every part, so that afterwards every kernel is in
    the disk cache and in this process. A worker that fails only costs time: its parts are
    compiled here.

    Returns the wall time (s) of each part where it compiled (``"analytic"`` (hills, threats,
    wind), ``"dem"`` (a gridded DEM's solve) and ``"dem extras"`` (its fallback and maps)),
    ``"load"`` (this process loading what the workers compiled; absent with one process),
    ``"bytecode"`` (byte-compiling tfopt's modules) and ``"total"``.
    """
    processes = default_processes() if processes is None else int(processes)
    if processes < 1:
        raise ValueError(f"processes={processes}: need at least 1")
    start = time.perf_counter()
    bytecode = _byte_compile()
    if processes == 1:
        times = {name: run_part(name) for name in PARTS}
    else:
        times = _parallel(processes)
        t = time.perf_counter()
        for name in PARTS:  # loads what the workers cached; compiles what a race lost
            took = run_part(name)
            times.setdefault(name, took)  # a part whose worker failed compiled here
        times["load"] = time.perf_counter() - t
    times["bytecode"] = bytecode
    times["total"] = time.perf_counter() - start
    return {name: times[name] for name in (*PARTS, "load", "bytecode", "total")
            if name in times}


def _byte_compile() -> float:
    """Write the bytecode of every tfopt module beside it (where it can: an unwritable
    install is left as it is); the wall time (s)."""
    import compileall

    import tfopt

    start = time.perf_counter()
    compileall.compile_dir(Path(tfopt.__file__).parent, quiet=2)
    return time.perf_counter() - start


# a worker: run the parts named on its command line, print their times as JSON
_WORKER = ("import json, sys; from tfopt.warmup import run_part; "
           "print(json.dumps({p: run_part(p) for p in sys.argv[1:]}))")


def _parallel(processes: int) -> dict[str, float]:
    """The first part compiled in this process, the others shared among ``processes - 1``
    worker interpreters started at the same time; the times of the parts that compiled."""
    import json
    import subprocess
    import sys

    import tfopt

    n = min(processes, len(PARTS)) - 1
    shares = [list(PARTS[1 + k::n]) for k in range(n)]
    # the same tfopt as this process's, whatever put it on this process's path
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join(
        [str(Path(tfopt.__file__).resolve().parents[1]), *filter(None, [env.get("PYTHONPATH")])])
    workers = [subprocess.Popen([sys.executable, "-c", _WORKER, *share], env=env,
                                stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
               for share in shares]
    try:
        times = {PARTS[0]: run_part(PARTS[0])}
    except BaseException:  # interrupted or failed here: the workers' work is moot
        for w in workers:
            w.kill()
            w.communicate()
        raise
    outputs = [w.communicate() for w in workers]
    for w, (out, _) in zip(workers, outputs):
        if w.returncode == 0:
            times.update(json.loads(out.strip().splitlines()[-1]))
    return times
