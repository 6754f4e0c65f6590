"""The import contract: dependencies run one way (command line -> library -> core).

Read from the source with ``ast`` (every import statement, also those inside functions):
only ``tfopt.cli`` imports click, nothing outside it imports ``tfopt.cli``, the numerical
core imports nothing else from tfopt, every import goes to its own floor or below (FLOORS),
and the outputs and the flight layer do not reach into the solvers.
"""

import ast
from pathlib import Path

import pytest

SRC = Path(__file__).resolve().parents[1] / "src" / "tfopt"


def imports(path: Path) -> set[str]:
    """Every module ``path`` imports (absolute names; relative imports resolved)."""
    tree = ast.parse(path.read_text(encoding="utf-8"))
    package = ".".join(("tfopt", *path.relative_to(SRC).with_suffix("").parts[:-1]))
    out = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            out.update(a.name for a in node.names)
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                parts = package.split(".")[: len(package.split(".")) - node.level + 1]
                base = ".".join([*parts, base] if base else parts)
            out.add(base)
            out.update(f"{base}.{a.name}" for a in node.names)
    return out


MODULES = {".".join(("tfopt", *p.relative_to(SRC).with_suffix("").parts)): p
           for p in SRC.rglob("*.py")}


def uses(names: set[str], prefix: str) -> bool:
    return any(n == prefix or n.startswith(prefix + ".") for n in names)


def test_the_scan_sees_the_package():
    assert "tfopt.cli.main" in MODULES and "tfopt.core.fields" in MODULES
    assert uses(imports(MODULES["tfopt.cli.common"]), "click")  # the scan can find one


@pytest.mark.parametrize("name", sorted(MODULES))
def test_only_the_command_line_uses_click_and_nothing_uses_the_command_line(name):
    if name.startswith("tfopt.cli"):
        return
    found = imports(MODULES[name])
    assert not uses(found, "click"), f"{name} imports click"
    assert not uses(found, "tfopt.cli"), f"{name} imports the command line"


@pytest.mark.parametrize("name", sorted(n for n in MODULES if n.startswith("tfopt.core")))
def test_the_physics_imports_nothing_else_from_tfopt(name):
    found = {n for n in imports(MODULES[name]) if n.startswith("tfopt")}
    assert all(n.startswith("tfopt.core") for n in found), found


@pytest.mark.parametrize("name", sorted(n for n in MODULES
                                        if n.startswith(("tfopt.outputs", "tfopt.flight",
                                                         "tfopt.scenario.ground"))))
def test_outputs_and_flight_do_not_reach_into_the_solvers(name):
    found = imports(MODULES[name])
    assert not any(uses(found, m) for m in ("tfopt.solvers", "tfopt.api", "tfopt.planning")), name


def test_the_method_names_match_the_methods_table():
    from tfopt.methods import METHOD_NAMES
    from tfopt.solvers import methods

    assert tuple(methods()) == METHOD_NAMES


@pytest.mark.parametrize("example", ["hill.toml", "jacksboro.toml", "hill_wind_clockwise.toml",
                                     "moving_target_tangent.toml"])
def test_validating_a_scenario_compiles_nothing(example):
    import subprocess
    import sys

    examples = SRC.parents[1] / "examples"
    code = ("import sys, tfopt; tfopt.load_scenario(sys.argv[1]); "
            "print(sorted(m for m in ('numba', 'matplotlib', 'dask', 'tfopt.problem') "
            "if m in sys.modules))")
    out = subprocess.run([sys.executable, "-c", code, str(examples / example)],
                         capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]", out.stdout + out.stderr


@pytest.mark.parametrize("module", ["tfopt.reproduce", "tfopt.sweep", "tfopt.outputs"])
def test_importing_a_layer_draws_nothing(module):
    """matplotlib is imported by the functions that draw, not by importing their package."""
    import subprocess
    import sys

    code = f"import sys, {module}; print('matplotlib' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True)
    assert out.stdout.strip() == "False", out.stdout + out.stderr


# The floors, lowest first: a module imports only from its own floor or below (the order
# README's "The method" lays out: command line -> planning, outputs, sweeps, reproduce ->
# results -> solvers -> problem -> scenario -> core). Bare ``tfopt`` is the facade, whose
# ``solve`` is the planning floor.
FLOORS = (
    ("tfopt.core",),
    ("tfopt.io", "tfopt.methods"),
    ("tfopt.scenario",),
    ("tfopt.problem", "tfopt.collocation"),
    ("tfopt.verify",),
    ("tfopt.solvers",),
    ("tfopt.result",),
    ("tfopt.flight",),
    ("tfopt.planning", "tfopt.api", "tfopt.warmup", "tfopt", "tfopt.__init__"),
    ("tfopt.outputs", "tfopt.sweep", "tfopt.reproduce", "tfopt.testing",
     "tfopt.flight.comparison"),  # the flight table solves, then flies: a top-floor job
    ("tfopt.cli",),
)
# upward imports made on purpose, inside a function: Result.plot hands off to the plotting
# module (python-control's OptimalControlResult.plot does the same)
UPWARD = {("tfopt.result", "tfopt.outputs.plotting")}


PACKAGES = {m.rsplit(".", 1)[0] for m in MODULES} | set(MODULES)


def floor(name: str) -> int:
    """The floor of a module or of a name imported from one (the longest prefix listed;
    ``tfopt`` itself only for the package and the names it exports, ``tfopt.solve``)."""
    if name.count(".") == 1 and name not in PACKAGES:
        name = "tfopt"  # from tfopt import solve
    best, found = -1, None
    for level, prefixes in enumerate(FLOORS):
        for p in prefixes:
            if p == "tfopt" and name != "tfopt":
                continue
            if (name == p or name.startswith(p + ".")) and len(p) > best:
                best, found = len(p), level
    assert found is not None, f"{name} is on no floor: add it to FLOORS"
    return found


@pytest.mark.parametrize("name", sorted(MODULES))
def test_dependencies_run_one_way(name):
    here = floor(name)
    up = sorted(n for n in imports(MODULES[name])
                if n.startswith("tfopt") and floor(n) > here
                and not any(name == a and n.startswith(b) for a, b in UPWARD))
    assert not up, f"{name} (floor {here}) reaches up to {up}"


def test_the_floors_tell_up_from_down():
    assert floor("tfopt.core.shooting.shoot") < floor("tfopt.scenario.model") < floor(
        "tfopt.solvers.auto") < floor("tfopt.planning") < floor("tfopt.cli.solve")
    assert floor("tfopt.solve") == floor("tfopt.planning")
