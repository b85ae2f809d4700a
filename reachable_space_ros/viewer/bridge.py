"""``LiveView``: the ROS graph of one robot, forwarded to a Foxglove WebSocket server.

Channels (CDR with their ros2msg schemas, as a rosbag2 MCAP or foxglove_bridge carries them;
the schemas are the typestore's, bag/typestore.py):

| channel | type | source |
| --- | --- | --- |
| /robot_description | std_msgs/String | the configured robot's URDF; sent again to each new
subscriber |
| /tf_static | tf2_msgs/TFMessage | fixed links + tool frame; sent again to each new subscriber |
| /tf | tf2_msgs/TFMessage | Pinocchio forward kinematics at the latest valid joint state, 50 Hz |
| /joint_states | sensor_msgs/JointState | the graph (raw bytes) |
| /reachable_space/polytope(s) | the node's messages | the graph |
| /reachable_space/markers | visualization_msgs/MarkerArray | the end-effector polytope's markers,
built from the latest polytope message (ros/markers.py, the node's style), 25 Hz |
| /diagnostics | diagnostic_msgs/DiagnosticArray | the graph |
| /reachable_space/scene | foxglove.SceneUpdate | the latest polytope's mesh, one colour per face
(viewer/scene.py), 25 Hz |
| /reachable_space/live | JSON | rate, latency p50/p99, volume, status (viewer/live.py), 10 Hz |

Everything is received as serialized bytes (``raw=True``, viewer/intake.py: one wait set of its
own, drained at most 50 times a second, instead of rclpy's executor) and logged as it is: the
view re-encodes nothing but the robot's own TF (ros/robot_tf.py), the markers and the scene. Its
live status reads the stamps, volume and status from those same bytes (no second subscription);
a joint state or polytope is parsed in full only when it is the latest at the /tf or display
rate.
Topic names come from the node's topic table (ros/topics.py), resolved in ``namespace``.

The view must not slow down what it watches (issue #15: the node's 100 Hz rate and latency
unchanged with the view on). So it runs in its own process (`reachable-space view`; `demo
--foxglove` starts one), at idle CPU priority there (viewer/priority.py), and keeps its cost
per message low: its subscriptions are best effort (``qos.VIEW``: a reliable writer neither
waits for nor resends to it), it does not subscribe to the node's markers (they and the scene
are built from the latest polytope message at most every ``DISPLAY_PERIOD_S``), /tf is computed
for the latest joint state at most every ``TF_PERIOD_S`` (a display needs no more), a
derived channel nobody is subscribed to (/tf, markers, scene) costs nothing, and the topics it
only forwards (the polytope array, the diagnostics: ``on_demand_topics``) it subscribes to over
DDS only while a client subscribes to their channel.
"""
from __future__ import annotations

import struct
import time
from pathlib import Path
from typing import Any

import foxglove
import numpy as np
from foxglove.websocket import ServerListener

from reachable_space_ros.app.config import NodeConfig
from reachable_space_ros.app.engine import build_robot
from reachable_space_ros.app.joint_input import read_joint_state
from reachable_space_ros.bag.bagio import message_class
from reachable_space_ros.bag.typestore import (
    DIAGNOSTICS_TYPE,
    JOINT_STATE_TYPE,
    MARKER_ARRAY_TYPE,
    POLYTOPE_ARRAY_TYPE,
    POLYTOPE_TYPE,
    ROBOT_DESCRIPTION_TYPE,
    TF_TYPE,
    type_info,
)
from reachable_space_ros.core.polytope import Polytope, Status
from reachable_space_ros.core.robot_model import _package_dirs
from reachable_space_ros.ros import qos
from reachable_space_ros.ros.cdr import read_joint_state as read_joint_state_cdr
from reachable_space_ros.ros.markers import MarkerStyle, marker_array_cdr
from reachable_space_ros.ros.robot_tf import (
    JOINT_STATES_TOPIC,
    ROBOT_DESCRIPTION_TOPIC,
    TF_STATIC_TOPIC,
    TF_TOPIC,
    RobotTf,
    robot_description_cdr,
    urdf_path,
    urdf_text,
)
from reachable_space_ros.ros.topics import (
    DIAGNOSTICS_TOPIC,
    MARKERS_TOPIC,
    POLYTOPE_TOPIC,
    POLYTOPES_TOPIC,
)

from .intake import RawIntake
from .live import LiveStats
from .scene import (
    SCENE_SCHEMA,
    SCENE_TOPIC,
    read_polytope_mesh,
    read_polytope_summary,
    scene_update,
)
from .server import DEFAULT_HOST, DEFAULT_PORT, start_server

VIEW_NODE_NAME = "reachable_space_view"  # the view's ROS node (`demo --foxglove` waits for it)
LIVE_TOPIC = "/reachable_space/live"
_I32_U32 = struct.Struct("<iI")  # header.stamp (sec, nanosec) after the encapsulation header
LIVE_PERIOD_S = 0.1
TF_PERIOD_S = 0.02       # /tf of the latest joint state at most at 50 Hz
DISPLAY_PERIOD_S = 0.04  # markers and scene of the latest polytope at most at 25 Hz
LIVE_SCHEMA = {
    "type": "object",
    "properties": {
        "elapsed_s": {"type": "number"}, "rate_hz": {"type": "number"},
        "latency_p50_ms": {"type": ["number", "null"]},
        "latency_p99_ms": {"type": ["number", "null"]},
        "volume_l": {"type": ["number", "null"]}, "status": {"type": "string"},
        "polytopes": {"type": "integer"},
    },
}


def _stamp(data: bytes) -> tuple[int, int] | None:
    """(sec, nanosec) of the header of serialized little-endian CDR; None if it is not."""
    if len(data) < 12 or bytes(data[:2]) != b"\x00\x01":
        return None
    sec, nanosec = _I32_U32.unpack_from(data, 4)
    return int(sec), int(nanosec)


def _next_due(due: float, period: float, now: float) -> float:
    """When a rate-limited send is due next, one sent now that was due at ``due``: one period
    on (a grid, so the view's 50 Hz polls still average the full rate), or one period from
    now after a gap (no burst to catch up)."""
    return due + period if now - due < period else now + period


def _resolve(namespace: str, topic: str) -> str:
    """``topic`` as the node in ``namespace`` resolves it (absolute names stay)."""
    if topic.startswith("/"):
        return topic
    ns = "/" + namespace.strip("/") if namespace.strip("/") else ""
    return f"{ns}/{topic}"


def view_topics(namespace: str = "") -> dict[str, tuple[str, Any]]:
    """The graph's topics the view forwards (resolved in ``namespace``), joint states first (a
    polytope's state is seen first): topic -> (message type, QoS profile). The first two feed
    /tf, the display and the live status too, so the view always takes them; the others
    (``on_demand_topics``) only while a client subscribes to their channel."""
    return {
        _resolve(namespace, JOINT_STATES_TOPIC.lstrip("/")): (JOINT_STATE_TYPE, qos.JOINT_STATES),
        _resolve(namespace, POLYTOPE_TOPIC): (POLYTOPE_TYPE, qos.VIEW),
        _resolve(namespace, POLYTOPES_TOPIC): (POLYTOPE_ARRAY_TYPE, qos.VIEW),
        DIAGNOSTICS_TOPIC: (DIAGNOSTICS_TYPE, qos.VIEW),
    }


def on_demand_topics(namespace: str = "") -> list[str]:
    """The topics of ``view_topics`` the view only forwards (the polytope array, the
    diagnostics): it subscribes to them over DDS only while a client subscribes to their
    channel, so their writers have one reader fewer otherwise (config/foxglove_layout.json
    hides the polytope array: the Foxglove app does not subscribe to it)."""
    return list(view_topics(namespace))[2:]


class _Listener(ServerListener):
    """Resends the latched topics to each new subscriber (every other event: ignored)."""

    def __init__(self, view: LiveView) -> None:
        self.view = view

    def on_subscribe(self, client: Any, channel: Any) -> None:
        self.view.send_latched(channel.topic)


class LiveView:
    """Foxglove channels for one robot and the DDS subscriptions feeding them."""

    def __init__(self, config: NodeConfig, namespace: str = "", host: str = DEFAULT_HOST,
                 port: int = DEFAULT_PORT) -> None:
        self.config = config
        self.robot = build_robot(config)
        self.tree = RobotTf(self.robot, config.frame_prefix)
        self.namespace = namespace
        self.stats: LiveStats | None = None
        self._urdf_cdr = robot_description_cdr(urdf_text(config))
        self._tf_static_cdr = self.tree.tf_static()
        self._last_live = 0.0
        self._next_tf = self._next_display = -float("inf")  # when each is due next
        self._tf_pending: bytes | None = None       # the latest joint state, not sent yet
        self._display_pending: bytes | None = None  # the latest polytope, not displayed yet
        self._latest_polytope: bytes | None = None  # the latest polytope, not in the status yet
        self.intake: RawIntake | None = None
        self.joint_topic = _resolve(namespace, JOINT_STATES_TOPIC.lstrip("/"))
        self.polytope_topic = _resolve(namespace, POLYTOPE_TOPIC)
        self.markers_topic = _resolve(namespace, MARKERS_TOPIC)
        self.topics = view_topics(namespace)  # forwarded as they are
        self.on_demand = on_demand_topics(namespace)  # ... only while a client wants them
        self._marker_style = MarkerStyle.from_config(config, "ee")
        robot_types = {ROBOT_DESCRIPTION_TOPIC: ROBOT_DESCRIPTION_TYPE,
                       TF_STATIC_TOPIC: TF_TYPE, TF_TOPIC: TF_TYPE,
                       self.markers_topic: MARKER_ARRAY_TYPE}
        self.channels: dict[str, Any] = {}
        for topic, msgtype in {**robot_types,
                               **{t: m for t, (m, _) in self.topics.items()}}.items():
            info = type_info(msgtype)
            self.channels[topic] = foxglove.Channel(
                topic, message_encoding="cdr",
                schema=foxglove.Schema(name=msgtype, encoding="ros2msg",
                                       data=info.msgdef.encode()))
        self.channels[LIVE_TOPIC] = foxglove.Channel(LIVE_TOPIC, schema=LIVE_SCHEMA)
        self.scene = foxglove.Channel(SCENE_TOPIC, message_encoding="protobuf",
                                      schema=SCENE_SCHEMA)
        self._mesh_color = tuple(config.markers_mesh_color)
        urdf_file = urdf_path(config)
        self.server = start_server(host, port, listener=_Listener(self),
                                   asset_roots=[Path(d) for d in _package_dirs(urdf_file)])
        self.port = int(self.server.port)
        self.send_latched(ROBOT_DESCRIPTION_TOPIC)
        self.send_latched(TF_STATIC_TOPIC)

    # ------------------------------------------------------------------ forwarding
    def send_latched(self, topic: str) -> None:
        """Log the latched topics (URDF, fixed links) again: a new client gets them too."""
        data = {ROBOT_DESCRIPTION_TOPIC: self._urdf_cdr, TF_STATIC_TOPIC: self._tf_static_cdr}
        if topic in data:
            self.channels[topic].log(data[topic], log_time=time.time_ns())

    def attach(self, node: Any) -> None:
        """Subscribe (raw, viewer/intake.py) on ``node`` to every forwarded topic; the view's
        loop then calls ``poll`` (and must not spin ``node``)."""
        self.stats = LiveStats()  # the view's own live status (/reachable_space/live)
        self.intake = RawIntake(node, {  # joint states first: a polytope's state is seen first
            topic: (message_class(msgtype), profile)
            for topic, (msgtype, profile) in self.topics.items()
            if topic not in self.on_demand})
        self._sync_on_demand()

    def _sync_on_demand(self) -> None:
        """Subscribe to each on-demand topic while its channel has a client, else not."""
        assert self.intake is not None
        for topic in self.on_demand:
            if self.channels[topic].has_sinks():
                msgtype, profile = self.topics[topic]
                self.intake.subscribe(topic, message_class(msgtype), profile)
            else:
                self.intake.unsubscribe(topic)

    def poll(self, timeout_s: float) -> int:
        """Forward every message waiting (up to ``timeout_s`` for the first), update the live
        status, and send what is due (``flush``); the number of messages."""
        assert self.intake is not None, "attach() first"
        self._sync_on_demand()
        messages = self.intake.poll(timeout_s)
        # DDS receipt times (system clock) on the live status's monotonic clock
        offset_s = time.monotonic() - time.time_ns() * 1e-9
        log_time = time.time_ns()
        for topic, data, received_ns in messages:
            self.channels[topic].log(data, log_time=log_time)
            if topic == self.joint_topic:
                self._joint_state(data, received_ns * 1e-9 + offset_s)
            elif topic == self.polytope_topic:
                self._polytope(data, received_ns * 1e-9 + offset_s)
        if messages:
            self._live()
        self.flush()
        return len(messages)

    def _joint_state(self, data: bytes, received: float) -> None:
        """The live status's stamp of a joint state; the state is the latest for /tf, read
        only when /tf is sent (corrupt bytes: forwarded as they are, nothing else)."""
        if (stamp := _stamp(data)) is None:
            return
        if self.stats is not None:
            self.stats.joint_state_seen(stamp, received)
        self._tf_pending = data

    def flush(self) -> None:
        """Send what the rate limits held back (/tf, markers, scene) once their period has
        passed: ``poll`` calls it after each batch, so the latest state is always shown."""
        now = time.monotonic()
        self._flush_tf(now)
        self._flush_display(now)

    def _flush_tf(self, now: float) -> None:
        """/tf of the robot at the latest joint state, at most every TF_PERIOD_S and only while
        a client subscribes (corrupt bytes or invalid states: no TF, as the node ignores
        them)."""
        tf = self.channels[TF_TOPIC]
        if self._tf_pending is None or now < self._next_tf or not tf.has_sinks():
            return
        data, self._tf_pending = self._tf_pending, None
        try:
            names, position, _, stamp_ns = read_joint_state_cdr(data)
        except (ValueError, struct.error, UnicodeDecodeError):
            return
        reading = read_joint_state(names, position, (), self.robot.joint_names,
                                   self.robot.limits, self.config.joint_limit_margin)
        if reading.ok:
            self._next_tf = _next_due(self._next_tf, TF_PERIOD_S, now)
            tf.log(self.tree.tf(reading.q, stamp_ns), log_time=time.time_ns())

    def _polytope(self, data: bytes, received: float) -> None:
        """The live status's stamp of a polytope; it is the latest for the display and the
        status's volume, both read only when sent (corrupt bytes: forwarded, nothing else)."""
        if (stamp := _stamp(data)) is None:
            return
        if self.stats is not None:
            self.stats.polytope_arrived(stamp, received)
        self._display_pending = self._latest_polytope = data

    def _flush_display(self, now: float) -> None:
        """The SceneUpdate and the end-effector polytope's markers (the node's, ros/markers.py)
        of the latest polytope message, at most every DISPLAY_PERIOD_S, each only while a client
        subscribes to it."""
        data, channel = self._display_pending, self.channels[self.markers_topic]
        if data is None or now < self._next_display:
            return
        self._display_pending = None
        self._next_display = _next_due(self._next_display, DISPLAY_PERIOD_S, now)
        if not (self.scene.has_sinks() or channel.has_sinks()):
            return
        try:
            mesh = read_polytope_mesh(data)
        except (ValueError, struct.error):
            return
        if self.scene.has_sinks():
            self.scene.log(scene_update(mesh, self._mesh_color), log_time=time.time_ns())
        if not channel.has_sinks():
            return
        status = Status(mesh.status) if mesh.status in set(Status) else Status.FAILED
        p = Polytope(vertices=mesh.vertices, triangles=mesh.triangles, normals=mesh.normals,
                     offsets=np.zeros(len(mesh.normals)), volume=mesh.volume, status=status,
                     frame=mesh.frame, base_frame=mesh.frame_id)
        channel.log(marker_array_cdr([(p, self._marker_style)], mesh.stamp_ns, mesh.frame_id),
                    log_time=time.time_ns())

    def _live(self) -> None:
        now = time.monotonic()
        if self.stats is None or now - self._last_live < LIVE_PERIOD_S:
            return
        self._last_live = now
        if self._latest_polytope is not None:  # its volume and status, read now
            try:
                _, volume, status = read_polytope_summary(self._latest_polytope)
                self.stats.state(volume, status)
            except (ValueError, struct.error):
                pass
            self._latest_polytope = None
        self.channels[LIVE_TOPIC].log(self.stats.record(), log_time=time.time_ns())

    def close(self) -> None:
        """Drop the subscriptions and stop the server."""
        if self.intake is not None:
            self.intake.close()
            self.intake = None
        self.server.stop()
        for channel in self.channels.values():
            channel.close()
        self.scene.close()
