"""An animated GIF of a result: the vehicle, the threats and the target moving together.

Map view as in :mod:`tfopt.outputs.plotting` (east to the right, north up) over a light terrain
background. Threats are circles of radius sqrt(area) (where the penalty has fallen to 1/e of
its peak) about their moving centres; a pop-up threat is drawn from its appearance time on.
"""

from __future__ import annotations

import math
from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np
from PIL import Image

from tfopt.io import atomic_path
from tfopt.outputs.plotting import _extent, _scenario, map_axes, result_title, terrain_heights

DEFAULT_FPS = 15
DEFAULT_FRAMES = 60


def _background(ax, result, sc, n=90):
    """Terrain as light filled contours and the whole flown path, faint."""
    x0, x1, y0, y1 = _extent(result, sc)
    X, Y = np.meshgrid(np.linspace(x0, x1, n), np.linspace(y0, y1, n), indexing="ij")
    Z = terrain_heights(sc, X, Y)
    if np.ptp(Z) > 0:
        ax.contourf(Y, X, Z, levels=12, cmap="Greys", alpha=0.45)
        ax.contour(Y, X, Z, levels=12, colors="0.45", linewidths=0.4)
    traj = result.trajectory
    ax.plot(traj["y"], traj["x"], color="tab:blue", lw=0.8, alpha=0.35)
    ax.plot(sc.start.y, sc.start.x, "o", color="white", mec="k", ms=7)
    map_axes(ax, sc.units, (x0, x1, y0, y1), labelsize=10)
    ax.set_title(result_title(result, sc), fontsize=9)


def _check_arguments(path: Path, frames, fps) -> None:
    if path.suffix.lower() != ".gif":
        raise ValueError(f"{path}: an animation is written as GIF; name it *.gif")
    if isinstance(frames, bool) or int(frames) != frames or frames < 2:
        raise ValueError(f"frames {frames!r}: must be an integer >= 2")
    if not (math.isfinite(fps) and fps > 0):
        raise ValueError(f"fps {fps!r}: must be finite and > 0")


class _Scene:
    """The figure and the artists that move: the vehicle's trail, the vehicle, the target,
    one circle per threat and the clock."""

    def __init__(self, result, sc, t, x, y):
        self.sc, self.t, self.x, self.y = sc, t, x, y
        x0, x1, y0, y1 = _extent(result, sc)
        width_in = 6.0
        height_in = min(max(0.9 * width_in * (x1 - x0) / (y1 - y0) + 0.9, 3.0), 9.0)
        self.fig, self.ax = plt.subplots(figsize=(width_in, height_in))
        ax = self.ax
        _background(ax, result, sc)
        self.trail, = ax.plot([], [], color="tab:blue", lw=2.0)
        self.vehicle, = ax.plot([], [], "o", color="tab:blue", mec="k", ms=8, zorder=6)
        self.target, = ax.plot([], [], "X", color="purple", ms=10, zorder=6)
        self.circles = []
        for th in sc.threats:
            c = plt.Circle((th.y, th.x), math.sqrt(th.area), color="red", alpha=0.25,
                           ec="darkred", lw=1.2, visible=False, zorder=4)
            ax.add_patch(c)
            self.circles.append(c)
        self.clock = ax.text(0.02, 0.97, "", transform=ax.transAxes, va="top", fontsize=9,
                             bbox=dict(boxstyle="round", fc="white", alpha=0.8))
        handles = [plt.Line2D([], [], marker="o", color="tab:blue", mec="k", label="vehicle"),
                   plt.Line2D([], [], marker="X", color="purple", ls="", label="target")]
        if self.circles:
            handles.append(plt.Line2D([], [], marker="o", color="red", alpha=0.4, ls="",
                                      ms=10, label="threat (radius sqrt(area))"))
        ax.legend(handles=handles, loc="lower right", fontsize=7)
        self.moving = [*self.circles, self.trail, self.target, self.vehicle, self.clock]
        for artist in self.moving:
            artist.set_animated(True)
        self.fig.tight_layout()

    def update(self, tt: float) -> None:
        """Place every moving artist at time ``tt``."""
        t, x, y = self.t, self.x, self.y
        k = int(np.searchsorted(t, tt, side="right"))
        vx, vy = np.interp(tt, t, x), np.interp(tt, t, y)
        self.trail.set_data(np.append(y[:k], vy), np.append(x[:k], vx))
        self.vehicle.set_data([vy], [vx])
        tx, ty = self.sc.target.position(tt)
        self.target.set_data([ty], [tx])
        popped = []
        for j, (th, c) in enumerate(zip(self.sc.threats, self.circles)):
            cx, cy = th.position(tt)
            c.center = (cy, cx)
            c.set_visible(bool(tt >= th.appears_at))
            if th.appears_at > 0 and tt >= th.appears_at:
                popped.append(str(j + 1))
        self.clock.set_text(f"t = {tt:6.2f} s" + (f"\npop-up threat {', '.join(popped)}"
                                                 if popped else ""))

    def render(self, times, dpi: int) -> list:
        """One RGB image per time. Blitting: the static figure is drawn once and each frame
        only redraws the moving artists over it (a full redraw per frame, as
        FuncAnimation.save does, is ~10x slower)."""
        try:
            self.fig.set_dpi(dpi)
            canvas = self.fig.canvas
            canvas.draw()
            background = canvas.copy_from_bbox(self.fig.bbox)
            images = []
            for tt in times:
                self.update(tt)
                canvas.restore_region(background)
                for artist in self.moving:
                    self.ax.draw_artist(artist)
                images.append(Image.fromarray(np.asarray(canvas.buffer_rgba())).convert("RGB"))
        finally:
            plt.close(self.fig)
        return images


def _write_gif(images, path: Path, fps: float) -> None:
    """One palette for all frames, from a montage of the first, middle and last frames
    (consistent colours; mapping to a fixed palette is far faster than quantizing each)."""
    sample = [images[0], images[len(images) // 2], images[-1]]
    montage = Image.new("RGB", (sample[0].width, sample[0].height * len(sample)))
    for i, im in enumerate(sample):
        montage.paste(im, (0, i * im.height))
    palette = montage.quantize(colors=256, method=Image.Quantize.MEDIANCUT)
    images = [im.quantize(palette=palette, dither=Image.Dither.NONE) for im in images]
    with atomic_path(path) as tmp:
        images[0].save(tmp, format="GIF", save_all=True, append_images=images[1:],
                       duration=round(1000.0 / fps), loop=0)


def animate(result, path, fps: float = DEFAULT_FPS, frames: int = DEFAULT_FRAMES,
            dpi: int = 80) -> None:
    """Write an animated GIF of ``result`` to ``path`` (atomically; must end in ``.gif``).

    ``frames`` frames at times evenly spaced from the first to the last trajectory sample,
    played at ``fps`` frames per second (GIF stores durations in 10 ms steps), ``dpi`` dots
    per inch of the 6-inch-wide figure. Raises ``ValueError`` on bad arguments or a result
    without a trajectory, before anything is written.
    """
    path = Path(path)
    _check_arguments(path, frames, fps)
    traj = result.trajectory
    t = np.asarray(traj["t"], dtype=float)
    if len(t) < 2 or not np.all(np.isfinite(t)):
        raise ValueError("the result has no trajectory to animate")
    x, y = np.asarray(traj["x"], dtype=float), np.asarray(traj["y"], dtype=float)
    scene = _Scene(result, _scenario(result), t, x, y)
    images = scene.render(np.linspace(t[0], t[-1], int(frames)), dpi)
    _write_gif(images, path, fps)
