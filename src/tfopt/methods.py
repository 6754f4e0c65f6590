"""The names of the solver methods, known without importing the solvers (and numba).

``tfopt.solvers.METHODS`` maps each name to its function; a test checks the two agree.
"""

METHOD_NAMES = ("auto", "paper")
