"""Type stub of the native module core._terms (core/_terms_module.c over core/_terms.c): the
linear model's per-state arithmetic; callers in core/state_terms.py and core/formulation.py.
"""

from typing import Any

BOX_CONFLICT: int
ZERO_FEASIBLE: int
H_FINITE: int

def point(H: Any, Jl: Any, v: Any, a: Any, p: Any, dq: Any, horizon: float, out: Any) -> None: ...
def constraints(M: Any, tau_d: Any, q: Any, dq: Any, lim: Any, horizon: float,
                out: Any) -> int: ...
