"""Mission-scale routes: a global corridor search, a sparse transcription, multiple shooting.

Beyond some tens of feature lengths over rough terrain the terminal conditions of the
reduced-order system depend on (H0, psi0) more finely than a scan (or double precision) can
resolve, and the scan of :mod:`tfopt.solvers.auto` finds no extremal. This method gets the
global answer another way, and still returns an extremal of the paper's system:

1. :func:`tfopt.solvers.lattice.corridors`: a wide-stencil Dijkstra over the whole planning
   region gives the best lattice path and competing corridors through other valleys;
2. :func:`tfopt.solvers.transcription.transcribe`: each is refined by a Hermite-Simpson
   transcription solved by IPOPT with one interval per four DEM cells, first on the DEM
   averaged over four cells, then on the DEM exactly;
3. :func:`tfopt.solvers.multishoot.polish`: each transcription is polished into an extremal
   of the reduced-order system (x, y, H, psi) by multiple shooting, started from its
   positions and headings and from H(t) given by transversality and H' = K g_t; where the
   coarse mesh is not close enough for Newton (it stalls), the transcription is refined
   block by block (:func:`tfopt.solvers.transcription.transcribe_blocks`: the route
   re-solved stretch after stretch between fixed end points, on the DEM, to a tighter
   tolerance, one small NLP for every stretch) at two cells per interval, if need be at
   one, and as a last resort as a whole at one interval per cell, and polished again;
4. corridors are refined in order of their lattice cost, and one costing more than
   :data:`LATTICE_ERROR` above the best extremal so far is dropped unrefined (a lattice path
   is flyable and its cost came within 0.16-0.5 % above the extremal refined from it);
   the cheapest extremal is the answer, with the residuals of the necessary conditions along
   it (:func:`tfopt.solvers.multishoot.necessary_conditions`) in ``info["necessary_conditions"]``.

Static problems only (a fixed target, no moving threats): the lattice costs an edge without
knowing when it is flown. :func:`solve_long` sends the others to the search in time
(:mod:`tfopt.solvers.timed`), which shares this method's refinement (:func:`refine`).

**Re-plans.** A solve leaves a :class:`PlanMemory` (its lattice state and its extremal) under
a key of the problem's static parts (terrain, wind, region, target, airspeed, K, EOM), for
the last :data:`REPLAN_MEMORY` such problems. A problem with that key and more threats than
the remembered plan knew (a pop-up threat appeared) is a re-plan:

* the lattice search is bounded by the remembered cost-to-go
  (:func:`tfopt.solvers.lattice.corridors` with ``previous``): the same corridors as from
  scratch, for a fraction of the nodes;
* when the re-plan starts on the remembered extremal (the vehicle flew it), a corridor that
  follows the remembered plan's corridor (the lattice path its extremal was refined from)
  within :data:`~tfopt.solvers.lattice.SEPARATION` lattice spacings all along, and that
  one the new corridor as closely, is the same corridor: it is polished from the
  extremal's remaining stretch directly, without a transcription (the new threat only
  moves the extremal nearby, and Newton finds it). If Newton fails there, or the
  extremal it finds costs more than the corridor's lattice path (which lies above the
  extremal refined from it), the corridor is refined as from scratch;
* any other corridor (a threat on the path: the re-plan goes round it) is refined as from
  scratch. Re-transcribing only the stretch where the corridor leaves the previous one, and
  polishing it spliced into the previous extremal, was tried and dropped: on the 30 km
  fractal route the extremal moves over a stretch three times as long as the corridor's
  detour, Newton did not converge from the splice, and the transcription on the DEM from it
  settled in a local optimum 0.13 % dearer than the one from scratch.

Over analytic terrain the region searched is the box around the start and the target, so a
re-plan from elsewhere gets another lattice and searches it from scratch.

The answer is an extremal of the paper's system in either case, with its necessary
conditions measured. :func:`forget_plans` empties the memory (a re-plan from scratch).
"""

from __future__ import annotations

import math
import time
import weakref
from collections import OrderedDict
from dataclasses import dataclass

import numpy as np

from tfopt.core.layout import ROW, STATUS_ARRIVED
from tfopt.problem import Evaluation
from tfopt.solvers import SolverOutcome
from tfopt.solvers.flown import fly_schedule, miss_of

CORRIDORS = 3  # the best lattice path and up to two competitors
# a static route longer than this many feature lengths goes straight to this method (the
# scan's extremals are too sensitive there; on the Jacksboro DEM, 100 features = 15 km)
LONG_ROUTE_FEATURES = 100.0
# between this many feature lengths and LONG_ROUTE_FEATURES the scan's answer is checked
# against the lattice (solve_long with ``below``), and refined from it where a lattice path
# is cheaper: of ten random 10-13 km routes with a moving target over the Jacksboro DEM (71-86
# features), the scan's extremal was 0.1-3.0 % dearer than the lattice-seeded one in four
# (benchmarks/long_reliability.py --moving); below 50 (7.5 km there) the DEM harness of
# benchmarks/reliability.py finds no such miss in 1000 routes
CHECKED_ROUTE_FEATURES = 50.0
# ... refined where the best lattice path costs less than the scan's answer times 1 plus this:
# a lattice path's cost comes 0.16-0.5 % above the extremal refined from it (LATTICE_ERROR),
# so a strict comparison let a scan answer 0.13 % dear stand (a random 10.6 km Jacksboro
# rendezvous of benchmarks/long_reliability.py --moving); the refined extremal replaces the
# scan's only where it is cheaper
CHECK_SLACK = 0.005
# a corridor whose lattice cost exceeds the best extremal's by more than this cannot win: the
# lattice paths' costs came 0.16-0.5 % above the extremals refined from them (Jacksboro 28 km,
# fractal 10-100 km), and a 48-direction stencil costs a straight line at most 0.76 % more
LATTICE_ERROR = 0.01
KIND = "multiple-shooting extremal seeded by the global search"
REPLAN_MEMORY = 2  # static problems remembered for re-plans (a lattice table: about 6 MB each)
START_MATCH = 1e-9  # a re-plan starts on the remembered extremal within this (of the route)
# Newton gives up on a transcript when each of its first this many iterations hardly reduced
# its residual (tfopt.solvers.multishoot.STALL_FACTOR): the transcript is then refined
COARSE_PATIENCE = 2
# the refinements' meshes over a DEM (cells per interval), block by block, tried in turn while
# Newton fails (on the 100 km fractal route it failed from 4 cells and converged from 2 and
# 1), then the whole route's NLP at one cell per interval (the old refinement, 2.4 GB to build
# on that route: the last resort)
REFINE_CELLS_PER_INTERVAL = (2.0, 1.0)
# a corridor along the planning region's edge that gave no extremal replaces the cheapest
# extremal when its transcript costs this fraction less (the accuracy: transcripts
# and extremals of one optimum differ by 1e-5 to 1e-4) and its flown path, meeting the target
# to EDGE_MISS of the distance, costs less too (random 13-14 km Jacksboro routes: such a path
# 0.9-1.1 % cheaper than the extremal returned before)
EDGE_GAIN = 1e-3
EDGE_MISS = 1e-3


@dataclass
class PlanMemory:
    """What a corridor solve leaves for a re-plan of its static problem."""

    # a weak reference to the DEM's coefficient array the plan used (compared by identity;
    # the memory does not keep a DEM alive), or None over analytic terrain
    dem: weakref.ref | None
    lattice: object  # tfopt.solvers.lattice.LatticeState: its cost-to-go bounds a re-plan's
    threats: np.ndarray  # (m, 6) the threats the plan knew
    rows: np.ndarray  # its extremal, rows [t, x, y, H, psi, J]
    corridor: np.ndarray  # (n, 2) the lattice path that extremal was refined from


_MEMORY: OrderedDict = OrderedDict()  # static key -> PlanMemory, least recently used first


def forget_plans() -> None:
    """Empty the re-plan memory: the next solve of every problem starts from scratch."""
    _MEMORY.clear()


def _static_key(problem) -> bytes:
    """The problem's parts a pop-up threat leaves alone (the DEM by identity: its array is
    made once per file and region)."""
    fld = problem.fields
    parts = (fld.base, fld.hills, fld.wind_affine, fld.vortices, problem.box, problem.target,
             np.array([problem.V, problem.K, problem.eom], float))
    dem = b"" if fld.dem is None else bytes(str(id(fld.dem[2])), "ascii")
    return dem + b"".join(np.ascontiguousarray(a, float).tobytes()
                          + bytes(str(np.shape(a)), "ascii") for a in parts)


def _recall(problem, key):
    """The remembered plan ``problem`` re-plans (same static parts, strictly more threats),
    or None."""
    from tfopt.solvers.lattice import extra_threats

    memory = _MEMORY.get(key)
    if memory is None:
        return None
    dem = problem.fields.dem
    if (memory.dem is None) != (dem is None) or (dem is not None and memory.dem() is not dem[2]):
        return None
    extra = extra_threats(memory.threats, problem.fields.threats)
    if extra is None or extra.shape[0] == 0:
        return None
    _MEMORY.move_to_end(key)
    return memory


def _remember(problem, key, lattice_state, rows, path) -> None:
    dem = problem.fields.dem
    _MEMORY[key] = PlanMemory(None if dem is None else weakref.ref(dem[2]), lattice_state,
                              np.array(problem.fields.threats, float), rows, path)
    _MEMORY.move_to_end(key)
    while len(_MEMORY) > REPLAN_MEMORY:
        _MEMORY.popitem(last=False)


def _remaining(problem, rows):
    """The remembered extremal from the re-plan's start time on (its first row interpolated
    there), if the re-plan starts on it; else None."""
    t = rows[:, ROW.t]
    if not t[0] <= problem.t0 < t[-1]:
        return None
    at = np.array([np.interp(problem.t0, t, rows[:, c]) for c in range(rows.shape[1])])
    at[ROW.psi] = np.interp(problem.t0, t, np.unwrap(rows[:, ROW.psi]))
    if math.hypot(at[ROW.x] - problem.x0, at[ROW.y] - problem.y0) > (
            START_MATCH * max(problem.distance, 1.0)):
        return None
    return np.vstack([at, rows[t > problem.t0]])


def _follows(path, before, tolerance) -> bool:
    """Whether a corridor's points (from the re-plan's start) and those of the corridor
    ``before`` from its point nearest that start on each lie within ``tolerance`` of a point
    of the other."""
    from scipy.spatial import cKDTree

    before = before[int(np.argmin(np.hypot(*(before - path[0]).T))):]
    far_new = cKDTree(before).query(path, distance_upper_bound=tolerance)[0]
    far_old = cKDTree(path).query(before, distance_upper_bound=tolerance)[0]
    return bool(np.all(np.isfinite(far_new)) and np.all(np.isfinite(far_old)))


def _from_previous(problem, corridor, before, seed, spacing, entry):
    """A re-plan's corridor polished from the previous plan's extremal ``seed`` (its
    remaining stretch) when it is the previous plan's corridor ``before`` (see the module
    docstring): ``(rows, shooting info, how)``, or ``(None, None, None)``: refine it as from
    scratch. ``entry`` filled in."""
    from tfopt.solvers.lattice import SEPARATION
    from tfopt.solvers.multishoot import polish

    if not _follows(corridor.path, before, SEPARATION * spacing):
        return None, None, None
    rows, ms = polish(problem, *(seed[:, c] for c in (ROW.t, ROW.x, ROW.y, ROW.psi)),
                      retries=0)
    entry.update({"reuse_shooting_s": ms["wall_time_s"], "reuse_residual": ms["residual"],
                  "reuse_cost": None if rows is None else float(rows[-1, ROW.J])})
    # a lattice path costs more than the extremal refined from it: a dearer one is not the
    # corridor's optimum
    if rows is None or rows[-1, ROW.J] > corridor.cost:
        return None, None, None
    entry.update({"segments": ms["segments"], "newton_iterations": ms["newton_iterations"],
                  "shooting_residual": ms["residual"], "shooting_s": ms["wall_time_s"],
                  "reused": "same corridor"})
    return rows, ms, "polished from the previous plan's extremal (the same corridor; a re-plan)"


def is_static(problem) -> bool:
    """A fixed target and no moving threat: what the corridor search needs."""
    return not (np.any(problem.target[2:]) or np.any(problem.fields.threats[:, 4:6]))


def _long(problem, features=LONG_ROUTE_FEATURES) -> bool:
    return (math.isfinite(problem.feature_length)
            and problem.distance > features * problem.feature_length)


def is_checked_route(problem) -> bool:
    """Whether the scan's answer to ``problem`` is checked against the lattice: more than
    :data:`CHECKED_ROUTE_FEATURES` feature lengths (and not a long route, which skips the
    scan)."""
    return _long(problem, CHECKED_ROUTE_FEATURES) and not _long(problem)


def is_long_route(problem) -> bool:
    """Whether ``problem`` is a route longer than :data:`LONG_ROUTE_FEATURES` feature
    lengths (the rule by which method ``auto`` skips its scan for :func:`solve_long`)."""
    return _long(problem)


def searched_lattice(info) -> bool:
    """Whether an outcome's ``info`` records a lattice search of its problem: the outcome is
    :func:`solve_long`'s (its ``"lattice"``), or the scan's after a lattice check or a long
    route's search in time that gave nothing (``"lattice_check"``, see
    :func:`tfopt.solvers.auto.global_search`). The fallback does not search it again."""
    return "lattice" in info or "lattice_check" in info


def solve_long(problem, rng=None, options=None, below: float = math.inf) -> SolverOutcome:
    """The lattice-seeded extremal of ``problem``: the corridor search for a fixed target and
    static threats, the search in time (:mod:`tfopt.solvers.timed`) for a moving target or
    moving threats; ``below`` as :func:`solve_corridor`'s."""
    if is_static(problem):
        return solve_corridor(problem, rng, options, below)
    from tfopt.solvers.timed import solve_timed

    return solve_timed(problem, rng, options, below)


def _on_edge(problem, tr, cells=0.01) -> bool:
    """Whether a transcription touches the planning region's edge (within ``cells`` of a
    DEM cell, or of a metre over analytic terrain)."""
    tol = cells * 0.5 * problem.feature_length if math.isfinite(problem.feature_length) else 1.0
    b = problem.box
    return bool(np.any(tr.x <= b[0] + tol) or np.any(tr.x >= b[1] - tol)
                or np.any(tr.y <= b[2] + tol) or np.any(tr.y >= b[3] - tol))


def _refined(problem, coarse, tr, cells):
    """A refinement of a corridor's transcript: block by block at ``cells`` DEM cells per
    interval from the finest transcript so far ``tr``, or with ``cells`` None the whole
    route at one interval per cell from the ``coarse`` one; ``(transcript, what to record of
    it)``."""
    from tfopt.solvers.transcription import (
        BLOCK_INTERVALS,
        REFINE_TOL,
        transcribe,
        transcribe_blocks,
    )

    if cells is None:
        refined = transcribe(problem, coarse, cells_per_interval=1, coarse_stage=False,
                             tol=REFINE_TOL)
        return refined, {"refinement": "whole route", "refined_cells_per_interval": 1.0}
    refined = transcribe_blocks(problem, tr, cells_per_interval=cells)
    return refined, {"refinement": "blocks", "blocks": refined.intervals // BLOCK_INTERVALS,
                     "block_intervals": BLOCK_INTERVALS, "refined_cells_per_interval": cells}


def refine(problem, path, entry):
    """One corridor transcribed (coarse mesh, then, while Newton needs it, block by block on
    finer meshes and as a last resort whole on the cells) and polished; ``(rows or None,
    shooting info, the last transcript that succeeded or None)``, ``entry`` filled in."""
    from tfopt.solvers.multishoot import RETRIES, polish
    from tfopt.solvers.transcription import transcribe

    tr = coarse = transcribe(problem, path)
    entry.update({"transcription_cost": tr.cost, "intervals": tr.intervals,
                  "ipopt_status": tr.status, "ipopt_iterations": tr.iterations,
                  "trust_rounds": tr.rounds, "transcription_s": tr.wall_time,
                  "on_region_edge": _on_edge(problem, tr)})
    if not tr.success:
        return None, {}, None
    over_dem = problem.fields.dem is not None
    rows, ms = polish(problem, tr.t, tr.x, tr.y, tr.psi, retries=0,
                      patience=COARSE_PATIENCE if over_dem else None)
    shooting_s = ms["wall_time_s"]
    for cells in (*REFINE_CELLS_PER_INTERVAL, None) if over_dem else ():
        if rows is not None:
            break
        refined, how = _refined(problem, coarse, tr, cells)
        for stale in ("blocks", "block_intervals"):
            entry.pop(stale, None)
        entry.update({**how, "refined_intervals": refined.intervals,
                      "refined_cost": refined.cost, "ipopt_status": refined.status,
                      "ipopt_iterations": entry["ipopt_iterations"] + refined.iterations,
                      "trust_rounds": entry["trust_rounds"] + refined.rounds,
                      "transcription_s": entry["transcription_s"] + refined.wall_time,
                      "on_region_edge": _on_edge(problem, refined)})
        if not refined.success:
            continue
        tr = refined
        rows, ms = polish(problem, tr.t, tr.x, tr.y, tr.psi,
                          retries=RETRIES if cells is None else 0,
                          patience=None if cells is None else COARSE_PATIENCE)
        shooting_s += ms["wall_time_s"]
    if "segments" in ms:
        entry.update({"segments": ms["segments"], "newton_iterations": ms["newton_iterations"],
                      "shooting_residual": ms["residual"], "shooting_s": shooting_s})
    return rows, ms, tr


def is_edge_candidate(problem, tr, edge) -> bool:
    """Whether the last successful transcript ``tr`` of a corridor that gave no extremal
    (None: none succeeded) runs along the planning region's edge and is cheaper than the
    ``edge`` transcript kept so far (None: none)."""
    return tr is not None and _on_edge(problem, tr) and (edge is None or tr.cost < edge.cost)


def edge_answer(problem, edge, extremal, head, info, wall) -> SolverOutcome | None:
    """The outcome of the transcript ``edge`` (None: none) of a candidate along the planning
    region's edge that gave no extremal (the optimum presses against the region: no
    extremal of the unconstrained problem runs there), flown
    (:func:`tfopt.solvers.flown.fly_schedule`): a direct path, its message starting with
    ``head`` (the search that found it), when its transcript costs :data:`EDGE_GAIN` less
    than the cheapest extremal's rows ``extremal`` (None: none found) and its flown path
    meets the target, stays inside the region and costs less too; else None.
    ``info["edge_path"]`` records the flight."""
    extremal_cost = extremal[-1, ROW.J] if extremal is not None else math.inf
    if edge is None or not edge.cost < (1.0 - EDGE_GAIN) * extremal_cost:
        return None
    rows = fly_schedule(problem, edge.t, edge.psi, float(edge.t[-1]))
    miss = miss_of(problem, rows)
    b = problem.box
    x, y = rows[:, ROW.x], rows[:, ROW.y]
    outside = float(max(np.max(b[0] - x), np.max(x - b[1]), np.max(b[2] - y),
                        np.max(y - b[3]), 0.0))
    cost = float(rows[-1, ROW.J])
    info["edge_path"] = {"transcription_cost": edge.cost, "flown_cost": cost, "miss": miss,
                         "outside_region": outside, "intervals": edge.intervals}
    tol = 0.01 * 0.5 * problem.feature_length  # (the edge's own tolerance, _on_edge)
    if not (miss <= EDGE_MISS * problem.distance and cost < extremal_cost and outside <= tol):
        return None
    info["wall_time_s"] = time.perf_counter() - wall
    alt = (f"; the cheapest extremal found costs {extremal_cost:.6g}"
           if math.isfinite(extremal_cost) else "; no candidate gave an extremal")
    message = (f"direct path along the planning region's edge, {head}, transcribed on "
               f"{edge.intervals} intervals (IPOPT), flown: J {cost:.6g}, miss {miss:.3g}"
               f"{alt} (the optimum presses against the planning region's edge, where it is "
               "not an extremal of the paper's system: enlarge terrain.margin for one)")
    return SolverOutcome(True, message, None, [], info, trajectory=rows, direct=True)


def describe_refinement(entry) -> str:
    """How :func:`refine` transcribed a corridor, for the solver's message."""
    how = f"transcribed on {entry['intervals']} intervals"
    if "blocks" in entry:
        how += (f", then block by block ({entry['blocks']} blocks of "
                f"{entry['block_intervals']} intervals at "
                f"{entry['refined_cells_per_interval']:g} DEM cells)")
    elif "refined_intervals" in entry:
        how += f", then on {entry['refined_intervals']}"
    return how + " (IPOPT)"


def solve_corridor(problem, rng=None, options=None, below: float = math.inf) -> SolverOutcome:
    """The cheapest extremal over the competing corridors (see the module docstring; a
    re-plan of a remembered problem reuses what its plan computed).

    The outcome carries the recorded extremal in ``trajectory`` (rows [t, x, y, H, psi, J]):
    it cannot be re-integrated from (H0, psi0) alone, being too sensitive to them.
    ``below``: refine only if the best lattice path costs less (a check of another method's
    answer of that cost); otherwise the outcome is unsuccessful, with the lattice's cost in
    ``info["lattice_best"]``.
    """
    from tfopt.solvers.lattice import corridors

    wall = time.perf_counter()
    key = _static_key(problem)
    memory = _recall(problem, key)
    found, lattice = corridors(problem, CORRIDORS,
                               previous=None if memory is None else memory.lattice)
    seed = None if memory is None else _remaining(problem, memory.rows)
    info = {"lattice": {"spacing": lattice.spacing, "shape": list(lattice.shape),
                        "directions": lattice.directions, "wall_time_s": lattice.wall_time,
                        "expanded_nodes": lattice.expanded, "replan": lattice.replanned},
            "corridors": [], "replan": memory is not None,
            "seeded_by_previous_plan": False, "lattice_best": found[0].cost}
    if not found[0].cost < below:
        info["wall_time_s"] = time.perf_counter() - wall
        return SolverOutcome(False, f"{KIND}: no lattice path costs less than {below:.6g}",
                             None, [], info)
    best = edge = None
    for c in found:
        if best is not None and c.cost > (1.0 + LATTICE_ERROR) * best[0][-1, ROW.J]:
            info["corridors"].append({"lattice_cost": c.cost, "dropped": True})
            continue
        entry = {"lattice_cost": c.cost}
        info["corridors"].append(entry)
        rows = None
        if seed is not None:
            rows, ms, how = _from_previous(problem, c, memory.corridor, seed,
                                           lattice.spacing, entry)
        if rows is None:
            rows, ms, tr = refine(problem, c.path, entry)
            how = describe_refinement(entry)
            if rows is None and is_edge_candidate(problem, tr, edge):
                edge = tr
        if rows is None:
            continue
        entry["cost"] = float(rows[-1, ROW.J])
        if best is None or rows[-1, ROW.J] < best[0][-1, ROW.J]:
            best = (rows, ms, how, c.path, entry.get("reused"))
    flown = edge_answer(problem, edge, best[0] if best is not None else None,
                        f"seeded by the global search: cheapest of {len(found)} corridors "
                        f"(lattice {lattice.spacing:.4g} units, {lattice.directions} "
                        "directions)", info, wall)
    if flown is not None:
        return flown
    if best is None:
        info["wall_time_s"] = time.perf_counter() - wall
        on_edge = any(e.get("on_region_edge") for e in info["corridors"])
        why = ("; the transcribed path runs along the planning region's edge, where the "
               "optimum is not an extremal: enlarge terrain.margin" if on_edge else "")
        return SolverOutcome(False, f"{KIND}: no corridor gave an extremal (transcriptions: "
                             + ", ".join(e.get("ipopt_status", "dropped")
                                         for e in info["corridors"]) + ")"
                             + why, None, [], info)
    rows, ms, how, path, reused = best
    _remember(problem, key, lattice.state if memory is None else memory.lattice, rows, path)
    info["seeded_by_previous_plan"] = reused is not None
    head = (f"{KIND}: cheapest of {len(found)} corridors (lattice {lattice.spacing:.4g} "
            f"units, {lattice.directions} directions), {how}")
    return extremal_outcome(problem, rows, ms, head, info, wall)


def extremal_outcome(problem, rows, ms, head, info, wall) -> SolverOutcome:
    """The outcome of a multiple-shooting extremal (rows [t, x, y, H, psi, J], shooting info
    ``ms``): its necessary conditions measured into ``info`` and the message, which starts
    with ``head``; ``wall``: when the method started (perf_counter)."""
    from tfopt.solvers.multishoot import necessary_conditions

    nc = necessary_conditions(problem, rows, ms["junction_rows"])
    info["necessary_conditions"] = nc
    info["wall_time_s"] = time.perf_counter() - wall
    end = rows[-1]
    miss = float(math.hypot(*(end[1:3] - problem.target_position(end[0]))))
    ev = Evaluation(h0=float(rows[0, 3]), psi0=float(math.remainder(rows[0, 4], 2 * math.pi)),
                    status=STATUS_ARRIVED, final_time=float(end[0]), miss=miss,
                    h_error=nc["transversality"] * problem.L0, cost=float(end[5]))
    message = (f"{head}, multiple shooting on {ms['segments']} segments; "
               f"necessary conditions: heading {nc['heading_rad']:.1e} rad against the full "
               f"costate system, transversality {nc['transversality']:.1e}, miss "
               f"{nc['miss']:.1e}")
    return SolverOutcome(True, message, ev, [ev], info, trajectory=rows)
