"""The demo's own output rate and latency with and without the Foxglove live view, in one run.

    ROS_DOMAIN_ID=K PYTHONPATH=. python benchmarks/bench_live_view.py [--duration 10]
        [--pairs 4] [--modes off,view] [--client after|inline] [--profile FILE]
    ROS_DOMAIN_ID=K PYTHONPATH=. python benchmarks/bench_live_view.py --writer-cost ROUNDS

Runs `reachable-space demo --duration D` in cycles, one run per mode of ``--modes`` (the first
the reference), the order rotating from cycle to cycle (off, view / view, off for two), and
prints for each run the demo's own numbers: the median output rate of its per-second live lines
(the first 2 s and the final line left out) and the latency p50 / p99 of its last line (joint
state -> polytope receipt, the last 500 states). Modes (``MODES``): ``off`` (no view), ``view``
(`--foxglove` and a real WebSocket client, subprotocol foxglove.sdk.v1, subscribed to every
channel the server advertises), ``view-inline`` (the same, its client the `websockets` library
receiving every message during the run), ``view-layout`` (the client subscribed only to the
channels config/foxglove_layout.json shows, as the Foxglove app with it: no /joint_states,
polytope array or scene), ``view-noclient`` (`--foxglove`, nobody connects),
``raw`` / ``raw-joints`` / ``raw-outputs`` (no view: a bare subscriber process with the view's
raw subscriptions, their QoS and its idle priority, taking and dropping every message; all of
them, the joint states only, the node's outputs only): the parts of what a view costs.

The client (``--client``): the Foxglove app runs on another machine or at least is not part of
the demo, so by default (``after``) the client costs these 2 cores as little as it can while
the demo measures: it moves the bytes off its socket every 50 ms and splits and decodes them
(the polytopes with the schema the server advertised, checked finite) after the run, as
bench_node_latency.py's `--decode after` does. ``inline`` was this benchmark's method up to
session 7: a `websockets` client in this process receiving ~400 messages a second at normal
priority, on the cores the node needs.

For every run it also gives the CPU time (user + system, from /proc, once per live line) per
polytope the demo received, from its first live line to its last, of each process: demo, node,
record, play, view (split by thread: main: the Python loop; dds; websocket: the SDK's server;
other), raw, and bench (this process: its client); and the scheduling policies of the view's
threads (all SCHED_IDLE unless the kernel refused). CPU time hardly depends on the machine's
load, unlike latency.

The verdict is a paired test per mode and metric (rate, p50, p99): the differences mode -
reference of the cycles, their median and its distribution-free sign-test interval (at least
85 % coverage; with 4 cycles [min, max] at 87.5 %), against a margin: the median absolute
difference between two reference runs (the demo's own run-to-run noise; at least the live
line's resolution). A metric is UNCHANGED iff its whole interval lies within +-margin, HIGHER /
LOWER iff beyond it, else INCONCLUSIVE; with ``--modes off,view`` the target is met iff all
three are unchanged. With 4-6 cycles the interval is [min, max], so one run disturbed by the
machine's load makes a metric inconclusive; 7 give [2nd, 6th] at 87.5 % (one outlier on each
side tolerated). --profile runs the view's loop under cProfile (its thread's CPU time) and
prints the top functions of the last run. ``--writer-cost`` measures (``writer_cost``) what one
more reader process costs a DDS writer per message.
"""
from __future__ import annotations

import argparse
import asyncio
import base64
import itertools
import json
import math
import os
import re
import signal
import socket
import statistics
import struct
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path
from typing import Any

import websockets

from reachable_space_ros.cli.view import PROFILE_ENV

LINE = re.compile(r"\]\s+([\d.]+) s \|\s*([\d.]+) ticks/s \| latency p50\s+([\d.na]+) ms "
                  r"p99\s+([\d.na]+) ms")
URL = re.compile(r"ws://[\d.]+:(\d+)")
POLYTOPES = re.compile(r"\| polytopes (\d+)")
TICK_S = 1.0 / os.sysconf("SC_CLK_TCK")
SUBPROTOCOL = "foxglove.sdk.v1"
POLYTOPE_CHANNEL = "/reachable_space/polytope"
READ_PERIOD_S = 0.05  # --client after: how often it moves the bytes off its socket


def _cpu_s(pid: int) -> float | None:
    """User + system CPU seconds of process ``pid`` so far (None once it is gone)."""
    try:
        fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    except OSError:
        return None
    return (int(fields[11]) + int(fields[12])) * TICK_S


def _thread_group(pid: int, tid: int, name: str) -> str:
    """Which part of the view a thread is: the Python main thread (rclpy's executor, the
    parsing, the SDK's log calls), DDS (Cyclone's dds.* threads), the WebSocket server
    (the SDK's tokio threads), or other."""
    if tid == pid:
        return "main"
    if name.startswith("dds."):
        return "dds"
    if name.startswith("tokio"):
        return "websocket"
    return "other"


def _threads_cpu_s(pid: int) -> dict[str, float]:
    """CPU seconds of process ``pid`` so far, per thread group (``_thread_group``)."""
    out: dict[str, float] = {}
    for task in Path(f"/proc/{pid}/task").glob("*"):
        try:
            name, fields = task.joinpath("stat").read_text().rsplit(")", 1)
        except OSError:
            continue
        group = _thread_group(pid, int(task.name), name.split("(", 1)[1])
        fields_ = fields.split()
        out[group] = out.get(group, 0.0) + (int(fields_[11]) + int(fields_[12])) * TICK_S
    return out


def _role(cmd: list[bytes]) -> str | None:
    """Which of the demo's processes a command line is."""
    args = b" ".join(cmd)
    if b"reachable_space_node" in args or b"ros.node" in args:
        return "node"
    for role in (b"view", b"record", b"play"):
        if role in cmd:
            return role.decode()
    return None


def _children(demo_pid: int) -> dict[str, int]:
    """The demo's child processes by role (node, record, play, view)."""
    out = {}
    for task in Path(f"/proc/{demo_pid}/task").glob("*/children"):
        for child in task.read_text().split():
            try:
                cmd = Path(f"/proc/{child}/cmdline").read_bytes().split(b"\0")
            except OSError:
                continue
            if (role := _role(cmd)) is not None:
                out[role] = int(child)
    return out


def _policies(pid: int) -> dict[str, int]:
    """Process ``pid``'s threads by scheduling policy name (SCHED_IDLE, SCHED_OTHER, ...)."""
    names = {getattr(os, n): n for n in ("SCHED_OTHER", "SCHED_BATCH", "SCHED_IDLE",
                                         "SCHED_FIFO", "SCHED_RR") if hasattr(os, n)}
    out: dict[str, int] = {}
    for task in Path(f"/proc/{pid}/task").glob("*"):
        try:
            name = names.get(os.sched_getscheduler(int(task.name)), "?")
        except OSError:
            continue
        out[name] = out.get(name, 0) + 1
    return out


def _sample_cpu(demo_pid: int, extra: dict[str, int] | None = None) -> dict:
    """CPU seconds so far of the demo, its children (node, record, play, view), ``extra``
    processes (role -> pid) and this process ("bench": its client), as {"cpu": by role}, the
    view's by thread group ("threads") and its threads' scheduling policies ("policies").
    Taken once per live line of the demo, in the thread that reads them (no watcher thread:
    what this costs is the same in every mode)."""
    try:
        pids = {"demo": demo_pid, **_children(demo_pid), **(extra or {}), "bench": os.getpid()}
    except OSError:
        return {}
    out: dict = {"cpu": {role: c for role, pid in pids.items()
                         if (c := _cpu_s(pid)) is not None}}
    if "view" in out["cpu"]:
        threads = _threads_cpu_s(pids["view"])  # exited threads drop out: the rest is "other"
        threads["other"] = threads.get("other", 0.0) + out["cpu"]["view"] - sum(threads.values())
        out["threads"], out["policies"] = threads, _policies(pids["view"])
    return out


async def _client(port: int, stop: threading.Event, counts: dict) -> None:
    t0 = time.thread_time()
    async with websockets.connect(f"ws://127.0.0.1:{port}", subprotocols=[SUBPROTOCOL],
                                  max_size=None) as ws:
        subscribed: set[int] = set()
        while not stop.is_set():
            try:
                msg = await asyncio.wait_for(ws.recv(), 0.5)
            except TimeoutError:
                continue
            except websockets.ConnectionClosed:
                return
            if isinstance(msg, str):
                data = json.loads(msg)
                if data.get("op") == "advertise":
                    new = [c["id"] for c in data["channels"] if c["id"] not in subscribed]
                    subscribed.update(new)
                    await ws.send(json.dumps({"op": "subscribe", "subscriptions": [
                        {"id": cid, "channelId": cid} for cid in new]}))
            else:
                counts["messages"] = counts.get("messages", 0) + 1
                counts["bytes"] = counts.get("bytes", 0) + len(msg)
                counts["client_cpu_s"] = time.thread_time() - t0


def _frames(buf: bytes | bytearray, pos: int = 0) -> tuple[list[tuple[int, bytes]], int]:
    """The complete unmasked WebSocket frames in ``buf`` from ``pos``: [(opcode, payload)] and
    where the first incomplete one starts (the server sends each message as one frame)."""
    out = []
    while pos + 2 <= len(buf):
        opcode, size, head = buf[pos] & 0x0F, buf[pos + 1] & 0x7F, 2
        if size == 126:
            if pos + 4 > len(buf):
                break
            size, head = struct.unpack_from(">H", buf, pos + 2)[0], 4
        elif size == 127:
            if pos + 10 > len(buf):
                break
            size, head = struct.unpack_from(">Q", buf, pos + 2)[0], 10
        if pos + head + size > len(buf):
            break
        out.append((opcode, bytes(buf[pos + head:pos + head + size])))
        pos += head + size
    return out, pos


def _masked_text(text: str) -> bytes:
    """A client's (masked) WebSocket text frame."""
    data, mask = text.encode(), os.urandom(4)
    size = len(data)
    head = bytes([0x81, 0x80 | size]) if size < 126 else (
        bytes([0x81, 0xFE]) + struct.pack(">H", size) if size < 65536
        else bytes([0x81, 0xFF]) + struct.pack(">Q", size))
    return head + mask + bytes(b ^ mask[i % 4] for i, b in enumerate(data))


LAYOUT = Path(__file__).resolve().parents[1] / "config" / "foxglove_layout.json"


def layout_topics(layout: Path = LAYOUT) -> set[str]:
    """The channels the Foxglove app subscribes to with ``layout``: the topics of its panels'
    message paths ("/topic.field"), topicToRender, the 3D panels' visible topics, and /tf and
    /tf_static (a 3D panel's transforms)."""
    config = json.loads(layout.read_text())["configById"]
    out: set[str] = set()

    def walk(node: Any, key: str = "") -> None:
        if isinstance(node, dict):
            for k, v in node.items():
                if k == "topics" and isinstance(v, dict):  # a 3D panel's topics
                    out.update(t for t, c in v.items() if c.get("visible"))
                else:
                    walk(v, k)
        elif isinstance(node, list):
            for v in node:
                walk(v, key)
        elif isinstance(node, str) and key in ("topicPath", "value", "topicToRender"):
            if node.startswith("/"):
                out.add(node.split(".", 1)[0])

    walk(config)
    if any(panel.startswith("3D!") for panel in config):
        out.update({"/tf", "/tf_static"})
    return out


def _client_after(port: int, stop: threading.Event, counts: dict,
                  only: set[str] | None = None) -> None:
    """A Foxglove client that costs these 2 cores little while the demo measures, as the
    Foxglove app on another machine would: it subscribes to every channel, then only moves the
    bytes off its socket (one non-blocking read of all that is waiting every READ_PERIOD_S) and
    splits and decodes the messages once ``stop`` is set (``_decode_after``); ``only``: the
    channels of these topics only (``layout_topics``: as the Foxglove app with the layout)."""
    t0 = time.thread_time()
    sock = socket.create_connection(("127.0.0.1", port))
    key = base64.b64encode(os.urandom(16)).decode()
    sock.sendall((f"GET / HTTP/1.1\r\nHost: 127.0.0.1:{port}\r\nUpgrade: websocket\r\n"
                  f"Connection: Upgrade\r\nSec-WebSocket-Key: {key}\r\n"
                  f"Sec-WebSocket-Version: 13\r\nSec-WebSocket-Protocol: {SUBPROTOCOL}\r\n"
                  "\r\n").encode())
    buf = bytearray()
    while b"\r\n\r\n" not in buf:
        chunk = sock.recv(65536)
        if not chunk:
            return
        buf += chunk
    head, rest = bytes(buf).split(b"\r\n\r\n", 1)
    if b" 101 " not in head.split(b"\r\n", 1)[0]:
        raise RuntimeError(f"WebSocket handshake refused: {head[:200]!r}")
    buf = bytearray(rest)
    channels: dict[int, dict] = {}
    pos = 0
    sock.settimeout(0.5)
    while not channels and not stop.is_set():  # the advertisement (every channel at connect)
        frames, pos = _frames(buf, pos)
        for opcode, payload in frames:
            if opcode == 1 and (data := json.loads(payload)).get("op") == "advertise":
                channels.update({c["id"]: c for c in data["channels"]})
        if not channels:
            try:
                buf += sock.recv(1 << 20)
            except TimeoutError:
                pass
    del buf[:pos]
    sock.sendall(_masked_text(json.dumps({"op": "subscribe", "subscriptions": [
        {"id": cid, "channelId": cid} for cid, c in channels.items()
        if only is None or c["topic"] in only]})))
    sock.setblocking(False)
    chunks: list[bytes] = [bytes(buf)]
    while not stop.wait(READ_PERIOD_S):
        while True:
            try:
                chunk = sock.recv(1 << 22)
            except BlockingIOError:
                break
            if not chunk:
                stop.set()
                break
            chunks.append(chunk)
    sock.close()
    counts["client_cpu_s"] = time.thread_time() - t0  # the measured window's share
    counts.update(_decode_after(b"".join(chunks), channels))


def _decode_after(data: bytes, channels: dict[int, dict]) -> dict:
    """What ``_client_after`` received: messages, bytes, and the polytope messages decoded with
    the schema the server advertised (a rosbags typestore from its ros2msg text), all finite."""
    from rosbags.typesys import Stores, get_types_from_msg, get_typestore

    frames, _ = _frames(data)
    by_topic = {c["topic"]: c for c in channels.values()}
    polytope = by_topic.get(POLYTOPE_CHANNEL)
    store = get_typestore(Stores.EMPTY)
    if polytope is not None:
        store.register(get_types_from_msg(polytope["schema"], polytope["schemaName"]))
    messages = decoded = 0
    finite = True
    for opcode, payload in frames:
        if opcode != 2 or payload[:1] != b"\x01":  # binary messageData: op, sub id, time, data
            continue
        messages += 1
        if polytope is not None and struct.unpack_from("<I", payload, 1)[0] == polytope["id"]:
            msg = store.deserialize_cdr(payload[13:], polytope["schemaName"])
            decoded += 1
            finite &= bool(all(math.isfinite(c) for v in msg.vertices for c in (v.x, v.y, v.z))
                           and math.isfinite(msg.volume))
    return {"messages": messages, "bytes": len(data), "polytopes_decoded": decoded,
            "finite": finite}


def _raw_subscriber(which: str) -> int:
    """A bare DDS observer (--raw-subscriber): the view's raw subscriptions (its topics and QoS,
    viewer/bridge.py) at its idle priority, every message taken and dropped; no Foxglove."""
    from reachable_space_ros.bag.bagio import message_class
    from reachable_space_ros.ros.session import ros_session
    from reachable_space_ros.viewer.bridge import view_topics
    from reachable_space_ros.viewer.intake import RawIntake
    from reachable_space_ros.viewer.priority import lower_priority

    topics = view_topics()
    joints = next(iter(topics))
    keep = {"all": topics, "joints": {joints: topics[joints]},
            "outputs": {t: v for t, v in topics.items() if t != joints}}[which]
    with ros_session("bench_raw_subscriber") as session:
        intake = RawIntake(session.node, {t: (message_class(m), q)
                                          for t, (m, q) in keep.items()})
        lower_priority()
        print("[raw] subscribed", flush=True)
        taken = 0
        while not session.stop:
            taken += len(intake.poll(0.05))
        intake.close()
    print(f"[raw] took {taken} messages", flush=True)
    return 0


def _start_raw(which: str, env: dict | None = None) -> subprocess.Popen:
    """A ``_raw_subscriber`` process, once it has subscribed."""
    proc = subprocess.Popen([sys.executable, __file__, "--raw-subscriber", which],
                            stdout=subprocess.PIPE, text=True, env=env)
    assert proc.stdout is not None
    if "subscribed" not in proc.stdout.readline():
        raise SystemExit("the raw subscriber did not start")
    return proc


def _stop_raw(proc: subprocess.Popen) -> None:
    proc.send_signal(signal.SIGINT)
    proc.wait(timeout=30)


VIEW_TRANSPORTS = {  # the view's Fast DDS transports (--writer-cost's readers) -> env
    "shm": {},                                       # Fast DDS's default: shared memory + UDP
    "udp": {"FASTDDS_BUILTIN_TRANSPORTS": "UDPv4"},  # UDP only: no buffer shared with writers
}


def writer_cost(rounds: int, count: int = 1000, period_s: float = 0.01) -> None:
    """(a), (b) of the view's cost, isolated: what one more reader process costs a Fast DDS
    writer per message. This process publishes ``count`` ReachablePolytope messages of the
    demo's size (~3 kB) as serialized bytes at 100 Hz, as the node does, to a reader that is
    always there (the demo's, in a raw subscriber process) and, in blocks whose order rotates,
    to no other, or to one more (the view's subscriptions in a second one, idle priority:
    ``--raw-subscriber all``) over each of ``VIEW_TRANSPORTS``; it prints, per block, the
    publishing thread's CPU time and the wall time per ``publish`` call (mean, p99, max)."""
    from geometry_msgs.msg import Point, Vector3
    from rclpy.serialization import serialize_message

    from reachable_space_msgs.msg import ReachablePolytope
    from reachable_space_ros.ros import qos
    from reachable_space_ros.ros.session import ros_session
    from reachable_space_ros.ros.topics import POLYTOPE_TOPIC

    msg = ReachablePolytope(frame="panda_hand_tcp", volume=0.018, status=0)
    msg.vertices = [Point(x=0.1 * i, y=0.2, z=0.3) for i in range(40)]
    msg.triangles = list(range(3 * 76))
    msg.normals = [Vector3(x=1.0, y=0.0, z=0.0) for _ in range(40)]
    msg.offsets = [0.5] * 40
    data = serialize_message(msg)
    topic = "/" + POLYTOPE_TOPIC.lstrip("/")
    variants = ["none", *VIEW_TRANSPORTS]
    results: dict[str, list[tuple[float, float, float, float]]] = {v: [] for v in variants}
    base = _start_raw("outputs")
    try:
        with ros_session("bench_writer_cost") as session:
            pub = session.node.create_publisher(ReachablePolytope, topic, qos.OUTPUT)
            for i in range(rounds):
                k = i % len(variants)
                for variant in variants[k:] + variants[:k]:
                    view = None
                    if variant != "none":
                        view = _start_raw("all", {**os.environ, **VIEW_TRANSPORTS[variant]})
                    time.sleep(2.0)  # discovery and matching
                    cpu, walls = 0.0, []
                    for _ in range(count):
                        t0, c0 = time.perf_counter(), time.thread_time()
                        pub.publish(data)
                        cpu += time.thread_time() - c0
                        walls.append(time.perf_counter() - t0)
                        time.sleep(period_s)
                    if view is not None:
                        _stop_raw(view)
                    walls.sort()
                    row = (1e6 * cpu / count, 1e6 * statistics.fmean(walls),
                           1e6 * walls[int(0.99 * count)], 1e6 * walls[-1])
                    results[variant].append(row)
                    print(f"round {i + 1} view's reader {variant:4s}: {len(data)} B, publish "
                          f"CPU {row[0]:6.1f} us, wall mean {row[1]:6.1f} p99 {row[2]:7.1f} "
                          f"max {row[3]:8.1f} us (load {os.getloadavg()[0]:.1f})", flush=True)
    finally:
        _stop_raw(base)
    for variant in VIEW_TRANSPORTS:
        for k, name in enumerate(("CPU", "wall mean", "wall p99", "wall max")):
            d = [w[k] - o[k] for o, w in zip(results["none"], results[variant], strict=True)]
            print(f"publish {name} per message, one more reader over {variant} - none: median "
                  f"{statistics.median(d):+.1f} us (rounds: {', '.join(f'{v:+.1f}' for v in d)})")


def run_demo(duration: float, foxglove: bool, workdir: Path, env: dict | None = None,
             client: str = "after", raw: str | None = None) -> dict:
    """One demo run: without the view, with it (``foxglove``; a client unless ``client`` is
    "none"), or with a bare raw subscriber process (``raw``: all / joints / outputs)."""
    out = workdir / f"demo-{time.monotonic_ns()}"
    cmd = [sys.executable, "-m", "reachable_space_ros.cli.main", "demo", "--duration",
           str(duration), "-o", str(out)]
    if foxglove:
        cmd += ["--foxglove", "--port", "0"]
    raw_proc = _start_raw(raw, env) if raw is not None else None
    load = os.getloadavg()[0]
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True,
                            env=env)
    lines: list[str] = []
    stop, counts, thread = threading.Event(), {}, None
    extra = {"raw": raw_proc.pid} if raw_proc is not None else None
    assert proc.stdout is not None
    marks: list[tuple[int, dict, dict]] = []  # (polytopes so far, CPU s by role, view's threads)
    policies: dict[str, int] = {}
    for line in proc.stdout:
        lines.append(line)
        if (m := POLYTOPES.search(line)) and (sample := _sample_cpu(proc.pid, extra)):
            marks.append((int(m.group(1)), sample["cpu"], sample.get("threads", {})))
            policies = sample.get("policies", policies)
        m = URL.search(line)
        if m and thread is None and client != "none":
            port = int(m.group(1))
            only = layout_topics() if client == "layout" else None
            target = ((lambda port=port: asyncio.run(_client(port, stop, counts)))
                      if client == "inline" else
                      (lambda port=port, only=only: _client_after(port, stop, counts, only)))
            thread = threading.Thread(target=target, daemon=True)
            thread.start()
    proc.wait()
    stop.set()
    if thread is not None:
        thread.join(timeout=60)
    if raw_proc is not None:
        _stop_raw(raw_proc)
    rows = [m.groups() for line in lines if (m := LINE.search(line))]
    if proc.returncode != 0 or len(rows) < 4:
        raise SystemExit(f"demo failed (exit {proc.returncode}):\n{''.join(lines[-20:])}")
    rates = [float(r[1]) for r in rows[:-1] if float(r[0]) >= 2.0]
    out = {"rate": statistics.median(rates), "p50": float(rows[-1][2]),
           "p99": float(rows[-1][3]), "client_messages": counts.get("messages", 0),
           "load": load, "client": counts, "policies": policies}
    if len(marks) >= 2 and marks[-1][0] > marks[0][0]:
        n = marks[-1][0] - marks[0][0]
        first, last = marks[0][1], marks[-1][1]
        # CPU ms per polytope of each process, from the first live line to the last
        out["cpu_ms"] = {r: 1e3 * (last[r] - first[r]) / n for r in last if r in first}
        if "view" in out["cpu_ms"]:
            out["view_cpu_s"] = last["view"] - first["view"]
            out["view_ms"] = out["cpu_ms"]["view"]
            t0, t1 = marks[0][2], marks[-1][2]
            out["view_split_ms"] = {g: 1e3 * (t1.get(g, 0.0) - t0.get(g, 0.0)) / n
                                    for g in sorted(set(t0) | set(t1))}
    return out


METRICS = ("rate", "p50", "p99")
RESOLUTION = {"rate": 1.0, "p50": 0.01, "p99": 0.01}  # of the demo's live line (ticks/s, ms)
CONFIDENCE = 0.85  # least coverage of the sign-test interval (4 pairs: [min, max], 87.5 %)


def sign_interval(values: list[float], confidence: float = CONFIDENCE
                  ) -> tuple[float, float, float]:
    """The distribution-free (sign-test) confidence interval of the median of ``values``:
    (low, high, coverage), the narrowest order-statistic interval [x_(k), x_(n+1-k)] whose
    coverage 1 - 2 P(Bin(n, 1/2) <= k - 1) is at least ``confidence`` ([min, max] if none)."""
    x, n = sorted(values), len(values)
    best = (x[0], x[-1], 1.0 - 2.0 * 0.5 ** n)
    for k in range(2, n // 2 + 1):
        coverage = 1.0 - 2.0 * sum(math.comb(n, i) for i in range(k)) / 2.0 ** n
        if coverage < confidence:
            break
        best = (x[k - 1], x[n - k], coverage)
    return best


def noise(values: list[float], floor: float) -> float:
    """The runs' own spread: the median absolute difference between two runs of one mode
    (what a paired difference is without any effect), at least ``floor``."""
    diffs = [abs(a - b) for a, b in itertools.combinations(values, 2)]
    return max(statistics.median(diffs) if diffs else 0.0, floor)


def verdict(without: list[float], with_: list[float], floor: float) -> dict:
    """The paired test of one metric: the median difference with - without over the pairs,
    its sign-test interval, and the margin (``noise`` of the runs without). "unchanged" iff the
    whole interval (of at least CONFIDENCE coverage: 4 pairs or more) lies within +-margin;
    "higher"/"lower" iff it lies beyond it on one side; else "inconclusive" (more pairs narrow
    the interval)."""
    d = [w - o for o, w in zip(without, with_, strict=True)]
    low, high, coverage = sign_interval(d)
    margin = noise(without, floor)
    if coverage < CONFIDENCE:  # too few pairs for an interval of that coverage
        result = "inconclusive"
    elif -margin <= low and high <= margin:
        result = "unchanged"
    elif low > margin:
        result = "higher"
    elif high < -margin:
        result = "lower"
    else:
        result = "inconclusive"
    return {"median": statistics.median(d), "low": low, "high": high, "coverage": coverage,
            "margin": margin, "positive": sum(v > 0 for v in d), "n": len(d),
            "verdict": result}


MODES: dict[str, dict[str, Any]] = {  # name -> run_demo's keywords (what is attached to the demo)
    "off": {"foxglove": False},
    "view": {"foxglove": True},                           # demo --foxglove and a client
    "view-inline": {"foxglove": True, "client": "inline"},  # ... `websockets` inline (earlier)
    "view-layout": {"foxglove": True, "client": "layout"},  # ... subscribed as the layout is
    "view-noclient": {"foxglove": True, "client": "none"},  # demo --foxglove, nobody connects
    "raw": {"foxglove": False, "raw": "all"},             # a bare subscriber, the view's topics
    "raw-joints": {"foxglove": False, "raw": "joints"},   # ... only the joint states
    "raw-outputs": {"foxglove": False, "raw": "outputs"},  # ... only the node's outputs
}


def _describe(mode: str, r: dict) -> str:
    """One run's line."""
    view = ""
    if "view_ms" in r:
        split = ", ".join(f"{g} {v:.2f}" for g, v in r["view_split_ms"].items())
        policy = ", ".join(f"{n} {k}" for k, n in sorted(r["policies"].items()))
        view = (f" | view CPU {r['view_cpu_s']:.1f} s, {r['view_ms']:.2f} ms per polytope "
                f"({split}); its threads: {policy}")
    client = r["client"]
    got = ""
    if client:
        got = f" | client {client.get('messages', 0)} messages"
        if "polytopes_decoded" in client:
            got += (f" ({client['polytopes_decoded']} polytopes decoded after the window, "
                    f"{'all finite' if client['finite'] else 'NOT FINITE'})")
        if "client_cpu_s" in client:
            got += f", client CPU {client['client_cpu_s']:.2f} s"
    procs = ""
    if "cpu_ms" in r:
        procs = " | CPU ms/polytope " + " ".join(f"{k} {v:.2f}" for k, v in r["cpu_ms"].items())
    return (f"{mode:13s}: {r['rate']:6.1f} ticks/s | latency p50 {r['p50']:5.2f} ms "
            f"p99 {r['p99']:6.2f} ms | load {r['load']:.1f}{got}{procs}{view}")


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--duration", type=float, default=10.0,
                        help="seconds of input per demo run (default 10)")
    parser.add_argument("--pairs", type=int, default=4,
                        help="cycles of runs (one per mode each), their order rotating from "
                             "cycle to cycle (default 4: the sign-test interval is then "
                             "[min, max] at 87.5 %%)")
    parser.add_argument("--modes", default="off,view",
                        help="comma-separated runs per cycle, the first the reference: "
                             f"{', '.join(MODES)} (default off,view)")
    parser.add_argument("--client", choices=("after", "inline", "layout"), default="after",
                        help="the WebSocket client of the view modes: after (the default: it "
                             "moves bytes off its socket during the run and decodes after it, "
                             "as a Foxglove app on another machine would cost these cores "
                             "nothing) or inline (the `websockets` library receiving every "
                             "message in this process during the run: the earlier method) "
                             "or layout (after, subscribed only to what the Foxglove layout "
                             "shows)")
    parser.add_argument("--profile", type=Path, default=None,
                        help="run the view under cProfile (RSR_VIEW_PROFILE) and save the "
                             "last run's stats here; prints the top functions by own time")
    parser.add_argument("--raw-subscriber", choices=("all", "joints", "outputs"),
                        help=argparse.SUPPRESS)  # the raw modes' subscriber process
    parser.add_argument("--writer-cost", type=int, metavar="ROUNDS", default=None,
                        help="instead: what one more reader process costs a DDS writer per "
                             "message (``writer_cost``), ROUNDS rounds of 1,000 messages each "
                             "without it and with it over shared memory and over UDP")
    args = parser.parse_args()
    if args.raw_subscriber:
        return _raw_subscriber(args.raw_subscriber)
    if args.writer_cost:
        os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
        writer_cost(args.writer_cost)
        return 0
    modes = args.modes.split(",")
    if any(m not in MODES for m in modes) or len(modes) < 2 or len(set(modes)) < len(modes):
        parser.error(f"--modes: two or more of {', '.join(MODES)}, each once")
    if args.pairs < 2:
        parser.error("--pairs must be >= 2 (the verdict is paired; it needs 4 for a verdict "
                     "other than inconclusive)")
    os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    print(f"command: ROS_DOMAIN_ID={os.environ.get('ROS_DOMAIN_ID', '')} PYTHONPATH=. python "
          f"benchmarks/bench_live_view.py --duration {args.duration:g} --pairs {args.pairs} "
          f"--modes {args.modes} --client {args.client}", flush=True)
    results: dict[str, list[dict]] = {m: [] for m in modes}
    with tempfile.TemporaryDirectory() as tmp:
        for i in range(args.pairs):
            # the order rotates (off, view / view, off for two modes): a drift in the machine's
            # load does not favour one mode
            k = i % len(modes)
            for mode in modes[k:] + modes[:k]:
                env = os.environ.copy()
                kwargs = {"client": args.client, **MODES[mode]}
                if kwargs["foxglove"] and args.profile is not None:
                    env[PROFILE_ENV] = str(args.profile.resolve())
                r = run_demo(args.duration, workdir=Path(tmp), env=env, **kwargs)
                results[mode].append(r)
                print(f"run {i + 1} {_describe(mode, r)}", flush=True)
    ref = modes[0]
    med = {k: {m: statistics.median(r[m] for r in v) for m in METRICS}
           for k, v in results.items()}
    for key in modes:
        mm = med[key]
        print(f"median {key:13s}: {mm['rate']:6.1f} ticks/s | latency p50 {mm['p50']:5.2f} ms "
              f"p99 {mm['p99']:6.2f} ms")
    for key in modes:
        view_ms = [r["view_ms"] for r in results[key] if "view_ms" in r]
        if view_ms:
            splits = [r["view_split_ms"] for r in results[key] if "view_split_ms" in r]
            split = ", ".join(f"{g} {statistics.median(sp.get(g, 0.0) for sp in splits):.2f}"
                              for g in sorted({g for sp in splits for g in sp}))
            print(f"view CPU per polytope ({key}, median): {statistics.median(view_ms):.2f} ms "
                  f"(the demo's view process, user + system; by thread: {split})")
    print("CPU ms per polytope by process (median over the runs; user + system, from the "
          "first live line to the last; bench: this process, its client and CPU watcher):")
    for key in modes:
        per_role: dict[str, list[float]] = {}
        for r in results[key]:
            for k, v in r.get("cpu_ms", {}).items():
                per_role.setdefault(k, []).append(v)
        print(f"  {key:13s}: " + " | ".join(f"{k} {statistics.median(v):.3f}"
                                            for k, v in sorted(per_role.items())))
    spread = {m: max(r[m] for r in results[ref]) / min(r[m] for r in results[ref])
              for m in ("p50", "p99")}
    print(f"spread of the runs {ref} (max/min): p50 {spread['p50']:.2f} | "
          f"p99 {spread['p99']:.2f}")
    loads = [r["load"] for v in results.values() for r in v]
    print(f"load average (1 min) at the runs' starts: {min(loads):.1f}-{max(loads):.1f}")
    unit = {"rate": "ticks/s", "p50": "ms", "p99": "ms"}
    met = True
    for key in modes[1:]:
        print(f"{key} against {ref}: ratio rate {med[key]['rate'] / med[ref]['rate']:.3f} | "
              f"p50 {med[key]['p50'] / med[ref]['p50']:.2f} | "
              f"p99 {med[key]['p99'] / med[ref]['p99']:.2f}; paired test (difference per "
              f"cycle; unchanged iff its sign-test interval lies within +-margin, the median "
              f"difference between two runs {ref}):")
        for m in METRICS:
            v = verdict([r[m] for r in results[ref]], [r[m] for r in results[key]],
                        RESOLUTION[m])
            met &= v["verdict"] == "unchanged"
            print(f"  {m:4s}: median {v['median']:+.2f} {unit[m]}, "
                  f"{100 * v['coverage']:.1f} % interval [{v['low']:+.2f}, {v['high']:+.2f}], "
                  f"margin +-{v['margin']:.2f}, higher in {v['positive']} of {v['n']} cycles: "
                  f"{v['verdict'].upper()}")
    if modes[:2] == ["off", "view"]:
        print("target (rate and latency unchanged with the view on): "
              f"{'MET' if met else 'NOT MET'}")
    if args.profile is not None and args.profile.is_file():
        import pstats

        print(f"profile of the view's loop (last run with the view): {args.profile}")
        pstats.Stats(str(args.profile)).sort_stats("tottime").print_stats(20)
    return 0


if __name__ == "__main__":
    sys.exit(main())
