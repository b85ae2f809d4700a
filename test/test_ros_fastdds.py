"""The node's Fast DDS profile (ros/fastdds.py): applied unless the user configures Fast DDS, and
the node's participant really runs with its shared-memory segment."""
from __future__ import annotations

import time
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest

from reachable_space_ros.ros import fastdds
from support.node_harness import NodeProcess


def _segment_size() -> int:
    """segment_size of the profile's SHM transport (the file is the one source)."""
    ns = {"d": "http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles"}
    root = ET.parse(fastdds.PROFILE).getroot()
    sizes = [int(t.findtext("d:segment_size", namespaces=ns))
             for t in root.iterfind(".//d:transport_descriptor", ns)
             if t.findtext("d:type", namespaces=ns) == "SHM"]
    assert len(sizes) == 1
    return sizes[0]


def test_the_profile_is_applied_by_default(tmp_path: Path) -> None:
    for rmw in fastdds.FASTDDS_RMWS:
        env = {"RMW_IMPLEMENTATION": rmw} if rmw else {}
        note = fastdds.use_profile(env, cwd=tmp_path)
        assert env[fastdds.PROFILE_ENV] == str(fastdds.PROFILE) and str(fastdds.PROFILE) in note
    assert fastdds.PROFILE.is_file() and _segment_size() >= 4 * 1024 * 1024


@pytest.mark.parametrize("env, words", [
    ({"FASTRTPS_DEFAULT_PROFILES_FILE": "/their/own.xml"}, "FASTRTPS_DEFAULT_PROFILES_FILE"),
    ({"FASTDDS_DEFAULT_PROFILES_FILE": "/their/own.xml"}, "FASTDDS_DEFAULT_PROFILES_FILE"),
    ({"FASTDDS_BUILTIN_TRANSPORTS": "LARGE_DATA"}, "FASTDDS_BUILTIN_TRANSPORTS"),
    ({"SKIP_DEFAULT_XML_FILE": "1"}, "SKIP_DEFAULT_XML_FILE"),
    ({"RMW_IMPLEMENTATION": "rmw_cyclonedds_cpp"}, "rmw_cyclonedds_cpp"),
])
def test_a_users_own_configuration_wins(tmp_path: Path, env, words) -> None:
    before = dict(env)
    note = fastdds.use_profile(env, cwd=tmp_path)
    assert env == before and words in note and str(fastdds.PROFILE) not in note


def test_a_default_profiles_file_in_the_working_directory_wins(tmp_path: Path) -> None:
    (tmp_path / "DEFAULT_FASTRTPS_PROFILES.xml").write_text("<dds/>")
    env: dict[str, str] = {}
    assert "DEFAULT_FASTRTPS_PROFILES.xml" in fastdds.use_profile(env, cwd=tmp_path)
    assert env == {}


def _shm_mappings(pid: int) -> dict[str, int]:
    """The Fast DDS shared-memory segments a process maps: file -> mapped bytes."""
    out: dict[str, int] = {}
    for line in Path(f"/proc/{pid}/maps").read_text().splitlines():
        fields = line.split()
        if len(fields) >= 6 and fields[5].startswith("/dev/shm/fastrtps_"):
            lo, hi = (int(v, 16) for v in fields[0].split("-"))
            out[fields[5]] = out.get(fields[5], 0) + hi - lo
    return out


@pytest.mark.parametrize("discovery", ["LOCALHOST", "SUBNET"])
def test_the_node_participant_has_the_profiles_segment(monkeypatch: pytest.MonkeyPatch,
                                                       discovery: str) -> None:
    # Fast DDS ignores a profile it cannot parse: the segment the node's process maps shows
    # that its participant was built from this one (the default segment is 512 KiB). The
    # node inherits this environment: a developer's own Fast DDS settings would opt it out.
    # Both discovery ranges: with LOCALHOST rmw_fastrtps adds its own default transports to
    # the profile's (ros/fastdds.py); SUBNET, Jazzy's default, takes the profile's alone. The
    # node is only started and stopped (no peer, an isolated domain): no network traffic to
    # wait for. The transport is logged before the model loads (when it is chosen).
    for name in (*fastdds.USER_SETTINGS, "SKIP_DEFAULT_XML_FILE"):
        monkeypatch.delenv(name, raising=False)
    monkeypatch.setenv("RMW_IMPLEMENTATION", "rmw_fastrtps_cpp")
    monkeypatch.setenv("ROS_AUTOMATIC_DISCOVERY_RANGE", discovery)
    node = NodeProcess({})
    try:
        deadline = time.monotonic() + 60
        while "model 'panda'" not in node.output() and time.monotonic() < deadline:
            assert node.proc.poll() is None, node.output()
            time.sleep(0.1)
        out = node.output()
        line = f"transport: the node's Fast DDS profile {fastdds.PROFILE}"
        assert line in out and out.index(line) < out.index("model 'panda'"), out
        sizes = _shm_mappings(node.proc.pid)
        assert max(sizes.values(), default=0) >= _segment_size(), (sizes, out)
        assert node.stop() == 0
    finally:
        node.kill()
