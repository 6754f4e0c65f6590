"""Attitude a planned track needs: gravity in the scenario's units, bank and load factor."""

from __future__ import annotations

import numpy as np

G_M_S2 = 9.80665  # standard gravity
M_PER_FT = 0.3048


def gravity(units: str) -> float:
    """Standard gravity in the scenario's length unit per s^2."""
    return G_M_S2 / M_PER_FT if units == "ft" else G_M_S2


def heading_rate(t, heading_deg, plan=None) -> np.ndarray:
    """d(psi)/dt (rad/s) of the air-relative heading at each sample.

    Differences are taken within one plan (``plan``: the plan index of each sample; a
    re-plan's heading jump is not a turn) and between samples with distinct times.
    """
    t = np.asarray(t, float)
    psi = np.radians(np.asarray(heading_deg, float))
    plan = np.zeros(len(t)) if plan is None else np.asarray(plan, float)
    rate = np.zeros(len(t))
    for p in np.unique(plan):
        k = np.flatnonzero(plan == p)
        tk, pk = t[k], np.unwrap(psi[k])
        ok = np.ones(len(k), dtype=bool)
        ok[1:] = np.diff(tk) > 0
        k, tk, pk = k[ok], tk[ok], pk[ok]
        if len(k) > 1:
            rate[k] = np.gradient(pk, tk)
    return rate


def bank_deg(speed: float, rate, units: str) -> np.ndarray:
    """Bank of a coordinated level turn at airspeed ``speed`` and air-relative heading rate
    ``rate`` (rad/s): phi = atan(V psi_dot / g); positive to the right (heading increasing)."""
    return np.degrees(np.arctan(speed * np.asarray(rate, float) / gravity(units)))


def total_load_factor(vertical, speed: float, rate, units: str) -> np.ndarray:
    """Load factor with the turn: sqrt(n_vertical^2 + (V psi_dot / g)^2)."""
    lateral = speed * np.asarray(rate, float) / gravity(units)
    return np.hypot(np.asarray(vertical, float), lateral)
