"""`reachable-space demo`: the main job on the embedded default, end to end over real DDS.

Starts `reachable_space_node` (the executable `ros2 run` would start) on the Panda, records every
topic it publishes with `reachable-space record`, feeds it a bundled bag with `reachable-space
play`, prints a live line once a second and, when the bag ends, stops everything and names the
MCAP bag it wrote. All three are separate processes on a private DDS domain (localhost only);
so is the Foxglove live view of `--foxglove` (`reachable-space view`, attached over DDS): its
forwarding never holds this process's GIL, which measures the live line's latency.
"""
from __future__ import annotations

import argparse
import math
import os
import queue
import random
import re
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

from reachable_space_ros.core.errors import ReachableSpaceError
from reachable_space_ros.ros import topics as topics_table
from reachable_space_ros.ros.topics import JOINT_STATES_TOPIC, POLYTOPE_TOPIC

HELP = ("run the node on the Panda fed by a bundled bag over DDS, print a live line, "
        "record everything it publishes to MCAP")

NODE_NAME = "reachable_space_node"
IGNORED_TOPICS = {"/rosout", "/parameter_events"}
INPUT_TOPICS = tuple(
    topics_table.absolute(t) for t in topics_table.INPUT_TOPICS
)  # what the node subscribes to
STARTUP_TIMEOUT_S = 60.0
VIEW_URL = re.compile(r"ws://\S+:(\d+)")


def _share_dir() -> Path:
    """Installed share dir of the package, or the source tree for an editable install."""
    source = Path(__file__).resolve().parents[2]
    if (source / "package.xml").is_file():
        return source
    from ament_index_python.packages import get_package_share_directory

    return Path(get_package_share_directory("reachable_space_ros"))


def add_arguments(parser: argparse.ArgumentParser) -> None:
    share = _share_dir()
    parser.add_argument("--bag", type=Path, default=share / "bags" / "panda_free",
                        help="bag to feed the node (default: the bundled free-motion bag)")
    parser.add_argument("--params", type=Path, default=share / "config" / "panda.yaml",
                        help="node parameters file (default: config/panda.yaml)")
    parser.add_argument("-o", "--output", type=Path, default=None,
                        help="bag directory to write (default: out/demo-<time>)")
    parser.add_argument("--rate", type=float, default=1.0, help="playback speed factor")
    parser.add_argument("--duration", type=float, default=None,
                        help="stop after this many seconds of input (from the first joint "
                             "state) even if the bag goes on")
    add_view_arguments(parser, "--foxglove")


def add_view_arguments(parser: argparse.ArgumentParser, switch: str | None = None) -> None:
    """--host/--port of the Foxglove live view (and the switch that turns it on, if any)."""
    from reachable_space_ros.viewer.server import DEFAULT_HOST, DEFAULT_PORT

    if switch is not None:
        parser.add_argument(switch, action="store_true",
                            help="serve a live Foxglove WebSocket view (robot, polytope, "
                                 "diagnostics) while the demo runs; open "
                                 "config/foxglove_layout.json in Foxglove")
    parser.add_argument("--port", type=int, default=DEFAULT_PORT,
                        help=f"Foxglove WebSocket port (default {DEFAULT_PORT}, as "
                             "foxglove_bridge: change it if that one runs)")
    parser.add_argument("--host", default=DEFAULT_HOST,
                        help=f"address to listen on (default {DEFAULT_HOST}; another one is "
                             "reachable from other machines: a warning)")


class DemoError(ReachableSpaceError, RuntimeError):
    """A part of the demo (node, recorder, player) failed; reported as one line, exit 1."""


def _cli(*args: str) -> list[str]:
    return [sys.executable, "-m", "reachable_space_ros.cli.main", *args]


def _node_command(params: Path) -> list[str]:
    exe = Path(sys.prefix) / "lib" / "reachable_space_ros" / NODE_NAME
    base = [str(exe)] if exe.is_file() else [sys.executable, "-m", "reachable_space_ros.ros.node"]
    return [*base, "--ros-args", "--params-file", str(params)]


def _stop(proc: subprocess.Popen | None, timeout: float = 15.0) -> int | None:
    if proc is None or proc.poll() is not None:
        return None if proc is None else proc.returncode
    proc.send_signal(signal.SIGINT)
    try:
        return proc.wait(timeout=timeout)
    except subprocess.TimeoutExpired:
        proc.kill()
        return proc.wait()


def run(args: argparse.Namespace) -> int:
    output = _check_arguments(args)
    os.environ.setdefault("ROS_DOMAIN_ID", str(random.SystemRandom().randint(1, 101)))
    os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")

    from ..ros.session import ros_session
    from ..viewer.live import LiveStats

    stats = LiveStats()
    procs: dict[str, subprocess.Popen] = {}
    if args.foxglove:
        procs["view"] = _start_view(args)
    failure: str | None = None
    with ros_session("reachable_space_demo") as session:
        _subscribe_stats(session.node, stats)
        try:
            _start_node_and_recorder(args, session, procs, output)
            _play_and_report(args, session, procs, stats)
        except DemoError as exc:
            failure = str(exc)
        finally:
            _stop_all(procs)
    return _report(output, failure, session.stop, stats.count)


def _check_arguments(args: argparse.Namespace) -> Path:
    """The output bag directory, once every argument is valid (a CliError otherwise)."""
    from .errors import CliError

    if not (args.bag / "metadata.yaml").is_file():
        raise CliError(f"no rosbag2 bag at {args.bag}")
    if not args.params.is_file():
        raise CliError(f"no parameters file at {args.params}")
    if not (args.rate > 0 and math.isfinite(args.rate)):
        raise CliError(f"--rate must be a positive number, got {args.rate}")
    if args.duration is not None and not (args.duration > 0):
        raise CliError(f"--duration must be > 0, got {args.duration}")
    output: Path = args.output or Path("out") / time.strftime("demo-%Y%m%d-%H%M%S")
    if output.exists():
        raise CliError(f"{output} exists; choose another --output")
    output.parent.mkdir(parents=True, exist_ok=True)
    return output


def _subscribe_stats(node, stats) -> None:
    """The live line's inputs: the joint states played and the polytopes the node publishes."""
    from rclpy.qos import qos_profile_sensor_data
    from sensor_msgs.msg import JointState

    from reachable_space_msgs.msg import ReachablePolytope

    node.create_subscription(JointState, JOINT_STATES_TOPIC, stats.on_joint_state,
                             qos_profile_sensor_data)
    node.create_subscription(ReachablePolytope, POLYTOPE_TOPIC, stats.on_polytope, 10)


def _start_node_and_recorder(args: argparse.Namespace, session, procs: dict, output: Path
                             ) -> None:
    """The node, then the recorder of its output topics once it has advertised them; both
    subscribed before anything plays."""
    node, executor = session.node, session.executor
    print(f"[demo] starting {NODE_NAME} with {args.params}", flush=True)
    procs["node"] = subprocess.Popen(_node_command(args.params))
    topics = _wait_for_publishers(node, executor, procs["node"])
    print(f"[demo] recording {len(topics)} topics, the joint states and the robot's TF "
          f"to {output}", flush=True)
    # The bag shows the robot: the input joint states and, from them, what
    # robot_state_publisher would publish (/robot_description, /tf_static, /tf).
    procs["record"] = subprocess.Popen(
        _cli("record", "-o", str(output), "--topics", *topics, INPUT_TOPICS[0],
             "--robot-tf", str(args.params)), stdout=subprocess.DEVNULL)
    # Data flows once the recorder (and the live view) have subscribed (they start slowly on a
    # loaded host).
    from ..bag.recorder import RECORDER_NODE

    _wait_for_subscribers(node, executor, procs["record"], RECORDER_NODE, topics, "the recorder")
    if "view" in procs:
        from ..viewer.bridge import VIEW_NODE_NAME

        _wait_for_subscribers(node, executor, procs["view"], VIEW_NODE_NAME,
                              [topics_table.absolute(POLYTOPE_TOPIC), INPUT_TOPICS[0]],
                              "the live view")
    _spin_for(executor, 0.5)


def _play_and_report(args: argparse.Namespace, session, procs: dict, stats) -> None:
    """Plays the bag (the node's inputs it has), printing the live line once a second, until
    it ends, --duration passes or the user stops; DemoError if the node exits."""
    from ..bag.bagio import topics as bag_topics

    executor = session.executor
    print(f"[demo] playing {args.bag} at rate {args.rate}", flush=True)
    # the node's inputs the bag has (panda_free has no obstacles, panda_scene no planes)
    present = {t.topic for t in bag_topics(args.bag)}
    procs["play"] = subprocess.Popen(
        _cli("play", str(args.bag), "--rate", str(args.rate), "--topics",
             *[t for t in INPUT_TOPICS if t in present],
             "--wait-for-subscribers", "10"), stdout=subprocess.DEVNULL)
    stats.started = time.monotonic()
    next_line = stats.started + 1.0
    while procs["play"].poll() is None and not session.stop:
        executor.spin_once(timeout_sec=0.05)
        if time.monotonic() >= next_line:
            print(stats.line(), flush=True)
            next_line += 1.0
        # --duration counts from the first joint state: a player that starts slowly on
        # a loaded host still plays that long.
        if (args.duration is not None and stats.first_input is not None
                and time.monotonic() - stats.first_input > args.duration):
            _stop(procs["play"])
        if procs["node"].poll() is not None:
            raise DemoError(f"{NODE_NAME} exited with code {procs['node'].returncode}")
        if "view" in procs and procs["view"].poll() is not None:
            raise DemoError(f"the live view exited with code {procs['view'].returncode}")
    _spin_for(executor, 1.0)  # the last ticks
    print(stats.line(), flush=True)


def _stop_all(procs: dict) -> None:
    """Stops the player, the node, then the recorder and the live view (last: they keep the
    final messages)."""
    for name in ("play", "node", "record", "view"):
        _stop(procs.get(name))


def _report(output: Path, failure: str | None, interrupted: bool, polytopes: int) -> int:
    """Names the bag written and its topics; the exit code (1: failed or no polytope, 130:
    interrupted)."""
    from ..bag.bagio import topics as bag_topics

    if not (output / "metadata.yaml").is_file():
        print(f"[demo] error: the recorder wrote no bag at {output}", file=sys.stderr)
        return 1
    summary = ", ".join(f"{t.topic}: {t.count}" for t in bag_topics(output))
    print(f"[demo] wrote {output.resolve()} ({summary})", flush=True)
    if failure is not None:
        print(f"[demo] error: {failure}", file=sys.stderr)
        return 1
    if interrupted:
        return 130
    return 0 if polytopes > 0 else 1


def _start_view(args: argparse.Namespace) -> subprocess.Popen:
    """The Foxglove live view of the demo's robot as its own process (`reachable-space view
    --quiet`, attached over DDS), once it serves. Its stderr is held until then (a port taken:
    its error line becomes a CliError), then passed on (warnings)."""
    from .errors import CliError

    proc = subprocess.Popen(
        _cli("view", "--params", str(args.params), "--host", args.host, "--port",
             str(args.port), "--quiet"), stdout=subprocess.PIPE, stderr=subprocess.PIPE,
        text=True)
    assert proc.stdout is not None and proc.stderr is not None
    urls: queue.Queue[str | None] = queue.Queue()
    held: list[str] = []
    serving = threading.Event()
    lock = threading.Lock()

    def read_stdout(stream) -> None:
        for line in stream:
            if VIEW_URL.search(line):
                urls.put(line)
        urls.put(None)

    def read_stderr(stream) -> None:
        for line in stream:
            with lock:
                if serving.is_set():
                    sys.stderr.write(line)
                else:
                    held.append(line)

    threading.Thread(target=read_stdout, args=(proc.stdout,), daemon=True).start()
    reader = threading.Thread(target=read_stderr, args=(proc.stderr,), daemon=True)
    reader.start()
    try:
        line = urls.get(timeout=STARTUP_TIMEOUT_S)
    except queue.Empty:
        line = None
    if line is not None and (m := VIEW_URL.search(line)):
        with lock:
            sys.stderr.writelines(held)
            serving.set()
        print(f"[demo] Foxglove live view on ws://{args.host}:{m.group(1)} "
              f"(layout: {_share_dir() / 'config' / 'foxglove_layout.json'})", flush=True)
        return proc
    _stop(proc)
    reader.join(timeout=5.0)
    reason = next((e.strip() for e in reversed(held) if e.strip()), "it printed nothing")
    raise CliError(f"the Foxglove live view did not start: {reason.split(': error: ')[-1]}")


def _spin_for(executor, seconds: float) -> None:
    deadline = time.monotonic() + seconds
    while time.monotonic() < deadline:
        executor.spin_once(timeout_sec=0.05)


def _wait_for_subscribers(node, executor, proc: subprocess.Popen, name: str,
                          topics: list[str], what: str) -> None:
    """Until the node `name` (the process `proc`) subscribes to every topic (it subscribes as
    they appear)."""
    deadline = time.monotonic() + STARTUP_TIMEOUT_S
    while time.monotonic() < deadline:
        if proc.poll() is not None:
            raise DemoError(f"{what} exited with code {proc.returncode} during start-up")
        executor.spin_once(timeout_sec=0.1)
        if all(any(i.node_name == name for i in node.get_subscriptions_info_by_topic(t))
               for t in topics):
            return
    raise DemoError(f"{what} did not subscribe within {STARTUP_TIMEOUT_S} s")


def _wait_for_publishers(node, executor, proc: subprocess.Popen) -> list[str]:
    """The node's own output topics, once it has advertised its polytope topic."""
    deadline = time.monotonic() + STARTUP_TIMEOUT_S
    while time.monotonic() < deadline:
        if proc.poll() is not None:
            raise DemoError(f"{NODE_NAME} exited with code {proc.returncode} during start-up")
        executor.spin_once(timeout_sec=0.1)
        names = {(n, ns) for n, ns in node.get_node_names_and_namespaces()}
        for name, ns in names:
            if name != NODE_NAME:
                continue
            pubs = [t for t, _ in node.get_publisher_names_and_types_by_node(name, ns)
                    if t not in IGNORED_TOPICS]
            if any(t.endswith(POLYTOPE_TOPIC) for t in pubs):
                return sorted(pubs)
    raise DemoError(f"{NODE_NAME} did not advertise {POLYTOPE_TOPIC} within {STARTUP_TIMEOUT_S} s")
