"""Test helpers shared by the test modules: repository paths (so no test depends on the
working directory) and the honesty checks of a result."""

import math
from pathlib import Path

import numpy as np
import pytest

import tfopt
from tfopt.core.eom import EOM_CODES, airspeed
from tfopt.core.fields import terrain, wind

REPO = Path(__file__).resolve().parents[1]
EXAMPLES = REPO / "examples"
AIRSPEED_RTOL = 1e-2  # honesty threshold: the airspeed implied by the path within 1%
MISS_RTOL = 1e-3  # honesty threshold: arrival within 0.1% of the start-target distance


def check_honest(result):
    """The honesty checks on a result, from its arrays alone."""
    sc = tfopt.Scenario.model_validate(result.scenario)
    tr = result.trajectory
    t, x, y = tr["t"], tr["x"], tr["y"]
    assert len(t) >= 200 and t[0] == 0.0 and t[-1] == pytest.approx(result.final_time)
    assert (x[0], y[0]) == (sc.start.x, sc.start.y)
    # meets the (moving) target at the final time
    tv = sc.target.velocity
    miss = math.hypot(x[-1] - (sc.target.x + tv[0] * t[-1]), y[-1] - (sc.target.y + tv[1] * t[-1]))
    D = math.hypot(sc.start.x - sc.target.x, sc.start.y - sc.target.y)
    assert miss <= MISS_RTOL * D
    assert miss == pytest.approx(result.miss_distance, abs=1e-9 * D)
    # the airspeed implied by the path (finite differences) and the wind
    from tfopt.scenario import model

    fld = model.field_arrays(sc)
    seg = np.diff(t) > 0
    tm = 0.5 * (t[1:] + t[:-1])[seg]
    xm = 0.5 * (x[1:] + x[:-1])[seg]
    ym = 0.5 * (y[1:] + y[:-1])[seg]
    xd = (np.diff(x)[seg]) / np.diff(t)[seg]
    yd = (np.diff(y)[seg]) / np.diff(t)[seg]
    w = np.array([wind(a, b, fld)[:2] for a, b in zip(xm, ym)])
    g = np.array([terrain(a, b, fld)[1:3] for a, b in zip(xm, ym)])
    V = airspeed(EOM_CODES[sc.vehicle.eom], xd, yd, w[:, 0], w[:, 1], g[:, 0], g[:, 1])
    assert np.max(np.abs(V / sc.vehicle.speed - 1)) < AIRSPEED_RTOL
    assert tm.size > 0
    # the reported cost is the integral of L along the reported path, each threat counted
    # from the time it appears
    from tfopt.core.fields import threat_penalty

    every = model.field_arrays(sc, known_at=math.inf)
    f = np.array([terrain(a, b, every)[0] for a, b in zip(x, y)])
    p = np.zeros_like(t)
    for k, th in enumerate(sc.threats):
        one = every._replace(threats=every.threats[k:k + 1])
        pk = np.array([threat_penalty(a, b, c, one)[0] for a, b, c in zip(x, y, t)])
        p += np.where(t >= th.appears_at, pk, 0.0)
    L = 1 - sc.cost.K + sc.cost.K * (f + p)
    J = np.sum(0.5 * (L[1:] + L[:-1]) * np.diff(t))
    assert J == pytest.approx(result.cost, rel=1e-4)  # trapezoid rule on the samples

