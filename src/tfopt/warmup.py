"""Compile, once per installation, every kernel a solve needs, so that no solve waits for it.

tfopt's kernels are compiled by numba on first use and cached on disk
(:mod:`tfopt.core.jit`). Each kind of terrain is a separate compilation of the whole
integrator: analytic fields (hills, threats, wind) and a gridded DEM's spline, tens of
seconds in all. :func:`warmup` solves two small scenarios in memory, one of each kind, with a
moving target, moving threats and a pop-up threat, so that both the one-unknown and the
two-unknown searches, the re-plan, the direct fallback and the maps' field evaluations are
compiled; afterwards the first solve of any scenario only loads the cache.
"""

from __future__ import annotations

import tempfile
import time
from pathlib import Path

import numpy as np

# the small DEM written for the warm-up: cells, spacing (m), and a smooth bump on it
_DEM_CELLS = 24
_DEM_SPACING_M = 100.0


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


def warmup() -> dict[str, float]:
    """Compile (or load from numba's disk cache) every kernel a solve needs.

    Meant to run once after installing tfopt (later calls only load the cache, about a
    second). Returns the wall time (s) of each part: ``"analytic"`` (hills, threats, wind)
    and ``"dem"`` (a gridded DEM), and ``"total"``.
    """
    import tfopt
    from tfopt.problem import ShootingProblem
    from tfopt.solvers.fallback import direct_plan

    times = {}
    start = time.perf_counter()
    with tempfile.TemporaryDirectory(prefix="tfopt-warmup-") as tmp:
        for name, data in (("analytic", _analytic_scenario()),
                           ("dem", _dem_scenario(Path(tmp) / "warmup_dem.npz"))):
            t = time.perf_counter()
            sc = tfopt.scenario_from_dict(data, f"<{data['name']}>")
            tfopt.solve(sc)
            problem = ShootingProblem.from_scenario(sc)
            problem.cost_bound  # noqa: B018 (the two-leg bound's kernels)
            direct_plan(problem)  # the fallback's kernels
            _fields_for_maps(problem)
            times[name] = time.perf_counter() - t
    times["total"] = time.perf_counter() - start
    return times
