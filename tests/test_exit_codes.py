"""One exit-code table for every command (tfopt.cli.common): 0 done, 1 not converged with a
result written, 2 bad input or an unwritable output (nothing written, no traceback), 130
interrupted."""

import pytest
from click.testing import CliRunner

import tfopt
from tfopt.cli import main
from tfopt.cli.common import EXIT_BAD_INPUT, EXIT_INTERRUPTED

from .conftest import PAPER_HILL
from .helpers import EXAMPLES

UNWRITABLE = "/proc/tfopt-test-output"  # /proc takes no new files, even from root


def run(args):
    return CliRunner().invoke(main, [str(a) for a in args], catch_exceptions=False)


@pytest.fixture(scope="module")
def result_file(tmp_path_factory):
    path = tmp_path_factory.mktemp("r") / "r.json"
    tfopt.solve(tfopt.scenario_from_dict(PAPER_HILL)).to_json(path)
    return path


def interrupt(*args, **kwargs):
    raise KeyboardInterrupt


@pytest.mark.parametrize("command, target", [
    ("solve", "tfopt.solve"),
    ("plot", "tfopt.result.Result.plot"),
    ("export", "tfopt.cli.export.export"),
    ("sweep", "tfopt.cli.sweep.run_sweep"),
    ("reproduce", "tfopt.cli.reproduce.reproduce"),
])
def test_ctrl_c_exits_130_with_one_line(monkeypatch, tmp_path, result_file, command, target):
    monkeypatch.setattr(target, interrupt)
    args = {"solve": [EXAMPLES / "hill.toml", "-o", tmp_path / "r.json"],
            "plot": [result_file, "-o", tmp_path / "f.png"],
            "export": [result_file, "-o", tmp_path / "x.csv"],
            "sweep": [EXAMPLES / "sweep_hill.toml", "-o", tmp_path / "rows.parquet"],
            "reproduce": [tmp_path / "figs"]}[command]
    res = run([command, *args])
    assert res.exit_code == EXIT_INTERRUPTED, res.output
    assert "interrupted" in res.stderr and "Traceback" not in res.output
    assert not (tmp_path / "r.json").exists() and not (tmp_path / "x.csv").exists()


@pytest.mark.parametrize("command, option", [
    ("solve", "-o"), ("solve", "--plot"), ("plot", "-o"), ("plot", "--animate"),
    ("export", "-o"),
])
def test_a_write_that_fails_exits_2_naming_the_path_and_the_reason(tmp_path, result_file,
                                                                   command, option):
    out = UNWRITABLE + (".gif" if option == "--animate" else ".json")
    args = {("solve", "-o"): [EXAMPLES / "hill.toml", "-o", out],
            ("solve", "--plot"): [EXAMPLES / "hill.toml", "-o", tmp_path / "r.json",
                                  "--plot", out],
            ("plot", "-o"): [result_file, "-o", out],
            ("plot", "--animate"): [result_file, "--animate", out],
            ("export", "-o"): [result_file, "-o", out, "--format", "csv"]}[(command, option)]
    res = run([command, *args])
    assert res.exit_code == EXIT_BAD_INPUT, res.output
    assert f"{option} {out}: cannot write: " in res.stderr and "Traceback" not in res.output
    if option == "--plot":
        assert "the result was written to" in res.stderr


@pytest.mark.parametrize("command", ["solve", "plot", "export"])
def test_an_output_that_is_an_input_or_a_directory_is_refused_before_any_work(
        tmp_path, result_file, command, monkeypatch):
    monkeypatch.setattr("tfopt.solve", interrupt)  # never reached
    scenario = tmp_path / "s.toml"
    scenario.write_text((EXAMPLES / "hill.toml").read_text())
    source = {"solve": scenario, "plot": result_file, "export": result_file}[command]
    for out, needle in ((source, "is an input of this command"), (tmp_path, "is a directory")):
        before = source.read_bytes()
        res = run([command, source, "-o", out] + (["--format", "csv"]
                                                  if command == "export" else []))
        assert res.exit_code == EXIT_BAD_INPUT and needle in res.stderr, res.output
        assert source.read_bytes() == before


def test_reproduce_into_a_file_is_refused(tmp_path):
    f = tmp_path / "f"
    f.write_text("x")
    res = run(["reproduce", f])
    assert res.exit_code == EXIT_BAD_INPUT and "is a file" in res.stderr
    assert f.read_text() == "x"


def test_the_exit_code_table_is_in_the_readme():
    readme = (EXAMPLES.parent / "README.md").read_text()
    table = readme[readme.index("| exit |"):]
    for code in ("| 0 |", "| 1 |", "| 2 |", "| 130 |"):
        assert code in table[:800]


def test_reproduce_without_its_examples_is_refused(tmp_path):
    empty = tmp_path / "examples"
    empty.mkdir()
    res = run(["reproduce", tmp_path / "figs", "--examples", empty])
    assert res.exit_code == EXIT_BAD_INPUT, res.output
    assert "not tfopt's examples folder" in res.stderr and "jacksboro.toml" in res.stderr
    assert not (tmp_path / "figs").exists()
