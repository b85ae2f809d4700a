"""Reachable-space core: robot model, state terms, formulation, ICHM, hulls, polytopes.

Pure numpy/scipy/pinocchio (never rclpy). Typical use::

    from reachable_space_ros.core import RobotModel, ReachableSpaceComputer
    poly = ReachableSpaceComputer(RobotModel.panda()).compute(q, dq)

The names below are imported on first use (PEP 562), so importing a light module of the core
(e.g. ``core.errors``, the error base every layer derives from) does not load Pinocchio, SciPy
and the C extension: a bag tool or the CLI starts in a fraction of a second.
"""
from __future__ import annotations

import importlib
from typing import Any

# public name -> the module of the core that defines it
_EXPORTS: dict[str, str] = {
    **dict.fromkeys(("CartesianLimits", "FRANKA_PANDA_CARTESIAN", "cube_polytope"), "cube"),
    "ReachableSpaceError": "errors",
    **dict.fromkeys(("HullError", "HullGeometry", "convex_hull"), "hull"),
    **dict.fromkeys(("IchmResult", "iterative_convex_hull"), "ichm"),
    **dict.fromkeys(("LinkSpec", "Segment", "arm_links"), "link_envelope"),
    **dict.fromkeys(("PlaneError", "Planes"), "planes"),
    **dict.fromkeys(("Polytope", "Status"), "polytope"),
    **dict.fromkeys(("EMPTY_LIMITS", "EMPTY_PLANES", "OptionsError", "ReachableSpaceComputer",
                     "ReachableSpaceOptions"), "reachable_space"),
    **dict.fromkeys(("JointLimits", "LinkBox", "ModelError", "Payload", "RobotModel"),
                    "robot_model"),
    **dict.fromkeys(("DynamicsTerms", "PointTerms", "StateError", "StateEvaluator", "x_star"),
                    "state_terms"),
}

__all__ = list(_EXPORTS)


def __getattr__(name: str) -> Any:
    module = _EXPORTS.get(name)
    if module is None:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    value = getattr(importlib.import_module(f".{module}", __name__), name)
    globals()[name] = value  # later look-ups skip this function
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(__all__))
