"""tfopt: optimal terrain-following and terrain-masking trajectories.

The public surface::

    scenario = tfopt.load_scenario("examples/hill.toml")
    result = tfopt.solve(scenario, method="auto", seed=0)
    result.to_json("result.json"); result.plot("result.png")

Every name but the method names loads on first use: importing tfopt (as the command line
does before it knows its command) costs nothing, reading and validating a scenario imports
pydantic but compiles nothing (no numba, matplotlib or dask), and ``solve`` brings in the
compiled kernels.
"""

from tfopt.methods import METHOD_NAMES

__all__ = ["solve", "load_scenario", "scenario_from_dict", "Scenario", "ScenarioError",
           "Result", "Plan", "METHOD_NAMES"]
__version__ = "0.1.0"

_LAZY = {"solve": "tfopt.api", "Result": "tfopt.result", "Plan": "tfopt.result",
         "load_scenario": "tfopt.scenario", "scenario_from_dict": "tfopt.scenario",
         "Scenario": "tfopt.scenario", "ScenarioError": "tfopt.scenario"}


def __getattr__(name):
    if name in _LAZY:
        import importlib

        return getattr(importlib.import_module(_LAZY[name]), name)
    raise AttributeError(f"module 'tfopt' has no attribute {name!r}")


def __dir__():
    return sorted(__all__)
