"""Harness of the node tests: real DDS, the node in its own process (its checkers are tested in
test/test_node_harness.py).

- ``NodeProcess``: ``python -m reachable_space_ros.ros.node`` as a subprocess with parameters,
  namespace and remaps; output to a file; killed on teardown whatever happens.
- ``RosSide``: the test's own rclpy context, node and executor thread; ``collector()`` records
  every message of a topic with its receipt time, ``publisher()`` publishes.
- ``marker_problems(marker)``: what rviz2 would reject or warn about in a Marker.
- ``polytope_problems(msg)``: V-rep / H-rep inconsistencies of a ReachablePolytope.
- ``offline_engine(params)``: the engine the node builds from the same parameters.
"""
from __future__ import annotations

import math
import os
import signal
import subprocess
import sys
import tempfile
import threading
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import rclpy
from geometry_msgs.msg import Point
from rclpy.executors import SingleThreadedExecutor
from rclpy.qos import QoSProfile, ReliabilityPolicy
from visualization_msgs.msg import Marker

from reachable_space_msgs.msg import ReachablePolytope
from reachable_space_ros.app.config import NodeConfig
from reachable_space_ros.app.engine import ReachableSpaceEngine

REPO = Path(__file__).resolve().parents[2]
PANDA_JOINTS = [f"panda_joint{i}" for i in range(1, 8)]
Q_HOME = [0.0, 0.0, 0.0, -math.pi / 2, 0.0, 3 * math.pi / 5, 0.0]
RECEIVE_QOS = QoSProfile(depth=500, reliability=ReliabilityPolicy.RELIABLE)


def _param_text(value: Any) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, (list, tuple)):
        if not value:
            return "[]"
        return "[" + ", ".join(_param_text(v) if not isinstance(v, str) else f"'{v}'"
                               for v in value) + "]"
    return repr(value) if isinstance(value, float) else str(value)


class NodeProcess:
    """The node as a child process (see module docstring)."""

    def __init__(self, params: dict[str, Any] | None = None, namespace: str = "",
                 extra_args: list[str] | None = None) -> None:
        self.params = dict(params or {})
        args = [sys.executable, "-m", "reachable_space_ros.ros.node", "--ros-args"]
        if namespace:
            args += ["-r", f"__ns:={namespace}"]
        for k, v in self.params.items():
            args += ["-p", f"{k}:={_param_text(v)}"]
        args += extra_args or []
        self.log = tempfile.NamedTemporaryFile("w+", prefix="rs_node_", suffix=".log",
                                               delete=False)
        env = dict(os.environ, PYTHONPATH=str(REPO) + os.pathsep + os.environ.get("PYTHONPATH",
                                                                               ""),
                   PYTHONUNBUFFERED="1", RCUTILS_LOGGING_BUFFERED_STREAM="0")
        self.proc = subprocess.Popen(args, stdout=self.log, stderr=subprocess.STDOUT, env=env)

    def output(self) -> str:
        return Path(self.log.name).read_text(errors="replace")

    def wait_exit(self, timeout: float) -> int:
        return self.proc.wait(timeout=timeout)

    def stop(self, sig: int = signal.SIGINT, timeout: float = 15.0) -> int:
        """Send ``sig`` and wait; kill (and fail later on the code) if it does not exit."""
        if self.proc.poll() is None:
            self.proc.send_signal(sig)
            try:
                self.proc.wait(timeout=timeout)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait(timeout=5)
        return self.proc.returncode

    def kill(self) -> None:
        if self.proc.poll() is None:
            self.proc.kill()
            self.proc.wait(timeout=5)
        self.log.close()
        try:
            os.unlink(self.log.name)
        except OSError:
            pass


class Collector:
    """Every message received on one topic, with its receipt time (monotonic)."""

    def __init__(self) -> None:
        self.items: list[tuple[float, Any]] = []
        self._cond = threading.Condition()

    def __call__(self, msg) -> None:
        with self._cond:
            self.items.append((time.monotonic(), msg))
            self._cond.notify_all()

    @property
    def messages(self) -> list:
        with self._cond:
            return [m for _, m in self.items]

    def clear(self) -> None:
        with self._cond:
            self.items.clear()

    def wait_for(self, predicate: Callable[[list], bool], timeout: float) -> bool:
        deadline = time.monotonic() + timeout
        with self._cond:
            while not predicate([m for _, m in self.items]):
                left = deadline - time.monotonic()
                if left <= 0:
                    return False
                self._cond.wait(left)
            return True

    def wait_count(self, n: int, timeout: float) -> bool:
        return self.wait_for(lambda ms: len(ms) >= n, timeout)


class RosSide:
    """The test process's ROS node, spun in a background thread."""

    def __init__(self, name: str = "node_test") -> None:
        self.context = rclpy.Context()
        rclpy.init(context=self.context,
                   signal_handler_options=rclpy.signals.SignalHandlerOptions.NO)
        self.node = rclpy.create_node(name, context=self.context)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self._thread = threading.Thread(target=self._spin, daemon=True)
        self._thread.start()

    def _spin(self) -> None:
        try:
            self.executor.spin()
        except Exception:  # context shut down
            pass

    def collector(self, msg_type, topic: str, qos=RECEIVE_QOS) -> Collector:
        c = Collector()
        self.node.create_subscription(msg_type, topic, c, qos)
        return c

    def publisher(self, msg_type, topic: str, qos=RECEIVE_QOS):
        return self.node.create_publisher(msg_type, topic, qos)

    def wait_matched(self, publisher, timeout: float = 30.0, proc: NodeProcess | None = None
                     ) -> None:
        deadline = time.monotonic() + timeout
        while publisher.get_subscription_count() == 0:
            if proc is not None and proc.proc.poll() is not None:
                raise AssertionError(f"node exited ({proc.proc.returncode}):\n{proc.output()}")
            if time.monotonic() > deadline:
                raise AssertionError(f"no subscriber on {publisher.topic_name}")
            time.sleep(0.05)

    def close(self) -> None:
        self.executor.shutdown(timeout_sec=2.0)  # ends spin() in the thread
        self._thread.join(timeout=5.0)
        self.node.destroy_node()
        rclpy.try_shutdown(context=self.context)


def offline_engine(params: dict[str, Any]) -> ReachableSpaceEngine:
    return ReachableSpaceEngine(NodeConfig.from_params(params))


# ----------------------------------------------------------------------------- checkers
def _finite_point(p: Point) -> bool:
    return all(math.isfinite(v) for v in (p.x, p.y, p.z))


def marker_problems(m: Marker) -> list[str]:
    """What rviz2 (rviz_default_plugins marker validation) rejects or warns about."""
    out = []
    if m.action == Marker.DELETE:
        return out
    if m.action != Marker.ADD:
        out.append(f"unexpected action {m.action}")
    q = m.pose.orientation
    norm = math.sqrt(q.x ** 2 + q.y ** 2 + q.z ** 2 + q.w ** 2)
    if not abs(norm - 1.0) < 1e-6:
        out.append(f"quaternion not unit ({norm})")
    if not _finite_point(m.pose.position):
        out.append("non-finite pose")
    if not all(_finite_point(p) for p in m.points):
        out.append("non-finite point")
    c = m.color
    if not all(0.0 <= v <= 1.0 for v in (c.r, c.g, c.b, c.a)) or c.a <= 0.0:
        out.append(f"colour {c} invalid or transparent")
    if m.colors and len(m.colors) != len(m.points):
        out.append("colors/points length differ")
    s = m.scale
    if m.type == Marker.TRIANGLE_LIST:
        if len(m.points) % 3 or not m.points:
            out.append(f"TRIANGLE_LIST with {len(m.points)} points")
        if (s.x, s.y, s.z) != (1.0, 1.0, 1.0):
            out.append("TRIANGLE_LIST scale must be 1 (it scales the points)")
    elif m.type == Marker.LINE_LIST:
        if len(m.points) % 2 or not m.points:
            out.append(f"LINE_LIST with {len(m.points)} points")
        if not s.x > 0:
            out.append("LINE_LIST scale.x must be > 0")
    elif m.type in (Marker.SPHERE_LIST, Marker.POINTS):
        if not m.points or not (s.x > 0 and s.y > 0 and (m.type == Marker.POINTS or s.z > 0)):
            out.append("point list without points or with zero scale")
    elif m.type == Marker.TEXT_VIEW_FACING:
        if not m.text or not s.z > 0:
            out.append("text empty or scale.z zero")
    else:
        out.append(f"unexpected marker type {m.type}")
    if m.lifetime.sec or m.lifetime.nanosec:
        out.append("lifetime not 0")
    if m.frame_locked:
        out.append("frame_locked")
    if not m.header.frame_id:
        out.append("empty frame_id")
    return out


def polytope_arrays(msg: ReachablePolytope):
    v = np.array([[p.x, p.y, p.z] for p in msg.vertices]).reshape(-1, 3)
    t = np.asarray(msg.triangles, dtype=np.int64).reshape(-1, 3)
    n = np.array([[p.x, p.y, p.z] for p in msg.normals]).reshape(-1, 3)
    d = np.asarray(msg.offsets, float)
    return v, t, n, d


def polytope_problems(msg: ReachablePolytope, tol: float = 1e-7) -> list[str]:
    """Inconsistencies between the V-rep, the H-rep, the volume and the status."""
    v, t, n, d = polytope_arrays(msg)
    out = []
    numbers = [msg.volume, msg.max_gap, msg.horizon, msg.tolerance, msg.compute_time,
               *v.ravel(), *n.ravel(), *d]
    if not all(math.isfinite(x) for x in numbers):
        out.append("non-finite number")
        return out
    if msg.status in (ReachablePolytope.STATUS_EMPTY, ReachablePolytope.STATUS_FAILED):
        if len(v) or len(t) or len(n) or msg.volume != 0.0:
            out.append("EMPTY/FAILED polytope with geometry")
        if not msg.status_message:
            out.append("EMPTY/FAILED without a reason")
        return out
    if len(t) and (t.min() < 0 or t.max() >= len(v)):
        out.append("triangle index out of range")
        return out
    if len(n) != len(d) or not len(n):
        out.append("H-rep sizes")
        return out
    if not np.allclose(np.linalg.norm(n, axis=1), 1.0, atol=1e-9):
        out.append("normals not unit")
    slack = v @ n.T - d  # (V, K) <= 0
    if slack.max() > tol:
        out.append(f"vertex outside its H-rep by {slack.max():.3g}")
    if msg.status == ReachablePolytope.STATUS_OK:
        on = (np.abs(slack) <= 1e-6).sum(axis=0)
        if on.min() < 3:
            out.append("a facet touches fewer than 3 vertices")
        a, b, c = v[t[:, 0]], v[t[:, 1]], v[t[:, 2]]
        vol = float(np.einsum("ij,ij->i", a, np.cross(b, c)).sum() / 6.0)  # outward winding
        if not math.isclose(vol, msg.volume, rel_tol=1e-6, abs_tol=1e-12):
            out.append(f"mesh volume {vol} != volume {msg.volume}")
        # outward winding: each triangle's normal agrees with some facet normal
        tn = np.cross(b - a, c - a)
        area2 = np.linalg.norm(tn, axis=1)
        tn = tn[area2 > 1e-14] / area2[area2 > 1e-14, None]  # sliver triangles have no normal
        if len(tn) and (tn @ n.T).max(axis=1).min() < 1 - 1e-6:
            out.append("a triangle is not wound outward on a facet")
    return out
