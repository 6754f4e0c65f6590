"""``tfopt plot RESULT.json -o FIG.png [--animate OUT.gif]``."""

from __future__ import annotations

import click

from tfopt.cli.common import Command, check_output, fail, read_result, writing


@click.command("plot", cls=Command,
               short_help="Draw a result to a PNG and/or animate it to a GIF.")
@click.argument("result_file", type=click.Path(dir_okay=False))
@click.option("-o", "--output", type=click.Path(dir_okay=False),
              help="PNG to write (map and profiles).")
@click.option("--animate", "animation", type=click.Path(dir_okay=False),
              help="GIF to write: vehicle, threats and target moving together.")
@click.option("--frames", type=int, default=None,
              help="Animation frames (default: tfopt.outputs.animation.DEFAULT_FRAMES, 60).")
@click.option("--fps", type=float, default=None,
              help="Animation frames per second (default: tfopt.outputs.animation.DEFAULT_FPS, "
                   "15).")
def plot_command(result_file, output, animation, frames, fps):
    """Draw a result JSON to OUTPUT (PNG) and/or animate it (--animate OUT.gif)."""
    if output is None and animation is None:
        fail("give -o FIG.png, --animate OUT.gif, or both")
    check_output(output, "-o", [result_file])
    check_output(animation, "--animate", [result_file, output])
    result = read_result(result_file)
    if animation is not None:
        from tfopt.outputs.animation import animate

        try:
            given = {"fps": fps, "frames": frames}
            with writing(animation, "--animate"):
                animate(result, animation, **{k: v for k, v in given.items() if v is not None})
        except ValueError as err:
            fail(f"--animate {animation}: {err}")
    if output is not None:
        with writing(output, "-o"):
            result.plot(output)
