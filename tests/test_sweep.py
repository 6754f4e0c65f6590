"""Trade studies on dask (issue 6): the rows equal one-by-one solves, nothing is lost or done
twice when a worker dies or the run is interrupted, and bad sweeps are refused up front."""

from __future__ import annotations

import csv
import json
import os
import shutil
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import pyarrow.parquet as pq
import pytest
from click.testing import CliRunner

import tfopt
from tfopt import sweep as sw
from tfopt.cli.sweep import sweep_command
from tfopt.sweep import load_sweep, run_sweep
from tfopt.sweep.run import DELAY_ENV

EXAMPLES = Path(__file__).resolve().parent.parent / "examples"
RESULT_NUMBERS = ("cost", "final_time", "miss_distance")
# a solve takes about a second, and a worker's first one a few more: generous bounds
START_TIMEOUT_S = 60.0
RUN_TIMEOUT_S = 120.0


@pytest.fixture(scope="module")
def cluster():
    """One 2-worker LocalCluster, configured as the sweep's own, shared by the tests."""
    from distributed import Client

    local = sw.local_cluster(2)
    client = Client(local)
    client.wait_for_workers(2, timeout=START_TIMEOUT_S)
    yield local, client
    client.close()
    local.close()


def write_sweep(tmp_path, text, name="sweep.toml"):
    shutil.copy(EXAMPLES / "hill.toml", tmp_path / "hill.toml")
    path = tmp_path / name
    path.write_text('base = "hill.toml"\n' + text)
    return path


def invoke(args):
    return CliRunner().invoke(sweep_command, [str(a) for a in args], catch_exceptions=False)


def journal_rows(path):
    lines = Path(path).read_text().splitlines()[1:] if Path(path).exists() else []
    return [json.loads(line) for line in lines]


def solve_one_by_one(sweep, i):
    sc = tfopt.scenario_from_dict(sweep.scenarios[i])
    return tfopt.solve(sc, method=sc.solver.method, seed=sc.solver.seed)


# --------------------------------------------------------------------------- sweep files

def test_a_dem_path_is_relative_to_the_base_scenario(tmp_path, monkeypatch):
    # the base names its DEM relative to itself; the sweep is loaded and solved from
    # elsewhere, as `load_scenario` would read the base alone
    import matplotlib

    base = tmp_path / "scenarios"
    base.mkdir()
    sample = Path(matplotlib.get_data_path()) / "sample_data" / "jacksboro_fault_dem.npz"
    shutil.copy(sample, base / "dem.npz")
    text = (EXAMPLES / "jacksboro.toml").read_text()
    (base / "jacksboro.toml").write_text(
        text.replace('"mpl-sample:jacksboro_fault_dem.npz"', '"dem.npz"'))
    (base / "sweep.toml").write_text('base = "jacksboro.toml"\n[axes]\n"cost.K" = [0.005]\n')
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    monkeypatch.chdir(elsewhere)
    sweep = load_sweep(base / "sweep.toml")
    row, _ = sw._solve_task(0, sweep.scenarios[0], str(sweep.base.parent), False)
    assert row["success"], row["message"]
    assert row["cost"] == pytest.approx(
        tfopt.solve(tfopt.load_scenario(base / "jacksboro.toml")).cost, rel=1e-12)


def test_grid_zip_and_random_make_the_documented_scenarios(tmp_path):
    grid = load_sweep(write_sweep(tmp_path, '[axes]\n"cost.K" = [0.01, 0.02]\n'
                                            '"target.speed" = [0.0, 10.0, 20.0]\n'))
    assert grid.axes == ("cost.K", "target.speed")
    assert [tuple(p.values()) for p in grid.points] == [
        (k, s) for k in (0.01, 0.02) for s in (0.0, 10.0, 20.0)]
    # target.speed is absent from hill.toml but a scenario key: it is set
    assert [s["target"]["speed"] for s in grid.scenarios] == [0.0, 10.0, 20.0] * 2
    assert all(s["terrain"] == grid.scenarios[0]["terrain"] for s in grid.scenarios)

    zipped = load_sweep(write_sweep(tmp_path, 'mode = "zip"\n[axes]\n"cost.K" = [0.01, 0.02]\n'
                                              '"terrain.hills.0.height" = [100.0, 200.0]\n'))
    assert [tuple(p.values()) for p in zipped.points] == [(0.01, 100.0), (0.02, 200.0)]
    assert zipped.scenarios[1]["terrain"]["hills"][0]["height"] == 200.0

    text = ('mode = "random"\n[random]\nsamples = 50\nseed = 7\n'
            '"start.x" = { uniform = [400.0, 600.0] }\n'
            '"vehicle.eom" = { choice = ["tangent", "simplified"] }\n')
    a = load_sweep(write_sweep(tmp_path, text))
    b = load_sweep(write_sweep(tmp_path, text, "again.toml"))
    assert len(a) == 50 and a.points == b.points and a.digest == b.digest  # same seed
    assert all(400.0 <= p["start.x"] <= 600.0 for p in a.points)
    assert {p["vehicle.eom"] for p in a.points} == {"tangent", "simplified"}
    other = load_sweep(write_sweep(tmp_path, text.replace("seed = 7", "seed = 8"), "c.toml"))
    assert other.points != a.points and other.digest != a.digest


BAD = [
    ("unknown key path", '[axes]\n"cost.KK" = [0.1]\n', ['axes."cost.KK"', "unknown key path"]),
    ("no such list item", '[axes]\n"terrain.hills.1.height" = [1.0]\n',
     ['axes."terrain.hills.1.height"', "1 item"]),
    ("no vortex in the base", '[axes]\n"wind.vortices.0.strength" = [10.0]\n',
     ['axes."wind.vortices.0.strength"', "no wind.vortices.0"]),
    ("value the scenario rejects", '[axes]\n"cost.K" = [0.01, 1.5]\n',
     ['axes."cost.K"', "value 1.5", "less than or equal to 1"]),
    ("cross-field problem", '[axes]\n"target.y" = [1800.0]\n', ["start: equals the target"]),
    ("unknown method", '[axes]\n"solver.method" = ["auto", "magic"]\n',
     ['axes."solver.method"', "'magic'", "'auto' or 'paper'"]),
    ("bad mode", 'mode = "grdi"\n[axes]\n"cost.K" = [0.1]\n', ["mode: 'grdi'", "grid, zip"]),
    ("zip of unequal length", 'mode = "zip"\n[axes]\n"cost.K" = [0.1, 0.2]\n'
                              '"target.x" = [500.0]\n', ["axes:", "equal length"]),
    ("unknown distribution", 'mode = "random"\n[random]\nsamples = 3\n'
                             '"cost.K" = { normal = [0.0, 1.0] }\n',
     ['random."cost.K"', "unknown distribution 'normal'", "uniform, choice"]),
    ("bad uniform", 'mode = "random"\n[random]\nsamples = 3\n"cost.K" = { uniform = [1.0] }\n',
     ['random."cost.K"', "uniform"]),
    ("random table in a grid", '[axes]\n"cost.K" = [0.1]\n[random]\nsamples = 3\n',
     ["random:", 'only used with mode = "random"']),
    ("mixed values", '[axes]\n"cost.K" = [0.1, "high"]\n', ['axes."cost.K"', "mix"]),
    ("unknown sweep key", 'axis = 1\n[axes]\n"cost.K" = [0.1]\n', ["axis: unknown key"]),
    ("missing base file", '[axes]\n"cost.K" = [0.1]\n', ["base: file not found"]),
]


@pytest.mark.parametrize(("text", "expected"), [b[1:] for b in BAD], ids=[b[0] for b in BAD])
def test_bad_sweep_is_refused_naming_file_and_key_and_nothing_written(tmp_path, text,
                                                                      expected):
    path = write_sweep(tmp_path, text)
    if "file not found" in expected[0]:
        (tmp_path / "hill.toml").unlink()
    before = sorted(tmp_path.iterdir())
    res = invoke([path, "-o", tmp_path / "out.parquet", "--keep-trajectories",
                  tmp_path / "traj", "--plot", tmp_path / "fig.png"])
    assert res.exit_code == 2, res.output
    assert f"{path}: " in res.output
    for part in expected:
        assert part in res.output
    assert sorted(tmp_path.iterdir()) == before


def test_options_refused(tmp_path):
    path = write_sweep(tmp_path, '[axes]\n"cost.K" = [0.1]\n')
    res = invoke([path, "-o", tmp_path / "out.parquet", "--workers", 2, "--scheduler",
                  "tcp://127.0.0.1:1"])
    assert res.exit_code == 2 and "not both" in res.output
    res = invoke([path, "-o", tmp_path / "no" / "out.parquet"])
    assert res.exit_code == 2 and "does not exist" in res.output
    assert sorted(p.name for p in tmp_path.iterdir()) == ["hill.toml", "sweep.toml"]


# --------------------------------------------------------------------------- running

def test_example_sweep_rows_equal_solving_one_by_one(cluster, tmp_path):
    local, _ = cluster
    out, traj, fig = tmp_path / "hill.parquet", tmp_path / "traj", tmp_path / "hill.png"
    table = run_sweep(EXAMPLES / "sweep_hill.toml", out, scheduler=local.scheduler_address,
                      keep_trajectories=traj, plot=fig)
    sweep = load_sweep(EXAMPLES / "sweep_hill.toml")
    assert table.column_names == ["index", *sweep.axes, *sw.RESULT_COLUMNS]
    assert pq.read_table(out).equals(table)
    assert pq.read_table(out).schema.metadata[b"tfopt.sweep.digest"] == sweep.digest.encode()
    rows = table.to_pylist()
    assert [r["index"] for r in rows] == list(range(len(sweep))) and len(rows) == 9
    assert len(journal_rows(sw.journal_path(out))) == 9
    for row in rows:
        i = row["index"]
        assert {a: row[a] for a in sweep.axes} == sweep.points[i]
        direct = solve_one_by_one(sweep, i)
        assert row["success"] is direct.success is True
        assert row["message"] == direct.message
        for name in RESULT_NUMBERS:
            assert row[name] == getattr(direct, name), (i, name)  # exactly, value for value
        assert row["wall_time_s"] > 0.0
        kept = json.loads((traj / f"{i:05d}.json").read_text())
        mine = direct.to_dict()
        for d in (kept, mine):
            d["solver"].pop("wall_time_s")
        assert kept == json.loads(json.dumps(mine))
    assert fig.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_own_local_cluster_started_and_closed_cleanly(tmp_path):
    path = write_sweep(tmp_path, 'mode = "zip"\n[axes]\n"cost.K" = [0.005, 0.02]\n'
                                 '"terrain.hills.0.height" = [150.0, 450.0]\n')
    table = run_sweep(path, tmp_path / "out.parquet", workers=1)
    assert table.column("index").to_pylist() == [0, 1]
    assert all(table.column("success").to_pylist())
    assert table.column("cost.K").to_pylist() == [0.005, 0.02]


def test_crashed_worker_gives_one_failure_row_and_the_sweep_goes_on(cluster, tmp_path,
                                                                    monkeypatch):
    local, client = cluster
    crash = 1

    def set_hook(value):  # local, so dask ships it by value
        if value is None:
            os.environ.pop(sw.CRASH_ENV, None)
        else:
            os.environ[sw.CRASH_ENV] = value

    # the hook in every worker, and in this process, whose nannies start replacements
    monkeypatch.setenv(sw.CRASH_ENV, str(crash))
    client.run(set_hook, str(crash))
    path = write_sweep(tmp_path, 'mode = "zip"\n[axes]\n"cost.K" = [0.005, 0.01, 0.02]\n'
                                 '"vehicle.eom" = ["simplified", "simplified", "tangent"]\n')
    out = tmp_path / "out.csv"
    try:
        res = invoke([path, "-o", out, "--csv", "--scheduler", local.scheduler_address])
    finally:
        monkeypatch.delenv(sw.CRASH_ENV)
        client.wait_for_workers(2, timeout=START_TIMEOUT_S)
        client.run(set_hook, None)
    assert res.exit_code == 1, res.output  # some scenario failed: its row says why
    assert "3 rows written" in res.output and "1 failed" in res.output
    with open(out, newline="") as f:
        rows = list(csv.DictReader(f))
    assert [int(r["index"]) for r in rows] == [0, 1, 2]
    assert [r["success"] for r in rows] == ["true", "false", "true"]
    assert "KilledWorker" in rows[crash]["message"]
    assert rows[crash]["cost"] == "" and float(rows[0]["cost"]) > 0.0
    assert [r["vehicle.eom"] for r in rows] == ["simplified", "simplified", "tangent"]
    assert sorted(r["index"] for r in journal_rows(sw.journal_path(out))) == [0, 1, 2]


def _set_env(name, value):
    """Set (or with None remove) an environment variable in this process (a dask worker's)."""
    if value is None:
        os.environ.pop(name, None)
    else:
        os.environ[name] = value


def test_killed_worker_mid_sweep_loses_nothing_and_repeats_nothing(cluster, tmp_path):
    local, client = cluster
    path = write_sweep(tmp_path, '[axes]\n"cost.K" = [0.005, 0.01, 0.02]\n'
                                 '"terrain.hills.0.height" = [150.0, 450.0]\n')
    out = tmp_path / "out.parquet"
    pids_before = client.run(os.getpid)
    killed = []
    # every task held 0.5 s by the sweep's test hook, so that a task is still running when the
    # first row is in (without it, a fast run once finished all 6 before the killer looked)
    client.run(_set_env, DELAY_ENV, "0.5")

    def kill_a_busy_worker():
        deadline = time.monotonic() + RUN_TIMEOUT_S
        while not journal_rows(sw.journal_path(out)) and time.monotonic() < deadline:
            time.sleep(0.02)
        while time.monotonic() < deadline:  # a worker with a task running
            busy = [w for w, keys in client.processing().items() if keys]
            if busy:
                os.kill(pids_before[busy[0]], signal.SIGKILL)
                killed.append(pids_before[busy[0]])
                return
            time.sleep(0.02)

    killer = threading.Thread(target=kill_a_busy_worker)
    killer.start()
    try:
        table = run_sweep(path, out, scheduler=local.scheduler_address)
    finally:
        killer.join()
        client.wait_for_workers(2, timeout=START_TIMEOUT_S)
        client.run(_set_env, DELAY_ENV, None)
    assert killed and killed[0] not in client.run(os.getpid).values()
    assert table.column("index").to_pylist() == list(range(6))
    assert sorted(r["index"] for r in journal_rows(sw.journal_path(out))) == list(range(6))
    # the task the dead worker ran was run again on another one
    assert all(table.column("success").to_pylist())


def test_interrupt_then_resume_skips_finished_rows(cluster, tmp_path):
    local, _ = cluster
    # 40 points, each task held 0.1 s by the sweep's test hook, so that the interrupt lands
    # long before the last row even on a loaded machine (without the hold, a busy test
    # process once saw all 40 rows finish before it could send the interrupt)
    path = write_sweep(tmp_path, '[axes]\n"cost.K" = [0.005, 0.0075, 0.01, 0.0125, 0.015, '
                                 '0.0175, 0.02, 0.0225, 0.025, 0.03]\n'
                                 '"terrain.hills.0.height" = [150.0, 250.0, 350.0, 450.0]\n')
    n = 40
    out = tmp_path / "out.parquet"
    journal = sw.journal_path(out)
    env = {k: v for k, v in os.environ.items() if k != sw.CRASH_ENV}
    env[DELAY_ENV] = "0.1"
    # Python's Ctrl-C handler set in the child even where the test runs from a shell that
    # started it in the background, which leaves SIGINT ignored, and ignored it is inherited
    # (the sweep then ran to its end and exited 0)
    cmd = [sys.executable, "-c", "import signal; signal.signal(signal.SIGINT, "
           "signal.default_int_handler); from tfopt.cli.sweep import sweep_command; "
           "sweep_command()", str(path), "-o", str(out), "--workers", "2"]
    # its own session, so SIGINT to the group is Ctrl-C in a terminal: workers get it too
    proc = subprocess.Popen(cmd, cwd=tmp_path, env=env, start_new_session=True,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        deadline = time.monotonic() + RUN_TIMEOUT_S
        while len(journal_rows(journal)) < 2 and time.monotonic() < deadline:
            assert proc.poll() is None, proc.communicate()
            time.sleep(0.02)
        os.killpg(proc.pid, signal.SIGINT)
        _, stderr = proc.communicate(timeout=RUN_TIMEOUT_S)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.communicate()
    assert proc.returncode == 130, stderr
    assert "interrupted" in stderr and "Traceback" not in stderr
    first = pq.read_table(out).to_pylist()
    done = {r["index"]: r for r in first}
    assert 2 <= len(done) < n and len(first) == len(done)
    assert sorted(done) == sorted(r["index"] for r in journal_rows(journal))

    # a write cut short by a crash leaves half a line: that row is simply not done
    with open(journal, "a") as f:
        f.write(f'{{"index": {n - 1}, "cost.K": 0.0')
    res = invoke([path, "-o", out, "--scheduler", local.scheduler_address, "-q"])
    assert res.exit_code == 0, res.output
    rows = pq.read_table(out).to_pylist()
    assert [r["index"] for r in rows] == list(range(n))
    assert sorted(r["index"] for r in journal_rows(journal)) == list(range(n))
    for r in rows:
        if r["index"] in done:  # not recomputed: the very same row, wall time and all
            assert r == done[r["index"]]

    # finished: running it again computes nothing and changes nothing
    res = invoke([path, "-o", out, "--scheduler", "tcp://127.0.0.1:1", "-q"])
    assert res.exit_code == 0, res.output
    assert pq.read_table(out).to_pylist() == rows and len(journal_rows(journal)) == n

    # a different sweep to the same output is refused, and nothing is touched
    before, before_journal = out.read_bytes(), journal.read_bytes()
    path.write_text(path.read_text().replace("0.03", "0.04"))
    res = invoke([path, "-o", out, "--scheduler", local.scheduler_address])
    assert res.exit_code == 2 and "different sweep" in res.output and str(out) in res.output
    assert out.read_bytes() == before and journal.read_bytes() == before_journal


# --------------------------------------------------------------------------- the figure

def fake_rows(sweep):
    rows = {}
    for i, p in enumerate(sweep.points):
        failed = i == 3
        numbers = [float(v) if isinstance(v, int | float) else 1.0 for v in p.values()]
        rows[i] = {"index": i, **p, "success": not failed, "message": "",
                   "cost": None if failed else 20.0 + sum(numbers),
                   "final_time": 20.0, "miss_distance": 0.0, "wall_time_s": 0.1}
    return rows


@pytest.mark.parametrize("text", [
    '[axes]\n"cost.K" = [0.01, 0.02, 0.03]\n',
    'mode = "zip"\n[axes]\n"cost.K" = [0.01, 0.02]\n"target.x" = [400.0, 600.0]\n',
    '[axes]\n"vehicle.eom" = ["tangent", "simplified"]\n"cost.K" = [0.01, 0.02]\n'
    '"target.x" = [400.0, 600.0]\n',
    'mode = "random"\n[random]\nsamples = 30\n"cost.K" = { uniform = [0.0, 0.05] }\n'
    '"vehicle.eom" = { choice = ["tangent", "simplified"] }\n',
], ids=["one axis", "zip", "grid of three with categories", "random"])
def test_summary_figure_for_every_mode(tmp_path, text):
    sweep = load_sweep(write_sweep(tmp_path, text))
    fig = tmp_path / "fig.png"
    sw.plot_sweep(sweep, sw.to_table(sweep, fake_rows(sweep)), fig)
    assert fig.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
