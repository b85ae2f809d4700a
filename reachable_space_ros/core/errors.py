"""The one error base of the package.

Every error raised on purpose by `reachable_space_ros` (a bad robot model, a bad parameter, an
unreadable bag, ...) derives from `ReachableSpaceError`, so a caller that wants "any error of
ours" catches one class. Each concrete class keeps the built-in base it had (`ValueError` for bad
input, `RuntimeError` for a failing resource) for callers that catch those. The concrete classes
live next to the code that raises them (`ModelError` in core/robot_model.py, `ConfigError` in
app/config.py, `BagError` in bag/bagio.py, ...).
"""
from __future__ import annotations


class ReachableSpaceError(Exception):
    """Base of every error the package raises on purpose: one line of text for the user."""


__all__ = ["ReachableSpaceError"]
