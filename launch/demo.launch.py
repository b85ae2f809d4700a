"""Launch the live picture (ROS 2 Jazzy): the robot, its reachable space, rviz2.

    ros2 launch reachable_space_ros demo.launch.py
    ros2 launch reachable_space_ros demo.launch.py robot:=/path/to/arm.urdf \
        params_file:=/path/to/arm.yaml use_rviz:=false

Starts robot_state_publisher with the robot's URDF (/robot_description, /tf), a simulated robot
publishing joint_states (`reachable-space simulate`, unless simulate:=false: then bring your
own joint_states), reachable_space_node, and rviz2 with config/reachable_space.rviz.

Arguments:
  robot        "panda" (example-robot-data's Franka Panda, the default) or a URDF file path;
               the node computes on the same URDF.
  params_file  ROS 2 parameter file of reachable_space_node; default: config/panda.yaml.
  use_rviz     start rviz2 with config/reachable_space.rviz (default true).
  simulate     start the simulated Panda publishing joint_states (default true).
"""
import os

from ament_index_python.packages import get_package_share_directory
from launch.actions import DeclareLaunchArgument, ExecuteProcess, OpaqueFunction
from launch.conditions import IfCondition
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node

from launch import LaunchDescription

PACKAGE = "reachable_space_ros"
EXECUTABLE = "reachable_space_node"
CLI = "reachable-space"
DEFAULT_ROBOT = "panda"


def _urdf_path(robot: str) -> str:
    if robot == DEFAULT_ROBOT:
        from reachable_space_ros.core.robot_model import panda_urdf_path

        return panda_urdf_path()
    return os.path.abspath(os.path.expanduser(robot))


def _robot_nodes(context, *args, **kwargs):
    """robot_state_publisher and the node on the URDF named by the robot argument."""
    robot = LaunchConfiguration("robot").perform(context)
    urdf = _urdf_path(robot)
    with open(urdf, encoding="utf8") as f:
        description = f.read()
    node_params = [LaunchConfiguration("params_file")]
    if robot != DEFAULT_ROBOT:
        node_params.append({"robot.urdf_path": urdf})
    return [
        Node(package="robot_state_publisher", executable="robot_state_publisher",
             name="robot_state_publisher", output="screen",
             parameters=[{"robot_description": description}]),
        Node(package=PACKAGE, executable=EXECUTABLE, name=EXECUTABLE, output="screen",
             emulate_tty=True, parameters=node_params),
    ]


def generate_launch_description() -> LaunchDescription:
    share = get_package_share_directory(PACKAGE)
    default_params = os.path.join(share, "config", "panda.yaml")
    rviz_config = os.path.join(share, "config", "reachable_space.rviz")
    return LaunchDescription([
        DeclareLaunchArgument("robot", default_value=DEFAULT_ROBOT,
                              description='"panda" or the path of a URDF file'),
        DeclareLaunchArgument("params_file", default_value=default_params,
                              description="ROS 2 parameter file of reachable_space_node"),
        DeclareLaunchArgument("use_rviz", default_value="true",
                              description="start rviz2 with config/reachable_space.rviz"),
        DeclareLaunchArgument("simulate", default_value="true",
                              description="start the simulated Panda publishing joint_states"),
        OpaqueFunction(function=_robot_nodes),
        # The CLI parses its own arguments (no --ros-args): started as `ros2 run` would.
        ExecuteProcess(cmd=["ros2", "run", PACKAGE, CLI, "simulate"], output="screen",
                       condition=IfCondition(LaunchConfiguration("simulate"))),
        Node(package="rviz2", executable="rviz2", name="rviz2", arguments=["-d", rviz_config],
             output="screen", condition=IfCondition(LaunchConfiguration("use_rviz"))),
    ])
