"""The one error base of the package.

Every error raised on purpose by `reachable_space_ros` (a bad robot model, a bad parameter, an
unreadable bag, ...) derives from `ReachableSpaceError`, so a caller that wants "any error of
ours" catches one class. Each concrete class keeps the built-in base it had (`ValueError` for bad
input, `RuntimeError` for a failing resource) for callers that catch those. The concrete classes
live next to the code that raises them (`ConfigError` in app/config.py, `BagError` in
bag/bagio.py, ...), but `ModelError`, which the four robot-model modules raise
(core/robot_model.py, urdf_source.py, frames.py, robot_catalog.py): it lives here so that they
need not import one another for it (core/robot_model.py hands it on).
"""
from __future__ import annotations


class ReachableSpaceError(Exception):
    """Base of every error the package raises on purpose: one line of text for the user."""


class ModelError(ReachableSpaceError, ValueError):
    """The robot description, the joint selection, the limits or the payload are unusable."""


__all__ = ["ReachableSpaceError", "ModelError"]
