"""``tfopt view RESULT.json -o VIEW.html [--flight FLIGHT.json]``: a 3-D view in the browser."""

from __future__ import annotations

import json

import click

from tfopt.cli.common import Command, check_output, fail, read_result, writing


@click.command("view", cls=Command,
               short_help="A self-contained 3-D HTML view of a result (and a flight).")
@click.argument("result_file", type=click.Path(dir_okay=False))
@click.option("-o", "--output", required=True, type=click.Path(dir_okay=False),
              help="HTML file to write (opens offline: plotly's JavaScript is embedded).")
@click.option("--flight", "flight_file", type=click.Path(dir_okay=False),
              help="A FLIGHT.json of `tfopt fly` to draw beside the plan.")
def view_command(result_file, output, flight_file):
    """Write a 3-D view of RESULT_FILE to OUTPUT: the terrain, the path (at its altitude
    profile where there is one), threats as domes, start and target, a time slider that moves
    them together, hover values; with --flight the flown path too."""
    from tfopt.scenario import ScenarioError

    check_output(output, "-o", [result_file, flight_file])
    result = read_result(result_file)
    flight = None
    if flight_file is not None:
        try:
            with open(flight_file, encoding="utf-8") as f:
                flight = json.load(f)
        except FileNotFoundError:
            fail(f"--flight {flight_file}: file not found")
        except (OSError, ValueError) as err:
            fail(f"--flight {flight_file}: not a flight JSON: {err}")
    from tfopt.outputs.view import write_view

    try:
        with writing(output, "-o"):
            write_view(result, output, flight=flight)
    except ScenarioError as err:
        fail(f"{result_file}: its scenario cannot be rebuilt: {err}")
    except ValueError as err:
        fail(f"{flight_file or result_file}: {err}")
