"""Wall time of a 2-minute closed-loop JSBSim flight (tfopt.flight.fly).

    python -m benchmarks.flight [--repeats 5]

The plan: the c172x at 45 m/s through a steady 10 m/s wind for 2 minutes, a straight then
a right turn of 1500 m radius, level 300 m above flat ground; JSBSim at 120 Hz, guidance at
30 Hz. Timed from the plan to the returned Flight (model load and trim
included), best and median of ``--repeats`` runs after one untimed run. Target: at most
2 s on this machine (the issue). Nothing here asserts a time.
"""

from __future__ import annotations

import argparse
import math
import os
import statistics
import sys
import time
from pathlib import Path

import numpy as np

if not __package__:
    sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "src"))

from tfopt.flight import FlightPlan, fly  # noqa: E402

TARGET_S = 2.0
DURATION_S = 120.0
SPEED_M_S = 45.0
WIND_NE_M_S = (-6.0, 8.0)


def two_minute_plan() -> FlightPlan:
    """Straight north for 2700 m, then a right turn of radius 1500 m, cut at 120 s (times in
    the wind)."""
    s = np.linspace(0.0, SPEED_M_S * 150.0, 1500)
    straight = SPEED_M_S * 60.0
    th = np.clip(s - straight, 0.0, None) / 1500.0
    x = np.where(s < straight, s, straight + 1500.0 * np.sin(th))
    y = np.where(s < straight, 0.0, 1500.0 * (1.0 - np.cos(th)))
    chi = np.arctan2(np.gradient(y), np.gradient(x))
    wn, we = WIND_NE_M_S
    gs = (wn * np.cos(chi) + we * np.sin(chi)
          + np.sqrt(SPEED_M_S**2 - (-wn * np.sin(chi) + we * np.cos(chi)) ** 2))
    t = np.concatenate([[0.0], np.cumsum(np.hypot(np.diff(x), np.diff(y))
                                         * 2.0 / (gs[1:] + gs[:-1]))])
    keep = t <= DURATION_S
    return FlightPlan(
        t=t[keep], x_north=x[keep], y_east=y[keep],
        altitude=np.full(keep.sum(), 400.0), speed=SPEED_M_S,
        terrain=lambda xx, yy: np.full(np.shape(xx), 100.0),
        wind=lambda xx, yy: (np.full(np.shape(xx), wn), np.full(np.shape(xx), we)),
        min_clearance_m=30.0)


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=5)
    args = ap.parse_args()
    plan = two_minute_plan()
    fly(plan)  # untimed: imports, first model load
    times = []
    for _ in range(args.repeats):
        t0 = time.perf_counter()
        flight = fly(plan)
        times.append(time.perf_counter() - t0)
    s = flight.summary
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else math.nan
    print(f"2-minute flight ({s['flown_time_s']:.1f} s flown, plan {s['planned_time_s']:.1f} s; "
          f"cross-track rms {s['cross_track_rms_m']:.2f} m; load average {load:.2f})")
    print(f"wall time: best {min(times):.3f} s, median {statistics.median(times):.3f} s "
          f"over {args.repeats} runs; target <= {TARGET_S:g} s: "
          f"{'met' if statistics.median(times) <= TARGET_S else 'MISSED'}")


if __name__ == "__main__":
    main()
