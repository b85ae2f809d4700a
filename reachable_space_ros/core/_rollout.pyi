"""Type stub of the C++ extension core/_rollout.cpp: the compiled rollout kernel behind
core/rollout.py (``build``, ``simulate``; signatures in the .cpp header and core/rollout.py).
"""

from typing import Any

def __getattr__(name: str) -> Any: ...
