"""Wall time of a 2-minute closed-loop JSBSim flight (tfopt.flight.fly).

    python -m benchmarks.flight [--repeats 5]

The plan: the c172x at 45 m/s through a steady 10 m/s wind for 2 minutes, a straight then
a right turn of 1500 m radius, level 300 m above flat ground; JSBSim at 120 Hz, guidance at
30 Hz. Timed from the plan to the returned Flight (model load and trim
included), best and median of ``--repeats`` runs after one untimed run. Target: at most
2 s on this machine (the issue). Nothing here asserts a time.

A second row flies a real plan: the Jacksboro DEM example at 45 m/s with a vertical profile
(clearance 60 m, at least 30 m, climb and dive 4 deg, load factor 0.7-1.3), solved once
untimed; its terrain is the raw DEM (one pyproj call per guidance step). Its flight is
about 150 s; the time is also given per 2 minutes flown.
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


JACKSBORO = {
    "units": "m",
    "vehicle": {"speed": 45.0, "clearance": 60.0, "min_clearance": 30.0,
                "max_climb_deg": 4.0, "max_dive_deg": 4.0, "load_factor": [0.7, 1.3]},
    "cost": {"K": 0.005},
    "start": {"lat": 36.555, "lon": -84.300},
    "target": {"lat": 36.600, "lon": -84.255},
    "terrain": {"dem": "mpl-sample:jacksboro_fault_dem.npz", "crs": "EPSG:4326",
                "smoothing": 1.0},
}


def timed(plan, repeats):
    fly(plan)  # untimed: imports, first model load
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        flight = fly(plan)
        times.append(time.perf_counter() - t0)
    return flight, min(times), statistics.median(times)


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=5)
    args = ap.parse_args()
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else math.nan
    print(f"load average {load:.2f}")
    flight, best, median = timed(two_minute_plan(), args.repeats)
    s = flight.summary
    print(f"2-minute flight ({s['flown_time_s']:.1f} s flown, plan {s['planned_time_s']:.1f} s; "
          f"cross-track rms {s['cross_track_rms_m']:.2f} m): best {best:.3f} s, median "
          f"{median:.3f} s over {args.repeats} runs; target <= {TARGET_S:g} s: "
          f"{'met' if median <= TARGET_S else 'MISSED'}")
    import tfopt
    from tfopt.flight import FlightPlan as Plan

    result = tfopt.solve(tfopt.scenario_from_dict(JACKSBORO))
    flight, best, median = timed(Plan.from_result(result), args.repeats)
    s = flight.summary
    per_2min = median * DURATION_S / s["flown_time_s"]
    print(f"Jacksboro DEM flight ({s['flown_time_s']:.1f} s flown, plan "
          f"{s['planned_time_s']:.1f} s; cross-track rms {s['cross_track_rms_m']:.2f} m, "
          f"min AGL {s['min_agl_m']:.1f} m, {len(s['flags'])} flags): best {best:.3f} s, "
          f"median {median:.3f} s ({per_2min:.3f} s per 2 minutes flown)")

if __name__ == "__main__":
    main()
