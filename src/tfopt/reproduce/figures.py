"""The paper's figures (Figs. 2-8), drawn from the solved cases."""

from __future__ import annotations

import io
import math
from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np
from matplotlib.colors import LightSource, ListedColormap, to_rgb
from PIL import Image

from tfopt.io import atomic_path
from tfopt.outputs.plotting import map_axes
from tfopt.reproduce.cases import closest_approach

DPI = 100
# the paper's frame for the single-hill figures (Figs. 3-7): x (north) 0..1000, y (east) 0..2000
HILL_BOX = (0.0, 1000.0, 0.0, 2000.0)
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
    from tfopt.scenario import model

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
                 f"b = {hill.area:g} {u}²", fontsize=10)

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
    ax.set_title(f"Fig. 4: wind magnitude, A = {v.strength:g} {u}/s, b = {v.area:g} {u}²",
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
        rad = math.sqrt(th.area)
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
        ax.add_patch(plt.Circle((th.y, th.x), math.sqrt(th.area), color=color, fill=False,
                                lw=1.0))
        ax.annotate(f"threat {i + 1}", (th.y, th.x + math.sqrt(th.area)), color=color,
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
        ax.add_patch(plt.Circle((cy, cx), math.sqrt(th.area), color=THREAT_COLORS[k],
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
                 f"{full.vehicle.eom} EOM\nthreat circles: radius sqrt(area), at t = 0 and "
                 "(dotted) at the nearest approach; purple X: where each path meets the target",
                 fontsize=10)
    _save(fig, path)


def fig8_popup(path: Path, cases, results) -> None:
    """Fig. 8: the original path on real terrain and three re-plans for a pop-up threat."""
    from tfopt.scenario import model

    original, popups = cases[0], cases[1:]
    sc = popups[0].scenario
    grid = model.dem_grid(sc)
    north, east, z = _trimmed_dem(grid)
    th = sc.threats[0]
    r_th = math.sqrt(th.area)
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
                                  "radius sqrt(area))"))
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


