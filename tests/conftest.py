"""Shared scenario builders for the tests."""

from __future__ import annotations

import copy

import pytest

import tfopt

PAPER_HILL = {
    "units": "ft",
    "vehicle": {"speed": 100.0, "eom": "simplified"},
    "cost": {"K": 0.01},
    "start": {"x": 500.0, "y": 1800.0},
    "target": {"x": 500.0, "y": 200.0},
    "terrain": {"hills": [{"x": 500.0, "y": 1000.0, "height": 300.0, "area": 1.0e5}]},
}


def scenario(base=PAPER_HILL, **changes):
    """A validated scenario: ``base`` with top-level tables replaced or merged."""
    d = copy.deepcopy(base)
    for key, value in changes.items():
        if isinstance(value, dict) and isinstance(d.get(key), dict):
            d[key] = {**d[key], **value}
        else:
            d[key] = value
    return tfopt.scenario_from_dict(d)


@pytest.fixture
def hill():
    return scenario()
