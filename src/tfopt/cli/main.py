"""``tfopt``: the command group; each subcommand lives in its own module, imported only when
invoked (or listed for --help), so that ``tfopt solve`` does not pay for plots or dask.

A command is a short process that builds a large object graph which lives until it exits
(numba's typing and lowering registries, pydantic's schemas, some 800 modules) and makes
little cyclic garbage. At Python's default threshold (a collection every 700 net container
allocations) the cyclic garbage collector traversed that graph about 290 times in a
``tfopt solve`` of the hill (0.15-0.3 s), and once more, over all of it, when the interpreter
shut down (0.4-0.6 s). The process entry (:meth:`_LazyGroup.__call__`, what the console
script and ``python -m tfopt.cli`` call) therefore collects every :data:`GC_THRESHOLD`
allocations instead, and freezes the heap at exit (``gc.freeze``: "ignore them in all the
future collections", Python docs) so that the shutdown skips that last traversal; the
operating system reclaims the memory. Output is unaffected: every file a command writes is
closed when it is written, and Python flushes stdout and stderr at exit regardless.
"""

from __future__ import annotations

import atexit
import gc
import importlib

import click

COMMANDS = {
    "solve": "tfopt.cli.solve:solve_command",
    "plot": "tfopt.cli.plot:plot_command",
    "export": "tfopt.cli.export:export_command",
    "sweep": "tfopt.cli.sweep:sweep_command",
    "reproduce": "tfopt.cli.reproduce:reproduce_command",
    "view": "tfopt.cli.view:view_command",
    "fly": "tfopt.cli.fly:fly_command",
    "flight-table": "tfopt.cli.flight_table:flight_table_command",
    "warmup": "tfopt.cli.warmup:warmup_command",
}

# net container allocations between two young-generation collections in a command's process
# (Python's default 700); measured on `tfopt solve examples/hill.toml`: 10 000 saves as much
# as 50 000 or switching the collector off
GC_THRESHOLD = 10_000


def tune_gc_for_a_command() -> None:
    """Collect less often, and not at all at exit (see the module docstring). For the
    process of a command only: a library must not change the interpreter's collector."""
    gen0, gen1, gen2 = gc.get_threshold()
    gc.set_threshold(max(gen0, GC_THRESHOLD), gen1, gen2)
    atexit.register(gc.freeze)  # runs after the handlers registered later (LIFO)


class _LazyGroup(click.Group):
    def list_commands(self, ctx):
        return sorted(COMMANDS)

    def get_command(self, ctx, name):
        if name not in COMMANDS:
            return None
        module, attr = COMMANDS[name].split(":")
        return getattr(importlib.import_module(module), attr)

    def __call__(self, *args, **kwargs):
        """The process entry (click's test runner calls :meth:`main` instead)."""
        tune_gc_for_a_command()
        return super().__call__(*args, **kwargs)


@click.group(cls=_LazyGroup)
@click.version_option(package_name="tfopt")
def main():
    """Optimal terrain-following / terrain-masking trajectories."""


if __name__ == "__main__":
    main()
