"""A plan the aircraft can fly: the same optimal control problem with the bank limited.

tfopt's plans are reduced-order extremals: the heading ``psi`` turns at whatever rate the
optimum asks, so a plan may need more bank than the aircraft has (15-31 deg on the paper's
examples). :func:`bank_limited` re-solves one plan's problem with the heading a state and its
rate ``r`` the control, bounded by the bank limit ``phi_max`` of a coordinated level turn
(``phi = atan(V r / g)``, :func:`tfopt.flight.kinematics.bank_deg`):

    x' = V a1 + u(x, y),   y' = V a2 + v(x, y),   psi' = r,   |r| <= g tan(phi_max) / V,

with ``a = (cos psi, sin psi)`` for the simplified EOM and ``a = M(f_x, f_y) (cos psi, sin
psi)`` for the tangent-plane one (:mod:`tfopt.core.eom`; there ``psi`` is the heading in
the tangent plane and ``r`` its rate, as :mod:`tfopt.flight.kinematics` reads the bank).
It minimises the same ``J = integral (1 - K) + K g(x, y, t) dt`` (g = terrain + threat
penalty) over a free final time, from the plan's first sample (its time ``t0`` and position;
its heading too when ``initial_heading_deg`` is given) to the target where it is at arrival,
with the threats known at ``t0``.

Transcription (separated Hermite-Simpson, as :mod:`tfopt.verify.direct`, here in CasADi and
solved by IPOPT): a uniform mesh of ``N = nodes - 1`` intervals of normalised time, the
flight time free; states ``(x, y, psi)`` at the knots and the interval midpoints, the control
at the knots and linear in between (its midpoint value the mean of the knots'). With a linear
control the heading is exactly quadratic on each interval, so bounding the control at the
knots (simple bounds, met exactly) bounds the turn rate at every instant, and every
difference quotient of the heading samples with it. Positions follow the Hermite-Simpson
scheme, the cost its Simpson rule. The fields are written again in CasADi symbolics from the
same :class:`~tfopt.core.fields.FieldArrays` (hills, moving threats, affine wind,
vortices with the same core); a DEM goes through ``casadi.interpolant('bspline')`` over the
samples of tfopt's own spline (read back from its pieces), the same not-a-knot
interpolating spline as tfopt's ``RectBivariateSpline(s=0)`` (J recomputed with tfopt's
kernels agrees to 1e-12). The NLP is
compiled once per structure (EOM, mesh, numbers of hills, threats and vortices, DEM): start,
target, fields' values and the limit are its parameters, so a call after each plan reuses it.

Accuracy, measured with the default mesh (121 knots): a limit that does not bind leaves J
equal to the unconstrained extremal's within 5e-10 relative (the hill, the hill in a
circulating wind on the tangent plane), 4e-8 (the moving target) and 6e-9 (the Jacksboro DEM,
370 knots); Dubins' turn-then-straight length (the bound switching off inside an interval) is
met within 2.1e-7 relative. The cost converges about as ``nodes^-3`` through such a switch.
Where the bound switches on or off, the bank of the one or two samples before the switch can
oscillate (a step of the true control inside an interval, which a linear control cannot
follow); it stays within the limit.

The solve is local. It starts from the plan's own path (resampled; with an imposed heading,
turned from it to the plan's at the full rate), and with an imposed heading also from
Dubins' two turn-then-straight paths (turn right first or left first: the choice a local
solver cannot make); the cheapest converged solution is returned. A tighter limit admits
fewer paths, so the optimal J rises monotonically as the limit tightens; a local solution
can miss that when the tighter problem's basin differs (``info`` lists every start's cost).
"""

from __future__ import annotations

import functools
import math
import time
from dataclasses import dataclass, field
from types import SimpleNamespace
from typing import NamedTuple

import casadi as ca
import numpy as np

from tfopt.core import symbolic
from tfopt.core.eom import EOM_SIMPLIFIED
from tfopt.core.fields import FieldArrays, heights, make_fields
from tfopt.flight import kinematics
from tfopt.scenario import model

DEFAULT_NODES = 121  # knots at least; the accuracy note above was measured with it
INTERVALS_PER_FEATURE = 8  # ... and more on long paths: intervals per narrowest field feature
MIN_NODES = 5
# the limit is active where |r| comes within this fraction of r_max: where it barely binds
# (the cost hardly feels it), the interior-point solution keeps a gap of a few 0.1 % from it
ACTIVE_RTOL = 1e-2
MIN_DURATION = 1e-3  # a lower bound of the flight time, in units of distance / V
DUBINS_ITERATIONS = 8  # fixed-point steps for where a Dubins start meets a moving target
GRID_ATOL = 1e-9  # of the DEM's extent: breakpoints on the regular grid
TIE_RTOL = 1e-9  # starts whose costs agree this closely found the same plan
SOLVER_CACHE = 16  # compiled NLPs kept, one per structure (EOM, mesh, field counts, DEM)
# IPOPT relaxes bounds by 1e-8 while it iterates; honor_original_bounds (off by default since
# 3.14) puts the final point back inside them, so the limit holds exactly
IPOPT_OPTIONS = {"ipopt.print_level": 0, "ipopt.sb": "yes", "print_time": False,
                 "ipopt.max_iter": 3000, "ipopt.tol": 1e-10,
                 "ipopt.honor_original_bounds": "yes", "record_time": True}
TRAJECTORY_COLUMNS = ("t", "x", "y", "heading_deg", "running_cost", "bank_deg")


@dataclass
class BankLimited:
    """The bank-limited plan (see the module docstring).

    ``trajectory``: arrays ``t, x, y, heading_deg, running_cost, bank_deg`` at the mesh's
    knots and midpoints (``2 nodes - 1`` samples; the heading is quadratic and the turn rate
    linear between knots). ``cost`` is its J, ``unconstrained_cost`` the plan's and
    ``limit_cost`` their difference (what the limit costs, within the transcription's
    accuracy). ``active``: the turn rate comes within :data:`ACTIVE_RTOL` of the limit's
    somewhere (the limit binds there, or nearly). ``success``, ``status`` (IPOPT's return
    status) and ``message`` describe the chosen start's solve; ``info`` lists every start.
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
    peak_bank_deg: float  # the largest bank the plan flies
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


# -- the fields as CasADi parameters (the formulas: tfopt.core.symbolic) ---------------------
class Counts(NamedTuple):
    """How many hills, threats and vortices a field has: the shape of its parameters."""

    hills: int
    threats: int
    vortices: int

    @classmethod
    def of(cls, fld: FieldArrays) -> Counts:
        return cls(fld.hills.shape[0], fld.threats.shape[0], fld.vortices.shape[0])

    @property
    def size(self) -> int:
        return 2 + 1 + 4 * self.hills + 6 * self.threats + 6 + 5 * self.vortices


def field_parameters(V: float, K: float, fld: FieldArrays) -> np.ndarray:
    """``[V, K, base, hills, threats, wind_affine, vortices]`` (tables row by row): the
    parameter vector :func:`point_function` takes (the DEM is not in it)."""
    return np.concatenate([[V, K], fld.base, fld.hills.ravel(), fld.threats.ravel(),
                           fld.wind_affine, fld.vortices.ravel()]).astype(float)


def _split(p, counts: Counts):
    """The symbolic parameter vector cut as :func:`field_parameters` packs it."""
    def rows(start, n, width):  # lists of scalars, as the table rows unpack
        return [[p[start + width * i + k] for k in range(width)] for i in range(n)]

    pos = 3 + 4 * counts.hills
    hills = rows(3, counts.hills, 4)
    threats = rows(pos, counts.threats, 6)
    pos += 6 * counts.threats
    wind = p[pos:pos + 6]
    vortices = rows(pos + 6, counts.vortices, 5)
    return p[0], p[1], p[2], hills, threats, wind, vortices


def _fields(base, hills, threats, wind, vortices) -> SimpleNamespace:
    """The symbolic parameters laid out as :class:`FieldArrays` rows, for
    :mod:`tfopt.core.symbolic` (the one CasADi copy of the fields' formulas)."""
    return SimpleNamespace(base=[base], hills=hills, threats=threats,
                           wind_affine=[wind[i] for i in range(6)], vortices=vortices)


def point_function(eom: int, counts: Counts) -> ca.Function:
    """``(x, y, psi, t, p, dem) -> (x', y', L)``: the EOM's ground velocity and the running
    cost at one point, ``p`` from :func:`field_parameters` (fields of ``counts``' shape) and
    ``dem`` the DEM's ``[height, d/dx, d/dy]`` there (zeros without a DEM; see
    :meth:`_Grid.function`), added to the analytic terrain. An SX function: the DEM's spline,
    which has no SX form, stays outside it.
    """
    x, y, psi, t = (ca.SX.sym(n) for n in ("x", "y", "psi", "t"))
    p, dem = ca.SX.sym("p", counts.size), ca.SX.sym("dem", 3)
    V, K, base, hills, threats, wind, vortices = _split(p, counts)
    fld = _fields(base, hills, threats, wind, vortices)
    analytic = symbolic.terrain_height(ca, x, y, fld)
    f = analytic + dem[0]
    fx = fy = None
    if eom != EOM_SIMPLIFIED:
        grad = ca.jacobian(analytic, ca.vertcat(x, y))
        fx, fy = grad[0] + dem[1], grad[1] + dem[2]
    u, v = symbolic.wind(ca, x, y, fld)
    xdot, ydot = symbolic.velocity(ca, eom, V, psi, fx, fy, u, v)
    L = 1.0 - K + K * (f + symbolic.threat_penalty(ca, x, y, t, fld))
    return ca.Function("point", [x, y, psi, t, p, dem], [xdot, ydot, L])


@dataclass(frozen=True)
class _Grid:
    """A DEM's samples (north, east, heights) as hashable bytes: a key of the solver cache."""

    north: bytes
    east: bytes
    z: bytes

    @classmethod
    def of(cls, fld: FieldArrays) -> _Grid | None:
        """The samples tfopt's DEM spline interpolates, read back from its pieces (so that
        the interpolant is the kernels' surface, however the planning region was cut); None
        without a DEM. A not-a-knot spline through n regular samples has breakpoints at all
        of them but the second and the last but one, and takes the sample values there."""
        if fld.dem is None:
            return None
        axes = []
        for breaks in fld.dem[:2]:
            samples = np.linspace(breaks[0], breaks[-1], breaks.size + 2)
            if breaks.size > 2 and not np.allclose(breaks[1:-1], samples[2:-2],
                                                   rtol=0.0, atol=GRID_ATOL * np.ptp(breaks)):
                raise ValueError("the DEM's spline is not on a regular grid")
            axes.append(samples)
        north, east = axes
        n, e = np.meshgrid(north, east, indexing="ij")
        z = heights(n.ravel(), e.ravel(), make_fields(dem=fld.dem)).reshape(n.shape)
        return cls(*(np.ascontiguousarray(a, float).tobytes() for a in (north, east, z)))

    def function(self) -> ca.Function:
        """``(x, y) -> [height, d/dx, d/dy]`` (MX) of ``casadi.interpolant('bspline')``
        through the samples: the not-a-knot cubic interpolating spline, the one
        ``RectBivariateSpline(s=0)`` fits."""
        north, east = np.frombuffer(self.north), np.frombuffer(self.east)
        z = np.frombuffer(self.z).reshape(north.size, east.size)
        spline = ca.interpolant("dem", "bspline", [north, east], z.ravel(order="F"))
        xy = ca.MX.sym("xy", 2)
        height = spline(xy)
        return ca.Function("dem", [xy], [ca.vertcat(height, ca.jacobian(height, xy).T)])


# -- the problem of one plan -------------------------------------------------------------------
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

    def parameters(self) -> np.ndarray:
        """The NLP's parameters: :func:`field_parameters`, then ``t0, x0, y0, D, Tref,
        rate_max, J_ref`` and the target ``[x0, y0, vx, vy]``."""
        return np.concatenate([field_parameters(self.V, self.K, self.fields),
                               [self.t0, self.x0, self.y0, self.D, self.Tref, self.rate_max,
                                max(self.unconstrained_cost, 1e-300)], self.target])


def _check(scenario, result, max_bank_deg, initial_heading_deg, nodes) -> dict:
    """The plan's trajectory, after refusing what cannot be solved (ValueError)."""
    try:
        inside = 0.0 < float(max_bank_deg) < 90.0
    except (TypeError, ValueError):
        inside = False
    if not inside:
        raise ValueError(f"max_bank_deg: {max_bank_deg!r} must lie strictly between 0 and 90")
    if initial_heading_deg is not None and not math.isfinite(initial_heading_deg):
        raise ValueError(f"initial_heading_deg: {initial_heading_deg!r} must be finite")
    if nodes is not None and nodes < MIN_NODES:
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


def default_nodes(scenario, duration_s: float) -> int:
    """:data:`DEFAULT_NODES`, or more on a path longer than :data:`INTERVALS_PER_FEATURE`
    intervals per narrowest field feature (:func:`tfopt.scenario.model.feature_length`) allow."""
    feature = model.feature_length(scenario)
    intervals = INTERVALS_PER_FEATURE * scenario.vehicle.speed * duration_s / feature
    return max(DEFAULT_NODES, int(math.ceil(intervals)) + 1)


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


def _dubins_guess(su: _Setup, N: int, psi0: float, sense: int):
    """A start that turns at the full rate with ``sense`` (+1: heading increasing) from
    ``psi0``, then flies straight to the target (Dubins' CS path in still air over flat
    ground; a moving target where that path meets it): ``(x, y, psi, r, T)`` as
    :func:`_initial_guess`, or None if the target lies inside that turn circle."""
    R = su.V / su.rate_max
    z0 = complex(su.x0, su.y0)
    centre = z0 + 1j * sense * R * complex(math.cos(psi0), math.sin(psi0))
    T = su.duration
    for _ in range(DUBINS_ITERATIONS):  # where the path meets a moving target
        q = complex(*(su.target[:2] + su.target[2:] * (su.t0 + T))) - centre
        if abs(q) <= R:
            return None
        ell = math.sqrt(abs(q) ** 2 - R * R)
        psi_t = math.atan2(q.imag, q.real) + sense * math.atan2(R, ell)
        theta = (sense * (psi_t - psi0)) % (2.0 * math.pi)
        T = (R * theta + ell) / su.V
    t = T * np.linspace(0.0, 1.0, 2 * N + 1)
    turning = t < R * theta / su.V
    psi = np.where(turning, psi0 + sense * su.rate_max * t, psi0 + sense * theta)
    z = np.where(turning, centre - 1j * sense * R * np.exp(1j * psi),
                 centre - 1j * sense * R * np.exp(1j * psi[-1])
                 + su.V * (t - R * theta / su.V) * np.exp(1j * psi[-1]))
    rate = np.where(turning, sense * su.rate_max, 0.0)
    return z.real, z.imag, psi, rate[::2], T


# -- the NLP ------------------------------------------------------------------------------------
def _control_matrix(N: int) -> np.ndarray:
    """(2N + 1, N + 1): the control at knots and midpoints from the knots' (linear between)."""
    m = np.zeros((2 * N + 1, N + 1))
    m[0::2, :] = np.eye(N + 1)
    m[1::2, :-1] += 0.5 * np.eye(N + 1)[:-1, :-1]
    m[1::2, 1:] += 0.5 * np.eye(N + 1)[1:, 1:]
    return m


def _layout(N: int) -> dict[str, slice]:
    """Where each unknown sits in the NLP's vector: X = (x - x0) / D, Y = (y - y0) / D and
    psi at the 2N + 1 knots and midpoints, R = r / r_max at the N + 1 knots, T / Tref."""
    n = 2 * N + 1
    return {"X": slice(0, n), "Y": slice(n, 2 * n), "P": slice(2 * n, 3 * n),
            "R": slice(3 * n, 3 * n + N + 1), "Ts": slice(3 * n + N + 1, 3 * n + N + 2)}


def _bounds(su: _Setup, N: int, psi0):
    """Bounds of the unknowns: the start, the heading when given, |R| <= 1, T > 0, the DEM's
    box (all simple bounds, which IPOPT's final point meets exactly)."""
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


class _Structure(NamedTuple):
    """What fixes the NLP's graph; everything else is a parameter (a key of the cache)."""

    eom: int
    N: int
    counts: Counts
    grid: _Grid | None


@dataclass
class _Compiled:
    solver: ca.Function
    read: ca.Function  # (w, q) -> (X, Y, P, R, T, L, J)
    n_g: int


def _hermite_simpson(Z, Fk, Fm, h):
    """Separated Hermite-Simpson defects of one state: ``Z`` at the 2N + 1 knots and
    midpoints, its rate ``Fk`` at the knots and ``Fm`` at the midpoints, interval ``h``."""
    Zk, Zm = Z[0::2], Z[1::2]
    return [Zm - 0.5 * (Zk[:-1] + Zk[1:]) - h / 8 * (Fk[:-1] - Fk[1:]),
            Zk[1:] - Zk[:-1] - h / 6 * (Fk[:-1] + 4 * Fm + Fk[1:])]


@functools.lru_cache(maxsize=SOLVER_CACHE)
def _compiled(structure: _Structure) -> _Compiled:
    """The scaled NLP of the module docstring as an IPOPT solver over unknowns ``w``
    (:func:`_layout`) and parameters ``q`` (:meth:`_Setup.parameters`)."""
    eom, N, counts, grid = structure
    sym = ca.MX if grid is not None else ca.SX
    lay = _layout(N)
    w, q = sym.sym("w", lay["Ts"].stop), sym.sym("q", counts.size + 11)
    X, Y, P, R, Ts = (w[lay[k]] for k in ("X", "Y", "P", "R", "Ts"))
    V = q[0]
    t0, x0, y0, D, Tref, rate_max, Jref, tx, ty, tvx, tvy = (q[counts.size + i]
                                                            for i in range(11))
    T = Ts * Tref
    ts = t0 + T * np.linspace(0.0, 1.0, 2 * N + 1)
    xs, ys = (x0 + D * X).T, (y0 + D * Y).T
    dem = ca.DM.zeros(3) if grid is None else grid.function().map(2 * N + 1)(ca.vertcat(xs, ys))
    point = point_function(eom, counts).map(2 * N + 1)
    F1, F2, L = (v.T for v in point(xs, ys, P.T, ts.T, q[:counts.size], dem))
    h = Ts / N
    omega = Tref * rate_max  # the largest turn in one unit of scaled time
    g = ca.vertcat(*_hermite_simpson(X, F1[0::2] / V, F1[1::2] / V, h),
                   *_hermite_simpson(Y, F2[0::2] / V, F2[1::2] / V, h),
                   *_hermite_simpson(P, omega * R, omega * 0.5 * (R[:-1] + R[1:]), h),
                   (x0 + D * X[-1] - tx - tvx * (t0 + T)) / D,
                   (y0 + D * Y[-1] - ty - tvy * (t0 + T)) / D)
    Lk = L[0::2]  # (casadi reads a slice with a step and a negative stop wrongly)
    J = Tref * h / 6 * ca.sum1(Lk[:-1] + 4 * L[1::2] + Lk[1:])
    solver = ca.nlpsol("bank", "ipopt", {"x": w, "p": q, "f": J / Jref, "g": g},
                       IPOPT_OPTIONS)
    read = ca.Function("read", [w, q], [X, Y, P, R, T, L, J])
    return _Compiled(solver, read, int(g.numel()))


def _solve(compiled: _Compiled, su: _Setup, N: int, guess, psi0):
    """IPOPT's solution (its last iterate when it fails): ``(values, stats)``."""
    gx, gy, gpsi, grate, gT = guess
    w0 = np.concatenate([(gx - su.x0) / su.D, (gy - su.y0) / su.D, gpsi,
                         grate / su.rate_max, [gT / su.Tref]])
    lbw, ubw = _bounds(su, N, psi0)
    q = su.parameters()
    zeros = np.zeros(compiled.n_g)
    sol = compiled.solver(x0=np.clip(w0, lbw, ubw), p=q, lbx=lbw, ubx=ubw, lbg=zeros,
                          ubg=zeros)
    out = compiled.read(sol["x"], q)
    values = {k: np.asarray(v, float).ravel() for k, v in zip("X Y P R T L J".split(), out,
                                                             strict=True)}
    values["T"] = float(values["T"][0])
    values["J"] = float(values["J"][0])
    return values, compiled.solver.stats()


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


def _starts(su: _Setup, traj, N: int, psi0):
    """Initial guesses: the plan resampled; with an imposed heading also Dubins' two turns
    (which way to turn first is the choice a local solver cannot make)."""
    starts = [("plan", _initial_guess(su, traj, N, psi0))]
    if psi0 is not None:
        for sense, label in ((1, "dubins right"), (-1, "dubins left")):
            guess = _dubins_guess(su, N, psi0, sense)
            if guess is not None:
                starts.append((label, guess))
    return starts


def _best(runs):
    """The cheapest converged run (the earliest of those equal to rounding), else the first
    (the plan's start)."""
    done = [r for r in runs if r[2].get("success", False)]
    if not done:
        return runs[0]
    cheapest = min(r[1]["J"] for r in done)
    return next(r for r in done if r[1]["J"] <= cheapest + TIE_RTOL * abs(cheapest))


def _result(su: _Setup, N: int, values, stats, units: str, max_bank_deg) -> BankLimited:
    trajectory = _trajectory(su, N, values, units)
    tf = float(trajectory["t"][-1])
    miss = math.hypot(trajectory["x"][-1] - (su.target[0] + su.target[2] * tf),
                      trajectory["y"][-1] - (su.target[1] + su.target[3] * tf))
    status = str(stats.get("return_status", "unknown"))
    success = bool(stats.get("success", False))
    active = bool(np.any(np.abs(values["R"]) >= 1.0 - ACTIVE_RTOL))
    if success:
        message = (f"bank limited to {max_bank_deg:g} deg: the limit "
                   + ("is active" if active else "is not reached"))
    else:
        message = f"IPOPT did not converge: {status}"
    cost = values["J"]
    return BankLimited(success=success, status=status, message=message, cost=cost,
                       final_time=tf, unconstrained_cost=su.unconstrained_cost,
                       limit_cost=cost - su.unconstrained_cost, active=active,
                       max_bank_deg=float(max_bank_deg),
                       peak_bank_deg=float(np.abs(trajectory["bank_deg"]).max()),
                       miss_distance=float(miss), trajectory=trajectory, nodes=N + 1,
                       iterations=int(stats.get("iter_count", -1)), wall_time_s=math.nan)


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
        Knots of the uniform mesh (default :func:`default_nodes`).

    Returns
    -------
    BankLimited
        The cheapest converged start's solution; ``success`` false (IPOPT's status in
        ``status`` and ``message``) when no start converged, the arrays then the last
        iterate from the plan's start.

    Raises
    ------
    ValueError
        A limit outside (0, 90) deg, a non-finite heading, fewer than :data:`MIN_NODES`
        knots, a result without a trajectory or with several plans.
    """
    wall = time.perf_counter()
    traj = _check(scenario, result, max_bank_deg, initial_heading_deg, nodes)
    su = _setup(scenario, result, traj, float(max_bank_deg))
    nodes = default_nodes(scenario, su.duration) if nodes is None else int(nodes)
    N = nodes - 1
    psi0 = None
    if initial_heading_deg is not None:  # on the branch of the plan's own heading
        plan_psi0 = math.radians(float(traj["heading_deg"][0]))
        psi0 = plan_psi0 + math.remainder(math.radians(initial_heading_deg) - plan_psi0,
                                          2.0 * math.pi)
    compiled = _compiled(_Structure(su.eom, N, Counts.of(su.fields), _Grid.of(su.fields)))
    runs = []
    for label, guess in _starts(su, traj, N, psi0):
        values, stats = _solve(compiled, su, N, guess, psi0)
        runs.append((label, values, dict(stats)))
    label, values, stats = _best(runs)
    out = _result(su, N, values, stats, scenario.units, max_bank_deg)
    out.initial_heading_deg = initial_heading_deg
    out.info = {"start": label, "starts": [
        {"start": lb, "status": str(st.get("return_status")), "cost": v["J"]}
        for lb, v, st in runs]}
    out.wall_time_s = time.perf_counter() - wall
    return out
