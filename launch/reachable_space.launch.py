"""Launch reachable_space_node (ROS 2 Jazzy).

    ros2 launch reachable_space_ros reachable_space.launch.py                # the Panda
    ros2 launch reachable_space_ros reachable_space.launch.py robot:=ur5
    ros2 launch reachable_space_ros reachable_space.launch.py namespace:=robot1 \
        params_file:=/path/to/params.yaml

Arguments:
  robot        which of the package's config/<robot>.yaml to load: panda, ur5, xarm7, kinova
               (core/robot_catalog.py CONFIGURED_ROBOTS); default: panda.
  namespace    namespace of the node and of its relative topics (joint_states,
               environment_planes, robot_description, reachable_space/*); default: none.
  params_file  ROS 2 parameter file; default: the package's config/<robot>.yaml.
"""
from launch.actions import DeclareLaunchArgument
from launch.substitutions import LaunchConfiguration, PathJoinSubstitution
from launch_ros.actions import Node
from launch_ros.substitutions import FindPackageShare

from launch import LaunchDescription
from reachable_space_ros.core.robot_catalog import CONFIGURED_ROBOTS

PACKAGE = "reachable_space_ros"
EXECUTABLE = "reachable_space_node"


def generate_launch_description() -> LaunchDescription:
    robot_params = PathJoinSubstitution(
        [FindPackageShare(PACKAGE), "config", [LaunchConfiguration("robot"), ".yaml"]])
    return LaunchDescription([
        DeclareLaunchArgument("robot", default_value="panda", choices=list(CONFIGURED_ROBOTS),
                              description="config/<robot>.yaml of the package to load"),
        DeclareLaunchArgument("namespace", default_value="",
                              description="Namespace of the node and its topics"),
        DeclareLaunchArgument("params_file", default_value=robot_params,
                              description="ROS 2 parameter file of reachable_space_node"),
        Node(
            package=PACKAGE,
            executable=EXECUTABLE,
            name=EXECUTABLE,
            namespace=LaunchConfiguration("namespace"),
            parameters=[LaunchConfiguration("params_file")],
            output="screen",
            emulate_tty=True,
        ),
    ])
