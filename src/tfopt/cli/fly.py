"""``tfopt fly RESULT.json -o FLIGHT.json [--aircraft c172x] [--plot F.png]``: the plan flown
closed-loop in JSBSim."""

from __future__ import annotations

import sys

import click

from tfopt.cli.common import (
    EXIT_NOT_CONVERGED,
    EXIT_OK,
    Command,
    check_output,
    fail,
    read_result,
    writing,
)


@click.command("fly", cls=Command,
               short_help="Fly a result closed-loop in JSBSim and judge the tracking.")
@click.argument("result_file", type=click.Path(dir_okay=False))
@click.option("-o", "--output", required=True, type=click.Path(dir_okay=False),
              help="FLIGHT.json to write (SI units: m, m/s).")
@click.option("--aircraft", default="c172x", show_default=True,
              help="A JSBSim aircraft with a tfopt envelope (tfopt.flight.ENVELOPES).")
@click.option("--clearance", "clearance_m", type=float, default=30.0, show_default=True,
              help="m above the planner's terrain, for a result without a vertical profile.")
@click.option("--plot", "plot_path", type=click.Path(dir_okay=False),
              help="Also draw plan against flight (map, altitude, errors) to this PNG.")
@click.option("--fly-anyway", is_flag=True,
              help="Fly a plan beyond the aircraft's envelope (flagged) instead of refusing.")
def fly_command(result_file, output, aircraft, clearance_m, plot_path, fly_anyway):
    """Fly RESULT_FILE's plan in JSBSim: L1 lateral guidance on the ground track, a
    flight-path loop on the altitude profile, an airspeed hold; terrain and wind from the
    scenario. Writes the flown trajectory and a summary (tracking errors, minimum AGL over
    the raw DEM, bank, load factor, flown time and J against the plan's).

    Exit status: 0 flown without a flag, 1 flown with problems flagged (FLIGHT.json says
    which; a crash stops the flight), 2 refused (a plan beyond the aircraft, bad input;
    nothing written), 130 interrupted.
    """
    from tfopt.flight import ENVELOPES, FlightError, FlightPlan, fly

    if aircraft not in ENVELOPES:
        fail(f"--aircraft {aircraft!r}: no envelope known; choose one of: "
             f"{', '.join(ENVELOPES)}")
    check_output(output, "-o", [result_file])
    check_output(plot_path, "--plot", [result_file, output])
    result = read_result(result_file)
    try:
        plan = FlightPlan.from_result(result, clearance_m=clearance_m)
        flight = fly(plan, aircraft, refuse_infeasible=not fly_anyway)
    except FlightError as err:
        fail(f"{result_file}: {err}")
    with writing(output, "-o"):
        flight.to_json(output)
    if plot_path:
        with writing(plot_path, "--plot", f" (the flight was written to {output})"):
            flight.plot(plot_path)
    s = flight.summary
    click.echo(f"{s['outcome']}: cross-track rms {s['cross_track_rms_m']:.2f} m (max "
               f"{s['cross_track_max_m']:.2f}), altitude error rms {s['altitude_error_rms_m']:.2f}"
               f" m, min AGL {s['min_agl_m']:.1f} m, max bank {s['max_bank_deg']:.1f} deg, "
               f"flown {s['flown_time_s']:.1f} s of {s['planned_time_s']:.1f}")
    for flag in s["flags"]:
        click.echo(f"flag: {flag}", err=True)
    sys.exit(EXIT_NOT_CONVERGED if s["flags"] else EXIT_OK)
