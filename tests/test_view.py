"""The 3-D HTML view: what the figure draws, checked against closed forms, and the page
itself rendered by a real headless Chromium (Debian's ``chromium``, installed by .ci/run).

Closed forms: the example's single hill f = 300 exp(-r^2 / 1e5) ft (examples/hill.toml) and
the threat penalty height exp(-r^2 / area) about a centre moving at constant velocity
(README, "Scenario files"). The browser runs follow Chromium's documented headless flags
(--headless, --screenshot, --dump-dom, --virtual-time-budget; developer.chrome.com/docs/
chromium/headless) and read console messages from its log (--enable-logging=stderr).
"""

from __future__ import annotations

import copy
import dataclasses
import html
import io
import json
import math
import re
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

import tfopt
from tfopt.core.fields import make_fields, penalties
from tfopt.outputs.view import (
    FLIGHT_COLOUR,
    MAX_FRAMES,
    MAX_GRID_POINTS,
    PATH_COLOUR,
    RELIEF_SHARE,
    THREAT_CUT_FRACTION,
    view_figure,
    view_html,
    write_view,
)
from tfopt.scenario import model

EXAMPLES = Path(__file__).resolve().parent.parent / "examples"
HILL = dict(x=500.0, y=1000.0, height=300.0, area=1.0e5)  # examples/hill.toml
CLEARANCE_FT = 40.0  # the vertical profile given to the solved path
FLOWN_OFFSET_FT = (25.0, 0.0, 80.0)  # the flown path: north, east, altitude above the plan
COORD_RTOL = 1e-9  # drawn coordinates against closed forms (float64 throughout)
FRAME_TIME_RTOL = 1e-8  # a frame's name holds its time to 9 significant digits
BROWSER_TIMEOUT_S = 120
VIRTUAL_TIME_MS = 8000  # page time granted before the screenshot or DOM dump
TERRAIN_PIXEL_SHARE = 0.02  # of the screenshot in terrain colours, at least


def hill_height(x, y):
    return HILL["height"] * np.exp(-((x - HILL["x"]) ** 2 + (y - HILL["y"]) ** 2)
                                   / HILL["area"])


@pytest.fixture(scope="module")
def solved():
    return tfopt.solve(tfopt.load_scenario(EXAMPLES / "hill.toml"))


@pytest.fixture(scope="module")
def rich(solved):
    """The solved path with a vertical profile, over the same terrain with a moving threat,
    a pop-up threat at half time and a moving target added (the view draws what it is given;
    the path is not re-optimised for them)."""
    traj = dict(solved.trajectory)
    traj["altitude"] = traj["z"] + CLEARANCE_FT
    traj["agl"] = np.full_like(traj["z"], CLEARANCE_FT)
    sc = copy.deepcopy(solved.scenario)
    sc["threats"] = [
        dict(x=700.0, y=1300.0, height=400.0, area=2.0e4, speed=20.0, heading_deg=135.0),
        dict(x=300.0, y=700.0, height=400.0, area=2.0e4, appears_at=0.5 * solved.final_time),
    ]
    sc["target"] = {**sc["target"], "speed": 10.0, "heading_deg": 90.0}
    return dataclasses.replace(solved, trajectory=traj, scenario=sc)


@pytest.fixture(scope="module")
def flight(solved):
    """A FLIGHT.json's content: the plan offset north and up, with keys the view ignores."""
    tr = solved.trajectory
    dn, de, dz = FLOWN_OFFSET_FT
    return {"simulator": "jsbsim", "units": "ft",
            "trajectory": {"t": list(tr["t"]), "x": list(tr["x"] + dn), "y": list(tr["y"] + de),
                           "altitude": list(tr["z"] + CLEARANCE_FT + dz),
                           "roll_deg": [0.0] * len(tr["t"])}}


def trace(fig, name):
    (found,) = [tr for tr in fig.data if tr.name == name]
    return found


def frame_trace(frame, fig, name):
    """The trace called ``name`` as the frame sets it."""
    for index, tr in zip(frame.traces, frame.data):
        if fig.data[index].name == name:
            return tr
    raise KeyError(name)


# -- the figure --------------------------------------------------------------------------------


def test_terrain_surface_is_the_hill_over_the_planning_region(solved):
    fig = view_figure(solved)
    surface = trace(fig, "terrain")
    east, north, z = np.asarray(surface.x), np.asarray(surface.y), np.asarray(surface.z)
    assert max(east.size, north.size) <= MAX_GRID_POINTS
    assert z.shape == (north.size, east.size)  # plotly: z[i][j] is at (x[j], y[i])
    np.testing.assert_allclose(z, hill_height(north[:, None], east[None, :]), rtol=COORD_RTOL,
                               atol=1e-9)
    x0, x1, y0, y1 = model.planning_region(tfopt.scenario_from_dict(solved.scenario))
    assert north.min() <= x0 and north.max() >= x1 and east.min() <= y0 and east.max() >= y1
    # equal horizontal spacing, so the surface's triangles are not stretched
    assert np.ptp(np.diff(north)) < 1e-9 * np.ptp(north)
    np.testing.assert_allclose(np.diff(north)[0], np.diff(east)[0], rtol=0.02)


def stated_and_drawn_exaggeration(fig):
    scene = fig.layout.scene
    stated = float(re.search(r"vertical exaggeration (\d+(?:\.\d+)?)x", fig.layout.title.text)[1])
    span = {a: np.ptp(getattr(scene, f"{a}axis").range) for a in "xyz"}
    per_unit = {a: getattr(scene.aspectratio, a) / span[a] for a in "xyz"}
    np.testing.assert_allclose(per_unit["x"], per_unit["y"], rtol=COORD_RTOL)  # map scale
    return stated, per_unit["z"] / per_unit["x"]


def test_stated_vertical_exaggeration_is_the_one_drawn(solved, rich):
    stated, drawn = stated_and_drawn_exaggeration(view_figure(rich))  # domes raise the top
    np.testing.assert_allclose(drawn, stated, rtol=COORD_RTOL)
    fig = view_figure(solved)
    scene = fig.layout.scene
    stated, drawn = stated_and_drawn_exaggeration(fig)
    np.testing.assert_allclose(drawn, stated, rtol=COORD_RTOL)
    # the relief is exaggerated to a visible share of the longer side, within one step
    # of the exaggeration ladder (each step at most doubles it)
    drawn_share = scene.aspectratio.z / max(scene.aspectratio.x, scene.aspectratio.y)
    assert stated > 1 and RELIEF_SHARE / 2 < drawn_share <= RELIEF_SHARE


def test_path_is_drawn_on_the_terrain_without_a_vertical_profile(solved):
    fig = view_figure(solved)
    path = trace(fig, "planned path (on the terrain)")
    tr = solved.trajectory
    np.testing.assert_allclose(path.x, tr["y"], rtol=COORD_RTOL)
    lift = np.asarray(path.z) - hill_height(tr["x"], tr["y"])
    relief = np.ptp(fig.layout.scene.zaxis.range)
    assert np.all(lift > 0) and np.all(lift < 0.02 * relief)  # just above it, to be seen
    table = np.asarray(path.customdata)
    np.testing.assert_allclose(table[:, 1], hill_height(tr["x"], tr["y"]), rtol=1e-9, atol=1e-9)
    np.testing.assert_allclose(table[:, 4], tr["running_cost"], rtol=COORD_RTOL)
    assert "no vertical profile" in path.hovertemplate and "cost so far" in path.hovertemplate


def test_path_follows_its_altitude_profile_when_present(rich):
    fig = view_figure(rich)
    path = trace(fig, "planned path")
    tr = rich.trajectory
    np.testing.assert_allclose(path.z, hill_height(tr["x"], tr["y"]) + CLEARANCE_FT,
                               rtol=COORD_RTOL)
    table = np.asarray(path.customdata)
    np.testing.assert_allclose(table[:, 3], CLEARANCE_FT, rtol=COORD_RTOL)  # clearance
    # the threat penalty in the hover: the moving threat, the pop-up from half time on
    t = tr["t"]
    d2 = ((tr["x"] - (700.0 + 20.0 * math.cos(math.radians(135.0)) * t)) ** 2
          + (tr["y"] - (1300.0 + 20.0 * math.sin(math.radians(135.0)) * t)) ** 2)
    p = 400.0 * np.exp(-d2 / 2.0e4)
    p += np.where(t >= 0.5 * rich.final_time,
                  400.0 * np.exp(-((tr["x"] - 300.0) ** 2 + (tr["y"] - 700.0) ** 2) / 2.0e4), 0)
    np.testing.assert_allclose(table[:, 5], p, rtol=1e-9, atol=1e-9)


def test_flown_path_is_drawn_at_its_altitude_with_its_clearance(solved, flight):
    fig = view_figure(solved, flight)
    flown = trace(fig, "flown path")
    f = {k: np.asarray(v) for k, v in flight["trajectory"].items()}
    np.testing.assert_allclose(flown.z, f["altitude"], rtol=COORD_RTOL)
    np.testing.assert_allclose(flown.y, f["x"], rtol=COORD_RTOL)
    table = np.asarray(flown.customdata)
    np.testing.assert_allclose(table[:, 3], f["altitude"] - hill_height(f["x"], f["y"]),
                               rtol=1e-9, atol=1e-9)


def test_frames_move_vehicle_threats_and_target_together(rich):
    fig = view_figure(rich)
    sc = tfopt.scenario_from_dict(rich.scenario)
    tr = rich.trajectory
    assert 2 <= len(fig.frames) <= MAX_FRAMES
    times = np.array([float(fr.name) for fr in fig.frames])
    np.testing.assert_allclose([times[0], times[-1]], [tr["t"][0], tr["t"][-1]],
                               rtol=FRAME_TIME_RTOL)
    tol = FRAME_TIME_RTOL * max(np.ptp(tr["x"]), np.ptp(tr["y"]), 1.0) * 100
    for t, fr in zip(times, fig.frames):
        vehicle = frame_trace(fr, fig, "vehicle")
        np.testing.assert_allclose([vehicle.y[0], vehicle.x[0]],
                                   [np.interp(t, tr["t"], tr["x"]),
                                    np.interp(t, tr["t"], tr["y"])], atol=tol)
        target = frame_trace(fr, fig, "target")
        np.testing.assert_allclose([target.y[0], target.x[0]], [500.0, 200.0 + 10.0 * t],
                                   atol=tol)
        moving = frame_trace(fr, fig, "threat 1")
        heading = math.radians(135.0)
        centre = (700.0 + 20.0 * math.cos(heading) * t, 1300.0 + 20.0 * math.sin(heading) * t)
        np.testing.assert_allclose([moving.y[0][0], moving.x[0][0]], centre, atol=tol)
        popup = frame_trace(fr, fig, f"threat 2, pops up at t = {sc.threats[1].appears_at:g} s")
        assert popup.visible == (True if t >= sc.threats[1].appears_at else "legendonly")
    # the last frame: the vehicle at the end of the path
    vehicle = frame_trace(fig.frames[-1], fig, "vehicle")
    np.testing.assert_allclose([vehicle.y[0], vehicle.x[0]], [tr["x"][-1], tr["y"][-1]],
                               atol=tol)


def test_dome_edge_is_where_the_penalty_is_the_stated_share_of_its_peak(rich):
    fig = view_figure(rich)
    assert f"{100 * THREAT_CUT_FRACTION:g} % of its peak" in fig.layout.title.text
    for fr in (fig.frames[0], fig.frames[-1]):
        dome = frame_trace(fr, fig, "threat 1")
        north, east = np.asarray(dome.y, dtype=float), np.asarray(dome.x, dtype=float)
        rim_n, rim_e = north[-1], east[-1]  # the outer ring
        # the penalty kernel, for a threat standing at the drawn centre
        fld = make_fields(threats=[(north[0, 0], east[0, 0], 400.0, 2.0e4, 0.0, 0.0)])
        p = penalties(np.ascontiguousarray(rim_n), np.ascontiguousarray(rim_e),
                      np.zeros(rim_n.size), fld)
        np.testing.assert_allclose(p, THREAT_CUT_FRACTION * 400.0, rtol=1e-9)
        # draped over the terrain: never below it
        assert np.all(np.asarray(dome.z) >= hill_height(north, east))


@pytest.mark.parametrize("change, field", [
    (lambda f: f.pop("trajectory"), "flight: trajectory:"),
    (lambda f: f["trajectory"].pop("altitude"), "flight: trajectory.altitude:"),
    (lambda f: f["trajectory"]["y"].pop(), "flight: trajectory.y:"),
    (lambda f: f["trajectory"]["x"].__setitem__(3, "high"), "flight: trajectory.x:"),
    (lambda f: f["trajectory"]["altitude"].__setitem__(3, None), "flight: trajectory.altitude:"),
    (lambda f: f["trajectory"]["t"].reverse(), "flight: trajectory.t:"),
])
def test_bad_flight_is_refused_naming_the_field_and_nothing_is_written(solved, flight, change,
                                                                       field, tmp_path):
    bad = copy.deepcopy(flight)
    change(bad)
    out = tmp_path / "view.html"
    out.write_text("before", encoding="utf-8")
    with pytest.raises(ValueError, match=re.escape(field)):
        write_view(solved, out, bad)
    assert out.read_text(encoding="utf-8") == "before"
    assert [p.name for p in tmp_path.iterdir()] == ["view.html"]


def test_page_is_self_contained(solved, flight):
    page = view_html(solved, flight)
    tags = re.findall(r"<(?:script|link|img|iframe)\b[^>]*>", page)
    assert tags  # plotly.js and the figure are inline scripts
    external = [t for t in tags if re.search(r"\b(?:src|href)\s*=", t)]
    assert external == []
    assert "Plotly.newPlot" in page and len(page) > 1_000_000  # plotly.js itself, ~4.8 MB


# -- the page in a real browser ---------------------------------------------------------------

# Recorded into the page before plotly.js runs: every uncaught error, rejected promise and
# console.error call. And: headless Chromium's --dump-dom produces no display frames, so
# requestAnimationFrame callbacks never run (a counter of them stays at 0) and plotly's
# animations never finish; while the state probe plays the frames they run on 16 ms timers
# (only then: the WebGL scene's own redraw loop would otherwise render every 16 ms).
ERROR_PROBE = """<script>
window.__timedFrames = false;
const __raf = window.requestAnimationFrame.bind(window);
window.requestAnimationFrame = cb => window.__timedFrames ?
    setTimeout(() => cb(performance.now()), 16) : __raf(cb);
window.__errors = [];
window.addEventListener("error", e => window.__errors.push("error: " + e.message));
window.addEventListener("unhandledrejection", e => window.__errors.push("rejection: " + e.reason));
const __consoleError = console.error;
console.error = (...a) => {
  window.__errors.push("console.error: " + a.join(" "));
  __consoleError(...a);
};
</script>"""

# After load: the rendered page's state, then some frames played (the first, every
# PLAY_EVERY-th, the last: each costs about a second of software WebGL), then the state
# again; written into the DOM as JSON for --dump-dom.
PLAY_EVERY = 30
STATE_PROBE = """<script>
window.addEventListener("load", async () => {
  const out = {};
  const wait = ms => new Promise(r => setTimeout(r, ms));
  const gd = document.getElementById("tfopt-view");
  // plotly's decoded copy of each trace; a surface's coordinates are rows of arrays
  // (none for a hidden trace)
  const first = a => !a ? null : (a[0] !== null && typeof a[0] === "object") ? a[0][0] : a[0];
  const state = () => gd._fullData.map(t => ({name: t.name, visible: t.visible,
                                              x: first(t.x), y: first(t.y)}));
  try {
    await wait(500);
    out.webgl = document.querySelectorAll("#tfopt-view .gl-container canvas").length;
    out.slider = document.querySelectorAll("#tfopt-view .slider-container").length;
    out.first = state();
    const all = gd._transitionData._frames.map(f => f.name);
    const names = all.filter((n, i) => window.__playEvery && (i % window.__playEvery === 0
                                                              || i === all.length - 1));
    window.__timedFrames = true;
    await Plotly.animate(gd, names, {mode: "immediate", frame: {duration: 0, redraw: true},
                                     transition: {duration: 0}});
    out.played = names;
    out.last = state();
  } catch (e) { window.__errors.push("probe: " + e); }
  out.errors = window.__errors;
  const pre = document.createElement("pre");
  pre.id = "probe";
  pre.textContent = JSON.stringify(out);
  document.body.appendChild(pre);
});
</script>"""

CONSOLE_ERROR = re.compile(r":CONSOLE[:(]\d+\)?\] \"(?:Uncaught|Error|TypeError|ReferenceError)")


def chromium(page: Path, *output: str) -> subprocess.CompletedProcess:
    """Run headless Chromium on ``page`` with the ``output`` flag(s) (--screenshot=PNG or
    --dump-dom), a private profile and software WebGL; its console log is in stderr."""
    exe = shutil.which("chromium") or shutil.which("chromium-browser")
    if exe is None:
        pytest.fail("chromium not found: install Debian's chromium package (.ci/run does)")
    cmd = [exe, "--headless", "--no-sandbox", "--disable-gpu", "--enable-unsafe-swiftshader",
           "--enable-logging=stderr", "--v=0", f"--user-data-dir={page.parent / 'profile'}",
           "--window-size=1200,900", f"--virtual-time-budget={VIRTUAL_TIME_MS}", *output,
           page.resolve().as_uri()]
    return subprocess.run(cmd, capture_output=True, text=True, timeout=BROWSER_TIMEOUT_S,
                          check=False)


def console_errors(stderr: str) -> list[str]:
    return [line for line in stderr.splitlines() if CONSOLE_ERROR.search(line)]


def probed(page_html: str, tmp_path: Path, extra: str = "",
           play_every: int = PLAY_EVERY) -> tuple[dict, list[str]]:
    """The state probe's findings and the console errors of ``page_html`` loaded with the
    probes (and ``extra`` markup at the end of the body); ``play_every`` 0 plays no frame."""
    page = tmp_path / "probed.html"
    text = page_html.replace("<head>", "<head>" + ERROR_PROBE, 1)
    text = text.replace("</body>", f"<script>window.__playEvery = {int(play_every)};</script>"
                        + STATE_PROBE + extra + "</body>", 1)
    page.write_text(text, encoding="utf-8")
    run = chromium(page, "--dump-dom")
    found = re.search(r'<pre id="probe">(.*?)</pre>', run.stdout, re.S)
    assert found, f"the probe did not report; chromium said:\n{run.stderr[-3000:]}"
    return json.loads(html.unescape(found[1])), console_errors(run.stderr)


def near(pixels: np.ndarray, colour: str, tol: float = 40.0) -> int:
    rgb = np.array([int(colour[i:i + 2], 16) for i in (1, 3, 5)], dtype=float)
    return int(np.sum(np.linalg.norm(pixels - rgb, axis=-1) < tol))


def test_page_renders_in_chromium_without_errors(rich, flight, tmp_path):
    page = tmp_path / "view.html"
    write_view(rich, page, flight)
    run = chromium(page, f"--screenshot={tmp_path / 'view.png'}")
    assert console_errors(run.stderr) == []
    png = tmp_path / "view.png"
    assert png.exists(), run.stderr[-3000:]
    pixels = np.asarray(Image.open(io.BytesIO(png.read_bytes())).convert("RGB"), dtype=float)
    assert pixels.shape[:2] == (900, 1200)
    distinct = len(np.unique(pixels.reshape(-1, 3), axis=0))
    assert distinct > 2000  # shading: a blank or failed page has a few dozen
    r, g, b = pixels[..., 0], pixels[..., 1], pixels[..., 2]
    # the shaded greens and browns of the terrain colours: about 6 % of this page (the
    # surface seen from above), none on a blank page or plotly's "WebGL is not supported"
    green = (g > r + 15) & (g > b + 15)
    brown = (r > b + 25) & (g > b + 10)
    assert np.mean(green | brown) > TERRAIN_PIXEL_SHARE
    assert near(pixels, PATH_COLOUR) > 200  # the planned path's line
    assert near(pixels, FLIGHT_COLOUR) > 200  # the flown path's line


def test_page_animates_in_chromium(rich, tmp_path):
    out, errors = probed(view_html(rich), tmp_path)
    assert errors == [] and out["errors"] == []
    assert out["webgl"] >= 1 and out["slider"] == 1
    first = {s["name"]: s for s in out["first"]}
    last = {s["name"]: s for s in out["last"]}
    tr = rich.trajectory
    frames = view_figure(rich).frames
    assert out["played"][-1] == frames[-1].name and len(out["played"]) > 2
    np.testing.assert_allclose([first["vehicle"]["y"], first["vehicle"]["x"]],
                               [tr["x"][0], tr["y"][0]], rtol=1e-9)
    np.testing.assert_allclose([last["vehicle"]["y"], last["vehicle"]["x"]],
                               [tr["x"][-1], tr["y"][-1]], rtol=1e-9)
    np.testing.assert_allclose(last["target"]["x"], 200.0 + 10.0 * tr["t"][-1], rtol=1e-9)
    popup = next(n for n in first if n.startswith("threat 2"))
    assert first[popup]["visible"] == "legendonly" and last[popup]["visible"] is True


def test_browser_checks_catch_a_javascript_error(solved, tmp_path):
    out, errors = probed(view_html(solved), tmp_path,
                         extra="<script>tfoptMissing();</script>", play_every=0)
    assert any("tfoptMissing" in e for e in out["errors"])
    assert any("tfoptMissing" in e for e in errors)


def test_the_view_command_writes_the_page_and_refuses_a_bad_flight(solved, flight, tmp_path):
    from click.testing import CliRunner

    from tfopt.cli import main

    src = tmp_path / "r.json"
    solved.to_json(src)
    good = tmp_path / "flight.json"
    good.write_text(json.dumps(flight))
    out = tmp_path / "v.html"
    res = CliRunner().invoke(main, ["view", str(src), "-o", str(out), "--flight", str(good)],
                             catch_exceptions=False)
    assert res.exit_code == 0, res.output
    assert out.read_text().count("tfopt-view") >= 1
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps({"trajectory": {"t": [0.0, 1.0]}}))
    res = CliRunner().invoke(main, ["view", str(src), "-o", str(tmp_path / "w.html"),
                                    "--flight", str(bad)], catch_exceptions=False)
    assert res.exit_code == 2 and "bad.json" in res.stderr and "trajectory" in res.stderr
    assert not (tmp_path / "w.html").exists()
