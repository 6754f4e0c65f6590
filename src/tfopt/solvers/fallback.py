"""The fallback of method ``auto`` when shooting is beaten by a flyable two-leg path.

A plan costlier than the problem's two-leg bound (:attr:`ShootingProblem.cost_bound`) is
certainly not the optimum: the scan missed the optimum's extremal, or that extremal is too
sensitive to its initial conditions to be shot (long paths that wait for a target to leave a
threat). The problem then goes to the global lattice search and multiple shooting
(:func:`tfopt.solvers.corridor.solve_long`: the corridors for a fixed target and static
threats, the search in time otherwise), which returns an extremal. Otherwise (or if that fails) a
direct transcription is started from the two-leg path, and its headings are
flown through the same equations of motion as the extremals, so the plan is a real path
with a real cost. It is a local optimum of the direct method, and the plan's message says
so. Where that transcription fails, or its flown path misses the target or costs more than
the bound, the two-leg path itself is the answer (:func:`two_leg_plan`: flyable and meeting
the target by construction, and the message says it is far from optimal): ``success`` is
false only where no path meeting the target is known.
"""

from __future__ import annotations

import math

import numpy as np

from tfopt.core.layout import FLOWN, ROW
from tfopt.core.paths import intercept_leg, record_leg
from tfopt.problem import BOUND_PIECES
from tfopt.solvers.corridor import searched_lattice, solve_long
from tfopt.solvers.flown import fly_schedule, hamiltonian_along, miss_of

# the direct transcription's meshes (each warm-started from the last); the largest miss of
# its flown path, relative to the start-target distance, counted a success; Newton steps of
# the heading correction that makes the flown path meet the target
DIRECT_NODES = (40,)
DIRECT_MISS = 1e-3


def fall_back(problem, outcome) -> None:
    """When the two-leg bound beats the outcome's answer (its recorded ``trajectory``, else
    its ``best`` extremal; nothing found counts as infinitely costly), put in
    ``outcome.trajectory`` the lattice method's extremal or the direct
    plan (``outcome.direct``), whichever is found and beats both; the message says which.
    Otherwise ``outcome`` is left as it is."""
    if outcome.trajectory is not None:
        cost = float(outcome.trajectory[-1, ROW.J])
    else:
        cost = outcome.best.cost if outcome.best is not None else math.inf
    if problem.bound_path is None or not problem.beaten_by_bound(cost):
        return
    found = (f"the cheapest extremal the scan found costs {cost:.6g}" if math.isfinite(cost)
             else "the scan found no extremal meeting the target")
    if not searched_lattice(outcome.info):
        alt = solve_long(problem)
        if alt.trajectory is not None and alt.trajectory[-1, ROW.J] < cost:
            outcome.success, outcome.best, outcome.trajectory = (alt.success, alt.best,
                                                                 alt.trajectory)
            outcome.direct = alt.direct  # (a path along the region's edge is not an extremal)
            outcome.message = f"{alt.message}; {found}"
            outcome.info["corridor"] = alt.info
            cost = float(alt.trajectory[-1, ROW.J])
            if not problem.beaten_by_bound(cost):
                return  # the lattice method's path, recorded
            # beaten by the bound too: the direct plan and the two-leg path are tried next,
            # and if neither replaces it the message says that a two-leg path costs less
            found = f"the lattice method's answer costs {cost:.6g} ({found})"
            outcome.message += (f"; WARNING: a two-leg path costs {problem.cost_bound:.6g}, "
                                "less than this answer")
    direct, d = direct_plan(problem)
    miss = math.inf if direct is None else miss_of(problem, direct)
    if direct is not None:
        outcome.info["direct_fallback"] = {"cost": d.cost, "knots": int(d.t.size),
                                           "max_defect": d.max_defect,
                                           "wall_time_s": d.wall_time}
    met = miss <= DIRECT_MISS * problem.distance
    # the bound's own path, when the direct plan does not meet the target or costs more
    legs = None if met and direct[-1, ROW.J] <= problem.cost_bound else two_leg_plan(problem)
    if legs is not None and not (miss_of(problem, legs) <= DIRECT_MISS * problem.distance):
        legs = None  # (the intercept did not converge: not a path meeting the target)
    if legs is not None and legs[-1, ROW.J] < cost and not (
            met and direct[-1, ROW.J] <= legs[-1, ROW.J]):
        why = ("the direct transcription from it failed" if direct is None else
               f"the direct transcription from it, flown, missed the target by {miss:.3g}"
               if not met else
               f"the direct transcription from it, flown, cost {direct[-1, ROW.J]:.6g}")
        outcome.success = True
        outcome.message = (f"two-leg path: start, waypoint, then straight to the target, "
                           f"each leg flown on its track: J {legs[-1, ROW.J]:.6g}; {found}; "
                           f"{why} (a flyable path, far from optimal: the problem's upper "
                           "bound)")
        outcome.trajectory, outcome.direct = legs, True
        return
    if direct is None or direct[-1, ROW.J] >= cost or (not met and outcome.success):
        return  # (a path that misses the target does not replace one that meets it)
    outcome.success = met
    outcome.message = (f"local direct path: direct transcription ({d.t.size} knots) "
                       "started from a two-leg path "
                       f"costing {problem.cost_bound:.6g}, flown: J {direct[-1, ROW.J]:.6g}, "
                       f"miss {miss:.3g}; {found} (a local optimum of the direct method, "
                       "not an extremal of the global scan)")
    outcome.trajectory, outcome.direct = direct, True


def two_leg_plan(problem):
    """The problem's two-leg path (its cost bound's: start, waypoint, where it meets the
    target), flown leg by leg on its ground tracks (:func:`tfopt.core.paths.record_leg`, in
    pieces about a full integration step long; the second leg's end is the target's position
    when that leg, so flown, meets it: :func:`tfopt.core.paths.intercept_leg`): rows [t, x,
    y, H, psi, J] as :func:`direct_plan`'s, None if there is no such path."""
    path = problem.bound_path
    if path is None:
        return None

    def pieces(a, b):  # about a full step long, as an extremal's rows
        return max(BOUND_PIECES, math.ceil(math.hypot(*(b - a)) / (problem.V * problem.dt)))

    dyn, fld = problem.dynamics, problem.fields
    start, way = path[0], path[1]
    n1 = pieces(start, way)
    first = np.empty((n1 + 1, 5))
    if not record_leg(float(start[0]), float(start[1]), problem.t0, 0.0,
                      float(way[0] - start[0]), float(way[1] - start[1]), n1, dyn, fld, first):
        return None
    t1, j1 = float(first[-1, FLOWN.t]), float(first[-1, FLOWN.J])
    n2 = pieces(way, path[2])
    t2, _ = intercept_leg(float(way[0]), float(way[1]), t1, problem.goal, n2, dyn, fld)
    if t2 < 0.0:
        return None
    end = problem.target_position(t1 + t2)
    second = np.empty((n2 + 1, 5))
    if not record_leg(float(way[0]), float(way[1]), t1, j1, float(end[0] - way[0]),
                      float(end[1] - way[1]), n2, dyn, fld, second):
        return None
    out = np.vstack([first, second[1:]])  # (the waypoint once)
    return np.column_stack([out[:, :3], hamiltonian_along(problem, out), out[:, 3:]])


def direct_plan(problem):
    """A direct transcription started from the problem's two-leg path, flown.

    Returns ``(rows [t, x, y, H, psi, J], DirectResult)``, rows None if the transcription
    failed. The flown headings get a linear correction (Newton on the two components of the
    miss) so that the path meets the target at the transcription's arrival time. H is what
    the Hamiltonian would be on the path (transversality at the arrival, H' = K g_t).
    """
    from tfopt.verify.direct import direct_refine  # scipy.optimize: only when needed

    d = direct_refine(problem, problem.bound_path, nodes=DIRECT_NODES)[-1]
    if not d.success or d.max_defect > 1e-6 * problem.distance:
        return None, d
    tk = np.concatenate([d.t, 0.5 * (d.t[:-1] + d.t[1:])])
    psik = np.concatenate([d.psi, d.psi_mid])
    order = np.argsort(tk)
    return fly_schedule(problem, tk[order], psik[order], d.final_time), d


