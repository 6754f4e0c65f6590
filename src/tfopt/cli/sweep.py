"""``tfopt sweep SWEEP.toml -o ROWS.parquet``: trade studies on dask.distributed."""

from __future__ import annotations

import sys

import click

from tfopt.cli.common import (
    EXIT_INTERRUPTED,
    EXIT_NOT_CONVERGED,
    EXIT_OK,
    Command,
    check_output,
    fail,
    writing,
)
from tfopt.scenario import ScenarioError
from tfopt.sweep import SweepInterrupted, run_sweep


@click.command("sweep", cls=Command,
               short_help="Run a trade study of scenarios on dask; one row each.")
@click.argument("sweep_file", type=click.Path(dir_okay=False))
@click.option("-o", "--output", required=True, type=click.Path(dir_okay=False),
              help="Table to write (Parquet; CSV with --csv). Rerun to resume.")
@click.option("--workers", type=click.IntRange(min=1),
              help="Worker processes of the local cluster (default: one per core).")
@click.option("--scheduler", help="Use an existing dask scheduler (tcp://HOST:PORT).")
@click.option("--csv", "as_csv", is_flag=True, help="Write CSV instead of Parquet.")
@click.option("--keep-trajectories", type=click.Path(file_okay=False),
              help="Also write each full result JSON to this directory (DIR/00012.json).")
@click.option("--plot", "plot_path", type=click.Path(dir_okay=False),
              help="Draw a summary figure of cost over the axes to this PNG.")
@click.option("-q", "--quiet", is_flag=True, help="No progress bar; print nothing on success.")
def sweep_command(sweep_file, output, workers, scheduler, as_csv, keep_trajectories,
                  plot_path, quiet):
    """Solve every scenario of SWEEP_FILE (TOML) on dask; one row each in OUTPUT.

    Exit status: 0 every scenario solved, 1 some did not (their rows say why) or were lost
    with the cluster (rerun to finish), 2 bad input (nothing written), 130 interrupted
    (every finished row written; rerun the same command to resume).
    """
    if workers is not None and scheduler is not None:
        fail("--workers and --scheduler: give one, not both")
    check_output(output, "-o", [sweep_file])
    check_output(plot_path, "--plot", [sweep_file, output])
    try:
        with writing(output, "-o"):
            table = run_sweep(sweep_file, output, workers=workers, scheduler=scheduler,
                              csv=as_csv, keep_trajectories=keep_trajectories,
                              quiet=quiet, plot=plot_path)
    except ScenarioError as err:
        fail(str(err))
    except SweepInterrupted as stop:
        click.echo(f"interrupted: {stop}; run the same command again to resume", err=True)
        sys.exit(EXIT_INTERRUPTED)
    except KeyboardInterrupt:  # before any row was computed: nothing new written
        click.echo("interrupted", err=True)
        sys.exit(EXIT_INTERRUPTED)
    total = int(table.schema.metadata[b"tfopt.sweep.scenarios"])
    solved = sum(table.column("success").to_pylist())
    failed, lost = table.num_rows - solved, total - table.num_rows
    bad = bool(failed or lost)
    if not quiet or bad:
        click.echo(f"{table.num_rows} rows written to {output}: {solved} solved, {failed} "
                   f"failed" + (f"; {lost} not run, rerun to finish" if lost else ""),
                   err=bad)
    sys.exit(EXIT_NOT_CONVERGED if bad else EXIT_OK)
