"""tfopt: optimal terrain-following and terrain-masking trajectories.

The public surface::

    scenario = tfopt.load_scenario("examples/hill.toml")
    result = tfopt.solve(scenario, method="auto", seed=0)
    result.to_json("result.json"); result.plot("result.png")
"""

from tfopt.api import solve
from tfopt.methods import METHOD_NAMES
from tfopt.result import Plan, Result
from tfopt.scenario import Scenario, ScenarioError, load_scenario, scenario_from_dict

__all__ = ["solve", "load_scenario", "scenario_from_dict", "Scenario", "ScenarioError",
           "Result", "Plan", "METHOD_NAMES"]
__version__ = "0.1.0"
