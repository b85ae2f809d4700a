"""Type stub of the native module core._clip (core/_clip_module.c over core/_clip.c): the exact
clipping by planes; callers in core/clipping.py.
"""

from typing import Any

def clip_cutting(V: Any, A: Any, b: Any, tol: float, idx: Any) -> int: ...
def clip_mesh(HA: Any, Hb: Any, c: Any, merge_tol: float, V: Any, T: Any, TF: Any,
              K: Any) -> tuple[int, int, int, int, float]: ...
def clip_witnesses(Vh: Any, Wh: Any, Fn: Any, Fo: Any, Th: Any, TFh: Any, X: Any,
                   out: Any) -> None: ...
