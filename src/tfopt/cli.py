"""Command line: ``tfopt solve SCENARIO -o RESULT.json [--plot FIG.png]``.

Exit status: 0 success, 1 no converged solution (the result is still written), 2 bad input
(nothing written).
"""

from __future__ import annotations

import sys

import click

from tfopt.io import missing_directory

EXIT_OK, EXIT_NOT_CONVERGED, EXIT_BAD_INPUT = 0, 1, 2


def _fail(message: str):
    click.echo(f"error: {message}", err=True)
    sys.exit(EXIT_BAD_INPUT)


def read_result(path: str):
    """A result JSON, or exit 2 with a message naming the file."""
    from tfopt.result import Result

    try:
        return Result.from_json(path)
    except FileNotFoundError:
        _fail(f"{path}: file not found")
    except (ValueError, KeyError, TypeError) as err:
        _fail(f"{path}: not a tfopt result: {err}")


def _check_output(path: str | None, option: str):
    if path is not None and (parent := missing_directory(path)) is not None:
        _fail(f"{option} {path}: directory {parent} does not exist")


class _LazyGroup(click.Group):
    """Subcommands defined in their own modules, imported only when invoked (or listed for
    --help), so that ``tfopt solve`` does not pay for plotting, exports or dask."""

    LAZY = {"export": ("tfopt.export", "export_command"),
            "reproduce": ("tfopt.reproduce", "reproduce_command"),
            "sweep": ("tfopt.sweep", "sweep_command")}

    def list_commands(self, ctx):
        return sorted([*super().list_commands(ctx), *self.LAZY])

    def get_command(self, ctx, name):
        if name in self.LAZY:
            import importlib

            module, attr = self.LAZY[name]
            return getattr(importlib.import_module(module), attr)
        return super().get_command(ctx, name)


@click.group(cls=_LazyGroup)
@click.version_option(package_name="tfopt")
def main():
    """Optimal terrain-following / terrain-masking trajectories."""


@main.command()
@click.argument("scenario", type=click.Path(dir_okay=False))
@click.option("-o", "--output", required=True, type=click.Path(dir_okay=False),
              help="Result JSON to write.")
@click.option("--plot", "plot_path", type=click.Path(dir_okay=False),
              help="Also draw the result to this PNG.")
@click.option("--method", default=None, help="Solver method: auto (default) or paper.")
@click.option("--seed", default=None, type=int, help="Random seed (default: the scenario's).")
@click.option("-q", "--quiet", is_flag=True, help="Print nothing on success.")
def solve(scenario, output, plot_path, method, seed, quiet):
    """Solve SCENARIO (TOML) and write the optimal trajectory to OUTPUT."""
    import tfopt
    from tfopt.solvers import METHOD_NAMES

    try:
        sc = tfopt.load_scenario(scenario)
    except tfopt.ScenarioError as err:
        _fail(str(err))
    method = method or sc.solver.method
    if method not in METHOD_NAMES:
        _fail(f"--method {method!r}: unknown; choose one of: {', '.join(METHOD_NAMES)}")
    _check_output(output, "-o")
    _check_output(plot_path, "--plot")
    result = tfopt.solve(sc, method=method, seed=sc.solver.seed if seed is None else seed)
    result.to_json(output)
    if plot_path:
        result.plot(plot_path)
    if not quiet or not result.success:
        click.echo(str(result), err=not result.success)
    sys.exit(EXIT_OK if result.success else EXIT_NOT_CONVERGED)


@main.command()
@click.argument("result_file", type=click.Path(dir_okay=False))
@click.option("-o", "--output", type=click.Path(dir_okay=False),
              help="PNG to write (map and profiles).")
@click.option("--animate", "animation", type=click.Path(dir_okay=False),
              help="GIF to write: vehicle, threats and target moving together.")
@click.option("--frames", type=int, default=None,
              help="Animation frames (default: tfopt.animation.DEFAULT_FRAMES, 60).")
@click.option("--fps", type=float, default=None,
              help="Animation frames per second (default: tfopt.animation.DEFAULT_FPS, 15).")
def plot(result_file, output, animation, frames, fps):
    """Draw a result JSON to OUTPUT (PNG) and/or animate it (--animate OUT.gif)."""
    if output is None and animation is None:
        _fail("give -o FIG.png, --animate OUT.gif, or both")
    result = read_result(result_file)
    _check_output(output, "-o")
    _check_output(animation, "--animate")
    if animation is not None:
        from tfopt.animation import animate

        try:
            given = {"fps": fps, "frames": frames}
            animate(result, animation, **{k: v for k, v in given.items() if v is not None})
        except ValueError as err:
            _fail(f"--animate {animation}: {err}")
    if output is not None:
        result.plot(output)


if __name__ == "__main__":
    main()
