"""The robot's own topics in a bag: what robot_state_publisher would have published.

``RobotTopics(writer, config, robot)`` adds ``/robot_description`` (std_msgs/String, latched QoS
in the metadata), ``/tf_static`` (latched) and ``/tf`` to a ``BagWriter``; ``joint_state(t, q,
stamp_ns)`` writes the robot at one valid joint state: the URDF and the fixed links once (at the
first state), the moving links every time, stamped like the joint state (ros/robot_tf.py). The
offline replay and the recorder (``record --robot-tf``, used by the demo) both write through it,
so Foxglove and ``ros2 bag play`` + rviz2 show the arm under its polytope.
"""
from __future__ import annotations

from collections import Counter
from collections.abc import Sequence

import numpy as np

from reachable_space_ros.app.config import NodeConfig
from reachable_space_ros.app.joint_input import read_joint_state
from reachable_space_ros.core.robot_model import RobotModel
from reachable_space_ros.ros import qos
from reachable_space_ros.ros.robot_tf import (
    ROBOT_DESCRIPTION_TOPIC,
    TF_STATIC_TOPIC,
    TF_TOPIC,
    RobotTf,
    robot_description_cdr,
    urdf_text,
)

from .bagio import BagWriter, qos_from_rclpy
from .typestore import ROBOT_DESCRIPTION_TYPE, TF_TYPE

TOPICS = (ROBOT_DESCRIPTION_TOPIC, TF_STATIC_TOPIC, TF_TOPIC)


class RobotTopics:
    """Writes the robot's description and TF into a bag (module docstring)."""

    def __init__(self, writer: BagWriter, config: NodeConfig, robot: RobotModel,
                 urdf_xml: str | None = None) -> None:
        self.writer, self.config, self.robot = writer, config, robot
        self.tree = RobotTf(robot, config.frame_prefix)
        self._urdf = urdf_text(config, urdf_xml)
        self.conns = {
            ROBOT_DESCRIPTION_TOPIC: writer.add_topic(ROBOT_DESCRIPTION_TOPIC,
                                                      ROBOT_DESCRIPTION_TYPE,
                                                      [qos_from_rclpy(qos.ROBOT_DESCRIPTION)]),
            TF_STATIC_TOPIC: writer.add_topic(TF_STATIC_TOPIC, TF_TYPE,
                                              [qos_from_rclpy(qos.LATCHED)]),
            TF_TOPIC: writer.add_topic(TF_TOPIC, TF_TYPE, [qos_from_rclpy(qos.OUTPUT)]),
        }
        self.counts: Counter[str] = Counter()
        self._latched_written = False

    def _write(self, topic: str, timestamp: int, data: bytes, out: list | None) -> None:
        if out is None:
            self.writer.write(self.conns[topic], timestamp, data)
        else:
            out.append((self.conns[topic], data))
        self.counts[topic] += 1

    def joint_state(self, timestamp: int, q: np.ndarray, stamp_ns: int,
                    out: list | None = None) -> None:
        """The robot at the valid joint positions ``q`` (model order), bag time ``timestamp``;
        ``out``: a list the ``(connection, bytes)`` go to, for ``BagWriter.write_many`` (None:
        written at once)."""
        if not self._latched_written:
            self._write(ROBOT_DESCRIPTION_TOPIC, timestamp, robot_description_cdr(self._urdf),
                        out)
            self._write(TF_STATIC_TOPIC, timestamp, self.tree.tf_static(stamp_ns), out)
            self._latched_written = True
        self._write(TF_TOPIC, timestamp, self.tree.tf(q, stamp_ns), out)

    def joint_state_fields(self, timestamp: int, names: Sequence[str],
                           position: Sequence[float], stamp_ns: int) -> bool:
        """Like ``joint_state`` from a JointState's fields; False (nothing written) if invalid."""
        reading = read_joint_state(names, position, (), self.robot.joint_names,
                                   self.robot.limits, self.config.joint_limit_margin)
        if not reading.ok:
            return False
        self.joint_state(timestamp, reading.q, stamp_ns)
        return True
