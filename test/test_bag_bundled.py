"""The bundled bags (bags/): rosbag2 metadata v9 as `ros2 bag` writes it, readable by rosbags and
mcap, type hashes equal to the ones rosidl generated at build, and the recorded content is the
scenario bags/README.md describes."""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from rosbags.typesys import get_types_from_msg

from reachable_space_ros.app.config import NodeConfig
from reachable_space_ros.bag.bagio import metadata, read_bag
from reachable_space_ros.bag.typestore import (
    JOINT_STATE_TYPE,
    PLANES_TYPE,
    rosidl_type_hashes,
    typestore,
)
from reachable_space_ros.bag.verify import cross_read
from reachable_space_ros.core.robot_model import RobotModel

REPO = Path(__file__).resolve().parents[1]
BAGS = ["panda_free", "panda_planes", "panda_payload", "panda_malformed", "panda_scene"]
SCENARIO = {"panda_free": "free", "panda_planes": "planes", "panda_payload": "payload",
            "panda_malformed": "malformed", "panda_scene": "scene"}


def _topic_meta(bag: str) -> dict[str, dict]:
    meta = metadata(REPO / "bags" / bag)
    return {t["topic_metadata"]["name"]: t for t in meta["topics_with_message_count"]}


def _info(bag: str) -> dict:
    (msg,) = [m for m in read_bag(REPO / "bags" / bag, ["/simulation/info"])]
    return json.loads(typestore().deserialize_cdr(msg.data, "std_msgs/msg/String").data)


def test_custom_message_hashes_equal_rosidl_generated():
    generated = rosidl_type_hashes()
    assert set(generated) == {"reachable_space_msgs/msg/EnvironmentPlanes",
                              "reachable_space_msgs/msg/ReachablePolytope",
                              "reachable_space_msgs/msg/ReachablePolytopeArray"}
    for name, rihs in generated.items():
        assert rihs.startswith("RIHS01_")
        assert typestore().hash_rihs01(name) == rihs


@pytest.mark.parametrize("bag", BAGS)
def test_metadata_is_rosbag2_v9_jazzy(bag):
    meta = metadata(REPO / "bags" / bag)
    assert meta["version"] == 9
    assert meta["ros_distro"] == "jazzy"
    assert meta["storage_identifier"] == "mcap"
    generated = rosidl_type_hashes()
    for _name, entry in _topic_meta(bag).items():
        tm = entry["topic_metadata"]
        assert tm["serialization_format"] == "cdr"
        assert tm["type_description_hash"].startswith("RIHS01_")
        # the hash the live graph reported equals the one rosidl generated / rosbags computes
        assert tm["type_description_hash"] == generated.get(tm["type"],
                                                            typestore().hash_rihs01(tm["type"]))
        qos = tm["offered_qos_profiles"]
        assert qos and {"reliability", "durability", "history", "depth"} <= set(qos[0])
    assert _topic_meta(bag)["/environment_planes"]["topic_metadata"]["offered_qos_profiles"][0][
        "durability"] == "transient_local"


@pytest.mark.parametrize("bag", BAGS)
def test_libyaml_dumps_rosbags_metadata_as_ruamel_does(bag):
    """bag/bagio.py dumps rosbags' metadata with libyaml instead of ruamel: the same text once
    through ``_with_distro`` (metadata.yaml and its MCAP copy), and the same QoS text (the MCAP
    channels'), for every bundled bag's metadata and each of its topics' QoS profiles."""
    import io

    from ruamel.yaml import YAML

    from reachable_space_ros.bag.bagio import _LibyamlSafe, _with_distro

    def dumped(dumper, data) -> str:
        dumper.default_flow_style = False
        out = io.StringIO()
        dumper.dump(data, out)
        return out.getvalue()

    info = dict(metadata(REPO / "bags" / bag), ros_distro="rosbags")
    # keys in another order than sorted, as rosbags builds them (both dumpers sort them)
    meta = {"rosbag2_bagfile_information": dict(reversed(list(info.items())))}
    for data in (meta, meta["rosbag2_bagfile_information"]):
        assert _with_distro(dumped(_LibyamlSafe(), data)) == _with_distro(
            dumped(YAML(typ="safe"), data))
    for entry in meta["rosbag2_bagfile_information"]["topics_with_message_count"]:
        qos = entry["topic_metadata"]["offered_qos_profiles"]
        assert dumped(_LibyamlSafe(), qos) == dumped(YAML(typ="safe"), qos)


@pytest.mark.parametrize("bag", BAGS)
def test_readable_by_rosbags_and_mcap_with_embedded_schemas(bag):
    read = cross_read(REPO / "bags" / bag)  # raises unless both readers and metadata agree
    assert read.profile == "ros2"
    for name, (encoding, text) in read.schemas.items():
        assert encoding == "ros2msg"
        # Foxglove decodes from the embedded schema alone: it must parse as ros2msg sections
        sections = text.split("=" * 80 + "\n")
        types = get_types_from_msg(sections[0], name)
        for sec in sections[1:]:
            head, body = sec.split("\n", 1)
            assert head.startswith("MSG: ")
            types.update(get_types_from_msg(body, head[5:].replace("/", "/msg/", 1)))
        assert name in types
    assert read.count("/joint_states") == _topic_meta(bag)["/joint_states"]["message_count"]


@pytest.mark.parametrize("bag", ["panda_free", "panda_planes", "panda_payload"])
def test_motion_is_100hz_smooth_and_inside_limits(bag):
    robot = RobotModel.panda()
    lim = robot.limits
    store = typestore()
    msgs = [store.deserialize_cdr(m.data, JOINT_STATE_TYPE)
            for m in read_bag(REPO / "bags" / bag, ["/joint_states"])]
    assert len(msgs) == 3000  # 30 s at 100 Hz
    q = np.array([m.position for m in msgs])
    dq = np.array([m.velocity for m in msgs])
    tau = np.array([m.effort for m in msgs])
    stamps = np.array([m.header.stamp.sec + 1e-9 * m.header.stamp.nanosec for m in msgs])
    assert all(list(m.name) == list(robot.joint_names) for m in msgs)
    assert np.allclose(np.diff(stamps), 0.01, atol=1e-6)
    assert np.all(q > lim.q_min) and np.all(q < lim.q_max)
    assert np.all(np.abs(dq) < lim.dq_max) and np.all(np.abs(tau) <= lim.tau_max)
    assert np.ptp(q, axis=0).min() > 0.3  # every joint really moves


def test_payload_is_recorded_and_matches_its_params_file():
    info = _info("panda_payload")
    assert info["scenario"] == "payload" and info["payload_mass"] == 2.0
    config = NodeConfig.from_yaml(REPO / "bags" / "panda_payload.params.yaml")
    assert config.payload_mass == info["payload_mass"]
    for bag in ("panda_free", "panda_planes", "panda_malformed", "panda_scene"):
        assert _info(bag)["payload_mass"] == 0.0 and _info(bag)["scenario"] == SCENARIO[bag]


def test_planes_bag_changes_planes_and_has_an_all_excluding_episode():
    store = typestore()
    sets = [[list(p.coef) for p in store.deserialize_cdr(m.data, PLANES_TYPE).planes]
            for m in read_bag(REPO / "bags" / "panda_planes", ["/environment_planes"])]
    assert len(sets) == 6 and sets[0] == [] and sets[-1] == []
    assert [[0.0, 0.0, -1.0, 0.5], [0.0, -1.0, 0.0, -0.2]] in sets   # paper Fig. 3
    assert [[0.0, 0.0, -1.0, 2.0]] in sets   # z >= 2 m: beyond the Panda's reach


def test_malformed_bag_contains_every_kind_of_bad_input():
    store = typestore()
    msgs = [store.deserialize_cdr(m.data, JOINT_STATE_TYPE)
            for m in read_bag(REPO / "bags" / "panda_malformed", ["/joint_states"])]
    labels = {m.header.frame_id.split(":", 1)[1] for m in msgs if m.header.frame_id}
    assert {"nan_position", "inf_position", "missing_joint", "extra_joint", "duplicate_names",
            "short_positions", "long_velocities", "position_outside_limits", "stamp_backwards",
            "empty_message"} <= labels
    assert any(not np.all(np.isfinite(m.position)) for m in msgs)
    assert any(len(m.name) == 0 for m in msgs)
    planes = [store.deserialize_cdr(m.data, PLANES_TYPE)
              for m in read_bag(REPO / "bags" / "panda_malformed", ["/environment_planes"])]
    coefs = [np.array(p.coef) for msg in planes for p in msg.planes]
    assert any(np.all(c[:3] == 0) for c in coefs)
    assert any(not np.all(np.isfinite(c)) for c in coefs)


def test_scene_bag_has_a_table_a_moving_box_and_a_cluster():
    """bags/panda_scene: obstacles at 5 Hz (one MarkerArray = the whole set, latched), the box
    moving, the Panda moving at 100 Hz; small enough to bundle."""
    store = typestore()
    sets = [store.deserialize_cdr(m.data, "visualization_msgs/msg/MarkerArray").markers
            for m in read_bag(REPO / "bags" / "panda_scene", ["/environment_obstacles"])]
    assert 70 <= len(sets) <= 90                                    # 16 s at 5 Hz
    assert all([mk.type for mk in s] == [1, 1, 8] for s in sets)    # CUBE, CUBE, POINTS
    assert all(mk.header.frame_id == "panda_link0" for s in sets for mk in s)
    box_y = [s[1].pose.position.y for s in sets]
    assert np.ptp(box_y) > 0.5                                      # the box moves
    assert len(sets[0][2].points) == 60
    meta = _topic_meta("panda_scene")
    assert meta["/environment_obstacles"]["topic_metadata"]["offered_qos_profiles"][0][
        "durability"] == "transient_local"
    assert meta["/joint_states"]["message_count"] == 1600
    size = sum(f.stat().st_size for f in (REPO / "bags" / "panda_scene").iterdir())
    assert size < 1_000_000
