"""Flyability: the vertical profile, the attitude a track needs, and flying plans.

:func:`fly` flies a plan closed-loop in JSBSim (:mod:`tfopt.flight.sim`, guidance laws in
:mod:`tfopt.flight.guidance`) and judges how it was flown.
"""

from tfopt.flight.sim import (
    ENVELOPES,
    Envelope,
    Flight,
    FlightError,
    FlightPlan,
    check_plan,
    fly,
)

__all__ = ["fly", "FlightPlan", "Flight", "FlightError", "Envelope", "ENVELOPES",
           "check_plan"]
