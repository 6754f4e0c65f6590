"""tfopt.solve with vehicle.max_bank_deg: every plan flown under the limit, re-plans starting
from the heading the aircraft has when the threat pops up."""

import numpy as np
import pytest

import tfopt
from tfopt.flight.bank import bank_limited
from tfopt.flight.kinematics import bank_deg, heading_rate

from .conftest import scenario

LIMIT_DEG = 15.0
BANK_TOL_DEG = 1e-5  # finite differences of the heading samples


def test_a_bank_limited_solve_flies_the_limited_track():
    free = tfopt.solve(scenario())
    sc = scenario(vehicle={"speed": 100.0, "eom": "simplified", "max_bank_deg": LIMIT_DEG})
    r = tfopt.solve(sc)
    assert r.success and "bank limit" in r.message
    tr = r.trajectory
    bank = bank_deg(100.0, heading_rate(tr["t"], tr["heading_deg"]), "ft")
    assert np.abs(bank).max() <= LIMIT_DEG + BANK_TOL_DEG
    assert np.abs(bank).max() >= LIMIT_DEG - 0.1  # the limit binds: the free plan needs 25
    direct = bank_limited(sc, free, LIMIT_DEG)
    assert r.cost == pytest.approx(direct.cost, rel=1e-9) and r.cost > free.cost
    (info,) = r.flight["bank_limit"]
    assert info["active"] and info["cost_increase"] == pytest.approx(r.cost - free.cost,
                                                                     rel=1e-6)
    assert not r.flight["bank_limit_exceeded"]


def test_a_loose_limit_changes_nothing():
    free = tfopt.solve(scenario())
    r = tfopt.solve(scenario(vehicle={"speed": 100.0, "eom": "simplified",
                                      "max_bank_deg": 40.0}))
    assert r.cost == free.cost and r.flight["bank_limit"][0]["active"] is False
    np.testing.assert_array_equal(r.trajectory["x"], free.trajectory["x"])


def test_a_replan_starts_from_the_heading_flown():
    sc = scenario(vehicle={"speed": 100.0, "eom": "simplified", "max_bank_deg": 20.0},
                  threats=[dict(x=300.0, y=700.0, height=400.0, area=1.5e4, appears_at=8.0)])
    r = tfopt.solve(sc)
    assert r.success and len(r.plans) == 2
    tr = r.trajectory
    k = int(np.flatnonzero(np.diff(tr["plan"]) > 0)[0])  # last sample of the first plan
    assert tr["t"][k] == pytest.approx(8.0) and tr["t"][k + 1] == pytest.approx(8.0)
    dpsi = np.mod(tr["heading_deg"][k + 1] - tr["heading_deg"][k] + 180.0, 360.0) - 180.0
    assert abs(dpsi) < 1e-6  # no instantaneous turn at the re-plan
    bank = bank_deg(100.0, heading_rate(tr["t"], tr["heading_deg"], tr["plan"]), "ft")
    assert np.abs(bank).max() <= 20.0 + BANK_TOL_DEG
    assert [b["initial_heading_deg"] is None for b in r.flight["bank_limit"]] == [True, False]


def test_the_status_says_what_kind_of_answer_it_is(tmp_path):
    from tfopt.result import STATUS_DIRECT, STATUS_EXTREMAL, STATUS_MESSAGES

    free = tfopt.solve(scenario())
    limited = tfopt.solve(scenario(vehicle={"speed": 100.0, "eom": "simplified",
                                            "max_bank_deg": LIMIT_DEG}))
    assert (free.status, limited.status) == (STATUS_EXTREMAL, STATUS_DIRECT)
    limited.to_json(tmp_path / "r.json")
    back = tfopt.Result.from_json(tmp_path / "r.json")
    assert back.status == STATUS_DIRECT and "not an extremal" in STATUS_MESSAGES[back.status]
