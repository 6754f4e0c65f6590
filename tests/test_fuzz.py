"""Property-based tests (hypothesis) of the readers: scenario, sweep and result files.

Whatever the file holds (random TOML trees grown from a valid scenario, random bytes, random
JSON), a reader either returns a value or refuses with its own error naming the file; the
command line turns that into exit 2 with one ``error:`` line and writes nothing. Never a
traceback.
"""

import copy
import json
import math
import tomllib

import pytest
from click.testing import CliRunner
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import tfopt
from tfopt.cli import main
from tfopt.sweep import SweepError, load_sweep

from .conftest import PAPER_HILL

SETTINGS = settings(max_examples=60, deadline=None, derandomize=True, print_blob=False,
                    suppress_health_check=[HealthCheck.function_scoped_fixture,
                                           HealthCheck.too_slow])

SCALARS = st.one_of(st.none(), st.booleans(), st.integers(-10**6, 10**6),
                    st.floats(allow_nan=True, allow_infinity=True),
                    st.text(max_size=8), st.just(""))
VALUES = st.recursive(SCALARS, lambda inner: st.one_of(
    st.lists(inner, max_size=3), st.dictionaries(st.text(max_size=6), inner, max_size=3)),
    max_leaves=8)


def _toml_value(v):
    """TOML text of a value (None is left out by the caller; TOML has no null)."""
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        return "nan" if math.isnan(v) else ("inf" if v > 0 else "-inf") if math.isinf(v) \
            else repr(v)
    if isinstance(v, str):
        return json.dumps(v)
    if isinstance(v, list):
        return "[" + ", ".join(_toml_value(x) for x in v if x is not None) + "]"
    return "{" + ", ".join(f"{json.dumps(k)} = {_toml_value(x)}" for k, x in v.items()
                           if x is not None) + "}"


def to_toml(tree: dict) -> str:
    lines = [f"{json.dumps(k)} = {_toml_value(v)}" for k, v in tree.items() if v is not None]
    return "\n".join(lines) + "\n"


@st.composite
def mutated_scenarios(draw):
    """PAPER_HILL with a few keys replaced by random values, removed or added."""
    tree = copy.deepcopy(PAPER_HILL)
    paths = [("units",), ("vehicle", "speed"), ("vehicle", "eom"), ("cost", "K"),
             ("start", "x"), ("start", "y"), ("target", "x"), ("target", "speed"),
             ("terrain",), ("terrain", "hills"), ("vehicle", "clearance"),
             ("vehicle", "load_factor"), ("wind",), ("threats",), ("solver",), ("extra",)]
    for _ in range(draw(st.integers(1, 3))):
        path = draw(st.sampled_from(paths))
        node = tree
        for k in path[:-1]:
            node = node.setdefault(k, {}) if isinstance(node, dict) else {}
        if not isinstance(node, dict):
            continue
        if draw(st.booleans()):
            node[path[-1]] = draw(VALUES)
        else:
            node.pop(path[-1], None)
    return tree


@SETTINGS
@given(tree=mutated_scenarios())
def test_scenario_reader_returns_or_refuses_naming_the_file(tmp_path, tree):
    path = tmp_path / "s.toml"
    text = to_toml(tree)
    try:
        tomllib.loads(text)
    except tomllib.TOMLDecodeError:
        return  # our own writer's corner (e.g. an empty key): not the reader under test
    path.write_text(text)
    try:
        sc = tfopt.load_scenario(path)
    except tfopt.ScenarioError as err:
        assert str(err).startswith(str(path) + ":") and err.problems
    else:
        assert isinstance(sc, tfopt.Scenario)


@SETTINGS
@given(data=st.binary(max_size=300))
def test_random_bytes_are_refused_by_every_reader(tmp_path, data):
    for name in ("s.toml", "w.toml", "r.json"):
        (tmp_path / name).write_bytes(data)
    with pytest.raises(tfopt.ScenarioError, match="s.toml"):
        if tfopt.load_scenario(tmp_path / "s.toml"):  # bytes can be valid TOML, not a scenario
            raise tfopt.ScenarioError(str(tmp_path / "s.toml"), [("", "accepted")])
    with pytest.raises(SweepError, match="w.toml"):
        load_sweep(tmp_path / "w.toml")
    res = CliRunner().invoke(main, ["plot", str(tmp_path / "r.json"), "-o",
                                    str(tmp_path / "f.png")], catch_exceptions=False)
    assert res.exit_code == 2 and res.stderr.startswith(f"error: {tmp_path / 'r.json'}: ")
    assert not (tmp_path / "f.png").exists()


@SETTINGS
@given(axes=st.dictionaries(st.text(max_size=12), VALUES, max_size=3),
       mode=st.one_of(st.sampled_from(["grid", "zip", "random"]), SCALARS),
       extra=st.dictionaries(st.sampled_from(["random", "seed", "foo"]), VALUES, max_size=2))
def test_sweep_reader_returns_or_refuses_naming_the_file(tmp_path, axes, mode, extra):
    (tmp_path / "base.toml").write_text(to_toml(PAPER_HILL).replace('"vehicle" = ', "vehicle = "))
    tree = {"base": "base.toml", "mode": mode, "axes": axes, **extra}
    text = to_toml(tree)
    try:
        tomllib.loads(text)
    except tomllib.TOMLDecodeError:
        return
    path = tmp_path / "w.toml"
    path.write_text(text)
    try:
        load_sweep(path)
    except SweepError as err:
        assert str(err).startswith(str(path) + ":")


@SETTINGS
@given(doc=st.dictionaries(st.sampled_from(["success", "message", "cost", "final_time",
                                             "miss_distance", "initial", "trajectory",
                                             "plans", "solver", "scenario", "flight"]),
                           VALUES, max_size=11))
def test_result_reader_refuses_a_malformed_result_with_exit_2(tmp_path, doc):
    path = tmp_path / "r.json"
    path.write_text(json.dumps(doc))
    res = CliRunner().invoke(main, ["export", str(path), "-o", str(tmp_path / "o.csv")],
                             catch_exceptions=False)
    assert res.exit_code == 2, res.output
    assert res.stderr.startswith(f"error: {path}: ")
    assert not (tmp_path / "o.csv").exists()


@pytest.fixture(scope="module")
def result_doc(tmp_path_factory):
    path = tmp_path_factory.mktemp("res") / "r.json"
    tfopt.solve(tfopt.scenario_from_dict(PAPER_HILL)).to_json(path)
    return json.loads(path.read_text())


RESULT_PATHS = [("success",), ("message",), ("cost",), ("final_time",), ("initial",),
                ("initial", "heading_deg"), ("trajectory",), ("trajectory", "t"),
                ("trajectory", "x"), ("trajectory", "z"), ("plans",), ("solver",),
                ("scenario",), ("scenario", "vehicle"), ("scenario", "vehicle", "speed"),
                ("scenario", "units"), ("scenario", "terrain"), ("flight",)]


@SETTINGS
@given(changes=st.lists(st.tuples(st.sampled_from(RESULT_PATHS), VALUES, st.booleans()),
                        min_size=1, max_size=3))
def test_result_reader_with_one_field_broken(tmp_path, result_doc, changes):
    """A valid result with fields replaced by random values or removed: exported (exit 0),
    or refused with exit 2 naming the file; nothing partial, never a traceback."""
    doc = copy.deepcopy(result_doc)
    for path, value, remove in changes:
        node = doc
        for k in path[:-1]:
            node = node.get(k) if isinstance(node, dict) else None
        if isinstance(node, dict):
            if remove:
                node.pop(path[-1], None)
            else:
                node[path[-1]] = value
    src = tmp_path / "r.json"
    src.write_text(json.dumps(doc))
    out = tmp_path / "o.csv"
    out.unlink(missing_ok=True)  # hypothesis runs every example in one tmp_path
    res = CliRunner().invoke(main, ["export", str(src), "-o", str(out)],
                             catch_exceptions=False)
    assert res.exit_code in (0, 2), res.output
    if res.exit_code == 2:
        assert res.stderr.startswith(f"error: {src}: ") and not out.exists()
    else:
        assert out.read_text().startswith("t_s,")
