"""Named columns: what each number in a state, a trajectory row and a batch summary is.

The compiled kernels pass plain arrays; these names say where each quantity sits, so that
callers read ``rows[:, ROW.J]`` rather than a bare index.
"""

from __future__ import annotations

STATUS_ARRIVED = 0
STATUS_TIMEOUT = 1
STATUS_SINGULAR = 2
STATUS_OUTSIDE = 3
STATUS_MESSAGES = {
    STATUS_ARRIVED: "reached its closest approach to the target",
    STATUS_TIMEOUT: "found no closest approach to the target before the time limit",
    STATUS_SINGULAR: "left the domain of the reduced formulation (wind not slower than the "
    "airspeed along the heading, or a singular costate)",
    STATUS_OUTSIDE: "left the terrain's domain",
}
NSTATE = 5
# columns of a batch summary row
SUMMARY_COLUMNS = ("status", "final_time", "miss", "h_error", "J", "H_final", "psi_final")
# passes of the target followed as separate arrival branches
BRANCHES = 3
