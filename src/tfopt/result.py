"""The one result type: what a solve found, how, and the flown trajectory."""

from __future__ import annotations

import json
import math
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np

from tfopt.io import write_text_atomic

TRAJECTORY_KEYS = ("t", "x", "y", "z", "heading_deg", "hamiltonian", "running_cost")


# Result.status: what kind of answer the flight is
STATUS_EXTREMAL, STATUS_DIRECT, STATUS_FAILED = 0, 1, 2
STATUS_MESSAGES = {
    STATUS_EXTREMAL: "every plan is an extremal of the paper's system meeting the target",
    STATUS_DIRECT: "a plan is a direct path meeting the target, not an extremal (the "
                   "fallback's transcription or a bank-limited track)",
    STATUS_FAILED: "no flyable path meeting the target was found",
}


class ResultFormatError(ValueError):
    """A file that is not a tfopt result; the message says which part is wrong."""


@dataclass
class Outcome:
    """What one plan, or the whole flight, achieved: shared by :class:`Plan` and
    :class:`Result`."""

    success: bool
    message: str
    cost: float
    final_time: float
    miss_distance: float
    initial_hamiltonian: float
    initial_heading_deg: float
    trajectory: dict[str, np.ndarray]


@dataclass
class Plan(Outcome):
    """One plan made in flight (the first at t = 0, one more at each pop-up)."""

    time_made: float
    known_threats: list[int]

    def to_dict(self) -> dict:
        d = asdict(self)
        d["trajectory"] = {k: _floats(v) for k, v in self.trajectory.items()}
        return d


@dataclass
class Result(Outcome):
    """Outcome of :func:`tfopt.solve`, ``OptimizeResult``-like.

    ``trajectory`` is the path actually flown (the integrated extremal, or with pop-up
    threats the concatenation of the plans at the times they were made; a pop-up shows as
    two samples at the same time and place with different headings). ``cost`` is J of
    that path, ``final_time`` its arrival time and ``miss_distance`` the distance to the
    target there. ``success`` is false when some plan found no extremal meeting the target;
    ``message`` says why.
    """

    plans: list[Plan]
    solver: dict
    scenario: dict = field(repr=False)
    flight: dict = field(default_factory=dict)  # what the track asks: tfopt.flight.summary
    status: int = STATUS_EXTREMAL  # see STATUS_MESSAGES

    def __post_init__(self):
        if not self.success:
            self.status = STATUS_FAILED

    def to_dict(self) -> dict:
        return {
            "success": self.success,
            "status": self.status,
            "message": self.message,
            "cost": json_float(self.cost),
            "final_time": json_float(self.final_time),
            "miss_distance": json_float(self.miss_distance),
            "initial": {"hamiltonian": json_float(self.initial_hamiltonian),
                        "heading_deg": json_float(self.initial_heading_deg)},
            "trajectory": {k: _floats(v) for k, v in self.trajectory.items()},
            "plans": [json_safe(p.to_dict()) for p in self.plans],
            "solver": json_safe(self.solver),
            "scenario": self.scenario,
            "flight": json_safe(self.flight),
        }

    def to_json(self, path: str | Path | None = None) -> str:
        """The result as JSON (NaN written as null); written atomically to ``path`` if given."""
        text = json.dumps(self.to_dict(), indent=1, allow_nan=False)
        if path is not None:
            write_text_atomic(path, text + "\n")
        return text

    @classmethod
    def from_json(cls, path: str | Path) -> Result:
        """A result written by :meth:`to_json`; raises :class:`ResultFormatError` (a
        ValueError) saying which part is missing or malformed (OSError if unreadable)."""
        text = Path(path).read_text(encoding="utf-8")
        try:
            d = json.loads(text)
        except ValueError as err:
            raise ResultFormatError(f"not JSON: {err}") from None
        try:
            return cls._from_dict(d)
        except (KeyError, TypeError, AttributeError, ValueError, IndexError) as err:
            what = f"missing key {err}" if isinstance(err, KeyError) else str(err)
            raise ResultFormatError(what) from None

    @classmethod
    def _from_dict(cls, d: dict) -> Result:
        plans = [Plan(**{**p, "trajectory": _arrays(p["trajectory"])}) for p in d["plans"]]
        for key in ("success", "message", "solver", "scenario", "flight"):
            want = {"success": bool, "message": str}.get(key, dict)
            if key in d and not isinstance(d[key], want):
                raise TypeError(f"{key}: not a {want.__name__}")
        trajectory = _arrays(d["trajectory"])
        if len({len(v) for v in trajectory.values()}) > 1:
            raise ValueError("trajectory: columns of different lengths")
        if not isinstance(d["scenario"].get("vehicle"), dict):
            raise TypeError("scenario.vehicle: not a table")
        return cls(success=d["success"], message=d["message"], cost=_nan(d["cost"]),
                   final_time=_nan(d["final_time"]), miss_distance=_nan(d["miss_distance"]),
                   initial_hamiltonian=_nan(d["initial"]["hamiltonian"]),
                   initial_heading_deg=_nan(d["initial"]["heading_deg"]),
                   trajectory=trajectory, plans=plans, solver=d["solver"],
                   scenario=d["scenario"], flight=d.get("flight", {}),
                   status=int(d.get("status", STATUS_EXTREMAL)))

    def plot(self, path=None, **kwargs):
        """Draw the result (see :func:`tfopt.outputs.plotting.plot_result`)."""
        from tfopt.outputs.plotting import plot_result

        return plot_result(self, path, **kwargs)

    def __str__(self) -> str:
        status = "success" if self.success else "FAILED"
        return (f"{status}: {self.message}\n  cost J = {self.cost:.6g}, final time = "
                f"{self.final_time:.6g} s, miss = {self.miss_distance:.3g}, initial heading = "
                f"{self.initial_heading_deg:.4f} deg, H0 = {self.initial_hamiltonian:.6g}")


def json_safe(obj):
    """JSON-safe copy: non-finite floats become null, numpy scalars plain numbers."""
    if isinstance(obj, dict):
        return {k: json_safe(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [json_safe(v) for v in obj]
    if isinstance(obj, float | np.floating):
        return json_float(obj)
    if isinstance(obj, np.integer | np.bool_):
        return obj.item()
    return obj


def json_float(v) -> float | None:
    """A float for JSON: None and non-finite values become None (null)."""
    if v is None:
        return None
    v = float(v)
    return v if math.isfinite(v) else None


def _nan(v):
    return math.nan if v is None else float(v)


def _floats(a):
    return [json_float(v) for v in np.asarray(a, dtype=float)]


def _arrays(d):
    out = {}
    for k, vals in d.items():
        if not isinstance(vals, list):
            raise TypeError(f"trajectory.{k}: not a list of numbers")
        a = np.array([math.nan if v is None else v for v in vals], dtype=float)
        if a.ndim != 1:
            raise ValueError(f"trajectory.{k}: not a list of numbers")
        out[k] = a
    return out
