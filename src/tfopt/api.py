"""The one-shot entry point: :func:`solve` a scenario, re-planning at every pop-up threat."""

from __future__ import annotations

import math
import time

import numpy as np

from tfopt.core.fields import heights
from tfopt.core.layout import STATUS_MESSAGES
from tfopt.core.shooting import arrival
from tfopt.flight.summary import flyability
from tfopt.methods import get_method  # imports only the method used
from tfopt.problem import ShootingProblem
from tfopt.result import STATUS_DIRECT, STATUS_EXTREMAL, TRAJECTORY_KEYS, Plan, Result
from tfopt.scenario import model
from tfopt.solvers.fallback import fall_back


def _trajectory_dict(scenario, fields, rows):
    """Result arrays from recorded rows ``[t, x, y, H, psi, J]``."""
    z = heights(np.ascontiguousarray(rows[:, 1]), np.ascontiguousarray(rows[:, 2]), fields)
    out = {"t": rows[:, 0], "x": rows[:, 1], "y": rows[:, 2], "z": z,
           "heading_deg": np.degrees(rows[:, 4]), "hamiltonian": rows[:, 3],
           "running_cost": rows[:, 5]}
    grid = model.dem_grid(scenario)
    if grid is not None and grid.georeferenced:
        out["lat"], out["lon"] = grid.latlon(rows[:, 1], rows[:, 2])
        # heading_deg is from the frame's (grid) north; this one from true north
        true = out["heading_deg"] + grid.convergence_deg(rows[:, 1], rows[:, 2])
        out["heading_true_deg"] = np.mod(true + 180.0, 360.0) - 180.0
    return out


def _plan(scenario, method, rng, t0, position, fallback):
    """Solve one planning problem; returns the problem, the outcome, the recorded path and
    whether that path is a direct transcription's (:func:`tfopt.solvers.fallback.fall_back`,
    tried when ``fallback``)."""
    problem = ShootingProblem.from_scenario(scenario, t0=t0, position=position)
    outcome = method(problem, rng=rng, options=scenario.solver)
    rows = None
    if outcome.trajectory is not None:  # an extremal the method recorded (multiple shooting)
        return problem, outcome, outcome.trajectory, False
    if outcome.best is not None:
        status, rows = problem.trajectory(outcome.best.h0, outcome.best.psi0,
                                          outcome.best.branch)
        if status != 0:
            outcome.success = False
            outcome.message += f"; the recorded extremal {STATUS_MESSAGES[status]}"
            rows = None
    if fallback:
        rows, direct = fall_back(problem, outcome, rows)
        return problem, outcome, rows, direct
    return problem, outcome, rows, False


def _bank_limit(scenario, problem, outcome, rows, heading_deg):
    """The plan's track re-solved under the bank limit (:mod:`tfopt.flight.bank`), from the
    aircraft's heading when known; returns ``(rows, banked)`` (rows ``[t, x, y, H, psi, J]``
    with H NaN: not an extremal), or the plan's own rows when the limit is not needed."""
    from types import SimpleNamespace

    from tfopt.flight.kinematics import bank_deg, heading_rate

    limit = scenario.vehicle.max_bank_deg
    traj = _trajectory_dict(scenario, problem.fields, rows)
    needed = float(np.abs(bank_deg(problem.V, heading_rate(traj["t"], traj["heading_deg"]),
                                   scenario.units)).max())
    if needed <= limit and heading_deg is None:
        return rows, {"limit_deg": limit, "active": False, "needed_deg": needed,
                      "cost_increase": 0.0}
    plan = SimpleNamespace(trajectory=traj, cost=float(rows[-1, 5]))
    from tfopt.flight.bank import bank_limited  # CasADi: only when the limit is needed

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
    banked = np.column_stack([tr["t"], tr["x"], tr["y"], np.full(len(tr["t"]), np.nan),
                              np.radians(tr["heading_deg"]), tr["running_cost"]])
    return banked, info


def _fly_until(problem, best, rows, direct, t_end):
    """The plan's path flown from its start up to ``t_end`` (before its arrival)."""
    if direct:  # the recorded path, cut at t_end
        keep = rows[rows[:, 0] < t_end]
        at = np.array([np.interp(t_end, rows[:, 0], rows[:, c]) for c in range(6)])
        at[4] = np.interp(t_end, rows[:, 0], np.unwrap(rows[:, 4]))
        return np.vstack([keep, at])
    _, rows = problem.trajectory(best.h0, best.psi0, best.branch, t_max=t_end)
    return rows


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
    evaluations = 0
    popups = sorted({th.appears_at for th in scenario.threats if th.appears_at > 0.0})
    t0, position = 0.0, (scenario.start.x, scenario.start.y)
    heading = scenario.start.heading_deg  # the aircraft's, when known
    plans, flown, infos, banks, directs = [], [], [], [], []
    while True:
        problem, outcome, rows, direct = _plan(scenario, solver, rng, t0, position,
                                               fallback=method == "auto")
        if rows is not None and scenario.vehicle.max_bank_deg is not None:
            limited, bank_info = _bank_limit(scenario, problem, outcome, rows, heading)
            banks.append(bank_info)
            direct = direct or limited is not rows
            rows = limited
        evaluations += problem.evaluations
        infos.append(outcome.info)
        directs.append(bool(direct))
        known = [i for i, th in enumerate(scenario.threats) if th.appears_at <= t0]
        best = outcome.best
        if rows is None:
            plans.append(Plan(success=False, message=outcome.message, cost=math.nan,
                              final_time=math.nan, miss_distance=math.nan,
                              initial_hamiltonian=math.nan, initial_heading_deg=math.nan,
                              trajectory={}, time_made=t0, known_threats=known))
            break
        traj = _trajectory_dict(scenario, problem.fields, rows)
        # the recorded extremal ends at its arrival: the miss is read there
        miss = arrival(rows[-1, 0], rows[-1, 1:], problem.V, problem.K, problem.eom,
                       problem.fields, problem.target)[0]
        if direct:  # not an extremal: it ends where the transcription put the target
            miss = math.hypot(*(rows[-1, 1:3] - problem.target_position(rows[-1, 0])))
        plans.append(Plan(success=outcome.success, message=outcome.message,
                          cost=float(rows[-1, 5]), final_time=float(rows[-1, 0]),
                          miss_distance=abs(miss), initial_hamiltonian=float(rows[0, 3]),
                          initial_heading_deg=math.degrees(math.remainder(rows[0, 4], 2 * math.pi)),
                          trajectory=traj,
                          time_made=t0, known_threats=known))
        next_popups = [tp for tp in popups if t0 < tp < rows[-1, 0]]
        if not next_popups or not outcome.success:
            flown.append(rows)
            break
        tp = next_popups[0]
        # a recorded extremal is cut, not shot again from (H0, psi0): too sensitive to them
        part = _fly_until(problem, best, rows, direct or outcome.trajectory is not None, tp)
        flown.append(part)
        t0, position = tp, (part[-1, 1], part[-1, 2])
        heading = math.degrees(part[-1, 4])  # known at a re-plan: the bank limit starts from it

    wall = time.perf_counter() - start_clock
    success = all(p.success for p in plans)
    if len(plans) == 1:
        message = plans[0].message
    else:
        message = (f"{len(plans)} plans (re-planned at t = "
                   + ", ".join(f"{p.time_made:g}" for p in plans[1:]) + " s): "
                   + ("all met the target" if success else
                      "; ".join(f"plan at t = {p.time_made:g} s: {p.message}"
                                for p in plans if not p.success)))
    solver_info = {"method": method, "seed": seed, "evaluations": evaluations,
                   "wall_time_s": wall, "plans": infos}
    grid = model.dem_grid(scenario)
    if grid is not None:  # what the heights (z, altitude) are measured from, and in what
        solver_info["terrain"] = {"vertical_datum": grid.vertical_datum,
                                  "height_unit": grid.height_unit,
                                  "reprojected": grid.reprojected}
    if not flown:
        return Result(False, message, math.nan, math.nan, math.nan, math.nan, math.nan,
                      {k: np.zeros(0) for k in TRAJECTORY_KEYS},
                      plans, solver_info, scenario.model_dump(mode="json"))
    # the running cost restarts in each plan: accumulate it along the flown path
    offset = 0.0
    pieces = []
    for k, rows in enumerate(flown):
        rows = rows.copy()
        rows[:, 5] += offset
        offset = rows[-1, 5]
        pieces.append(np.column_stack([rows, np.full(len(rows), k)]))
    all_rows = np.vstack(pieces)
    traj = _trajectory_dict(scenario, problem.fields, all_rows[:, :6])  # the terrain is fixed
    traj["plan"] = all_rows[:, 6]
    columns, flight = flyability(scenario, traj)
    traj.update(columns)
    if banks:
        flight["bank_limit"] = banks
    return Result(success=success, message=message, cost=float(all_rows[-1, 5]),
                  final_time=float(all_rows[-1, 0]), miss_distance=plans[-1].miss_distance,
                  initial_hamiltonian=plans[0].initial_hamiltonian,
                  initial_heading_deg=plans[0].initial_heading_deg, trajectory=traj,
                  plans=plans, solver=solver_info, scenario=scenario.model_dump(mode="json"),
                  flight=flight, status=STATUS_DIRECT if any(directs) else STATUS_EXTREMAL)
