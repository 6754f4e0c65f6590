"""``tfopt warmup``: compile every kernel a solve needs, once, at install time."""

from __future__ import annotations

import click

from tfopt.cli.common import Command


@click.command("warmup", cls=Command,
               short_help="Compile and cache every numba kernel (once, after installing).")
def warmup_command():
    """Compile every numba kernel a solve needs (analytic and DEM fields, re-plans, the
    fallback, maps) and cache it on disk, so that the first solve of any scenario starts in
    about a second. About 50 s on 2 cores the first time, under a second afterwards."""
    from tfopt.warmup import warmup

    times = warmup()
    click.echo("compiled: " + ", ".join(f"{k} {v:.1f} s" for k, v in times.items()))
