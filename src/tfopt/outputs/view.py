"""A self-contained, interactive 3-D view of a result: one HTML file that opens offline.

The page (plotly, with its JavaScript embedded) shows the terrain as a shaded surface, the
planned path (at its altitude profile when the result has one, otherwise on the terrain), a
flown path when one is given, the threats as translucent domes, the start and the target,
and a time slider that moves the vehicle, the threats and the target together.

Scene axes: east (the scenario's ``y``) to the right and north (``x``) away from the viewer
at the default camera, heights up, all in the scenario's units. Horizontal scales are equal;
the vertical scale is exaggerated by a stated factor so that gentle relief is visible.

A threat's penalty ``height * exp(-r^2 / area)`` does not depend on altitude, so a dome
shows where it acts, not how high: its footprint ends where the penalty has fallen to
:data:`THREAT_CUT_FRACTION` of its peak, ``r = sqrt(area * ln(1 / fraction))``, and it is
drawn draped over the terrain, as tall on screen as it is wide.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import plotly.graph_objects as go

from tfopt.io import write_text_atomic
from tfopt.outputs.plotting import result_title, terrain_heights, threat_exposure
from tfopt.result import Result
from tfopt.scenario import model

THREAT_CUT_FRACTION = 0.05  # a dome's edge: where the penalty is 5 % of its peak
MAX_GRID_POINTS = 150  # terrain samples along the longer side (the file stays a few MB)
MAX_FRAMES = 60  # slider positions
RELIEF_SHARE = 0.3  # exaggerate until the relief is about this share of the longer side...
EXAGGERATIONS = (1, 2, 3, 5, 10, 20, 30, 50, 100, 200, 500, 1000)  # ...in one of these steps
LINE_LIFT_SHARE = 0.01  # a path on the terrain is drawn this share of the relief above it
MIN_FLAT_RELIEF_SHARE = 0.02  # z range of flat terrain, as a share of the longer side
Z_PAD_SHARE = 0.03  # z range beyond the lowest and highest thing drawn, as a share of it
CONTOURS = 10  # height contours on the terrain
DOME_RINGS, DOME_SPOKES = 9, 33  # dome mesh (polar rings x spokes around)

TERRAIN_COLOURS = [[0.0, "#3b7a3a"], [0.35, "#8fb36a"], [0.65, "#c9b27c"],
                   [0.85, "#9c7b55"], [1.0, "#f2efe9"]]
PATH_COLOUR = "#0a3cff"
FLIGHT_COLOUR = "#ff7f0e"
THREAT_COLOUR = "#e0191b"
TARGET_COLOUR = "#a020f0"
PLAIN = dict(tickformat=",.0f")  # 4,056,000 m, not 4.056M


def threat_radius(area: float, fraction: float = THREAT_CUT_FRACTION) -> float:
    """Distance at which ``height * exp(-r^2 / area)`` is ``fraction`` of ``height``:
    ``sqrt(area * ln(1 / fraction))`` (same length unit as ``sqrt(area)``)."""
    return math.sqrt(area * math.log(1.0 / fraction))


def vertical_exaggeration(horizontal_span: float, relief: float) -> float:
    """The largest of :data:`EXAGGERATIONS` (at least 1) that keeps ``relief`` times it
    within :data:`RELIEF_SHARE` of ``horizontal_span``."""
    if relief <= 0.0:
        return 1.0
    wanted = RELIEF_SHARE * horizontal_span / relief
    return float(max([e for e in EXAGGERATIONS if e <= wanted], default=1))


def flight_track(flight: dict, units: str | None = None) -> dict[str, np.ndarray]:
    """The ``t, x, y, altitude`` arrays of a flight (a FLIGHT.json's content) as floats, in
    ``units`` (the scenario's) when the flight states its own (``"units": "m"``, as
    ``tfopt fly`` writes it) and they differ.

    Other keys are ignored. Raises ``ValueError`` naming the field when ``trajectory`` or one
    of these columns is missing, not numbers, null or not finite, or of another length than
    ``t``, or when ``t`` does not increase.
    """
    traj = flight.get("trajectory") if isinstance(flight, dict) else None
    if not isinstance(traj, dict):
        raise ValueError("flight: trajectory: missing (a table of t, x, y, altitude)")
    out = {}
    for key in ("t", "x", "y", "altitude"):
        values = traj.get(key)
        if not isinstance(values, list | tuple | np.ndarray):
            raise ValueError(f"flight: trajectory.{key}: missing (a list of numbers)")
        try:
            out[key] = np.array([math.nan if v is None else v for v in values], dtype=float)
        except (TypeError, ValueError):
            raise ValueError(f"flight: trajectory.{key}: not a list of numbers") from None
        if out[key].ndim != 1 or len(out[key]) != len(out["t"]):
            raise ValueError(f"flight: trajectory.{key}: {out[key].size} values, but "
                             f"trajectory.t has {len(out['t'])}")
        bad = int(np.sum(~np.isfinite(out[key])))
        if bad:
            raise ValueError(f"flight: trajectory.{key}: {bad} values are null or not finite")
    if len(out["t"]) < 2 or np.any(np.diff(out["t"]) < 0) or not out["t"][-1] > out["t"][0]:
        raise ValueError("flight: trajectory.t: needs two or more samples at times that "
                         "increase")
    given = flight.get("units")
    if given not in (None, "m", "ft"):
        raise ValueError(f"flight: units: {given!r}, not m or ft")
    if units is not None and given is not None and given != units:
        factor = 0.3048 if given == "ft" else 1.0 / 0.3048  # to the scenario's units
        for key in ("x", "y", "altitude"):
            out[key] = out[key] * factor
    return out


def _clipped_heights(sc, box, x, y):
    """Terrain heights at points, each clipped into ``box`` (a DEM's spline would
    extrapolate its end polynomials outside it)."""
    x = np.clip(np.asarray(x, dtype=float), box[0], box[1])
    y = np.clip(np.asarray(y, dtype=float), box[2], box[3])
    return terrain_heights(sc, x, y)


def _region(sc, traj, flight):
    """``[xmin, xmax, ymin, ymax]``: the planning region and everything flown, clipped to
    where the terrain is defined."""
    x0, x1, y0, y1 = model.planning_region(sc)
    xs = [x0, x1, *traj["x"], *(flight["x"] if flight else [])]
    ys = [y0, y1, *traj["y"], *(flight["y"] if flight else [])]
    domain = model.domain_box(sc)
    return np.array([max(np.nanmin(xs), domain[0]), min(np.nanmax(xs), domain[1]),
                     max(np.nanmin(ys), domain[2]), min(np.nanmax(ys), domain[3])])


def _terrain_grid(sc, box):
    """``(x, y, Z)``: terrain sampled with equal spacing, at most MAX_GRID_POINTS a side."""
    lx, ly = box[1] - box[0], box[3] - box[2]
    step = max(lx, ly) / (MAX_GRID_POINTS - 1)
    x = np.linspace(box[0], box[1], max(int(round(lx / step)) + 1, 2))
    y = np.linspace(box[2], box[3], max(int(round(ly / step)) + 1, 2))
    X, Y = np.meshgrid(x, y, indexing="ij")
    return x, y, terrain_heights(sc, X, Y)


class _Scale:
    """The scene's z range and vertical exaggeration."""

    def __init__(self, box, z_values):
        self.span = max(box[1] - box[0], box[3] - box[2])
        lo, hi = float(np.nanmin(z_values)), float(np.nanmax(z_values))
        if hi - lo <= 0.0:
            half = 0.5 * MIN_FLAT_RELIEF_SHARE * self.span
            lo, hi = lo - half, hi + half
        self.exaggeration = vertical_exaggeration(self.span, hi - lo)
        self.lift = LINE_LIFT_SHARE * (hi - lo)
        pad = Z_PAD_SHARE * (hi - lo)  # lines and markers drawn on the ground stay inside
        self.z_range = (lo - pad, hi + pad)

    def grow(self, top: float) -> None:
        self.z_range = (self.z_range[0], max(self.z_range[1], top))


def _path(traj, sc, scale):
    """The path's drawn heights and its hover table (time, height, terrain, clearance,
    cost so far, threat penalty)."""
    z = np.asarray(traj["z"], dtype=float)
    profile = "altitude" in traj
    if profile:
        height = np.asarray(traj["altitude"], dtype=float)
        clearance = np.asarray(traj["agl"], dtype=float) if "agl" in traj else height - z
        drawn = height
    else:
        height, clearance, drawn = z, np.zeros_like(z), z + scale.lift
    penalty = threat_exposure(sc, traj["x"], traj["y"], traj["t"])
    table = np.column_stack([traj["t"], height, z, clearance, traj["running_cost"], penalty])
    return drawn, table, profile


def _path_trace(traj, sc, scale):
    drawn, table, profile = _path(traj, sc, scale)
    u = sc.units
    template = ("t = %{customdata[0]:.2f} s<br>"
                + (f"height %{{customdata[1]:.1f}} {u}<br>clearance %{{customdata[3]:.1f}} {u}"
                   f"<br>terrain %{{customdata[2]:.1f}} {u}" if profile else
                   f"height %{{customdata[1]:.1f}} {u} (the terrain's)<br>clearance: no "
                   "vertical profile, drawn on the terrain")
                + "<br>cost so far J = %{customdata[4]:.4g}<br>threat penalty %{customdata[5]:.3g}")
    if "lat" in traj and "lon" in traj:
        table = np.column_stack([table, traj["lat"], traj["lon"]])
        template += "<br>lat %{customdata[6]:.5f}, lon %{customdata[7]:.5f}"
    name = "planned path" + ("" if profile else " (on the terrain)")
    return go.Scatter3d(x=traj["y"], y=traj["x"], z=drawn, mode="lines", name=name,
                        line=dict(color=PATH_COLOUR, width=7), customdata=table,
                        hovertemplate=template + "<extra></extra>")


def _flight_trace(flight, sc, box):
    terrain = _clipped_heights(sc, box, flight["x"], flight["y"])
    table = np.column_stack([flight["t"], flight["altitude"], terrain,
                             flight["altitude"] - terrain])
    u = sc.units
    return go.Scatter3d(
        x=flight["y"], y=flight["x"], z=flight["altitude"], mode="lines", name="flown path",
        line=dict(color=FLIGHT_COLOUR, width=5), customdata=table,
        hovertemplate=(f"flown, t = %{{customdata[0]:.2f}} s<br>height %{{customdata[1]:.1f}} "
                       f"{u}<br>clearance %{{customdata[3]:.1f}} {u}<br>terrain "
                       f"%{{customdata[2]:.1f}} {u}<extra></extra>"))


def _terrain_trace(x, y, Z, units):
    step = max(float(np.ptp(Z)) / CONTOURS, 1e-9)
    return go.Surface(
        x=y, y=x, z=Z, colorscale=TERRAIN_COLOURS, name="terrain", showlegend=True,
        colorbar=dict(title=dict(text=f"terrain ({units})"), len=0.6, thickness=14),
        lighting=dict(ambient=0.45, diffuse=0.85, specular=0.05, roughness=0.9, fresnel=0.1),
        lightposition=dict(x=-1.0e5, y=1.0e5, z=6.0e4),
        contours=dict(z=dict(show=bool(np.ptp(Z) > 0), usecolormap=False,
                             color="rgba(0,0,0,0.25)", width=1, start=float(Z.min()) + step,
                             end=float(Z.max()), size=step)),
        hovertemplate=(f"north %{{y:.0f}} {units}<br>east %{{x:.0f}} {units}<br>"
                       f"terrain %{{z:.1f}} {units}<extra>terrain</extra>"))


def _dome(sc, box, scale, threat, t):
    """A threat's dome at time ``t``: (east, north, z) meshes of rings x spokes, the first
    ring its centre, the last its edge."""
    r = threat_radius(threat.area)
    cx, cy = threat.position(t)
    rho = np.linspace(0.0, 1.0, DOME_RINGS)[:, None]
    phi = np.linspace(0.0, 2.0 * math.pi, DOME_SPOKES)[None, :]
    north = cx + r * rho * np.cos(phi)
    east = cy + r * rho * np.sin(phi)
    ground = _clipped_heights(sc, box, north, east)
    # as tall on screen as it is wide: r / exaggeration in data units
    z = ground + (r / scale.exaggeration) * np.sqrt(1.0 - rho ** 2) + scale.lift
    return east, north, z


def _dome_trace(sc, box, scale, i, threat, t):
    """Threat ``i``'s dome at time ``t``; before a pop-up appears only its legend entry
    shows (greyed: a click shows where it will be)."""
    east, north, z = _dome(sc, box, scale, threat, t)
    pop = f", pops up at t = {threat.appears_at:g} s" if threat.appears_at > 0 else ""
    name = f"threat {i + 1}{pop}"
    hover = (f"{name}<br>peak penalty {threat.height:g}; edge "
             f"({100 * THREAT_CUT_FRACTION:g} %) at "
             f"{threat_radius(threat.area):.0f} {sc.units}<extra></extra>")
    return go.Surface(
        x=east, y=north, z=z, colorscale=[[0, THREAT_COLOUR], [1, THREAT_COLOUR]],
        showscale=False, opacity=0.35, name=name, showlegend=True,
        visible=True if t >= threat.appears_at else "legendonly", hovertemplate=hover,
        lighting=dict(ambient=0.8, diffuse=0.3))


def _marker(name, x, y, z, colour, symbol, size, hover):
    return go.Scatter3d(x=[y], y=[x], z=[z], mode="markers", name=name,
                        marker=dict(color=colour, symbol=symbol, size=size,
                                    line=dict(color="black", width=2)),
                        hovertemplate=hover + "<extra></extra>")


def _moving(result, sc, box, scale, flight, t):
    """The traces that move, at time ``t``: vehicle, target, threat domes, flown vehicle."""
    traj = result.trajectory
    vx, vy = np.interp(t, traj["t"], traj["x"]), np.interp(t, traj["t"], traj["y"])
    ground = np.interp(t, traj["t"], traj["z"])
    if "altitude" in traj:
        vz = height = np.interp(t, traj["t"], traj["altitude"])
    else:
        vz, height = ground + scale.lift, ground
    u = sc.units
    traces = [_marker("vehicle", vx, vy, vz, PATH_COLOUR, "diamond", 9,
                      f"vehicle, t = {t:.2f} s<br>height {height:.1f} {u}<br>"
                      f"terrain {ground:.1f} {u}")]
    tx, ty = sc.target.position(t)
    tz = float(_clipped_heights(sc, box, tx, ty)) + scale.lift
    traces.append(_marker("target", tx, ty, tz, TARGET_COLOUR, "square", 6,
                          f"target, t = {t:.2f} s"))
    traces += [_dome_trace(sc, box, scale, i, th, t) for i, th in enumerate(sc.threats)]
    if flight is not None:
        fx, fy = np.interp(t, flight["t"], flight["x"]), np.interp(t, flight["t"], flight["y"])
        fz = float(np.interp(t, flight["t"], flight["altitude"]))
        traces.append(_marker("flown vehicle", fx, fy, fz, FLIGHT_COLOUR, "diamond", 8,
                              f"flown, t = {t:.2f} s<br>height {fz:.1f} {u}"))
    return traces


def _slider(names, times):
    def animate(frames):
        return ["animate", [frames, dict(mode="immediate", frame=dict(duration=0, redraw=True),
                                         transition=dict(duration=0))]]

    steps = [dict(label=f"{t:.1f}", method="animate", args=animate([n])[1])
             for n, t in zip(names, times)]
    play = dict(label="play", method="animate",
                args=[None, dict(mode="immediate", fromcurrent=True,
                                 frame=dict(duration=120, redraw=True),
                                 transition=dict(duration=0))])
    pause = dict(label="pause", method="animate", args=[[None], dict(mode="immediate")])
    sliders = [dict(steps=steps, active=0, x=0.08, len=0.9, y=0.02, font=dict(size=9),
                    currentvalue=dict(prefix="t = ", suffix=" s"))]
    menus = [dict(type="buttons", buttons=[play, pause], x=0.0, y=0.02, xanchor="left",
                  yanchor="bottom", direction="left", showactive=False)]
    return sliders, menus


def _scene(box, scale, units):
    lx, ly = box[1] - box[0], box[3] - box[2]
    lz = (scale.z_range[1] - scale.z_range[0]) * scale.exaggeration
    return dict(
        xaxis=dict(title=dict(text=f"y, east ({units})"), range=[box[2], box[3]], **PLAIN),
        yaxis=dict(title=dict(text=f"x, north ({units})"), range=[box[0], box[1]], **PLAIN),
        zaxis=dict(title=dict(text=f"height ({units})"), range=list(scale.z_range), **PLAIN),
        aspectmode="manual", aspectratio=dict(x=ly / scale.span, y=lx / scale.span,
                                              z=lz / scale.span),
        domain=dict(x=[0.0, 1.0], y=[0.12, 1.0]),  # the slider below
        camera=dict(eye=dict(x=-0.55, y=-0.8, z=1.35), center=dict(x=0, y=0, z=-0.1)))


def _times(result, flight):
    t = result.trajectory["t"]
    t_end = max(float(np.nanmax(t)), float(np.nanmax(flight["t"])) if flight else -math.inf)
    return np.linspace(float(np.nanmin(t)), t_end, min(MAX_FRAMES, max(len(t), 2)))


def view_figure(result: Result, flight: dict | None = None) -> go.Figure:
    """The 3-D figure of a result.

    Parameters
    ----------
    result : Result
        A solved (or read back) result; its ``scenario`` redraws terrain and threats. The
        trajectory's ``altitude`` and ``agl`` columns, when present, give the path's
        vertical profile; without them the path is drawn on the terrain.
    flight : dict, optional
        A flown path, the content of a FLIGHT.json (see :func:`flight_track`).

    Returns
    -------
    plotly.graph_objects.Figure
        Static traces (terrain, paths, start, target track) and, in every frame (named by
        its time in s), the vehicle, the target, the threat domes and the flown vehicle.

    Raises
    ------
    ValueError
        The result has no trajectory, or ``flight`` is malformed.
    tfopt.ScenarioError
        The result's scenario no longer validates (e.g. its DEM file has moved).
    """
    from tfopt.scenario import scenario_from_dict

    traj = result.trajectory
    t = np.asarray(traj.get("t", ()), dtype=float)
    if len(t) < 2 or not np.all(np.isfinite(t)) or not t[-1] > t[0]:
        raise ValueError("the result has no trajectory to view")
    track = flight_track(flight, result.scenario.get("units")) if flight is not None else None
    sc = scenario_from_dict(result.scenario)
    box = _region(sc, traj, track)
    x, y, Z = _terrain_grid(sc, box)
    z_all = [Z.ravel(), traj["z"], traj.get("altitude", []),
             track["altitude"] if track else []]
    scale = _Scale(box, np.concatenate([np.asarray(v, dtype=float) for v in z_all]))
    if sc.threats:
        scale.grow(float(Z.max()) + max(threat_radius(th.area) for th in sc.threats)
                   / scale.exaggeration + scale.lift)
    times = _times(result, track)
    static = [_terrain_trace(x, y, Z, sc.units), _path_trace(traj, sc, scale)]
    if track is not None:
        static.append(_flight_trace(track, sc, box))
    static.append(_marker("start", sc.start.x, sc.start.y,
                          float(_clipped_heights(sc, box, sc.start.x, sc.start.y)) + scale.lift,
                          "white", "circle", 6, "start"))
    if sc.target.speed > 0:
        tx, ty = sc.target.position(times)
        static.append(go.Scatter3d(x=ty, y=tx, z=_clipped_heights(sc, box, tx, ty) + scale.lift,
                                   mode="lines", name="target track", hoverinfo="skip",
                                   line=dict(color=TARGET_COLOUR, width=5)))
    moving = [_moving(result, sc, box, scale, track, t) for t in times]
    indices = list(range(len(static), len(static) + len(moving[0])))
    names = [f"{t:.9g}" for t in times]  # a frame's name is its time (s)
    frames = [go.Frame(name=n, data=m, traces=indices) for n, m in zip(names, moving)]
    sliders, menus = _slider(names, times)
    title = (f"{result_title(result, sc)}<br><sup>vertical exaggeration "
             f"{scale.exaggeration:g}x; threat domes end where the penalty is "
             f"{100 * THREAT_CUT_FRACTION:g} % of its peak (r = sqrt(area ln "
             f"{1 / THREAT_CUT_FRACTION:g})), drawn over the terrain</sup>")
    fig = go.Figure(data=static + moving[0], frames=frames)
    fig.update_layout(title=dict(text=title, x=0.02), scene=_scene(box, scale, sc.units),
                      sliders=sliders, updatemenus=menus, margin=dict(l=0, r=0, t=70, b=0),
                      legend=dict(x=0.01, y=0.92, bgcolor="rgba(255,255,255,0.7)"))
    return fig


def view_html(result: Result, flight: dict | None = None) -> str:
    """The figure of :func:`view_figure` as one HTML page with plotly.js embedded (no
    network access needed to open it; about 5 MB, most of it plotly.js)."""
    return view_figure(result, flight).to_html(include_plotlyjs=True, full_html=True,
                                               auto_play=False, div_id="tfopt-view")


def write_view(result: Result, path: str | Path, flight: dict | None = None) -> None:
    """Write :func:`view_html` of ``result`` (and ``flight``) to ``path`` atomically: on
    any error nothing is written and an existing file is left as it was."""
    write_text_atomic(path, view_html(result, flight))
