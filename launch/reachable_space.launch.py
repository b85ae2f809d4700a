"""Launch reachable_space_node (ROS 2 Jazzy).

    ros2 launch reachable_space_ros reachable_space.launch.py
    ros2 launch reachable_space_ros reachable_space.launch.py namespace:=robot1 \
        params_file:=/path/to/params.yaml

Arguments:
  namespace    namespace of the node and of its relative topics (joint_states,
               environment_planes, robot_description, reachable_space/*); default: none.
  params_file  ROS 2 parameter file; default: the package's config/panda.yaml.
"""
import os

from ament_index_python.packages import get_package_share_directory
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node

PACKAGE = "reachable_space_ros"
EXECUTABLE = "reachable_space_node"


def generate_launch_description() -> LaunchDescription:
    default_params = os.path.join(get_package_share_directory(PACKAGE), "config", "panda.yaml")
    return LaunchDescription([
        DeclareLaunchArgument("namespace", default_value="",
                              description="Namespace of the node and its topics"),
        DeclareLaunchArgument("params_file", default_value=default_params,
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
