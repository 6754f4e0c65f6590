"""Running a sweep on dask.distributed: one task per scenario, rows as they finish."""

from __future__ import annotations

import os
import sys
import time
import uuid
from concurrent.futures import CancelledError
from pathlib import Path

from tfopt.io import missing_directory, write_text_atomic
from tfopt.result import json_float
from tfopt.scenario import scenario_from_dict
from tfopt.sweep.journal import _Journal, _previous_rows, journal_path
from tfopt.sweep.spec import SweepError, load_sweep
from tfopt.sweep.table import _failure, _write_table, to_table

CRASH_ENV = "TFOPT_SWEEP_TEST_CRASH_INDEX"
# test hook: every task sleeps this many seconds first, so that an interrupt lands mid-sweep
# however fast the machine (tests/test_sweep.py)
DELAY_ENV = "TFOPT_SWEEP_TEST_DELAY_S"
# rewrite the table after this many new rows or this many seconds, whichever comes first
CHECKPOINT_ROWS = 10
CHECKPOINT_S = 10.0
# a scenario whose worker dies is tried on one more worker before its failure is recorded
ALLOWED_WORKER_DEATHS = 1


class SweepInterrupted(KeyboardInterrupt):
    """The sweep was interrupted; every finished row is in the output and the journal."""

    def __init__(self, output: Path, rows: int, total: int):
        self.output, self.rows, self.total = output, rows, total
        super().__init__(f"{rows} of {total} rows written to {output}")


def _solve_task(index: int, data: dict, base_dir: str,
                keep_json: bool) -> tuple[dict, str | None]:
    """Run on a worker: solve scenario ``index`` (a DEM path in it relative to ``base_dir``,
    the base scenario's folder); its result numbers and, if asked, its JSON."""
    if os.environ.get(CRASH_ENV) == str(index):  # test hook, see the module docstring
        os._exit(1)
    if os.environ.get(DELAY_ENV):  # test hook (above)
        time.sleep(float(os.environ[DELAY_ENV]))
    import tfopt
    from tfopt.core.shooting import set_batch_threads

    set_batch_threads(1)  # the sweep is parallel across scenarios, one core each
    scenario = scenario_from_dict(data, base_dir=base_dir)
    result = tfopt.solve(scenario, method=scenario.solver.method, seed=scenario.solver.seed)
    row = {"success": bool(result.success), "message": result.message,
           "cost": json_float(result.cost), "final_time": json_float(result.final_time),
           "miss_distance": json_float(result.miss_distance),
           "wall_time_s": json_float(result.solver["wall_time_s"])}
    return row, (result.to_json() + "\n" if keep_json else None)


def default_workers() -> int:
    """One worker process per core this process may use."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # not on Linux
        return os.cpu_count() or 1


def dask_setup(worker) -> None:
    """Worker preload (see :func:`local_cluster`): Ctrl-C in a terminal reaches the whole
    process group; the sweep's own process handles it and shuts the workers down."""
    import signal

    try:
        signal.signal(signal.SIGINT, signal.SIG_IGN)
    except ValueError:  # not the main thread: a worker in this process, nothing to do
        pass


def local_cluster(workers: int | None = None):
    """A LocalCluster for sweeps: ``workers`` processes (default one per core), one thread
    each, a task per worker at a time, a task tried on a second worker if the first dies,
    then failed, and workers that leave Ctrl-C to the sweep (:func:`dask_setup`)."""
    import logging

    import dask
    from distributed import LocalCluster

    settings = {"distributed.scheduler.allowed-failures": ALLOWED_WORKER_DEATHS,
                # a dying worker takes down only the task it runs, not queued innocents
                "distributed.scheduler.worker-saturation": 1.0}
    with dask.config.set(settings):
        return LocalCluster(n_workers=workers or default_workers(), threads_per_worker=1,
                            processes=True, dashboard_address=":0",  # any free port
                            silence_logs=logging.CRITICAL, preload=[__name__])


def _connect(workers, scheduler):
    from distributed import Client

    if scheduler is None:
        cluster = local_cluster(workers)
        return Client(cluster), cluster
    try:
        return Client(scheduler, timeout="10s"), None
    except (OSError, TimeoutError, ValueError) as err:
        raise SweepError(f"--scheduler {scheduler}",
                         [("", f"cannot connect to the scheduler: {err}")]) from None


def _compute(sweep, todo, rows, journal, client, keep, progress, checkpoint) -> None:
    """Solve the scenarios ``todo`` on ``client``, recording each row as it finishes."""
    from distributed import as_completed

    run = uuid.uuid4().hex[:8]
    futures = {client.submit(_solve_task, i, sweep.scenarios[i], str(sweep.base.parent),
                             keep is not None,
                             key=f"tfopt-sweep-{run}-{i:05d}", pure=False, retries=0): i
               for i in todo}
    since, last = 0, time.monotonic()
    for future in as_completed(futures):
        i = futures.pop(future)
        try:
            numbers, text = future.result()
            row = {"index": i, **sweep.points[i], **numbers}
        except CancelledError:
            continue  # lost with the cluster, not the scenario's doing: left for a rerun
        except Exception as err:  # a failed task is a row; the sweep goes on
            row = _failure(sweep.points[i], i, f"task failed ({type(err).__name__}): {err}")
            text = None
        future.release()
        if text is not None:
            write_text_atomic(keep / f"{i:05d}.json", text)
        rows[i] = row
        journal.append(row)
        progress.update(1)
        since += 1
        if since >= CHECKPOINT_ROWS or time.monotonic() - last >= CHECKPOINT_S:
            checkpoint()
            since, last = 0, time.monotonic()


def run_sweep(path: str | Path, output: str | Path, workers: int | None = None,
              scheduler: str | None = None, csv: bool = False,
              keep_trajectories: str | Path | None = None, quiet: bool = True,
              plot: str | Path | None = None):
    """Solve every scenario of the sweep file ``path``; write and return the table.

    Parameters
    ----------
    path : str or Path
        The sweep file (TOML).
    output : str or Path
        The table to write: Parquet, or CSV if ``csv``. Its journal
        ``OUTPUT.journal.jsonl`` is written beside it; an earlier run of the same sweep to
        the same output is resumed.
    workers : int, optional
        Worker processes of the LocalCluster started for the sweep (default: one per core).
    scheduler : str, optional
        Address of an existing dask.distributed scheduler to use instead (``tcp://HOST:PORT``).
    keep_trajectories : str or Path, optional
        A directory to write each scenario's full result JSON to, as ``DIR/00012.json``.
    quiet : bool
        No progress bar (there is none anyway unless stderr is a terminal).
    plot : str or Path, optional
        Draw the summary figure (:func:`plot_sweep`) to this PNG.

    Returns
    -------
    pyarrow.Table
        One row per scenario, ordered by index (see the module docstring for its columns).

    Raises
    ------
    SweepError
        Bad input (nothing is written): the sweep, an output made by a different sweep, an
        unreachable scheduler.
    SweepInterrupted
        A ``KeyboardInterrupt`` during the run, after every finished row was written.
    """
    if workers is not None and scheduler is not None:
        raise SweepError("run_sweep", [("", "give workers or scheduler, not both")])
    sweep = load_sweep(path)
    output = Path(output)
    keep = Path(keep_trajectories) if keep_trajectories is not None else None
    _check_output_directories({"output": output, "keep_trajectories": keep, "plot": plot})
    rows = _previous_rows(sweep, output, csv)
    todo = [i for i in range(len(sweep)) if i not in rows]
    if todo:
        _solve_missing(sweep, todo, rows, output, csv, workers=workers, scheduler=scheduler,
                       keep=keep, quiet=quiet)
    elif not journal_path(output).exists():
        _Journal(journal_path(output), sweep, rows).close()
    table = to_table(sweep, rows)
    _write_table(table, output, csv)
    if plot is not None:
        from tfopt.sweep.plot import plot_sweep

        plot_sweep(sweep, table, plot)
    return table


def _check_output_directories(targets: dict) -> None:
    """Refuse, before any work, an output whose directory does not exist (``{option: path}``,
    None where not asked for)."""
    for option, target in targets.items():
        if target is not None and (parent := missing_directory(target)) is not None:
            raise SweepError(str(target), [("", f"{option}: directory {parent} does not exist")])


def _solve_missing(sweep, todo, rows, output, csv, *, workers, scheduler, keep, quiet) -> None:
    """Solve the scenarios ``todo`` on a cluster, adding their rows to ``rows`` and the
    journal; on Ctrl-C every finished row is written before :class:`SweepInterrupted`."""
    from tqdm import tqdm

    def checkpoint():
        _write_table(to_table(sweep, rows), output, csv)

    client, cluster = _connect(workers, scheduler)
    try:
        if keep is not None:
            keep.mkdir(exist_ok=True)
        journal = _Journal(journal_path(output), sweep, rows)
        progress = tqdm(total=len(sweep), initial=len(rows), unit="scenario",
                        desc="sweep", disable=quiet or not sys.stderr.isatty())
        try:
            _compute(sweep, todo, rows, journal, client, keep, progress, checkpoint)
        except KeyboardInterrupt:
            checkpoint()  # every finished row on disk before the slow shutdown
            raise SweepInterrupted(output, len(rows), len(sweep)) from None
        finally:
            progress.close()
            journal.close()
    finally:
        client.close()
        if cluster is not None:
            cluster.close()
