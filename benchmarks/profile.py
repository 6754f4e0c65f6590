"""Time of the vertical profile (tfopt.flight.profile) along long straight tracks over the
Jacksboro DEM's raw cells, with every limit on (climb, dive, load factor): the LP's growth with
route length, and the leg check of a .plan's waypoints.

    python -m benchmarks.profile

Target: a 30 km route's profile in at most 100 ms (warm, this machine). The Jacksboro sample
spans about 30 km on its diagonal, so the longest route here is 28 km.
"""

from __future__ import annotations

import math
import os
import statistics
import time
from pathlib import Path

import numpy as np

import tfopt
from tfopt.flight.profile import Limits, vertical_profile
from tfopt.outputs.waypoints import select
from tfopt.scenario.ground import raw_ground

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"
REPEATS = 5
V_M_S = 60.0
LIMITS = Limits(clearance=60.0, min_clearance=30.0, max_climb_deg=15.0, max_dive_deg=15.0,
                load_factor=(0.0, 2.0))


def main():
    sc = tfopt.load_scenario(EXAMPLES / "jacksboro.toml")
    from tfopt.scenario import dem

    t = sc.terrain
    grid = dem.load(t.dem, t.smoothing, t.crs, sc.units)
    x0, y0 = grid.xy(36.50, -84.36)
    x1, y1 = grid.xy(36.68, -84.14)
    ground = raw_ground(sc)
    full = math.hypot(x1 - x0, y1 - y0)
    print(f"load average {os.getloadavg()[0]:.2f}; raw cell {ground.dem.cell:.1f} m; "
          f"stations every {ground.step():.1f} m")
    print("| route (km) | stations | profile median (ms) | waypoints | 3-D choice + leg check "
          "median (ms) |")
    print("|---|---|---|---|---|")
    for km in (1.0, 3.0, 10.0, full / 1000):
        f = km * 1000 / full
        n = max(2, int(km * 1000 / 20))
        x = np.linspace(x0, x0 + f * (x1 - x0), n)
        y = np.linspace(y0, y0 + f * (y1 - y0), n)
        tt = np.hypot(x - x0, y - y0) / V_M_S
        times, wp_times = [], []
        for _ in range(REPEATS + 1):
            c = time.perf_counter()
            p = vertical_profile(ground, tt, x, y, V_M_S, LIMITS)
            times.append(time.perf_counter() - c)
            c = time.perf_counter()
            idx, _ = select(ground, p.x, p.y, p.altitude, 10.0, 10.0, LIMITS.min_clearance)
            wp_times.append(time.perf_counter() - c)
        print(f"| {km:.1f} | {len(p.x)} | {1e3 * statistics.median(times[1:]):.1f} | "
              f"{len(idx)} | {1e3 * statistics.median(wp_times[1:]):.1f} |")


if __name__ == "__main__":
    main()
