"""Scenarios: the schema of a scenario file, its terrain data and its packed arrays.

- :mod:`~tfopt.scenario.schema`: the pydantic models, validation with key paths, loading TOML.
- :mod:`~tfopt.scenario.dem`: reading DEM files (GeoTIFF, ``.npz``, ESRI ASCII), CRS rules,
  the planning region (a package, one module per job).
- :mod:`~tfopt.scenario.ground`: the raw, unsmoothed ground that mission files are checked on.
- :mod:`~tfopt.scenario.model`: a validated scenario packed into the core's arrays.

Importing this package (or validating a scenario) loads neither numba nor matplotlib.
"""

from tfopt.scenario.schema import (
    Cost,
    Hill,
    Moving,
    Point,
    Scenario,
    ScenarioDeprecationWarning,
    ScenarioError,
    Solver,
    Start,
    Target,
    Terrain,
    Threat,
    Vehicle,
    Vortex,
    Wind,
    load_scenario,
    read_toml,
    scenario_from_dict,
)

__all__ = ["Cost", "Hill", "Moving", "Point", "Scenario", "ScenarioDeprecationWarning",
           "ScenarioError", "Solver", "Start",
           "Target", "Terrain", "Threat", "Vehicle", "Vortex", "Wind", "load_scenario",
           "read_toml", "scenario_from_dict"]
