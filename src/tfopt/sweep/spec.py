"""Sweep files: parsing and validating every scenario a sweep makes (:func:`load_sweep`)."""

from __future__ import annotations

import copy
import hashlib
import itertools
import json
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any, get_args, get_origin

from pydantic import BaseModel

from tfopt.scenario import Scenario, ScenarioError, read_toml, scenario_from_dict

MODES = ("grid", "zip", "random")
DISTRIBUTIONS = ("uniform", "choice")
SWEEP_KEYS = ("base", "mode", "axes", "random")
MAX_REPORTED_PROBLEMS = 20


class SweepError(ScenarioError):
    """Bad sweep input: ``FILE: key: problem`` lines, like :class:`ScenarioError`."""


@dataclass(frozen=True)
class Sweep:
    """A validated sweep: the scenarios to solve and the swept values of each.

    ``points[i]`` maps each axis (key path) to its value in scenario ``i``; ``scenarios[i]``
    is that scenario as a dictionary (the base's TOML with the values set), already
    validated; a DEM path in it is relative to the folder of the base scenario, ``base``.
    ``digest`` identifies the whole sweep (every scenario in full).
    """

    path: Path
    base: Path
    mode: str
    axes: tuple[str, ...]
    points: list[dict[str, Any]]
    scenarios: list[dict]
    digest: str

    def __len__(self) -> int:
        return len(self.scenarios)


# --------------------------------------------------------------------------- sweep files

def _key_parts(key: str) -> tuple[str | int, ...]:
    return tuple(int(p) if p.isdigit() else p for p in key.split("."))


def _model_accepts(parts) -> bool:
    """Whether the scenario model has a field at this key path (whatever the base holds)."""
    tp = Scenario
    for part in parts:
        origin, args = get_origin(tp), get_args(tp)
        if isinstance(part, int):
            if origin is list:
                tp = args[0]
            elif origin is tuple and part < len(args):
                tp = args[part]
            else:
                return False
        elif (origin is None and isinstance(tp, type) and issubclass(tp, BaseModel)
              and part in tp.model_fields):
            tp = tp.model_fields[part].annotation
        else:
            return False
    return True


def _path_problem(base: dict, key: str) -> str | None:
    """Why ``key`` cannot be set in the base scenario's TOML, or None if it can."""
    parts = _key_parts(key)
    if not key or any(p == "" for p in parts):
        return "not a key path (dotted keys, a list index as a number: threats.0.x)"
    node: Any = base
    for depth, part in enumerate(parts):
        here = ".".join(str(p) for p in parts[:depth]) or "the scenario"
        if isinstance(node, list):
            if not isinstance(part, int):
                return f"{here} is a list: index it with a number"
            if part >= len(node):
                return (f"the base scenario's {here} has {len(node)} item(s), so no item "
                        f"{part}")
            node = node[part]
        elif isinstance(node, dict):
            if part in node:
                node = node[part]
                continue
            if isinstance(part, int):
                return f"{here} is a table, not a list"
            # absent from the base: settable if the model has the key, as a table path
            if not _model_accepts(parts):
                return "unknown key path: not in the base scenario nor a scenario key"
            ints = [k for k in range(depth, len(parts)) if isinstance(parts[k], int)]
            if ints:
                item = ".".join(map(str, parts[:ints[0] + 1]))
                return f"the base scenario has no {item} (list items can be swept, not added)"
            return None
        else:
            return f"{here} is a value, not a table or a list"
    return None


def _with_values(base: dict, point: dict) -> dict:
    data = copy.deepcopy(base)
    for key, value in point.items():
        parts = _key_parts(key)
        node = data
        for part in parts[:-1]:
            node = node.setdefault(part, {}) if isinstance(node, dict) else node[part]
        node[parts[-1]] = copy.deepcopy(value)
    return data


def _kind(value) -> str:
    if isinstance(value, bool):
        return "boolean"
    if isinstance(value, int | float):
        return "number"
    if isinstance(value, str):
        return "string"
    if isinstance(value, list):
        return "array"
    return "table"


def _check_values(values, where: str, problems: list) -> bool:
    if not isinstance(values, list) or not values:
        problems.append((where, "expected a non-empty array of values"))
        return False
    kinds = {_kind(v) for v in values}
    if "table" in kinds:
        problems.append((where, "values must be numbers, strings, booleans or arrays"))
        return False
    if len(kinds) > 1:
        problems.append((where, "values mix " + " and ".join(k + "s" for k in sorted(kinds))))
        return False
    return True


def _distribution(spec, where: str, problems: list):
    """A validated distribution ``(name, args)`` or None (the problem recorded)."""
    if not isinstance(spec, dict) or len(spec) != 1:
        problems.append((where, "expected a distribution: { uniform = [low, high] } or "
                                "{ choice = [values...] }"))
        return None
    (name, args), = spec.items()
    if name not in DISTRIBUTIONS:
        problems.append((where, f"unknown distribution {name!r}; choose one of: "
                                f"{', '.join(DISTRIBUTIONS)}"))
        return None
    if name == "uniform":
        if (not isinstance(args, list) or len(args) != 2
                or not all(_kind(a) == "number" and math.isfinite(a) for a in args)
                or args[0] > args[1]):
            problems.append((where, "uniform: expected [low, high], finite, low <= high"))
            return None
        return name, [float(a) for a in args]
    return (name, args) if _check_values(args, where, problems) else None


def _points(definition: dict, problems: list) -> tuple[tuple[str, ...], list[dict]]:
    """The axes and the swept values of every scenario, from the sweep's tables."""
    mode = definition.get("mode", "grid")
    axes_table = definition.get("axes")
    random_table = definition.get("random")
    for name, table in (("axes", axes_table), ("random", random_table)):
        if table is not None and not isinstance(table, dict):
            problems.append((name, "expected a table"))
            return (), []
    if mode not in MODES:
        problems.append(("mode", f"{mode!r} is not one of: {', '.join(MODES)}"))
        return (), []
    if mode == "random":
        if axes_table:
            problems.append(("axes", 'not used with mode = "random": give each swept key a '
                                     "distribution in [random]"))
        return _random_points(random_table or {}, problems)
    if random_table is not None:
        problems.append(("random", f'only used with mode = "random" (mode is "{mode}")'))
    if not axes_table:
        problems.append(("axes", "no axes: give at least one key path and its values"))
        return (), []
    ok = [_check_values(v, f'axes."{k}"', problems) for k, v in axes_table.items()]
    if not all(ok):
        return (), []
    axes = tuple(axes_table)
    if mode == "zip":
        lengths = {len(v) for v in axes_table.values()}
        if len(lengths) > 1:
            problems.append(("axes", 'mode = "zip" needs axes of equal length; lengths: '
                             + ", ".join(f'"{k}" {len(v)}' for k, v in axes_table.items())))
            return (), []
        combos = zip(*axes_table.values(), strict=True)
    else:
        combos = itertools.product(*axes_table.values())
    return axes, [dict(zip(axes, c, strict=True)) for c in combos]


def _random_points(table: dict, problems: list) -> tuple[tuple[str, ...], list[dict]]:
    import numpy as np

    samples, seed = table.get("samples"), table.get("seed", 0)
    if _kind(samples) != "number" or not isinstance(samples, int) or samples < 1:
        problems.append(("random.samples", "expected a whole number of samples >= 1"))
    if _kind(seed) != "number" or not isinstance(seed, int) or seed < 0:
        problems.append(("random.seed", "expected a whole number >= 0"))
    specs = {k: _distribution(v, f'random."{k}"', problems)
             for k, v in table.items() if k not in ("samples", "seed")}
    if not specs:
        problems.append(("random", "no swept keys: give key paths with distributions"))
    if problems:
        return (), []
    rng = np.random.default_rng(seed)
    columns = {}
    for key, (name, args) in specs.items():  # drawn axis by axis, in file order
        if name == "uniform":
            columns[key] = [float(v) for v in rng.uniform(args[0], args[1], samples)]
        else:
            columns[key] = [args[int(j)] for j in rng.integers(0, len(args), samples)]
    axes = tuple(specs)
    return axes, [{k: columns[k][i] for k in axes} for i in range(samples)]


def _axis_section(mode: str, key: str) -> str:
    return f'{"random" if mode == "random" else "axes"}."{key}"'


def _validate(sweep_path, base_dir, mode, axes, points, scenarios):
    """Validate every generated scenario: ``(problems, dumps)``, the problems grouped, each
    naming its axis if it can, and each valid scenario in full (for the sweep's digest)."""
    grouped: dict[tuple[str, str], list[int]] = {}
    dumps = []
    for i, data in enumerate(scenarios):
        try:
            sc = scenario_from_dict(data, str(sweep_path), base_dir=base_dir)
            dumps.append(sc.model_dump(mode="json"))
            found = []
        except ScenarioError as err:
            found = err.problems
        for key, what in found:
            axis = next((a for a in axes if key == a or key.startswith(a + ".")), None)
            if axis is None:  # a cross-field problem: named by its scenario key
                group = (key, what)
            else:
                sub = "" if key == axis else f" ({key})"
                group = (_axis_section(mode, axis), f"value {points[i][axis]!r}{sub}: {what}")
            grouped.setdefault(group, []).append(i)
    problems = []
    for (key, what), where in grouped.items():
        listed = ", ".join(map(str, where[:5])) + (" ..." if len(where) > 5 else "")
        which = f"scenario{'s' if len(where) > 1 else ''} {listed}"
        if not any(key == _axis_section(mode, a) for a in axes):
            first = ", ".join(f"{a} = {points[where[0]][a]!r}" for a in axes)
            which += f"; scenario {where[0]} has {first}"
        problems.append((key, f"{what} ({which})"))
    if len(problems) > MAX_REPORTED_PROBLEMS:
        more = len(problems) - MAX_REPORTED_PROBLEMS
        problems = problems[:MAX_REPORTED_PROBLEMS] + [("", f"... and {more} more problems")]
    return problems, dumps


def load_sweep(path: str | Path) -> Sweep:
    """Read and validate a sweep file and every scenario it makes; raises :class:`SweepError`."""
    path = Path(path)
    source = str(path)
    definition = read_toml(path, source, error=SweepError)
    problems = [(k, "unknown key (check its spelling)") for k in definition
                if k not in SWEEP_KEYS]
    base_name = definition.get("base")
    if not isinstance(base_name, str) or not base_name:
        problems.append(("base", "missing: the scenario file to sweep, relative to this one"))
        raise SweepError(source, problems)
    base_path = path.parent / base_name
    base = read_toml(base_path, source, "base", error=SweepError)
    try:
        scenario_from_dict(base, str(base_path), base_dir=base_path.parent)
    except ScenarioError as err:
        problems += [("base", f"{base_path}: {k}: {w}" if k else f"{base_path}: {w}")
                     for k, w in err.problems]
    axes, points = _points(definition, problems)
    if problems:
        raise SweepError(source, problems)
    mode = definition.get("mode", "grid")
    problems = [(_axis_section(mode, a), why) for a in axes
                if (why := _path_problem(base, a)) is not None]
    if problems:
        raise SweepError(source, problems)
    scenarios = [_with_values(base, p) for p in points]
    problems, validated = _validate(path, base_path.parent, mode, axes, points, scenarios)
    if problems:
        raise SweepError(source, problems)
    digest = hashlib.sha256(json.dumps({"axes": axes, "points": points, "scenarios": validated},
                                       sort_keys=True).encode()).hexdigest()
    return Sweep(path, base_path, mode, axes, points, scenarios, digest)


