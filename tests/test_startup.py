"""What ``tfopt solve`` imports: only what the scenario needs.

A solve of a scenario without limits needs numba, numpy, pydantic and click; it must not pay
for the optimisers it does not use (``scipy.optimize``: the paper's method; CasADi: the bank
limit), nor plotting, GIS, distributed or flight-simulation modules. Each case runs the
command line in a fresh interpreter and reads ``sys.modules``, "a dictionary that maps
module names to modules which have already been loaded" (Python docs, ``sys.modules``), so
that an eager import anywhere on the path shows. The controls (``--plot``, ``--method
paper``, a bank limit that binds) show the probe sees the lazy imports when they are used.
"""

import json
import subprocess
import sys
from pathlib import Path

import pytest

import tfopt
from tfopt.methods import METHOD_NAMES, get_method

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"

# modules a plain solve must not import
HEAVY = ("scipy.optimize", "casadi", "matplotlib", "dask", "distributed", "pyarrow", "plotly",
         "rasterio", "pyproj", "jsbsim", "tqdm", "tfopt.solvers.paper", "tfopt.flight.sim",
         "tfopt.flight.bank", "tfopt.outputs")

_PROBE = """
import json, sys
from tfopt.cli.main import main
try:
    main(sys.argv[1:])
except SystemExit as stop:
    code = stop.code
print(json.dumps({"exit": code, "modules": sorted(m for m in %r if m in sys.modules)}))
"""


def run_probe(tmp_path, *args):
    """The stdout lines of ``tfopt ARGS`` run by the probe in a fresh process."""
    out = subprocess.run([sys.executable, "-c", _PROBE % (HEAVY,), *map(str, args)],
                         capture_output=True, text=True, check=True, cwd=tmp_path)
    return out.stdout.strip().splitlines()


def imported(tmp_path, *args):
    """``(exit status, the HEAVY modules imported)`` of ``tfopt ARGS`` in a fresh process."""
    answer = json.loads(run_probe(tmp_path, *args)[-1])
    return answer["exit"], set(answer["modules"])


def with_bank_limit(tmp_path, limit_deg):
    text = (EXAMPLES / "hill.toml").read_text().replace(
        'eom = "simplified"', f'eom = "simplified"\nmax_bank_deg = {limit_deg}')
    path = tmp_path / f"hill_bank_{limit_deg}.toml"
    path.write_text(text)
    return path


def test_a_plain_solve_imports_nothing_it_does_not_use(tmp_path):
    lines = run_probe(tmp_path, "solve", EXAMPLES / "hill.toml", "-o", tmp_path / "r.json")
    answer = json.loads(lines[-1])
    assert answer["exit"] == 0
    assert not answer["modules"], f"tfopt solve examples/hill.toml imported {answer['modules']}"
    # everything written and printed, though the process skips the collector at exit
    assert lines[0].startswith("success: ") and "cost J = 21.64" in lines[1]
    assert json.loads((tmp_path / "r.json").read_text())["cost"] == pytest.approx(21.6425,
                                                                                 abs=1e-4)


def test_importing_tfopt_and_its_command_line_loads_no_dependency():
    code = ("import sys, tfopt, tfopt.cli; "
            "print(sorted(m for m in ('numpy', 'pydantic', 'numba', 'scipy', 'tfopt.scenario')"
            " if m in sys.modules))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True)
    assert out.stdout.strip() == "[]"
    assert tfopt.load_scenario.__module__ == "tfopt.scenario.schema"
    with pytest.raises(AttributeError, match="no attribute 'solver'"):
        tfopt.solver  # noqa: B018


def test_the_library_leaves_the_garbage_collector_alone():
    # only the command line's process entry tunes it (tfopt.cli.main.tune_gc_for_a_command)
    code = ("import gc, sys, tfopt, tfopt.cli.main; before = gc.get_threshold(); "
            "tfopt.solve(tfopt.load_scenario(sys.argv[1])); "
            "print(before == gc.get_threshold() and gc.isenabled() and not gc.get_freeze_count())")
    out = subprocess.run([sys.executable, "-c", code, str(EXAMPLES / "hill.toml")],
                         capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "True"


def test_plotting_imports_matplotlib_only(tmp_path):
    code, found = imported(tmp_path, "solve", EXAMPLES / "hill.toml", "-o", tmp_path / "r.json",
                           "--plot", tmp_path / "r.png", "-q")
    assert code == 0
    assert found == {"matplotlib", "tfopt.outputs"}, sorted(found)


def test_the_paper_method_imports_its_optimiser(tmp_path):
    code, found = imported(tmp_path, "solve", EXAMPLES / "hill.toml", "-o", tmp_path / "r.json",
                           "--method", "paper", "-q")
    assert code in (0, 1)  # the GA may miss the target; the import is what is checked
    assert {"scipy.optimize", "tfopt.solvers.paper"} <= found
    assert "casadi" not in found


def test_a_bank_limit_imports_casadi_only_when_it_binds(tmp_path):
    # the hill's extremal banks about 12 deg at 100 ft/s (tfopt.flight.kinematics.bank_deg)
    result = tfopt.solve(tfopt.load_scenario(with_bank_limit(tmp_path, 80.0)))
    needed = result.flight["max_bank_deg"]
    assert 1.0 < needed < 80.0
    code, found = imported(tmp_path, "solve", with_bank_limit(tmp_path, 80.0), "-o",
                           tmp_path / "r.json", "-q")
    assert code == 0 and "casadi" not in found, sorted(found)
    code, found = imported(tmp_path, "solve", with_bank_limit(tmp_path, round(needed / 2, 1)),
                           "-o", tmp_path / "r2.json", "-q")
    assert "casadi" in found, sorted(found)


def test_get_method_is_the_solvers_table():
    from tfopt.solvers import methods

    table = methods()
    assert tuple(table) == METHOD_NAMES
    for name in METHOD_NAMES:
        assert get_method(name) is table[name]
    with pytest.raises(ValueError, match="unknown method 'newton'.*auto, paper"):
        get_method("newton")


def test_the_flight_package_loads_its_simulator_on_first_use():
    code = ("import sys, tfopt.flight.summary; a = 'tfopt.flight.sim' in sys.modules; "
            "from tfopt.flight import fly; from tfopt.flight.sim import fly as f; "
            "print(a, fly is f)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True)
    assert out.stdout.split() == ["False", "True"]
    import tfopt.flight

    assert set(tfopt.flight.__all__) <= set(dir(tfopt.flight))
    with pytest.raises(AttributeError, match="no attribute 'nothing'"):
        tfopt.flight.nothing  # noqa: B018
