"""``tfopt reproduce OUTDIR``: the paper's figure set (Figs. 2-8) and a table of costs and times.

Every case is built from the scenarios in ``examples/`` and solved with each method asked for
(``tfopt.solve(scenario, method=m, seed=0)``); the figures show the first method's results.

* ``fig2_terrain.png``: the Jacksboro DEM (``jacksboro.toml``) in 3-D and hillshaded, with the
  planning region, start and target (the paper's Fig. 2 is a DEM near Columbus, Ohio).
* ``fig3_4_hill_wind.png``: the single hill (eq. 75) and the magnitude and direction of the
  circulating wind about it (eq. 75 with A = 20, b = 500000, clockwise).
* ``fig5_wind_paths.png``: the optimal paths in clockwise and counterclockwise wind (tangent
  EOM): ``hill_wind_clockwise.toml``, ``hill_wind_counterclockwise.toml``.
* ``fig6_moving_tangent.png``, ``fig7_moving_simplified.png``: ``moving_target_*.toml`` as the
  paper's three paths: Path 1 with the moving target only, Path 2 with threat 1 too, Path 3
  with both threats. Each path's closest approach to the moving centre of the first threat it
  ignores is marked (the paper's yellow x and green star) with the distance and the time.
* ``fig8_popup.png``: ``jacksboro_popup.toml``: the original path (the threat unknown) and
  three re-plans, the threat discovered at the paper's 17.2, 29.46 and 39.79 s of its ~90 s
  flight scaled to this flight's length (about 19%, 33% and 44% of it).
* ``table.md``, ``table.csv``: per case and method: J, final time, miss distance, success and
  the wall time of the solve.

Files are written atomically; on a terminal a progress bar counts the solves and figures.
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

from tfopt.reproduce.cases import (
    EXAMPLES_DIR,
    FIGURES,
    PAPER_POPUP_TIMES_S,
    Case,
    _example,
    _popup_cases,
    _scenario,
    _static_cases,
    check_examples,
    closest_approach,
    popup_times,
)
from tfopt.reproduce.tables import COLUMNS, TABLES, _write_tables

__all__ = ["reproduce", "FIGURES", "TABLES", "COLUMNS", "PAPER_POPUP_TIMES_S", "EXAMPLES_DIR",
           "Case", "check_examples", "closest_approach", "popup_times"]


# --------------------------------------------------------------------------- driver

def reproduce(outdir, quiet: bool = False, methods=("auto", "paper"),
              examples=EXAMPLES_DIR) -> list[dict]:
    """Solve the paper's cases and write its figures and a table of results into ``outdir``.

    Parameters
    ----------
    outdir : path
        Created if missing; the files listed in :data:`FIGURES` and :data:`TABLES` are
        written into it (atomically each).
    quiet : bool
        No progress bar (there is none either when stderr is not a terminal).
    methods : sequence of str
        Solver methods; each case is solved by each (seed 0). The figures show the first.
    examples : path
        The examples folder the cases are built from (default: the source checkout's).

    Returns
    -------
    list of dict
        The table's rows (keys :data:`COLUMNS`), in the order written.
    """
    from tqdm import tqdm

    from tfopt.methods import METHOD_NAMES

    methods = tuple(methods)
    unknown = [m for m in methods if m not in METHOD_NAMES]
    if not methods or unknown:
        raise ValueError(f"methods {methods!r}: choose from {', '.join(METHOD_NAMES)}")
    examples = Path(examples)
    check_examples(examples)
    outdir = Path(outdir)
    outdir.mkdir(parents=True, exist_ok=True)
    cases = _static_cases(examples)
    n_steps = (len(cases) + len(PAPER_POPUP_TIMES_S)) * len(methods) + len(FIGURES)
    results: dict[str, dict[str, object]] = {m: {} for m in methods}
    rows = []
    with tqdm(total=n_steps, unit="step", disable=quiet or not sys.stderr.isatty(),
              desc="reproduce") as bar:
        rows += _solve(cases, methods, results, bar)
        # the pop-up times are fractions of the original flight's length
        popups = _popup_cases(results[methods[0]][cases[-1].key].final_time, examples)
        rows += _solve(popups, methods, results, bar)
        _draw(outdir, cases + popups, results[methods[0]], examples, bar)
        _write_tables(rows, outdir)
    return rows


def _solve(cases, methods, results, bar) -> list[dict]:
    """Solve each case by each method (seed 0) into ``results[method][case.key]``; the
    table's rows."""
    import tfopt

    rows = []
    for case in cases:
        for m in methods:
            bar.set_postfix_str(f"{case.figure} {case.name} [{m}]")
            clock = time.perf_counter()
            r = tfopt.solve(case.scenario, method=m, seed=0)
            wall = time.perf_counter() - clock
            results[m][case.key] = r
            rows.append({"case": case.name, "figure": case.figure,
                         "eom": case.scenario.vehicle.eom, "method": m,
                         "cost": r.cost, "final_time_s": r.final_time,
                         "miss_distance": r.miss_distance,
                         "units": case.scenario.units, "success": r.success,
                         "wall_time_s": wall, "message": r.message})
            bar.update()
    return rows


def _draw(outdir, cases, shown, examples, bar) -> None:
    """Draw :data:`FIGURES` into ``outdir`` from the solved ``cases`` (results ``shown``)."""
    from tfopt.reproduce.figures import (  # matplotlib: only when drawing
        fig2_terrain,
        fig3_4_hill_wind,
        fig5_wind_paths,
        fig8_popup,
        fig_moving,
    )

    by_fig = {f: [c for c in cases if c.figure == f] for f in ("fig5", "fig6", "fig7", "fig8")}
    drawings = (
        (fig2_terrain, _scenario(_example("jacksboro", examples), "jacksboro.toml", examples)),
        (fig3_4_hill_wind, by_fig["fig5"][0].scenario),
        (fig5_wind_paths, by_fig["fig5"], shown),
        (fig_moving, by_fig["fig6"], shown, 6),
        (fig_moving, by_fig["fig7"], shown, 7),
        (fig8_popup, by_fig["fig8"], shown))
    for name, (draw, *args) in zip(FIGURES, drawings, strict=True):
        bar.set_postfix_str(name)
        draw(outdir / name, *args)
        bar.update()
