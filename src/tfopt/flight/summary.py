"""What a flown track asks of the aircraft: the columns and summary a result carries.

With vertical limits in the scenario (``[vehicle]`` clearance, min_clearance, climb, dive,
load factor) the trajectory gains ``altitude`` (above the DEM's datum), ``agl`` (above the raw
ground), ``flight_path_deg`` and ``load_factor``; always ``bank_deg``, the bank of a
coordinated turn flying the track (from the air-relative heading rate, so the wind is in it).
"""

from __future__ import annotations

import numpy as np

from tfopt.flight import kinematics
from tfopt.flight.profile import limits_for, vertical_profile

BANK_RTOL = 1e-6  # the recomputed bank's finite-difference error, relative


def flyability(scenario, traj: dict) -> tuple[dict, dict]:
    """``(columns, summary)`` for a flown trajectory (result arrays ``t, x, y,
    heading_deg[, plan]``) of ``scenario``."""
    v = scenario.vehicle
    rate = kinematics.heading_rate(traj["t"], traj["heading_deg"], traj.get("plan"))
    bank = kinematics.bank_deg(v.speed, rate, scenario.units)
    columns = {"bank_deg": bank}
    summary = {"max_bank_deg": float(np.abs(bank).max()) if len(bank) else 0.0}
    if v.max_bank_deg is not None:
        # beyond the finite-difference error of the recomputed bank (1e-6 relative)
        summary["bank_limit_exceeded"] = bool(summary["max_bank_deg"]
                                              > v.max_bank_deg * (1.0 + BANK_RTOL))
    if not v.vertical_limits_given:
        return columns, summary
    from tfopt.scenario.ground import raw_ground

    lim = limits_for(v, scenario.units)
    profile = vertical_profile(raw_ground(scenario), traj["t"], traj["x"], traj["y"], v.speed,
                               lim)
    k = profile.index
    columns.update(altitude=profile.altitude[k], agl=profile.agl[k],
                   flight_path_deg=profile.flight_path_deg[k],
                   load_factor=kinematics.total_load_factor(profile.load_factor[k], v.speed,
                                                            rate, scenario.units))
    summary.update(clearance=lim.clearance, min_clearance=lim.min_clearance,
                   min_clearance_checked=profile.min_clearance_bound,
                   max_climb_deg=float(profile.flight_path_deg.max()),
                   max_dive_deg=float(-profile.flight_path_deg.min()),
                   load_factor_range=[float(columns["load_factor"].min()),
                                      float(columns["load_factor"].max())],
                   active={**profile.active})
    return columns, summary
