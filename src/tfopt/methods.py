"""The names of the solver methods, known without importing the solvers (and numba), and
:func:`get_method`, which imports only the method asked for (the paper's method needs
``scipy.optimize``, a third of a second to import, which ``"auto"`` never uses).

``tfopt.solvers.methods()`` maps each name to its function; a test checks the three agree.
"""

from __future__ import annotations

import importlib

# name -> (module, function) of each method, in the order the command line lists them
_FUNCTIONS = {"auto": ("tfopt.solvers.auto", "solve_auto"),
              "paper": ("tfopt.solvers.paper", "solve_paper")}

METHOD_NAMES = tuple(_FUNCTIONS)


def get_method(name: str):
    """The method called ``name``, importing its module only; unknown names are refused with
    the valid ones (``ValueError``)."""
    if name not in _FUNCTIONS:
        raise ValueError(f"unknown method {name!r}; choose one of: {', '.join(METHOD_NAMES)}")
    module, function = _FUNCTIONS[name]
    return getattr(importlib.import_module(module), function)
