"""Trade studies: one scenario solved over a grid, a zip or random samples of its parameters.

A sweep file (TOML) names a base scenario and the parameters to vary, by dotted key path into
the scenario (a list index as a number)::

    base = "hill.toml"                  # relative to the sweep file
    mode = "grid"                       # "grid" (every combination) | "zip" | "random"
    [axes]                              # grid and zip
    "cost.K" = [0.005, 0.01, 0.02]
    "terrain.hills.0.height" = [150.0, 300.0]
    [random]                            # random only
    samples = 200
    seed = 0
    "threats.0.x" = { uniform = [400.0, 800.0] }
    "threats.0.appears_at" = { choice = [10.0, 20.0, 30.0] }

Every generated scenario is validated like a scenario file before anything runs; every
problem is reported at once as ``SWEEP: key: problem`` (:class:`SweepError`). Each scenario
is then solved (with its own ``solver.method`` and ``solver.seed``) as one task on
dask.distributed, and the table has one row per scenario: ``index``, one column per axis
(named by its key path), ``success, message, cost, final_time, miss_distance, wall_time_s``.

Nothing is lost and nothing done twice: each finished row is appended (flushed and fsynced)
to the journal ``OUTPUT.journal.jsonl``, whose first line holds a digest of the sweep; the
table is rewritten atomically every few rows, at the end and on an interrupt. Running the
same sweep to the same output again resumes from the journal, skipping finished rows; a
different sweep is refused. A solve that raises, or a worker that dies (the task is tried on
a second worker, then recorded), gives a row with ``success`` false and the reason.

Test hook: a worker whose environment has ``TFOPT_SWEEP_TEST_CRASH_INDEX=i`` kills itself
(``os._exit(1)``) when it starts the task of scenario ``i``; the tests use it to crash a
worker deterministically. It has no other use.
"""

from __future__ import annotations

import copy
import hashlib
import itertools
import json
import math
import os
import sys
import time
import uuid
from concurrent.futures import CancelledError
from dataclasses import dataclass
from pathlib import Path
from typing import Any, get_args, get_origin

from pydantic import BaseModel

from tfopt.io import atomic_path, missing_directory, write_text_atomic
from tfopt.result import json_float
from tfopt.scenario import Scenario, ScenarioError, read_toml, scenario_from_dict

MODES = ("grid", "zip", "random")
DISTRIBUTIONS = ("uniform", "choice")
SWEEP_KEYS = ("base", "mode", "axes", "random")
RESULT_COLUMNS = ("success", "message", "cost", "final_time", "miss_distance", "wall_time_s")
FLOAT_COLUMNS = ("cost", "final_time", "miss_distance", "wall_time_s")
CRASH_ENV = "TFOPT_SWEEP_TEST_CRASH_INDEX"
JOURNAL_SUFFIX = ".journal.jsonl"
JOURNAL_FORMAT = 1
# rewrite the table after this many new rows or this many seconds, whichever comes first
CHECKPOINT_ROWS = 10
CHECKPOINT_S = 10.0
# a scenario whose worker dies is tried on one more worker before its failure is recorded
ALLOWED_WORKER_DEATHS = 1
MAX_REPORTED_PROBLEMS = 20


class SweepError(ScenarioError):
    """Bad sweep input: ``FILE: key: problem`` lines, like :class:`ScenarioError`."""


class SweepInterrupted(KeyboardInterrupt):
    """The sweep was interrupted; every finished row is in the output and the journal."""

    def __init__(self, output: Path, rows: int, total: int):
        self.output, self.rows, self.total = output, rows, total
        super().__init__(f"{rows} of {total} rows written to {output}")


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


# --------------------------------------------------------------------------- the table

def _failure(point: dict, index: int, message: str) -> dict:
    return {"index": index, **point, "success": False, "message": message,
            **dict.fromkeys(FLOAT_COLUMNS)}


def to_table(sweep: Sweep, rows: dict[int, dict]):
    """The rows (by index) as a :class:`pyarrow.Table`, ordered by index; NaN is null."""
    import pyarrow as pa

    ordered = [rows[i] for i in sorted(rows)]
    columns = {"index": pa.array([r["index"] for r in ordered], pa.int64())}
    for axis in sweep.axes:
        values = [r[axis] for r in ordered]
        sample = [p[axis] for p in sweep.points[:1]]  # typed even when no row is done
        columns[axis] = pa.array(values) if values else pa.array(sample).slice(0, 0)
    columns["success"] = pa.array([r["success"] for r in ordered], pa.bool_())
    columns["message"] = pa.array([r["message"] for r in ordered], pa.string())
    for name in FLOAT_COLUMNS:
        columns[name] = pa.array([r[name] for r in ordered], pa.float64())
    meta = {"tfopt.sweep.digest": sweep.digest, "tfopt.sweep.file": str(sweep.path),
            "tfopt.sweep.scenarios": str(len(sweep))}
    return pa.table(columns).replace_schema_metadata(meta)


def _write_table(table, output: Path, as_csv: bool) -> None:
    import pyarrow as pa

    with atomic_path(output) as tmp:
        if as_csv:
            import pyarrow.csv as pacsv

            for i, field in enumerate(table.schema):  # CSV has no lists: write them as JSON
                if pa.types.is_list(field.type):
                    text = [json.dumps(v) for v in table.column(i).to_pylist()]
                    table = table.set_column(i, field.name, pa.array(text, pa.string()))
            pacsv.write_csv(table, tmp)
        else:
            import pyarrow.parquet as pq

            pq.write_table(table, tmp)


def journal_path(output: str | Path) -> Path:
    return Path(str(output) + JOURNAL_SUFFIX)


def _previous_rows(sweep: Sweep, output: Path, as_csv: bool) -> dict[int, dict]:
    """Finished rows of an earlier run of this sweep to ``output``; a different sweep refused."""
    journal = journal_path(output)
    fresh = (f"to start afresh delete {output} and {journal}, or write to another output")
    if journal.exists():
        lines = journal.read_bytes().split(b"\n")
        try:
            header = json.loads(lines[0])
        except ValueError:
            header = {}
        if not isinstance(header, dict) or header.get("format") != JOURNAL_FORMAT:
            raise SweepError(str(journal), [("", f"not a tfopt sweep journal; {fresh}")])
        if header.get("digest") != sweep.digest:
            raise SweepError(str(output), [("", f"was made by a different sweep than "
                                                f"{sweep.path} (or its base changed); "
                                                f"{fresh}")])
        rows = {}
        # the last line is incomplete if a write was cut short: that row is simply not done
        for number, line in enumerate(lines[1:-1], start=2):
            try:
                row = json.loads(line)
                index = int(row["index"])
            except (ValueError, KeyError, TypeError):
                raise SweepError(str(journal), [("", f"line {number} is corrupt; "
                                                     f"{fresh}")]) from None
            if 0 <= index < len(sweep):
                rows.setdefault(index, row)
        return rows
    if not output.exists():
        return {}
    if not as_csv:
        import pyarrow.parquet as pq

        try:
            table = pq.read_table(output)
            meta = table.schema.metadata or {}
        except Exception:  # any unreadable file: refused below, not overwritten
            meta = {}
        if meta.get(b"tfopt.sweep.digest") == sweep.digest.encode():
            return {r["index"]: r for r in table.to_pylist()}
    raise SweepError(str(output), [("", f"exists and its journal {journal} does not, so it "
                                        f"cannot be resumed; {fresh}")])


class _Journal:
    """Append-only record of finished rows, one JSON line each, flushed and fsynced."""

    def __init__(self, path: Path, sweep: Sweep, rows: dict[int, dict]):
        header = {"format": JOURNAL_FORMAT, "digest": sweep.digest, "sweep": str(sweep.path),
                  "scenarios": len(sweep)}
        # rewritten whole first, so an incomplete last line of an earlier run is dropped
        write_text_atomic(path, "".join(_line(r) for r in [header, *rows.values()]))
        self._file = open(path, "a", encoding="utf-8")

    def append(self, row: dict) -> None:
        self._file.write(_line(row))
        self._file.flush()
        os.fsync(self._file.fileno())

    def close(self) -> None:
        self._file.close()


def _line(obj: dict) -> str:
    return json.dumps(obj, allow_nan=False) + "\n"


# --------------------------------------------------------------------------- running

def _solve_task(index: int, data: dict, base_dir: str,
                keep_json: bool) -> tuple[dict, str | None]:
    """Run on a worker: solve scenario ``index`` (a DEM path in it relative to ``base_dir``,
    the base scenario's folder); its result numbers and, if asked, its JSON."""
    if os.environ.get(CRASH_ENV) == str(index):  # test hook, see the module docstring
        os._exit(1)
    import tfopt
    from tfopt.integrate import set_batch_threads

    set_batch_threads(1)  # the sweep is parallel across scenarios, one core each
    scenario = scenario_from_dict(data, base_dir=base_dir)
    result = tfopt.solve(scenario, method=scenario.solver.method, seed=scenario.solver.seed)
    row = {"success": bool(result.success), "message": result.message,
           "cost": json_float(result.cost), "final_time": json_float(result.final_time),
           "miss_distance": json_float(result.miss_distance),
           "wall_time_s": json_float(result.solver["wall_time_s"])}
    return row, (result.to_json() + "\n" if keep_json else None)


def default_workers() -> int:
    """One worker process per core this process may use."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # not on Linux
        return os.cpu_count() or 1


def dask_setup(worker) -> None:
    """Worker preload (see :func:`local_cluster`): Ctrl-C in a terminal reaches the whole
    process group; the sweep's own process handles it and shuts the workers down."""
    import signal

    try:
        signal.signal(signal.SIGINT, signal.SIG_IGN)
    except ValueError:  # not the main thread: a worker in this process, nothing to do
        pass


def local_cluster(workers: int | None = None):
    """A LocalCluster for sweeps: ``workers`` processes (default one per core), one thread
    each, a task per worker at a time, a task tried on a second worker if the first dies,
    then failed, and workers that leave Ctrl-C to the sweep (:func:`dask_setup`)."""
    import logging

    import dask
    from distributed import LocalCluster

    settings = {"distributed.scheduler.allowed-failures": ALLOWED_WORKER_DEATHS,
                # a dying worker takes down only the task it runs, not queued innocents
                "distributed.scheduler.worker-saturation": 1.0}
    with dask.config.set(settings):
        return LocalCluster(n_workers=workers or default_workers(), threads_per_worker=1,
                            processes=True, dashboard_address=":0",  # any free port
                            silence_logs=logging.CRITICAL, preload=[__name__])


def _connect(workers, scheduler):
    from distributed import Client

    if scheduler is None:
        cluster = local_cluster(workers)
        return Client(cluster), cluster
    try:
        return Client(scheduler, timeout="10s"), None
    except (OSError, TimeoutError, ValueError) as err:
        raise SweepError(f"--scheduler {scheduler}",
                         [("", f"cannot connect to the scheduler: {err}")]) from None


def _compute(sweep, todo, rows, journal, client, keep, progress, checkpoint) -> None:
    """Solve the scenarios ``todo`` on ``client``, recording each row as it finishes."""
    from distributed import as_completed

    run = uuid.uuid4().hex[:8]
    futures = {client.submit(_solve_task, i, sweep.scenarios[i], str(sweep.base.parent),
                             keep is not None,
                             key=f"tfopt-sweep-{run}-{i:05d}", pure=False, retries=0): i
               for i in todo}
    since, last = 0, time.monotonic()
    for future in as_completed(futures):
        i = futures.pop(future)
        try:
            numbers, text = future.result()
            row = {"index": i, **sweep.points[i], **numbers}
        except CancelledError:
            continue  # lost with the cluster, not the scenario's doing: left for a rerun
        except Exception as err:  # a failed task is a row; the sweep goes on
            row = _failure(sweep.points[i], i, f"task failed ({type(err).__name__}): {err}")
            text = None
        future.release()
        if text is not None:
            write_text_atomic(keep / f"{i:05d}.json", text)
        rows[i] = row
        journal.append(row)
        progress.update(1)
        since += 1
        if since >= CHECKPOINT_ROWS or time.monotonic() - last >= CHECKPOINT_S:
            checkpoint()
            since, last = 0, time.monotonic()


def run_sweep(path: str | Path, output: str | Path, workers: int | None = None,
              scheduler: str | None = None, csv: bool = False,
              keep_trajectories: str | Path | None = None, quiet: bool = True,
              plot: str | Path | None = None):
    """Solve every scenario of the sweep file ``path``; write and return the table.

    Parameters
    ----------
    path : str or Path
        The sweep file (TOML).
    output : str or Path
        The table to write: Parquet, or CSV if ``csv``. Its journal
        ``OUTPUT.journal.jsonl`` is written beside it; an earlier run of the same sweep to
        the same output is resumed.
    workers : int, optional
        Worker processes of the LocalCluster started for the sweep (default: one per core).
    scheduler : str, optional
        Address of an existing dask.distributed scheduler to use instead (``tcp://HOST:PORT``).
    keep_trajectories : str or Path, optional
        A directory to write each scenario's full result JSON to, as ``DIR/00012.json``.
    quiet : bool
        No progress bar (there is none anyway unless stderr is a terminal).
    plot : str or Path, optional
        Draw the summary figure (:func:`plot_sweep`) to this PNG.

    Returns
    -------
    pyarrow.Table
        One row per scenario, ordered by index (see the module docstring for its columns).

    Raises
    ------
    SweepError
        Bad input (nothing is written): the sweep, an output made by a different sweep, an
        unreachable scheduler.
    SweepInterrupted
        A ``KeyboardInterrupt`` during the run, after every finished row was written.
    """
    from tqdm import tqdm

    if workers is not None and scheduler is not None:
        raise SweepError("run_sweep", [("", "give workers or scheduler, not both")])
    sweep = load_sweep(path)
    output = Path(output)
    keep = Path(keep_trajectories) if keep_trajectories is not None else None
    for option, target in (("output", output), ("keep_trajectories", keep), ("plot", plot)):
        if target is not None and (parent := missing_directory(target)) is not None:
            raise SweepError(str(target), [("", f"{option}: directory {parent} does not exist")])
    rows = _previous_rows(sweep, output, csv)
    todo = [i for i in range(len(sweep)) if i not in rows]
    if todo:
        def checkpoint():
            _write_table(to_table(sweep, rows), output, csv)

        client, cluster = _connect(workers, scheduler)
        try:
            if keep is not None:
                keep.mkdir(exist_ok=True)
            journal = _Journal(journal_path(output), sweep, rows)
            progress = tqdm(total=len(sweep), initial=len(rows), unit="scenario",
                            desc="sweep", disable=quiet or not sys.stderr.isatty())
            try:
                _compute(sweep, todo, rows, journal, client, keep, progress, checkpoint)
            except KeyboardInterrupt:
                checkpoint()  # every finished row on disk before the slow shutdown
                raise SweepInterrupted(output, len(rows), len(sweep)) from None
            finally:
                progress.close()
                journal.close()
        finally:
            client.close()
            if cluster is not None:
                cluster.close()
    elif not journal_path(output).exists():
        _Journal(journal_path(output), sweep, rows).close()
    table = to_table(sweep, rows)
    _write_table(table, output, csv)
    if plot is not None:
        plot_sweep(sweep, table, plot)
    return table


# --------------------------------------------------------------------------- the figure

def _label(value) -> str:
    return value if isinstance(value, str) else json.dumps(value)


def _scale(values):
    """Plot positions of an axis's values: numbers as they are, others 0, 1, ... labelled."""
    if all(_kind(v) == "number" for v in values):
        return float, None
    labels = list(dict.fromkeys(_label(v) for v in values))
    return (lambda v: float(labels.index(_label(v)))), labels


def plot_sweep(sweep: Sweep, table, path: str | Path) -> None:
    """Draw cost against the first axis to a PNG.

    A line per value of the second axis for a grid, with a heatmap of cost over the first
    two axes beside it; one line for a zip; a scatter coloured by the second axis for random
    samples. Further grid axes are held at their first value; failed scenarios are left out
    (grey cells in the heatmap).
    """
    import matplotlib.pyplot as plt
    import numpy as np

    rows = table.to_pylist()
    a = sweep.axes[0]
    b = sweep.axes[1] if len(sweep.axes) > 1 else None
    held = {}
    if sweep.mode == "grid" and len(sweep.axes) > 2:
        held = {k: sweep.points[0][k] for k in sweep.axes[2:]}
        rows = [r for r in rows if all(r[k] == v for k, v in held.items())]
    costs = np.array([np.nan if r["cost"] is None else r["cost"] for r in rows])
    heatmap = sweep.mode == "grid" and b is not None
    fig, axs = plt.subplots(1, 2 if heatmap else 1, figsize=(12 if heatmap else 7, 4.8),
                            squeeze=False)
    ax = axs[0, 0]
    to_x, x_labels = _scale([p[a] for p in sweep.points])
    xs = np.array([to_x(r[a]) for r in rows])
    if sweep.mode == "random" and b is not None:
        to_c, c_labels = _scale([p[b] for p in sweep.points])
        dots = ax.scatter(xs, costs, c=[to_c(r[b]) for r in rows], s=14, cmap="viridis")
        bar = fig.colorbar(dots, ax=ax, label=b)
        if c_labels is not None:
            bar.set_ticks(range(len(c_labels)), labels=c_labels)
    elif sweep.mode == "random":
        ax.scatter(xs, costs, s=14)
    elif sweep.mode == "grid" and b is not None:
        for value in dict.fromkeys(_label(p[b]) for p in sweep.points):
            members = [k for k, r in enumerate(rows) if _label(r[b]) == value]
            order = sorted(members, key=lambda k: xs[k])
            ax.plot(xs[order], costs[order], marker="o", label=f"{b} = {value}")
        ax.legend(fontsize="small")
    else:
        order = np.argsort(xs, kind="stable")
        ax.plot(xs[order], costs[order], marker="o")
    if x_labels is not None:
        ax.set_xticks(range(len(x_labels)), labels=x_labels)
    ax.set_xlabel(a if b is None or sweep.mode != "zip" else f"{a} (with {b})")
    ax.set_ylabel("cost J")
    ax.grid(alpha=0.3)
    if heatmap:
        ax = axs[0, 1]
        a_values = list(dict.fromkeys(_label(p[a]) for p in sweep.points))
        b_values = list(dict.fromkeys(_label(p[b]) for p in sweep.points))
        grid = np.full((len(b_values), len(a_values)), np.nan)
        for r, c in zip(rows, costs, strict=True):
            grid[b_values.index(_label(r[b])), a_values.index(_label(r[a]))] = c
        image = ax.imshow(np.ma.masked_invalid(grid), origin="lower", aspect="auto",
                          cmap=plt.colormaps["viridis"].with_extremes(bad="0.85"))
        fig.colorbar(image, ax=ax, label="cost J")
        if grid.size <= 150:
            for (j, k), c in np.ndenumerate(grid):
                ax.text(k, j, "failed" if np.isnan(c) else f"{c:.5g}", ha="center",
                        va="center", fontsize="small", color="k" if np.isnan(c) else "w")
        ax.set_xticks(range(len(a_values)), labels=a_values)
        ax.set_yticks(range(len(b_values)), labels=b_values)
        ax.set_xlabel(a)
        ax.set_ylabel(b)
    title = f"{sweep.path.name}: cost over {len(rows)} scenarios"
    if held:
        title += " with " + ", ".join(f"{k} = {_label(v)}" for k, v in held.items())
    failed = int(np.isnan(costs).sum())
    if failed:
        title += f" ({failed} failed, not drawn)"
    fig.suptitle(title)
    fig.tight_layout()
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=110, format="png")
    plt.close(fig)
