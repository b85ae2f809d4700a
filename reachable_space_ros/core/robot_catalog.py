"""Where URDFs are found, and the arms of example-robot-data this package is tested on.

- `resolve_urdf_path(path)`: a file path, or a ``package://<package>/<path>`` URI (as in URDF
  mesh names) looked up under the ``share`` directories of the Python environment (the cmeel
  prefix where the example-robot-data wheel installs its robots), of ``AMENT_PREFIX_PATH`` and
  of ``ROS_PACKAGE_PATH``; ModelError when it is not found.
- `CONFIGURED_ROBOTS`: the names the launch files take (``robot:=ur5``): each is the package's
  ``config/<name>.yaml``, which names the robot's URDF (the matrix entries with a config).
- `ROBOT_MATRIX`: every arm of example-robot-data with a chain of >= 5 actuated joints, with the
  end-effector frame to name when its URDF branches (None: the default chain is found alone).
  The robot-matrix tests, the README table and ``benchmarks/bench_robots.py`` read it.
"""
from __future__ import annotations

import os
import site
from dataclasses import dataclass

from .errors import ModelError

__all__ = ["RobotEntry", "ROBOT_MATRIX", "CONFIGURED_ROBOTS", "resolve_urdf_path",
           "share_directories", "EXAMPLE_ROBOT_DATA"]

EXAMPLE_ROBOT_DATA = "package://example-robot-data/robots"


def share_directories() -> list[str]:
    """Directories holding ``<package>/`` folders: the environment's cmeel prefix, then the ROS
    ones (AMENT_PREFIX_PATH/share, ROS_PACKAGE_PATH).
    """
    roots = list(site.getsitepackages()) + [site.getusersitepackages()]
    dirs = [os.path.join(r, "cmeel.prefix", "share") for r in roots]
    dirs += [os.path.join(p, "share") for p in os.environ.get("AMENT_PREFIX_PATH", "").split(
        os.pathsep) if p]
    dirs += [p for p in os.environ.get("ROS_PACKAGE_PATH", "").split(os.pathsep) if p]
    return [d for d in dict.fromkeys(dirs) if os.path.isdir(d)]


def resolve_urdf_path(path: str) -> str:
    """The file behind `path` (a path, or a package:// URI); ModelError if there is none."""
    if not path.startswith("package://"):
        return path
    rest = path[len("package://"):]
    for share in share_directories():
        candidate = os.path.join(share, rest)
        if os.path.isfile(candidate):
            return candidate
    raise ModelError(f"{path} not found under any share directory "
                     "(the Python environment's cmeel prefix, AMENT_PREFIX_PATH, "
                     "ROS_PACKAGE_PATH)")


@dataclass(frozen=True)
class RobotEntry:
    """One arm of the robot matrix."""

    label: str          # the README's name for it
    urdf: str           # package:// URI of its URDF
    tip_frame: str | None = None   # to name where the URDF branches; None: the default tip
    chain: str = "arm"  # what the chain is (README)
    config: str | None = None      # config/<name>.yaml that runs it, if any


def _erd(relative: str) -> str:
    return f"{EXAMPLE_ROBOT_DATA}/{relative}"


ROBOT_MATRIX: tuple[RobotEntry, ...] = (
    RobotEntry("Panda", _erd("panda_description/urdf/panda.urdf"), config="panda"),
    RobotEntry("UR3", _erd("ur_description/urdf/ur3_robot.urdf")),
    RobotEntry("UR3 + gripper", _erd("ur_description/urdf/ur3_gripper.urdf")),
    RobotEntry("UR5", _erd("ur_description/urdf/ur5_robot.urdf"), config="ur5"),
    RobotEntry("UR5 + gripper", _erd("ur_description/urdf/ur5_gripper.urdf")),
    RobotEntry("UR10", _erd("ur_description/urdf/ur10_robot.urdf")),
    RobotEntry("xArm7", _erd("xarm_description/urdf/xarm7.urdf"), config="xarm7"),
    RobotEntry("Z1", _erd("z1_description/urdf/z1.urdf")),
    RobotEntry("SO-100", _erd("so_arm_description/urdf/so100.urdf")),
    RobotEntry("SO-101", _erd("so_arm_description/urdf/so101.urdf")),
    RobotEntry("Kinova j2s6s200", _erd("kinova_description/robots/kinova.urdf"),
               config="kinova"),
    RobotEntry("Tiago", _erd("tiago_description/robots/tiago.urdf"), "arm_tool_link",
               "torso + arm"),
    RobotEntry("Tiago (no hand)", _erd("tiago_description/robots/tiago_no_hand.urdf"),
               "arm_tool_link", "torso + arm"),
    RobotEntry("Tiago dual, left", _erd("tiago_description/robots/tiago_dual.urdf"),
               "arm_left_tool_link", "torso + left arm"),
    RobotEntry("Tiago Pro, left", _erd("tiago_pro_description/robots/tiago_pro.urdf"),
               "arm_left_tool_link", "torso + left arm"),
    RobotEntry("Talos left arm", _erd("talos_data/robots/talos_left_arm.urdf")),
    RobotEntry("Talos, left", _erd("talos_data/robots/talos_reduced.urdf"), "arm_left_7_link",
               "torso + left arm"),
    RobotEntry("Talos, right", _erd("talos_data/robots/talos_full_v2.urdf"),
               "arm_right_7_link", "torso + right arm"),
    RobotEntry("Baxter, left", _erd("baxter_description/urdf/baxter.urdf"), "left_gripper",
               "left arm"),
    RobotEntry("Baxter, right", _erd("baxter_description/urdf/baxter.urdf"), "right_gripper",
               "right arm"),
    RobotEntry("PR2, left", _erd("pr2_description/urdf/pr2.urdf"), "l_gripper_tool_frame",
               "torso + left arm"),
    RobotEntry("PR2, right", _erd("pr2_description/urdf/pr2.urdf"), "r_gripper_tool_frame",
               "torso + right arm"),
    RobotEntry("ANYmal + Kinova", _erd("anymal_b_simple_description/robots/anymal-kinova.urdf"),
               "j2s6s200_end_effector", "arm on the body"),
    RobotEntry("B1 + Z1", _erd("b1_description/urdf/b1-z1.urdf"), "gripperStator",
               "arm on the body"),
    RobotEntry("Centauro, arm 1", _erd("centauro_description/urdf/centauro.urdf"), "arm1_8",
               "torso + arm"),
    RobotEntry("Hextilt flying arm", _erd("hextilt_description/urdf/hextilt_flying_arm_5.urdf")),
    RobotEntry("G1, left", _erd("g1_description/urdf/g1_29dof_rev_1_0.urdf"),
               "left_rubber_hand", "waist + left arm"),
    RobotEntry("iCub, left", _erd("icub_description/robots/icub.urdf"), "l_gripper",
               "torso + left arm"),
    RobotEntry("Romeo, left", _erd("romeo_description/urdf/romeo_small.urdf"), "l_gripper",
               "torso + left arm"),
    RobotEntry("Alex, left", _erd("alex_description/urdf/alex_nub_hands.urdf"),
               "LeftGripperYawLink", "torso + left arm"),
    RobotEntry("Simple humanoid, left",
               _erd("simple_humanoid_description/urdf/simple_humanoid.urdf"), "l_wrist",
               "torso + left arm"),
    RobotEntry("Human model, left", _erd("human_description/robots/human.urdf"), "left_hand",
               "spine + left arm"),
)

#: The names ``robot:=NAME`` of launch/*.launch.py take: config/<name>.yaml of the package.
CONFIGURED_ROBOTS: tuple[str, ...] = tuple(e.config for e in ROBOT_MATRIX if e.config)
