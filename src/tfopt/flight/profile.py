"""The vertical profile along a planned ground track, and the attitude the track needs.

The paper's plan is a ground track; the vehicle flies it at a set ``clearance`` above the
ground, never below ``min_clearance`` above the **raw** ground (:mod:`tfopt.scenario.ground`),
within its climb and dive angles and its load factor. Over stations ``i`` along the track (times
``t_i`` from the plan, so the ground speed is the plan's) the altitude ``h`` solves the linear
program

    minimise    sum_i w_i |h_i - z_i - clearance|
    subject to  h_i >= top_i + min_clearance
                -V tan(dive) <= (h_{i+1} - h_i) / dt_i <= V tan(climb)
                (n_min - 1) g <= hdd_i <= (n_max - 1) g

where ``z_i`` is the raw ground at station i, ``top_i`` an upper bound of the raw ground on the
two legs next to it (so the straight legs between stations keep ``min_clearance`` exactly, not
only the stations), ``w_i`` the station's share of the track length and ``hdd_i`` the second
divided difference of h in time. The climb limit applies to the flight-path angle in the air
mass, tan(gamma) = hdot / V at the constant horizontal airspeed V of the reduced-order model;
the load factor is the small-angle one of the vertical plane, n = 1 + hdd / g. Solved by
scipy's HiGHS; without climb, dive and load-factor limits the solution is the closed form
h_i = max(z_i + clearance, top_i + min_clearance).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from tfopt.flight.kinematics import gravity

DEFAULT_CLEARANCE_M = 30.0  # the set clearance when neither scenario nor caller gives one
DEFAULT_MIN_CLEARANCE_FRACTION = 0.5  # of the clearance, when no min_clearance is given
ROUND_OFF = 1e-9  # relative margin above the floor
# HiGHS primal feasibility (default 1e-7): rows of second differences carry 1/dt^2 ~ 25,
# so the default let hdd exceed the load-factor limit by 1.6e-6 m/s^2; 1e-10 keeps it < 1e-8
LP_FEASIBILITY = 1e-10
MAX_STATIONS = 200_000  # beyond this the station spacing grows (memory of the LP)


class ProfileError(ValueError):
    """The limits cannot be met (or are not valid); the message says which."""


@dataclass(frozen=True)
class Limits:
    """Vertical limits, lengths in scenario units; ``None``: unlimited."""

    clearance: float
    min_clearance: float
    max_climb_deg: float | None = None
    max_dive_deg: float | None = None
    load_factor: tuple[float, float] | None = None

    def __post_init__(self):
        if not (math.isfinite(self.clearance) and self.clearance >= 0):
            raise ProfileError(f"clearance {self.clearance:g}: must be finite and >= 0")
        if not (0 <= self.min_clearance <= self.clearance):
            raise ProfileError(f"min_clearance {self.min_clearance:g}: must be between 0 "
                               f"and the clearance {self.clearance:g}")
        for name in ("max_climb_deg", "max_dive_deg"):
            v = getattr(self, name)
            if v is not None and not 0 < v < 90:
                raise ProfileError(f"{name} {v:g}: must be in (0, 90)")
        if self.load_factor is not None:
            lo, hi = self.load_factor
            if not lo < 1 < hi:
                raise ProfileError(f"load_factor [{lo:g}, {hi:g}]: needs n_min < 1 < n_max")

    @property
    def coupled(self) -> bool:
        """Whether any limit couples neighbouring stations (then the LP is needed)."""
        return (self.max_climb_deg is not None or self.max_dive_deg is not None
                or self.load_factor is not None)


def limits_for(vehicle, units: str, clearance: float | None = None,
               min_clearance: float | None = None) -> Limits:
    """The vertical limits of a scenario's ``vehicle`` (scenario units), ``clearance`` and
    ``min_clearance`` overriding its own; defaults :data:`DEFAULT_CLEARANCE_M` and
    :data:`DEFAULT_MIN_CLEARANCE_FRACTION` of the clearance. The one place these defaults
    are applied (the solve's profile, every export, the flight's AGL flag)."""
    m = 0.3048 if units == "ft" else 1.0
    if clearance is None:
        clearance = (vehicle.clearance if vehicle.clearance is not None
                     else DEFAULT_CLEARANCE_M / m)
    if min_clearance is None:
        min_clearance = (DEFAULT_MIN_CLEARANCE_FRACTION * clearance
                         if vehicle.min_clearance is None
                         else min(vehicle.min_clearance, clearance))
    if min_clearance > clearance:
        raise ProfileError(f"min_clearance {min_clearance:g}: exceeds the clearance "
                           f"{clearance:g} ({units})")
    return Limits(clearance, min_clearance, vehicle.max_climb_deg, vehicle.max_dive_deg,
                  vehicle.load_factor)


@dataclass(frozen=True, eq=False)
class Profile:
    """The altitude at stations along the track (scenario units, above the DEM's datum).

    ``index`` maps each sample of the track given to its station. ``min_clearance_bound`` is
    a lower bound of the clearance over the raw ground on the whole polyline of stations
    (altitude linear between them), ``active`` says which limits bind somewhere.
    """

    t: np.ndarray
    x: np.ndarray
    y: np.ndarray
    altitude: np.ndarray
    ground: np.ndarray
    index: np.ndarray
    min_clearance_bound: float
    flight_path_deg: np.ndarray
    load_factor: np.ndarray
    active: dict
    where: tuple  # (sample, next sample, fraction) of each station: see interpolate()

    @property
    def agl(self) -> np.ndarray:
        return self.altitude - self.ground


def stations(t, x, y, spacing: float):
    """Stations along the track: every sample (consecutive repeats merged), and points
    between samples so that no two stations are more than ``spacing`` apart.

    Returns ``(t, x, y, index, u)``: ``index[k]`` is the station of sample k, and a station
    between samples j and j + 1 lies at fraction ``u`` of that leg (for interpolating other
    columns: see :func:`interpolate`).
    """
    t, x, y = (np.asarray(a, float) for a in (t, x, y))
    moved = np.ones(len(x), dtype=bool)
    moved[1:] = (np.diff(x) != 0) | (np.diff(y) != 0)
    keep = np.flatnonzero(moved)
    owner = np.cumsum(moved) - 1  # sample k -> kept sample
    leg = np.hypot(np.diff(x[keep]), np.diff(y[keep]))
    n = np.maximum(1, np.ceil(leg / spacing)).astype(np.int64) if math.isfinite(spacing) \
        else np.ones(len(leg), dtype=np.int64)
    starts = np.concatenate([[0], np.cumsum(n)])  # station of each kept sample
    j = np.repeat(np.arange(len(leg)), n)
    u = (np.arange(len(j)) - np.repeat(starts[:-1], n)) / np.repeat(n, n)
    j, u = np.append(j, max(len(keep) - 2, 0)), np.append(u, 1.0 if len(leg) else 0.0)
    src = keep[j]
    nxt = keep[np.minimum(j + 1, len(keep) - 1)]

    def at(col):
        return col[src] + u * (col[nxt] - col[src])

    return at(t), at(x), at(y), starts[owner], (src, nxt, u)


def interpolate(column, where) -> np.ndarray:
    """A track column (one value per sample) at the stations of :func:`stations`."""
    src, nxt, u = where
    column = np.asarray(column, float)
    return column[src] + u * (column[nxt] - column[src])


def vertical_profile(ground, t, x, y, speed: float, limits: Limits,
                     spacing: float | None = None) -> Profile:
    """The altitude profile along the track ``(t, x, y)`` over ``ground`` (a
    :class:`~tfopt.scenario.ground.RawGround`) for airspeed ``speed``; see the module docstring."""
    if spacing is None:
        spacing = ground.step()
    length = float(np.hypot(np.diff(x), np.diff(y)).sum())
    if math.isfinite(spacing) and length / spacing > MAX_STATIONS:
        spacing = length / MAX_STATIONS
    ts, xs, ys, index, where = stations(t, x, y, spacing)
    z = ground.height(xs, ys)
    if len(xs) > 1:
        legs = ground.along(xs[:-1], ys[:-1], xs[1:], ys[1:])
        top_leg = legs.upper()
        top = np.maximum(np.append(top_leg, -np.inf), np.insert(top_leg, 0, -np.inf))
    else:
        legs, top = None, z.copy()
    # a margin of round-off, so that the check of the legs (same bounds) cannot fail by 1 ulp
    floor = top + limits.min_clearance + ROUND_OFF * (1.0 + np.abs(top))
    if limits.coupled and len(xs) > 2:
        h = _solve_lp(ts, xs, ys, z, floor, speed, limits, ground.units)
    else:
        h = np.maximum(z + limits.clearance, floor)
    bound = float(legs.min_clearance(h[:-1], h[1:])[0].min()) if legs is not None \
        else float(h[0] - z[0])
    gamma, n = _vertical_attitude(ts, h, speed, ground.units)
    eps = 1e-6 * max(1.0, limits.clearance)
    active = {
        "min_clearance": bool(np.any(h <= floor + eps) and np.any(floor > z + limits.clearance)),
        "max_climb_deg": limits.max_climb_deg is not None
        and bool(np.nanmax(gamma) >= limits.max_climb_deg - 1e-3),
        "max_dive_deg": limits.max_dive_deg is not None
        and bool(-np.nanmin(gamma) >= limits.max_dive_deg - 1e-3),
        "load_factor": limits.load_factor is not None
        and bool(np.nanmax(n) >= limits.load_factor[1] - 1e-3
                 or np.nanmin(n) <= limits.load_factor[0] + 1e-3),
    }
    return Profile(ts, xs, ys, h, z, index, bound, gamma, n, active, where)


def _solve_lp(t, x, y, z, floor, speed, limits: Limits, units) -> np.ndarray:
    from scipy.optimize import linprog
    from scipy.sparse import coo_array, hstack, identity, vstack

    n = len(t)
    g = gravity(units)
    dt = np.diff(t)
    if np.any(dt <= 0):
        raise ProfileError("the track's times do not increase between stations")
    leg = np.hypot(np.diff(x), np.diff(y))
    w = np.zeros(n)
    w[:-1] += leg / 2
    w[1:] += leg / 2
    w = np.maximum(w, 1e-9 * max(leg.sum(), 1.0))
    c_set = z + limits.clearance
    # variables [h (n), e (n)]; e_i >= |h_i - c_set_i|
    eye = identity(n, format="csr")
    rows = [hstack([eye, -eye]), hstack([-eye, -eye])]
    rhs = [c_set, -c_set]
    k = np.arange(n - 1)
    diff = coo_array((np.concatenate([-1 / dt, 1 / dt]),
                      (np.concatenate([k, k]), np.concatenate([k, k + 1]))), shape=(n - 1, n))
    zeros1 = coo_array((n - 1, n))
    if limits.max_climb_deg is not None:
        rows.append(hstack([diff, zeros1]))
        rhs.append(np.full(n - 1, speed * math.tan(math.radians(limits.max_climb_deg))))
    if limits.max_dive_deg is not None:
        rows.append(hstack([-diff, zeros1]))
        rhs.append(np.full(n - 1, speed * math.tan(math.radians(limits.max_dive_deg))))
    if limits.load_factor is not None:
        i = np.arange(1, n - 1)
        span = 0.5 * (dt[:-1] + dt[1:])
        a, c = 1 / (dt[:-1] * span), 1 / (dt[1:] * span)
        second = coo_array((np.concatenate([a, -(a + c), c]),
                            (np.tile(i - 1, 3), np.concatenate([i - 1, i, i + 1]))),
                           shape=(n - 2, n))
        zeros2 = coo_array((n - 2, n))
        lo, hi = limits.load_factor
        rows += [hstack([second, zeros2]), hstack([-second, zeros2])]
        rhs += [np.full(n - 2, (hi - 1) * g), np.full(n - 2, (1 - lo) * g)]
    cost = np.concatenate([np.zeros(n), w / w.sum()])
    bounds = np.column_stack([np.concatenate([floor, np.zeros(n)]),
                              np.full(2 * n, np.inf)])
    # HiGHS without presolve: 10-20 % faster on these banded LPs (benchmarks/profile.py)
    res = linprog(cost, A_ub=vstack(rows, format="csr"), b_ub=np.concatenate(rhs),
                  bounds=bounds, method="highs",
                  options={"presolve": False, "primal_feasibility_tolerance": LP_FEASIBILITY})
    if res.status != 0:
        raise ProfileError(f"the vertical-profile LP failed: {res.message}")
    h = res.x[:n]
    return np.maximum(h, floor)  # HiGHS's feasibility tolerance (1e-7) below the floor


def _vertical_attitude(t, h, speed, units) -> tuple[np.ndarray, np.ndarray]:
    """Flight-path angle (deg, in the air mass) and vertical load factor at the stations."""
    g = gravity(units)
    n = len(t)
    if n < 2:
        return np.zeros(n), np.ones(n)
    dt = np.diff(t)
    rate = np.diff(h) / dt
    hdot = np.empty(n)
    hdot[0], hdot[-1] = rate[0], rate[-1]
    hdot[1:-1] = (rate[:-1] * dt[1:] + rate[1:] * dt[:-1]) / (dt[:-1] + dt[1:])
    hdd = np.zeros(n)
    if n > 2:
        hdd[1:-1] = 2 * (rate[1:] - rate[:-1]) / (dt[:-1] + dt[1:])
        hdd[0], hdd[-1] = hdd[1], hdd[-2]
    return np.degrees(np.arctan(hdot / speed)), 1.0 + hdd / g
