"""``tfopt reproduce``: every figure and table written, sensible images, consistent results."""

import csv
import math

import numpy as np
import pytest
from click.testing import CliRunner
from PIL import Image

from tfopt.cli.reproduce import reproduce_command
from tfopt.reproduce import (
    FIGURES,
    PAPER_POPUP_TIMES_S,
    TABLES,
    closest_approach,
    popup_times,
    reproduce,
)

# 9 fixed cases (Fig. 5: 2, Figs. 6-7: 3 each, Fig. 8: the original) and 3 pop-up re-plans
N_CASES = 12
# the optimum with more threats cannot be cheaper: the penalty is non-negative (allowance for
# the solver's convergence only)
COST_RTOL = 1e-9
MAX_PNG_BYTES = 400_000  # the README embeds these figures


@pytest.fixture(scope="module")
def made(tmp_path_factory):
    out = tmp_path_factory.mktemp("reproduce") / "figures"  # created by reproduce
    rows = reproduce(out, quiet=True, methods=("auto",))
    return out, rows


def read_csv(path):
    with open(path, newline="", encoding="utf-8") as f:
        return list(csv.DictReader(f))


def test_every_file_is_written_and_nothing_else(made):
    out, _ = made
    assert sorted(p.name for p in out.iterdir()) == sorted(FIGURES + TABLES)


@pytest.mark.parametrize("name", FIGURES)
def test_figures_are_valid_pngs_of_sensible_size(made, name):
    path = made[0] / name
    assert 20_000 < path.stat().st_size < MAX_PNG_BYTES
    with Image.open(path) as im:
        im.verify()
    with Image.open(path) as im:
        assert im.format == "PNG"
        width, height = im.size
        assert 700 <= width <= 2000 and 400 <= height <= 1500
        # not blank: a figure of fields and paths has many colours
        assert len(im.convert("RGB").getcolors(maxcolors=1 << 20)) > 50


def test_table_has_a_row_per_case_with_finite_results(made):
    out, rows = made
    table = read_csv(out / "table.csv")
    assert len(table) == len(rows) == N_CASES
    assert len({(r["figure"], r["case"]) for r in table}) == N_CASES
    assert {r["method"] for r in table} == {"auto"}
    for r in table:
        assert r["success"] == "True", r
        for key in ("cost", "final_time_s", "miss_distance", "wall_time_s"):
            assert math.isfinite(float(r[key])), (key, r)
    md = (out / "table.md").read_text(encoding="utf-8").splitlines()
    assert len(md) == 2 + N_CASES
    assert len({line.count("|") for line in md}) == 1  # every row has every column


@pytest.mark.parametrize("figure", ["fig6", "fig7"])
def test_more_threats_never_make_the_optimum_cheaper(made, figure):
    rows = [r for r in made[1] if r["figure"] == figure]
    assert rows[0]["case"].endswith("(target only)")
    costs = [r["cost"] for r in rows]  # paths 1, 2, 3: no threat, threat 1, both
    assert len(costs) == 3 and len({r["eom"] for r in rows}) == 1
    assert costs[1] >= costs[0] * (1 - COST_RTOL)
    assert costs[2] >= costs[1] * (1 - COST_RTOL)


def test_popups_are_found_at_the_papers_times_scaled_and_cost_more(made):
    rows = [r for r in made[1] if r["figure"] == "fig8"]
    original, popups = rows[0], rows[1:]
    assert len(popups) == len(PAPER_POPUP_TIMES_S)
    times = popup_times(original["final_time_s"])
    assert times[-1] / original["final_time_s"] == pytest.approx(39.79 / 90.0)
    for r, tp in zip(popups, times):
        assert f"{tp:.2f} s" in r["case"]
        assert "re-planned" in r["message"]
        # the flown path is admissible for the original problem, where the threat is free
        assert r["cost"] >= original["cost"] * (1 - COST_RTOL)


def test_closest_approach_of_a_straight_path_to_a_moving_threat():
    from tfopt.scenario import Threat

    threat = Threat(x=0.0, y=100.0, height=1.0, area=1.0, speed=10.0, heading_deg=-90.0)
    t = np.linspace(0.0, 10.0, 7)  # few samples: exact between them too
    traj = {"t": t, "x": 10.0 * t - 50.0, "y": np.full_like(t, 30.0)}
    tk, xk, yk, dist = closest_approach(traj, threat)
    # relative position (10 t - 50, 10 t - 70): nearest at t = 6, distance sqrt(200)
    assert tk == pytest.approx(6.0)
    assert (xk, yk) == pytest.approx((10.0, 30.0))
    assert dist == pytest.approx(math.sqrt(200.0))


def test_unknown_method_is_refused_before_anything_is_written(tmp_path):
    with pytest.raises(ValueError, match="auto, paper"):
        reproduce(tmp_path / "out", methods=("newton",))
    assert not (tmp_path / "out").exists()


def test_cli_quiet_writes_everything_and_prints_nothing(tmp_path):
    out = tmp_path / "figs"
    res = CliRunner().invoke(reproduce_command, [str(out), "--quiet", "--method", "auto"],
                             catch_exceptions=False)
    assert res.exit_code == 0
    assert res.stdout == "" and res.stderr == ""
    assert sorted(p.name for p in out.iterdir()) == sorted(FIGURES + TABLES)
    assert len(read_csv(out / "table.csv")) == N_CASES
