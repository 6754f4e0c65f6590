"""Cold start: the first solve of each example in a fresh process, with and without the warm-up.

Run from the repository root::

    python -m benchmarks.cold --clear          # empty numba's cache of tfopt first

With ``--clear`` it deletes numba's cache files of the tfopt it imports (``*.nbi``, ``*.nbc``
under the package), times ``tfopt.warmup.warmup()`` in a fresh process, then the first
``tfopt.solve`` of each example, each in a fresh process. Without it the cache is used as it
is. Wall and CPU times are printed with the load average (the machine may be shared).
Nothing here is a test.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
EXAMPLES = ["hill", "hill_wind_clockwise", "moving_target_tangent", "moving_target_simplified",
            "jacksboro", "jacksboro_popup"]

_WARM = """
import time
c = time.process_time(); t = time.perf_counter()
from tfopt.warmup import warmup
parts = warmup()
print(f"warm-up {time.perf_counter() - t:.2f} s (cpu {time.process_time() - c:.2f} s): "
      + ", ".join(f"{k} {v:.2f} s" for k, v in parts.items()))
"""

_FIRST = """
import sys, time
c = time.process_time(); t = time.perf_counter()
import tfopt
sc = tfopt.load_scenario(sys.argv[1])
t1, c1 = time.perf_counter(), time.process_time()
r = tfopt.solve(sc)
print(f"{sys.argv[1]:40s} import + load {t1 - t:.2f} s, first solve {time.perf_counter() - t1:.2f}"
      f" s (cpu {time.process_time() - c1:.2f} s), J {r.cost:.6f}")
"""


def _run(code: str, *args: str) -> None:
    out = subprocess.run([sys.executable, "-c", code, *args], cwd=ROOT, capture_output=True,
                         text=True, check=True)
    print(out.stdout.strip(), f"[load {os.getloadavg()[0]:.2f}]", flush=True)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--clear", action="store_true",
                    help="delete numba's cache of tfopt first, then time the warm-up")
    args = ap.parse_args(argv)
    if args.clear:
        import tfopt

        package = Path(tfopt.__file__).parent
        gone = [p for pat in ("*.nbi", "*.nbc") for p in package.rglob(pat)]
        for p in gone:
            p.unlink()
        print(f"deleted {len(gone)} cache files under {package}")
        _run(_WARM)
    for name in EXAMPLES:
        _run(_FIRST, f"examples/{name}.toml")
    return 0


if __name__ == "__main__":
    sys.exit(main())
