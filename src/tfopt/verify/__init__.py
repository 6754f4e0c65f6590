"""Independent checks of optimality: an indirect extremal is only a candidate until a direct
transcription or a fine global grid search agrees with its cost.

Pontryagin's conditions are necessary, not sufficient, and the shooting method finds only the
extremals its scan brackets. Two verifiers share nothing with it but the physics kernels
(:mod:`tfopt.core`):

* :func:`grid_search` (:mod:`tfopt.verify.grid`): a *global* search. Dijkstra's algorithm on
  a fine square lattice with a wide stencil (32 or 48 directions) over a box around the start
  and the target; each edge is a straight segment flown at airspeed V in the wind (and on
  the terrain's tangent plane for the tangent EOM), costed by Simpson's rule. Its answer is a
  flyable path, so its cost bounds the optimum from above, within the lattice's
  discretisation error (under 1 % at the defaults). It cannot be fooled into a local optimum,
  and it is the natural seed for the direct method. Static problems only (fixed target, no
  moving threats).
* :func:`direct_transcription` (:mod:`tfopt.verify.direct`): a *local* but accurate check.
  Hermite-Simpson collocation of the same problem (states x, y, control psi, free final time,
  moving targets and moving threats allowed) solved by SLSQP with exact derivatives. Fourth
  order: its cost converges with the mesh (:func:`direct_refine`) to many digits, and where it
  starts near the global optimum (from the grid path) it must agree with the indirect cost.
* :func:`sparse_transcription` (:mod:`tfopt.verify.sparse`): the same collocation at scale
  (hundreds to thousands of knots, for routes of tens of kilometres), solved by IPOPT through
  CasADi with exact derivatives, the DEM as one B-spline.
* :func:`timed_reference` (:mod:`tfopt.verify.timed`): where the target or threats move, the
  sparse collocation from grid seeds chosen from the problem alone (grid paths to the target's
  positions at and after the still-air intercept, blind to the moving threats and with them
  frozen where they meet the blind path); the cheapest that converges.

A typical check::

    grid = grid_search(problem)
    direct = direct_refine(problem, grid.path, nodes=(40, 80, 160))[-1]
    assert abs(direct.cost - indirect.cost) <= 1e-3 * indirect.cost
"""

from tfopt.verify.direct import DirectResult, direct_refine, direct_transcription
from tfopt.verify.grid import GridResult, grid_search
from tfopt.verify.sparse import sparse_refine, sparse_transcription
from tfopt.verify.timed import timed_reference

__all__ = ["DirectResult", "GridResult", "direct_refine", "direct_transcription",
           "grid_search", "sparse_refine", "sparse_transcription", "timed_reference"]
