"""Guidance laws for flying a planned path: pure functions of plain numbers and arrays.

Frame and units: ``x`` north, ``y`` east, altitude up, all in metres, speeds in m/s, angles in
radians unless a name says ``_deg``. A positive lateral acceleration or bank turns right
(clockwise seen from above), as a positive JSBSim ``attitude/phi-rad``.

* Lateral: L1 guidance (Park, Deyst and How, "A new nonlinear guidance logic for trajectory
  tracking", AIAA GNC 2004): a reference point on the path at distance L1 ahead, eta the
  angle from the ground velocity to it, ``a_cmd = 2 V^2 sin(eta) / L1``, flown
  as the bank ``phi = atan(a_cmd / g)`` of a level coordinated turn.
* Vertical: a flight-path-angle command on the planned altitude profile h(s) over the
  along-track distance s: the profile's slope looked ahead by the aircraft's response lag,
  plus the altitude error closed with a time constant.
* Speed: throttle from a PI airspeed hold with a climb feed-forward.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from tfopt.flight.kinematics import G_M_S2

L1_SEARCH = 3.0  # the L1 point is looked for within this many L1 along the path


def l1_lateral_accel(eta_rad: float, ground_speed_m_s: float, l1_m: float) -> float:
    """Park-Deyst-How lateral acceleration command ``2 V^2 sin(eta) / L1`` (m/s^2).

    On a circle of radius R with the reference point on the circle (chord L1, so
    ``sin(eta) = L1 / (2 R)``) this is exactly the centripetal ``V^2 / R``.
    """
    return 2.0 * ground_speed_m_s**2 * math.sin(eta_rad) / l1_m


def bank_for_accel(accel_m_s2: float, max_bank_rad: float) -> float:
    """Bank of a level coordinated turn with lateral acceleration ``accel``:
    ``atan(a / g)``, clipped to ``+-max_bank_rad``."""
    return min(max(math.atan(accel_m_s2 / G_M_S2), -max_bank_rad), max_bank_rad)


def eta_to(vx_m_s: float, vy_m_s: float, dx_m: float, dy_m: float) -> float:
    """Signed angle (rad) from the ground velocity (vx, vy) to the vector (dx, dy); positive
    when the vector lies to the right (clockwise, x north and y east)."""
    return math.atan2(vx_m_s * dy_m - vy_m_s * dx_m, vx_m_s * dx_m + vy_m_s * dy_m)


def l1_length(period_s: float, damping: float, ground_speed_m_s: float) -> float:
    """L1 from a tracking period and damping, ``L1 = damping * period * V / pi`` (ArduPilot's
    NAVL1_PERIOD / NAVL1_DAMPING parametrisation of Park et al.'s linearised loop)."""
    return damping * period_s * ground_speed_m_s / math.pi


@dataclass(frozen=True)
class Path:
    """A planned path as a polyline with its along-track distance and profiles.

    ``s`` is the cumulative horizontal distance (m) at the vertices ``x``, ``y``;
    ``altitude`` and ``t`` are the planned altitude (m) and time (s) there. Build it with
    :meth:`from_samples`, which drops repeated points (a pop-up re-plan repeats one).
    """

    x: np.ndarray
    y: np.ndarray
    s: np.ndarray
    altitude: np.ndarray
    t: np.ndarray

    @classmethod
    def from_samples(cls, t, x, y, altitude) -> Path:
        t, x, y, h = (np.asarray(a, dtype=float) for a in (t, x, y, altitude))
        ds = np.hypot(np.diff(x), np.diff(y))
        keep = np.concatenate([[True], ds > 1e-6])
        x, y, h, t = x[keep], y[keep], h[keep], t[keep]
        if x.size < 2:
            raise ValueError("the path needs two distinct points")
        s = np.concatenate([[0.0], np.cumsum(np.hypot(np.diff(x), np.diff(y)))])
        return cls(x, y, s, h, t)

    @property
    def length_m(self) -> float:
        return float(self.s[-1])

    def point_at(self, s_m: float) -> tuple[float, float]:
        """The point at along-track distance ``s`` (beyond either end: along the end segment
        extended)."""
        i = min(max(int(np.searchsorted(self.s, s_m)) - 1, 0), self.s.size - 2)
        f = (s_m - self.s[i]) / (self.s[i + 1] - self.s[i])
        return (self.x[i] + f * (self.x[i + 1] - self.x[i]),
                self.y[i] + f * (self.y[i + 1] - self.y[i]))

    def altitude_at(self, s_m: float) -> float:
        """Planned altitude at ``s`` (held at the end values beyond the path)."""
        return float(np.interp(s_m, self.s, self.altitude))

    def slope_at(self, s_m: float, half_window_m: float) -> float:
        """Planned climb gradient dh/ds at ``s``, a central difference over +-half_window
        (smooths a profile sampled from a DEM)."""
        return (self.altitude_at(s_m + half_window_m)
                - self.altitude_at(s_m - half_window_m)) / (2.0 * half_window_m)

    def nearest(self, x_m: float, y_m: float, s_from_m: float,
                search_m: float) -> tuple[float, float]:
        """``(s, cross_track)`` of the point of the path nearest to (x, y) among the segments
        within ``[s_from - search, s_from + search]``; ``cross_track`` > 0 right of the path.

        The first and last segments are extended beyond the path's ends, so past the end ``s``
        grows beyond :attr:`length_m`.
        """
        n = self.s.size - 1
        i0 = max(int(np.searchsorted(self.s, s_from_m - search_m)) - 1, 0)
        i1 = min(int(np.searchsorted(self.s, s_from_m + search_m)) + 1, n)
        x0, y0 = self.x[i0:i1], self.y[i0:i1]
        ex, ey = self.x[i0 + 1:i1 + 1] - x0, self.y[i0 + 1:i1 + 1] - y0
        seg = self.s[i0 + 1:i1 + 1] - self.s[i0:i1]
        f = ((x_m - x0) * ex + (y_m - y0) * ey) / (seg * seg)
        lo = np.zeros_like(f)
        hi = np.ones_like(f)
        if i0 == 0:
            lo[0] = -np.inf
        if i1 == n:
            hi[-1] = np.inf
        f = np.clip(f, lo, hi)
        px, py = x0 + f * ex, y0 + f * ey
        d2 = (x_m - px) ** 2 + (y_m - py) ** 2
        k = int(np.argmin(d2))
        cross = (ex[k] * (y_m - y0[k]) - ey[k] * (x_m - x0[k])) / seg[k]
        return float(self.s[i0 + k] + f[k] * seg[k]), float(cross)

    def l1_point(self, x_m: float, y_m: float, s_near_m: float,
                 l1_m: float) -> tuple[float, float]:
        """The L1 reference point: the first point of the path beyond ``s_near`` at distance
        ``l1`` from (x, y) (Park et al. 2004); when the whole path ahead is nearer than that
        (past the end: the last segment extended), or the aircraft is more than L1 from the
        path, the point ``l1`` ahead of ``s_near`` along the path."""
        n = self.s.size
        i = max(int(np.searchsorted(self.s, s_near_m, side="right")), 1)  # first ahead
        j = min(int(np.searchsorted(self.s, s_near_m + L1_SEARCH * l1_m)) + 1, n)
        vx, vy = self.x[i:j], self.y[i:j]
        beyond = np.flatnonzero((vx - x_m) ** 2 + (vy - y_m) ** 2 >= l1_m * l1_m)
        if beyond.size:
            k = i + int(beyond[0])
            ax, ay = self.point_at(max(s_near_m, self.s[k - 1]))
            bx, by = self.x[k], self.y[k]
        elif j == n:  # near the end: the last segment, extended far enough
            ax, ay = self.point_at(max(s_near_m, self.s[-2]))
            ex, ey = self.x[-1] - self.x[-2], self.y[-1] - self.y[-2]
            e = math.hypot(ex, ey)
            bx, by = ax + ex / e * 2.0 * l1_m, ay + ey / e * 2.0 * l1_m
        else:  # the path curls within L1 of the aircraft: aim L1 along it
            return self.point_at(s_near_m + l1_m)
        # |a + u (b - a) - p| = L1 for u in [0, 1], the root beyond the start
        dx, dy = bx - ax, by - ay
        rx, ry = ax - x_m, ay - y_m
        qa, qb, qc = dx * dx + dy * dy, 2.0 * (rx * dx + ry * dy), rx * rx + ry * ry - l1_m**2
        disc = qb * qb - 4.0 * qa * qc
        if qc > 0.0 or disc < 0.0:  # farther than L1 from the path: aim L1 along it
            return self.point_at(s_near_m + l1_m)
        u = (-qb + math.sqrt(disc)) / (2.0 * qa)
        return ax + u * dx, ay + u * dy


def flight_path_command(altitude_m: float, planned_altitude_m: float,
                        planned_gradient: float, airspeed_m_s: float, time_constant_s: float,
                        max_climb_rad: float, max_descent_rad: float) -> float:
    """Flight-path angle command (rad): the planned climb gradient (looked ahead by the
    caller) plus the altitude error closed in ``time_constant_s``,
    ``gamma = atan(dh/ds) + (h_plan - h) / (V tau)``, clipped to
    ``[-max_descent, max_climb]``."""
    gamma = math.atan(planned_gradient) + (planned_altitude_m - altitude_m) / (
        airspeed_m_s * time_constant_s)
    return min(max(gamma, -max_descent_rad), max_climb_rad)


def pi_step(error: float, integral: float, kp: float, ki: float, dt_s: float,
            bias: float, lo: float, hi: float) -> tuple[float, float]:
    """One step of a PI controller with output limits and conditional integration (the
    integral freezes while the output is saturated in the error's direction).

    Returns ``(output, new integral)``; ``output = clip(bias + kp e + ki integral)``.
    """
    trial = integral + error * dt_s
    raw = bias + kp * error + ki * trial
    if (raw > hi and error > 0.0) or (raw < lo and error < 0.0):
        trial = integral
        raw = bias + kp * error + ki * trial
    return float(min(max(raw, lo), hi)), trial


def throttle_command(airspeed_cmd_m_s: float, airspeed_m_s: float, integral: float,
                     gamma_cmd_rad: float, dt_s: float, trim_throttle: float,
                     kp_per_m_s: float, ki_per_m: float,
                     climb_per_rad: float) -> tuple[float, float]:
    """Airspeed hold: PI on the airspeed error about the trimmed throttle, plus
    ``climb_per_rad * gamma_cmd`` (a climb needs power before the speed decays).
    Returns ``(throttle in [0, 1], new integral)``."""
    return pi_step(airspeed_cmd_m_s - airspeed_m_s, integral, kp_per_m_s, ki_per_m, dt_s,
                   trim_throttle + climb_per_rad * gamma_cmd_rad, 0.0, 1.0)


def backlash_inverse(desired: float, output: float, width: float) -> tuple[float, float]:
    """The input that brings a backlash of total ``width`` to ``desired``, and its new output.

    The backlash is JSBSim's actuator hysteresis (``FGActuator::Hysteresis``): the output
    holds until the input moves ``width / 2`` past it, then follows at that distance. Leading
    the desired value by ``width / 2`` in the direction of motion moves the output to it at
    once; otherwise a loop through the backlash settles into a limit cycle. ``output`` is the
    backlash's present output (its state).
    """
    if desired > output:
        return desired + 0.5 * width, desired
    if desired < output:
        return desired - 0.5 * width, desired
    return desired, output
