"""Fly a plan closed-loop in JSBSim: the aircraft, its envelope and the control loop.

JSBSim (LGPL-2.1, used as a library through its Python module) integrates the aircraft at
``dt_s``; the loop here reads its state and writes the controls (the inner loops) and the
terrain height under the aircraft every step, and runs the guidance of
:mod:`tfopt.flight.guidance` and sets the wind at :data:`GUIDANCE_HZ`.

Frames: the plan's ``x`` north, ``y`` east (metres) are mapped to JSBSim's geodetic latitude
and longitude by a local flat-earth mapping about a reference point, exact both ways:
``lat = lat0 + x / M(lat0)``, ``lon = lon0 + y / (N(lat) cos lat)`` with M, N the WGS 84
meridian and normal radii, so north distances are true to about 1e-5 and east distances are
true at every latitude. The reference is the plan's first point when the plan is
georeferenced (``latlon`` given), else the fixed point :data:`REFERENCE_LATLON` (on the
equator, where this mapping is least distorted); reported ``lat``/``lon`` are then the plan's
own ``latlon`` of the flown x, y. Altitudes are above the DEM datum, taken as JSBSim's sea
level.

JSBSim's initial conditions take a wind with the opposite sign from its dynamics
(``FGInitialCondition::GetWindNEDFpsIC`` is the airspeed less the ground velocity, which
``FGFDMExec::Initialize`` hands to ``FGWinds`` as the air's velocity), so a trim in wind
starts at the wrong airspeed. The aircraft is trimmed in still air instead, then restarted
with its ground velocity set to the trimmed air velocity plus the wind and the initial
condition's wind set to the wind (a setter that keeps the ground velocity): the dynamics
then see the trimmed airspeed, attitude and controls in the wind.
"""

from __future__ import annotations

import atexit
import bisect
import json
import math
import re
import shutil
import tempfile
import xml.etree.ElementTree as ET
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path as FilePath

import numpy as np

from tfopt.flight import guidance as gd
from tfopt.flight import kinematics
from tfopt.flight.kinematics import M_PER_FT as FT_M
from tfopt.flight.profile import DEFAULT_MIN_CLEARANCE_FRACTION
from tfopt.io import save_png, write_text_atomic
from tfopt.result import json_safe

KT_M_S = 1852.0 / 3600.0
WGS84_A_M = 6378137.0
WGS84_E2 = 6.69437999014e-3
REFERENCE_LATLON = (0.0, 0.0)  # where a plan without lat/lon is flown
# Actuator backlash (JSBSim hysteresis_width) in command units, (elevator, aileron): the
# c172x's elevator actuator has 0.05 rad over a 23 deg-per-unit scale (nose-up side, where
# it trims), each aileron 0.005 rad over 15 and 20 deg per unit (their mean taken).
BACKLASH = {"c172x": (0.05 / math.radians(23.0), 0.005 / math.radians(17.5))}

# --- guidance and control settings (tuned on the c172x; see tests/test_flight.py) ---
DEFAULT_MAX_BANK_DEG = 30.0  # a gentle limit for a light aircraft; the plan may lower it
L1_PERIOD_S = 18.0  # L1 = damping * period * V / pi, ArduPilot's parametrisation
L1_DAMPING = 0.75  # ArduPilot's NAVL1_DAMPING default
GUIDANCE_HZ = 30.0  # L1 and profile look-ups; the inner loops run every JSBSim step
NEAREST_WINDOW = 3.0  # the nearest point is sought this many guidance steps' flight around
ROLL_KP = 2.0  # aileron per rad of bank error
ROLL_KI = 0.1  # aileron per rad s
ROLL_KD = 0.3  # aileron per rad/s of roll rate (damping)
PITCH_KP = 2.0  # elevator per rad of pitch-attitude error
PITCH_KQ = 0.6  # elevator per rad/s of pitch rate (damping)
GAMMA_KP = 1.0  # pitch per rad of flight-path error
GAMMA_KI = 0.5  # pitch per rad s of flight-path error (the alpha of turns and climbs)
GAMMA_I_MAX = 0.5  # rad s: bounds that integral's pitch to GAMMA_KI * this
TURN_ELEVATOR = 0.25  # elevator per unit of (1/cos(bank) - 1): the lift a bank takes
ALTITUDE_TAU_S = 3.0  # altitude error closed in this time
PROFILE_LEAD_S = 0.5  # the profile's slope looked ahead by the flight-path response lag
SLOPE_HALF_WINDOW_S = 1.5  # the profile's slope is a central difference over +-V * this
MAX_DESCENT_DEG = 8.0  # steepest descent commanded
THROTTLE_KP = 0.06  # throttle per m/s of airspeed error
THROTTLE_KI = 0.01  # throttle per m of integrated airspeed error
THROTTLE_PER_CLIMB = 2.5  # throttle per rad of commanded climb (trim throttle vs gamma)
YAW_KR = 4.0  # rudder per rad/s of yaw rate beyond the coordinated turn's (yaw damper)
# --- plan checks ---
MIN_SPEED_OVER_STALL = 1.3  # the usual margin above the 1-g stall speed
CLIMB_WINDOW_S = 10.0  # a plan's sustained climb: its steepest climb over this long
CLIMB_FLAG_FRACTION = 0.8  # above this fraction of the aircraft's best climb: flagged
CLEARANCE_STEP_S = 0.25  # the plan's own clearance is checked this often
TIME_LIMIT_FACTOR = 1.5  # give up after this many times the plan's duration (+ a minute)
AIRSPEED_FLAG_M_S = 5.0  # flag an airspeed this far from the planned one


class FlightError(ValueError):
    """A plan that cannot be flown (bad arrays, outside the aircraft's envelope)."""


@dataclass(frozen=True)
class Envelope:
    """What an aircraft model can fly, in equivalent airspeed (KEAS).

    ``climb_deg[i][j]`` is the steepest steady climb (deg) at ``climb_altitudes_ft[i]`` and
    ``climb_keas[j]``; bilinear in between, held at the table's edges.
    """

    stall_keas: float
    max_keas: float
    climb_altitudes_ft: tuple[float, ...]
    climb_keas: tuple[float, ...]
    climb_deg: tuple[tuple[float, ...], ...]

    @property
    def min_keas(self) -> float:
        return MIN_SPEED_OVER_STALL * self.stall_keas

    def max_climb_rad(self, keas: float, altitude_ft: float) -> float:
        """The steepest steady climb (rad) at an equivalent airspeed and altitude."""
        return math.radians(_bilinear(self.climb_altitudes_ft, self.climb_keas,
                                      self.climb_deg, altitude_ft, keas))


def _bilinear(xs, ys, table, x, y) -> float:
    """``table[i][j]`` at (xs[i], ys[j]) interpolated to (x, y), held at the edges (plain
    Python: this runs in the simulation loop)."""
    def locate(grid, v):
        if v <= grid[0]:
            return 0, 0.0
        if v >= grid[-1]:
            return len(grid) - 2, 1.0
        k = bisect.bisect_right(grid, v) - 1
        return k, (v - grid[k]) / (grid[k + 1] - grid[k])

    i, u = locate(xs, x)
    j, w = locate(ys, y)
    lo = table[i][j] + w * (table[i][j + 1] - table[i][j])
    hi = table[i + 1][j] + w * (table[i + 1][j + 1] - table[i + 1][j])
    return lo + u * (hi - lo)


# Measured with JSBSim 1.3.3's c172x (2480 lb as loaded): ``stall_keas`` is the slowest
# level trim (do_trim FULL, power on: 40.6 KEAS at 1000 and 8000 ft, alpha 15.4 deg against
# the model's 16 deg alpha limit); ``climb_deg`` the steepest climb that trims with the
# throttle in range (bisection to 0.05 deg, a fresh FDM per trim). Above 105 KEAS a climb of
# even 2 deg is beyond full throttle at 5000 ft, so that is taken as its cruise limit.
ENVELOPES = {
    "c172x": Envelope(
        stall_keas=40.6, max_keas=105.0,
        climb_altitudes_ft=(1000.0, 5000.0, 9000.0),
        climb_keas=(55.0, 60.0, 70.0, 80.0, 90.0, 100.0, 105.0, 110.0),
        climb_deg=((6.75, 6.94, 7.08, 6.94, 6.42, 5.34, 4.59, 3.47),
                   (5.44, 5.67, 5.77, 5.62, 4.59, 3.42, 2.30, 1.41),
                   (4.22, 4.50, 4.59, 4.12, 3.05, 1.59, 0.80, 0.0))),
}


def density_ratio(altitude_m):
    """ISA troposphere density over its sea-level value, ``(1 - L h / T0)^(g / (R L) - 1)``
    (the standard atmosphere JSBSim also uses; valid below 11 km)."""
    return (1.0 - 0.0065 * np.asarray(altitude_m, dtype=float) / 288.15) ** 4.2558797


def equivalent_airspeed_kts(true_m_s, altitude_m):
    """EAS (kt) of a true airspeed (m/s) at an altitude: ``V sqrt(rho / rho0)``."""
    return np.asarray(true_m_s) * np.sqrt(density_ratio(altitude_m)) / KT_M_S


@dataclass
class FlightPlan:
    """A planned flight in SI units (metres, m/s, seconds), frame x north, y east.

    ``altitude`` is above the DEM datum (mean sea level); ``terrain(x, y)`` the raw DEM
    height (vectorised), against which AGL is judged; ``latlon(x, y) -> (lat, lon)`` or None
    (then the flight is placed at :data:`REFERENCE_LATLON`); ``wind(x, y) -> (north, east)``
    a steady wind (m/s, the air's velocity; vectorised) or None for still air. ``speed`` is
    the planned true airspeed. ``cost_rate(x, y, t)`` (vectorised) gives the flown cost
    ``J = integral of cost_rate dt``, compared with ``planned_cost``.
    """

    t: np.ndarray
    x_north: np.ndarray
    y_east: np.ndarray
    altitude: np.ndarray
    speed: float
    terrain: Callable
    latlon: Callable | None = None
    wind: Callable | None = None
    min_clearance_m: float = 0.0
    max_bank_deg: float | None = None
    cost_rate: Callable | None = None
    planned_cost: float = math.nan

    def __post_init__(self):
        arrays = {}
        for name in ("t", "x_north", "y_east", "altitude"):
            a = np.asarray(getattr(self, name), dtype=float)
            if a.ndim != 1 or a.size < 2:
                raise FlightError(f"plan.{name}: needs a 1-D array of at least 2 samples")
            if not np.all(np.isfinite(a)):
                raise FlightError(f"plan.{name}: has non-finite values")
            arrays[name] = a
            setattr(self, name, a)
        sizes = {a.size for a in arrays.values()}
        if len(sizes) != 1:
            raise FlightError("plan: t, x_north, y_east and altitude differ in length "
                              f"({', '.join(f'{k} {v.size}' for k, v in arrays.items())})")
        if np.any(np.diff(self.t) < 0.0) or self.t[-1] <= self.t[0]:
            raise FlightError("plan.t: must not decrease, and must span some time")
        if not (math.isfinite(self.speed) and self.speed > 0.0):
            raise FlightError(f"plan.speed: {self.speed} is not a positive airspeed")
        if not (math.isfinite(self.min_clearance_m) and self.min_clearance_m >= 0.0):
            raise FlightError(f"plan.min_clearance_m: {self.min_clearance_m} is not a "
                              "clearance (m, >= 0)")
        if self.max_bank_deg is not None and not 0.0 < self.max_bank_deg < 90.0:
            raise FlightError(f"plan.max_bank_deg: {self.max_bank_deg} is not in (0, 90)")

    def wind_at(self, x_m: float, y_m: float) -> tuple[float, float]:
        if self.wind is None:
            return 0.0, 0.0
        n, e = self.wind(np.array([x_m]), np.array([y_m]))
        return float(np.asarray(n).ravel()[0]), float(np.asarray(e).ravel()[0])

    def terrain_at(self, x_m: float, y_m: float) -> float:
        return float(np.asarray(self.terrain(np.array([x_m]), np.array([y_m]))).ravel()[0])

    @classmethod
    def from_result(cls, result, clearance_m: float = 30.0,
                    min_clearance_m: float | None = None) -> FlightPlan:
        """The plan of a :class:`tfopt.result.Result`, converted to SI.

        The altitude is the trajectory's ``altitude`` column if it has one (the vertical
        profile, in the scenario's units), else the planner's terrain under it plus
        ``clearance_m``. ``min_clearance_m`` (default: the scenario's ``min_clearance``, else
        half of ``clearance_m``) is the AGL below which the flight is flagged; the bank limit
        is the scenario's ``max_bank_deg`` if it has one. The terrain is the raw ground
        (:func:`tfopt.scenario.ground.raw_ground`: the raw DEM cells and the analytic
        hills), held at its values on the planning region's edge beyond it; the wind the
        scenario's field; the cost the scenario's running cost over the planner's terrain
        (threats counted from their appearance), in the result's cost units.
        """
        from tfopt.scenario import model, scenario_from_dict
        from tfopt.scenario.ground import raw_ground

        sc = scenario_from_dict(result.scenario)
        unit_m = FT_M if sc.units == "ft" else 1.0
        traj = result.trajectory
        if "t" not in traj or len(traj["t"]) < 2:
            raise FlightError("result: has no trajectory to fly (the solve failed?)")
        x, y = (np.asarray(traj[k], dtype=float) for k in ("x", "y"))
        fld = model.field_arrays(sc, known_at=math.inf)
        box = model.domain_box(sc)
        if "altitude" in traj:
            altitude = np.asarray(traj["altitude"], dtype=float) * unit_m
        else:
            altitude = _planner_terrain(fld, box, x, y) * unit_m + clearance_m
        grid = model.dem_grid(sc)
        latlon = None
        if grid is not None and grid.georeferenced:
            def latlon(xm, ym):
                return grid.latlon(np.asarray(xm) / unit_m, np.asarray(ym) / unit_m)
        if min_clearance_m is None:  # the scenario's, else the profile's default fraction
            given = sc.vehicle.min_clearance
            min_clearance_m = (DEFAULT_MIN_CLEARANCE_FRACTION * clearance_m if given is None
                               else given * unit_m)
        return cls(t=np.asarray(traj["t"], dtype=float), x_north=x * unit_m,
                   y_east=y * unit_m, altitude=altitude, speed=sc.vehicle.speed * unit_m,
                   terrain=_raw_terrain(raw_ground(sc), box, unit_m), latlon=latlon,
                   wind=_scenario_wind(fld, unit_m), min_clearance_m=min_clearance_m,
                   max_bank_deg=sc.vehicle.max_bank_deg,
                   cost_rate=_scenario_cost(sc, unit_m, box), planned_cost=float(result.cost))


def _in_box(box, x, y):
    """Points held inside ``box`` = ``[xmin, xmax, ymin, ymax]`` (contiguous float64)."""
    return (np.ascontiguousarray(np.clip(np.asarray(x, dtype=float).ravel(), box[0], box[1])),
            np.ascontiguousarray(np.clip(np.asarray(y, dtype=float).ravel(), box[2], box[3])))


def _planner_terrain(fld, box, x, y):
    """The planner's (smoothed) terrain at scenario-unit points."""
    from tfopt.core.fields import heights

    return heights(*_in_box(box, x, y), fld)


def _raw_terrain(ground, box, unit_m):
    def terrain(x, y):
        xs, ys = _in_box(box, np.asarray(x) / unit_m, np.asarray(y) / unit_m)
        return ground.height(xs, ys) * unit_m
    return terrain


def _scenario_wind(fld, unit_m):
    """The scenario's wind field (the one :func:`tfopt.scenario.model.wind_at` evaluates),
    vectorised."""
    from tfopt.core.fields import winds

    def wind(x, y):
        xs = np.ascontiguousarray(np.asarray(x, dtype=float).ravel() / unit_m)
        ys = np.ascontiguousarray(np.asarray(y, dtype=float).ravel() / unit_m)
        w = winds(xs, ys, fld) * unit_m
        return w[:, 0], w[:, 1]
    return wind


def _scenario_cost(sc, unit_m, box):
    """L = (1 - K) + K (terrain + penalty of the threats known at t), as tfopt plans it (the
    terrain held at its edge values outside the planning region, as :func:`_planner_terrain`)."""
    from tfopt.core.fields import heights, penalties
    from tfopt.scenario import model

    K = sc.cost.K
    known = sorted({0.0} | {th.appears_at for th in sc.threats})
    flds = [model.field_arrays(sc, known_at=a) for a in known]

    def cost_rate(x, y, t):
        xs = np.ascontiguousarray(np.asarray(x, dtype=float).ravel() / unit_m)
        ys = np.ascontiguousarray(np.asarray(y, dtype=float).ravel() / unit_m)
        ts = np.ascontiguousarray(np.asarray(t, dtype=float).ravel())
        g = heights(*_in_box(box, xs, ys), flds[0])
        which = np.searchsorted(known, ts, side="right") - 1
        p = np.zeros_like(ts)
        for k, fld in enumerate(flds):
            sel = which == k
            if np.any(sel):
                p[sel] = penalties(xs[sel], ys[sel], ts[sel], fld)
        return 1.0 - K + K * (g + p)
    return cost_rate


@dataclass
class Flight:
    """A flown plan: ``trajectory`` (arrays at the recording rate) and ``summary``.

    Trajectory keys: ``t`` (s), ``x``, ``y`` (m, the plan's frame), ``lat``, ``lon`` (deg,
    when the plan is georeferenced), ``altitude`` (m above the datum), ``agl`` (m above the
    plan's terrain), ``bank_deg``, ``airspeed`` (true, m/s), ``load_factor`` (g),
    ``cross_track`` (m, right of the path positive) and ``altitude_error`` (m, above the
    planned profile positive). The summary's statistics use every guidance step (the
    minimum AGL every JSBSim step), not just the recorded ones; ``flags`` lists the problems
    in plain words (empty: none found). ``plan`` holds what was planned: ``t, x, y,
    altitude`` and the ``terrain`` under it.

    Summary keys: ``outcome`` ("end", "crash" or "time limit"), ``trim`` ("full" or "none"),
    ``reference_latlon`` (where the plan's first point was placed), ``cross_track_rms_m``,
    ``cross_track_max_m``, ``altitude_error_rms_m``, ``altitude_error_max_m``, ``min_agl_m``
    and its time ``min_agl_t_s``, ``max_bank_deg``, ``max_load_factor``,
    ``min_load_factor``, ``airspeed_error_rms_m_s``, ``flown_time_s`` against
    ``planned_time_s``, ``flown_cost`` against ``planned_cost`` (NaN without a cost) and
    ``flags``.
    """

    trajectory: dict[str, np.ndarray]
    summary: dict = field(default_factory=dict)
    plan: dict[str, np.ndarray] = field(default_factory=dict)  # t, x, y, altitude, terrain

    def to_dict(self) -> dict:
        def arrays(d):
            return {k: json_safe(np.asarray(v, dtype=float).tolist()) for k, v in d.items()}
        return {"units": "m", "summary": json_safe(self.summary),
                "trajectory": arrays(self.trajectory),
                "plan": arrays(self.plan)}

    def to_json(self, path: str | FilePath | None = None) -> str:
        """The flight as JSON (NaN as null); written atomically to ``path`` if given."""
        text = json.dumps(self.to_dict(), indent=1, allow_nan=False)
        if path is not None:
            write_text_atomic(path, text + "\n")
        return text


    def plot(self, path: str | FilePath | None = None, dpi: int = 130):
        """Ground track, altitude and tracking errors, planned against flown; saved
        atomically to ``path`` (PNG) if given. Returns the matplotlib figure."""
        import matplotlib.pyplot as plt

        tr, pl = self.trajectory, self.plan
        fig, (ax_map, ax_alt, ax_err) = plt.subplots(
            3, 1, figsize=(8, 10), gridspec_kw={"height_ratios": [3, 1.2, 1.2]})
        x0, y0 = pl["x"][0], pl["y"][0]
        ax_map.plot(pl["y"] - y0, pl["x"] - x0, "k--", lw=1, label="plan")
        ax_map.plot(tr["y"] - y0, tr["x"] - x0, "C0", lw=1.5, label="flown")
        ax_map.set_aspect("equal", adjustable="datalim")
        ax_map.set_xlabel(f"y - {y0:.0f}, east (m)")
        ax_map.set_ylabel(f"x - {x0:.0f}, north (m)")
        ax_map.legend(fontsize=7)
        ax_alt.fill_between(tr["t"], tr["altitude"] - tr["agl"], color="0.8", label="terrain")
        ax_alt.plot(pl["t"], pl["altitude"], "k--", lw=1, label="plan")
        ax_alt.plot(tr["t"], tr["altitude"], "C0", lw=1.5, label="flown")
        low = np.nanmin(tr["altitude"] - tr["agl"])
        ax_alt.set_ylim(bottom=low - 0.1 * (np.nanmax(tr["altitude"]) - low + 1.0))
        ax_alt.set_ylabel("altitude (m)")
        ax_alt.legend(fontsize=7)
        ax_err.plot(tr["t"], tr["cross_track"], "C1", label="cross-track (m)")
        ax_err.plot(tr["t"], tr["altitude_error"], "C2", label="altitude error (m)")
        ax_err.set_xlabel("time (s)")
        ax_err.legend(fontsize=7)
        s = self.summary
        ax_map.set_title(f"flown {s['flown_time_s']:.0f} s of {s['planned_time_s']:.0f} s "
                         f"({s['outcome']}); min AGL {s['min_agl_m']:.0f} m; "
                         f"{len(s['flags'])} flags", fontsize=9)
        for ax in (ax_map, ax_alt, ax_err):
            ax.grid(alpha=0.3)
            ax.tick_params(labelsize=7)
        fig.tight_layout()
        if path is not None:
            save_png(fig, path, dpi)
        return fig


# ---------------------------------------------------------------------------------------
# Plan checks


def check_plan(plan: FlightPlan, envelope: Envelope, aircraft: str = "the aircraft"):
    """``(problems, flags)``: what makes ``plan`` unflyable for ``envelope`` (airspeed out of
    its range, a sustained climb beyond it), and what only degrades it (a climb near the
    limit, turns beyond the bank limit, the plan itself below the minimum clearance)."""
    problems, flags = [], []
    eas = equivalent_airspeed_kts(plan.speed, plan.altitude)
    if eas.min() < envelope.min_keas:
        k = int(np.argmin(eas))
        problems.append(
            f"planned airspeed {plan.speed:.1f} m/s is {eas[k]:.0f} KEAS at "
            f"{plan.altitude[k]:.0f} m, below the {aircraft}'s minimum of "
            f"{envelope.min_keas:.0f} KEAS ({MIN_SPEED_OVER_STALL} x its "
            f"{envelope.stall_keas:g} KEAS stall)")
    if eas.max() > envelope.max_keas:
        k = int(np.argmax(eas))
        problems.append(
            f"planned airspeed {plan.speed:.1f} m/s is {eas[k]:.0f} KEAS at "
            f"{plan.altitude[k]:.0f} m, above the {aircraft}'s cruise limit of "
            f"{envelope.max_keas:g} KEAS")
    grid = _uniform_in_time(plan)
    climb = _climb_check(plan, envelope, grid)
    if climb is not None:
        ratio, t0, rate, able = climb
        text = (f"the plan climbs {rate:.1f} m/s over {CLIMB_WINDOW_S:g} s from "
                f"t = {t0:.0f} s; the {aircraft} climbs at most {able:.1f} m/s there")
        if ratio > 1.0:
            problems.append(text)
        elif ratio > CLIMB_FLAG_FRACTION:
            flags.append(text + " (near its limit: expect the airspeed to sag)")
    tt, xx, yy, hh = _uniform_in_time(plan, CLEARANCE_STEP_S)
    clearance = hh - np.asarray(plan.terrain(xx, yy), dtype=float)
    if clearance.min() < plan.min_clearance_m:
        k = int(np.argmin(clearance))
        flags.append(f"the plan itself is {clearance[k]:.0f} m above the terrain at "
                     f"t = {tt[k]:.0f} s, below the minimum clearance "
                     f"{plan.min_clearance_m:g} m")
    tt = grid[0]
    bank = _planned_bank_deg(plan, grid)
    limit = plan.max_bank_deg or DEFAULT_MAX_BANK_DEG
    if bank.size and np.abs(bank).max() > limit:
        k = int(np.argmax(np.abs(bank)))
        flags.append(f"the plan turns with up to {abs(bank[k]):.0f} deg of bank (at "
                     f"t = {tt[k]:.0f} s), beyond the {limit:g} deg limit: expect it to be "
                     f"cut wide")
    return problems, flags


def _uniform_in_time(plan: FlightPlan, step_s: float = 1.0):
    """The plan resampled every ``step_s`` (at least 3 samples): ``(t, x, y, h)``."""
    t = plan.t
    n = max(int(math.ceil((t[-1] - t[0]) / step_s)) + 1, 3)
    tt = np.linspace(t[0], t[-1], n)
    return (tt, np.interp(tt, t, plan.x_north), np.interp(tt, t, plan.y_east),
            np.interp(tt, t, plan.altitude))


def _climb_check(plan, envelope, grid):
    """``(worst ratio of needed to possible climb rate, its start time, needed, possible)``
    over windows of :data:`CLIMB_WINDOW_S`, or None if the plan never climbs."""
    tt, _, _, hh = grid
    dt = tt[1] - tt[0]
    w = max(min(int(round(CLIMB_WINDOW_S / dt)), tt.size - 1), 1)
    rate = (hh[w:] - hh[:-w]) / (tt[w:] - tt[:-w])
    if rate.max() <= 0.0:
        return None
    mid_h = 0.5 * (hh[w:] + hh[:-w])
    eas = equivalent_airspeed_kts(plan.speed, mid_h)
    able = np.array([plan.speed * math.sin(envelope.max_climb_rad(e, h / FT_M))
                     for e, h in zip(eas, mid_h)])
    ratio = np.where(rate > 0.0, rate / np.maximum(able, 1e-9), 0.0)
    k = int(np.argmax(ratio))
    return float(ratio[k]), float(tt[k]), float(rate[k]), float(able[k])


def _planned_bank_deg(plan, grid):
    """Bank of a coordinated turn along the plan, ``atan(V psi_dot / g)`` with psi the air
    heading (ground velocity less the wind)."""
    tt, xx, yy, _ = grid
    vx, vy = np.gradient(xx, tt), np.gradient(yy, tt)
    if plan.wind is not None:
        wn, we = plan.wind(xx, yy)
        vx, vy = vx - np.asarray(wn), vy - np.asarray(we)
    psi = np.unwrap(np.arctan2(vy, vx))
    return kinematics.bank_deg(plan.speed, np.gradient(psi, tt), "m")


# ---------------------------------------------------------------------------------------
# Frames


@dataclass(frozen=True)
class LocalMapping:
    """Plan frame (x north, y east, m) to WGS 84 geodetic (lat, lon) and back, exactly
    inverse: the point (x0, y0) sits at (lat0, lon0) (see the module docstring)."""

    x0_m: float
    y0_m: float
    lat0_deg: float
    lon0_deg: float

    @property
    def _meridian_m(self) -> float:
        s2 = math.sin(math.radians(self.lat0_deg)) ** 2
        return WGS84_A_M * (1.0 - WGS84_E2) / (1.0 - WGS84_E2 * s2) ** 1.5

    @staticmethod
    def _parallel_m(lat_rad):
        """N(lat) cos(lat): the radius of the parallel."""
        return WGS84_A_M * np.cos(lat_rad) / np.sqrt(1.0 - WGS84_E2 * np.sin(lat_rad) ** 2)

    def latlon(self, x_m, y_m):
        lat = (math.radians(self.lat0_deg)
               + (np.asarray(x_m, dtype=float) - self.x0_m) / self._meridian_m)
        lon = (math.radians(self.lon0_deg)
               + (np.asarray(y_m, dtype=float) - self.y0_m) / self._parallel_m(lat))
        return np.degrees(lat), np.degrees(lon)

    def xy(self, lat_deg, lon_deg):
        lat = np.radians(lat_deg)
        x = self.x0_m + (lat - math.radians(self.lat0_deg)) * self._meridian_m
        y = self.y0_m + (np.radians(lon_deg) - math.radians(self.lon0_deg)) * self._parallel_m(lat)
        return x, y

    def point_xy(self, lat_deg: float, lon_deg: float) -> tuple[float, float]:
        """:meth:`xy` of one point, in plain floats (the simulation loop's hot path)."""
        lat = math.radians(lat_deg)
        sin_lat = math.sin(lat)
        x = self.x0_m + (lat - math.radians(self.lat0_deg)) * self._meridian_m
        y = self.y0_m + ((math.radians(lon_deg) - math.radians(self.lon0_deg)) * WGS84_A_M
                         * math.cos(lat) / math.sqrt(1.0 - WGS84_E2 * sin_lat * sin_lat))
        return x, y


# ---------------------------------------------------------------------------------------
# JSBSim


_COPIES: dict[str, FilePath] = {}  # aircraft name -> the aircraft path holding its copy


def _aircraft_path(root: FilePath, aircraft: str) -> FilePath:
    """An aircraft path holding a copy of JSBSim's ``aircraft`` with its ``<output>``
    elements removed: the shipped c172x writes a CSV into the working directory and opens
    sockets to localhost:1138 and 1140, which a library must not. The copy (the main XML
    file; the rest are links) lives in a temporary directory removed at exit."""
    if aircraft in _COPIES:
        return _COPIES[aircraft]
    src = root / "aircraft" / aircraft
    main = src / f"{aircraft}.xml"
    if not re.fullmatch(r"[A-Za-z0-9_.-]+", aircraft) or not main.is_file():
        known = sorted(p.name for p in (root / "aircraft").iterdir()
                       if (p / f"{p.name}.xml").is_file())
        raise FlightError(f"aircraft {aircraft!r}: not among JSBSim's ({', '.join(known)})")
    base = FilePath(tempfile.mkdtemp(prefix=f"tfopt-jsbsim-{aircraft}-"))
    atexit.register(shutil.rmtree, base, ignore_errors=True)
    dst = base / aircraft
    dst.mkdir()
    for f in src.iterdir():
        if f.name != main.name:
            (dst / f.name).symlink_to(f)
    tree = ET.parse(main)
    for out in tree.getroot().findall("output"):
        tree.getroot().remove(out)
    tree.write(dst / main.name)
    _COPIES[aircraft] = base
    return base


def _new_fdm(aircraft: str, dt_s: float):
    import jsbsim

    jsbsim.FGJSBBase().debug_lvl = 0  # no start-up banner
    root = FilePath(jsbsim.get_default_root_dir())
    fdm = jsbsim.FGFDMExec(str(root), None)
    fdm.set_debug_level(0)
    fdm.set_aircraft_path(str(_aircraft_path(root, aircraft)))
    if not fdm.load_model(aircraft):
        raise FlightError(f"aircraft {aircraft!r}: JSBSim could not load it")
    fdm.set_dt(dt_s)
    return fdm


def _jsbsim_logger():
    """A JSBSim logger that keeps its messages (for the summary) instead of printing them."""
    import jsbsim

    class Collect(jsbsim.FGLogger):
        def __init__(self):
            super().__init__()
            self.lines: list[str] = []
            self._buf = ""

        def set_level(self, level):
            self._buf = ""

        def file_location(self, filename, line):
            pass

        def message(self, text):
            self._buf += text

        def format(self, fmt):
            pass

        def flush(self):
            if self._buf.strip():
                self.lines.append(self._buf.strip())
            self._buf = ""

    return Collect()


@dataclass
class _Start:
    """Where and how the aircraft starts: the trimmed controls it holds as biases."""

    fdm: object
    trim: str  # "full" or "none"
    aileron: float
    elevator: float
    rudder: float
    throttle: float
    alpha_rad: float


def _start(aircraft, dt_s, lat_deg, lon_deg, altitude_m, terrain_m, psi_rad, airspeed_m_s,
           wind_ne_m_s) -> _Start:
    """A JSBSim model in level flight at the plan's first point: trimmed (do_trim FULL) in
    still air, then restarted with the ground velocity moved by the wind (see the module
    docstring). If the trim fails, a fresh model starts untrimmed at the same point."""
    import jsbsim

    def initial(fdm):
        for name, value in (("ic/lat-geod-deg", lat_deg), ("ic/long-gc-deg", lon_deg),
                            ("ic/terrain-elevation-ft", terrain_m / FT_M),
                            ("ic/h-sl-ft", altitude_m / FT_M),
                            ("ic/psi-true-rad", psi_rad), ("ic/phi-rad", 0.0),
                            ("ic/gamma-rad", 0.0), ("ic/vt-fps", airspeed_m_s / FT_M)):
            fdm[name] = value
        fdm.run_ic()
        fdm["propulsion/set-running"] = -1

    fdm = _new_fdm(aircraft, dt_s)
    initial(fdm)
    try:
        fdm.do_trim(1)
        trim = "full"
    except jsbsim.TrimFailureError:
        fdm = _new_fdm(aircraft, dt_s)  # a failed trim leaves the model in a poor state
        initial(fdm)
        fdm["fcs/throttle-cmd-norm"] = 0.6
        trim = "none"
    wn, we = (w / FT_M for w in wind_ne_m_s)
    if wn or we:
        state = {k: fdm[k] for k in ("attitude/phi-rad", "attitude/theta-rad",
                                     "attitude/psi-rad", "velocities/v-north-fps",
                                     "velocities/v-east-fps", "velocities/v-down-fps",
                                     "velocities/p-rad_sec", "velocities/q-rad_sec",
                                     "velocities/r-rad_sec")}
        fdm["ic/phi-rad"] = state["attitude/phi-rad"]
        fdm["ic/theta-rad"] = state["attitude/theta-rad"]
        fdm["ic/psi-true-rad"] = state["attitude/psi-rad"]
        fdm["ic/vn-fps"] = state["velocities/v-north-fps"] + wn
        fdm["ic/ve-fps"] = state["velocities/v-east-fps"] + we
        fdm["ic/vd-fps"] = state["velocities/v-down-fps"]
        fdm["ic/p-rad_sec"] = state["velocities/p-rad_sec"]
        fdm["ic/q-rad_sec"] = state["velocities/q-rad_sec"]
        fdm["ic/r-rad_sec"] = state["velocities/r-rad_sec"]
        # the initial condition's wind, which run_ic hands to the dynamics unchanged; setting
        # it keeps the ground velocity just set
        fdm["ic/vw-mag-fps"] = math.hypot(wn, we)
        fdm["ic/vw-dir-deg"] = math.degrees(math.atan2(we, wn))
        fdm.run_ic()
    return _Start(fdm, trim, fdm["fcs/aileron-cmd-norm"], fdm["fcs/elevator-cmd-norm"],
                  fdm["fcs/rudder-cmd-norm"], fdm["fcs/throttle-cmd-norm"],
                  fdm["aero/alpha-rad"])


# ---------------------------------------------------------------------------------------
# The closed loop


# JSBSim properties read every step, in this order (see _Run.loop)
_STATE = ("position/lat-geod-deg", "position/long-gc-deg", "position/h-sl-ft",
          "attitude/phi-rad", "attitude/theta-rad", "velocities/p-rad_sec",
          "velocities/q-rad_sec", "velocities/r-rad_sec", "velocities/v-north-fps",
          "velocities/v-east-fps", "velocities/v-down-fps", "velocities/vtrue-fps",
          "accelerations/Nz", "forces/fbz-gear-lbs")
_CONTROLS = ("fcs/aileron-cmd-norm", "fcs/elevator-cmd-norm", "fcs/throttle-cmd-norm",
             "fcs/rudder-cmd-norm")
_TERRAIN = "position/terrain-elevation-asl-ft"
_WIND = ("atmosphere/wind-north-fps", "atmosphere/wind-east-fps")


def fly(plan: FlightPlan, aircraft: str = "c172x", dt_s: float = 1.0 / 120.0, *,
        envelope: Envelope | None = None, refuse_infeasible: bool = True,
        record_hz: float = 10.0) -> Flight:
    """Fly ``plan`` closed-loop in JSBSim's ``aircraft`` and report how it went.

    The aircraft starts trimmed in level flight at the plan's first point, on the heading
    that holds its first leg in the wind at the planned airspeed; L1 guidance steers it
    along the planned polyline through a bank-angle loop on the ailerons, a flight-path loop
    on the elevator follows the altitude profile (looked ahead), and the throttle holds the
    planned airspeed. It stops at the end of the path, at a crash (AGL below zero, or any
    gear or structure touching the ground) or after :data:`TIME_LIMIT_FACTOR` times the
    plan's duration plus a minute.

    Parameters
    ----------
    plan : FlightPlan
        What to fly, in SI units.
    aircraft : str
        A JSBSim aircraft shipped with the ``jsbsim`` package.
    dt_s : float
        JSBSim's integration step (s); the inner loops run and the terrain height under the
        aircraft is set every step, the guidance and the wind at :data:`GUIDANCE_HZ`.
    envelope : Envelope, optional
        The aircraft's envelope; default the one in :data:`ENVELOPES`.
    refuse_infeasible : bool
        Raise :class:`FlightError` for a plan outside the envelope (default); if false, fly
        it anyway and say so in ``summary["flags"]``.
    record_hz : float
        Rate of the returned trajectory's samples (at most :data:`GUIDANCE_HZ`).

    Raises
    ------
    FlightError
        The plan is outside the aircraft's envelope (airspeed, sustained climb), or the
        aircraft has no known envelope and none is given.
    """
    envelope = envelope or ENVELOPES.get(aircraft)
    if envelope is None:
        raise FlightError(f"aircraft {aircraft!r}: no envelope known (known: "
                          f"{', '.join(ENVELOPES)}); pass envelope=Envelope(...)")
    if not 0.0 < dt_s <= 0.05:
        raise FlightError(f"dt_s: {dt_s} is not a JSBSim step in (0, 0.05] s")
    if not record_hz > 0.0:
        raise FlightError(f"record_hz: {record_hz} is not a positive rate")
    problems, flags = check_plan(plan, envelope, aircraft)
    if problems and refuse_infeasible:
        raise FlightError(f"the plan is beyond the {aircraft}: " + "; ".join(problems))
    flags = [f"flown although beyond the aircraft: {p}" for p in problems] + flags

    import jsbsim

    logger = _jsbsim_logger()
    previous_logger = jsbsim.get_logger()
    jsbsim.set_logger(logger)
    try:
        run = _Run(plan, aircraft, dt_s, envelope)
        run.loop()
    finally:
        jsbsim.set_logger(previous_logger)
    return run.flight(flags, record_hz, logger.lines)


@dataclass
class _Autopilot:
    """The inner loops, run every JSBSim step: bank to aileron, flight path to elevator
    (through pitch attitude), airspeed to throttle, a yaw damper on the rudder; each output
    led through the actuator's backlash (:func:`~tfopt.flight.guidance.backlash_inverse`).
    Holds the integrators and the backlash states."""

    start: _Start
    dt_s: float
    backlash: tuple[float, float]  # (elevator, aileron) in command units
    i_roll: float = 0.0
    i_gamma: float = 0.0
    i_speed: float = 0.0
    elevator_out: float = math.nan
    aileron_out: float = math.nan

    def __post_init__(self):
        self.elevator_out, self.aileron_out = self.start.elevator, self.start.aileron

    def controls(self, phi_cmd, gamma_cmd, speed_cmd, phi, theta, p, q, r, gamma, vt):
        """``(aileron, elevator, throttle, rudder)`` commands (JSBSim normalised units)."""
        st, dt = self.start, self.dt_s
        aileron, self.i_roll = gd.pi_step(phi_cmd - phi, self.i_roll, ROLL_KP, ROLL_KI, dt,
                                          st.aileron - ROLL_KD * p, -1.0, 1.0)
        # pitch attitude under a flight-path loop: theta = gamma + alpha, the integral
        # finding the alpha that turns, climbs and speed changes need
        self.i_gamma = min(max(self.i_gamma + (gamma_cmd - gamma) * dt, -GAMMA_I_MAX),
                           GAMMA_I_MAX)
        theta_cmd = (gamma_cmd + st.alpha_rad + GAMMA_KP * (gamma_cmd - gamma)
                     + GAMMA_KI * self.i_gamma)
        turn = 1.0 / max(math.cos(phi), 0.3) - 1.0
        # JSBSim's positive elevator-cmd pitches the nose down
        elevator = min(max(st.elevator - PITCH_KP * (theta_cmd - theta) + PITCH_KQ * q
                           - TURN_ELEVATOR * turn, -1.0), 1.0)
        throttle, self.i_speed = gd.throttle_command(speed_cmd, vt, self.i_speed, gamma_cmd,
                                                     dt, st.throttle, THROTTLE_KP,
                                                     THROTTLE_KI, THROTTLE_PER_CLIMB)
        # JSBSim's positive rudder-cmd yaws the nose left (measured on the c172x)
        r_turn = kinematics.G_M_S2 * math.sin(phi) / max(vt, 1.0)
        rudder = min(max(st.rudder + YAW_KR * (r - r_turn), -1.0), 1.0)
        aileron, self.aileron_out = gd.backlash_inverse(aileron, self.aileron_out,
                                                        self.backlash[1])
        elevator, self.elevator_out = gd.backlash_inverse(elevator, self.elevator_out,
                                                          self.backlash[0])
        return aileron, elevator, throttle, rudder


class _Run:
    """One flight: the path, the aircraft, the autopilot and the records."""

    def __init__(self, plan: FlightPlan, aircraft: str, dt_s: float, envelope: Envelope):
        self.plan, self.envelope, self.dt_s = plan, envelope, dt_s
        self.path = gd.Path.from_samples(plan.t, plan.x_north, plan.y_east, plan.altitude)
        x0, y0 = float(self.path.x[0]), float(self.path.y[0])
        lat0, lon0 = (REFERENCE_LATLON if plan.latlon is None
                      else (float(np.ravel(v)[0]) for v in plan.latlon(x0, y0)))
        self.mapping = LocalMapping(x0, y0, lat0, lon0)
        self.max_bank_rad = math.radians(plan.max_bank_deg or DEFAULT_MAX_BANK_DEG)
        wind0 = plan.wind_at(x0, y0)
        psi0 = _heading_into_wind(self.path, plan.speed, wind0)
        self.start = _start(aircraft, dt_s, lat0, lon0, float(self.path.altitude[0]),
                            plan.terrain_at(x0, y0), psi0, plan.speed, wind0)
        self.autopilot = _Autopilot(self.start, dt_s, BACKLASH.get(aircraft, (0.0, 0.0)))
        self.records: dict[str, list] = {k: [] for k in (
            "t", "x", "y", "altitude", "agl", "bank_deg", "airspeed", "load_factor",
            "cross_track", "altitude_error", "s")}
        self.s_near = 0.0
        self.min_agl = (math.inf, 0.0)  # (AGL, t) over every step
        self.outcome = "time limit"
        self.end_time = 0.0

    def guide(self, x, y, h, vn, ve, vt):
        """The guidance step: ``(bank command, flight-path command, cross-track error,
        planned altitude)``; advances the along-track position ``s_near``."""
        path = self.path
        gs = max(math.hypot(vn, ve), 1.0)
        # the reference point may move at most a few times the aircraft's own progress
        self.s_near, cross = path.nearest(x, y, self.s_near,
                                          NEAREST_WINDOW * gs / GUIDANCE_HZ + 1.0)
        l1 = gd.l1_length(L1_PERIOD_S, L1_DAMPING, gs)
        rx, ry = path.l1_point(x, y, self.s_near, l1)
        eta = gd.eta_to(vn, ve, rx - x, ry - y)
        phi_cmd = gd.bank_for_accel(gd.l1_lateral_accel(eta, gs, l1), self.max_bank_rad)
        planned_h = path.altitude_at(self.s_near)
        slope = path.slope_at(self.s_near + gs * PROFILE_LEAD_S, gs * SLOPE_HALF_WINDOW_S)
        keas = vt * math.sqrt(float(density_ratio(h))) / KT_M_S
        climb_max = self.envelope.max_climb_rad(keas, h / FT_M)
        gamma_cmd = gd.flight_path_command(h, planned_h, slope, vt, ALTITUDE_TAU_S,
                                           climb_max, math.radians(MAX_DESCENT_DEG))
        return phi_cmd, gamma_cmd, cross, planned_h

    def loop(self) -> None:
        """Step JSBSim until the end of the path, a crash or the time limit."""
        fdm, plan = self.start.fdm, self.plan
        pm = fdm.get_property_manager()
        state = [pm.get_node(k, False) for k in _STATE]
        controls = [pm.get_node(k, False) for k in _CONTROLS]
        terrain_node = pm.get_node(_TERRAIN, False)
        wind_nodes = [pm.get_node(k, False) for k in _WIND]
        every = max(int(round(1.0 / (GUIDANCE_HZ * self.dt_s))), 1)
        t_limit = TIME_LIMIT_FACTOR * (plan.t[-1] - plan.t[0]) + 60.0
        ahead_s = np.arange(every) * self.dt_s
        phi_cmd = gamma_cmd = 0.0
        step = 0
        while True:
            (lat, lon, h_ft, phi, theta, p, q, r, vn_fps, ve_fps, vd_fps, vt_fps,
             nz, contact) = (n.get_double_value() for n in state)
            t = step * self.dt_s
            x, y = self.mapping.point_xy(lat, lon)
            h, vt = h_ft * FT_M, vt_fps * FT_M
            if step % every == 0:
                # the terrain under this step and the positions of the next steps to the
                # next guidance step, in one call (a few cm off at most in between)
                ground_ahead = np.asarray(plan.terrain(x + vn_fps * FT_M * ahead_s,
                                                       y + ve_fps * FT_M * ahead_s),
                                          dtype=float).ravel().tolist()
            ground = ground_ahead[step % every]
            terrain_node.set_double_value(ground / FT_M)
            agl = h - ground
            if agl < self.min_agl[0]:
                self.min_agl = (agl, t)
            if agl < 0.0 or contact != 0.0:  # any gear or structure touching the ground
                self.outcome = "crash"
                break
            if step % every == 0:
                for node, w in zip(wind_nodes, plan.wind_at(x, y)):
                    node.set_double_value(w / FT_M)
                phi_cmd, gamma_cmd, cross, planned_h = self.guide(
                    x, y, h, vn_fps * FT_M, ve_fps * FT_M, vt)
                self._record(t, x, y, h, agl, phi, vt, nz, cross, h - planned_h, self.s_near)
                if self.s_near >= self.path.length_m:
                    self.outcome = "end"
                    break
                if t > t_limit:
                    break
            gamma = math.atan2(-vd_fps, math.hypot(vn_fps, ve_fps))
            commands = self.autopilot.controls(phi_cmd, gamma_cmd, plan.speed, phi, theta, p,
                                               q, r, gamma, vt)
            for node, u in zip(controls, commands):
                node.set_double_value(u)
            fdm.run()
            step += 1
        self.end_time = t
        if self.outcome == "crash":
            self._record(t, x, y, h, agl, phi, vt, nz, *self._last_errors(x, y, h))

    def _last_errors(self, x, y, h):
        s, cross = self.path.nearest(x, y, self.s_near, 200.0)
        return cross, h - self.path.altitude_at(s), s

    def _record(self, t, x, y, h, agl, phi, vt, nz, cross, alt_err, s):
        for k, v in zip(self.records, (t, x, y, h, agl, math.degrees(phi), vt, nz, cross,
                                       alt_err, s)):
            self.records[k].append(float(v))

    def flight(self, flags, record_hz, messages) -> Flight:
        rec = {k: np.asarray(v) for k, v in self.records.items()}
        plan = self.plan
        return Flight(trajectory=self._trajectory(rec, record_hz),
                      summary=self._summary(rec, flags, messages),
                      plan={"t": plan.t, "x": plan.x_north, "y": plan.y_east,
                            "altitude": plan.altitude,
                            "terrain": np.asarray(plan.terrain(plan.x_north, plan.y_east),
                                                  dtype=float)})

    def _trajectory(self, rec, record_hz):
        stride = max(int(round(GUIDANCE_HZ / record_hz)), 1)
        keep = np.zeros(rec["t"].size, dtype=bool)
        keep[::stride] = True
        keep[-1] = True
        out = {k: rec[k][keep] for k in ("t", "x", "y")}
        if self.plan.latlon is not None:
            lat, lon = self.plan.latlon(out["x"], out["y"])
            out["lat"], out["lon"] = np.asarray(lat, dtype=float), np.asarray(lon, dtype=float)
        for k in ("altitude", "agl", "bank_deg", "airspeed", "load_factor", "cross_track",
                  "altitude_error"):
            out[k] = rec[k][keep]
        return out

    def _summary(self, rec, flags, messages):
        plan = self.plan
        flags = list(flags)
        planned_time = float(plan.t[-1] - plan.t[0])
        if self.outcome == "crash":
            flags.append(f"CRASH: the aircraft touched the terrain at t = {self.end_time:.1f} s "
                         f"(x {rec['x'][-1]:.0f} m, y {rec['y'][-1]:.0f} m, AGL "
                         f"{rec['agl'][-1]:.1f} m); the flight stopped there")
        elif self.outcome == "time limit":
            flags.append(f"the end of the path was not reached in {self.end_time:.0f} s "
                         f"(the plan takes {planned_time:.0f} s)")
        if self.start.trim != "full":
            flags.append("JSBSim's trim failed at the first point; the flight started "
                         "untrimmed" + (f" ({'; '.join(messages)})" if messages else ""))
        min_agl, min_agl_t = self.min_agl
        if min_agl < plan.min_clearance_m and self.outcome != "crash":
            flags.append(f"AGL fell to {min_agl:.1f} m at t = {min_agl_t:.1f} s, below the "
                         f"minimum clearance {plan.min_clearance_m:g} m")
        speed_err = rec["airspeed"] - plan.speed
        if np.abs(speed_err).max() > AIRSPEED_FLAG_M_S:
            k = int(np.argmax(np.abs(speed_err)))
            flags.append(f"the airspeed reached {rec['airspeed'][k]:.1f} m/s at "
                         f"t = {rec['t'][k]:.0f} s (planned {plan.speed:.1f} m/s)")
        flown_cost = math.nan
        if plan.cost_rate is not None:
            rate = np.asarray(plan.cost_rate(rec["x"], rec["y"], rec["t"]), dtype=float)
            flown_cost = float(np.sum(0.5 * (rate[1:] + rate[:-1]) * np.diff(rec["t"])))

        def rms(a):
            return float(np.sqrt(np.mean(np.square(a))))

        return {
            "outcome": self.outcome,
            "trim": self.start.trim,
            "reference_latlon": [self.mapping.lat0_deg, self.mapping.lon0_deg],
            "cross_track_rms_m": rms(rec["cross_track"]),
            "cross_track_max_m": float(np.abs(rec["cross_track"]).max()),
            "altitude_error_rms_m": rms(rec["altitude_error"]),
            "altitude_error_max_m": float(np.abs(rec["altitude_error"]).max()),
            "min_agl_m": float(min_agl),
            "min_agl_t_s": float(min_agl_t),
            "max_bank_deg": float(np.abs(rec["bank_deg"]).max()),
            "max_load_factor": float(rec["load_factor"].max()),
            "min_load_factor": float(rec["load_factor"].min()),
            "airspeed_error_rms_m_s": rms(speed_err),
            "flown_time_s": float(self.end_time),
            "planned_time_s": planned_time,
            "flown_cost": flown_cost,
            "planned_cost": float(plan.planned_cost),
            "flags": flags,
        }


def _heading_into_wind(path: gd.Path, airspeed_m_s: float, wind_ne) -> float:
    """Air heading (rad) that makes the ground track follow the first leg in the wind:
    ``psi = chi - asin(w_cross / V)`` with chi the leg's bearing and w_cross the wind
    component to its right."""
    chi = math.atan2(path.y[1] - path.y[0], path.x[1] - path.x[0])
    w_cross = -wind_ne[0] * math.sin(chi) + wind_ne[1] * math.cos(chi)
    return chi - math.asin(max(min(w_cross / airspeed_m_s, 1.0), -1.0))
