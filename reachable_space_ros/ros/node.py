"""reachable_space_node: the live reachable-space polytope of a robot arm (docs/NODE.md).

Subscribes (relative names, so a namespace puts several robots side by side):
  joint_states        sensor_msgs/JointState                 sensor-data QoS
  environment_planes  reachable_space_msgs/EnvironmentPlanes reliable, transient local
  environment_obstacles visualization_msgs/MarkerArray    reliable, transient local
  robot_description   std_msgs/String                        reliable, transient local (only with
                                                             robot.use_robot_description)
Publishes:
  reachable_space/polytope   reachable_space_msgs/ReachablePolytope       end effector
  reachable_space/polytopes  reachable_space_msgs/ReachablePolytopeArray  end effector + envelopes
  reachable_space/markers    visualization_msgs/MarkerArray
  /diagnostics               diagnostic_msgs/DiagnosticArray

One thread: the executor runs everything, the computation included. A tick at rate 0 runs in the
joint-state callback itself, after taking the states already queued behind it (the newest is
computed, the others are counted as dropped); at rate R > 0 a steady-clock timer ticks on the
newest state received since the previous tick. Computing where the state is received keeps
thread hand-offs (and the GIL waits they cost) off the latency path.
"""
from __future__ import annotations

import gc
import os
import signal
import sys

NODE_NAME = "reachable_space_node"
#: A file path in this environment variable makes the node record the times of every tick and
#: planes message (monotonic clock, shared by the processes of one host) and write them there
#: when it stops: benchmarks/bench_node_latency.py --trace lines them up with the receipts.
TRACE_ENV = "REACHABLE_SPACE_TICK_TRACE"
TRACE_COLUMNS = ("event", "stamp_ns", "received", "start", "ee_built", "ee_published",
                 "computed", "built", "done")

# SIGTERM while the heavy imports below run (about a second) must still stop with exit code 0;
# rclpy.init() installs its own SIGINT/SIGTERM handlers afterwards (main()). Only in the node's
# own process: `python -m reachable_space_ros.ros.node` or the `reachable_space_node` entry point
# (which imports this module before calling main()), never in a process that imports it.
if ((__name__ == "__main__" or sys.argv and sys.argv[0].endswith(NODE_NAME))
        and signal.getsignal(signal.SIGTERM) is signal.SIG_DFL):
    signal.signal(signal.SIGTERM, lambda *_: sys.exit(0))

import time
from collections.abc import Mapping
from dataclasses import asdict, dataclass
from typing import Any

import rclpy
from diagnostic_msgs.msg import DiagnosticArray
from rcl_interfaces.msg import FloatingPointRange, ParameterDescriptor, SetParametersResult
from rclpy.clock import Clock, ClockType
from rclpy.exceptions import InvalidHandle
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from sensor_msgs.msg import JointState
from std_msgs.msg import String
from visualization_msgs.msg import MarkerArray

from reachable_space_msgs.msg import EnvironmentPlanes, ReachablePolytope, ReachablePolytopeArray
from reachable_space_ros.app.config import PARAMETERS, SPECS, ConfigError, NodeConfig
from reachable_space_ros.app.engine import EngineCounters, ReachableSpaceEngine
from reachable_space_ros.app.stats import EventWindow
from reachable_space_ros.app.tick_policy import TickPolicy
from reachable_space_ros.core.errors import ReachableSpaceError

from . import fastdds, qos
from .diagnostics import DiagnosticsSnapshot, diagnostic_array
from .executor import Executor
from .inputs import (
    InputReport,
    JointInput,
    apply_obstacles,
    apply_planes,
    decode_planes,
    read_joint_state,
    read_obstacles,
    read_planes,
)
from .messages import PlanesReading
from .tick_outputs import TickOutputs
from .topics import (
    DIAGNOSTICS_TOPIC,
    ENVIRONMENT_OBSTACLES_TOPIC,
    ENVIRONMENT_PLANES_TOPIC,
    JOINT_STATES_TOPIC,
    MARKERS_TOPIC,
    POLYTOPE_TOPIC,
    POLYTOPES_TOPIC,
    ROBOT_DESCRIPTION_TOPIC,
)


class NodeSetupError(ReachableSpaceError, RuntimeError):
    """The node cannot start (bad parameters, unusable robot model): one line for the log."""


@dataclass
class _NodeCounters:
    """What the node counts itself (the engine counts the states it reads and computes)."""

    no_model: int = 0         # joint states received before the robot model
    undecodable: int = 0      # joint states (or planes) whose bytes do not decode
    planes_rejected: int = 0  # environment planes rejected (malformed or in another frame)
    obstacles_rejected: int = 0  # environment obstacle markers rejected (malformed, other frame)
    tick_errors: int = 0      # ticks that raised (reported, the node goes on)
    published: int = 0        # ticks published

    def totals(self) -> dict[str, int]:
        """The counters counted at least once, by their /diagnostics name (``total <name>``)."""
        names = {"planes_rejected": "planes rejected", "tick_errors": "tick errors",
                 "obstacles_rejected": "obstacles rejected"}
        return {names.get(k, k): v for k, v in asdict(self).items() if v}


def _window(now: Mapping[str, int], before: Mapping[str, int]) -> dict[str, int]:
    """What each counter added since ``before`` (0 or more: a rebuilt engine restarts its
    counters), without the ones that did not move."""
    out = {k: max(0, v - before.get(k, 0)) for k, v in now.items()}
    return {k: v for k, v in out.items() if v}


@dataclass
class _Sample:
    """A received joint state (serialized) waiting for its tick."""

    data: bytes
    received: float  # monotonic time of receipt [s]


def _descriptor(spec) -> ParameterDescriptor:
    d = ParameterDescriptor(name=spec.name, description=spec.description,
                            read_only=not spec.runtime, dynamic_typing=True)
    if spec.range is not None:
        d.floating_point_range = [FloatingPointRange(from_value=float(spec.range[0]),
                                                     to_value=float(spec.range[1]), step=0.0)]
    if spec.length is not None:
        d.additional_constraints = f"exactly {spec.length} numbers"
    elif spec.multiple_of is not None:
        d.additional_constraints = f"{spec.multiple_of} numbers per item"
    return d


class _Throttle:
    """Per-cause warning throttle: one log line per cause and period, with the count suppressed."""

    def __init__(self, logger, period: float) -> None:
        self._logger, self.period = logger, period
        self._last: dict[str, float] = {}
        self._suppressed: dict[str, int] = {}

    def warn(self, cause: str, text: str) -> None:
        now = time.monotonic()
        last = self._last.get(cause)
        if last is not None and now - last < self.period:
            self._suppressed[cause] = self._suppressed.get(cause, 0) + 1
            return
        extra = self._suppressed.pop(cause, 0)
        self._last[cause] = now
        suffix = f" ({extra} more since the last report)" if extra else ""
        self._logger.warning(f"{text}{suffix}")


class ReachableSpaceNode(Node):
    """The live node; see the module docstring and docs/NODE.md."""

    def __init__(self, **kwargs: Any) -> None:
        super().__init__(NODE_NAME, **kwargs)
        self.config = self._declare_and_read_parameters()
        self._engine: ReachableSpaceEngine | None = None
        self._model_state = "waiting"
        self._throttle = _Throttle(self.get_logger(), self.config.warning_throttle)
        # The node's rate grid is a ROS timer (_set_tick_rate): its policy only holds the newest
        # state (rate 0 semantics); the offline replay, which has no timer, uses the policy's grid.
        self._policy: TickPolicy[_Sample] = TickPolicy(0.0)
        window = self.config.diagnostics_period
        self._inputs, self._outputs = EventWindow(window), EventWindow(window)
        self._latency, self._compute = EventWindow(window), EventWindow(window)
        self._counts = _NodeCounters()
        self._previous_totals: dict[str, int] = {}
        self._previous_engine = EngineCounters()
        self._last_status: tuple[int, str] | None = None
        self._tick_outputs = TickOutputs()
        self._env_planes: PlanesReading | None = None
        self._env_obstacles: MarkerArray | None = None
        # TRACE_ENV: one row of TRACE_COLUMNS per tick / planes message, written on stop
        self._trace_path = os.environ.get(TRACE_ENV) or None
        self._trace: list[tuple] = []

        self._pub_polytope = self.create_publisher(ReachablePolytope, POLYTOPE_TOPIC, qos.OUTPUT)
        self._tick_publishers = {  # the outputs after the end effector, by TickOutputs topic
            POLYTOPES_TOPIC: self.create_publisher(ReachablePolytopeArray, POLYTOPES_TOPIC,
                                                   qos.OUTPUT),
            MARKERS_TOPIC: self.create_publisher(MarkerArray, MARKERS_TOPIC, qos.MARKERS),
        }
        self._pub_diagnostics = self.create_publisher(DiagnosticArray, DIAGNOSTICS_TOPIC,
                                                      qos.DIAGNOSTICS)

        if self.config.robot_use_robot_description:
            self.create_subscription(String, ROBOT_DESCRIPTION_TOPIC, self._on_robot_description,
                                     qos.ROBOT_DESCRIPTION)
            self.get_logger().info("waiting for robot_description")
        else:
            try:
                self._set_engine(ReachableSpaceEngine(self.config, background_hulls=True))
            except ReachableSpaceError as exc:
                raise NodeSetupError(str(exc)) from exc
        self._joint_states = self.create_subscription(
            JointState, JOINT_STATES_TOPIC, self._on_joint_state, qos.JOINT_STATES, raw=True)
        self._tick_timer = None
        self._set_tick_rate(self.config.rate)
        self.create_subscription(EnvironmentPlanes, ENVIRONMENT_PLANES_TOPIC, self._on_planes,
                                 qos.ENVIRONMENT_PLANES, raw=True)
        self.create_subscription(MarkerArray, ENVIRONMENT_OBSTACLES_TOPIC, self._on_obstacles,
                                 qos.ENVIRONMENT_OBSTACLES)
        self.add_on_set_parameters_callback(self._on_set_parameters)
        self.create_timer(self.config.diagnostics_period, self._publish_diagnostics)

    # ------------------------------------------------------------------ parameters
    def _declare_and_read_parameters(self) -> NodeConfig:
        values = {}
        for spec in PARAMETERS:
            empty_list = isinstance(spec.default, list) and not spec.default
            # dynamic typing: `-p rate:=100` (an integer) or `[0, 0, 1, 0]` are accepted and
            # validated by NodeConfig; an empty-list default is declared unset (ROS cannot type
            # []).
            param = self.declare_parameter(spec.name, None if empty_list else spec.default,
                                           _descriptor(spec))
            values[spec.name] = param.value
        try:
            return NodeConfig.from_params(values)
        except ConfigError as exc:
            raise NodeSetupError(f"invalid parameter: {exc}") from exc

    def _on_set_parameters(self, params) -> SetParametersResult:
        ours = {p.name: p.value for p in params if p.name in SPECS}
        if not ours:
            return SetParametersResult(successful=True)
        try:
            new = self.config.with_params(ours)
        except ConfigError as exc:
            return SetParametersResult(successful=False, reason=str(exc))
        if self._engine is not None:
            try:
                self._engine.update(new)
            except ReachableSpaceError as exc:
                return SetParametersResult(successful=False, reason=str(exc))
        old, self.config = self.config, new
        if new.rate != old.rate:
            self._set_tick_rate(new.rate)
        self.get_logger().info(
            "parameters changed: " + ", ".join(f"{k}={v}" for k, v in sorted(ours.items())))
        return SetParametersResult(successful=True)

    # ------------------------------------------------------------------ model
    def _set_engine(self, engine: ReachableSpaceEngine) -> None:
        if self._env_planes is not None:
            self._apply_planes(engine, self._env_planes)
        if self._env_obstacles is not None:
            self._apply_obstacles(engine, self._env_obstacles)
        self._engine = engine
        self._model_state = "ready"
        r = engine.robot
        self.get_logger().info(
            f"model {r.name!r}: {r.n} joints, base {engine.base_frame!r}, end effector "
            f"{r.tip_frame!r}, publishing in frame {self.config.frame_id(engine.base_frame)!r}")
        for note in r.notes:  # what the defaults chose: the tip, locked grippers, shared names
            self.get_logger().info(f"model: {note}")

    def _on_robot_description(self, msg: String) -> None:
        try:
            engine = ReachableSpaceEngine(self.config, urdf_xml=msg.data, background_hulls=True)
        except ReachableSpaceError as exc:
            self._model_state = f"error: {exc}"
            self.get_logger().error(f"cannot use robot_description: {exc}")
            return
        self._set_engine(engine)

    # ------------------------------------------------------------------ inputs
    def _on_joint_state(self, data: bytes) -> None:
        # Raw: the callback keeps the newest serialized state; only the state that is computed
        # is decoded and validated (a state replaced before its tick is dropped unread).
        received = time.monotonic()
        self._inputs.add(received)
        if self._engine is None:
            self._counts.no_model += 1
            return
        self._policy.offer(_Sample(data, received))
        if self._tick_timer is None:  # rate 0: compute now, on the newest state there is
            self._drain_joint_states()
            self._tick()

    def _read(self, engine: ReachableSpaceEngine, data: bytes) -> JointInput | None:
        """Decode and validate one joint state (ros/inputs.py); None (warned, counted) when
        unusable."""
        got = read_joint_state(engine, data)
        if got.problem is not None:
            if got.reading is None:  # undecodable; the engine counts the states it rejects
                self._counts.undecodable += 1
            self._throttle.warn(got.problem.cause, got.problem.text)
            return None
        for note in got.corrections:
            self._throttle.warn(note.cause, note.text)
        return got

    def _on_planes(self, data: bytes) -> None:
        start = time.monotonic()
        try:
            self._read_planes(data)
        finally:
            if self._trace_path:
                self._trace.append(("planes", 0, start, start, 0, 0, 0, 0, time.monotonic()))

    def _read_planes(self, data: bytes) -> None:
        # Raw: the coefficients are read from the bytes as one array (ros/inputs.py), so a
        # 10,000-plane message costs ~0.1 ms, not ~30 ms of Plane objects, on the tick thread.
        decoded = decode_planes(data)
        if isinstance(decoded, InputReport):
            self._counts.undecodable += 1
            self._throttle.warn(decoded.cause, decoded.text)
            return
        reading, rejected = read_planes(decoded)
        for report in rejected:
            self._counts.planes_rejected += 1
            self._throttle.warn(report.cause, report.text)
        self._env_planes = reading  # applied again if the model is (re)built later
        if self._engine is None:
            self.get_logger().info("environment_planes received before the robot model: "
                                   "they apply once it is loaded")
            return
        self._apply_planes(self._engine, reading)

    def _apply_planes(self, engine: ReachableSpaceEngine, reading: PlanesReading) -> None:
        """Hand the planes of one message to the engine."""
        report = apply_planes(engine, reading)
        if report is not None:
            self._counts.planes_rejected += len(reading)
            self._throttle.warn(report.cause, report.text)
            return
        self.get_logger().info(f"environment planes: {len(reading)} active")

    def _on_obstacles(self, msg: MarkerArray) -> None:
        self._env_obstacles = msg  # applied again if the model is (re)built later
        if self._engine is None:
            self.get_logger().info("environment_obstacles received before the robot model: "
                                   "they apply once it is loaded")
            return
        self._apply_obstacles(self._engine, msg)

    def _apply_obstacles(self, engine: ReachableSpaceEngine, msg: MarkerArray) -> None:
        """One environment_obstacles message through the input path (ros/inputs.py)."""
        reading, rejected = read_obstacles(msg, engine.input_frames)
        for report in rejected:
            self._counts.obstacles_rejected += 1
            self._throttle.warn(report.cause, report.text)
        before = len(engine.dynamic_obstacles)
        apply_obstacles(engine, reading)
        if len(reading) != before:  # a moving obstacle streams: log changes of the set only
            self.get_logger().info(f"environment obstacles: {len(reading)} active")

    # ------------------------------------------------------------------ tick
    def _drain_joint_states(self) -> None:
        """Offer the joint states already queued behind the one being handled, so a tick at
        rate 0 computes the newest (and the ones it skips are counted as dropped)."""
        handle = self._joint_states.handle
        try:
            with handle:
                while (taken := handle.take_message(JointState, True)) is not None:
                    now = time.monotonic()
                    self._inputs.add(now)
                    self._policy.offer(_Sample(taken[0], now))
        except InvalidHandle:  # destroyed while shutting down: nothing more to take
            pass

    def _set_tick_rate(self, rate: float) -> None:
        """rate 0: a tick per received state; rate > 0: a steady-clock timer every 1/rate s."""
        if self._tick_timer is not None:
            self.destroy_timer(self._tick_timer)
            self._tick_timer = None
        if rate > 0:
            self._tick_timer = self.create_timer(1.0 / rate, self._tick,
                                                 clock=Clock(clock_type=ClockType.STEADY_TIME))

    def _tick(self) -> None:
        sample = self._policy.take(time.monotonic())
        if sample is None:
            return  # nothing new since the previous tick
        try:
            self._process(sample)
        except Exception as exc:  # never let one state stop the node: report and go on
            self._counts.tick_errors += 1
            self._throttle.warn("tick", f"computation failed: {exc!r}")

    def _process(self, sample: _Sample) -> None:
        engine, config = self._engine, self.config
        if engine is None:
            return
        start = time.monotonic()
        got = self._read(engine, sample.data)
        if got is None:
            return
        reading, stamp_ns = got.reading, got.stamp_ns
        frame_id = config.frame_id(engine.base_frame)
        ee_times = [0.0, 0.0]

        def publish_ee(p) -> None:  # the latency-critical output goes out first
            if config.publish_polytope:
                data = self._tick_outputs.end_effector(p, stamp_ns, frame_id)
                ee_times[0] = time.monotonic()
                self._pub_polytope.publish(data)
                ee_times[1] = time.monotonic()

        result = engine.compute(reading.q, reading.dq, stamp_ns,
                                notes=reading.note_text, on_end_effector=publish_ee)
        computed = time.monotonic()
        self._compute.add(computed, result.compute_ms)
        publishers = self._tick_publishers
        read = [t for t, pub in publishers.items() if pub.get_subscription_count()]
        rest = self._tick_outputs.rest(result, frame_id, config, read)
        built = time.monotonic()
        for topic, msg in rest:
            publishers[topic].publish(msg)
        done = time.monotonic()
        if self._trace_path:
            self._trace.append(("tick", stamp_ns, sample.received, start, *ee_times, computed,
                                built, done))
        self._outputs.add(done)
        self._latency.add(done, (done - sample.received) * 1e3)
        ee = result.ee
        self._last_status = (int(ee.status), ee.status_message)
        self._counts.published += 1

    def write_trace(self) -> None:
        """TRACE_ENV: the recorded rows as CSV (TRACE_COLUMNS; times in monotonic s)."""
        if not self._trace_path:
            return
        with open(self._trace_path, "w", encoding="utf-8") as f:
            f.write(",".join(TRACE_COLUMNS) + "\n")
            f.writelines(",".join(map(str, row)) + "\n" for row in self._trace)

    # ------------------------------------------------------------------ diagnostics
    def _publish_diagnostics(self) -> None:
        config, engine = self.config, self._engine
        if not config.publish_diagnostics:
            return
        now = time.monotonic()
        counts = engine.counters.copy() if engine is not None else EngineCounters()
        totals = {**self._counts.totals(), **counts.totals(),
                  "received": self._inputs.total, "dropped": self._policy.dropped}
        window = _window(totals, self._previous_totals)
        before, self._previous_totals, self._previous_engine = (self._previous_engine, totals,
                                                                counts)
        status, message = self._last_status if self._last_status else (None, "")
        snap = DiagnosticsSnapshot(
            window=config.diagnostics_period, model_state=self._model_state,
            input_rate=self._inputs.rate(now), output_rate=self._outputs.rate(now),
            latency_p50_ms=self._latency.percentile(50, now),
            latency_p99_ms=self._latency.percentile(99, now),
            compute_p50_ms=self._compute.percentile(50, now),
            compute_p99_ms=self._compute.percentile(99, now),
            received=window.get("received", 0), dropped=window.get("dropped", 0),
            rejected=_window(counts.rejected, before.rejected),
            corrected=_window(counts.corrected, before.corrected),
            planes_rejected=window.get("planes rejected", 0), totals=totals,
            active_planes=engine.active_plane_count if engine else 0,
            pending_planes=engine.pending_plane_count if engine else 0,
            active_obstacles=engine.active_obstacle_count if engine else 0,
            last_status=status, last_status_message=message,
            horizon=config.horizon, rate=config.rate)
        name = f"{self.get_fully_qualified_name().lstrip('/')}: reachable space"
        hardware = engine.robot.name if engine else "unknown"
        self._pub_diagnostics.publish(
            diagnostic_array(snap, name, hardware, self.get_clock().now().nanoseconds))



def main(args: list[str] | None = None) -> int:
    """Entry point `reachable_space_node`: spin until SIGINT/SIGTERM, exit 0 (2 on bad setup)."""
    node: ReachableSpaceNode | None = None
    code = 0
    try:
        signal.signal(signal.SIGTERM, signal.SIG_DFL)  # rclpy.init installs the real handler
        transport = fastdds.use_profile()  # before rclpy.init creates the DDS participant
        rclpy.init(args=args)  # installs SIGINT and SIGTERM handlers that shut the context down
        # logged as soon as rclpy logs (its console and log file; /rosout exists only with the
        # node), before the model loads: also when the node cannot start
        rclpy.logging.get_logger(NODE_NAME).info(transport)
        node = ReachableSpaceNode()
        # Everything built so far (model, imports, message classes) lives as long as the node:
        # keep it out of the garbage collector's full passes, whose pauses grow with it and
        # showed up in the latency tail.
        gc.collect()
        gc.freeze()
        executor = Executor()
        executor.add_node(node)
        executor.spin()
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except NodeSetupError as exc:
        print(f"[{NODE_NAME}] error: {exc}", file=sys.stderr, flush=True)
        code = 2
    except Exception as exc:
        if not rclpy.ok():
            pass  # SIGINT/SIGTERM during start-up shut the context down: a clean stop
        elif type(exc).__module__.startswith("rclpy"):  # e.g. a parameter outside its range
            print(f"[{NODE_NAME}] error: {exc}", file=sys.stderr, flush=True)
            code = 2
        else:
            raise
    finally:
        if node is not None:
            node.write_trace()
            node.destroy_node()
        rclpy.try_shutdown()
    return code


if __name__ == "__main__":
    sys.exit(main())
