"""The command line, the only user of click: ``tfopt solve | plot | export | sweep | reproduce``.

Exit status of every command (:mod:`tfopt.cli.common`): 0 done, 1 no converged solution (the
result is still written), 2 bad input or an output that cannot be written (nothing written),
130 interrupted.
"""

from tfopt.cli.main import main

__all__ = ["main"]
