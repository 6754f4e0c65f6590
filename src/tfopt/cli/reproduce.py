"""``tfopt reproduce OUTDIR``: the paper's figures and a table of costs and times."""

from __future__ import annotations

import sys
from pathlib import Path

import click

from tfopt.cli.common import EXIT_NOT_CONVERGED, EXIT_OK, Command, fail, writing
from tfopt.methods import METHOD_NAMES
from tfopt.reproduce import EXAMPLES_DIR, FIGURES, TABLES, check_examples, reproduce


@click.command("reproduce", cls=Command,
               short_help="Regenerate the paper's figures 2-8 and a table of costs and times.")
@click.argument("outdir", type=click.Path(file_okay=False))
@click.option("--method", "methods", multiple=True, type=click.Choice(METHOD_NAMES),
              help="Solver method (repeatable; default: auto and paper). The figures show "
                   "the first.")
@click.option("--examples", "examples", type=click.Path(file_okay=False), default=None,
              help="The examples folder to build the cases from (default: the source "
                   "checkout's).")
@click.option("-q", "--quiet", is_flag=True, help="No progress bar or summary.")
def reproduce_command(outdir, methods, examples, quiet):
    """Regenerate the paper's figures (Figs. 2-8) and a table of costs and times in OUTDIR."""
    out = Path(outdir)
    if out.exists() and not out.is_dir():
        fail(f"OUTDIR {outdir}: is a file, not a directory")
    if not out.resolve().parent.is_dir():
        fail(f"OUTDIR {outdir}: directory {out.resolve().parent} does not exist")
    examples = EXAMPLES_DIR if examples is None else examples
    try:
        check_examples(examples)
    except FileNotFoundError as err:
        fail(f"--examples {err}")
    with writing(outdir, "OUTDIR"):
        rows = reproduce(outdir, quiet=quiet, methods=methods or METHOD_NAMES,
                         examples=examples)
    failed = [r for r in rows if not r["success"]]
    if not quiet:
        click.echo(f"wrote {len(FIGURES)} figures and {', '.join(TABLES)} to {outdir} "
                   f"({len(rows)} solves)")
    for r in failed:
        click.echo(f"FAILED: {r['figure']} {r['case']} [{r['method']}]: {r['message']}",
                   err=True)
    sys.exit(EXIT_NOT_CONVERGED if failed else EXIT_OK)
