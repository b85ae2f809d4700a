"""Live DDS round trips of the bag tools: each tool runs as its own process over real DDS.

- simulate -> DDS -> record: every published joint state is recorded, with the graph's QoS
  and RIHS01 hashes, and the same seed gives the same content.
- play -> DDS -> record: every message of a bundled bag comes back byte for byte, in order.

The DDS domain is private to the test session (conftest.py). Every process has a timeout and is
killed on teardown.
"""
from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from reachable_space_ros.bag.bagio import metadata, read_bag
from reachable_space_ros.bag.typestore import rosidl_type_hashes
from reachable_space_ros.bag.verify import cross_read

REPO = Path(__file__).resolve().parents[1]
# The console entry point (python -m ...cli.main would run main.py as __main__, a second copy
# of the module whose CliError the subcommands do not raise).
CLI = [
    sys.executable,
    "-c",
    "import sys; from reachable_space_ros.cli.main import main; sys.exit(main())",
]
BAGS = REPO / "bags"
TOPICS = ["/joint_states", "/environment_planes", "/simulation/info"]


class Processes:
    """Started CLI processes; whatever is still running at teardown is killed."""

    def __init__(self) -> None:
        self.procs: list[subprocess.Popen] = []

    def start(self, *args: str) -> subprocess.Popen:
        env = dict(
            os.environ, PYTHONPATH=str(REPO) + os.pathsep + os.environ.get("PYTHONPATH", "")
        )
        proc = subprocess.Popen([*CLI, *args],
                                cwd=REPO, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                                text=True)
        self.procs.append(proc)
        return proc

    def kill_all(self) -> None:
        for proc in self.procs:
            if proc.poll() is None:
                proc.kill()
            proc.communicate(timeout=10)


@pytest.fixture
def procs():
    p = Processes()
    yield p
    p.kill_all()


def _finish(proc: subprocess.Popen, timeout: float) -> str:
    out, err = proc.communicate(timeout=timeout)
    assert proc.returncode == 0, f"exit {proc.returncode}\nstdout:\n{out}\nstderr:\n{err}"
    return out


def _stop(proc: subprocess.Popen, timeout: float = 15) -> str:
    proc.send_signal(signal.SIGINT)
    return _finish(proc, timeout)


def test_simulate_record_keeps_every_message_and_graph_metadata(procs, tmp_path):
    out = tmp_path / "sim"
    rec = procs.start("record", "-o", str(out), "--topics", *TOPICS)
    sim = procs.start("simulate", "--scenario", "planes", "--seed", "7", "--duration", "4.5",
                      "--wait-for-subscribers", "30", "--quiet")
    sim_out = _finish(sim, 60)
    time.sleep(0.5)
    _stop(rec)
    assert "published 450 joint states, 2 plane sets and 0 obstacle sets" in sim_out
    read = cross_read(out)
    assert read.count("/joint_states") == 450
    assert read.count("/environment_planes") == 2
    assert read.count("/simulation/info") == 1
    meta = metadata(out)
    assert meta["version"] == 9 and meta["ros_distro"] == "jazzy"
    by_topic = {t["topic_metadata"]["name"]: t["topic_metadata"]
                for t in meta["topics_with_message_count"]}
    planes = by_topic["/environment_planes"]
    assert planes["type_description_hash"] == rosidl_type_hashes()[planes["type"]]
    assert planes["offered_qos_profiles"][0]["durability"] == "transient_local"
    assert planes["offered_qos_profiles"][0]["reliability"] == "reliable"
    assert by_topic["/joint_states"]["offered_qos_profiles"][0]["durability"] == "volatile"
    # Deterministic for a seed: what was recorded is what the source generates for seed 7.
    from reachable_space_ros.bag.typestore import JOINT_STATE_TYPE, typestore
    from reachable_space_ros.sim.simulated_panda import SimulatedPanda

    store = typestore()
    expected = [s.joint_state["position"] for s in SimulatedPanda("planes", 7).samples(4.5)]
    got = [list(store.deserialize_cdr(d, JOINT_STATE_TYPE).position)
           for _, d in read.messages["/joint_states"]]
    assert got == expected


@pytest.mark.parametrize("bag", ["panda_malformed"])
def test_play_record_round_trip_is_byte_identical(procs, tmp_path, bag):
    src = BAGS / bag
    out = tmp_path / "round_trip"
    rec = procs.start("record", "-o", str(out), "--topics", *TOPICS)
    play = procs.start("play", str(src), "--rate", "2", "--wait-for-subscribers", "30")
    play_out = _finish(play, 60)
    time.sleep(0.5)
    _stop(rec)
    expected: dict[str, list[bytes]] = {}
    for msg in read_bag(src):
        expected.setdefault(msg.topic, []).append(msg.data)
    got = {topic: [data for _, data in msgs] for topic, msgs in cross_read(out).messages.items()}
    for topic, datas in expected.items():
        assert f"{topic}: {len(datas)} messages" in play_out
        assert got.get(topic) == datas, f"{topic}: {len(got.get(topic, []))} of {len(datas)} back"
    # The replayed topics keep the recorded QoS: the latched planes stay latched.
    meta = metadata(out)
    qos = {t["topic_metadata"]["name"]: t["topic_metadata"]["offered_qos_profiles"][0]
           for t in meta["topics_with_message_count"]}
    assert qos["/environment_planes"]["durability"] == "transient_local"
    assert qos["/joint_states"]["reliability"] == "reliable"
