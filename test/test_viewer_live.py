"""The live view with a real Foxglove WebSocket client (`websockets`, subprotocol foxglove.sdk.v1).

`demo --foxglove` and `view` (attached to the demo's graph over DDS) run as their own processes;
a client speaking the Foxglove WebSocket protocol connects to each, checks the server advertises
no capability to publish, call services or set parameters, finds the robot, TF, markers,
polytope and diagnostics channels, subscribes, and decodes the messages with the schemas the
server advertised (a fresh rosbags typestore built from the ros2msg text; protobuf classes built
from the FileDescriptorSet of the foxglove.SceneUpdate channel; nothing else).
"""
from __future__ import annotations

import asyncio
import base64
import json
import os
import queue
import re
import socket
import struct
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import websockets
from google.protobuf import descriptor_pb2, descriptor_pool, message_factory
from rosbags.typesys import Stores, get_types_from_msg, get_typestore

from reachable_space_ros.core.robot_model import RobotModel, panda_urdf_path
from reachable_space_ros.ros.robot_tf import RobotTf

SUBPROTOCOL = "foxglove.sdk.v1"
WRITE_CAPABILITIES = {"clientPublish", "services", "parameters", "parametersSubscribe"}
POLYTOPE = "/reachable_space/polytope"
SCENE = "/reachable_space/scene"
REQUIRED = {"/tf", "/tf_static", "/robot_description", "/joint_states", POLYTOPE,
            "/reachable_space/polytopes", "/reachable_space/markers", "/diagnostics",
            "/reachable_space/live", SCENE}
URL = re.compile(r"ws://[\d.]+:(\d+)")
OP_MESSAGE_DATA = 1
MIN_SCENES = 20  # scenes each client receives and checks


def _cli(*args: str) -> list[str]:
    return [sys.executable, "-m", "reachable_space_ros.cli.main", *args]


class _Proc:
    """A CLI process whose output lines are read in a thread (the URL, then the rest)."""

    def __init__(self, cmd: list[str], cwd: Path) -> None:
        self.proc = subprocess.Popen(cmd, cwd=cwd, stdout=subprocess.PIPE,
                                     stderr=subprocess.STDOUT, text=True)
        self.lines: queue.Queue[str] = queue.Queue()
        self.all: list[str] = []
        threading.Thread(target=self._read, daemon=True).start()

    def _read(self) -> None:
        assert self.proc.stdout is not None
        for line in self.proc.stdout:
            self.all.append(line)
            self.lines.put(line)

    def port(self, timeout: float = 120.0) -> int:
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            try:
                line = self.lines.get(timeout=1.0)
            except queue.Empty:
                assert self.proc.poll() is None, "".join(self.all)
                continue
            if m := URL.search(line):
                return int(m.group(1))
        raise AssertionError("no ws:// URL printed:\n" + "".join(self.all))

    def stop(self, timeout: float = 60.0) -> int:
        if self.proc.poll() is None:
            self.proc.send_signal(2)
        return self.proc.wait(timeout=timeout)


def _decoder(channel: dict):
    """A deserializer of the channel's messages built only from its advertised schema."""
    if channel["topic"] == SCENE:
        return _protobuf_decoder(channel)
    assert channel["encoding"] == "cdr" and channel["schemaEncoding"] == "ros2msg", channel
    store = get_typestore(Stores.EMPTY)
    store.register(get_types_from_msg(channel["schema"], channel["schemaName"]))
    return lambda data: store.deserialize_cdr(data, channel["schemaName"])


def _protobuf_decoder(channel: dict):
    """The foxglove.SceneUpdate channel's protobuf class, from its FileDescriptorSet alone."""
    assert channel["encoding"] == "protobuf" and channel["schemaEncoding"] == "protobuf"
    assert channel["schemaName"] == "foxglove.SceneUpdate", channel["schemaName"]
    files = list(descriptor_pb2.FileDescriptorSet.FromString(
        base64.b64decode(channel["schema"])).file)
    pool, added = descriptor_pool.DescriptorPool(), set()
    while files:  # each file after its dependencies
        ready = [f for f in files if set(f.dependency) <= added]
        assert ready, [f.name for f in files]
        for f in ready:
            pool.Add(f)
            added.add(f.name)
            files.remove(f)
    cls = message_factory.GetMessageClass(pool.FindMessageTypeByName(channel["schemaName"]))
    return cls.FromString


async def _watch(port: int, wanted: int, timeout: float) -> dict:
    """Connect, read the advertisements, subscribe, decode until ``wanted`` polytopes."""
    url = f"ws://127.0.0.1:{port}"
    out: dict = {"polytope_times": [], "tf": set(), "tf_static": set(), "urdf": "",
                 "nonfinite": 0, "live": [], "markers": 0, "meshes": {}, "scenes": []}
    async with websockets.connect(url, subprotocols=[SUBPROTOCOL], max_size=None) as ws:
        out["subprotocol"] = ws.subprotocol
        channels: dict[int, dict] = {}
        deadline = time.monotonic() + timeout
        while not REQUIRED <= {c["topic"] for c in channels.values()}:
            msg = await asyncio.wait_for(ws.recv(), deadline - time.monotonic())
            if isinstance(msg, str):
                data = json.loads(msg)
                if data["op"] == "serverInfo":
                    out["capabilities"] = set(data.get("capabilities", []))
                elif data["op"] == "advertise":
                    channels.update({c["id"]: c for c in data["channels"]})
        by_topic = {c["topic"]: c for c in channels.values()}
        out["topics"] = set(by_topic)
        subs = {i + 1: by_topic[t] for i, t in enumerate(sorted(REQUIRED))}
        await ws.send(json.dumps({"op": "subscribe", "subscriptions": [
            {"id": sid, "channelId": c["id"]} for sid, c in subs.items()]}))
        decoded_topics = {POLYTOPE, "/tf", "/tf_static", "/robot_description", SCENE}
        decoders = {sid: _decoder(c) for sid, c in subs.items() if c["topic"] in decoded_topics}
        # Until `wanted` polytopes, a /tf (a process that joined late discovers the player
        # a little later than the node under load) and MIN_SCENES scenes (an idle-priority view
        # on a loaded machine forwards a backlog of polytopes at once, but shows only the latest
        # of them: fewer scenes in the polytopes' window).
        while (len(out["polytope_times"]) < wanted or not out["tf"]
               or len(out["scenes"]) < MIN_SCENES):
            msg = await asyncio.wait_for(ws.recv(), deadline - time.monotonic())
            if isinstance(msg, str) or msg[0] != OP_MESSAGE_DATA:
                continue
            sid, _log_time = struct.unpack_from("<IQ", msg, 1)
            topic, payload = subs[sid]["topic"], bytes(msg[13:])
            if topic == "/reachable_space/live":
                out["live"].append(json.loads(payload))
                continue
            out.setdefault("counts", {}).setdefault(topic, 0)
            out["counts"][topic] += 1
            if topic == "/reachable_space/markers":
                out["markers"] += 1
                continue
            if topic not in decoded_topics:
                continue
            decoded = decoders[sid](payload)
            if topic == POLYTOPE:
                out["polytope_times"].append(time.monotonic())
                values = [decoded.volume, decoded.max_gap, *decoded.offsets]
                values += [v for p in decoded.vertices for v in (p.x, p.y, p.z)]
                values += [v for n in decoded.normals for v in (n.x, n.y, n.z)]
                out["nonfinite"] += int(np.count_nonzero(~np.isfinite(values)))
                out.setdefault("first", decoded)
                stamp = (decoded.header.stamp.sec, decoded.header.stamp.nanosec)
                out["meshes"][stamp] = (np.array([(p.x, p.y, p.z) for p in decoded.vertices]),
                                        np.asarray(decoded.triangles).reshape(-1, 3))
            elif topic == SCENE:
                out["scenes"].append(decoded)
            elif topic in ("/tf", "/tf_static"):
                out[topic.strip("/")].update(t.child_frame_id for t in decoded.transforms)
            elif topic == "/robot_description":
                out["urdf"] = decoded.data
    return out


def _check(seen: dict, wanted: int) -> None:
    assert seen["subprotocol"] == SUBPROTOCOL
    assert not seen["capabilities"] & WRITE_CAPABILITIES, seen["capabilities"]
    assert REQUIRED <= seen["topics"], seen["topics"]
    times = seen["polytope_times"]
    assert len(times) >= wanted
    assert times[wanted - 1] - times[0] <= 5.0, times[wanted - 1] - times[0]
    assert seen["nonfinite"] == 0
    first = seen["first"]
    assert first.header.frame_id == "panda_link0" and first.status == 0 and first.volume > 0
    assert len(first.normals) == len(first.offsets) > 0
    robot = RobotModel.panda()
    tree = RobotTf(robot)
    moving = {link.name for link in tree.links if not link.static}
    assert moving <= seen["tf"], (moving, seen["tf"])
    assert set(tree.child_frames()) - moving <= seen["tf_static"], seen["tf_static"]
    assert seen["urdf"] == Path(panda_urdf_path()).read_text()  # the URDF the node computes on
    assert seen["markers"] > 0
    # the polytope array: the view subscribes to it over DDS once a client wants it
    assert seen["counts"].get("/reachable_space/polytopes", 0) > 0, seen["counts"]
    _check_scenes(seen)


def _check_scenes(seen: dict) -> None:
    """Each SceneUpdate: the polytope of its stamp as a triangle list, one colour per face."""
    from reachable_space_ros.app.config import NodeConfig

    params = Path(__file__).resolve().parents[1] / "config" / "panda.yaml"  # the view's default
    alpha = NodeConfig.from_yaml(params).markers_mesh_color[3]
    matched = 0
    for update in seen["scenes"]:
        (entity,) = update.entities
        assert entity.frame_id == "panda_link0" and entity.id == "panda_hand_tcp"
        mesh = seen["meshes"].get((entity.timestamp.seconds, entity.timestamp.nanos))
        if mesh is None or not len(mesh[1]):   # its polytope not received (yet), or EMPTY
            continue
        (tri,) = entity.triangles
        points = np.array([(p.x, p.y, p.z) for p in tri.points])
        colours = np.array([(c.r, c.g, c.b, c.a) for c in tri.colors])
        vertices, triangles = mesh
        np.testing.assert_array_equal(points, vertices[triangles].reshape(-1, 3))
        assert colours.shape == (len(points), 4) and np.isfinite(colours).all()
        per_face = colours.reshape(-1, 3, 4)
        assert (per_face == per_face[:, :1]).all()             # one colour per face
        assert len(np.unique(per_face[:, 0], axis=0)) > 1      # faces apart
        np.testing.assert_allclose(colours[:, 3], alpha)
        assert tri.pose.orientation.w == 1.0
        matched += 1
    # The scene follows the latest polytope at the display rate (DISPLAY_PERIOD_S, 25 Hz), not
    # every polytope (100 Hz): most scenes match a received polytope, and there are fewer.
    scenes, polytopes = len(seen["scenes"]), len(seen["polytope_times"])
    assert matched >= MIN_SCENES and matched >= 0.8 * scenes, (matched, scenes)
    assert scenes <= 0.6 * polytopes, (scenes, polytopes)


def test_demo_and_view_serve_foxglove_clients(tmp_path: Path) -> None:
    assert os.environ.get("ROS_DOMAIN_ID"), "set ROS_DOMAIN_ID (the view attaches over DDS)"
    demo = _Proc(_cli("demo", "--foxglove", "--port", "0", "--duration", "10",
                      "-o", str(tmp_path / "demo")), tmp_path)
    view = None
    try:
        demo_port = demo.port()
        view = _Proc(_cli("view", "--port", "0", "--duration", "60"), tmp_path)
        view_port = view.port()

        async def both():
            return await asyncio.gather(_watch(demo_port, 100, 120.0),
                                        _watch(view_port, 100, 120.0))

        demo_seen, view_seen = asyncio.run(both())
        code = demo.proc.wait(timeout=120)  # the demo ends by itself (--duration)
    finally:
        if view is not None:
            view.stop()
        demo.stop()
    _check(demo_seen, 100)
    _check(view_seen, 100)
    live = [r for r in view_seen["live"] if r["volume_l"] is not None]  # the view's own status
    assert live and all(r["polytopes"] > 0 and r["status"] == "OK" for r in live), live[-3:]
    assert code == 0, "".join(demo.all)


def test_view_port_in_use_is_a_clear_error(tmp_path: Path) -> None:
    with socket.socket() as busy:
        busy.bind(("127.0.0.1", 0))
        busy.listen()
        port = busy.getsockname()[1]
        proc = subprocess.run(_cli("view", "--port", str(port), "--duration", "1"),
                              capture_output=True, text=True, timeout=120, cwd=tmp_path)
    assert proc.returncode == 2, proc.stderr
    assert f"port {port}" in proc.stderr and "--port" in proc.stderr, proc.stderr
    assert "Traceback" not in proc.stderr


def test_view_on_another_host_warns(tmp_path: Path) -> None:
    proc = subprocess.run(_cli("view", "--host", "0.0.0.0", "--port", "0", "--duration", "0.5"),
                          capture_output=True, text=True, timeout=120, cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    assert "warning" in proc.stderr and "0.0.0.0" in proc.stderr, proc.stderr


def test_demo_port_in_use_is_a_clear_error(tmp_path: Path) -> None:
    """`demo --foxglove` starts its view as its own process: that process's port error is the
    demo's one-line error, before anything else starts."""
    with socket.socket() as busy:
        busy.bind(("127.0.0.1", 0))
        busy.listen()
        port = busy.getsockname()[1]
        proc = subprocess.run(_cli("demo", "--foxglove", "--port", str(port), "--duration", "1",
                                   "-o", str(tmp_path / "demo")),
                              capture_output=True, text=True, timeout=120, cwd=tmp_path)
    assert proc.returncode == 2, proc.stderr
    assert f"port {port}" in proc.stderr and "--port" in proc.stderr, proc.stderr
    assert "Traceback" not in proc.stderr and "starting reachable_space_node" not in proc.stdout
    assert not (tmp_path / "demo").exists()
