#!/usr/bin/env python3
"""End-to-end latency and throughput of reachable_space_node over real DDS.

    PYTHONPATH=. python benchmarks/bench_node_latency.py [--duration 5] [--only ee100,ee1k,arm]
        [--model outer]     # the node's `model` parameter in every scenario (default linear)
        [--horizon 0.5]     # the node's `horizon` parameter in every scenario (default: its own)
        [--trace 5]         # the 5 largest output gaps of each scenario, traced tick by tick
        [--markers]         # subscribe to the markers as well (rviz2): the node then builds them

`--trace N`: the node records the times of each tick and planes message (ros/node.py
TRACE_ENV, the host's monotonic clock) and this process lines them up with its receipts; for
the N largest gaps between received polytopes it prints where the late one's time went: the
joint state's delivery (sent -> received by the node), its wait for the executor (received ->
tick start: an earlier tick or a planes callback still running), the planes callbacks in that
wait, the tick up to the end-effector message built (decode, compute, serialisation), its
publish() call, the delivery to this process, the rest of the previous tick (the
envelopes, polytopes array and markers built and published after the end effector), the time
since the last planes message reached the node and the late message's size (a message over
the publisher's shared-memory segment was resent: ros/fastdds.py).

For each scenario the node runs as its own process (isolated ROS_DOMAIN_ID, localhost only);
this process publishes sensor_msgs/JointState along a smooth trajectory at the input rate and
measures, per computed state, the time from `publish()` to the receipt of its polytope: the
serialized message handed to a raw subscription, matched by its header stamp ("latency"), and
the same plus rclpy's deserialization into message objects ("decoded": what an rclpy consumer
that decodes every polytope sees; rviz2 and Foxglove decode in their own code). By default
(`--decode after`) the messages are kept and decoded after the measured window, each one's
decoding time added to its receipt latency: decoding inline (`--decode inline`, the earlier
runs) costs the receiving process ~7 ms of CPU per 10,000-vertex polytope (`planes10k_cut`),
so at 100 Hz the receiver, on the same 2 cores, fell behind its input (its queue held the
messages: latency ~0.9 s, output ~53 Hz at the receiver) and took the node's CPU. CPU use of the
node process comes from /proc/<pid>/stat (utime + stime). The references measured in the same
run are the offline engine (app.engine, same parameters, same states, in this process): "p99
ratio node/offline" = node latency / offline compute time, and the bare relay (the ROS path
alone, below): "p99 ratio node/relay" tells what the node adds to the ROS path whatever the
host's speed at the time (the p99 of both moves with it).

Scenarios and targets (issue 4):
  relay   reference: a bare rclpy relay (no computation), 100 Hz     ROS path latency
  ee100   end-effector polytope, 100 Hz input, rate 0 (every state)   p99 latency <= 5 ms
  ee1k    end-effector polytope, 1 kHz input, rate 100                steady 100 Hz output
  arm     whole-arm envelope (arm_geometry segments), 100 Hz, rate 0  output >= 30 Hz
  armbox  whole-arm envelope of the collision boxes, 100 Hz, rate 0   (reported, no target)
  planes10k_far / planes10k_cut (issue 14): ee100 with a 10,000-plane EnvironmentPlanes each
          second (3 sets in turn) at 0.3-1.0 m (none cuts) / 0.12 m (all around the
          polytope)                                                   100 Hz, max gap <= 20 ms
"""
from __future__ import annotations

import argparse
import dataclasses
import math
import os
import random
import signal
import struct
import subprocess
import sys
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))
os.environ.setdefault("ROS_DOMAIN_ID", str(random.SystemRandom().randint(110, 200)))
os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"

import numpy as np  # noqa: E402
import rclpy  # noqa: E402
from rclpy.executors import SingleThreadedExecutor  # noqa: E402
from rclpy.qos import QoSProfile, ReliabilityPolicy  # noqa: E402
from rclpy.serialization import deserialize_message, serialize_message  # noqa: E402
from sensor_msgs.msg import JointState  # noqa: E402

from reachable_space_msgs.msg import ReachablePolytope, ReachablePolytopeArray  # noqa: E402
from reachable_space_ros.app.config import NodeConfig  # noqa: E402
from reachable_space_ros.app.engine import ReachableSpaceEngine  # noqa: E402
from reachable_space_ros.ros.messages import joint_state_msg  # noqa: E402

JOINTS = [f"panda_joint{i}" for i in range(1, 8)]
Q_HOME = np.array([0.0, 0.0, 0.0, -math.pi / 2, 0.0, 3 * math.pi / 5, 0.0])
CLK_TCK = os.sysconf("SC_CLK_TCK")
_STAMP = struct.Struct("<iI")  # builtin_interfaces/Time right after the CDR header


@dataclass
class Scenario:
    name: str
    input_hz: float
    params: dict
    topic: str = "reachable_space/polytope"
    msg_type: type = ReachablePolytope
    target: str = ""
    # 10,000 planes each second at these distances [m], published serialized (raw): the
    # sender's own conversion of the message object is not the node's cost
    planes: tuple[float, float] | None = None


# The reference of the ROS path: a minimal rclpy relay (joint state in -> empty polytope with the
# same stamp out, same QoS and executor as the node), so "node - relay" is what the node adds.
RELAY = """
import rclpy
from rclpy.executors import ExternalShutdownException
from reachable_space_msgs.msg import ReachablePolytope
from sensor_msgs.msg import JointState
from reachable_space_ros.ros import qos
rclpy.init()
node = rclpy.create_node("relay")
pub = node.create_publisher(ReachablePolytope, "reachable_space/polytope", qos.OUTPUT)
def relay(msg):
    out = ReachablePolytope()
    out.header = msg.header
    pub.publish(out)
node.create_subscription(JointState, "joint_states", relay, qos.JOINT_STATES)
try:
    rclpy.spin(node)
except (KeyboardInterrupt, ExternalShutdownException):
    pass
"""

SCENARIOS = {
    "relay": Scenario("relay", 100.0, {}, target="(reference: ROS path only)"),
    "ee100": Scenario("ee100", 100.0, {"rate": 0.0}, target="p99 latency <= 5 ms"),
    "ee1k": Scenario("ee1k", 1000.0, {"rate": 100.0}, target="output steady 100 Hz"),
    "arm": Scenario("arm", 100.0, {"rate": 0.0, "arm_envelope": True,
                                   "arm_geometry": "segments", "publish.polytope": False},
                    "reachable_space/polytopes", ReachablePolytopeArray, "output >= 30 Hz"),
    "armbox": Scenario("armbox", 100.0, {"rate": 0.0, "arm_envelope": True,
                                         "arm_geometry": "boxes", "publish.polytope": False},
                       "reachable_space/polytopes", ReachablePolytopeArray, "(reported)"),
    "planes10k_far": Scenario("planes10k_far", 100.0, {"rate": 0.0},
                              target="100 Hz, max gap <= 20 ms", planes=(0.3, 1.0)),
    "planes10k_cut": Scenario("planes10k_cut", 100.0, {"rate": 0.0},
                              target="100 Hz, max gap <= 20 ms", planes=(0.12, 0.12)),
}


def plane_messages(dist: tuple[float, float], count: int = 10000, variants: int = 3) -> list:
    """EnvironmentPlanes with `count` random unit normals at U(dist) from the tool's position
    at Q_HOME (a new set each second, cycling through `variants`)."""
    from reachable_space_ros.core import RobotModel, StateEvaluator
    from reachable_space_ros.ros.messages import planes_to_msg

    robot = RobotModel.panda()
    ev = StateEvaluator(robot)
    ev.evaluate(Q_HOME, np.zeros(7))
    centre = ev.point(robot.tip_frame).x
    rng = np.random.default_rng(14)
    out = []
    for _ in range(variants):
        A = rng.normal(size=(count, 3))
        A /= np.linalg.norm(A, axis=1, keepdims=True)
        out.append(planes_to_msg(A, A @ centre + rng.uniform(*dist, count), 0, "panda_link0"))
    return out


def state_at(t: float) -> tuple[list[float], list[float]]:
    """A smooth motion around Q_HOME: q = q0 + 0.3 sin(w t + phi_i)."""
    w = 2 * math.pi * 0.2
    phase = np.arange(7) * 0.7
    q = Q_HOME + 0.3 * np.sin(w * t + phase)
    dq = 0.3 * w * np.cos(w * t + phase)
    return q.tolist(), dq.tolist()


def _param_text(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    return repr(v) if isinstance(v, float) else str(v)


def cpu_seconds(pid: int) -> float:
    """utime + stime of a process [s] from /proc/<pid>/stat (fields 14 and 15)."""
    text = Path(f"/proc/{pid}/stat").read_text()
    fields = text[text.rindex(")") + 2:].split()
    return (int(fields[11]) + int(fields[12])) / CLK_TCK


@dataclass
class Measurement:
    published: int = 0
    latencies_ms: list[float] = field(default_factory=list)
    decoded_ms: list[float] = field(default_factory=list)  # receipt + rclpy deserialization
    arrivals: list[float] = field(default_factory=list)
    stamps: list[int] = field(default_factory=list)     # of each arrival
    sizes: list[int] = field(default_factory=list)      # of each arrival [bytes]
    trace: list[dict] = field(default_factory=list)     # --trace: the node's rows (TRACE_ENV)
    sent_at: dict[int, float] = field(default_factory=dict)   # --trace: stamp -> publish [s]
    cpu_percent: float = 0.0
    duration: float = 0.0
    offline_ms: list[float] = field(default_factory=list)


def run_scenario(sc: Scenario, duration: float, decode: str = "after",
                 trace: bool = False, markers: bool = False) -> Measurement:
    if sc.name == "relay":
        args = [sys.executable, "-c", RELAY]
    else:
        args = [sys.executable, "-m", "reachable_space_ros.ros.node", "--ros-args"]
    for k, v in sc.params.items():
        args += ["-p", f"{k}:={_param_text(v)}"]
    env = dict(os.environ, PYTHONPATH=str(REPO))
    trace_file = None
    if trace and sc.name != "relay":
        import tempfile

        from reachable_space_ros.ros.node import TRACE_ENV
        trace_file = Path(tempfile.mkstemp(prefix="node_trace_", suffix=".csv")[1])
        env[TRACE_ENV] = str(trace_file)
    proc = subprocess.Popen(args, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    context = rclpy.Context()
    rclpy.init(context=context, signal_handler_options=rclpy.signals.SignalHandlerOptions.NO)
    node = rclpy.create_node("bench_node_latency", context=context)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(node)
    sent: dict[int, int] = {}   # stamp -> publish time (monotonic ns)
    m = Measurement()
    measuring = threading.Event()
    lock = threading.Lock()
    received: list[tuple[float, bytes]] = []   # --decode after: (latency ms, message)

    def on_result(data: bytes) -> None:
        # receipt: the serialized message reaches this process (raw subscription; the header
        # stamp is the first field of both output types); decoding it into Python objects is
        # the consumer's own cost, measured separately
        now = time.monotonic_ns()
        sec, nanosec = _STAMP.unpack_from(data, 4)
        stamp = sec * 1_000_000_000 + nanosec
        with lock:
            t_pub = sent.get(stamp)
        if t_pub is not None and measuring.is_set():
            m.latencies_ms.append((now - t_pub) * 1e-6)
            m.arrivals.append(now * 1e-9)
            m.stamps.append(stamp)
            m.sizes.append(len(data))
            if decode == "inline":
                deserialize_message(data, sc.msg_type)
                m.decoded_ms.append((time.monotonic_ns() - t_pub) * 1e-6)
            else:
                received.append(((now - t_pub) * 1e-6, data))

    node.create_subscription(sc.msg_type, sc.topic, on_result,
                             QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE),
                             raw=True)
    if markers:   # as rviz2 would: the node builds its markers only while someone reads them
        from visualization_msgs.msg import MarkerArray

        from reachable_space_ros.ros import qos
        node.create_subscription(MarkerArray, "reachable_space/markers", lambda data: None,
                                 qos.MARKERS, raw=True)
    pub = node.create_publisher(JointState, "joint_states",
                                QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE))
    planes_pub, plane_msgs, plane_raw = None, [], []
    if sc.planes is not None:
        from reachable_space_msgs.msg import EnvironmentPlanes
        from reachable_space_ros.ros import qos
        planes_pub = node.create_publisher(EnvironmentPlanes, "environment_planes",
                                           qos.ENVIRONMENT_PLANES)
        plane_msgs = plane_messages(sc.planes)
        # serialized once here: rclpy converting a 10,000-plane message object costs this
        # sending thread 10-30 ms each time, which delayed the next joint state by as much
        # (earlier runs: the 'far' max gap of ~21 ms was that stall, not the node)
        plane_raw = [serialize_message(m) for m in plane_msgs]
    spinner = threading.Thread(target=executor.spin, daemon=True)
    spinner.start()
    try:
        deadline = time.monotonic() + 60
        while pub.get_subscription_count() == 0 or node.count_publishers(sc.topic) == 0:
            if proc.poll() is not None or time.monotonic() > deadline:
                raise RuntimeError(f"node did not start: {proc.stderr.read().decode()[-2000:]}")
            time.sleep(0.05)
        period = 1.0 / sc.input_hz
        t0 = time.monotonic()
        warmup = 1.0
        cpu0 = wall0 = None
        k = 0
        while True:
            t_next = t0 + k * period
            now = time.monotonic()
            if t_next > now:
                time.sleep(t_next - now)
            elapsed = time.monotonic() - t0
            if cpu0 is None and elapsed >= warmup:
                measuring.set()
                cpu0, wall0 = cpu_seconds(proc.pid), time.monotonic()
            if elapsed >= warmup + duration:
                break
            q, dq = state_at(elapsed)
            stamp = time.time_ns()
            msg = joint_state_msg(JOINTS, q, dq, stamp)
            with lock:
                sent[stamp] = time.monotonic_ns()
            pub.publish(msg)
            if planes_pub is not None and k % int(sc.input_hz) == 0:   # every second
                planes_pub.publish(plane_raw[(k // int(sc.input_hz)) % len(plane_raw)])
            if measuring.is_set():
                m.published += 1
            k += 1
        # Rates are per second of the sending window: the drain below only collects results of
        # states sent inside it (dividing by window + drain read a perfect 100 Hz as 97 Hz).
        m.duration = time.monotonic() - wall0
        time.sleep(0.3)  # results in flight
        measuring.clear()
        m.cpu_percent = 100.0 * (cpu_seconds(proc.pid) - cpu0) / (time.monotonic() - wall0)
    finally:
        proc.send_signal(signal.SIGINT)
        try:
            proc.wait(timeout=15)
        except subprocess.TimeoutExpired:
            proc.kill()
        executor.shutdown(timeout_sec=2.0)
        spinner.join(timeout=5)
        node.destroy_node()
        rclpy.try_shutdown(context=context)
    if trace_file is not None:
        import csv
        with open(trace_file, encoding="utf-8") as f:
            m.trace = [{k: v if k == "event" else int(v) if k == "stamp_ns" else float(v)
                        for k, v in row.items()} for row in csv.DictReader(f)]
        trace_file.unlink()
        m.sent_at = {st: t * 1e-9 for st, t in sent.items()}
    for latency, data in received:   # --decode after: each message's decoding time
        t = time.perf_counter()
        deserialize_message(data, sc.msg_type)
        m.decoded_ms.append(latency + (time.perf_counter() - t) * 1e3)
    received.clear()
    # reference in the same run: the offline engine on the same kind of states
    engine = ReachableSpaceEngine(NodeConfig.from_params(sc.params))
    if plane_msgs:
        from reachable_space_ros.ros.messages import planes_from_msg
        engine.set_environment_planes(planes_from_msg(plane_msgs[0]).planes)
    for i in range(60 if sc.name != "relay" else 0):
        q, dq = state_at(i * 0.01)
        t = time.perf_counter()
        engine.process(JOINTS, q, dq, i + 1)
        m.offline_ms.append((time.perf_counter() - t) * 1e3)
    return m


def pct(values, p) -> float:
    return float(np.percentile(values, p)) if len(values) else float("nan")


def report(sc: Scenario, m: Measurement, relay_p99: float) -> str:
    n_out = len(m.latencies_ms)
    out_hz = n_out / m.duration if m.duration else 0.0
    gaps = np.diff(m.arrivals) * 1e3 if n_out > 1 else np.array([])
    off50, off99 = pct(m.offline_ms, 50), pct(m.offline_ms, 99)
    lat50, lat99 = pct(m.latencies_ms, 50), pct(m.latencies_ms, 99)
    ratio = lat99 / off99 if m.offline_ms else float("nan")
    return (f"| {sc.name} | {sc.input_hz:g} | {sc.params.get('rate', 0.0):g} | "
            f"{m.published / m.duration:.0f} | {out_hz:.1f} | {lat50:.2f} | {lat99:.2f} | "
            f"{pct(m.decoded_ms, 50):.2f} / {pct(m.decoded_ms, 99):.2f} | "
            f"{pct(gaps, 50):.1f} / {pct(gaps, 99):.1f} / {pct(gaps, 100):.1f} | "
            f"{m.cpu_percent:.0f} | "
            f"{off50:.2f} / {off99:.2f} | {ratio:.2f} | {lat99 / relay_p99:.2f} | {sc.target} |")


def trace_report(sc: Scenario, m: Measurement, count: int) -> str:
    """The `count` largest gaps between received polytopes, each late tick's time split
    (module docstring, --trace), in ms."""
    ticks = {r["stamp_ns"]: r for r in m.trace if r["event"] == "tick"}
    planes = [r for r in m.trace if r["event"] == "planes"]
    gaps = np.diff(m.arrivals) * 1e3 if len(m.arrivals) > 1 else np.array([])
    lines = [f"\n{sc.name}: the {count} largest gaps (ms; node trace, host monotonic clock)\n",
             "| gap | joint state delivery | wait for the executor | planes callbacks in it |"
             " tick to ee built | ee publish() | ee delivery | previous tick after its ee |"
             " since the last planes message | ee message kB |",
             "| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |"]
    for k in np.argsort(gaps)[::-1][:count]:
        late, prev = ticks.get(m.stamps[k + 1]), ticks.get(m.stamps[k])
        if late is None or prev is None:
            continue
        sent = m.sent_at.get(m.stamps[k + 1], float("nan"))
        cb = sum(r["done"] - r["start"] for r in planes
                 if late["received"] <= r["start"] <= late["start"]
                 or prev["done"] <= r["start"] <= late["start"])
        ms = [late["received"] - sent, late["start"] - late["received"], cb,
              late["ee_built"] - late["start"], late["ee_published"] - late["ee_built"],
              m.arrivals[k + 1] - late["ee_published"], prev["done"] - prev["ee_published"]]
        before = [r["start"] for r in planes if r["start"] <= late["ee_published"]]
        ms.append(late["ee_published"] - max(before) if before else float("nan"))
        lines.append(f"| {gaps[k]:.1f} | " + " | ".join(f"{1e3 * v:.2f}" for v in ms)
                     + f" | {m.sizes[k + 1] / 1e3:.0f} |")
    return "\n".join(lines)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--duration", type=float, default=5.0, help="measured seconds per "
                        "scenario (after 1 s warm-up)")
    parser.add_argument("--only", default=",".join(SCENARIOS), help="comma-separated scenarios")
    parser.add_argument("--decode", choices=("after", "inline"), default="after",
                        help="decode each received polytope after the measured window (its "
                        "decoding time added to its latency) or inline in the receiving "
                        "callback (the receiver then competes with the node for the CPU)")
    parser.add_argument("--model", default="linear",
                        help="the node's model parameter in every scenario (linear, outer, ...)")
    parser.add_argument("--horizon", type=float, default=None,
                        help="the node's horizon parameter t_h [s] in every scenario (default: "
                        "the node's default)")
    parser.add_argument("--markers", action="store_true",
                        help="subscribe to reachable_space/markers too (raw, not decoded), as "
                        "rviz2 would: the node builds its markers only for a subscriber")
    parser.add_argument("--trace", type=int, default=0, metavar="N",
                        help="trace the N largest output gaps of each scenario tick by tick "
                        "(the node's times, module docstring)")
    args = parser.parse_args()
    overrides: dict = {} if args.model == "linear" else {"model": args.model}
    if args.horizon is not None:
        overrides["horizon"] = args.horizon
    for key, sc in SCENARIOS.items():
        if key != "relay" and overrides:
            SCENARIOS[key] = dataclasses.replace(sc, params={**sc.params, **overrides})
    sys.setswitchinterval(0.0005)  # the receiving thread must not wait for the GIL
    names = [n.strip() for n in args.only.split(",") if n.strip()]
    if "relay" in names:  # the reference of the last column: measured first
        names = ["relay"] + [n for n in names if n != "relay"]
    results = {}
    for name in names:
        print(f"running {name} ({args.duration:g} s) ...", file=sys.stderr, flush=True)
        results[name] = run_scenario(SCENARIOS[name], args.duration, args.decode,
                                     trace=args.trace > 0, markers=args.markers)
    relay_p99 = pct(results["relay"].latencies_ms, 99) if "relay" in results else float("nan")
    rows = [report(SCENARIOS[n], m, relay_p99) for n, m in results.items()]
    print(f"command: PYTHONPATH=. python benchmarks/bench_node_latency.py --duration "
          f"{args.duration:g} --only {','.join(names)} --model {args.model} --decode "
          f"{args.decode}"
          + (f" --horizon {args.horizon:g}" if args.horizon is not None else "")
          + (f" --trace {args.trace}" if args.trace else "")
          + (" --markers" if args.markers else ""))
    print(f"machine: {os.cpu_count()} cpus, load {os.getloadavg()[0]:.2f}")
    print(
        "| scenario | input Hz | rate | sent Hz | output Hz | latency p50 ms | latency p99 ms "
        "| decoded p50 / p99 ms | gap p50 / p99 / max ms | node CPU % "
        "| offline compute p50 / p99 ms "
        "| p99 ratio node/offline | p99 ratio node/relay | target |"
    )
    print("| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |")
    for row in rows:
        print(row)
    for name, m in results.items():
        if m.trace:
            print(trace_report(SCENARIOS[name], m, args.trace))
    return 0


if __name__ == "__main__":
    sys.exit(main())
