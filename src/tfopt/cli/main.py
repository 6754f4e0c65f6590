"""``tfopt``: the command group; each subcommand lives in its own module, imported only when
invoked (or listed for --help), so that ``tfopt solve`` does not pay for plots or dask."""

from __future__ import annotations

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
}


class _LazyGroup(click.Group):
    def list_commands(self, ctx):
        return sorted(COMMANDS)

    def get_command(self, ctx, name):
        if name not in COMMANDS:
            return None
        module, attr = COMMANDS[name].split(":")
        return getattr(importlib.import_module(module), attr)


@click.group(cls=_LazyGroup)
@click.version_option(package_name="tfopt")
def main():
    """Optimal terrain-following / terrain-masking trajectories."""


if __name__ == "__main__":
    main()
