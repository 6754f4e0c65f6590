"""tfopt: optimal terrain-following and terrain-masking trajectories.

The public surface::

    scenario = tfopt.load_scenario("examples/hill.toml")
    result = tfopt.solve(scenario, method="auto", seed=0)
    result.to_json("result.json"); result.plot("result.png")

``solve`` and the result types load on first use, so that reading and validating a scenario
compiles nothing (no numba, matplotlib or dask).
"""

from tfopt.methods import METHOD_NAMES
from tfopt.scenario import Scenario, ScenarioError, load_scenario, scenario_from_dict

__all__ = ["solve", "load_scenario", "scenario_from_dict", "Scenario", "ScenarioError",
           "Result", "Plan", "METHOD_NAMES"]
__version__ = "0.1.0"

_LAZY = {"solve": "tfopt.api", "Result": "tfopt.result", "Plan": "tfopt.result"}


def __getattr__(name):
    if name in _LAZY:
        import importlib

        return getattr(importlib.import_module(_LAZY[name]), name)
    raise AttributeError(f"module 'tfopt' has no attribute {name!r}")


def __dir__():
    return sorted(__all__)
