"""Solve time of a bank-limited plan (tfopt.flight.bank) on the single hill, 15 deg limit.

    python -m benchmarks.bank [--repeats 10] [--limit 15]

``examples/hill.toml`` is solved by tfopt (unconstrained, untimed), then re-solved with the
bank limit: once cold (building the CasADi NLP and the IPOPT solver, cached per problem
structure) and ``repeats`` times warm (the cached solver, a new start each time), as
:func:`tfopt.flight.bank.bank_limited` is called after every plan. Prints one line.
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
if not __package__:  # run as a script: make the repository's tfopt importable
    sys.path.insert(0, str(ROOT / "src"))


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=10)
    parser.add_argument("--limit", type=float, default=15.0, help="bank limit, deg")
    args = parser.parse_args(argv)

    import tfopt
    from tfopt.flight.bank import bank_limited

    scenario = tfopt.load_scenario(ROOT / "examples" / "hill.toml")
    result = tfopt.solve(scenario)
    t = time.perf_counter()
    cold = bank_limited(scenario, result, args.limit)
    cold_s = time.perf_counter() - t
    warm = []
    for _ in range(max(1, args.repeats)):
        t = time.perf_counter()
        b = bank_limited(scenario, result, args.limit)
        warm.append(time.perf_counter() - t)
    print(f"bank-limited hill, {args.limit:g} deg: cold {1e3 * cold_s:.0f} ms (NLP + solver "
          f"built), warm median {1e3 * statistics.median(warm):.1f} ms over {len(warm)} "
          f"(min {1e3 * min(warm):.1f}); {b.nodes} knots, {b.iterations} IPOPT iterations; "
          f"J {b.cost:.6f} (+{b.limit_cost:.4f} over the unconstrained {result.cost:.6f}), "
          f"peak bank {b.peak_bank_deg:.3f} deg, {b.status}; load average "
          f"{os.getloadavg()[0]:.2f}; cold J equal: {cold.cost == b.cost}")


if __name__ == "__main__":
    main()
