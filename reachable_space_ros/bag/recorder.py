"""Record topics of a live ROS 2 graph into a rosbag2 MCAP directory (like `ros2 bag record`).

Each requested topic is subscribed as soon as a publisher for it shows up in the graph: its type
and RIHS01 type hash are the ones the graph reports (`get_publishers_info_by_topic`), and so are
the offered QoS profiles stored in metadata.yaml. Subscriptions are raw (serialized), so the
bytes in the bag are exactly the bytes on the wire; the log time is the receive time, as rosbag2
does. Stops cleanly on SIGINT/SIGTERM or after `duration` seconds and reports counts.

With ``robot_params`` (``record --robot-tf PARAMS``, what the demo uses) the bag also gets the
robot those parameters describe, as robot_state_publisher would publish it, from the recorded
``joint_states`` (bag/robot_topics.py): ``/robot_description`` and ``/tf_static`` once, ``/tf``
at every valid joint state, logged at its receive time, so the bag shows the arm.
"""
from __future__ import annotations

import sys
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TextIO

from reachable_space_ros.core.errors import ReachableSpaceError
from reachable_space_ros.ros.robot_tf import JOINT_STATES_TOPIC

from .bagio import BagError, BagWriter, message_class, qos_from_rclpy
from .robot_topics import RobotTopics

RECORDER_NODE = "reachable_space_recorder"
RECORD_DEPTH = 1000  # keep-last depth of the recording subscriptions: a 10 s burst at 100 Hz
GRAPH_POLL_S = 0.1


@dataclass
class RecordedTopic:
    """A topic being recorded: its bag connection, type and message count."""

    topic: str
    msgtype: str
    rihs01: str
    count: int = 0


@dataclass
class RecordResult:
    """What a recording wrote: per-topic counts and the topics that never appeared."""

    path: Path
    topics: dict[str, RecordedTopic] = field(default_factory=dict)
    missing: list[str] = field(default_factory=list)
    errors: list[str] = field(default_factory=list)

    @property
    def total(self) -> int:
        return sum(t.count for t in self.topics.values())


def _subscription_qos(offered):
    """Recording QoS: reliable / transient-local only when every publisher offers it."""
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

    reliable = all(q.reliability == ReliabilityPolicy.RELIABLE for q in offered)
    latched = all(q.durability == DurabilityPolicy.TRANSIENT_LOCAL for q in offered)
    return QoSProfile(
        history=HistoryPolicy.KEEP_LAST, depth=RECORD_DEPTH,
        reliability=ReliabilityPolicy.RELIABLE if reliable else ReliabilityPolicy.BEST_EFFORT,
        durability=DurabilityPolicy.TRANSIENT_LOCAL if latched else DurabilityPolicy.VOLATILE)


class Recorder:
    """Subscribes (raw) to `topics` on `node` as they appear and writes them to `writer`."""

    def __init__(self, node, writer: BagWriter, topics: Sequence[str],
                 log: Callable[[str], None] = lambda s: None,
                 robot_topics: RobotTopics | None = None,
                 joint_topic: str = JOINT_STATES_TOPIC) -> None:
        self.node = node
        self.robot_topics = robot_topics
        self.joint_topic = node.resolve_topic_name(joint_topic)
        self.writer = writer
        self.wanted = [node.resolve_topic_name(t) for t in topics]
        self.log = log
        self.recorded: dict[str, RecordedTopic] = {}
        self.errors: list[str] = []
        self._failed: set[str] = set()
        self._subs = []
        self._timer = node.create_timer(GRAPH_POLL_S, self.poll_graph)

    def poll_graph(self) -> None:
        """Subscribe to every wanted topic that now has a publisher."""
        for topic in self.wanted:
            if topic in self.recorded or topic in self._failed:
                continue
            infos = self.node.get_publishers_info_by_topic(topic)
            if infos:
                self._subscribe(topic, infos)

    def _subscribe(self, topic: str, infos) -> None:
        msgtype = infos[0].topic_type
        rihs01 = str(infos[0].topic_type_hash)
        try:
            if any(i.topic_type != msgtype for i in infos):
                raise BagError(f"publishers of {topic} disagree on its type")
            cls = message_class(msgtype)
            conn = self.writer.add_topic(
                topic,
                msgtype,
                [qos_from_rclpy(i.qos_profile) for i in infos],
                rihs01=rihs01 if rihs01.startswith("RIHS01_") else None,
            )
        except ReachableSpaceError as exc:  # BagError, TypestoreError
            self._failed.add(topic)
            self.errors.append(f"{topic}: {exc}")
            self.log(f"not recording {topic}: {exc}")
            return
        entry = RecordedTopic(topic, msgtype, conn.digest)
        self.recorded[topic] = entry

        robot = self.robot_topics if topic == self.joint_topic else None

        def on_message(data: bytes, info) -> None:
            timestamp = int(info["received_timestamp"])
            self.writer.write(conn, timestamp, data)
            entry.count += 1
            if robot is not None:
                self._robot_state(robot, timestamp, data)

        qos = _subscription_qos([i.qos_profile for i in infos])
        self._subs.append(self.node.create_subscription(cls, topic, on_message, qos, raw=True))
        self.log(f"recording {topic} [{msgtype}]")

    @staticmethod
    def _robot_state(robot: RobotTopics, timestamp: int, data: bytes) -> None:
        from rclpy.serialization import deserialize_message
        from sensor_msgs.msg import JointState

        from reachable_space_ros.ros.messages import joint_state_fields

        try:
            names, position, _, stamp_ns = joint_state_fields(
                deserialize_message(data, JointState))
        except Exception:  # noqa: BLE001  (a corrupt state: recorded as it is, no TF for it)
            return
        robot.joint_state_fields(timestamp, names, position, stamp_ns)

    def close(self) -> None:
        """Stop subscribing (the writer is closed by the caller)."""
        self.node.destroy_timer(self._timer)
        for sub in self._subs:
            self.node.destroy_subscription(sub)
        self._subs.clear()


def record(output: Path | str, topics: Sequence[str], duration: float | None = None,
           compress: bool = True, drain_s: float = 0.3, out: TextIO = sys.stderr,
           robot_params: Sequence[Path | str] = ()) -> RecordResult:
    """Record `topics` into a new bag directory `output` until a signal or `duration` [s].

    On stop, messages already delivered to the process are taken for `drain_s` seconds more so
    nothing that arrived before the signal is lost.
    """
    from reachable_space_ros.ros.session import ros_session

    output = Path(output)
    if output.exists():
        raise BagError(f"{output} exists already; choose a new output directory")
    result = RecordResult(output)
    robot = None
    if robot_params:  # before the output exists: a bad configuration leaves none
        from reachable_space_ros.app.config import NodeConfig
        from reachable_space_ros.app.engine import build_robot

        config = NodeConfig.from_yaml_files(robot_params)
        robot = (config, build_robot(config))
    with ros_session(RECORDER_NODE) as session:
        executor = session.executor
        with BagWriter(output, compress=compress) as writer:
            robot_topics = RobotTopics(writer, *robot) if robot is not None else None
            recorder = Recorder(session.node, writer, topics,
                                log=lambda s: print(s, file=out, flush=True),
                                robot_topics=robot_topics)
            start = time.monotonic()
            while not session.stop and (duration is None or time.monotonic() - start < duration):
                executor.spin_once(timeout_sec=0.05)
            end = time.monotonic() + drain_s
            while time.monotonic() < end:
                executor.spin_once(timeout_sec=0.02)
            recorder.close()
            result.topics = recorder.recorded
            if robot_topics is not None:
                for topic, count in robot_topics.counts.items():
                    conn = robot_topics.conns[topic]
                    result.topics[topic] = RecordedTopic(topic, conn.msgtype, conn.digest, count)
            result.errors = recorder.errors
            result.missing = [t for t in recorder.wanted if t not in recorder.recorded]
    return result
