"""Type stub of the native module core._outer (core/_outer_module.c over core/_outer.c): the
outer bound's arc covers and convex hulls; callers in core/outer.py.
"""

from typing import Any

def outer_cover(S: Any, axis: Any, lo: float, hi: float, m: int, R: Any, t: Any,
                out: Any) -> int: ...
def outer_hull(P: Any, mesh: bool, merge_tol: float, vidx: Any, T: Any, TF: Any, N: Any,
               O: Any) -> tuple[int, int, int, int, float]: ...
def outer_support(V: Any, D: Any, b: Any) -> None: ...
