"""Reachable-space core: robot model, state terms, formulation, ICHM, hulls, polytopes.

Pure numpy/scipy/pinocchio (never rclpy). Typical use::

    from reachable_space_ros.core import RobotModel, ReachableSpaceComputer
    poly = ReachableSpaceComputer(RobotModel.panda()).compute(q, dq)
"""
from .cube import FRANKA_PANDA_CARTESIAN, CartesianLimits, cube_polytope
from .errors import ReachableSpaceError
from .hull import HullError, HullGeometry, convex_hull
from .ichm import IchmResult, iterative_convex_hull
from .link_envelope import LinkSpec, Segment, arm_links
from .planes import PlaneError, Planes
from .polytope import Polytope, Status
from .reachable_space import (
    EMPTY_LIMITS,
    EMPTY_PLANES,
    OptionsError,
    ReachableSpaceComputer,
    ReachableSpaceOptions,
)
from .robot_model import JointLimits, LinkBox, ModelError, Payload, RobotModel
from .state_terms import DynamicsTerms, PointTerms, StateError, StateEvaluator, x_star

__all__ = [
    "CartesianLimits", "FRANKA_PANDA_CARTESIAN", "cube_polytope",
    "ReachableSpaceError",
    "HullError", "HullGeometry", "convex_hull",
    "IchmResult", "iterative_convex_hull",
    "LinkSpec", "Segment", "arm_links",
    "PlaneError", "Planes",
    "Polytope", "Status",
    "EMPTY_LIMITS", "EMPTY_PLANES", "OptionsError", "ReachableSpaceComputer",
    "ReachableSpaceOptions",
    "JointLimits", "LinkBox", "ModelError", "Payload", "RobotModel",
    "DynamicsTerms", "PointTerms", "StateError", "StateEvaluator", "x_star",
]
