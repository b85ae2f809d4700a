"""Launch the live picture (ROS 2 Jazzy): the robot, its reachable space, rviz2.

    ros2 launch reachable_space_ros demo.launch.py
    ros2 launch reachable_space_ros demo.launch.py robot:=ur5
    ros2 launch reachable_space_ros demo.launch.py robot:=/path/to/arm.urdf \
        params_file:=/path/to/arm.yaml use_rviz:=false

Starts robot_state_publisher with the robot's URDF (/robot_description, /tf), joint_states (the
simulated Panda, `reachable-space simulate`, for the Panda; joint_state_publisher for another
robot; nothing with simulate:=false: then bring your own), reachable_space_node, and rviz2 with
config/reachable_space.rviz.

Arguments:
  robot        a name of the package's config/<robot>.yaml (panda, ur5, xarm7, kinova: as
               reachable_space.launch.py; that file names the URDF) or a URDF file path; the
               node computes on the same URDF.  Default: panda.
  params_file  ROS 2 parameter file of reachable_space_node; default: config/<robot>.yaml
               (config/panda.yaml for a URDF path).
  use_rviz     start rviz2 with config/reachable_space.rviz (default true).
  simulate     publish joint_states (default true): the simulated Panda, or
               joint_state_publisher for another robot.
"""
import os

from ament_index_python.packages import get_package_share_directory
from launch.actions import DeclareLaunchArgument, ExecuteProcess, OpaqueFunction
from launch.conditions import IfCondition
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node

from launch import LaunchDescription
from reachable_space_ros.core.robot_catalog import CONFIGURED_ROBOTS

PACKAGE = "reachable_space_ros"
EXECUTABLE = "reachable_space_node"
CLI = "reachable-space"
DEFAULT_ROBOT = "panda"
SIMULATED_ROBOT = "panda"  # the robot `reachable-space simulate` drives


def _robot_files(robot: str, params_file: str, share: str) -> tuple[str, str, dict]:
    """(URDF path, parameter file, parameter overrides) of the robot argument: a config name
    (its config/<robot>.yaml names the URDF) or a URDF path (the node is told it)."""
    from reachable_space_ros.app.config import NodeConfig
    from reachable_space_ros.ros.robot_tf import urdf_path

    if robot in CONFIGURED_ROBOTS:
        params = params_file or os.path.join(share, "config", f"{robot}.yaml")
        return urdf_path(NodeConfig.from_yaml(params)), params, {}
    urdf = os.path.abspath(os.path.expanduser(robot))
    params = params_file or os.path.join(share, "config", f"{DEFAULT_ROBOT}.yaml")
    return urdf, params, {"robot.urdf_path": urdf}


def _robot_nodes(context, *args, **kwargs):
    """robot_state_publisher, joint_states and the node on the robot named by the robot
    argument."""
    share = get_package_share_directory(PACKAGE)
    robot = LaunchConfiguration("robot").perform(context)
    urdf, params, overrides = _robot_files(
        robot, LaunchConfiguration("params_file").perform(context), share)
    with open(urdf, encoding="utf8") as f:
        description = f.read()
    simulate = IfCondition(LaunchConfiguration("simulate"))
    if robot == SIMULATED_ROBOT:
        # The CLI parses its own arguments (no --ros-args): started as `ros2 run` would.
        joint_states = ExecuteProcess(cmd=["ros2", "run", PACKAGE, CLI, "simulate"],
                                      output="screen", condition=simulate)
    else:
        joint_states = Node(package="joint_state_publisher", executable="joint_state_publisher",
                            name="joint_state_publisher", output="screen", condition=simulate,
                            parameters=[{"robot_description": description}])
    return [
        Node(package="robot_state_publisher", executable="robot_state_publisher",
             name="robot_state_publisher", output="screen",
             parameters=[{"robot_description": description}]),
        Node(package=PACKAGE, executable=EXECUTABLE, name=EXECUTABLE, output="screen",
             emulate_tty=True, parameters=[params, overrides] if overrides else [params]),
        joint_states,
    ]


def generate_launch_description() -> LaunchDescription:
    share = get_package_share_directory(PACKAGE)
    rviz_config = os.path.join(share, "config", "reachable_space.rviz")
    return LaunchDescription([
        DeclareLaunchArgument("robot", default_value=DEFAULT_ROBOT,
                              description=f"{', '.join(CONFIGURED_ROBOTS)} "
                                          "(config/<robot>.yaml) or the path of a URDF file"),
        DeclareLaunchArgument("params_file", default_value="",
                              description="ROS 2 parameter file of reachable_space_node "
                                          "(default: config/<robot>.yaml)"),
        DeclareLaunchArgument("use_rviz", default_value="true",
                              description="start rviz2 with config/reachable_space.rviz"),
        DeclareLaunchArgument("simulate", default_value="true",
                              description="publish joint_states: the simulated Panda, or "
                                          "joint_state_publisher for another robot"),
        OpaqueFunction(function=_robot_nodes),
        Node(package="rviz2", executable="rviz2", name="rviz2", arguments=["-d", rviz_config],
             output="screen", condition=IfCondition(LaunchConfiguration("use_rviz"))),
    ])
