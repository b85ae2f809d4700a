"""Type stub of the C extension core/_simplex.c (+ core/_ichm.c): the dense bounded simplex
(``Solver``), the C ICHM (``ichm``) and the hull mesh check (``hull_mesh``); see their callers in
core/lp_backends.py, core/ichm.py and core/hull.py for the signatures.
"""

from typing import Any

def __getattr__(name: str) -> Any: ...
