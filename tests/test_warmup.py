"""tfopt.warmup: after it, solving the shipped examples compiles no kernel.

numba compiles one specialisation per distinct tuple of argument types; a dispatcher's
``signatures`` lists those compiled (numba docs, "Dispatcher objects"). A solve that needs a
type the warm-up did not use would add a signature, i.e. compile during that solve.
"""

from pathlib import Path

import pytest

import tfopt
from tfopt.core import eom, fields, optimality, paths, shooting
from tfopt.solvers import auto, scan
from tfopt.warmup import warmup

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"


def _signatures():
    out = {}
    for mod in (shooting, paths, optimality, fields, eom, auto, scan):
        for name in dir(mod):
            f = getattr(mod, name)
            if hasattr(f, "signatures") and hasattr(f, "py_func"):
                out[f"{mod.__name__}.{name}"] = set(f.signatures)
    return out


@pytest.mark.parametrize("example", ["hill.toml", "moving_target_tangent.toml",
                                     "jacksboro_popup.toml"])
def test_examples_compile_nothing_after_warmup(example):
    times = warmup()
    assert set(times) == {"analytic", "dem", "total"}
    before = _signatures()
    tfopt.solve(tfopt.load_scenario(EXAMPLES / example))
    after = _signatures()
    grown = {k: after[k] - before[k] for k in after if after[k] - before[k]}
    assert not grown, f"{example} compiled after the warm-up: {grown}"
