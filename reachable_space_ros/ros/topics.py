"""The topic names of the node and its tools, one table.

The node's own topics are relative (``joint_states``, ``reachable_space/polytope``), so a
namespace moves them all (several robots side by side); ``/diagnostics``, ``/tf`` and
``/tf_static`` are global by ROS convention. A bag (recorded in the root namespace) names a
relative topic ``absolute(name)``.
"""
from __future__ import annotations

# inputs
JOINT_STATES_TOPIC = "joint_states"
ENVIRONMENT_PLANES_TOPIC = "environment_planes"
ENVIRONMENT_OBSTACLES_TOPIC = "environment_obstacles"
ROBOT_DESCRIPTION_TOPIC = "robot_description"
# outputs
POLYTOPE_TOPIC = "reachable_space/polytope"
POLYTOPES_TOPIC = "reachable_space/polytopes"
MARKERS_TOPIC = "reachable_space/markers"
DIAGNOSTICS_TOPIC = "/diagnostics"
# written by the offline replay (so Foxglove draws the robot under the markers)
TF_TOPIC = "/tf"
TF_STATIC_TOPIC = "/tf_static"

# what a bag feeds the node
INPUT_TOPICS = (JOINT_STATES_TOPIC, ENVIRONMENT_PLANES_TOPIC, ENVIRONMENT_OBSTACLES_TOPIC)
OUTPUT_TOPICS = (POLYTOPE_TOPIC, POLYTOPES_TOPIC, MARKERS_TOPIC)


def absolute(topic: str) -> str:
    """``topic`` in the root namespace (``joint_states`` -> ``/joint_states``)."""
    return topic if topic.startswith("/") else f"/{topic}"


__all__ = ["DIAGNOSTICS_TOPIC", "ENVIRONMENT_OBSTACLES_TOPIC", "ENVIRONMENT_PLANES_TOPIC",
           "INPUT_TOPICS", "JOINT_STATES_TOPIC",
           "MARKERS_TOPIC", "OUTPUT_TOPICS", "POLYTOPES_TOPIC", "POLYTOPE_TOPIC",
           "ROBOT_DESCRIPTION_TOPIC", "TF_STATIC_TOPIC", "TF_TOPIC", "absolute"]
