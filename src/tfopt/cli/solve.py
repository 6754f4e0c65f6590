"""``tfopt solve SCENARIO -o RESULT.json [--plot FIG.png]``."""

from __future__ import annotations

import sys

import click

from tfopt.cli.common import (
    EXIT_NOT_CONVERGED,
    EXIT_OK,
    Command,
    check_output,
    fail,
    writing,
)


@click.command("solve", cls=Command,
               short_help="Solve a scenario (TOML) and write the result JSON.")
@click.argument("scenario", type=click.Path(dir_okay=False))
@click.option("-o", "--output", required=True, type=click.Path(dir_okay=False),
              help="Result JSON to write.")
@click.option("--plot", "plot_path", type=click.Path(dir_okay=False),
              help="Also draw the result to this PNG.")
@click.option("--method", default=None, help="Solver method: auto (default) or paper.")
@click.option("--seed", default=None, type=int, help="Random seed (default: the scenario's).")
@click.option("-q", "--quiet", is_flag=True, help="Print nothing on success.")
def solve_command(scenario, output, plot_path, method, seed, quiet):
    """Solve SCENARIO (TOML) and write the optimal trajectory to OUTPUT."""
    import tfopt
    from tfopt.methods import METHOD_NAMES

    try:
        sc = tfopt.load_scenario(scenario)
    except tfopt.ScenarioError as err:
        fail(str(err))
    method = method or sc.solver.method
    if method not in METHOD_NAMES:
        fail(f"--method {method!r}: unknown; choose one of: {', '.join(METHOD_NAMES)}")
    inputs = [scenario, sc.terrain.dem]
    check_output(output, "-o", inputs)
    check_output(plot_path, "--plot", [*inputs, output])
    result = tfopt.solve(sc, method=method, seed=sc.solver.seed if seed is None else seed)
    with writing(output, "-o"):
        result.to_json(output)
    if plot_path:
        with writing(plot_path, "--plot", f" (the result was written to {output})"):
            result.plot(plot_path)
    if not quiet or not result.success:
        click.echo(str(result), err=not result.success)
    sys.exit(EXIT_OK if result.success else EXIT_NOT_CONVERGED)
