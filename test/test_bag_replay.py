"""Offline replay of every bundled bag: the node's computation, outputs readable by rosbags and
mcap, nothing lost, volumes equal to the goldens of test/data/bag_replay_golden.json (written by
`PYTHONPATH=test python -m support.goldens`), malformed input reported and never fatal."""
from __future__ import annotations

import json
import subprocess
import sys
from collections import Counter
from pathlib import Path

import numpy as np
import pytest

from reachable_space_ros.app.joint_input import PROBLEMS
from reachable_space_ros.bag.bagio import metadata, read_bag, topics
from reachable_space_ros.bag.replay import (
    MARKERS_TOPIC,
    POLYTOPE_TOPIC,
    POLYTOPES_TOPIC,
    TF_STATIC_TOPIC,
    TF_TOPIC,
    load_config,
    replay,
)
from reachable_space_ros.bag.typestore import (
    MARKER_ARRAY_TYPE,
    POLYTOPE_TYPE,
    TF_TYPE,
    rosidl_type_hashes,
    typestore,
)
from reachable_space_ros.bag.verify import cross_read, read_with_mcap
from reachable_space_ros.core.errors import ReachableSpaceError
from reachable_space_ros.core.reachable_space import EMPTY_PLANES
from support.foxglove import check_robot_topics, foxglove_decode
from support.goldens import BUNDLED, GOLDEN, replay_bundled, summary_record

REPO = Path(__file__).resolve().parents[1]
# The console entry point (python -m ...cli.main would run main.py as __main__, a second copy
# of the module whose CliError the subcommands do not raise).
CLI = [
    sys.executable,
    "-c",
    "import sys; from reachable_space_ros.cli.main import main; sys.exit(main())",
]
GOLDENS = json.loads(GOLDEN.read_text())
VOLUME_RTOL = 0.03  # ICHM tolerance 1 mm on a ~0.3 m polytope: a few % of volume at most
VOLUME_ATOL = 1e-6  # [m^3]


@pytest.fixture(scope="module")
def replayed(tmp_path_factory):
    out = tmp_path_factory.mktemp("replay")
    return {name: (replay_bundled(name, out), out / name) for name in BUNDLED}


@pytest.mark.parametrize("bag", list(BUNDLED))
def test_replay_matches_goldens(replayed, bag):
    summary, _ = replayed[bag]
    got, want = summary_record(summary), GOLDENS[bag]
    assert want["params"] == BUNDLED[bag]
    for key in ("input_counts", "output_counts", "statuses", "rejected", "polytopes"):
        assert got[key] == want[key], key
    np.testing.assert_allclose(got["volumes"], want["volumes"], rtol=VOLUME_RTOL, atol=VOLUME_ATOL)


@pytest.mark.parametrize("bag", list(BUNDLED))
def test_output_bag_keeps_every_input_message_and_is_readable_by_both(replayed, bag):
    summary, out = replayed[bag]
    src = REPO / "bags" / bag
    via_mcap = cross_read(out).messages  # rosbags and mcap agree with each other and metadata
    for msg_in in topics(src):
        assert summary.input_counts[msg_in.topic] == msg_in.count
        assert [d for _, d in via_mcap.get(msg_in.topic, [])] == \
            [m.data for m in read_bag(src, [msg_in.topic])]
    meta = metadata(out)
    assert meta["version"] == 9 and meta["ros_distro"] == "jazzy"
    by_topic = {t["topic_metadata"]["name"]: t for t in meta["topics_with_message_count"]}
    hashes = rosidl_type_hashes()
    assert by_topic[POLYTOPE_TOPIC]["topic_metadata"]["type_description_hash"] == \
        hashes[POLYTOPE_TYPE]
    for name, entry in by_topic.items():
        assert entry["message_count"] == summary.output_counts[name]
        assert entry["topic_metadata"]["offered_qos_profiles"]
    assert by_topic[TF_STATIC_TOPIC]["topic_metadata"]["offered_qos_profiles"][0][
        "durability"] == "transient_local"
    n = summary.polytopes
    assert by_topic[POLYTOPE_TOPIC]["message_count"] == n
    assert by_topic[POLYTOPES_TOPIC]["message_count"] == n
    assert by_topic[MARKERS_TOPIC]["message_count"] == n


def test_markers_polytopes_and_tf_share_one_tree(replayed):
    _, out = replayed["panda_free"]
    store = typestore()
    msgs = read_with_mcap(out).messages
    poly = store.deserialize_cdr(msgs[POLYTOPE_TOPIC][100][1], POLYTOPE_TYPE)
    markers = store.deserialize_cdr(msgs[MARKERS_TOPIC][100][1], MARKER_ARRAY_TYPE)
    static = store.deserialize_cdr(msgs[TF_STATIC_TOPIC][0][1], TF_TYPE)
    moving = store.deserialize_cdr(msgs[TF_TOPIC][0][1], TF_TYPE)
    base = poly.header.frame_id
    assert base == "panda_link0"
    assert {m.header.frame_id for m in markers.markers} == {base}
    edges = [(t.header.frame_id, t.child_frame_id) for t in static.transforms + moving.transforms]
    parents = dict((child, parent) for parent, child in edges)
    assert base not in parents  # the root of the tree
    for frame in ("panda_link7", "panda_hand", "panda_hand_tcp"):
        chain, f = [], frame
        while f in parents:
            f = parents[f]
            chain.append(f)
        assert chain[-1] == base, (frame, chain)
    # the tool frame's TF pose (chained to the root) is the polytope's current position
    import pinocchio as pin

    stamp = (poly.header.stamp.sec, poly.header.stamp.nanosec)
    tf_now = next(tf for tf in (store.deserialize_cdr(d, TF_TYPE) for _, d in msgs[TF_TOPIC])
                  if (tf.transforms[0].header.stamp.sec,
                      tf.transforms[0].header.stamp.nanosec) == stamp)
    T = {}
    for t in static.transforms + tf_now.transforms:
        r, x = t.transform.rotation, t.transform.translation
        T[t.child_frame_id] = pin.SE3(pin.Quaternion(r.w, r.x, r.y, r.z).matrix(),
                                      np.array([x.x, x.y, x.z]))
    world, f = pin.SE3.Identity(), "panda_hand_tcp"
    while f in parents:
        world = T[f] * world
        f = parents[f]
    current = np.array([poly.current_position.x, poly.current_position.y, poly.current_position.z])
    np.testing.assert_allclose(world.translation, current, atol=1e-9)


def test_payload_params_are_used(replayed, tmp_path):
    """Without its params file the payload bag's polytopes are bigger (the mass is what shrinks
    them)."""
    loaded, _ = replayed["panda_payload"]
    bare = replay(REPO / "bags" / "panda_payload", tmp_path / "bare",
                  [REPO / BUNDLED["panda_free"][0]], progress=None)
    assert bare.polytopes == loaded.polytopes
    assert np.all(np.array(loaded.volumes) < np.array(bare.volumes))


def test_replay_applies_no_wall_time_budget(tmp_path):
    """A params file's time_limit (the node's wall-time budget) is not applied offline: a
    polytope must not depend on how loaded the machine is; the other parameters are kept."""
    params = tmp_path / "budget.yaml"
    params.write_text("/**:\n  ros__parameters:\n    time_limit: 0.5\n    rate: 7.0\n")
    config = load_config([params])
    assert config.time_limit == 0.0 and config.rate == 7.0
    assert load_config().time_limit == 0.0


def test_planes_episode_gives_empty_polytopes_with_reason(replayed):
    summary, out = replayed["panda_planes"]
    assert summary.statuses["EMPTY"] > 0 and summary.statuses["OK"] > 0
    store = typestore()
    reasons = Counter(store.deserialize_cdr(d, POLYTOPE_TYPE).status_message.split(";")[0]
                      for _, d in read_with_mcap(out).messages[POLYTOPE_TOPIC]
                      if store.deserialize_cdr(d, POLYTOPE_TYPE).status == 2)
    assert set(reasons) == {EMPTY_PLANES}


def test_malformed_bag_is_reported_not_fatal(replayed):
    summary, _ = replayed["panda_malformed"]
    joint_problems = {k for k in summary.rejected if k in PROBLEMS}
    assert joint_problems == set(PROBLEMS)  # every kind of bad joint state was seen and refused
    assert summary.rejected["plane_rejected"] > 0 and summary.rejected["planes_frame"] > 0
    assert summary.reports and all(isinstance(r, str) for r in summary.reports)
    assert set(summary.statuses) == {"OK"}  # the valid half still computes
    states = summary.input_counts["/joint_states"]
    valid = states - sum(summary.rejected[k] for k in PROBLEMS)
    assert summary.polytopes + summary.dropped <= valid <= summary.polytopes + summary.dropped + 1


def test_cli_replay_of_sqlite3_input_prints_summary(tmp_path):
    """The CLI end to end on a rosbag2 sqlite3 bag (rosbags' converter writes one from MCAP)."""
    from rosbags.rosbag2 import Reader, StoragePlugin, Writer

    src = REPO / "bags" / "panda_malformed"
    sqlite = tmp_path / "sqlite_in"
    with Reader(src) as reader, Writer(sqlite, version=9,
                                       storage_plugin=StoragePlugin.SQLITE3) as writer:
        conns = {c.id: writer.add_connection(c.topic, c.msgtype, msgdef=c.msgdef.data,
                                             rihs01=c.digest,
                                             offered_qos_profiles=c.ext.offered_qos_profiles)
                 for c in reader.connections}
        for conn, t, data in reader.messages():
            writer.write(conns[conn.id], t, data)
    out = tmp_path / "out"
    proc = subprocess.run(
        [*CLI, "replay", str(sqlite), str(out), "--params", str(REPO / BUNDLED["panda_free"][0])],
        cwd=REPO,
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert proc.returncode == 0, proc.stderr
    assert "polytopes out: 120" in proc.stdout and "rejected:" in proc.stdout
    assert "replay [" in proc.stderr  # the progress bar
    assert "joint state ignored" in proc.stderr  # malformed input reported
    again = subprocess.run([*CLI, "replay",
                            str(sqlite), str(out)], cwd=REPO, capture_output=True, text=True,
                           timeout=60)
    assert again.returncode == 2 and "exists already" in again.stderr


def test_replay_with_a_bad_config_leaves_no_output(tmp_path) -> None:
    params = tmp_path / "bad.yaml"
    params.write_text("/**:\n  ros__parameters:\n    end_effector_frame: no_such_frame\n")
    out = tmp_path / "out"
    with pytest.raises(ReachableSpaceError):
        replay(REPO / "bags" / "panda_free", out, params=[params], progress=None)
    assert not out.exists()


def test_output_bags_decode_in_foxglove_libraries_and_show_the_robot(replayed):
    """Every replay output read by Foxglove's own libraries: all messages decode, counts agree,
    /robot_description latched, /tf + /tf_static cover every link of the URDF."""
    outs = {bag: next(out.glob("*.mcap")) for bag, (_, out) in replayed.items()}
    summaries = dict(zip(outs, foxglove_decode(list(outs.values()))))
    for bag, summary in summaries.items():
        counts = {t: e["count"] for t, e in summary["topics"].items() if e["count"]}
        assert counts == dict(replayed[bag][0].output_counts), bag
        check_robot_topics(summary)
        assert summary["urdfLinks"][0] == "panda_link0"


def test_record_count_of_the_output_equals_both_readers(replayed) -> None:
    from reachable_space_ros.bag.verify import count_messages

    _, out = replayed["panda_scene"]
    counted = count_messages(out)
    read = cross_read(out)
    assert dict(counted) == {t: len(m) for t, m in read.messages.items()}
    assert count_messages(out, skip_index=False) == counted


def test_record_count_skips_message_indexes_through_the_pinned_mcap_internals(replayed) -> None:
    """The count's fast reader overrides mcap's private StreamReader._read_record: with the
    pinned mcap it must be in use and skip every Message Index record (this fails loudly when
    mcap's internals change; the count then falls back to the plain reader)."""
    from mcap.records import MessageIndex

    from reachable_space_ros.bag.verify import _counting_reader, _skipping_reader_class

    assert _skipping_reader_class() is not None, "mcap's StreamReader internals changed"
    _, out = replayed["panda_scene"]
    file = next(out.glob("*.mcap"))
    kinds = {}
    for skip in (True, False):
        with file.open("rb") as stream:
            reader = _counting_reader(stream, skip)
            assert isinstance(reader, _skipping_reader_class()) == skip
            kinds[skip] = Counter(type(r).__name__ for r in reader.records)
    assert kinds[False].pop(MessageIndex.__name__) > 0
    assert MessageIndex.__name__ not in kinds[True] and kinds[True] == kinds[False]


def test_record_count_falls_back_to_the_plain_reader_when_mcap_changes(replayed, monkeypatch
                                                                         ) -> None:
    """A StreamReader._read_record of another signature (mcap's internals changed): no
    override, the plain reader, the same counts."""
    from mcap.stream_reader import StreamReader

    from reachable_space_ros.bag import verify

    _, out = replayed["panda_scene"]
    expected = verify.count_messages(out)
    original = StreamReader._read_record
    monkeypatch.setattr(StreamReader, "_read_record",
                        lambda self, op, length, extra=None: original(self, op, length))
    verify._skipping_reader_class.cache_clear()
    try:
        assert verify._skipping_reader_class() is None
        assert verify.count_messages(out) == expected
    finally:
        monkeypatch.undo()
        verify._skipping_reader_class.cache_clear()


@pytest.mark.parametrize("compress", [True, False])
def test_writer_reuses_one_chunk_buffer_and_both_readers_agree(tmp_path, monkeypatch,
                                                                compress) -> None:
    """Small chunks (closed in the middle of a write_many, a topic added after messages): one
    buffer serves every chunk, and mcap, rosbags and the record count read every message."""
    from reachable_space_ros.bag import bagio
    from reachable_space_ros.bag.verify import count_messages

    monkeypatch.setattr(bagio, "CHUNK_BYTES", 1000)
    out = tmp_path / "out"
    sent: dict[str, list[tuple[int, bytes]]] = {"/a": [], "/b": []}
    with bagio.BagWriter(out, compress=compress) as writer:
        a = writer.add_topic("/a", "std_msgs/msg/String")
        buffer = writer.storage._buffer
        for i in range(300):
            items = [(a, b"\x00\x01\x00\x00" + bytes([i % 256]) * (i % 97 + k)) for k in (0, 5)]
            writer.write_many(i, items)
            sent["/a"] += [(i, d) for _, d in items]
        b = writer.add_topic("/b", "std_msgs/msg/String")
        for i in range(300, 400):
            writer.write(b, i, b"\x00\x01\x00\x00" + b"x" * (i % 50))
            sent["/b"].append((i, b"\x00\x01\x00\x00" + b"x" * (i % 50)))
        assert writer.storage.chunk.bio is buffer and len(writer.storage.chunks) > 20
    read = cross_read(out)
    assert {t: sorted(m) for t, m in read.messages.items()} == sent
    assert count_messages(out) == Counter({"/a": 600, "/b": 100})
