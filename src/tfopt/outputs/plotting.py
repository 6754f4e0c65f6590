"""Figures of a result: a hillshaded map with the path, threats and target, and profiles.

Works from a :class:`~tfopt.result.Result` (or one read back from JSON): the scenario it
carries is enough to redraw the fields.
"""

from __future__ import annotations

import math

import matplotlib.pyplot as plt
import numpy as np
from matplotlib.colors import LightSource

from tfopt.io import save_png

MAX_THREAT_LABELS = 12  # beyond this many threats labels overlap: one legend entry instead


def _scenario(result):
    from tfopt.scenario import Scenario

    return Scenario.model_validate(result.scenario)


def _extent(result, sc, margin=0.15):
    """The map's box ``(xmin, xmax, ymin, ymax)``: the route, the target's track and the
    hills with ``margin`` of their span around, cut to the DEM's planning region where there
    is one (beyond it the spline's end pieces extrapolate: stripes, not terrain)."""
    xs = [sc.start.x, sc.target.x, *result.trajectory["x"]]
    ys = [sc.start.y, sc.target.y, *result.trajectory["y"]]
    tf = result.final_time if math.isfinite(result.final_time) else 0.0
    xt, yt = sc.target.position(tf)
    xs.append(xt)
    ys.append(yt)
    for h in sc.terrain.hills:
        xs.append(h.x)
        ys.append(h.y)
    span = max(max(xs) - min(xs), max(ys) - min(ys), 1.0)
    box = (min(xs) - margin * span, max(xs) + margin * span,
           min(ys) - margin * span, max(ys) + margin * span)
    if sc.terrain.dem is None:
        return box
    from tfopt.scenario import model

    bx, by = model.field_arrays(sc).dem[:2]
    return (max(box[0], float(bx[0])), min(box[1], float(bx[-1])),
            max(box[2], float(by[0])), min(box[3], float(by[-1])))


def terrain_heights(sc, x, y):
    """Terrain height of scenario ``sc`` on arrays of points (any shape)."""
    from tfopt.core.fields import heights
    from tfopt.scenario import model

    x, y = np.asarray(x, float), np.asarray(y, float)
    fld = model.field_arrays(sc)
    return heights(x.ravel(), y.ravel(), fld).reshape(x.shape)


def threat_exposure(sc, x, y, t):
    """Threat penalty along a flown path, each threat counted from the time it appears."""
    from tfopt.core.fields import penalties
    from tfopt.scenario import model

    fld = model.field_arrays(sc, known_at=math.inf)
    x, y, t = (np.ascontiguousarray(v, dtype=float) for v in (x, y, t))
    p = np.zeros_like(t)
    for k, th in enumerate(sc.threats):
        one = fld._replace(threats=fld.threats[k:k + 1])
        p += np.where(t >= th.appears_at, penalties(x, y, t, one), 0.0)
    return p


def wind_field(sc, x, y):
    """Wind (u, v) of scenario ``sc`` on arrays of points: two arrays of their shape."""
    from tfopt.core.fields import winds
    from tfopt.scenario import model

    x, y = np.asarray(x, float), np.asarray(y, float)
    uv = winds(x.ravel(), y.ravel(), model.field_arrays(sc))
    return uv[:, 0].reshape(x.shape), uv[:, 1].reshape(x.shape)


def draw_map(ax, result, n=160):
    """Terrain (hillshade + contours), threats, target track and the path coloured by time."""
    sc = _scenario(result)
    x0, x1, y0, y1 = _extent(result, sc)
    X, Y = np.meshgrid(np.linspace(x0, x1, n), np.linspace(y0, y1, n), indexing="ij")
    Z = terrain_heights(sc, X, Y)
    # map view: east (y) to the right, north (x) up; arrays are indexed [x, y]
    extent = (y0, y1, x0, x1)
    if np.ptp(Z) > 0:
        ls = LightSource(azdeg=315, altdeg=45)
        lo, hi = float(Z.min()), float(Z.max())
        norm = plt.Normalize(lo - 0.25 * (hi - lo), hi + 0.05 * (hi - lo))
        shade = ls.shade(Z[::-1], cmap=plt.cm.terrain, norm=norm, blend_mode="soft",
                         vert_exag=1.0, dx=(y1 - y0) / n, dy=(x1 - x0) / n)
        ax.imshow(shade, extent=extent, origin="upper", aspect="equal")
        cs = ax.contour(Y, X, Z, levels=10, colors="k", linewidths=0.5, alpha=0.6)
        ax.clabel(cs, fontsize=6, fmt="%.0f")
    if sc.wind.vortices or any(sc.wind.uniform):
        m = 15
        WX, WY = np.meshgrid(np.linspace(x0, x1, m), np.linspace(y0, y1, m), indexing="ij")
        U, W = wind_field(sc, WX, WY)
        ax.quiver(WY.ravel(), WX.ravel(), W.ravel(), U.ravel(), color="steelblue", alpha=0.7,
                  width=0.003, label="wind")
    tf = result.final_time if math.isfinite(result.final_time) else 0.0
    traj = result.trajectory
    for i, th in enumerate(sc.threats):
        r = math.sqrt(th.area)
        cx, cy = th.position(max(th.appears_at, 0.0))
        style = dict(color="red", fill=False, lw=1.2, ls="--" if th.appears_at > 0 else "-")
        ax.add_patch(plt.Circle((cy, cx), r, **style))
        if len(sc.threats) <= MAX_THREAT_LABELS:
            label = f"threat {i + 1}" + (f" (pops up t={th.appears_at:g} s)"
                                         if th.appears_at > 0 else "")
            ax.annotate(label, (cy, cx), color="darkred", fontsize=7, ha="center")
        if th.speed > 0:
            tx, ty = th.position(np.linspace(0.0, tf, 5))
            ax.plot(ty, tx, color="red", lw=1, alpha=0.8)
            ax.plot(ty[1:], tx[1:], "o", color="red", ms=3)
            for cx, cy in zip(tx[1:], ty[1:]):
                ax.add_patch(plt.Circle((cy, cx), r, color="red", fill=False, lw=0.5,
                                        alpha=0.5))
        if th.appears_at > 0 and len(traj["t"]):
            k = np.searchsorted(traj["t"], th.appears_at)
            if k < len(traj["t"]):
                ax.plot(traj["y"][k], traj["x"][k], "*", color="magenta", ms=12,
                        label=f"re-plan at t={th.appears_at:g} s")
    if len(sc.threats) > MAX_THREAT_LABELS:  # one legend line instead of a label each
        ax.plot([], [], color="red", lw=1.2, label=f"{len(sc.threats)} threats (radius "
                "sqrt(area); dashed: pop-ups)")
    if sc.target.speed > 0:
        tx, ty = sc.target.position(np.linspace(0.0, tf, 50))
        ax.plot(ty, tx, color="purple", lw=2, label="target track")
    tx, ty = sc.target.position(tf)
    ax.plot(ty, tx, "X", color="purple", ms=9, label="target")
    ax.plot(sc.start.y, sc.start.x, "o", color="white", mec="k", ms=8, label="start")
    if len(result.plans) > 1:
        for k, p in enumerate(result.plans[:-1]):
            # what each superseded plan would have flown after the re-plan
            tr, t_next = p.trajectory, result.plans[k + 1].time_made
            if tr.get("t") is not None and len(tr["t"]):
                after = tr["t"] >= t_next
                ax.plot(tr["y"][after], tr["x"][after], color="k", lw=1.0, ls="--",
                        label="original plan" if k == 0 else None)
    if len(traj["t"]):
        sca = ax.scatter(traj["y"], traj["x"], c=traj["t"], cmap="plasma", s=4, zorder=5)
        ax.figure.colorbar(sca, ax=ax, label="time (s)", fraction=0.035, pad=0.02)
    map_axes(ax, sc.units, (x0, x1, y0, y1))
    ax.legend(loc="best", fontsize=7)
    ax.set_title(result_title(result, sc), fontsize=9)


def map_axes(ax, units, box, offset=(0.0, 0.0), labelsize=7):
    """A map view of ``box = (xmin, xmax, ymin, ymax)``: east (y) to the right, north (x)
    up, equal scales, coordinates shifted by ``offset`` (x, y)."""
    x0, x1, y0, y1 = box
    ax.set_xlim(y0 - offset[1], y1 - offset[1])
    ax.set_ylim(x0 - offset[0], x1 - offset[0])
    ax.set_aspect("equal")
    ax.ticklabel_format(useOffset=False, style="plain")  # UTM metres, not 1e6 + offsets
    ax.set_xlabel(f"y, east ({units})")
    ax.set_ylabel(f"x, north ({units})")
    ax.tick_params(labelsize=labelsize)


def result_title(result, sc) -> str:
    """``NAME: J = ..., tf = ... s`` (FAILED appended when it did not succeed)."""
    return (f"{sc.name or 'tfopt'}: J = {result.cost:.4g}, tf = {result.final_time:.4g} s"
            + ("" if result.success else " (FAILED)"))


def draw_profile(ax, result):
    """Heights along the path against time: the planner's (smoothed) terrain, and with a
    vertical profile the raw ground, the band between ``min_clearance`` and ``clearance``
    above it, and the profile flown; the threat penalty on its own axis."""
    sc = _scenario(result)
    traj = result.trajectory
    t = traj["t"]
    if not len(t):
        return
    u = sc.units
    ax.plot(t, traj["z"], color="saddlebrown", lw=1, label=f"terrain, as planned ({u})")
    if "altitude" in traj and "agl" in traj:
        ground = traj["altitude"] - traj["agl"]
        f = result.flight
        ax.plot(t, ground, color="k", lw=0.8, label="raw DEM ground")
        if "clearance" in f and "min_clearance" in f:
            ax.fill_between(t, ground + f["min_clearance"], ground + f["clearance"],
                            color="tab:green", alpha=0.25, lw=0,
                            label=f"clearance band {f['min_clearance']:g}-{f['clearance']:g}")
        ax.plot(t, traj["altitude"], color="tab:blue", lw=1.5, label="profile flown")
    ax.set_ylabel(f"height ({u})")
    p = threat_exposure(sc, traj["x"], traj["y"], t)
    if np.any(p > 0):
        twin = ax.twinx()
        twin.plot(t, p, color="red", lw=1, label="threat penalty")
        twin.set_ylabel("threat penalty", color="red")
        twin.tick_params(axis="y", colors="red", labelsize=7)
    ax.set_xlabel("time (s)")
    ax.legend(fontsize=7, loc="upper left")
    ax.grid(alpha=0.3)


def plot_result(result, path=None, dpi=130):
    """Map and profile of ``result``; saved atomically to ``path`` (PNG) if given."""
    fig, (ax_map, ax_prof) = plt.subplots(2, 1, figsize=(8, 8),
                                          gridspec_kw={"height_ratios": [3, 1]})
    draw_map(ax_map, result)
    draw_profile(ax_prof, result)
    fig.tight_layout()
    if path is not None:
        save_png(fig, path, dpi)
    return fig

