"""What every command shares: exit codes, refusing bad input, checked outputs.

=====  =========================================================================
exit   meaning
=====  =========================================================================
0      done
1      no converged solution (the result is still written, ``success: false``)
2      bad input or an output that cannot be written (nothing written; the
       message names the file, the key or option, and the reason)
130    interrupted (Ctrl-C); what was finished is kept, nothing partial
=====  =========================================================================
"""

from __future__ import annotations

import os
import sys
from contextlib import contextmanager
from pathlib import Path

import click

from tfopt.io import missing_directory

EXIT_OK, EXIT_NOT_CONVERGED, EXIT_BAD_INPUT, EXIT_INTERRUPTED = 0, 1, 2, 130


def fail(message: str):
    """Refuse: print ``error: message`` to stderr and exit 2 (bad input, nothing written)."""
    click.echo(f"error: {message}", err=True)
    sys.exit(EXIT_BAD_INPUT)


class Command(click.Command):
    """A click command whose Ctrl-C exits 130 with one line (click's own says "Aborted!" and
    exits 1, which here means "not converged")."""

    def invoke(self, ctx):
        try:
            return super().invoke(ctx)
        except KeyboardInterrupt:
            click.echo("interrupted", err=True)
            ctx.exit(EXIT_INTERRUPTED)


def read_result(path: str):
    """A result JSON, or exit 2 with a message naming the file."""
    from tfopt.result import Result

    try:
        return Result.from_json(path)
    except FileNotFoundError:
        fail(f"{path}: file not found")
    except IsADirectoryError:
        fail(f"{path}: is a directory, not a result file")
    except (ValueError, KeyError, TypeError) as err:
        fail(f"{path}: not a tfopt result: {err}")
    except OSError as err:
        fail(f"{path}: cannot read: {err.strerror or err}")


def check_output(path: str | None, option: str, inputs=()):
    """Exit 2 before any work if ``path`` could not be written: its directory is missing or
    not writable, it is a directory, or it is one of the ``inputs``."""
    if path is None:
        return
    p = Path(path)
    if (parent := missing_directory(p)) is not None:
        fail(f"{option} {path}: directory {parent} does not exist")
    if p.is_dir():
        fail(f"{option} {path}: is a directory; give a file name")
    if not os.access(p.resolve().parent, os.W_OK):
        fail(f"{option} {path}: directory {p.resolve().parent} is not writable")
    for other in inputs:
        if other is not None and p.resolve() == Path(other).resolve():
            fail(f"{option} {path}: is an input of this command ({other}); choose another name")


@contextmanager
def writing(path, option: str, note: str = ""):
    """Turn an OS error while writing ``path`` into exit 2 naming it and the OS's reason."""
    try:
        yield
    except OSError as err:
        fail(f"{option} {path}: cannot write: {err.strerror or err}{note}")
