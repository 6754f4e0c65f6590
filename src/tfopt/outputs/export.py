"""Mission and GIS files of a result: CSV, GeoJSON, KML, QGroundControl ``.plan``, WPL 110.

``export(result, fmt, path, **options)`` writes one file atomically, or raises
:class:`ExportError` (and writes nothing) when the result or an option cannot give that
format, or when the file would not be safe to fly.

Every format carries the 3-D path: the vertical profile (:mod:`tfopt.flight.profile`) along
the result's flown ground track, at ``clearance`` above the ground, never below
``min_clearance`` above the **raw** ground (:mod:`tfopt.scenario.ground`: the DEM file's unsmoothed
cells, bilinear, plus the analytic hills), within the vehicle's climb, dive and load-factor
limits when the scenario gives them (``[vehicle]``). Defaults: the scenario's
``vehicle.clearance`` and ``vehicle.min_clearance``, else 30 m and half the clearance.

Before a file is written, every straight leg between two consecutive points of it, with the
altitude linear along the leg as an autopilot flies it, is checked against the raw ground
with a rigorous lower bound (:meth:`tfopt.scenario.ground.Samples.min_clearance`); a leg below
``min_clearance`` is refused (exit 2 from the command line, nothing written).

* CSV, GeoJSON and KML hold every station of the profile: every trajectory sample plus points
  between samples so that stations are at most half a raw DEM cell apart.
* ``.plan`` and ``.waypoints`` (QGC WPL 110) hold waypoints chosen among the stations by
  Douglas-Peucker in three dimensions (:mod:`tfopt.outputs.waypoints`): every station within
  ``tolerance`` of the legs across the track and within ``vertical_tolerance`` of the legs'
  altitude; stations are added where a leg would not keep ``min_clearance``.

Coordinates: CSV is in the scenario's frame and units (``x`` north, ``y`` east), plus
``lat``/``lon`` when the result is georeferenced; the other formats need a georeferenced
result. Heights in the geographic formats are in metres above the DEM's vertical datum (taken
as mean sea level; SRTM's is the EGM96 geoid), not converted to the WGS 84 ellipsoid that RFC
7946 names for GeoJSON heights (the geoid lies up to ~100 m from it). Positions of stations
between two trajectory samples are interpolated linearly between them (samples are metres to
tens of metres apart).
"""

from __future__ import annotations

import csv
import inspect
import io
import json
import math
from dataclasses import dataclass
from datetime import UTC, datetime, timedelta
from xml.sax.saxutils import escape

import numpy as np

from tfopt.io import missing_directory, write_text_atomic
from tfopt.result import TRAJECTORY_KEYS, json_float

M_PER_FT = 0.3048
DEFAULT_TOLERANCE_M = 10.0
DEFAULT_VERTICAL_TOLERANCE_M = 10.0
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


def _length(value, name: str, default: float | None, result,
            minimum_inclusive: bool) -> float | None:
    """A length option in scenario units (None: ``default``, scenario units), checked."""
    if value is None:
        return default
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


def _vertical_datum(result) -> str:
    """The heights' datum as the DEM file states it, or what tfopt assumes."""
    t = result.scenario.get("terrain", {})
    if not t.get("dem"):
        return "the scenario's analytic terrain (no datum)"
    from tfopt.scenario import dem

    grid = dem.load(t["dem"], t.get("smoothing", 0.0), t.get("crs"), result.scenario["units"])
    return grid.vertical_datum or "not stated by the DEM file (taken as mean sea level)"


def _scenario(result, fmt: str):
    """The result's scenario, validated once (the formats read its units, vehicle and
    terrain); ExportError when it is not valid or its DEM is gone."""
    from tfopt.scenario import ScenarioError, scenario_from_dict

    if not isinstance(result.scenario, dict):
        raise ExportError(f"cannot export {fmt}: the result has no scenario")
    try:
        return scenario_from_dict(result.scenario, "the result's scenario")
    except ScenarioError as err:
        raise ExportError(f"cannot export {fmt}: the clearance cannot be checked without "
                          f"the scenario's terrain: {err}") from None


# -- the checked 3-D path -----------------------------------------------------------------

@dataclass(frozen=True, eq=False)
class Mission:
    """The stations every format writes, in scenario units: the profile along the track.

    ``columns`` holds the trajectory's own columns interpolated at the stations (``t, x, y,
    z`` (the planner's terrain), ``heading_deg``, ...; ``lat``/``lon`` when georeferenced),
    ``altitude`` the profile, ``ground`` the raw ground under each station.
    """

    columns: dict[str, np.ndarray]
    sample: np.ndarray  # the trajectory sample at each station, -1 between samples
    altitude: np.ndarray
    ground: np.ndarray
    clearance: float
    min_clearance: float
    ground_model: object

    @property
    def source(self) -> str:
        """What the clearance is checked against
        (see :attr:`tfopt.scenario.ground.RawGround.source`)."""
        return self.ground_model.source

    @property
    def agl(self) -> np.ndarray:
        return self.altitude - self.ground

    def check(self, idx, what: str) -> float:
        """Every leg between consecutive stations ``idx`` keeps the minimum clearance."""
        from tfopt.outputs.waypoints import UnsafeLegError, check_legs

        try:
            return check_legs(self.ground_model, self.columns["x"], self.columns["y"],
                              self.altitude, idx, self.min_clearance, what)
        except UnsafeLegError as err:
            raise ExportError(f"unsafe, not written: {err}") from None


def _limits(result, sc, fmt, clearance, min_clearance):
    """The vertical limits: the options (checked) over the scenario's vehicle and the one set
    of defaults (:func:`tfopt.flight.profile.limits_for`)."""
    from tfopt.flight.profile import ProfileError, limits_for

    clearance = _length(clearance, "clearance", None, result, True)
    min_clearance = _length(min_clearance, "min_clearance", None, result, True)
    try:
        return limits_for(sc.vehicle, sc.units, clearance, min_clearance)
    except ProfileError as err:
        raise ExportError(f"cannot export {fmt}: {err}") from None


def mission(result, fmt: str, clearance=None, min_clearance=None) -> Mission:
    """The result's checked 3-D path for format ``fmt`` (see the module docstring)."""
    from tfopt.flight.profile import ProfileError, interpolate, vertical_profile
    from tfopt.scenario.ground import GroundError, raw_ground

    traj = _trajectory(result, fmt)
    sc = _scenario(result, fmt)
    limits = _limits(result, sc, fmt, clearance, min_clearance)
    try:
        ground = raw_ground(sc)
    except OSError as err:
        raise ExportError(f"cannot export {fmt}: the clearance cannot be checked without "
                          f"the scenario's terrain: {err}") from None
    try:
        profile = vertical_profile(ground, traj["t"], traj["x"], traj["y"], sc.vehicle.speed,
                                   limits)
    except (ProfileError, GroundError) as err:
        raise ExportError(f"cannot export {fmt}: {err}") from None
    index, where = profile.index, profile.where
    columns = {}
    for key, col in traj.items():
        if key in ("heading_deg", "heading_true_deg"):
            col = np.degrees(np.unwrap(np.radians(col)))
        columns[key] = interpolate(col, where)
        if key == "plan":  # a station between two samples belongs to the earlier one
            columns[key] = col[where[0]]
    columns["t"], columns["x"], columns["y"] = profile.t, profile.x, profile.y
    for key in ("heading_deg", "heading_true_deg"):
        if key in columns:
            columns[key] = np.mod(columns[key] + 180.0, 360.0) - 180.0
    sample = np.full(len(profile.t), -1)
    sample[index] = np.arange(len(index))  # a repeated sample keeps its last index
    return Mission(columns, sample, profile.altitude, profile.ground, limits.clearance,
                   limits.min_clearance, ground)


def _checked(result, fmt, clearance, min_clearance) -> tuple[Mission, float]:
    path = mission(result, fmt, clearance, min_clearance)
    bound = path.check(np.arange(len(path.altitude)), fmt)
    return path, bound


# -- CSV ----------------------------------------------------------------------------------

def to_csv(result, clearance=None, min_clearance=None) -> str:
    """One row per station; column names carry their units.

    ``t_s, x_U, y_U, [lat_deg, lon_deg,] altitude_U, ground_U, agl_U, terrain_height_U,
    heading_deg, [heading_true_deg,] hamiltonian, running_cost[, plan], sample`` with U the
    scenario's units (``heading_deg`` from the frame's grid north, ``heading_true_deg`` from
    true north where georeferenced):
    ``altitude`` the profile, ``ground`` the raw ground, ``terrain_height`` the planner's
    (smoothed) terrain, ``running_cost`` J accumulated from the start, ``plan`` the in-flight
    plan, ``sample`` the trajectory sample the row is (empty between samples).
    """
    path, _ = _checked(result, "csv", clearance, min_clearance)
    c = path.columns
    u = _units(result)
    cols = [("t_s", c["t"]), (f"x_{u}", c["x"]), (f"y_{u}", c["y"])]
    if "lat" in c and "lon" in c:
        cols += [("lat_deg", c["lat"]), ("lon_deg", c["lon"])]
    cols += [(f"altitude_{u}", path.altitude), (f"ground_{u}", path.ground),
             (f"agl_{u}", path.agl), (f"terrain_height_{u}", c["z"]),
             ("heading_deg", c["heading_deg"]),
             *([("heading_true_deg", c["heading_true_deg"])] if "heading_true_deg" in c
               else []),
             ("hamiltonian", c["hamiltonian"]),
             ("running_cost", c["running_cost"])]
    ints = {"sample"}
    if "plan" in c:
        cols.append(("plan", c["plan"]))
        ints.add("plan")
    cols.append(("sample", np.where(path.sample >= 0, path.sample, np.nan)))
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow([name for name, _ in cols])
    as_int = [name in ints for name, _ in cols]
    for row in zip(*(v for _, v in cols)):
        w.writerow(["" if not math.isfinite(v) else (str(int(v)) if i else repr(float(v)))
                    for v, i in zip(row, as_int)])
    return buf.getvalue()


# -- GeoJSON ------------------------------------------------------------------------------

def to_geojson(result, clearance=None, min_clearance=None,
               start_time: str = DEFAULT_START_TIME) -> str:
    """A GeoJSON Feature: the profile as a LineString of ``[lon, lat, altitude_m]``.

    ``properties`` hold ``times`` (s from the start), ``coordTimes`` (ISO 8601 from
    ``start_time``), the raw ground and clearance at each point, name, cost, final_time,
    success and the clearances.
    """
    _start_time(start_time)  # options first, before any work
    path, bound = _checked(result, "geojson", clearance, min_clearance)
    lat, lon = _lat_lon(path.columns, "geojson")
    m = _m_per_unit(result)
    h = path.altitude * m
    t = path.columns["t"]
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
            "clearance_m": path.clearance * m,
            "min_clearance_m": path.min_clearance * m,
            "checked_min_clearance_m": bound * m,
            "height": f"altitude above the DEM's vertical datum in m (not converted to the WGS "
                      f"84 ellipsoid); every leg checked against {path.source}",
            "vertical_datum": _vertical_datum(result),
            "times": [float(s) for s in t],
            "coordTimes": _iso_times(t, start_time),
            "ground_m": [float(v) for v in path.ground * m],
            "agl_m": [float(v) for v in path.agl * m],
        },
    }
    return json.dumps(feature, allow_nan=False) + "\n"


# -- KML ----------------------------------------------------------------------------------

def to_kml(result, clearance=None, min_clearance=None,
           start_time: str = DEFAULT_START_TIME) -> str:
    """A KML document with one Placemark holding a ``gx:Track``: one ``<when>`` and one
    ``<gx:coord>`` (lon lat altitude in m, ``altitudeMode`` absolute) per station."""
    _start_time(start_time)  # options first, before any work
    path, bound = _checked(result, "kml", clearance, min_clearance)
    lat, lon = _lat_lon(path.columns, "kml")
    m = _m_per_unit(result)
    h = path.altitude * m
    whens = _iso_times(path.columns["t"], start_time)
    name = escape(_name(result))
    desc = escape(f"J = {result.cost:.6g}, final time = {result.final_time:.6g} s, "
                  f"{path.clearance * m:g} m above the ground, never less than "
                  f"{path.min_clearance * m:g} m (checked: {bound * m:.2f} m) above "
                  f"{path.source}; heights above {_vertical_datum(result)}"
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


# -- waypoint missions: QGroundControl .plan and QGC WPL 110 ------------------------------

@dataclass(frozen=True)
class Waypoints:
    """Checked waypoints: station indices, positions, altitudes in m for the frame."""

    lat: np.ndarray
    lon: np.ndarray
    altitude_m: np.ndarray
    home: tuple[float, float, float]
    checked_min_clearance_m: float


def _frame_and_firmware(frame, firmware) -> str:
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
    return firmware


def waypoints(result, fmt, tolerance=None, vertical_tolerance=None, clearance=None,
              min_clearance=None, frame: str = "amsl") -> Waypoints:
    """Waypoints chosen in 3-D among the stations, every leg checked (module docstring).

    With ``frame = "terrain"`` the altitudes are each waypoint's height above the raw
    ground; the autopilot then follows its own terrain data (ArduPilot: about 100 m SRTM),
    which is not the DEM checked here.
    """
    from tfopt.outputs.waypoints import UnsafeLegError, select

    m = _m_per_unit(result)
    tolerance = _length(tolerance, "tolerance", DEFAULT_TOLERANCE_M / m, result, False)
    vertical_tolerance = _length(vertical_tolerance, "vertical_tolerance",
                                 DEFAULT_VERTICAL_TOLERANCE_M / m, result, False)
    path = mission(result, fmt, clearance, min_clearance)
    lat, lon = _lat_lon(path.columns, fmt)
    x, y = path.columns["x"], path.columns["y"]
    try:
        idx, _ = select(path.ground_model, x, y, path.altitude, tolerance, vertical_tolerance,
                        path.min_clearance)
    except UnsafeLegError as err:
        raise ExportError(f"unsafe, not written: {err}") from None
    bound = path.check(idx, fmt)  # the last check, on exactly what is written
    if frame == "terrain":
        agl = path.agl[idx]
        if agl.min() < path.min_clearance:
            raise ExportError(f"unsafe, not written: a waypoint lies {agl.min():.3f} above "
                              f"{path.source}, below the {path.min_clearance:g} minimum")
        alt = agl * m
    else:
        alt = path.altitude[idx] * m
    home = (float(lat[0]), float(lon[0]), float(path.ground[0]) * m)
    return Waypoints(lat[idx], lon[idx], alt, home, bound * m)


def to_plan(result, tolerance=None, vertical_tolerance=None, clearance=None,
            min_clearance=None, frame: str = "amsl", firmware: str | None = None) -> str:
    """A QGroundControl plan of MAV_CMD_NAV_WAYPOINT items (see :func:`waypoints`).

    ``frame``: ``"amsl"`` (MAV_FRAME_GLOBAL, the profile's altitude in m) or ``"terrain"``
    (MAV_FRAME_GLOBAL_TERRAIN_ALT, height above the ground in m, ArduPilot only).
    ``firmware``: ``"px4"`` (default with amsl) or ``"ardupilot"`` (default with terrain).
    ``plannedHomePosition`` is the start on the raw ground (m); the mission starts in flight
    there: add take-off and landing in QGroundControl.
    """
    firmware = _frame_and_firmware(frame, firmware)
    wp = waypoints(result, "plan", tolerance, vertical_tolerance, clearance, min_clearance,
                   frame)
    items = []
    for n, (lat, lon, alt) in enumerate(zip(wp.lat, wp.lon, wp.altitude_m), start=1):
        alt = float(alt)
        items.append({
            "AMSLAltAboveTerrain": None,
            "Altitude": alt,
            "AltitudeMode": QGC_ALTITUDE_MODE[frame],
            "autoContinue": True,
            "command": MAV_CMD_NAV_WAYPOINT,
            "doJumpId": n,
            "frame": MAV_FRAME[frame],
            # hold 0 s, default acceptance radius, pass through, yaw unchanged (NaN: null)
            "params": [0, 0, 0, None, float(lat), float(lon), alt],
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
            "cruiseSpeed": float(result.scenario["vehicle"]["speed"]) * _m_per_unit(result),
            "hoverSpeed": QGC_HOVER_SPEED_M_S,
            "globalPlanAltitudeMode": QGC_ALTITUDE_MODE[frame],
            "plannedHomePosition": list(wp.home),
            "items": items,
        },
        "geoFence": {"version": 2, "circles": [], "polygons": []},
        "rallyPoints": {"version": 2, "points": []},
    }
    return json.dumps(plan, indent=2, allow_nan=False) + "\n"


def to_waypoints(result, tolerance=None, vertical_tolerance=None, clearance=None,
                 min_clearance=None, frame: str = "amsl") -> str:
    """The same mission as :func:`to_plan` as a QGC WPL 110 text file (Mission Planner,
    MAVProxy, pymavlink's ``mavwp``): line 0 the home position (the start on the raw ground,
    frame 0), then one MAV_CMD_NAV_WAYPOINT per waypoint; tab-separated ``INDEX CURRENT FRAME
    COMMAND P1 P2 P3 P4 LAT LON ALT AUTOCONTINUE``."""
    if frame not in MAV_FRAME:
        raise ExportError(f"frame {frame!r}: unknown; choose one of: {', '.join(MAV_FRAME)}")
    wp = waypoints(result, "waypoints", tolerance, vertical_tolerance, clearance,
                   min_clearance, frame)

    def line(index, current, frame_code, lat, lon, alt):
        fields = [index, current, frame_code, MAV_CMD_NAV_WAYPOINT, 0, 0, 0, 0,
                  f"{lat:.8f}", f"{lon:.8f}", f"{alt:.3f}", 1]
        return "\t".join(str(f) for f in fields)

    lines = ["QGC WPL 110", line(0, 1, MAV_FRAME["amsl"], *wp.home)]
    lines += [line(n, 0, MAV_FRAME[frame], lat, lon, alt)
              for n, (lat, lon, alt) in enumerate(zip(wp.lat, wp.lon, wp.altitude_m), 1)]
    return "\n".join(lines) + "\n"


# -- dispatch -----------------------------------------------------------------------------

FORMATS = {"csv": to_csv, "geojson": to_geojson, "kml": to_kml, "plan": to_plan,
           "waypoints": to_waypoints}
FORMAT_NAMES = tuple(FORMATS)
SUFFIXES = {".csv": "csv", ".geojson": "geojson", ".json": "geojson", ".kml": "kml",
            ".plan": "plan", ".waypoints": "waypoints"}


def format_options(fmt: str) -> tuple[str, ...]:
    """The keyword options ``fmt`` takes."""
    return tuple(inspect.signature(FORMATS[fmt]).parameters)[1:]


def export(result, fmt: str, path, **options) -> str:
    """Write ``result`` to ``path`` in format ``fmt`` (one of :data:`FORMAT_NAMES`).

    ``options`` are those of the format's writer (:func:`to_csv`, :func:`to_geojson`,
    :func:`to_kml`, :func:`to_plan`, :func:`to_waypoints`); an option the format does not
    take is refused. The file is written atomically, and only once everything is checked: on
    :class:`ExportError` nothing is written. Returns a one-line summary.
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
    if fmt == "plan":
        count = f"{len(json.loads(text)['mission']['items'])} waypoints"
    elif fmt == "waypoints":
        count = f"{len(text.splitlines()) - 2} waypoints after home"
    elif fmt == "csv":
        count = f"{len(text.splitlines()) - 1} stations"
    elif fmt == "geojson":
        count = f"{len(json.loads(text)['geometry']['coordinates'])} stations"
    else:
        count = f"{text.count('<gx:coord>')} stations"
    return f"wrote {path} ({fmt}, {count}; every leg checked against the raw ground)"
