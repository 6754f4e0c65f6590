"""The one-shot entry point: :func:`solve` a scenario, re-planning at every pop-up threat."""

from __future__ import annotations

import math
import time

import numpy as np

from tfopt import model
from tfopt.integrate import STATUS_MESSAGES, arrival, fly_headings
from tfopt.optimality import terminal_hamiltonian
from tfopt.physics.fields import heights, penalties
from tfopt.problem import ShootingProblem
from tfopt.result import TRAJECTORY_KEYS, Plan, Result
from tfopt.solvers import get_method
from tfopt.solvers.auto import BOUND_SLACK

# the fallback's direct transcription: meshes (each warm-started from the last), and the
# largest miss of its flown path, relative to the start-target distance, counted a success
DIRECT_NODES = (40,)
DIRECT_MISS = 1e-3
DIRECT_CORRECTIONS = 8  # Newton steps of the heading correction that makes it hit the target


def _trajectory_dict(scenario, fields, rows):
    """Result arrays from recorded rows ``[t, x, y, H, psi, J]``."""
    z = heights(np.ascontiguousarray(rows[:, 1]), np.ascontiguousarray(rows[:, 2]), fields)
    out = {"t": rows[:, 0], "x": rows[:, 1], "y": rows[:, 2], "z": z,
           "heading_deg": np.degrees(rows[:, 4]), "hamiltonian": rows[:, 3],
           "running_cost": rows[:, 5]}
    grid = model.dem_grid(scenario)
    if grid is not None and grid.georeferenced:
        out["lat"], out["lon"] = grid.latlon(rows[:, 1], rows[:, 2])
    return out


def _plan(scenario, method, rng, t0, position, fallback):
    """Solve one planning problem; returns the problem, the outcome, the recorded path and
    whether that path is the direct transcription's (see :func:`_direct_plan`, tried when
    ``fallback``)."""
    problem = ShootingProblem.from_scenario(scenario, t0=t0, position=position)
    outcome = method(problem, rng=rng, options=scenario.solver)
    rows = None
    if outcome.best is not None:
        status, rows = problem.trajectory(outcome.best.h0, outcome.best.psi0,
                                          outcome.best.branch)
        if status != 0:
            outcome.success = False
            outcome.message += f"; the recorded extremal {STATUS_MESSAGES[status]}"
            rows = None
    cost = rows[-1, 5] if rows is not None else math.inf
    if (not fallback or problem.bound_path is None
            or cost <= problem.cost_bound * (1.0 + BOUND_SLACK)):
        return problem, outcome, rows, False
    direct, d = _direct_plan(problem)
    if direct is None or direct[-1, 5] >= cost:
        return problem, outcome, rows, False
    miss = math.hypot(*(direct[-1, 1:3] - problem.target_position(direct[-1, 0])))
    outcome.success = miss <= DIRECT_MISS * problem.distance
    found = (f"the cheapest extremal the scan found costs {cost:.6g}" if math.isfinite(cost)
             else "the scan found no extremal meeting the target")
    outcome.message = (f"direct transcription ({d.t.size} knots) started from a two-leg path "
                       f"costing {problem.cost_bound:.6g}, flown: J {direct[-1, 5]:.6g}, "
                       f"miss {miss:.3g}; {found} (a local optimum of the direct method, "
                       "not an extremal of the global scan)")
    outcome.info["direct_fallback"] = {"cost": d.cost, "knots": int(d.t.size),
                                       "max_defect": d.max_defect, "wall_time_s": d.wall_time}
    return problem, outcome, direct, True


def _direct_plan(problem):
    """The fallback when a flyable two-leg path is cheaper than every extremal found (the
    optimum's extremal was missed, or is too sensitive to its initial conditions to shoot):
    a direct transcription started from that path, its headings flown through the equations
    of motion. Returns ``(rows [t, x, y, H, psi, J], DirectResult)``, rows None if the
    transcription failed. H is what the Hamiltonian would be on the path (transversality at
    the arrival, H' = K g_t before it).
    """
    from tfopt.verify.direct import direct_refine  # scipy.optimize: only when needed

    d = direct_refine(problem, problem.bound_path, nodes=DIRECT_NODES)[-1]
    if not d.success or d.max_defect > 1e-6 * problem.distance:
        return None, d
    tk = np.concatenate([d.t, 0.5 * (d.t[:-1] + d.t[1:])])
    psik = np.concatenate([d.psi, d.psi_mid])
    order = np.argsort(tk)
    tk, psik = tk[order], np.unwrap(psik[order])
    out = np.empty((int(math.ceil(d.duration / problem.dt)) + 2, 5))

    def fly(correction):
        """The schedule plus the heading correction a + b s (s from 0 to 1), flown; the
        miss vector at the transcription's arrival time."""
        s = (tk - tk[0]) / (tk[-1] - tk[0])
        n = fly_headings(tk, psik + correction[0] + correction[1] * s, problem.x0,
                         problem.y0, d.final_time, problem.dt, problem.V, problem.K,
                         problem.eom, problem.fields, out)
        return n, out[n - 1, 1:3] - problem.target_position(d.final_time)

    # the collocation's headings, flown, drift a little off the target: a linear heading
    # correction (two unknowns, Newton on the two components of the miss) brings them back
    corr = np.zeros(2)
    n, miss = fly(corr)
    for _ in range(DIRECT_CORRECTIONS):
        if math.hypot(*miss) <= 1e-9 * problem.distance:
            break
        jac = np.empty((2, 2))
        for k in range(2):
            e = np.zeros(2)
            e[k] = 1e-7
            jac[:, k] = (fly(corr + e)[1] - miss) / 1e-7
        try:
            corr = corr - np.linalg.solve(jac, miss)
        except np.linalg.LinAlgError:
            break
        n, miss = fly(corr)
    out = out[:n].copy()
    tf, xf, yf, psif = out[-1, 0], out[-1, 1], out[-1, 2], out[-1, 3]
    h_end = terminal_hamiltonian(xf, yf, tf, psif, problem.target[2], problem.target[3],
                                 problem.V, problem.K, problem.eom, problem.fields)
    gt = problem.K * penalties(np.ascontiguousarray(out[:, 1]), np.ascontiguousarray(out[:, 2]),
                               np.ascontiguousarray(out[:, 0]), problem.fields, 3)
    # H(t) = H(tf) - int_t^tf K g_t dt (trapezoid rule)
    steps = 0.5 * (gt[1:] + gt[:-1]) * np.diff(out[:, 0])
    tail = np.concatenate([np.cumsum(steps[::-1])[::-1], [0.0]])
    rows = np.column_stack([out[:, 0], out[:, 1], out[:, 2], h_end - tail, out[:, 3],
                            out[:, 4]])
    return rows, d


def _fly_until(problem, best, rows, direct, t_end):
    """The plan's path flown from its start up to ``t_end`` (before its arrival)."""
    if direct:  # the recorded path, cut at t_end
        keep = rows[rows[:, 0] < t_end]
        at = np.array([np.interp(t_end, rows[:, 0], rows[:, c]) for c in range(6)])
        at[4] = np.interp(t_end, rows[:, 0], np.unwrap(rows[:, 4]))
        return np.vstack([keep, at])
    saved = problem.t_max
    problem.t_max = t_end
    try:
        _, rows = problem.trajectory(best.h0, best.psi0, best.branch)
    finally:
        problem.t_max = saved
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
    plans, flown, infos = [], [], []
    while True:
        problem, outcome, rows, direct = _plan(scenario, solver, rng, t0, position,
                                               fallback=method == "auto")
        evaluations += problem.evaluations
        infos.append(outcome.info)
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
        part = _fly_until(problem, best, rows, direct, tp)
        flown.append(part)
        t0, position = tp, (part[-1, 1], part[-1, 2])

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
    return Result(success=success, message=message, cost=float(all_rows[-1, 5]),
                  final_time=float(all_rows[-1, 0]), miss_distance=plans[-1].miss_distance,
                  initial_hamiltonian=plans[0].initial_hamiltonian,
                  initial_heading_deg=plans[0].initial_heading_deg, trajectory=traj,
                  plans=plans, solver=solver_info, scenario=scenario.model_dump(mode="json"))
