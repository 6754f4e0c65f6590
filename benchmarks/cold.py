"""Cold start: the first ``tfopt solve`` of each example after a fresh install, with and
without the ``tfopt warmup`` install step.

Run from the repository root::

    python -m benchmarks.cold                   # tfopt warmup, then each example's first solve
    python -m benchmarks.cold --processes 1     # the warm-up compiling in one process
    python -m benchmarks.cold --without hill    # the hill's first solve with no warm-up

A fresh install is an empty kernel cache: every command here runs with ``NUMBA_CACHE_DIR``
set to a new temporary directory (numba docs, "Environment variables": the cache goes there
instead of beside the sources), so the tree's own cache is neither used nor touched. Each
command is a fresh ``tfopt`` console-script process as a user types it, writing its result
JSON; reported are its wall time, its CPU time (user + system, with its workers') and the
load average (the machine may be shared). Nothing here is a test.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
EXAMPLES = ["hill", "hill_wind_clockwise", "moving_target_tangent", "moving_target_simplified",
            "jacksboro", "jacksboro_popup"]


def tfopt_command() -> list[str]:
    """The ``tfopt`` console script next to this Python (``python -m tfopt.cli`` if none)."""
    script = Path(sys.executable).with_name("tfopt")
    return [str(script)] if script.exists() else [sys.executable, "-m", "tfopt.cli"]


def timed(args: list[str], cache: Path) -> tuple[float, float, str]:
    """Wall and CPU seconds and the last output line of ``tfopt ARGS`` with ``cache``."""
    env = {**os.environ, "NUMBA_CACHE_DIR": str(cache),
           "PYTHONPATH": str(ROOT / "src") + os.pathsep + os.environ.get("PYTHONPATH", "")}
    before = os.times()
    t = time.perf_counter()
    out = subprocess.run([*tfopt_command(), *args], cwd=ROOT, env=env, capture_output=True,
                         text=True)
    wall = time.perf_counter() - t
    after = os.times()
    if out.returncode not in (0, 1):
        raise RuntimeError(f"tfopt {' '.join(args)} failed:\n{out.stderr[-2000:]}")
    cpu = (after.children_user - before.children_user
           + after.children_system - before.children_system)
    lines = (out.stdout or out.stderr).strip().splitlines()
    return wall, cpu, lines[0] if args[0] == "warmup" else lines[-1].strip()


def load() -> str:
    return ", ".join(f"{x:.2f}" for x in os.getloadavg())


def first_solves(names: list[str], cache: Path, out: Path) -> None:
    for name in names:
        wall, cpu, line = timed(["solve", f"examples/{name}.toml", "-o",
                                 str(out / f"{name}.json")], cache)
        print(f"  {name:26s} first solve {wall:6.2f} s (CPU {cpu:5.2f} s) [load {load()}]"
              f"  {line}", flush=True)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--processes", type=int, default=None,
                    help="tfopt warmup --processes (default: its own, one per CPU up to 3)")
    ap.add_argument("--without", nargs="*", metavar="EXAMPLE",
                    help="instead: the first solve of these examples (default all) without "
                         "the warm-up, each with its own empty cache")
    args = ap.parse_args(argv)
    print(f"load average at start: {load()}")
    with tempfile.TemporaryDirectory(prefix="tfopt-cold-") as tmp:
        tmp = Path(tmp)
        if args.without is not None:
            print("without tfopt warmup (an empty cache each):")
            for name in args.without or EXAMPLES:
                first_solves([name], tmp / f"cache-{name}", tmp)
            return 0
        warm = ["warmup"] + ([] if args.processes is None else
                             ["--processes", str(args.processes)])
        wall, cpu, line = timed(warm, tmp / "cache")
        print(f"tfopt {' '.join(warm[1:]) or 'warmup'}: {wall:.1f} s (CPU {cpu:.1f} s, "
              f"all processes) [load {load()}]\n  {line}", flush=True)
        print("then, with that cache:")
        first_solves(EXAMPLES, tmp / "cache", tmp)
    return 0


if __name__ == "__main__":
    sys.exit(main())
