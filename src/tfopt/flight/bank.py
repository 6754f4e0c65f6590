"""A plan the aircraft can fly: the same optimal control problem with the bank limited.

tfopt's plans are reduced-order extremals: the heading ``psi`` turns at whatever rate the
optimum asks, so a plan may need more bank than the aircraft has (15-31 deg on the paper's
examples). :func:`bank_limited` re-solves one plan's problem with the heading a state and its
rate ``r`` the control, bounded by the bank limit ``phi_max`` of a coordinated level turn
(``phi = atan(V r / g)``, :func:`tfopt.flight.kinematics.bank_deg`):

    x' = V a1 + u(x, y),   y' = V a2 + v(x, y),   psi' = r,   |r| <= g tan(phi_max) / V,

with ``a = (cos psi, sin psi)`` for the simplified EOM and ``a = M(f_x, f_y) (cos psi, sin
psi)`` for the tangent-plane one (:mod:`tfopt.physics.eom`; there ``psi`` is the heading in
the tangent plane and ``r`` its rate, as :mod:`tfopt.flight.kinematics` reads the bank).
It minimises the same ``J = integral (1 - K) + K g(x, y, t) dt`` (g = terrain + threat
penalty) over a free final time, from the plan's first sample (its time ``t0`` and position;
its heading too when ``initial_heading_deg`` is given) to the target where it is at arrival,
with the threats known at ``t0``.

Transcription (separated Hermite-Simpson, as :mod:`tfopt.verify.direct`, here in CasADi and
solved by IPOPT): a uniform mesh of ``N = nodes - 1`` intervals of normalised time; states
``(x, y, psi)`` at the knots and the interval midpoints, the control at the knots and linear
in between (its midpoint value the mean of the knots'). With a linear control the heading
is exactly quadratic on each interval, so bounding the control at the knots bounds the turn
rate at every instant, and every difference quotient of the heading samples with it.
Positions follow the Hermite-Simpson scheme, the cost its Simpson rule (fourth order for
smooth solutions; a switch of the bound inside an interval costs accuracy there, see the
accuracy note below). The fields are written again in CasADi symbolics from the same
:class:`~tfopt.physics.fields.FieldArrays` (hills, moving threats, affine wind, vortices
with the same core); a DEM goes through ``casadi.interpolant('bspline')`` over the same
cropped, smoothed grid tfopt fits, which is the same not-a-knot interpolating spline as
tfopt's ``RectBivariateSpline(s=0)`` (they agree to rounding).

Accuracy (measured, :data:`DEFAULT_NODES` knots): with the limit not binding, J equals the
unconstrained extremal's within 1e-6 relative on the paper's hill; on the flat Dubins case
(a bound switching off inside one interval) J is within 1e-5 of the closed form.

The solve is local: it starts from the plan's own path (resampled) and stays in its basin;
a given initial heading far from the plan's is turned toward it the short way round.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import casadi as ca
import numpy as np

from tfopt import model
from tfopt.flight import kinematics
from tfopt.physics.eom import EOM_SIMPLIFIED
from tfopt.physics.fields import VORTEX_CORE, FieldArrays

DEFAULT_NODES = 121  # knots; the accuracy note of the module docstring was measured with it
MIN_NODES = 5
ACTIVE_RTOL = 1e-5  # the limit is active where |r| is within this fraction of r_max
MIN_DURATION = 1e-3  # a lower bound of the flight time, in units of distance / V
IPOPT_OPTIONS = {"ipopt.print_level": 0, "ipopt.sb": "yes", "print_time": False,
                 "ipopt.max_iter": 3000, "ipopt.tol": 1e-10, "record_time": True}
TRAJECTORY_COLUMNS = ("t", "x", "y", "heading_deg", "running_cost", "bank_deg")


@dataclass
class BankLimited:
    """The bank-limited plan (see the module docstring).

    ``trajectory``: arrays ``t, x, y, heading_deg, running_cost, bank_deg`` at the mesh's
    knots and midpoints (``2 nodes - 1`` samples; the heading is quadratic and the bank's
    turn rate linear between knots). ``cost`` is its J, ``unconstrained_cost`` the plan's
    and ``limit_cost`` their difference (what the limit costs, within the transcription's
    accuracy). ``active``: whether the turn rate reaches the limit anywhere.
    """

    success: bool
    status: str
    message: str
    cost: float
    final_time: float
    unconstrained_cost: float
    limit_cost: float
    active: bool
    max_bank_deg: float  # the limit
    miss_distance: float  # |end - target(final_time)|, length units
    trajectory: dict[str, np.ndarray]
    nodes: int
    iterations: int
    wall_time_s: float
    initial_heading_deg: float | None = None  # the one imposed, if any
    info: dict = field(default_factory=dict)

    def state_at(self, t: float) -> tuple[float, float, float]:
        """``(x, y, heading_deg)`` at time ``t`` (linear between samples): where a re-plan
        made at ``t`` starts, and the heading to impose on it."""
        tr = self.trajectory
        return (float(np.interp(t, tr["t"], tr["x"])), float(np.interp(t, tr["t"], tr["y"])),
                float(np.interp(t, tr["t"], tr["heading_deg"])))


# -- the fields in CasADi symbolics (the formulas of tfopt.physics.fields) ----------------------
def _terrain(x, y, fld: FieldArrays, dem_fn):
    f = fld.base[0]
    for hx, hy, height, width in fld.hills:
        f = f + height * ca.exp(-((x - hx) ** 2 + (y - hy) ** 2) / width)
    if dem_fn is not None:
        f = f + dem_fn(ca.vertcat(x, y))
    return f


def _threat_penalty(x, y, t, fld: FieldArrays):
    p = 0.0
    for x0, y0, height, width, vx, vy in fld.threats:
        p = p + height * ca.exp(-((x - x0 - vx * t) ** 2 + (y - y0 - vy * t) ** 2) / width)
    return p


def _wind(x, y, fld: FieldArrays):
    u0, v0, ux, uy, vx, vy = fld.wind_affine
    u = u0 + ux * x + uy * y
    v = v0 + vx * x + vy * y
    for cx, cy, strength, width, sense in fld.vortices:
        dx, dy = x - cx, y - cy
        r2 = dx * dx + dy * dy
        phi = strength * ca.exp(-r2 / width) / ca.sqrt(r2 + VORTEX_CORE ** 2 * width)
        u = u - sense * phi * dy
        v = v + sense * phi * dx
    return u, v


def _dem_function(scenario):
    """``casadi.interpolant('bspline')`` over the grid tfopt's spline is fitted to (the DEM
    cropped to the planning region as :func:`tfopt.dem.planning_spline` crops it), or None."""
    grid = model.dem_grid(scenario)
    if grid is None:
        return None
    part = grid.crop(*model.planning_region(scenario))
    return ca.interpolant("dem", "bspline", [part.north, part.east],
                          np.asarray(part.z, float).ravel(order="F"))


def point_function(V: float, K: float, eom: int, fld: FieldArrays, dem_fn=None) -> ca.Function:
    """``(x, y, psi, t) -> (x', y', L)``: the EOM's ground velocity and the running cost.

    SX (expanded) for analytic fields; MX when a DEM interpolant is in it (it has no SX form).
    """
    sym = ca.MX if dem_fn is not None else ca.SX
    x, y, psi, t = (sym.sym(n) for n in ("x", "y", "psi", "t"))
    f = _terrain(x, y, fld, dem_fn)
    c, s = ca.cos(psi), ca.sin(psi)
    if eom == EOM_SIMPLIFIED:
        a1, a2 = c, s
    else:  # M of tfopt.physics.eom (the tangent plane's axes projected on the level plane)
        grad = ca.jacobian(f, ca.vertcat(x, y))
        p, q = grad[0], grad[1]
        A1 = ca.sqrt(1 + p * p)
        A2 = ca.sqrt(1 + p * p + q * q)
        a1 = c / A1 - p * q / (A1 * A2) * s
        a2 = A1 / A2 * s
    u, v = _wind(x, y, fld)
    L = 1.0 - K + K * (f + _threat_penalty(x, y, t, fld))
    return ca.Function("point", [x, y, psi, t], [V * a1 + u, V * a2 + v, L])


# -- the problem of one plan ----------------------------------------------------------------------
@dataclass
class _Setup:
    """One plan's problem, in physical units, and the scales of the NLP."""

    V: float
    K: float
    eom: int
    fields: FieldArrays
    target: np.ndarray  # [x0, y0, vx, vy]
    box: np.ndarray
    t0: float
    x0: float
    y0: float
    rate_max: float  # rad/s
    unconstrained_cost: float
    duration: float  # the plan's flight time
    D: float  # length scale: the start-target distance
    Tref: float  # time scale D / V


def _check(scenario, result, max_bank_deg, initial_heading_deg, nodes) -> dict:
    """The plan's trajectory, after refusing what cannot be solved (ValueError)."""
    if not (isinstance(max_bank_deg, int | float) and 0.0 < max_bank_deg < 90.0):
        raise ValueError(f"max_bank_deg: {max_bank_deg!r} must lie strictly between 0 and 90")
    if initial_heading_deg is not None and not math.isfinite(initial_heading_deg):
        raise ValueError(f"initial_heading_deg: {initial_heading_deg!r} must be finite")
    if nodes < MIN_NODES:
        raise ValueError(f"nodes: {nodes} must be at least {MIN_NODES}")
    traj = result.trajectory
    if len(traj.get("t", ())) < 2 or not math.isfinite(result.cost):
        raise ValueError("result: the unconstrained plan has no trajectory to start from "
                         f"({result.message})")
    if "plan" in traj and np.unique(traj["plan"]).size > 1:
        raise ValueError("result: it flies several plans (pop-up re-plans); pass one plan "
                         "(result.plans[k]) at a time, with the heading it starts at")
    if np.any(np.diff(traj["t"]) <= 0.0):
        raise ValueError("result: its trajectory's times must increase")
    return traj


def _setup(scenario, result, traj, max_bank_deg) -> _Setup:
    t0 = float(traj["t"][0])
    x0, y0 = float(traj["x"][0]), float(traj["y"][0])
    V = scenario.vehicle.speed
    target = model.target_array(scenario)
    D = max(math.hypot(target[0] + target[2] * t0 - x0, target[1] + target[3] * t0 - y0),
            1e-9)
    g = kinematics.gravity(scenario.units)
    return _Setup(V=V, K=scenario.cost.K, eom=model.eom_code(scenario),
                  fields=model.field_arrays(scenario, t0), target=target,
                  box=model.domain_box(scenario), t0=t0, x0=x0, y0=y0,
                  rate_max=g * math.tan(math.radians(max_bank_deg)) / V,
                  unconstrained_cost=float(result.cost),
                  duration=float(traj["t"][-1] - t0), D=D, Tref=D / V)


def _initial_guess(su: _Setup, traj, N, psi0):
    """The plan resampled at the 2N + 1 knots and midpoints: ``(x, y, psi, r at the knots,
    T)``; with ``psi0`` imposed, the heading is turned from it to the plan's at r_max."""
    s = np.linspace(0.0, 1.0, 2 * N + 1)
    t = su.t0 + s * su.duration
    x = np.interp(t, traj["t"], traj["x"])
    y = np.interp(t, traj["t"], traj["y"])
    psi = np.interp(t, traj["t"], np.unwrap(np.radians(traj["heading_deg"])))
    if psi0 is not None:
        delta = math.remainder(psi0 - psi[0], 2.0 * math.pi)
        turn_time = max(abs(delta) / su.rate_max, 1e-12)
        psi = psi + delta * np.clip(1.0 - (t - su.t0) / turn_time, 0.0, 1.0)
    rate = np.clip(np.gradient(psi, t), -su.rate_max, su.rate_max)
    return x, y, psi, rate[::2], su.duration


# -- the NLP ----------------------------------------------------------------------------------------
def _control_matrix(N: int) -> np.ndarray:
    """(2N + 1, N + 1): the control at knots and midpoints from the knots' (linear between)."""
    m = np.zeros((2 * N + 1, N + 1))
    m[0::2, :] = np.eye(N + 1)
    m[1::2, :-1] += 0.5 * np.eye(N + 1)[:-1, :-1]
    m[1::2, 1:] += 0.5 * np.eye(N + 1)[1:, 1:]
    return m


@dataclass
class _Nlp:
    """The transcription as an IPOPT solver, its bounds, initial point and read-out."""

    solver: ca.Function
    w0: np.ndarray
    lbw: np.ndarray
    ubw: np.ndarray
    n_g: int
    read: ca.Function  # w -> (X, Y, P, R, T, L, J)


def _layout(N: int) -> dict[str, slice]:
    """Where each unknown sits in the NLP's vector: X = (x - x0) / D, Y = (y - y0) / D and
    psi at the 2N + 1 knots and midpoints, R = r / r_max at the N + 1 knots, T / Tref."""
    n = 2 * N + 1
    return {"X": slice(0, n), "Y": slice(n, 2 * n), "P": slice(2 * n, 3 * n),
            "R": slice(3 * n, 3 * n + N + 1), "Ts": slice(3 * n + N + 1, 3 * n + N + 2)}


def _bounds(su: _Setup, N: int, psi0):
    """Bounds of the unknowns: the start, the heading when given, |R| <= 1, T > 0, the DEM's
    box (the start and the limit are simple bounds, so IPOPT meets them exactly)."""
    lay = _layout(N)
    size = lay["Ts"].stop
    lbw, ubw = np.full(size, -np.inf), np.full(size, np.inf)
    b = su.box
    lbw[lay["X"]], ubw[lay["X"]] = (b[0] - su.x0) / su.D, (b[1] - su.x0) / su.D
    lbw[lay["Y"]], ubw[lay["Y"]] = (b[2] - su.y0) / su.D, (b[3] - su.y0) / su.D
    for key in ("X", "Y"):
        lbw[lay[key].start] = ubw[lay[key].start] = 0.0
    if psi0 is not None:
        lbw[lay["P"].start] = ubw[lay["P"].start] = psi0
    lbw[lay["R"]], ubw[lay["R"]] = -1.0, 1.0
    lbw[lay["Ts"]] = MIN_DURATION
    return lbw, ubw


def _build(su: _Setup, N: int, guess, psi0, dem_fn) -> _Nlp:
    """The separated Hermite-Simpson NLP (see the module docstring), scaled."""
    lay = _layout(N)
    w = (ca.MX if dem_fn is not None else ca.SX).sym("w", lay["Ts"].stop)
    X, Y, P, R, Ts = (w[lay[k]] for k in ("X", "Y", "P", "R", "Ts"))
    xs, ys = su.x0 + su.D * X, su.y0 + su.D * Y
    T = Ts * su.Tref
    ts = su.t0 + T * np.linspace(0.0, 1.0, 2 * N + 1)
    point = point_function(su.V, su.K, su.eom, su.fields, dem_fn)
    F1, F2, L = (v.T for v in point.map(2 * N + 1)(xs.T, ys.T, P.T, ts.T))
    omega = su.Tref * su.rate_max  # the largest turn in one unit of scaled time
    h = Ts / N
    k, m, k1 = slice(0, 2 * N - 1, 2), slice(1, 2 * N, 2), slice(2, 2 * N + 1, 2)
    defects = []
    for Z, Fk, Fm in ((X, F1[0::2] / su.V, F1[m] / su.V), (Y, F2[0::2] / su.V, F2[m] / su.V),
                      (P, omega * R, omega * 0.5 * (R[:-1] + R[1:]))):
        Zk = Z[0::2]
        defects += [Z[m] - 0.5 * (Zk[:-1] + Zk[1:]) - h / 8 * (Fk[:-1] - Fk[1:]),
                    Zk[1:] - Zk[:-1] - h / 6 * (Fk[:-1] + 4 * Fm + Fk[1:])]
    tf = su.t0 + T
    terminal = ca.vertcat(xs[-1] - su.target[0] - su.target[2] * tf,
                          ys[-1] - su.target[1] - su.target[3] * tf) / su.D
    g = ca.vertcat(*defects, terminal)
    J = su.Tref * h / 6 * ca.sum1(L[k] + 4 * L[m] + L[k1])
    solver = ca.nlpsol("bank", "ipopt", {"x": w, "f": J / su.unconstrained_cost, "g": g},
                       IPOPT_OPTIONS)
    gx, gy, gpsi, grate, gT = guess
    w0 = np.concatenate([(gx - su.x0) / su.D, (gy - su.y0) / su.D, gpsi,
                         grate / su.rate_max, [gT / su.Tref]])
    lbw, ubw = _bounds(su, N, psi0)
    read = ca.Function("read", [w], [X, Y, P, R, T, L, J])
    return _Nlp(solver, np.clip(w0, lbw, ubw), lbw, ubw, int(g.numel()), read)


def _trajectory(su: _Setup, N: int, values: dict, units: str) -> dict:
    """Result arrays at the knots and midpoints from the solved unknowns."""
    T = values["T"]
    L = values["L"]
    h = T / N
    # running cost: Simpson on each interval; at a midpoint the integral of the quadratic
    # through (L_k, L_m, L_k+1) over the interval's first half
    whole = h / 6 * (L[0:-1:2] + 4 * L[1::2] + L[2::2])
    half = h / 24 * (5 * L[0:-1:2] + 8 * L[1::2] - L[2::2])
    at_knots = np.concatenate([[0.0], np.cumsum(whole)])
    running = np.empty(2 * N + 1)
    running[0::2] = at_knots
    running[1::2] = at_knots[:-1] + half
    rate = su.rate_max * (_control_matrix(N) @ values["R"])
    return {"t": su.t0 + T * np.linspace(0.0, 1.0, 2 * N + 1),
            "x": su.x0 + su.D * values["X"], "y": su.y0 + su.D * values["Y"],
            "heading_deg": np.degrees(values["P"]), "running_cost": running,
            "bank_deg": kinematics.bank_deg(su.V, rate, units)}


def _solve(nlp: _Nlp):
    """IPOPT's solution (its last iterate when it fails): ``(values, stats)``."""
    sol = nlp.solver(x0=nlp.w0, lbx=nlp.lbw, ubx=nlp.ubw, lbg=np.zeros(nlp.n_g),
                     ubg=np.zeros(nlp.n_g))
    out = nlp.read(sol["x"])
    values = {k: np.asarray(v, float).ravel() for k, v in zip("X Y P R T L J".split(), out,
                                                             strict=True)}
    values["T"] = float(values["T"][0])
    values["J"] = float(values["J"][0])
    return values, nlp.solver.stats()


def bank_limited(scenario, result, max_bank_deg: float, initial_heading_deg: float | None = None,
                 nodes: int | None = None) -> BankLimited:
    """Re-solve a plan with the bank limited to ``max_bank_deg`` (see the module docstring).

    Parameters
    ----------
    scenario : Scenario
        The scenario ``result`` solved (simplified or tangent-plane EOM, analytic or DEM
        terrain, threats, wind, fixed or moving target).
    result : Result or Plan
        An unconstrained plan (``tfopt.solve``'s result, or one of its ``plans``): its
        trajectory (``t, x, y, heading_deg``) is the initial guess, its first sample the start
        (time and position), its ``cost`` the unconstrained J. A result that re-planned at
        pop-ups is refused: pass each plan, starting from where the bank-limited flight is
        (:meth:`BankLimited.state_at`).
    max_bank_deg : float
        The bank limit, 0 < phi_max < 90 deg; the turn rate is bounded by g tan(phi_max) / V.
    initial_heading_deg : float, optional
        The heading at the start (deg from north toward east), imposed when given (the
        aircraft's current heading at a re-plan); free otherwise.
    nodes : int, optional
        Knots of the uniform mesh (default :data:`DEFAULT_NODES`).

    Returns
    -------
    BankLimited
        ``success`` false (with IPOPT's status in ``status`` and ``message``) when IPOPT did
        not converge; the arrays are then its last iterate.

    Raises
    ------
    ValueError
        A limit outside (0, 90) deg, a non-finite heading, fewer than :data:`MIN_NODES`
        knots, a result without a trajectory or with several plans.
    """
    wall = time.perf_counter()
    nodes = DEFAULT_NODES if nodes is None else int(nodes)
    traj = _check(scenario, result, max_bank_deg, initial_heading_deg, nodes)
    su = _setup(scenario, result, traj, float(max_bank_deg))
    N = nodes - 1
    psi0 = None
    if initial_heading_deg is not None:  # on the branch of the plan's own heading
        plan_psi0 = math.radians(float(traj["heading_deg"][0]))
        psi0 = plan_psi0 + math.remainder(math.radians(initial_heading_deg) - plan_psi0,
                                          2.0 * math.pi)
    guess = _initial_guess(su, traj, N, psi0)
    values, stats = _solve(_build(su, N, guess, psi0, _dem_function(scenario)))
    trajectory = _trajectory(su, N, values, scenario.units)
    tf = trajectory["t"][-1]
    miss = math.hypot(trajectory["x"][-1] - (su.target[0] + su.target[2] * tf),
                      trajectory["y"][-1] - (su.target[1] + su.target[3] * tf))
    status = str(stats.get("return_status", "unknown"))
    success = bool(stats.get("success", False))
    active = bool(np.any(np.abs(values["R"]) >= 1.0 - ACTIVE_RTOL))
    message = (f"bank limited to {max_bank_deg:g} deg: "
               + ("the limit is active" if active else "the limit is not reached")
               if success else f"IPOPT did not converge: {status}")
    cost = values["J"]
    return BankLimited(success=success, status=status, message=message, cost=cost,
                       final_time=float(tf), unconstrained_cost=su.unconstrained_cost,
                       limit_cost=cost - su.unconstrained_cost, active=active,
                       max_bank_deg=float(max_bank_deg), miss_distance=float(miss),
                       trajectory=trajectory, nodes=nodes,
                       iterations=int(stats.get("iter_count", -1)),
                       wall_time_s=time.perf_counter() - wall,
                       initial_heading_deg=initial_heading_deg)
