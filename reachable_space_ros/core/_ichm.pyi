"""Type stub of the native module core._ichm (core/_ichm_module.c over core/_ichm.c): the C ICHM
(``ichm``) on core._simplex Solvers, the hull mesh (``hull_mesh``), their named results and the
ICHM_* outcome codes; callers in core/ichm.py and core/hull.py.
"""

from typing import Any

ICHM_CONVERGED: int
ICHM_ROUND_CAP: int
ICHM_LP_CAP: int
ICHM_TIME_CAP: int
ICHM_DEGENERATE: int
ICHM_LP_FAILURE: int
ICHM_HULL_FAILURE: int
ICHM_NO_MEMORY: int
ICHM_UNCERTIFIED: int

class IchmResult(tuple[Any, ...]):
    __match_args__: tuple[str, ...]
    status: int
    rounds: int
    lp_count: int
    max_gap: float
    nv: int
    nf: int
    nq: int
    nk: int
    volume: float
    V: bytearray
    W: bytearray
    T: bytearray
    N: bytearray
    E: bytearray
    gap: bytearray
    Q: bytearray
    Qv: bytearray
    Fn: bytearray
    Fo: bytearray
    TF: bytearray

class HullMeshResult(tuple[Any, ...]):
    __match_args__: tuple[str, ...]
    status: int
    nv: int
    nf: int
    nk: int
    volume: float
    V: bytearray
    src: bytearray
    T: bytearray
    N: bytearray
    Fn: bytearray
    Fo: bytearray
    TF: bytearray

def ichm(solvers: Any, P: Any, o: Any, D0: Any, tolerance: float, flat_tolerance: float,
         merge_tolerance: float, max_rounds: int, max_lps: int, time_limit: float,
         bound: Any = None, check_mesh: bool = True, cuts: Any = None) -> IchmResult: ...
def hull_mesh(points: Any, flat_tolerance: float, merge_tolerance: float) -> HullMeshResult: ...
