"""Offline replay: a recorded bag in, the node's outputs (+ TF for Foxglove) out, as MCAP.

The computation is the node's own, not a copy of it: `app.config.NodeConfig` from the params
files, `app.engine.ReachableSpaceEngine.read/compute` for every joint state, `app.tick_policy`
deciding which states are computed, `ros.messages` / `ros.markers` building the messages, without
the node's wall-time budget (``time_limit``: none offline, so a bag replays the same on any
machine and any scheduler; ``load_config``). Time is the bag's log time; the replay consumer is
never busy, so

- `rate == 0` (the default): every valid joint state is computed (the live node drops states
  only while it is still computing the previous one);
- `rate > 0`: the policy's tick grid runs on the bag clock; a tick takes the newest valid state
  (offer + take at each state's log time, so a tick fires at the first state at/after its time).

Planes messages are applied in log-time order exactly as the node applies them (planes with a
zero or non-finite normal rejected, sets in another frame than the base frame ignored).

The output bag holds the input topics byte for byte (same QoS and type hashes), then
`/reachable_space/polytope`, `/reachable_space/polytopes`, `/reachable_space/markers`, and the
robot as robot_state_publisher would publish it (bag/robot_topics.py): `/robot_description` (the
URDF,
latched QoS), `/tf_static` (fixed links) and `/tf` (every movable link, at every valid joint
state) from Pinocchio forward kinematics, rooted at the URDF root link, with the node's
frame_prefix, so Foxglove and rviz2 draw the arm under its polytope (`/joint_states` is copied
from the input). Malformed input is reported and skipped, never fatal; counts are
verified by counting the output's MCAP records back (bag/verify.py ``count_messages``).
"""
from __future__ import annotations

import sys
import time
from collections import Counter
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TextIO

from reachable_space_ros.app.config import NodeConfig
from reachable_space_ros.app.engine import ReachableSpaceEngine, TickResult
from reachable_space_ros.app.progress import ProgressBar
from reachable_space_ros.app.tick_policy import TickPolicy
from reachable_space_ros.ros import topics as ros_topics

from .bagio import BagError, BagWriter, metadata, opened_bag, qos_from_rclpy, read_bag, topics
from .robot_topics import TOPICS as ROBOT_TOPICS
from .robot_topics import RobotTopics
from .typestore import MARKER_ARRAY_TYPE, POLYTOPE_ARRAY_TYPE, POLYTOPE_TYPE
from .verify import count_messages

# the topics as a bag names them (ros/topics.py)
POLYTOPE_TOPIC = ros_topics.absolute(ros_topics.POLYTOPE_TOPIC)
POLYTOPES_TOPIC = ros_topics.absolute(ros_topics.POLYTOPES_TOPIC)
MARKERS_TOPIC = ros_topics.absolute(ros_topics.MARKERS_TOPIC)
TF_TOPIC = ros_topics.TF_TOPIC
TF_STATIC_TOPIC = ros_topics.TF_STATIC_TOPIC
ROBOT_DESCRIPTION_TOPIC = ros_topics.absolute(ros_topics.ROBOT_DESCRIPTION_TOPIC)
JOINT_STATES_TOPIC = ros_topics.absolute(ros_topics.JOINT_STATES_TOPIC)
PLANES_TOPIC = ros_topics.absolute(ros_topics.ENVIRONMENT_PLANES_TOPIC)
OBSTACLES_TOPIC = ros_topics.absolute(ros_topics.ENVIRONMENT_OBSTACLES_TOPIC)


def load_config(params: Sequence[Path | str] = ()) -> NodeConfig:
    """NodeConfig from ROS params files, later files overriding earlier ones parameter by
    parameter (like several `--params-file`); the node's defaults without any; and no wall-time
    budget: ``time_limit`` 0 whatever the files say (``OFFLINE_TIME_LIMIT``)."""
    return NodeConfig.from_yaml_files(params).with_params({"time_limit": OFFLINE_TIME_LIMIT})


#: the replay's ``time_limit``: none. The node's budget (0.25 s of wall time per polytope) keeps
#: a live tick on time; offline, where nothing waits, it would make a polytope depend on how
#: loaded the machine was (stopped early, uncertified, in one run and not in another), so a bag
#: would not replay the same twice, nor the same whatever the Dask scheduler. The ICHM's own
#: budgets (max_lps, max_iterations) still bound every polytope.
OFFLINE_TIME_LIMIT = 0.0


# ----------------------------------------------------------------------------- results
#: the Parquet results of a replay, one row per computed state (its end-effector polytope, the
#: /reachable_space/polytope message): column -> Arrow type (docs/BAGS.md)
STATE_COLUMNS: dict[str, str] = {
    "bag": "string",          # input bag directory name
    "log_time_ns": "int64",   # bag log time of the joint state (= the output messages')
    "stamp_ns": "int64",      # header stamp of the joint state (= the polytope's)
    "kind": "string",         # frame | segment | box | arm
    "frame": "string",        # the polytope's frame (the tip frame)
    "status": "string",       # OK | DEGENERATE | EMPTY | FAILED
    "volume": "float64",      # [m^3]
    "vertices": "int64",
    "facets": "int64",        # rows of the H-representation (coplanar triangles merged)
    "max_gap": "float64",     # [m], the certificate (bounds the Hausdorff distance)
    "lp_count": "int64",
    "compute_ms": "float64",  # the polytope's computation time (varies run to run)
}


def results_path(output_bag: Path | str) -> Path:
    """The Parquet results beside an output bag directory: ``OUTPUT.parquet``."""
    out = Path(output_bag)
    return out.with_name(out.name + ".parquet")


def write_results(summary: ReplaySummary, path: Path | str) -> Path:
    """The summary's state rows as a Parquet file (STATE_COLUMNS)."""
    from reachable_space_ros.app.tables import write_parquet

    return write_parquet(summary.states, path, STATE_COLUMNS)


# ----------------------------------------------------------------------------- summary
@dataclass
class ReplaySummary:
    """What a replay read, computed and wrote."""

    input_counts: Counter = field(default_factory=Counter)
    output_counts: Counter = field(default_factory=Counter)
    statuses: Counter = field(default_factory=Counter)
    rejected: Counter = field(default_factory=Counter)   # reason key -> count
    reports: list[str] = field(default_factory=list)      # first reports, human readable
    polytopes: int = 0
    dropped: int = 0
    volumes: list[float] = field(default_factory=list)   # end-effector volume per computed tick
    states: dict[str, list] = field(default_factory=lambda: {c: [] for c in STATE_COLUMNS})
    seconds: float = 0.0
    cpu_seconds: float = 0.0  # CPU time of the replaying process (time.process_time)
    max_reports: int = 50

    def report(self, key: str, text: str) -> None:
        self.rejected[key] += 1
        if len(self.reports) < self.max_reports:
            self.reports.append(text)

    def lines(self) -> list[str]:
        out = [
            "messages in: " + ", ".join(f"{t} {n}" for t, n in sorted(self.input_counts.items())),
            f"polytopes out: {self.polytopes} (ticks dropped by the tick policy: {self.dropped})",
            "statuses: "
            + (", ".join(f"{k} {v}" for k, v in sorted(self.statuses.items())) or "none"),
            "rejected: "
            + (", ".join(f"{k} {v}" for k, v in sorted(self.rejected.items())) or "none"),
            "messages out: "
            + ", ".join(f"{t} {n}" for t, n in sorted(self.output_counts.items())),
            f"time: {self.seconds:.2f} s",
        ]
        return out


# ----------------------------------------------------------------------------- replay
class _Replayer:
    """Feeds one bag's messages to the engine the way the node does and writes the outputs."""

    def __init__(self, config: NodeConfig, engine: ReachableSpaceEngine, writer: BagWriter,
                 joint_topic: str, planes_topic: str, summary: ReplaySummary,
                 bag_name: str = "") -> None:
        from reachable_space_ros.ros import inputs, qos
        from reachable_space_ros.ros.tick_outputs import TickOutputs

        self.inputs = inputs
        self.config = config
        self.engine = engine
        self.policy: TickPolicy = TickPolicy(config.rate)
        self.writer, self.summary = writer, summary
        self.joint_topic, self.planes_topic = joint_topic, planes_topic
        self.frame_id = config.frame_id(self.engine.base_frame)
        self.robot_topics = RobotTopics(writer, config, self.engine.robot)
        out_qos = [qos_from_rclpy(qos.OUTPUT)]
        self.conns = {
            POLYTOPE_TOPIC: writer.add_topic(POLYTOPE_TOPIC, POLYTOPE_TYPE, out_qos),
            POLYTOPES_TOPIC: writer.add_topic(POLYTOPES_TOPIC, POLYTOPE_ARRAY_TYPE, out_qos),
            MARKERS_TOPIC: writer.add_topic(MARKERS_TOPIC, MARKER_ARRAY_TYPE,
                                            [qos_from_rclpy(qos.MARKERS)]),
        }
        self._tick = TickOutputs()
        self.bag_name = bag_name
        self._columns = [summary.states[c] for c in STATE_COLUMNS]
        #: the (connection, bytes) of the message being replayed, in writing order: the caller
        #: writes them with one ``BagWriter.write_many`` (they share its log time)
        self.out: list = []

    def _write(self, topic: str, timestamp: int, data: bytes) -> None:
        self.out.append((self.conns[topic], data))
        self.summary.output_counts[topic] += 1

    def joint_state(self, timestamp: int, data: bytes) -> None:
        got = self.inputs.read_joint_state(self.engine, data)
        if got.problem is not None:
            self.summary.report(got.problem.cause, f"t={timestamp}: {got.problem.text}")
            return
        reading, stamp_ns = got.reading, got.stamp_ns
        self.robot_topics.joint_state(timestamp, reading.q, stamp_ns, self.out)
        self.policy.offer((reading, stamp_ns))
        due = self.policy.take(timestamp * 1e-9)
        if due is not None:
            self._compute(timestamp, *due)

    def _compute(self, timestamp: int, reading, stamp_ns: int) -> None:
        result: TickResult = self.engine.compute(reading.q, reading.dq, stamp_ns,
                                                 notes=reading.note_text)
        cfg, fid = self.config, self.frame_id
        self.summary.polytopes += 1
        self.summary.statuses[result.ee.status.name] += 1
        ee = result.ee
        self.summary.volumes.append(float(ee.volume))
        for column, value in zip(self._columns, (
                self.bag_name, timestamp, stamp_ns, ee.kind, ee.frame, ee.status.name,
                float(ee.volume), len(ee.vertices), len(ee.normals), float(ee.max_gap),
                int(ee.lp_count), float(ee.compute_ms))):
            column.append(value)
        if cfg.publish_polytope:
            self._write(
                POLYTOPE_TOPIC, timestamp, self._tick.end_effector(result.ee, stamp_ns, fid)
            )
        for topic, data in self._tick.rest(result, fid, cfg):
            self._write(ros_topics.absolute(topic), timestamp, data)

    def obstacles(self, timestamp: int, data: bytes) -> None:
        msg = self.inputs.decode_obstacles(data)
        if isinstance(msg, self.inputs.InputReport):
            self.summary.report(msg.cause, f"t={timestamp}: {msg.text}")
            return
        reading, rejected = self.inputs.read_obstacles(msg, self.engine.input_frames)
        for report in rejected:
            self.summary.report(report.cause, f"t={timestamp}: {report.text}")
        self.inputs.apply_obstacles(self.engine, reading)

    def planes(self, timestamp: int, data: bytes) -> None:
        msg = self.inputs.decode_planes(data)
        if isinstance(msg, self.inputs.InputReport):
            self.summary.report(msg.cause, f"t={timestamp}: {msg.text}")
            return
        reading, rejected = self.inputs.read_planes(msg)
        for report in rejected:
            self.summary.report(report.cause, f"t={timestamp}: {report.text}")
        report = self.inputs.apply_planes(self.engine, reading)
        if report is not None:
            self.summary.report(report.cause, f"t={timestamp}: {report.text}")


def replay(input_bag: Path | str, output_bag: Path | str, params: Sequence[Path | str] = (),
           joint_topic: str = JOINT_STATES_TOPIC, planes_topic: str = PLANES_TOPIC,
           obstacles_topic: str = OBSTACLES_TOPIC,
           progress: TextIO | None = sys.stderr,
           results: Path | str | None | bool = True) -> ReplaySummary:
    """Replay `input_bag` through the node's computation into the new MCAP bag `output_bag`;
    the state rows go to the Parquet file `results` (True: ``results_path(output_bag)``;
    None/False: none)."""
    t0, c0 = time.perf_counter(), time.process_time()
    config = load_config(params)
    with opened_bag(input_bag) as reader:  # metadata.yaml parsed once
        in_topics = topics(reader)
        if not any(t.topic == joint_topic for t in in_topics):
            raise BagError(f"{input_bag} has no {joint_topic} topic "
                           f"(it has {', '.join(t.topic for t in in_topics)})")
        reserved = {POLYTOPE_TOPIC, POLYTOPES_TOPIC, MARKERS_TOPIC, *ROBOT_TOPICS}
        copied = [t for t in in_topics if t.topic not in reserved]
        total = sum(t.count for t in copied)
        summary = ReplaySummary()
        bar = (ProgressBar(total, "messages", progress, label="replay")
               if progress is not None else None)
        engine = ReachableSpaceEngine(config)  # before the output exists: a bad config leaves none
        with BagWriter(output_bag) as writer:
            in_conns = {t.topic: writer.add_topic(t.topic, t.msgtype, t.qos, rihs01=t.rihs01)
                        for t in copied}
            replayer = _Replayer(config, engine, writer, joint_topic, planes_topic, summary,
                                 Path(input_bag).name)
            out = replayer.out  # the input message, then the outputs it leads to
            for msg in read_bag(reader, [t.topic for t in copied]):
                out.append((in_conns[msg.topic], msg.data))
                summary.input_counts[msg.topic] += 1
                summary.output_counts[msg.topic] += 1
                if msg.topic == joint_topic:
                    replayer.joint_state(msg.timestamp, msg.data)
                elif msg.topic == planes_topic:
                    replayer.planes(msg.timestamp, msg.data)
                elif msg.topic == obstacles_topic:
                    replayer.obstacles(msg.timestamp, msg.data)
                writer.write_many(msg.timestamp, out)
                out.clear()
                if bar:
                    bar.update()
            summary.dropped = replayer.policy.dropped
            summary.output_counts.update(replayer.robot_topics.counts)
            if bar:
                bar.close()
    _check_counts(output_bag, summary, {t.topic: t.count for t in copied})
    if results:
        write_results(summary, results_path(output_bag) if results is True else results)
    summary.seconds = time.perf_counter() - t0
    summary.cpu_seconds = time.process_time() - c0
    return summary


def _check_counts(
    output_bag: Path | str, summary: ReplaySummary, expected: dict[str, int]
) -> None:
    """No message lost: input counts = the bag's metadata, output = what was written (2
    readers)."""
    for topic, count in expected.items():
        if summary.input_counts[topic] != count:
            raise BagError(f"read {summary.input_counts[topic]} messages on {topic}, "
                           f"the input bag's metadata says {count}")
    read = count_messages(output_bag)
    for topic, count in summary.output_counts.items():
        if read[topic] != count:
            raise BagError(f"wrote {count} messages on {topic}, read back {read[topic]}")
    if len(summary.states["bag"]) != summary.polytopes or (
            summary.polytopes != summary.output_counts.get(POLYTOPE_TOPIC, 0)
            and summary.output_counts.get(POLYTOPE_TOPIC, 0)):
        raise BagError(f"{summary.polytopes} states computed, {len(summary.states['bag'])} "
                       f"result rows, {summary.output_counts.get(POLYTOPE_TOPIC, 0)} polytopes")
    if metadata(output_bag)["message_count"] != sum(summary.output_counts.values()):
        raise BagError("output metadata.yaml message_count differs from the messages written")
