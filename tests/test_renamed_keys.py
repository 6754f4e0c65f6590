"""Renamed scenario keys: ``width`` of hills, threats and vortices is now ``area`` (the b of
exp(-r^2 / b), an area). The old name is still read, with a ``FutureWarning`` subclass: the
category Python's ``warnings`` docs give for deprecations meant for end users."""

import copy
import tomllib
import warnings
from pathlib import Path

import pytest

import tfopt
from tfopt.scenario import ScenarioDeprecationWarning, ScenarioError

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"
# the three tables that had the key, each with one item
TABLES = {"terrain.hills": ("terrain", "hills"), "threats": ("threats",),
          "wind.vortices": ("wind", "vortices")}


def _new_style() -> dict:
    return tomllib.loads((EXAMPLES / "hill_wind_clockwise.toml").read_text()) | {
        "threats": [{"x": 600.0, "y": 100.0, "height": 400.0, "area": 2.0e4}]}


def _items(data, path):
    for part in path:
        data = data[part]
    return data


def _with_old_name(data, path):
    old = copy.deepcopy(data)
    item = _items(old, path)[0]
    item["width"] = item.pop("area")
    return old


@pytest.mark.parametrize("table", sorted(TABLES))
def test_the_old_key_gives_the_same_scenario_and_warns(table):
    new = _new_style()
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # the new name warns about nothing
        expected = tfopt.scenario_from_dict(new, "new.toml")
    with pytest.warns(ScenarioDeprecationWarning) as caught:
        got = tfopt.scenario_from_dict(_with_old_name(new, TABLES[table]), "old.toml")
    assert got == expected
    (message,) = [str(w.message) for w in caught]
    assert f"old.toml: {table}.0.width: renamed 'area'" in message
    assert "ft^2" in message  # the scenario's units


def test_an_old_file_loads_with_a_warning(tmp_path):
    text = (EXAMPLES / "hill.toml").read_text()
    assert "\narea = " in text
    old = tmp_path / "old_hill.toml"
    old.write_text(text.replace("\narea = ", "\nwidth = "))
    with pytest.warns(ScenarioDeprecationWarning, match="terrain.hills.0.width"):
        got = tfopt.load_scenario(old)
    assert got == tfopt.load_scenario(EXAMPLES / "hill.toml")


def test_both_names_are_refused_naming_the_key():
    data = _new_style()
    data["threats"][0]["width"] = 1.0
    with pytest.raises(ScenarioError, match=r"s.toml: threats.0.width: given with 'area'"):
        tfopt.scenario_from_dict(data, "s.toml")
