"""Type stub of the native module core._simplex (core/_simplex_module.c over core/_simplex.c):
the dense bounded simplex ``Solver`` and its status codes; callers in core/lp_backends.py.
"""

from typing import Any

OPTIMAL: int
INFEASIBLE: int
UNBOUNDED: int
ITERATION_LIMIT: int
NUMERICAL: int
ERROR: int
FEASIBILITY_TOLERANCE: float

class Solver:
    feasible: bool
    status: int
    n: int
    m: int
    rows: int
    phase1_value: float
    pivots: int
    restarts: int
    max_iter: int
    def __init__(self, lower: Any, upper: Any, G: Any, h: Any, max_iter: int = 0) -> None: ...
    def maximize_into(self, C: Any, Y: Any, values: Any, status: Any,
                      reorder: bool = True) -> int: ...
    def reset(self) -> None: ...
    def active_rows(self) -> tuple[int, ...]: ...
