"""Scenario files (TOML): the data model, validated once at the edge.

A scenario is parsed into :class:`Scenario`; every problem in the file is reported at once
as ``FILE: key.path: problem`` through :class:`ScenarioError`. Inside the package a
``Scenario`` is trusted. Frame: ``x`` north, ``y`` east; headings in degrees from north toward
east; lengths in ``units``; speeds in units/s; time in s.
"""

from __future__ import annotations

import math
import re
import tomllib
import warnings
from pathlib import Path
from typing import Annotated, Literal

from pydantic import (
    BaseModel,
    ConfigDict,
    Field,
    ValidationError,
    field_validator,
    model_validator,
)

from tfopt.methods import METHOD_NAMES

# strict: a number must be written as one (K = "0.005" is refused); ints are taken as floats
Finite = Annotated[float, Field(allow_inf_nan=False, strict=True)]
Positive = Annotated[float, Field(gt=0.0, allow_inf_nan=False, strict=True)]
NonNegative = Annotated[float, Field(ge=0.0, allow_inf_nan=False, strict=True)]
Latitude = Annotated[float, Field(ge=-90.0, le=90.0, allow_inf_nan=False, strict=True)]
Longitude = Annotated[float, Field(ge=-180.0, le=180.0, allow_inf_nan=False, strict=True)]


class ScenarioError(ValueError):
    """Bad input: the message names the file, each key path and what is wrong with it."""

    def __init__(self, source: str, problems: list[tuple[str, str]]):
        self.source = source
        self.problems = problems
        lines = [f"{source}: {key}: {what}" if key else f"{source}: {what}"
                 for key, what in problems]
        super().__init__("\n".join(lines))


class ScenarioDeprecationWarning(FutureWarning):
    """A scenario file uses a key that has been renamed; the message names the new one."""


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False)


class Point(_Strict):
    """A position: ``x`` (north) and ``y`` (east), or ``lat``/``lon`` over a georeferenced DEM."""

    x: Finite | None = None
    y: Finite | None = None
    lat: Latitude | None = None
    lon: Longitude | None = None

    @model_validator(mode="after")
    def _one_position(self):
        has_xy = self.x is not None and self.y is not None
        has_ll = self.lat is not None and self.lon is not None
        if not has_xy and not has_ll:
            missing = [k for k in ("x", "y") if getattr(self, k) is None]
            raise ValueError(f"{', '.join(missing)}: missing required key (or give lat and lon)")
        if (self.x is None) != (self.y is None) or (self.lat is None) != (self.lon is None):
            raise ValueError("give both x and y, or both lat and lon")
        return self


Angle = Annotated[float, Field(gt=0.0, lt=90.0, allow_inf_nan=False)]


class Vehicle(_Strict):
    """Airspeed, equations of motion and the optional flight limits (lengths in ``units``).

    ``clearance``: the height above the ground to fly at; ``min_clearance``: never less,
    above the raw DEM cells; ``max_climb_deg`` / ``max_dive_deg``: flight-path angle limits;
    ``load_factor``: ``[n_min, n_max]``; ``max_bank_deg``: the bank limit. Without them the
    plan is the paper's (a ground track) and exports use their defaults.
    """

    speed: Positive
    eom: Literal["tangent", "simplified"] = "tangent"
    clearance: NonNegative | None = None
    min_clearance: NonNegative | None = None
    max_climb_deg: Angle | None = None
    max_dive_deg: Angle | None = None
    load_factor: tuple[Finite, Finite] | None = None
    max_bank_deg: Angle | None = None

    @model_validator(mode="after")
    def _limits(self):
        problems = []
        if self.load_factor is not None and not self.load_factor[0] < 1.0 < self.load_factor[1]:
            problems.append(f"load_factor: [{self.load_factor[0]:g}, "
                            f"{self.load_factor[1]:g}] needs n_min < 1 < n_max")
        if (self.min_clearance is not None and self.clearance is not None
                and self.min_clearance > self.clearance):
            problems.append(f"min_clearance: {self.min_clearance:g} exceeds the "
                            f"clearance {self.clearance:g}")
        if problems:
            raise ValueError("; ".join(problems))
        return self

    @property
    def vertical_limits_given(self) -> bool:
        return any(v is not None for v in (self.clearance, self.min_clearance,
                                           self.max_climb_deg, self.max_dive_deg,
                                           self.load_factor))


class Cost(_Strict):
    K: Annotated[float, Field(ge=0.0, le=1.0, allow_inf_nan=False, strict=True)]


class Moving(Point):
    """A point moving at constant velocity from (x, y) at t = 0."""

    speed: NonNegative = 0.0
    heading_deg: Finite = 0.0  # from north toward east

    @property
    def velocity(self) -> tuple[float, float]:
        h = math.radians(self.heading_deg)
        return self.speed * math.cos(h), self.speed * math.sin(h)

    def position(self, t):
        """``(x, y)`` at time ``t`` (a number or an array)."""
        vx, vy = self.velocity
        return self.x + vx * t, self.y + vy * t


class Target(Moving):
    pass


class Start(Point):
    """The start; ``heading_deg`` (optional) is the aircraft's current heading there, which a
    bank-limited plan (``vehicle.max_bank_deg``) starts from."""

    heading_deg: Finite | None = None


class Hill(Point):
    height: Finite
    area: Positive  # b of f += height * exp(-r^2 / b), in units^2


class Terrain(_Strict):
    base: Finite = 0.0
    hills: list[Hill] = []
    dem: str | None = None  # path relative to the scenario file, or "mpl-sample:NAME"
    smoothing: NonNegative = 0.0  # Gaussian filter sigma, in cells
    # the DEM's CRS for a file without one (e.g. "EPSG:4326"); a file's own CRS always wins
    crs: str | None = None
    margin: Positive | None = None  # planning region beyond start and target (units)

    @field_validator("dem", "crs")
    @classmethod
    def _not_blank(cls, v: str | None, info) -> str | None:
        if v is not None and not v.strip():
            what = "the DEM file's path" if info.field_name == "dem" else "a CRS, e.g. EPSG:4326"
            raise ValueError(f"is empty: give {what} or leave the key out")
        return v


class Threat(Moving):
    height: Positive
    area: Positive  # b of the penalty height * exp(-r^2 / b), in units^2
    appears_at: NonNegative = 0.0


class Vortex(Point):
    strength: Positive
    area: Positive  # b of the tangential speed strength * exp(-r^2 / b), in units^2
    direction: Literal["clockwise", "counterclockwise"]


class Wind(_Strict):
    uniform: tuple[Finite, Finite] = (0.0, 0.0)
    # linear shear about the origin: [[du/dx, du/dy], [dv/dx, dv/dy]] (1/s)
    gradient: tuple[tuple[Finite, Finite], tuple[Finite, Finite]] = ((0.0, 0.0), (0.0, 0.0))
    vortices: list[Vortex] = []


class Solver(_Strict):
    """Optional solver settings; the defaults suit the paper's cases."""

    method: Literal[METHOD_NAMES] = "auto"
    seed: Annotated[int, Field(strict=True)] = 0
    # paper's GA + conjugate-gradient: weights of C = c1 dist + c2 J + c3 err (eq. 74),
    # dist and err normalised by the start-target distance and by L at the start
    c1: NonNegative = 1.0
    c2: NonNegative = 0.1
    c3: NonNegative = 1.0


class Scenario(_Strict):
    name: str = ""
    units: Literal["ft", "m"]
    vehicle: Vehicle
    cost: Cost
    start: Start
    target: Target
    terrain: Terrain = Terrain()
    threats: list[Threat] = []
    wind: Wind = Wind()
    solver: Solver = Solver()

    @model_validator(mode="after")
    def _consistent(self) -> Scenario:
        from tfopt.scenario.model import wind_at  # the physics decides what the wind is

        problems = []
        V = self.vehicle.speed
        if self.start.x is None or self.target.x is None:
            return self  # lat/lon positions: checked again once georeferenced
        if (self.start.x, self.start.y) == (self.target.x, self.target.y):
            problems.append("start: equals the target's initial position")
        if self.target.speed >= V:
            problems.append(f"target.speed: {self.target.speed:g} is not slower than the "
                            f"vehicle's airspeed {V:g}, so it cannot be caught")
        for key, p in (("start", self.start), ("target", self.target)):
            w = math.hypot(*wind_at(self, p.x, p.y))
            if w >= V:
                problems.append(f"wind: {w:g} {self.units}/s at the {key} is not slower than "
                                f"the airspeed {V:g}")
        if problems:
            raise ValueError("; ".join(problems))
        return self


def _format_errors(err: ValidationError) -> list[tuple[str, str]]:
    out = []
    for e in err.errors():
        loc = ".".join(str(p) for p in e["loc"])
        if e["type"] == "value_error" and loc:
            # a table's own check: "x: ..." names its key within the table
            what = str(e.get("ctx", {}).get("error", e["msg"]))
            for part in what.split("; "):
                key, sep, rest = part.partition(": ")
                if sep and re.fullmatch(r"[a-z_]+(, [a-z_]+)*", key):
                    out.append((f"{loc}.{key}", rest))
                else:
                    out.append((loc, part))
            continue
        msg = e["msg"]
        if e["type"] == "extra_forbidden":
            msg = "unknown key (check its spelling)"
        elif e["type"] == "missing":
            msg = "missing required key"
        elif e["type"] in ("float_type", "int_type"):  # the strict numbers
            what = "a whole number" if e["type"] == "int_type" else "a number"
            hint = " (write numbers without quotes)" if isinstance(e["input"], str) else ""
            msg = f"expected {what}, not {e['input']!r}{hint}"
        elif e["type"] == "value_error":
            # our cross-field checks: each names its own key
            for part in str(e.get("ctx", {}).get("error", msg)).split("; "):
                key, _, what = part.partition(": ")
                out.append((key, what))
            continue
        out.append((loc, msg))
    return out


POINT_TABLES = ("start", "target")
POINT_LISTS = (("terrain", "hills"), ("threats",), ("wind", "vortices"))


def _points(data: dict):
    """(key path, point dict) of every position in a raw scenario dict."""
    for key in POINT_TABLES:
        if isinstance(data.get(key), dict):
            yield key, data[key]
    for path in POINT_LISTS:
        node = data
        for k in path:
            node = node.get(k, {}) if isinstance(node, dict) else {}
        if isinstance(node, list):
            for i, p in enumerate(node):
                if isinstance(p, dict):
                    yield ".".join(path) + f".{i}", p


def _dem_problem(terrain: Terrain, err) -> tuple[str, str]:
    """A :class:`tfopt.scenario.dem.DemError` as ``(key, problem)``: the file named first, unless
    the declared CRS is at fault."""
    if err.key == "terrain.crs":
        return err.key, str(err)
    return err.key, f"{terrain.dem}: {err}"


def _georeference(sc: Scenario, data: dict, base_dir: Path, source: str) -> dict:
    """Load the DEM, resolve its path and every lat/lon position; the updated raw dict."""
    from tfopt.scenario import dem

    data = {**data, "terrain": dict(data["terrain"])}
    t = sc.terrain
    path = dem.resolve_path(t.dem, base_dir)
    try:
        grid = dem.load(path, t.smoothing, t.crs, sc.units)
    except dem.DemError as err:
        raise ScenarioError(source, [_dem_problem(t, err)]) from None
    data["terrain"]["dem"] = str(path.resolve())
    problems = []
    for key, p in _points(data):
        if p.get("x") is None and p.get("lat") is not None:
            if not grid.georeferenced:
                problems.append((f"{key}.lat", "lat/lon need a georeferenced DEM (this one "
                                 "has no CRS; set terrain.crs or give x, y)"))
                continue
            x, y = grid.xy(p["lat"], p["lon"])
            p.update(x=float(x), y=float(y))
    for key in POINT_TABLES:
        p = data[key]
        if p.get("x") is not None and not grid.contains(p["x"], p["y"]):
            n0, n1, e0, e1 = grid.bounds
            problems.append((key, f"({p['x']:.6g}, {p['y']:.6g}) lies outside the DEM "
                             f"(x {n0:.6g}..{n1:.6g}, y {e0:.6g}..{e1:.6g})"))
    if problems:
        raise ScenarioError(source, problems)
    return data


# keys renamed: (tables holding it, old name, new name)
RENAMED_KEYS = ((("terrain", "hills"), "width", "area"), (("threats",), "width", "area"),
                (("wind", "vortices"), "width", "area"))


def _renamed(data: dict, source: str) -> list[tuple[str, str]]:
    """Read the old names of renamed keys as the new ones, in place, with a
    :class:`ScenarioDeprecationWarning` naming each; returns the problems (both names given)."""
    problems = []
    unit = data.get("units") if isinstance(data.get("units"), str) else "units"
    for path, old, new in RENAMED_KEYS:
        items = data
        for part in path:
            items = items.get(part) if isinstance(items, dict) else None
        if not isinstance(items, list):
            continue
        for i, item in enumerate(items):
            if not isinstance(item, dict) or old not in item:
                continue
            key = ".".join((*path, str(i)))
            if new in item:
                problems.append((f"{key}.{old}", f"given with {new!r}, its new name: give "
                                 f"{new!r} only"))
                continue
            item[new] = item.pop(old)
            warnings.warn(f"{source}: {key}.{old}: renamed {new!r} (it is the b of "
                          f"exp(-r^2 / b), an area in {unit}^2); write {new} = "
                          f"{item[new]!r}, the old name will stop being read",
                          ScenarioDeprecationWarning, stacklevel=3)
    return problems


def _uses_latlon(data: dict) -> list[str]:
    return [key for key, p in _points(data) if p.get("lat") is not None and p.get("x") is None]


def scenario_from_dict(data: dict, source: str = "<scenario>", base_dir=None) -> Scenario:
    """Validate a scenario given as a dictionary (the parsed TOML).

    A DEM path is taken relative to ``base_dir`` (default: the working directory); lat/lon
    positions are converted to the DEM's frame, so every returned scenario has x and y.
    """
    import copy

    data = copy.deepcopy(data)
    renamed = _renamed(data, source)
    if renamed:
        raise ScenarioError(source, renamed)
    try:
        sc = Scenario.model_validate(data)
    except ValidationError as err:
        raise ScenarioError(source, _format_errors(err)) from None
    if sc.terrain.dem is None:
        latlon = _uses_latlon(data)
        if latlon:
            raise ScenarioError(source, [(f"{k}.lat", "lat/lon positions need a "
                                          "georeferenced terrain.dem") for k in latlon])
        return sc
    data = _georeference(sc, data, Path(base_dir or "."), source)
    try:
        sc = Scenario.model_validate(data)
    except ValidationError as err:
        raise ScenarioError(source, _format_errors(err)) from None
    from tfopt.scenario import dem, model

    try:
        model.dem_terrain(sc)  # the planning region: data around the route, enough cells
    except dem.DemError as err:
        raise ScenarioError(source, [_dem_problem(sc.terrain, err)]) from None
    return sc


def read_toml(path: Path, source: str | None = None, key: str = "",
              error: type[ScenarioError] = ScenarioError) -> dict:
    """A TOML file as a dictionary; raises ``error`` (naming ``source``, default the file,
    and ``key``) when it is missing, unreadable or not TOML."""
    path = Path(path)
    source = str(path) if source is None else source
    other = str(path) != source  # then the message names the file read
    try:
        return tomllib.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        what = f"file not found: {path}" if other else "file not found"
    except (OSError, UnicodeDecodeError) as err:
        what = f"cannot read {path}: {err}" if other else f"cannot read: {err}"
    except tomllib.TOMLDecodeError as err:
        what = f"{path} is not valid TOML: {err}" if other else f"not valid TOML: {err}"
    raise error(source, [(key, what)])


def load_scenario(path: str | Path) -> Scenario:
    """Read and validate a TOML scenario file; raises :class:`ScenarioError` on bad input."""
    path = Path(path)
    return scenario_from_dict(read_toml(path), str(path), base_dir=path.parent)
