"""reachable_space_ros: live reachable-space polytopes (Skuric, Padois, Daney 2022) for ROS 2."""

__version__ = "0.1.0"
