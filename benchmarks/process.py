"""Whole process: ``tfopt solve examples/hill.toml -o R.json`` as a user types it, kernels cached.

Run from the repository root::

    python -m benchmarks.process                      # 10 runs (after one untimed)
    python -m benchmarks.process --runs 20 --baseline /path/to/other/src

Each run is a fresh ``tfopt`` console-script process (the one next to this Python; ``python
-m tfopt.cli`` if there is none) that reads the scenario, solves it, writes the result JSON
and prints its summary, with numba's kernel cache as it is on disk (the first, untimed run
fills it if needed). Reported: the median and IQR of the wall time, the median CPU time
(user + system of the child, which a shared machine inflates less), and the load average.

``--baseline SRC`` times another tfopt source tree (``PYTHONPATH=SRC``) too, alternating
run by run with this one, so that both see the same load; ``--stages`` adds one in-process
breakdown (imports, scenario, solve, writing) of this tree's command, with the command's
garbage-collector settings. Nothing here is a test.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
SCENARIO = ROOT / "examples" / "hill.toml"

_STAGES = """
import sys, time
t0 = time.perf_counter(); last = [t0]
def stamp(label):
    t = time.perf_counter(); print(f"  {label:34s} {1e3 * (t - last[0]):7.1f} ms"); last[0] = t
import click; import tfopt.cli.main; stamp("import click, tfopt.cli")
from tfopt.cli.main import tune_gc_for_a_command; tune_gc_for_a_command()  # as the command
import tfopt; sc = tfopt.load_scenario(sys.argv[1]); stamp("load the scenario (pydantic, numpy)")
import numba; stamp("import numba")
import tfopt.api; stamp("import tfopt.api (solver modules)")
import scipy.linalg; stamp("import scipy.linalg (numba's BLAS)")
r = tfopt.solve(sc); stamp("first solve (numba init, cache loads)")
r.to_json(sys.argv[2]); stamp("write the result JSON")
print(f"  {'total (no start, no exit)':34s} {1e3 * (time.perf_counter() - t0):7.1f} ms; modules:",
      ", ".join(m for m in ("scipy.optimize", "matplotlib", "casadi", "pyproj", "rasterio",
                             "dask", "jsbsim", "plotly", "pydantic") if m in sys.modules))
"""


def command(output: Path) -> list[str]:
    """The user's command: the ``tfopt`` console script of this Python's environment."""
    script = Path(sys.executable).with_name("tfopt")
    head = [str(script)] if script.exists() else [sys.executable, "-m", "tfopt.cli"]
    return [*head, "solve", str(SCENARIO), "-o", str(output)]


def environment(src: Path | None) -> dict:
    """This process's environment with ``src`` (a tfopt source tree) first on the path."""
    env = dict(os.environ)
    if src is not None:
        env["PYTHONPATH"] = str(src) + os.pathsep + env.get("PYTHONPATH", "")
    return env


def run_once(cmd: list[str], env: dict) -> tuple[float, float]:
    """Wall and CPU (user + system) seconds of one run of ``cmd``."""
    before = os.times()
    t = time.perf_counter()
    subprocess.run(cmd, check=True, capture_output=True, cwd=ROOT, env=env)
    wall = time.perf_counter() - t
    after = os.times()
    cpu = (after.children_user - before.children_user
           + after.children_system - before.children_system)
    return wall, cpu


def summary(label: str, times: list[tuple[float, float]]) -> str:
    wall = np.array([w for w, _ in times]) * 1e3
    cpu = np.array([c for _, c in times]) * 1e3
    q25, q50, q75 = np.percentile(wall, [25, 50, 75])
    return (f"{label}: median {q50:.0f} ms, IQR {q75 - q25:.0f} ms, min {wall.min():.0f} ms "
            f"(CPU median {np.median(cpu):.0f} ms) over {len(wall)} runs")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=10, help="timed runs of each tree (default 10)")
    ap.add_argument("--baseline", type=Path,
                    help="another tfopt source tree, timed alternately with this one")
    ap.add_argument("--stages", action="store_true", help="also one in-process breakdown")
    args = ap.parse_args(argv)
    trees = {"this tree": environment(ROOT / "src")}
    if args.baseline is not None:
        trees["baseline"] = environment(args.baseline.resolve())
    with tempfile.TemporaryDirectory(prefix="tfopt-process-") as tmp:
        cmd = command(Path(tmp) / "result.json")
        print("command:", " ".join(cmd))
        print(f"load average at start: {', '.join(f'{x:.2f}' for x in os.getloadavg())}")
        for env in trees.values():  # untimed: fills numba's cache and the OS's file cache
            run_once(cmd, env)
        times = {name: [] for name in trees}
        for _ in range(args.runs):
            for name, env in trees.items():
                times[name].append(run_once(cmd, env))
        for name in trees:
            print(summary(name, times[name]))
        print(f"load average at end: {', '.join(f'{x:.2f}' for x in os.getloadavg())}")
        if args.stages:
            print("stages (this tree, one process):")
            out = subprocess.run([sys.executable, "-c", _STAGES, str(SCENARIO),
                                  str(Path(tmp) / "stages.json")], check=True,
                                 capture_output=True, text=True, cwd=ROOT)
            print(out.stdout.rstrip())
    return 0


if __name__ == "__main__":
    sys.exit(main())
