"""tfopt flight-table: the paper's plans flown in JSBSim, both EOMs (one case here)."""

import csv

import pytest

from tfopt.flight.comparison import CASES, COLUMNS, TABLES, compare

from .helpers import EXAMPLES

FLOWN_J_RTOL = 0.02  # a plan flown closed-loop costs within 2 % of its plan (measured 0.5 %)
CROSS_TRACK_MAX_M = 10.0  # measured 4.3 m on the single hill


def test_the_single_hill_flown_with_both_eoms(tmp_path):
    rows = compare(tmp_path, EXAMPLES, cases=CASES[:1])
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted(TABLES)
    assert [r["eom"] for r in rows] == ["tangent", "simplified"]
    for r in rows:
        assert r["outcome"] == "end" and r["flags"] == ""
        assert r["flown_J"] == pytest.approx(r["planned_J"], rel=FLOWN_J_RTOL)
        assert r["cross_track_max_m"] < CROSS_TRACK_MAX_M and r["min_agl_m"] > 15.0
        # the 15 deg limit binds (the hill's plan needs 25 deg): it costs J
        assert r["bank_limit_cost"] > 0 and r["max_bank_deg"] > 15.0
    with open(tmp_path / "flight_table.csv") as f:
        table = list(csv.DictReader(f))
    assert list(table[0]) == list(COLUMNS) and len(table) == 2
    assert "single hill | tangent" in (tmp_path / "flight_table.md").read_text()
