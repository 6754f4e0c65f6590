"""Trade studies: one scenario solved over a grid, a zip or random samples of its parameters.

A sweep file (TOML) names a base scenario and the parameters to vary, by dotted key path into
the scenario (a list index as a number)::

    base = "hill.toml"                  # relative to the sweep file
    mode = "grid"                       # "grid" (every combination) | "zip" | "random"
    [axes]                              # grid and zip
    "cost.K" = [0.005, 0.01, 0.02]
    "terrain.hills.0.height" = [150.0, 300.0]
    [random]                            # random only
    samples = 200
    seed = 0
    "threats.0.x" = { uniform = [400.0, 800.0] }
    "threats.0.appears_at" = { choice = [10.0, 20.0, 30.0] }

Every generated scenario is validated like a scenario file before anything runs; every
problem is reported at once as ``SWEEP: key: problem`` (:class:`SweepError`). Each scenario
is then solved (with its own ``solver.method`` and ``solver.seed``) as one task on
dask.distributed, and the table has one row per scenario: ``index``, one column per axis
(named by its key path), ``success, message, cost, final_time, miss_distance, wall_time_s``.

Nothing is lost and nothing done twice: each finished row is appended (flushed and fsynced)
to the journal ``OUTPUT.journal.jsonl``, whose first line holds a digest of the sweep; the
table is rewritten atomically every few rows, at the end and on an interrupt. Running the
same sweep to the same output again resumes from the journal, skipping finished rows; a
different sweep is refused. A solve that raises, or a worker that dies (the task is tried on
a second worker, then recorded), gives a row with ``success`` false and the reason.

Test hook: a worker whose environment has ``TFOPT_SWEEP_TEST_CRASH_INDEX=i`` kills itself
(``os._exit(1)``) when it starts the task of scenario ``i``; the tests use it to crash a
worker deterministically. It has no other use.
"""

from tfopt.sweep.journal import journal_path
from tfopt.sweep.plot import plot_sweep
from tfopt.sweep.run import (
    CRASH_ENV,
    SweepInterrupted,
    _solve_task,
    dask_setup,
    default_workers,
    local_cluster,
    run_sweep,
)
from tfopt.sweep.spec import Sweep, SweepError, load_sweep
from tfopt.sweep.table import RESULT_COLUMNS, to_table

__all__ = ["Sweep", "SweepError", "SweepInterrupted", "load_sweep", "run_sweep", "plot_sweep",
           "to_table", "journal_path", "local_cluster", "default_workers", "dask_setup",
           "RESULT_COLUMNS", "CRASH_ENV", "_solve_task"]
