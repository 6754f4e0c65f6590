"""The command line and bad input: exit status 2, a message naming file and key, nothing written."""

import json
import math
import subprocess
import sys

import pytest

import tfopt
from tfopt.cli import main
from tfopt.solvers import MISS_TOLERANCE

GOOD = """
units = "ft"
[vehicle]
speed = 100.0
eom = "simplified"
[cost]
K = 0.01
[start]
x = 500.0
y = 1800.0
[target]
x = 500.0
y = 200.0
[[terrain.hills]]
x = 500.0
y = 1000.0
height = 300.0
area = 1.0e5
"""


def run(args, cwd):
    from click.testing import CliRunner

    return CliRunner().invoke(main, args, catch_exceptions=False)


def write(tmp_path, text, name="s.toml"):
    p = tmp_path / name
    p.write_text(text)
    return p


BAD = [
    ("unknown key", GOOD.replace("speed = 100.0", "sped = 100.0"), ["vehicle.sped", "unknown"]),
    ("missing key", GOOD.replace("K = 0.01", ""), ["cost.K", "missing"]),
    ("K above 1", GOOD.replace("K = 0.01", "K = 1.5"), ["cost.K", "less than or equal to 1"]),
    ("K below 0", GOOD.replace("K = 0.01", "K = -0.1"), ["cost.K"]),
    ("zero speed", GOOD.replace("speed = 100.0", "speed = 0.0"), ["vehicle.speed", "greater"]),
    ("negative area", GOOD.replace("area = 1.0e5", "area = -1.0"), ["terrain.hills.0.area"]),
    ("nan", GOOD.replace("y = 1000.0", "y = nan"), ["terrain.hills.0.y", "finite"]),
    ("inf", GOOD.replace("x = 500.0\ny = 200.0", "x = inf\ny = 200.0"), ["target.x", "finite"]),
    ("start equals target", GOOD.replace("y = 1800.0", "y = 200.0"), ["start", "equals"]),
    ("target outruns", GOOD.replace("y = 200.0", "y = 200.0\nspeed = 120.0"),
     ["target.speed", "not slower"]),
    ("wind at start", GOOD + "[wind]\nuniform = [90.0, 60.0]\n", ["wind", "at the start"]),
    ("bad eom", GOOD.replace('eom = "simplified"', 'eom = "full"'), ["vehicle.eom"]),
    ("bad units", GOOD.replace('units = "ft"', 'units = "km"'), ["units"]),
    ("bad method", GOOD + '[solver]\nmethod = "newton"\n', ["solver.method", "'auto'"]),
    ("not toml", "units = = ft", ["not valid TOML"]),
    ("threat typo", GOOD + "[[threats]]\nx = 1.0\ny = 2.0\nheight = 5.0\nwidht = 3.0\n",
     ["threats.0.widht", "threats.0.area"]),
]


@pytest.mark.parametrize("what, text, needles", BAD, ids=[b[0] for b in BAD])
def test_bad_input_exits_2_names_the_key_and_writes_nothing(tmp_path, what, text, needles):
    src = write(tmp_path, text)
    out = tmp_path / "r.json"
    fig = tmp_path / "r.png"
    res = run(["solve", str(src), "-o", str(out), "--plot", str(fig)], tmp_path)
    assert res.exit_code == 2
    assert str(src) in res.stderr
    for n in needles:
        assert n in res.stderr
    assert sorted(p.name for p in tmp_path.iterdir()) == ["s.toml"]


def test_all_problems_reported_at_once(tmp_path):
    text = GOOD.replace("K = 0.01", "K = 2.0").replace("speed = 100.0", "speed = -1.0")
    res = run(["solve", str(write(tmp_path, text)), "-o", str(tmp_path / "r.json")], tmp_path)
    assert res.exit_code == 2
    assert "cost.K" in res.stderr and "vehicle.speed" in res.stderr


def test_missing_file_and_bad_output_dir(tmp_path):
    res = run(["solve", str(tmp_path / "nope.toml"), "-o", str(tmp_path / "r.json")], tmp_path)
    assert res.exit_code == 2 and "nope.toml" in res.stderr and "not found" in res.stderr
    src = write(tmp_path, GOOD)
    res = run(["solve", str(src), "-o", str(tmp_path / "no" / "r.json")], tmp_path)
    assert res.exit_code == 2 and "does not exist" in res.stderr
    res = run(["solve", str(src), "-o", str(tmp_path / "r.json"), "--method", "gauss"], tmp_path)
    assert res.exit_code == 2 and "auto, paper" in res.stderr
    assert sorted(p.name for p in tmp_path.iterdir()) == ["s.toml"]


def test_solve_writes_the_result_json_and_plot(tmp_path):
    src = write(tmp_path, GOOD)
    out, fig = tmp_path / "r.json", tmp_path / "r.png"
    res = run(["solve", str(src), "-o", str(out), "--plot", str(fig)], tmp_path)
    assert res.exit_code == 0, res.output
    d = json.loads(out.read_text())
    for key in ("success", "message", "cost", "final_time", "miss_distance", "initial",
                "trajectory", "solver"):
        assert key in d
    assert set(d["initial"]) >= {"hamiltonian", "heading_deg"}
    assert set(d["trajectory"]) >= {"t", "x", "y", "z", "heading_deg", "hamiltonian"}
    assert set(d["solver"]) >= {"method", "evaluations", "wall_time_s"}
    assert d["success"] is True and d["cost"] == pytest.approx(21.6425176, rel=1e-7)
    assert len(d["trajectory"]["t"]) >= 200
    assert fig.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    # the plot command redraws from the JSON alone
    fig2 = tmp_path / "again.png"
    assert run(["plot", str(out), "-o", str(fig2)], tmp_path).exit_code == 0
    assert fig2.stat().st_size > 10_000
    r = tfopt.Result.from_json(out)
    # the solver's documented terminal tolerance: MISS_TOLERANCE of the start-target distance
    assert r.cost == d["cost"]
    assert math.isclose(r.trajectory["x"][-1], 500.0, abs_tol=MISS_TOLERANCE * 1600.0)


def test_unconverged_solve_exits_1_and_still_writes(tmp_path):
    """The paper's method told to ignore the miss (c1 = 0) cannot converge: exit 1, JSON kept."""
    text = GOOD + '[solver]\nmethod = "paper"\nc1 = 0.0\n'
    src = write(tmp_path, text)
    out = tmp_path / "r.json"
    res = run(["solve", str(src), "-o", str(out)], tmp_path)
    d = json.loads(out.read_text())
    assert res.exit_code == 1 and d["success"] is False and d["message"]
    assert d["status"] == 2  # tfopt.result.STATUS_FAILED


def test_console_script_runs():
    res = subprocess.run([sys.executable, "-m", "tfopt.cli", "--help"], capture_output=True,
                         text=True, check=True)
    assert "solve" in res.stdout


def test_scenario_format_contract_keys_accepted(tmp_path):
    """The README's full example format parses, every documented key with its value."""
    text = GOOD + """
[[threats]]
x = 600.0
y = 100.0
height = 400.0
area = 2.0e4
speed = 20.0
heading_deg = 135.0
appears_at = 0.0
[wind]
uniform = [0.0, 0.0]
[[wind.vortices]]
x = 500.0
y = 1000.0
strength = 20.0
area = 5.0e5
direction = "clockwise"
"""
    text = text.replace('units = "ft"', 'name = "n"\nunits = "ft"')
    sc = tfopt.load_scenario(write(tmp_path, text))
    assert sc.threats[0].velocity[1] == pytest.approx(20 * math.sin(math.radians(135)))
    assert sc.threats[0].velocity[0] == pytest.approx(20 * math.cos(math.radians(135)))
    assert (sc.threats[0].height, sc.threats[0].area, sc.threats[0].appears_at) == (
        400.0, 2.0e4, 0.0)
    v = sc.wind.vortices[0]
    assert (v.x, v.y, v.strength, v.area, v.direction) == (500.0, 1000.0, 20.0, 5.0e5,
                                                            "clockwise")
    assert sc.name == "n" and sc.units == "ft" and sc.wind.uniform == (0.0, 0.0)
    assert (sc.terrain.hills[0].height, sc.vehicle.eom, sc.cost.K) == (300.0, "simplified",
                                                                      0.01)


def test_warmup_refuses_a_bad_process_count(tmp_path):
    res = run(["warmup", "--processes", "0"], tmp_path)
    assert res.exit_code == 2
    assert "--processes 0: need at least 1" in res.output


def test_python_m_tfopt_cli_warmup_with_a_worker():
    # the warm-up's worker is a spawned interpreter (Python docs, multiprocessing, "Contexts
    # and start methods"): it must start from the command line's process and report back
    out = subprocess.run([sys.executable, "-m", "tfopt.cli", "warmup", "--processes", "2"],
                         capture_output=True, text=True, timeout=600)
    assert out.returncode == 0, out.stderr[-2000:]
    assert "load" in out.stdout and "dem extras" in out.stdout
