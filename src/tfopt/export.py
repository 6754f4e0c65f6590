"""Export a result's flown trajectory: CSV, GeoJSON, KML (``gx:Track``), QGroundControl ``.plan``.

``export(result, fmt, path, **options)`` writes one file atomically, or raises
:class:`ExportError` (and writes nothing) when the result or an option cannot give that format.
``tfopt export RESULT.json -o FILE [--format FMT]`` is the same from the command line (exit 2 on
refusal).

Coordinates and heights:

* CSV is in the scenario's frame and units (``x`` north, ``y`` east), plus ``lat``/``lon``
  when the result is georeferenced.
* GeoJSON, KML and ``.plan`` need a georeferenced result: the trajectory's ``lat``/``lon``
  (degrees, WGS 84). Their heights are in metres: the terrain height ``z`` under the path
  (above the DEM's vertical datum, taken as mean sea level; SRTM's is the EGM96 geoid) plus a
  ``clearance`` above the terrain. They are not converted to the WGS 84 ellipsoid that RFC 7946
  names for GeoJSON heights (the geoid lies up to ~100 m from it).
* ``.plan`` waypoints are the trajectory samples kept by Douglas-Peucker on the (x, y) path:
  every sample lies within ``tolerance`` of the polyline of waypoints. Each waypoint's
  altitude is the clearance above the terrain *at the waypoint*; the autopilot interpolates
  altitude along a leg, so over ground that is not straight between two waypoints the height
  above the terrain on the leg differs from the clearance (keep the tolerance small over
  rough terrain).
"""

from __future__ import annotations

import csv
import inspect
import io
import json
import math
from datetime import UTC, datetime, timedelta
from pathlib import Path
from xml.sax.saxutils import escape

import click
import numpy as np

from tfopt.io import missing_directory, write_text_atomic
from tfopt.result import TRAJECTORY_KEYS, json_float

M_PER_FT = 0.3048
DEFAULT_TOLERANCE_M = 10.0
DEFAULT_CLEARANCE_M = 30.0
DEFAULT_START_TIME = "2000-01-01T00:00:00Z"

# MAVLink numbers (mavlink.io common.xml) and QGroundControl's plan-file altitude modes
MAV_CMD_NAV_WAYPOINT = 16
MAV_FRAME = {"amsl": 0, "terrain": 10}  # GLOBAL (AMSL), GLOBAL_TERRAIN_ALT
MAV_AUTOPILOT = {"px4": 12, "ardupilot": 3}
MAV_TYPE_FIXED_WING = 1
QGC_ALTITUDE_MODE = {"amsl": 2, "terrain": 4}  # AltitudeModeAbsolute, AltitudeModeTerrainFrame
QGC_HOVER_SPEED_M_S = 5.0  # QGC's default; unused by a fixed-wing mission


class ExportError(ValueError):
    """The result or an option cannot give the requested file; the message says why."""


def _m_per_unit(result) -> float:
    return M_PER_FT if result.scenario["units"] == "ft" else 1.0


def _units(result) -> str:
    return result.scenario["units"]


def _name(result) -> str:
    return result.scenario.get("name") or "tfopt trajectory"


def _trajectory(result, fmt: str) -> dict[str, np.ndarray]:
    """The trajectory columns every format uses, checked: same length, >= 2 samples, finite."""
    traj = result.trajectory
    missing = [k for k in TRAJECTORY_KEYS if k not in traj]
    if missing:
        raise ExportError(f"cannot export {fmt}: the trajectory lacks {', '.join(missing)}")
    n = len(traj["t"])
    if n < 2:
        raise ExportError(f"cannot export {fmt}: the result has no trajectory ({n} samples; "
                          "the solve found no path)")
    cols = {k: np.asarray(v, dtype=float) for k, v in traj.items()}
    bad = [k for k, v in cols.items() if len(v) != n]
    if bad:
        raise ExportError(f"cannot export {fmt}: trajectory columns {', '.join(bad)} do not "
                          f"have the {n} samples of t")
    for k in ("t", "x", "y", "z"):
        if not np.all(np.isfinite(cols[k])):
            raise ExportError(f"cannot export {fmt}: the trajectory's {k} is not finite")
    return cols


def _lat_lon(traj, fmt: str) -> tuple[np.ndarray, np.ndarray]:
    """The checked trajectory's (lat, lon); ExportError if the result is not georeferenced."""
    if "lat" not in traj or "lon" not in traj:
        raise ExportError(f"cannot export {fmt}: the result is not georeferenced (its "
                          "trajectory has no lat/lon; solve a scenario on a georeferenced DEM, "
                          "or export csv)")
    lat, lon = traj["lat"], traj["lon"]
    if not (np.all(np.isfinite(lat)) and np.all(np.isfinite(lon))):
        raise ExportError(f"cannot export {fmt}: the trajectory's lat/lon are not all finite")
    return lat, lon


def _length(value, name: str, default_m: float, result, minimum_inclusive: bool) -> float:
    """A length option in scenario units (None: ``default_m`` metres), checked."""
    if value is None:
        return default_m / _m_per_unit(result)
    try:
        value = float(value)
    except (TypeError, ValueError):
        raise ExportError(f"{name} {value!r}: not a number") from None
    ok = value >= 0.0 if minimum_inclusive else value > 0.0
    if not math.isfinite(value) or not ok:
        bound = ">= 0" if minimum_inclusive else "> 0"
        raise ExportError(f"{name} {value:g}: must be finite and {bound} "
                          f"({_units(result)})")
    return value


def _start_time(text: str) -> datetime:
    try:
        start = datetime.fromisoformat(str(text))
    except ValueError:
        raise ExportError(f"start_time {text!r}: not an ISO 8601 time "
                          f"(e.g. {DEFAULT_START_TIME})") from None
    if start.tzinfo is None:
        raise ExportError(f"start_time {text!r}: give a time zone (e.g. a trailing Z for UTC)")
    return start.astimezone(UTC)


def _iso_times(t: np.ndarray, start_time: str) -> list[str]:
    start = _start_time(start_time)
    # to the nearest millisecond (isoformat would truncate)
    return [(start + timedelta(milliseconds=round(float(s) * 1e3)))
            .isoformat(timespec="milliseconds")
            .replace("+00:00", "Z") for s in t]


def _heights_m(result, traj, clearance) -> np.ndarray:
    return (traj["z"] + clearance) * _m_per_unit(result)


# -- CSV ----------------------------------------------------------------------------------

def to_csv(result) -> str:
    """One row per trajectory sample; column names carry their units.

    ``t_s, x_U, y_U, [lat_deg, lon_deg,] terrain_height_U, heading_deg, hamiltonian,
    running_cost[, plan]`` with U the scenario's units; ``running_cost`` is J accumulated
    from the start, ``plan`` the index of the in-flight plan the sample belongs to.
    """
    traj = _trajectory(result, "csv")
    u = _units(result)
    cols = [("t_s", "t"), (f"x_{u}", "x"), (f"y_{u}", "y")]
    if "lat" in traj and "lon" in traj:
        cols += [("lat_deg", "lat"), ("lon_deg", "lon")]
    cols += [(f"terrain_height_{u}", "z"), ("heading_deg", "heading_deg"),
             ("hamiltonian", "hamiltonian"), ("running_cost", "running_cost")]
    if "plan" in traj:
        cols.append(("plan", "plan"))
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow([name for name, _ in cols])
    data = [traj[k] for _, k in cols]
    as_int = [k == "plan" for _, k in cols]
    for row in zip(*data):
        w.writerow(["" if not math.isfinite(v) else (str(int(v)) if i else repr(float(v)))
                    for v, i in zip(row, as_int)])
    return buf.getvalue()


# -- GeoJSON ------------------------------------------------------------------------------

def to_geojson(result, clearance=None, start_time: str = DEFAULT_START_TIME) -> str:
    """A GeoJSON Feature: the path as a LineString of ``[lon, lat, height_m]`` (RFC 7946).

    ``height_m`` = (terrain + ``clearance``) in metres (``clearance`` in scenario units,
    default 30 m). ``properties`` hold ``times`` (s from the start), ``coordTimes`` (ISO 8601
    from ``start_time``), the terrain height, name, cost, final_time and success.
    """
    traj = _trajectory(result, "geojson")
    lat, lon = _lat_lon(traj, "geojson")
    clearance = _length(clearance, "clearance", DEFAULT_CLEARANCE_M, result, True)
    h = _heights_m(result, traj, clearance)
    feature = {
        "type": "Feature",
        "geometry": {"type": "LineString",
                     "coordinates": [[float(a), float(b), float(c)]
                                     for a, b, c in zip(lon, lat, h)]},
        "properties": {
            "name": _name(result),
            "success": bool(result.success),
            "cost": json_float(result.cost),
            "final_time": json_float(result.final_time),
            "start_time": _iso_times(np.zeros(1), start_time)[0],
            "clearance_m": clearance * _m_per_unit(result),
            "height": "terrain height above the DEM's vertical datum plus clearance, in m "
                      "(not converted to the WGS 84 ellipsoid)",
            "times": [float(s) for s in traj["t"]],
            "coordTimes": _iso_times(traj["t"], start_time),
            "terrain_height_m": [float(v) for v in traj["z"] * _m_per_unit(result)],
        },
    }
    return json.dumps(feature, allow_nan=False) + "\n"


# -- KML ----------------------------------------------------------------------------------

def to_kml(result, clearance=None, start_time: str = DEFAULT_START_TIME) -> str:
    """A KML document with one Placemark holding a ``gx:Track``.

    One ``<when>`` (``start_time`` + t) and one ``<gx:coord>`` (lon lat alt, alt =
    terrain + ``clearance`` in metres, ``altitudeMode`` absolute) per trajectory sample.
    """
    traj = _trajectory(result, "kml")
    lat, lon = _lat_lon(traj, "kml")
    clearance = _length(clearance, "clearance", DEFAULT_CLEARANCE_M, result, True)
    h = _heights_m(result, traj, clearance)
    whens = _iso_times(traj["t"], start_time)
    name = escape(_name(result))
    desc = escape(f"J = {result.cost:.6g}, final time = {result.final_time:.6g} s, "
                  f"{clearance * _m_per_unit(result):g} m above the terrain"
                  + ("" if result.success else " (the solve did not converge)"))
    lines = [
        '<?xml version="1.0" encoding="UTF-8"?>',
        '<kml xmlns="http://www.opengis.net/kml/2.2" xmlns:gx="http://www.google.com/kml/ext/2.2">',
        "<Document>",
        f"<name>{name}</name>",
        '<Style id="path"><LineStyle><color>ff0000ff</color><width>3</width></LineStyle>'
        "</Style>",
        "<Placemark>",
        f"<name>{name}</name>",
        f"<description>{desc}</description>",
        "<styleUrl>#path</styleUrl>",
        "<gx:Track>",
        "<altitudeMode>absolute</altitudeMode>",
        *(f"<when>{w}</when>" for w in whens),
        *(f"<gx:coord>{a!r} {b!r} {c!r}</gx:coord>"
          for a, b, c in zip(lon.tolist(), lat.tolist(), h.tolist())),
        "</gx:Track>",
        "</Placemark>",
        "</Document>",
        "</kml>",
    ]
    return "\n".join(lines) + "\n"


# -- QGroundControl .plan -----------------------------------------------------------------

def _segment_distance(px, py, ax, ay, bx, by) -> np.ndarray:
    """Distances of points (px, py) to the segment from (ax, ay) to (bx, by)."""
    dx, dy = bx - ax, by - ay
    d2 = dx * dx + dy * dy
    if d2 == 0.0:
        return np.hypot(px - ax, py - ay)
    s = np.clip(((px - ax) * dx + (py - ay) * dy) / d2, 0.0, 1.0)
    return np.hypot(px - (ax + s * dx), py - (ay + s * dy))


def douglas_peucker(x, y, tolerance: float) -> np.ndarray:
    """Indices of the samples kept by Douglas-Peucker: first, last and every split point.

    Every sample between two consecutive kept ones lies within ``tolerance`` of the segment
    joining them (so of the polyline). Consecutive kept samples at the same place (a pop-up
    re-plan repeats a sample) are merged.
    """
    x, y = np.asarray(x, dtype=float), np.asarray(y, dtype=float)
    n = len(x)
    if n < 3:
        return np.arange(n)
    keep = np.zeros(n, dtype=bool)
    keep[[0, n - 1]] = True
    stack = [(0, n - 1)]
    while stack:
        i, j = stack.pop()
        if j <= i + 1:
            continue
        d = _segment_distance(x[i + 1:j], y[i + 1:j], x[i], y[i], x[j], y[j])
        k = int(np.argmax(d))
        if d[k] > tolerance:
            m = i + 1 + k
            keep[m] = True
            stack += [(i, m), (m, j)]
    idx = np.flatnonzero(keep)
    same = (np.diff(x[idx]) == 0.0) & (np.diff(y[idx]) == 0.0)
    return idx[np.concatenate([[True], ~same[:-1], [True]])]


def to_plan(result, tolerance=None, clearance=None, frame: str = "amsl",
            firmware: str | None = None) -> str:
    """A QGroundControl plan of MAV_CMD_NAV_WAYPOINT items along the decimated path.

    ``tolerance`` (scenario units, default 10 m): Douglas-Peucker cross-track tolerance.
    ``clearance`` (scenario units, default 30 m): height above the terrain. ``frame``:
    ``"amsl"`` (MAV_FRAME_GLOBAL, altitude (terrain + clearance) in m) or ``"terrain"``
    (MAV_FRAME_GLOBAL_TERRAIN_ALT, altitude = clearance in m, ArduPilot only: the autopilot
    follows its own terrain data). ``firmware``: ``"px4"`` (default with amsl) or
    ``"ardupilot"`` (default with terrain); px4 with the terrain frame is refused.
    ``plannedHomePosition`` is the start on the ground (terrain height, m); the mission
    starts in flight there: add take-off and landing in QGroundControl.
    """
    traj = _trajectory(result, "plan")
    lat, lon = _lat_lon(traj, "plan")
    tolerance = _length(tolerance, "tolerance", DEFAULT_TOLERANCE_M, result, False)
    clearance = _length(clearance, "clearance", DEFAULT_CLEARANCE_M, result, True)
    if frame not in MAV_FRAME:
        raise ExportError(f"frame {frame!r}: unknown; choose one of: {', '.join(MAV_FRAME)}")
    if firmware is None:
        firmware = "ardupilot" if frame == "terrain" else "px4"
    if firmware not in MAV_AUTOPILOT:
        raise ExportError(f"firmware {firmware!r}: unknown; choose one of: "
                          f"{', '.join(MAV_AUTOPILOT)}")
    if frame == "terrain" and firmware != "ardupilot":
        raise ExportError(f"frame terrain (MAV_FRAME_GLOBAL_TERRAIN_ALT) is ArduPilot only; "
                          f"not available with firmware {firmware} (use frame amsl)")
    m = _m_per_unit(result)
    idx = douglas_peucker(traj["x"], traj["y"], tolerance)
    items = []
    for n, k in enumerate(idx, start=1):
        alt = clearance * m if frame == "terrain" else float(traj["z"][k] + clearance) * m
        items.append({
            "AMSLAltAboveTerrain": None,
            "Altitude": alt,
            "AltitudeMode": QGC_ALTITUDE_MODE[frame],
            "autoContinue": True,
            "command": MAV_CMD_NAV_WAYPOINT,
            "doJumpId": n,
            "frame": MAV_FRAME[frame],
            # hold 0 s, default acceptance radius, pass through, yaw unchanged (NaN: null)
            "params": [0, 0, 0, None, float(lat[k]), float(lon[k]), alt],
            "type": "SimpleItem",
        })
    plan = {
        "fileType": "Plan",
        "version": 1,
        "groundStation": "QGroundControl",
        "mission": {
            "version": 2,
            "firmwareType": MAV_AUTOPILOT[firmware],
            "vehicleType": MAV_TYPE_FIXED_WING,
            "cruiseSpeed": float(result.scenario["vehicle"]["speed"]) * m,
            "hoverSpeed": QGC_HOVER_SPEED_M_S,
            "globalPlanAltitudeMode": QGC_ALTITUDE_MODE[frame],
            "plannedHomePosition": [float(lat[0]), float(lon[0]), float(traj["z"][0]) * m],
            "items": items,
        },
        "geoFence": {"version": 2, "circles": [], "polygons": []},
        "rallyPoints": {"version": 2, "points": []},
    }
    return json.dumps(plan, indent=2, allow_nan=False) + "\n"


# -- dispatch -----------------------------------------------------------------------------

FORMATS = {"csv": to_csv, "geojson": to_geojson, "kml": to_kml, "plan": to_plan}
FORMAT_NAMES = tuple(FORMATS)
SUFFIXES = {".csv": "csv", ".geojson": "geojson", ".json": "geojson", ".kml": "kml",
            ".plan": "plan"}


def format_options(fmt: str) -> tuple[str, ...]:
    """The keyword options ``fmt`` takes."""
    return tuple(inspect.signature(FORMATS[fmt]).parameters)[1:]


def export(result, fmt: str, path, **options) -> str:
    """Write ``result`` to ``path`` in format ``fmt`` (one of :data:`FORMAT_NAMES`).

    ``options`` are those of the format's writer (:func:`to_csv`, :func:`to_geojson`,
    :func:`to_kml`, :func:`to_plan`); an option the format does not take is refused. The file
    is written atomically, and only once everything is checked: on :class:`ExportError`
    nothing is written. Returns a one-line summary.
    """
    if fmt not in FORMATS:
        raise ExportError(f"format {fmt!r}: unknown; choose one of: {', '.join(FORMAT_NAMES)}")
    takes = format_options(fmt)
    extra = sorted(set(options) - set(takes))
    if extra:
        raise ExportError(f"{fmt} takes no option {', '.join(extra)} (its options: "
                          f"{', '.join(takes) or 'none'})")
    if (parent := missing_directory(path)) is not None:
        raise ExportError(f"{path}: directory {parent} does not exist")
    text = FORMATS[fmt](result, **options)
    write_text_atomic(path, text)
    summary = f"wrote {path} ({fmt}, {len(result.trajectory['t'])} samples"
    if fmt == "plan":
        summary += f", {len(json.loads(text)['mission']['items'])} waypoints"
    return summary + ")"


@click.command("export")
@click.argument("result_file", type=click.Path(dir_okay=False))
@click.option("-o", "--output", required=True, type=click.Path(dir_okay=False),
              help="File to write.")
@click.option("--format", "fmt", default=None,
              help=f"One of: {', '.join(FORMAT_NAMES)} (default: from -o's suffix).")
@click.option("--tolerance", type=float, default=None,
              help="plan: cross-track tolerance of the waypoints, scenario units "
                   "(default 10 m).")
@click.option("--clearance", type=float, default=None,
              help="geojson, kml, plan: height above the terrain, scenario units "
                   "(default 30 m).")
@click.option("--frame", default=None,
              help="plan: amsl (default; MAV_FRAME_GLOBAL) or terrain "
                   "(MAV_FRAME_GLOBAL_TERRAIN_ALT, ArduPilot only).")
@click.option("--firmware", default=None,
              help="plan: px4 (default) or ardupilot (the default with --frame terrain).")
@click.option("--start-time", default=None,
              help=f"geojson, kml: ISO 8601 time of t = 0 (default {DEFAULT_START_TIME}).")
@click.option("-q", "--quiet", is_flag=True, help="Print nothing on success.")
def export_command(result_file, output, fmt, tolerance, clearance, frame, firmware,
                   start_time, quiet):
    """Export RESULT_FILE (a result JSON) to OUTPUT as csv, geojson, kml or plan.

    The format comes from --format or from OUTPUT's suffix (.csv, .geojson/.json, .kml,
    .plan). geojson, kml and plan need a georeferenced result (solved on a DEM with a CRS).
    Lengths are in the scenario's units. Refused (exit status 2, nothing written) when the
    result or an option cannot give the format.
    """
    from tfopt.cli import _fail  # exits 2: bad input

    if fmt is None:
        fmt = SUFFIXES.get(Path(output).suffix.lower())
        if fmt is None:
            _fail(f"-o {output}: cannot tell the format from the suffix; give --format, one "
                  f"of: {', '.join(FORMAT_NAMES)}")
    if fmt not in FORMATS:
        _fail(f"--format {fmt!r}: unknown; choose one of: {', '.join(FORMAT_NAMES)}")
    from tfopt.cli import read_result

    result = read_result(result_file)
    given = {"tolerance": tolerance, "clearance": clearance, "frame": frame,
             "firmware": firmware, "start_time": start_time}
    options = {k: v for k, v in given.items() if v is not None}
    extra = sorted(set(options) - set(format_options(fmt)))
    if extra:
        flags = ", ".join("--" + k.replace("_", "-") for k in extra)
        _fail(f"{flags}: not used by --format {fmt}")
    try:
        summary = export(result, fmt, output, **options)
    except ExportError as err:
        _fail(f"{result_file}: {err}")
    if not result.success:
        click.echo(f"note: {result_file} did not converge (success false); exported its "
                   "trajectory anyway", err=True)
    if not quiet:
        click.echo(summary)
