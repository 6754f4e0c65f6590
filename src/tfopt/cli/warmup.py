"""``tfopt warmup [--processes N]``: compile every kernel a solve needs, once, at install time."""

from __future__ import annotations

import click

from tfopt.cli.common import Command, fail


@click.command("warmup", cls=Command,
               short_help="Compile and cache every numba kernel (once, after installing).")
@click.option("-j", "--processes", type=int, default=None,
              help="Processes compiling at once (default: one per CPU, at most 3).")
def warmup_command(processes):
    """Compile every numba kernel a solve needs (analytic and DEM fields, re-plans, the
    fallback, maps) and cache it on disk, so that the first solve of any scenario starts in
    about a second. About 50 s of compiling the first time (spread over the CPUs), a second
    or two afterwards."""
    from tfopt.warmup import warmup

    if processes is not None and processes < 1:
        fail(f"--processes {processes}: need at least 1")
    times = warmup(processes)
    click.echo("compiled: " + ", ".join(f"{k} {v:.1f} s" for k, v in times.items()))
