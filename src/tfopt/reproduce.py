"""``tfopt reproduce OUTDIR``: the paper's figure set (Figs. 2-8) and a table of costs and times.

Every case is built from the scenarios in ``examples/`` and solved with each method asked for
(``tfopt.solve(scenario, method=m, seed=0)``); the figures show the first method's results.

* ``fig2_terrain.png``: the Jacksboro DEM (``jacksboro.toml``) in 3-D and hillshaded, with the
  planning region, start and target (the paper's Fig. 2 is a DEM near Columbus, Ohio).
* ``fig3_4_hill_wind.png``: the single hill (eq. 75) and the magnitude and direction of the
  circulating wind about it (eq. 75 with A = 20, b = 500000, clockwise).
* ``fig5_wind_paths.png``: the optimal paths in clockwise and counterclockwise wind (tangent
  EOM): ``hill_wind_clockwise.toml``, ``hill_wind_counterclockwise.toml``.
* ``fig6_moving_tangent.png``, ``fig7_moving_simplified.png``: ``moving_target_*.toml`` as the
  paper's three paths: Path 1 with the moving target only, Path 2 with threat 1 too, Path 3
  with both threats. Each path's closest approach to the moving centre of the first threat it
  ignores is marked (the paper's yellow x and green star) with the distance and the time.
* ``fig8_popup.png``: ``jacksboro_popup.toml``: the original path (the threat unknown) and
  three re-plans, the threat discovered at the paper's 17.2, 29.46 and 39.79 s of its ~90 s
  flight scaled to this flight's length (about 19%, 33% and 44% of it).
* ``table.md``, ``table.csv``: per case and method: J, final time, miss distance, success and
  the wall time of the solve.

Files are written atomically; on a terminal a progress bar counts the solves and figures.
"""

from __future__ import annotations

import copy
import csv
import io
import math
import sys
import time
import tomllib
from dataclasses import dataclass
from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np
from matplotlib.colors import LightSource, ListedColormap, to_rgb
from PIL import Image

from tfopt.io import atomic_path, write_text_atomic
from tfopt.outputs.plotting import map_axes

# the examples of a source checkout; an installed package is given its examples folder
EXAMPLES_DIR = Path(__file__).resolve().parents[2] / "examples"
DPI = 100
# the paper's frame for the single-hill figures (Figs. 3-7): x (north) 0..1000, y (east) 0..2000
HILL_BOX = (0.0, 1000.0, 0.0, 2000.0)
# Fig. 8: the threat found 17.2, 29.46 and 39.79 s into the "approximately 90 second flight"
PAPER_POPUP_TIMES_S = (17.2, 29.46, 39.79)
PAPER_POPUP_FLIGHT_S = 90.0
FIGURES = ("fig2_terrain.png", "fig3_4_hill_wind.png", "fig5_wind_paths.png",
           "fig6_moving_tangent.png", "fig7_moving_simplified.png", "fig8_popup.png")
TABLES = ("table.md", "table.csv")
COLUMNS = ("case", "figure", "eom", "method", "cost", "final_time_s", "miss_distance", "units",
           "success", "wall_time_s", "message")
MD_HEADERS = ("case", "EOM", "method", "J", "final time (s)", "miss distance", "success",
              "solve time (s)")
PATH_STYLES = ({"color": "tab:red", "ls": "--", "lw": 1.6, "zorder": 6},
               {"color": "tab:orange", "ls": "-.", "lw": 2.2, "zorder": 5},
               {"color": "darkred", "ls": "-", "lw": 3.4, "alpha": 0.55, "zorder": 4})
MEET_MARKERS = ({"marker": "x", "color": "gold", "ms": 12, "mew": 3},
                {"marker": "*", "color": "limegreen", "ms": 15, "mec": "k", "mew": 0.6})
THREAT_COLORS = ("tab:blue", "tab:cyan")
REPLAN_COLORS = ("magenta", "darkviolet", "crimson")
# the land colours of matplotlib's "terrain" map (its lowest fifth is sea blue)
TERRAIN_CMAP = ListedColormap(plt.cm.terrain(np.linspace(0.22, 1.0, 256)), name="land")
# colours drawn over the fields, kept exact when a figure is reduced to a palette
MARK_COLORS = ("red", "purple", "k", "white", "magenta", "darkviolet", "crimson",
               "tab:red", "tab:orange", "darkred", "gold", "limegreen", "tab:blue",
               "tab:cyan", "steelblue", "navy")
PALETTE_SIZE = 256


@dataclass(frozen=True)
class Case:
    """One scenario to solve: its name in the table and the figure it belongs to."""

    name: str
    figure: str
    scenario: object  # tfopt.Scenario

    @property
    def key(self) -> str:
        return f"{self.figure}: {self.name}"


# --------------------------------------------------------------------------- cases

EXAMPLE_NAMES = ("hill_wind_clockwise", "hill_wind_counterclockwise", "moving_target_tangent",
                 "moving_target_simplified", "jacksboro", "jacksboro_popup")


def check_examples(examples: Path) -> None:
    """Raise FileNotFoundError naming what is missing unless ``examples`` holds the cases."""
    missing = [n for n in EXAMPLE_NAMES if not (Path(examples) / f"{n}.toml").is_file()]
    if missing:
        raise FileNotFoundError(f"{examples}: not tfopt's examples folder (no "
                                f"{', '.join(m + '.toml' for m in missing)}); give the "
                                "examples folder of a source checkout")


def _example(name: str, examples: Path) -> dict:
    return tomllib.loads((Path(examples) / f"{name}.toml").read_text(encoding="utf-8"))


def _scenario(data: dict, source: str, examples: Path):
    from tfopt.scenario import scenario_from_dict

    return scenario_from_dict(data, source, base_dir=examples)


def _with_threats(data: dict, n: int) -> dict:
    d = copy.deepcopy(data)
    d["threats"] = data.get("threats", [])[:n]
    return d


def _static_cases(examples: Path) -> list[Case]:
    cases = [Case(f"{sense} wind", "fig5",
                  _scenario(_example(f"hill_wind_{sense}", examples),
                            f"hill_wind_{sense}.toml", examples))
             for sense in ("clockwise", "counterclockwise")]
    labels = ("path 1 (target only)", "path 2 (+ threat 1)", "path 3 (+ threats 1, 2)")
    for fig, eom in (("fig6", "tangent"), ("fig7", "simplified")):
        data = _example(f"moving_target_{eom}", examples)
        cases += [Case(f"moving target, {label}", fig,
                       _scenario(_with_threats(data, n), f"moving_target_{eom}.toml",
                                 examples))
                  for n, label in enumerate(labels)]
    popup = _example("jacksboro_popup", examples)
    cases.append(Case("Jacksboro, original (threat unknown)", "fig8",
                      _scenario(_with_threats(popup, 0), "jacksboro_popup.toml", examples)))
    return cases


def popup_times(original_final_time_s: float) -> list[float]:
    """Discovery times: the paper's, scaled from its ~90 s flight to this one's length."""
    scale = (original_final_time_s / PAPER_POPUP_FLIGHT_S
             if math.isfinite(original_final_time_s) else 1.0)
    return [t * scale for t in PAPER_POPUP_TIMES_S]


def _popup_cases(original_final_time_s: float, examples: Path) -> list[Case]:
    data = _example("jacksboro_popup", examples)
    cases = []
    for tp in popup_times(original_final_time_s):
        d = copy.deepcopy(data)
        for th in d["threats"]:
            th["appears_at"] = round(tp, 2)
        cases.append(Case(f"Jacksboro, threat found at {tp:.2f} s", "fig8",
                          _scenario(d, "jacksboro_popup.toml", examples)))
    return cases


# --------------------------------------------------------------------------- geometry

def closest_approach(traj: dict, threat) -> tuple[float, float, float, float]:
    """``(t, x, y, distance)``: where the path comes closest to the threat's moving centre at
    the same instant (exact on the piecewise-linear path between trajectory samples)."""
    t, x, y = (np.asarray(traj[k], dtype=float) for k in ("t", "x", "y"))
    cx, cy = threat.position(t)
    rel = np.column_stack([x - cx, y - cy])
    d = np.diff(rel, axis=0)
    dd = np.einsum("ij,ij->i", d, d)
    s = np.clip(-np.einsum("ij,ij->i", rel[:-1], d) / np.where(dd > 0, dd, 1.0), 0.0, 1.0)
    gap = np.hypot(*(rel[:-1] + s[:, None] * d).T)
    k = int(np.argmin(gap))
    tk = t[k] + s[k] * (t[k + 1] - t[k])
    return (float(tk), float(np.interp(tk, t, x)), float(np.interp(tk, t, y)),
            float(gap[k]))


# --------------------------------------------------------------------------- drawing helpers

def _save(fig, path: Path) -> None:
    """Write ``fig`` as a palette PNG: median-cut colours, dithered, for the fields and the
    exact colours of the marks (a hillshade stored as full RGB is two to three times larger)."""
    buf = io.BytesIO()
    fig.savefig(buf, dpi=DPI, format="png")
    plt.close(fig)
    buf.seek(0)
    image = Image.open(buf).convert("RGB")
    n_fields = PALETTE_SIZE - len(MARK_COLORS)
    fields = image.quantize(n_fields, method=Image.Quantize.MEDIANCUT)
    palette = (fields.getpalette() + [0] * 3 * n_fields)[:3 * n_fields]
    # dithered, so that smooth shading does not band
    index = np.array(image.quantize(palette=fields, dither=Image.Dither.FLOYDSTEINBERG))
    rgb = np.asarray(image).astype(np.int32)
    packed = (rgb[..., 0] << 16) | (rgb[..., 1] << 8) | rgb[..., 2]
    for k, name in enumerate(MARK_COLORS):
        r, g, b = (round(255 * c) for c in to_rgb(name))
        index[packed == (r << 16) | (g << 8) | b] = n_fields + k
        palette += [r, g, b]
    reduced = Image.frombytes("P", fields.size, np.ascontiguousarray(index).tobytes())
    reduced.putpalette(palette)
    with atomic_path(path) as tmp:
        reduced.save(tmp, format="PNG", optimize=True)


def _colorbar(fig, mappable, ax, label: str) -> None:
    """A colorbar exactly as tall as the (aspect-fixed) map beside it."""
    fig.colorbar(mappable, cax=ax.inset_axes([1.02, 0.0, 0.025, 1.0]), label=label)


def _grid(box, n_x, n_y):
    x0, x1, y0, y1 = box
    return np.meshgrid(np.linspace(x0, x1, n_x), np.linspace(y0, y1, n_y), indexing="ij")


def _terrain_grid(sc, box, n_x, n_y):
    from tfopt.outputs.plotting import terrain_heights

    X, Y = _grid(box, n_x, n_y)
    Z = terrain_heights(sc, X, Y)
    return X, Y, Z


def _wind_grid(sc, box, n_x, n_y):
    from tfopt.outputs.plotting import wind_field

    X, Y = _grid(box, n_x, n_y)
    return (X, Y, *wind_field(sc, X, Y))


def _box(xs, ys, base=HILL_BOX, pad_fraction=0.03):
    """``base`` grown to hold the points ``(xs, ys)`` with a little room."""
    x0, x1, y0, y1 = base
    pad = pad_fraction * max(x1 - x0, y1 - y0)
    xs, ys = np.asarray(xs, dtype=float), np.asarray(ys, dtype=float)
    if xs.size:
        x0, x1 = min(x0, xs.min() - pad), max(x1, xs.max() + pad)
        y0, y1 = min(y0, ys.min() - pad), max(y1, ys.max() + pad)
    return x0, x1, y0, y1


def _hill_background(ax, sc, box, cmap="Greys", alpha=0.45):
    """Filled contours of the hill terrain over ``box``; the contour set (for a colorbar)."""
    x0, x1, y0, y1 = box
    X, Y, Z = _terrain_grid(sc, box, int((x1 - x0) / 10) + 1, int((y1 - y0) / 10) + 1)
    levels = plt.MaxNLocator(8).tick_values(0.0, max(float(Z.max()), 1.0))
    cf = ax.contourf(Y, X, Z, levels=levels, cmap=cmap, alpha=alpha)
    ax.contour(Y, X, Z, levels=levels[1:], colors="0.4", linewidths=0.5)
    map_axes(ax, sc.units, box, labelsize=8)
    return cf


def _quiver(ax, sc, box, color="steelblue", spacing=100.0):
    x0, x1, y0, y1 = box
    n_x, n_y = int((x1 - x0) / spacing) + 1, int((y1 - y0) / spacing) + 1
    X, Y, U, V = _wind_grid(sc, (x0 + spacing / 2, x0 + spacing * (n_x - 0.5),
                                 y0 + spacing / 2, y0 + spacing * (n_y - 0.5)), n_x, n_y)
    # an arrow of the vortex's peak speed is one grid spacing long
    return ax.quiver(Y, X, V, U, color=color, alpha=0.85, width=0.0028, angles="xy",
                     scale_units="xy", scale=sc.wind.vortices[0].strength / spacing)


def _start_marker(ax, sc, offset=(0.0, 0.0)):
    ax.plot(sc.start.y - offset[1], sc.start.x - offset[0], "o", color="red", mec="k", ms=8,
            ls="", zorder=8, label="start")


def _target_marker(ax, sc, t, offset=(0.0, 0.0), label="target"):
    tx, ty = sc.target.position(t if math.isfinite(t) else 0.0)
    ax.plot(ty - offset[1], tx - offset[0], "X", color="purple", mec="k", ms=10, ls="",
            zorder=8, label=label)


def _cost_line(result) -> str:
    if not len(result.trajectory["t"]):
        return "no solution"
    text = f"J = {result.cost:.6g}, tf = {result.final_time:.5g} s"
    return text if result.success else text + " (FAILED)"


def _trimmed_dem(grid):
    """The DEM without its nodata border (a reprojected grid has nodata corners)."""
    z = grid.z
    i0, i1, j0, j1 = 0, z.shape[0], 0, z.shape[1]
    while np.isnan(z[i0:i1, j0:j1]).any():
        bad = np.isnan(z[i0:i1, j0:j1])
        k = int(np.argmax([bad[0].sum(), bad[-1].sum(), bad[:, 0].sum(), bad[:, -1].sum()]))
        i0, i1, j0, j1 = (i0 + (k == 0), i1 - (k == 1), j0 + (k == 2), j1 - (k == 3))
    return grid.north[i0:i1], grid.east[j0:j1], z[i0:i1, j0:j1]


def _hillshade(ax, north, east, z, offset, vert_exag=3.0):
    """Hillshaded terrain colours; the matching ScalarMappable for a colorbar."""
    norm = plt.Normalize(float(z.min()), float(z.max()))
    cell = float(east[1] - east[0])
    # LightSource takes row 0 as the top (north) row
    shade = LightSource(azdeg=315, altdeg=45).shade(
        z[::-1], cmap=TERRAIN_CMAP, norm=norm, blend_mode="soft", vert_exag=vert_exag,
        dx=cell, dy=cell)
    ax.imshow(shade, origin="upper", interpolation="bilinear",
              extent=(east[0] - offset[1], east[-1] - offset[1], north[0] - offset[0],
                      north[-1] - offset[0]))
    return plt.cm.ScalarMappable(cmap=TERRAIN_CMAP, norm=norm)


def _origin_note(grid, offset) -> str:
    where = " (UTM northing, easting)" if grid.georeferenced else ""
    return f"origin x = {offset[0]:.0f} m, y = {offset[1]:.0f} m{where}"


# --------------------------------------------------------------------------- figures

def fig2_terrain(path: Path, sc) -> None:
    """Fig. 2: the real terrain: the planning region in 3-D, the whole DEM hillshaded."""
    from tfopt import model

    grid = model.dem_grid(sc)
    north, east, z = _trimmed_dem(grid)
    offset = (float(north[0]), float(east[0]))
    x0, x1, y0, y1 = model.planning_region(sc)
    fig = plt.figure(figsize=(13, 5.8), layout="constrained")
    ax3 = fig.add_subplot(1, 2, 1, projection="3d")
    i = (north >= x0) & (north <= x1)
    j = (east >= y0) & (east <= y1)
    E, N = np.meshgrid(east[j] - offset[1], north[i] - offset[0])
    zr = z[np.ix_(i, j)]
    norm = plt.Normalize(float(z.min()), float(z.max()))
    surf = ax3.plot_surface(E, N, zr, cmap=TERRAIN_CMAP, norm=norm, linewidth=0,
                            antialiased=False, rcount=120, ccount=120)
    ax3.set_box_aspect((np.ptp(E), np.ptp(N), 0.35 * max(np.ptp(E), np.ptp(N))))
    ax3.view_init(elev=35, azim=-110)
    ax3.zaxis.set_major_locator(plt.MaxNLocator(4))
    ax3.set_xlabel(f"y, east ({sc.units})", fontsize=8, labelpad=6)
    ax3.set_ylabel(f"x, north ({sc.units})", fontsize=8, labelpad=6)
    ax3.set_zlabel(f"height ({sc.units})", fontsize=8, labelpad=6)
    ax3.tick_params(labelsize=7)
    ax3.set_title("Terrain elevation of the planning region", fontsize=10)
    fig.colorbar(surf, ax=ax3, shrink=0.55, pad=0.08, label=f"height ({sc.units})")

    ax = fig.add_subplot(1, 2, 2)
    sm = _hillshade(ax, north, east, z, offset)
    ax.add_patch(plt.Rectangle((y0 - offset[1], x0 - offset[0]), y1 - y0, x1 - x0, fill=False,
                               ec="k", lw=1.4, ls="--", label="planning region"))
    _start_marker(ax, sc, offset)
    _target_marker(ax, sc, 0.0, offset)
    map_axes(ax, sc.units, (north[0], north[-1], east[0], east[-1]), offset, labelsize=8)
    ax.set_title(f"The whole DEM, hillshaded; {_origin_note(grid, offset)}", fontsize=9)
    ax.legend(loc="upper left", fontsize=8, framealpha=0.9)
    _colorbar(fig, sm, ax, f"height ({sc.units})")
    fig.suptitle("Fig. 2: real terrain: the USGS DEM near the Jacksboro fault, Tennessee "
                 "(smoothed as the solver sees it)", fontsize=11)
    _save(fig, path)


def _surface(ax, Y, X, Z, cmap, zlabel, units):
    ax.plot_surface(Y, X, Z, cmap=cmap, linewidth=0, antialiased=False)
    ax.set_box_aspect((2.0, 1.0, 0.7))
    ax.view_init(elev=30, azim=-60)
    ax.zaxis.set_major_locator(plt.MaxNLocator(4))
    ax.set_xlabel(f"y, east ({units})", fontsize=8)
    ax.set_ylabel(f"x, north ({units})", fontsize=8)
    ax.set_zlabel(zlabel, fontsize=8)
    ax.tick_params(labelsize=7)


def fig3_4_hill_wind(path: Path, sc) -> None:
    """Figs. 3-4: the single hill and the circulating wind's magnitude, in 3-D and overhead."""
    u = sc.units
    v = sc.wind.vortices[0]
    hill = sc.terrain.hills[0]
    fig = plt.figure(figsize=(14, 8.6), layout="constrained")
    ax = fig.add_subplot(2, 2, 1, projection="3d")
    X, Y, Z = _terrain_grid(sc, HILL_BOX, 51, 101)
    _surface(ax, Y, X, Z, TERRAIN_CMAP, f"height ({u})", u)
    ax.set_title(f"Fig. 3: the hill, f = A exp(-r²/b), A = {hill.height:g} {u}, "
                 f"b = {hill.width:g} {u}²", fontsize=10)

    ax = fig.add_subplot(2, 2, 2)
    cf = _hill_background(ax, sc, HILL_BOX, cmap=TERRAIN_CMAP, alpha=1.0)
    _start_marker(ax, sc)
    _target_marker(ax, sc, 0.0)
    ax.legend(loc="lower right", fontsize=8)
    ax.set_title("Fig. 3: overhead view", fontsize=10)
    _colorbar(fig, cf, ax, f"height ({u})")

    ax = fig.add_subplot(2, 2, 3, projection="3d")
    X, Y, U, V = _wind_grid(sc, HILL_BOX, 51, 101)
    _surface(ax, Y, X, np.hypot(U, V), "Blues", f"|w| ({u}/s)", u)
    ax.set_title(f"Fig. 4: wind magnitude, A = {v.strength:g} {u}/s, b = {v.width:g} {u}²",
                 fontsize=10)

    ax = fig.add_subplot(2, 2, 4)
    X, Y, U, V = _wind_grid(sc, HILL_BOX, 101, 201)
    levels = np.linspace(0.0, v.strength, 11)
    cw = ax.contourf(Y, X, np.hypot(U, V), levels=levels, cmap="Blues")
    _quiver(ax, sc, HILL_BOX, color="k")
    map_axes(ax, u, HILL_BOX, labelsize=8)
    ax.set_title(f"Fig. 4: overhead, |w| and its direction ({v.direction})", fontsize=10)
    _colorbar(fig, cw, ax, f"|w| ({u}/s)")
    _save(fig, path)


def fig5_wind_paths(path: Path, cases, results) -> None:
    """Fig. 5: the optimal paths in clockwise and counterclockwise wind (tangent EOM)."""
    trajs = [results[c.key].trajectory for c in cases]
    box = _box(np.concatenate([t["x"] for t in trajs]), np.concatenate([t["y"] for t in trajs]))
    fig, axes = plt.subplots(1, 2, figsize=(14, 4.9), layout="constrained")
    for ax, case, tr in zip(axes, cases, trajs):
        sc, r = case.scenario, results[case.key]
        cf = _hill_background(ax, sc, box)
        _quiver(ax, sc, box)
        if len(tr["t"]):
            ax.plot(tr["y"], tr["x"], color="red", lw=2.2, zorder=6, label="optimal path")
        _start_marker(ax, sc)
        _target_marker(ax, sc, r.final_time)
        ax.set_title(f"{sc.wind.vortices[0].direction} wind: {_cost_line(r)}, "
                     f"ψ0 = {r.initial_heading_deg:.2f}°", fontsize=10)
    _colorbar(fig, cf, axes[-1], f"height ({sc.units})")
    handles, labels = axes[0].get_legend_handles_labels()
    strength = sc.wind.vortices[0].strength
    handles.append(plt.Line2D([], [], color="steelblue", marker=r"$\rightarrow$", ms=14,
                              ls=""))
    labels.append(f"wind (arrow of {strength:g} {sc.units}/s = 100 {sc.units})")
    fig.legend(handles, labels, loc="outside lower center", ncols=4, fontsize=9)
    fig.suptitle(f"Fig. 5: optimal paths from ({sc.start.x:g}, {sc.start.y:g}) to "
                 f"({sc.target.x:g}, {sc.target.y:g}) in a circulating wind, local tangent "
                 "plane EOM", fontsize=11)
    _save(fig, path)


def fig_moving(path: Path, cases, results, number: int) -> None:
    """Figs. 6-7: paths 1-3 with the moving target and 0, 1, 2 moving threats."""
    full = cases[-1].scenario  # path 3 knows both threats
    solved = [results[c.key] for c in cases]
    tf_max = max((r.final_time for r in solved if math.isfinite(r.final_time)), default=0.0)
    ts = np.linspace(0.0, tf_max, 50)
    xs = [*np.concatenate([r.trajectory["x"] for r in solved])]
    ys = [*np.concatenate([r.trajectory["y"] for r in solved])]
    for th in full.threats:
        rad = math.sqrt(th.width)
        for t in (0.0, tf_max):
            cx, cy = th.position(t)
            xs += [cx - rad, cx + rad]
            ys += [cy - rad, cy + rad]
    box = _box(xs, ys)
    fig, ax = plt.subplots(figsize=(12, 7.4), layout="constrained")
    cf = _hill_background(ax, full, box)
    tx, ty = full.target.position(ts)
    ax.plot(ty, tx, color="purple", lw=3, label="target track")
    ax.plot(full.target.y, full.target.x, "s", color="purple", ms=6)
    for i, (th, color) in enumerate(zip(full.threats, THREAT_COLORS)):
        tx, ty = th.position(ts)
        ax.plot(ty, tx, color=color, lw=2.5,
                label=f"threat {i + 1} track ({th.speed:g} {full.units}/s)")
        ax.plot(th.y, th.x, "s", color=color, ms=6)
        ax.add_patch(plt.Circle((th.y, th.x), math.sqrt(th.width), color=color, fill=False,
                                lw=1.0))
        ax.annotate(f"threat {i + 1}", (th.y, th.x + math.sqrt(th.width)), color=color,
                    fontsize=9, ha="center", va="bottom", fontweight="bold")
    _start_marker(ax, full)
    for k, (case, r, style) in enumerate(zip(cases, solved, PATH_STYLES)):
        tr = r.trajectory
        if not len(tr["t"]):
            continue
        ax.plot(tr["y"], tr["x"], **style, label=f"path {k + 1}: {_cost_line(r)}")
        _target_marker(ax, case.scenario, r.final_time, label=None)
        if k >= len(full.threats):
            continue
        # the first threat this path ignores: where the two come closest at the same instant
        th = full.threats[k]
        tk, xk, yk, dist = closest_approach(tr, th)
        cx, cy = th.position(tk)
        ax.plot([yk, cy], [xk, cx], color=THREAT_COLORS[k], lw=0.8, ls=":")
        ax.add_patch(plt.Circle((cy, cx), math.sqrt(th.width), color=THREAT_COLORS[k],
                                fill=False, lw=1.0, ls=":"))
        ax.plot(yk, xk, ls="", zorder=9, **MEET_MARKERS[k],
                label=f"path {k + 1} nearest threat {k + 1}: {dist:.0f} {full.units} at "
                      f"t = {tk:.2f} s")
        ax.annotate(f"{dist:.0f} {full.units}", (yk, xk), xytext=(10, -16),
                    textcoords="offset points", fontsize=8, zorder=10,
                    bbox={"boxstyle": "round", "fc": "white", "alpha": 0.85})
    _colorbar(fig, cf, ax, f"height ({full.units})")
    fig.legend(*ax.get_legend_handles_labels(), loc="outside lower center", ncols=3,
               fontsize=8)
    ax.set_title(f"Fig. {number}: paths with a moving target and two moving threats, "
                 f"{full.vehicle.eom} EOM\nthreat circles: radius sqrt(width), at t = 0 and "
                 "(dotted) at the nearest approach; purple X: where each path meets the target",
                 fontsize=10)
    _save(fig, path)


def fig8_popup(path: Path, cases, results) -> None:
    """Fig. 8: the original path on real terrain and three re-plans for a pop-up threat."""
    from tfopt import model

    original, popups = cases[0], cases[1:]
    sc = popups[0].scenario
    grid = model.dem_grid(sc)
    north, east, z = _trimmed_dem(grid)
    th = sc.threats[0]
    r_th = math.sqrt(th.width)
    xs = [sc.start.x, sc.target.x, th.x - r_th, th.x + r_th]
    ys = [sc.start.y, sc.target.y, th.y - r_th, th.y + r_th]
    for c in cases:
        xs += list(results[c.key].trajectory["x"])
        ys += list(results[c.key].trajectory["y"])
    pad = 0.12 * max(max(xs) - min(xs), max(ys) - min(ys))
    box = (max(min(xs) - pad, north[0]), min(max(xs) + pad, north[-1]),
           max(min(ys) - pad, east[0]), min(max(ys) + pad, east[-1]))
    margin = 2 * grid.cell
    i = (north >= box[0] - margin) & (north <= box[1] + margin)
    j = (east >= box[2] - margin) & (east <= box[3] + margin)
    offset = (float(north[0]), float(east[0]))
    fig, ax = plt.subplots(figsize=(9.5, 9.0), layout="constrained")
    zr = z[np.ix_(i, j)]
    sm = _hillshade(ax, north[i], east[j], zr, offset, vert_exag=2.0)
    ax.contour(east[j] - offset[1], north[i] - offset[0], zr, levels=12, colors="k",
               linewidths=0.3, alpha=0.4)
    ax.add_patch(plt.Circle((th.y - offset[1], th.x - offset[0]), r_th, color="red",
                            alpha=0.3, ec="darkred", lw=1.5,
                            label=f"pop-up threat: a {th.height:g} {sc.units} hill (circle: "
                                  "radius sqrt(width))"))
    r0 = results[original.key]
    if len(r0.trajectory["t"]):
        ax.plot(r0.trajectory["y"] - offset[1], r0.trajectory["x"] - offset[0], color="k",
                lw=2.4, label=f"original path: {_cost_line(r0)}")
    for case, color, ls in zip(popups, REPLAN_COLORS, ("-", "--", "-.")):
        r = results[case.key]
        if len(r.plans) < 2 or not len(r.plans[1].trajectory.get("t", [])):
            continue
        tp = r.plans[1].time_made
        tr = r.plans[1].trajectory
        ax.plot(tr["y"] - offset[1], tr["x"] - offset[0], color=color, lw=2.0, ls=ls,
                label=f"re-plan, threat found at t = {tp:.2f} s: flown {_cost_line(r)}")
        ax.plot(tr["y"][0] - offset[1], tr["x"][0] - offset[0], "*", color="red", mec="k",
                ms=16, zorder=9)
        ax.annotate(f"t = {tp:.2f} s", (tr["y"][0] - offset[1], tr["x"][0] - offset[0]),
                    xytext=(12, -4), textcoords="offset points", fontsize=8, zorder=10,
                    bbox={"boxstyle": "round", "fc": "white", "alpha": 0.85})
    ax.plot([], [], "*", color="red", mec="k", ms=12, ls="", label="threat discovered")
    _start_marker(ax, sc, offset)
    _target_marker(ax, sc, 0.0, offset)
    map_axes(ax, sc.units, box, offset, labelsize=8)
    _colorbar(fig, sm, ax, f"height ({sc.units})")
    fig.legend(*ax.get_legend_handles_labels(), loc="outside lower center", ncols=2,
               fontsize=8)
    ax.set_title("Fig. 8: trajectories with a pop-up threat, local tangent plane EOM, "
                 f"Jacksboro DEM\n{_origin_note(grid, offset)}", fontsize=10)
    _save(fig, path)


# --------------------------------------------------------------------------- tables

def _fmt(v, spec):
    return "—" if v is None or not math.isfinite(v) else format(v, spec)


def _write_tables(rows: list[dict], outdir: Path) -> None:
    buf = io.StringIO()
    writer = csv.DictWriter(buf, fieldnames=COLUMNS, lineterminator="\n")
    writer.writeheader()
    writer.writerows(rows)
    write_text_atomic(outdir / "table.csv", buf.getvalue())
    lines = ["| " + " | ".join(MD_HEADERS) + " |", "|" + "---|" * len(MD_HEADERS)]
    for r in rows:
        lines.append("| " + " | ".join([
            f"{r['figure']}: {r['case']}", r["eom"], r["method"], _fmt(r["cost"], ".4f"),
            _fmt(r["final_time_s"], ".3f"), _fmt(r["miss_distance"], ".2e") + f" {r['units']}",
            "yes" if r["success"] else "**no**", _fmt(r["wall_time_s"], ".2f")]) + " |")
    write_text_atomic(outdir / "table.md", "\n".join(lines) + "\n")


# --------------------------------------------------------------------------- driver

def reproduce(outdir, quiet: bool = False, methods=("auto", "paper"),
              examples=EXAMPLES_DIR) -> list[dict]:
    """Solve the paper's cases and write its figures and a table of results into ``outdir``.

    Parameters
    ----------
    outdir : path
        Created if missing; the files listed in :data:`FIGURES` and :data:`TABLES` are
        written into it (atomically each).
    quiet : bool
        No progress bar (there is none either when stderr is not a terminal).
    methods : sequence of str
        Solver methods; each case is solved by each (seed 0). The figures show the first.
    examples : path
        The examples folder the cases are built from (default: the source checkout's).

    Returns
    -------
    list of dict
        The table's rows (keys :data:`COLUMNS`), in the order written.
    """
    from tqdm import tqdm

    import tfopt
    from tfopt.methods import METHOD_NAMES

    methods = tuple(methods)
    unknown = [m for m in methods if m not in METHOD_NAMES]
    if not methods or unknown:
        raise ValueError(f"methods {methods!r}: choose from {', '.join(METHOD_NAMES)}")
    examples = Path(examples)
    check_examples(examples)
    outdir = Path(outdir)
    outdir.mkdir(parents=True, exist_ok=True)
    cases = _static_cases(examples)
    n_steps = (len(cases) + len(PAPER_POPUP_TIMES_S)) * len(methods) + len(FIGURES)
    results: dict[str, dict[str, object]] = {m: {} for m in methods}
    rows = []
    with tqdm(total=n_steps, unit="step", disable=quiet or not sys.stderr.isatty(),
              desc="reproduce") as bar:

        def run(case_list):
            for case in case_list:
                for m in methods:
                    bar.set_postfix_str(f"{case.figure} {case.name} [{m}]")
                    clock = time.perf_counter()
                    r = tfopt.solve(case.scenario, method=m, seed=0)
                    wall = time.perf_counter() - clock
                    results[m][case.key] = r
                    rows.append({"case": case.name, "figure": case.figure,
                                 "eom": case.scenario.vehicle.eom, "method": m,
                                 "cost": r.cost, "final_time_s": r.final_time,
                                 "miss_distance": r.miss_distance,
                                 "units": case.scenario.units, "success": r.success,
                                 "wall_time_s": wall, "message": r.message})
                    bar.update()

        run(cases)
        popups = _popup_cases(results[methods[0]][cases[-1].key].final_time, examples)
        run(popups)
        cases += popups
        shown = results[methods[0]]
        by_fig = {f: [c for c in cases if c.figure == f]
                  for f in ("fig5", "fig6", "fig7", "fig8")}
        drawings = (
            (fig2_terrain, _scenario(_example("jacksboro", examples), "jacksboro.toml",
                                     examples)),
            (fig3_4_hill_wind, by_fig["fig5"][0].scenario),
            (fig5_wind_paths, by_fig["fig5"], shown),
            (fig_moving, by_fig["fig6"], shown, 6),
            (fig_moving, by_fig["fig7"], shown, 7),
            (fig8_popup, by_fig["fig8"], shown))
        for name, (draw, *args) in zip(FIGURES, drawings):
            bar.set_postfix_str(name)
            draw(outdir / name, *args)
            bar.update()
        _write_tables(rows, outdir)
    return rows
