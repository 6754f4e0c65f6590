"""Planning in flight: plan a stretch, fly it until a pop-up threat appears, re-plan from there.

:func:`solve` is the one-shot entry point (``tfopt.solve``). Each plan is one
:class:`~tfopt.problem.ShootingProblem` (from where the vehicle is, with the threats known
then) solved by a method of :mod:`tfopt.solvers`; the re-plan loop (:func:`fly`) flies each
plan up to the next pop-up threat, and :func:`assemble` joins the stretches flown into one
:class:`~tfopt.result.Result`. Recorded paths are rows ``[t, x, y, H, psi, J]``
(:data:`tfopt.core.layout.ROW`).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np

from tfopt.core.fields import FieldArrays, heights
from tfopt.core.layout import NROW, ROW, STATUS_MESSAGES
from tfopt.core.shooting import arrival
from tfopt.flight.summary import flyability
from tfopt.methods import get_method  # imports only the method used
from tfopt.problem import ShootingProblem
from tfopt.result import STATUS_DIRECT, STATUS_EXTREMAL, TRAJECTORY_KEYS, Plan, Result
from tfopt.scenario import model


def solve(scenario, method: str = "auto", seed: int = 0) -> Result:
    """Optimal trajectory of ``scenario`` (a :class:`~tfopt.scenario.Scenario`).

    Parameters
    ----------
    scenario : Scenario
        A validated scenario (see :func:`tfopt.load_scenario`).
    method : str
        ``"auto"`` (global scan + Newton, the default) or ``"paper"`` (the paper's genetic
        algorithm + conjugate gradients).
    seed : int
        Seeds the one random generator every stochastic step draws from.

    Pop-up threats (``appears_at > 0``) are unknown until they appear: the vehicle flies its
    current plan and re-plans from where it is at each appearance time.

    With ``"auto"``, a plan is checked against the cheapest of a set of flyable two-leg
    paths (:attr:`ShootingProblem.cost_bound`). If that path is cheaper than every extremal
    found (the optimum's extremal was missed, or is too sensitive to its initial conditions
    to shoot), the plan is a direct transcription started from it, flown through the
    equations of motion; its message says so. ``"paper"`` is the paper's method as it was,
    without this fallback.
    """
    solver = get_method(method)
    rng = np.random.default_rng(seed)
    start_clock = time.perf_counter()
    flight = fly(scenario, solver, rng)
    wall_time_s = time.perf_counter() - start_clock
    return assemble(scenario, flight, method=method, seed=seed, wall_time_s=wall_time_s)


@dataclass
class Flight:
    """What the re-plan loop made: every plan, the stretch of each that was flown, and the
    solver's bookkeeping."""

    plans: list[Plan] = field(default_factory=list)
    flown: list[np.ndarray] = field(default_factory=list)  # rows, one array per stretch
    infos: list[dict] = field(default_factory=list)  # each method's own statistics
    banks: list[dict] = field(default_factory=list)  # the bank limit's report, per plan
    directs: list[bool] = field(default_factory=list)  # whether a plan is a direct path
    evaluations: int = 0
    fields: FieldArrays | None = None  # the last plan's fields (every threat known by then)


def fly(scenario, method, rng) -> Flight:
    """Plan from the start, fly the plan until the next pop-up threat appears, re-plan from
    where the vehicle is then with the threats known by then; until a plan reaches the
    target or fails."""
    popups = sorted({th.appears_at for th in scenario.threats if th.appears_at > 0.0})
    t0, position = 0.0, (scenario.start.x, scenario.start.y)
    heading_deg = scenario.start.heading_deg  # the aircraft's, when known
    flight = Flight()
    while True:
        problem, outcome, rows, direct = plan_stretch(scenario, method, rng, t0, position)
        if rows is not None and scenario.vehicle.max_bank_deg is not None:
            limited, bank_info = bank_limit(scenario, problem, outcome, rows, heading_deg)
            flight.banks.append(bank_info)
            direct = direct or limited is not rows
            rows = limited
        flight.evaluations += problem.evaluations
        flight.infos.append(outcome.info)
        flight.directs.append(bool(direct))
        flight.fields = problem.fields
        flight.plans.append(plan_record(scenario, problem, outcome, rows, direct, t0))
        if rows is None:
            break
        next_popups = [tp for tp in popups if t0 < tp < rows[-1, ROW.t]]
        if not next_popups or not outcome.success:
            flight.flown.append(rows)
            break
        tp = next_popups[0]
        # a recorded extremal is cut, not shot again from (H0, psi0): too sensitive to them
        part = fly_until(problem, outcome.best, rows, direct or outcome.trajectory is not None,
                         tp)
        flight.flown.append(part)
        t0, position = tp, (part[-1, ROW.x], part[-1, ROW.y])
        heading_deg = math.degrees(part[-1, ROW.psi])  # the bank limit starts from it
    return flight


def plan_stretch(scenario, method, rng, t0, position):
    """Solve one planning problem; returns the problem, the outcome, the recorded path and
    whether that path is a direct transcription's (the ``auto`` method's fallback,
    :func:`tfopt.solvers.fallback.fall_back`)."""
    problem = ShootingProblem.from_scenario(scenario, t0=t0, position=position)
    outcome = method(problem, rng=rng, options=scenario.solver)
    if outcome.trajectory is not None:  # a path the method recorded (multiple shooting,
        return problem, outcome, outcome.trajectory, outcome.direct  # or its fallback's)
    rows = None
    if outcome.best is not None:
        status, rows = problem.trajectory(outcome.best.h0, outcome.best.psi0,
                                          outcome.best.branch)
        if status != 0:
            outcome.success = False
            outcome.message += f"; the recorded extremal {STATUS_MESSAGES[status]}"
            rows = None
    return problem, outcome, rows, False


def bank_limit(scenario, problem, outcome, rows, heading_deg):
    """The plan's track re-solved under the bank limit (:mod:`tfopt.flight.bank`), from the
    aircraft's heading when known; returns ``(rows, report)`` (rows with H NaN: not an
    extremal), or the plan's own rows when the limit is not needed."""
    from types import SimpleNamespace

    from tfopt.flight.kinematics import bank_deg, heading_rate

    limit = scenario.vehicle.max_bank_deg
    traj = trajectory_dict(scenario, problem.fields, rows)
    needed = float(np.abs(bank_deg(problem.V, heading_rate(traj["t"], traj["heading_deg"]),
                                   scenario.units)).max())
    if needed <= limit and heading_deg is None:
        return rows, {"limit_deg": limit, "active": False, "needed_deg": needed,
                      "cost_increase": 0.0}
    from tfopt.flight.bank import bank_limited  # CasADi: only when the limit binds

    plan = SimpleNamespace(trajectory=traj, cost=float(rows[-1, ROW.J]))
    b = bank_limited(scenario, plan, limit, initial_heading_deg=heading_deg)
    info = {"limit_deg": limit, "active": bool(b.active), "needed_deg": needed,
            "cost_increase": float(b.limit_cost), "initial_heading_deg": heading_deg,
            "nodes": b.nodes, "wall_time_s": b.wall_time_s, "message": b.message}
    if not b.success:
        outcome.success = False
        outcome.message += f"; the bank-limited track failed: {b.message}"
        return None, info
    tr = b.trajectory
    outcome.message += (f"; flown under the {limit:g} deg bank limit (direct transcription, not "
                        f"an extremal): J {b.cost:.6g}, {b.limit_cost:+.3g} for the limit")
    banked = np.empty((len(tr["t"]), NROW))
    banked[:, ROW.t], banked[:, ROW.x], banked[:, ROW.y] = tr["t"], tr["x"], tr["y"]
    banked[:, ROW.H] = np.nan
    banked[:, ROW.psi] = np.radians(tr["heading_deg"])
    banked[:, ROW.J] = tr["running_cost"]
    return banked, info


def fly_until(problem, best, rows, direct, t_end):
    """The plan's path flown from its start up to ``t_end`` (before its arrival): a recorded
    path (``direct``) cut there, else the extremal of ``best`` integrated up to it."""
    if direct:
        keep = rows[rows[:, ROW.t] < t_end]
        at = np.array([np.interp(t_end, rows[:, ROW.t], rows[:, c]) for c in range(NROW)])
        at[ROW.psi] = np.interp(t_end, rows[:, ROW.t], np.unwrap(rows[:, ROW.psi]))
        return np.vstack([keep, at])
    _, rows = problem.trajectory(best.h0, best.psi0, best.branch, t_max=t_end)
    return rows


def plan_record(scenario, problem, outcome, rows, direct, t0) -> Plan:
    """The :class:`~tfopt.result.Plan` made at ``t0`` (its rows None: it failed)."""
    known = [i for i, th in enumerate(scenario.threats) if th.appears_at <= t0]
    if rows is None:
        return Plan(success=False, message=outcome.message, cost=math.nan,
                    final_time=math.nan, miss_distance=math.nan,
                    initial_hamiltonian=math.nan, initial_heading_deg=math.nan,
                    trajectory={}, time_made=t0, known_threats=known)
    end = rows[-1]
    if direct:  # not an extremal: it ends where the transcription put the target
        miss = math.hypot(*(end[ROW.x:ROW.y + 1] - problem.target_position(end[ROW.t])))
    else:  # the recorded extremal ends at its arrival: the miss is read there
        miss = arrival(end[ROW.t], end[ROW.x:], problem.V, problem.K, problem.eom,
                       problem.fields, problem.target)[0]
    return Plan(success=outcome.success, message=outcome.message, cost=float(end[ROW.J]),
                final_time=float(end[ROW.t]), miss_distance=abs(miss),
                initial_hamiltonian=float(rows[0, ROW.H]),
                initial_heading_deg=math.degrees(math.remainder(rows[0, ROW.psi],
                                                                2 * math.pi)),
                trajectory=trajectory_dict(scenario, problem.fields, rows),
                time_made=t0, known_threats=known)


def trajectory_dict(scenario, fields, rows) -> dict[str, np.ndarray]:
    """Result arrays from recorded rows: time, position, terrain height, headings (grid and,
    over a georeferenced DEM, true), H and the running cost."""
    x = np.ascontiguousarray(rows[:, ROW.x])
    y = np.ascontiguousarray(rows[:, ROW.y])
    out = {"t": rows[:, ROW.t], "x": rows[:, ROW.x], "y": rows[:, ROW.y],
           "z": heights(x, y, fields), "heading_deg": np.degrees(rows[:, ROW.psi]),
           "hamiltonian": rows[:, ROW.H], "running_cost": rows[:, ROW.J]}
    grid = model.dem_grid(scenario)
    if grid is not None and grid.georeferenced:
        out["lat"], out["lon"] = grid.latlon(rows[:, ROW.x], rows[:, ROW.y])
        # heading_deg is from the frame's (grid) north; this one from true north
        true = out["heading_deg"] + grid.convergence_deg(rows[:, ROW.x], rows[:, ROW.y])
        out["heading_true_deg"] = np.mod(true + 180.0, 360.0) - 180.0
    return out


def assemble(scenario, flight: Flight, *, method: str, seed: int,
             wall_time_s: float) -> Result:
    """The :class:`~tfopt.result.Result` of a flight: the stretches flown joined into one
    path (the running cost accumulated along it), its flyability, every plan."""
    plans = flight.plans
    success = all(p.success for p in plans)
    solver_info = {"method": method, "seed": seed, "evaluations": flight.evaluations,
                   "wall_time_s": wall_time_s, "plans": flight.infos}
    grid = model.dem_grid(scenario)
    if grid is not None:  # what the heights (z, altitude) are measured from, and in what
        solver_info["terrain"] = {"vertical_datum": grid.vertical_datum,
                                  "height_unit": grid.height_unit,
                                  "reprojected": grid.reprojected}
    common = {"message": _message(plans, success), "plans": plans, "solver": solver_info,
              "scenario": scenario.model_dump(mode="json")}
    if not flight.flown:
        return Result(success=False, cost=math.nan, final_time=math.nan,
                      miss_distance=math.nan, initial_hamiltonian=math.nan,
                      initial_heading_deg=math.nan,
                      trajectory={k: np.zeros(0) for k in TRAJECTORY_KEYS}, **common)
    rows, plan_index = _joined(flight.flown)
    if len(plans) == 1:  # one plan flown whole: its arrays are the path's (copies)
        traj = {k: np.array(v) for k, v in plans[0].trajectory.items()}
    else:
        traj = trajectory_dict(scenario, flight.fields, rows)  # the terrain is fixed
    traj["plan"] = plan_index
    columns, summary = flyability(scenario, traj)
    traj.update(columns)
    if flight.banks:
        summary["bank_limit"] = flight.banks
    return Result(success=success, cost=float(rows[-1, ROW.J]),
                  final_time=float(rows[-1, ROW.t]), miss_distance=plans[-1].miss_distance,
                  initial_hamiltonian=plans[0].initial_hamiltonian,
                  initial_heading_deg=plans[0].initial_heading_deg, trajectory=traj,
                  flight=summary, status=STATUS_DIRECT if any(flight.directs)
                  else STATUS_EXTREMAL, **common)


def _joined(flown):
    """The stretches' rows as one path, the running cost continued from stretch to stretch
    (it restarts in each plan), and which stretch each row comes from."""
    offset = 0.0
    pieces, index = [], []
    for k, rows in enumerate(flown):
        rows = rows.copy()
        rows[:, ROW.J] += offset
        offset = rows[-1, ROW.J]
        pieces.append(rows)
        index.append(np.full(len(rows), float(k)))
    return np.vstack(pieces), np.concatenate(index)


def _message(plans, success) -> str:
    """One plan's message, or what the plans made in flight came to."""
    if len(plans) == 1:
        return plans[0].message
    return (f"{len(plans)} plans (re-planned at t = "
            + ", ".join(f"{p.time_made:g}" for p in plans[1:]) + " s): "
            + ("all met the target" if success else
               "; ".join(f"plan at t = {p.time_made:g} s: {p.message}"
                         for p in plans if not p.success)))
