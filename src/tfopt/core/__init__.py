"""The numerical core: compiled fields, equations of motion, the optimality system and shooting.

Everything here is a function of plain floats and arrays, compiled by numba where hot; it
imports nothing else from tfopt (not the scenario, the solvers, the results, the outputs or
the command line), as ``tests/test_layout.py`` checks.

- :mod:`~tfopt.core.jit`, :mod:`~tfopt.core.arrays`, :mod:`~tfopt.core.spline`,
  :mod:`~tfopt.core.fields`: terrain, threats and wind as packed arrays and their kernels.
- :mod:`~tfopt.core.eom`: the two equations of motion (tangent plane, level plane).
- :mod:`~tfopt.core.optimality`: the costates, the optimal heading and the reduced system.
- :mod:`~tfopt.core.layout`: named columns of states, rows and summaries.
- :mod:`~tfopt.core.shooting`: RK4 integration of extremals to their closest approaches.
- :mod:`~tfopt.core.paths`: straight legs, the two-leg bound, flown heading schedules.
- :mod:`~tfopt.core.pieces`, :mod:`~tfopt.core.symbolic`: the same fields as polynomial pieces
  and as CasADi expressions, for the transcriptions.
"""
