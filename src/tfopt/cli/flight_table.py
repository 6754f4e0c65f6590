"""``tfopt flight-table OUTDIR``: the paper's plans flown in JSBSim, both EOMs compared."""

from __future__ import annotations

from pathlib import Path

import click

from tfopt.cli.common import Command, fail, writing


@click.command("flight-table", cls=Command,
               short_help="Fly the paper's plans (both EOMs) in JSBSim; a table of how.")
@click.argument("outdir", type=click.Path(file_okay=False))
@click.option("--examples", type=click.Path(file_okay=False), default=None,
              help="The examples folder (default: the source checkout's).")
def flight_table_command(outdir, examples):
    """Solve the paper's cases and Jacksboro with the tangent-plane and the simplified EOM,
    fly each plan closed-loop in JSBSim and write OUTDIR/flight_table.md and .csv: tracking
    errors, clearance over the raw DEM, flown J, and what a 15 deg bank limit costs."""
    from tfopt.flight.comparison import CASES, TABLES, compare
    from tfopt.reproduce import EXAMPLES_DIR

    examples = Path(EXAMPLES_DIR if examples is None else examples)
    missing = [c.example for c in CASES if not (examples / f"{c.example}.toml").is_file()]
    if missing:
        fail(f"--examples {examples}: no {', '.join(m + '.toml' for m in missing)}")
    out = Path(outdir)
    if out.exists() and not out.is_dir():
        fail(f"OUTDIR {outdir}: is a file, not a directory")
    with writing(outdir, "OUTDIR"):
        rows = compare(outdir, examples)
    click.echo(f"wrote {', '.join(TABLES)} to {outdir} ({len(rows)} flights)")
