"""Flyability: the vertical profile, the attitude a track needs, and flying plans.

:func:`fly` flies a plan closed-loop in JSBSim (:mod:`tfopt.flight.sim`, guidance laws in
:mod:`tfopt.flight.guidance`) and judges how it was flown. The names below load
:mod:`tfopt.flight.sim` on first use, so that a solve, which only needs the profile and the
kinematics, does not import the simulator's module.
"""

__all__ = ["fly", "FlightPlan", "Flight", "FlightError", "Envelope", "ENVELOPES",
           "check_plan"]


def __getattr__(name):
    if name in __all__:
        from tfopt.flight import sim

        return getattr(sim, name)
    raise AttributeError(f"module 'tfopt.flight' has no attribute {name!r}")


def __dir__():
    return sorted(__all__)
