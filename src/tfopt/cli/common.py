"""What every command shares: exit codes, refusing bad input, reading a result file."""

from __future__ import annotations

import sys

import click

from tfopt.io import missing_directory

EXIT_OK, EXIT_NOT_CONVERGED, EXIT_BAD_INPUT, EXIT_INTERRUPTED = 0, 1, 2, 130


def fail(message: str):
    """Refuse: print ``error: message`` to stderr and exit 2 (bad input, nothing written)."""
    click.echo(f"error: {message}", err=True)
    sys.exit(EXIT_BAD_INPUT)


def read_result(path: str):
    """A result JSON, or exit 2 with a message naming the file."""
    from tfopt.result import Result

    try:
        return Result.from_json(path)
    except FileNotFoundError:
        fail(f"{path}: file not found")
    except (ValueError, KeyError, TypeError) as err:
        fail(f"{path}: not a tfopt result: {err}")


def check_output(path: str | None, option: str):
    """Exit 2 before any work if ``path`` could not be written (its directory is missing)."""
    if path is not None and (parent := missing_directory(path)) is not None:
        fail(f"{option} {path}: directory {parent} does not exist")
