"""``tfopt export RESULT.json -o FILE [--format FMT]``: mission and GIS files."""

from __future__ import annotations

from pathlib import Path

import click

from tfopt.cli.common import Command, check_output, fail, read_result, writing
from tfopt.outputs.export import (
    DEFAULT_START_TIME,
    FORMAT_NAMES,
    FORMATS,
    SUFFIXES,
    ExportError,
    export,
    format_options,
)


@click.command("export", cls=Command,
               short_help="Mission and GIS files, every leg checked against the raw DEM.")
@click.argument("result_file", type=click.Path(dir_okay=False))
@click.option("-o", "--output", required=True, type=click.Path(dir_okay=False),
              help="File to write.")
@click.option("--format", "fmt", default=None,
              help=f"One of: {', '.join(FORMAT_NAMES)} (default: from -o's suffix).")
@click.option("--tolerance", type=float, default=None,
              help="plan, waypoints: cross-track tolerance of the waypoints, scenario units "
                   "(default 10 m).")
@click.option("--vertical-tolerance", type=float, default=None,
              help="plan, waypoints: altitude tolerance of the legs against the profile, "
                   "scenario units (default 10 m).")
@click.option("--clearance", type=float, default=None,
              help="Height above the ground to fly at, scenario units (default: the "
                   "scenario's vehicle.clearance, else 30 m).")
@click.option("--min-clearance", type=float, default=None,
              help="Never less above the raw DEM on any leg, scenario units (default: the "
                   "scenario's vehicle.min_clearance, else half the clearance).")
@click.option("--frame", default=None,
              help="plan, waypoints: amsl (default; MAV_FRAME_GLOBAL) or terrain "
                   "(MAV_FRAME_GLOBAL_TERRAIN_ALT, ArduPilot only).")
@click.option("--firmware", default=None,
              help="plan: px4 (default) or ardupilot (the default with --frame terrain).")
@click.option("--start-time", default=None,
              help=f"geojson, kml: ISO 8601 time of t = 0 (default {DEFAULT_START_TIME}).")
@click.option("-q", "--quiet", is_flag=True, help="Print nothing on success.")
def export_command(result_file, output, fmt, tolerance, vertical_tolerance, clearance,
                   min_clearance, frame, firmware, start_time, quiet):
    """Export RESULT_FILE (a result JSON) to OUTPUT as csv, geojson, kml, plan or waypoints.

    The format comes from --format or from OUTPUT's suffix (.csv, .geojson/.json, .kml,
    .plan, .waypoints). Every format carries the vertical profile; every leg of it is checked
    against the raw DEM before anything is written. geojson, kml, plan and waypoints need a
    georeferenced result. Lengths are in the scenario's units. Refused (exit status 2,
    nothing written) when the result or an option cannot give the format, or a leg would
    not keep the minimum clearance.
    """
    if fmt is None:
        fmt = SUFFIXES.get(Path(output).suffix.lower())
        if fmt is None:
            fail(f"-o {output}: cannot tell the format from the suffix; give --format, one "
                 f"of: {', '.join(FORMAT_NAMES)}")
    if fmt not in FORMATS:
        fail(f"--format {fmt!r}: unknown; choose one of: {', '.join(FORMAT_NAMES)}")
    check_output(output, "-o", [result_file])
    result = read_result(result_file)
    given = {"tolerance": tolerance, "vertical_tolerance": vertical_tolerance,
             "clearance": clearance, "min_clearance": min_clearance, "frame": frame,
             "firmware": firmware, "start_time": start_time}
    options = {k: v for k, v in given.items() if v is not None}
    extra = sorted(set(options) - set(format_options(fmt)))
    if extra:
        flags = ", ".join("--" + k.replace("_", "-") for k in extra)
        fail(f"{flags}: not used by --format {fmt}")
    try:
        with writing(output, "-o"):
            summary = export(result, fmt, output, **options)
    except ExportError as err:
        fail(f"{result_file}: {err}")
    if not result.success:
        click.echo(f"note: {result_file} did not converge (success false); exported its "
                   "trajectory anyway", err=True)
    if not quiet:
        click.echo(summary)
