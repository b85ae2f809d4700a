"""rosbag2 reading/writing shared by the recorder, player, replay and render.

- `BagWriter`: rosbags' rosbag2 writer (metadata version 9, MCAP storage, zstd chunks) that
  stamps `ros_distro: jazzy` (rosbags writes "rosbags") in metadata.yaml *and* in the MCAP's
  `rosbag2` metadata record, the two places `ros2 bag info` and Foxglove read it from.
- QoS conversions rclpy <-> rosbags (the enum values are rmw's in both), and the playback QoS
  chosen from a topic's offered profiles the way rosbag2's player adapts them.
- `message_class(type_name)`: the rosidl Python class of a type name, e.g. for raw pub/sub.
- `read_bag(path)`: every message of a rosbag2 bag (MCAP or sqlite3) in log-time order;
  `topics(path)` its topics. Both also take a Reader opened by `opened_bag(path)`, so a caller
  needing both (the replay) parses the bag's metadata.yaml once.
"""
from __future__ import annotations

import functools
import importlib
import io
import re
import struct
import threading
from collections.abc import Iterator, Sequence
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path

import yaml as yaml_c
from rosbags.interfaces import (
    Connection,
    Qos,
    QosDurability,
    QosHistory,
    QosLiveliness,
    QosReliability,
    QosTime,
)
from rosbags.rosbag2 import Reader, StoragePlugin, Writer
from rosbags.rosbag2 import writer as rosbags_writer
from rosbags.rosbag2.enums import CompressionMode
from rosbags.rosbag2.storage_mcap import McapWriter, zstd
from ruamel.yaml import YAML

from reachable_space_ros.core.errors import ReachableSpaceError
from reachable_space_ros.ros.cdr import sec_nanosec

from .typestore import type_info

ROS_DISTRO = "jazzy"
BAG_VERSION = 9
DEFAULT_PLAYBACK_DEPTH = 100  # volatile topics: room for reliable retransmits at 100 Hz
LATCHED_PLAYBACK_DEPTH = 10  # transient local: a late joiner gets the last few (newest wins)
INFINITE_NS = 2**63 - 1  # RMW_DURATION_INFINITE as rclpy reports it


class BagError(ReachableSpaceError, RuntimeError):
    """A bag cannot be opened, read or written (path, format, unknown type)."""


# ----------------------------------------------------------------------------- writing
_DISTRO_LINE = re.compile(r"^(\s*ros_distro:)[^\n]*$", re.MULTILINE)


def _load_yaml(text: str):
    """Parsed YAML (PyYAML's libyaml safe loader when built with it: ~10x ruamel's speed)."""
    return yaml_c.load(text, Loader=getattr(yaml_c, "CSafeLoader", yaml_c.SafeLoader))


_WRAPPED = re.compile(r": \n +(?=\S)")  # a long scalar ruamel wrapped onto the next line


def _with_distro(yaml_text: str) -> str:
    """`yaml_text` (a rosbag2_bagfile_information mapping) with ros_distro set to jazzy and long
    values (type hashes) each on its line, as the ruamel round trip of ``_redump_with_distro``
    writes it: done on the text (its one line replaced, wrapped values joined), kept when it
    parses to the same mapping, else the round trip."""
    fast = _WRAPPED.sub(": ", _DISTRO_LINE.sub(rf"\1 {ROS_DISTRO}", yaml_text, count=1))
    want = _load_yaml(yaml_text)
    if isinstance(want, dict):
        info = want.get("rosbag2_bagfile_information", want)
        if isinstance(info, dict):
            info["ros_distro"] = ROS_DISTRO
            if _load_yaml(fast) == want:
                return fast
    return _redump_with_distro(yaml_text)


class _LibyamlSafe:
    """``ruamel.yaml.YAML(typ="safe")`` as rosbags' writer uses it (``default_flow_style``,
    ``dump(data, stream)``), emitting with PyYAML's libyaml safe dumper instead: ~10-30x faster
    (a replay's metadata.yaml: ~40 against ~2 ms, dumped twice) and the same text for what
    rosbags dumps (plain scalars, block mappings with sorted keys, block sequences at the
    parent's indentation), but for long scalars, which ruamel wraps onto the next line and
    ``_with_distro`` joins again; the output bag is byte-identical (test/test_bag_replay.py)."""

    def __init__(self, typ: str = "safe") -> None:
        self.default_flow_style: bool | None = False

    def dump(self, data, stream) -> None:
        stream.write(yaml_c.dump(data, Dumper=yaml_c.CSafeDumper, sort_keys=True,
                                 default_flow_style=self.default_flow_style))


_EMITTER_LOCK = threading.Lock()


@contextmanager
def _libyaml_in_rosbags() -> Iterator[None]:
    """rosbags' writer dumping its metadata with ``_LibyamlSafe`` while in the block (its
    ``YAML`` name swapped, under a lock: writers closing in two threads at once take turns);
    unchanged where PyYAML was built without libyaml."""
    if not hasattr(yaml_c, "CSafeDumper"):
        yield
        return
    with _EMITTER_LOCK:
        saved, rosbags_writer.YAML = rosbags_writer.YAML, _LibyamlSafe
        try:
            yield
        finally:
            rosbags_writer.YAML = saved


def _redump_with_distro(yaml_text: str) -> str:
    yaml = YAML(typ="safe")
    yaml.default_flow_style = False
    yaml.width = 4096  # keep a type hash on its line
    data = yaml.load(yaml_text)
    target = data.get("rosbag2_bagfile_information", data)
    target["ros_distro"] = ROS_DISTRO
    out = io.StringIO()
    yaml.dump(data, out)
    return out.getvalue() if yaml_text.endswith("\n") else out.getvalue().strip()


# an MCAP Message record's opcode, length and fixed fields: channel id, sequence, log time,
# publish time (the data follows)
_MESSAGE_RECORD = struct.Struct("<BQHIQQ")
CHUNK_BYTES = 4 << 20  # uncompressed MCAP chunk size (rosbags closes a chunk past 1 MiB)
#: zstd level of the chunks: 1 compresses a replay's output in half the CPU of rosbags' 3 for
#: 4 % more bytes (benchmarks/bench_replay.py: 0.040 against 0.077 ms per state, 8.5 / 8.2 MB
#: for bags/panda_free); the messages are the same bytes whatever the level
ZSTD_LEVEL = 1


class _ChunkBuffer:
    """The pending MCAP chunk's bytes (the ``write``, ``tell`` and ``getvalue`` of the BytesIO
    rosbags gives each chunk) in one bytearray kept from chunk to chunk: a new BytesIO per
    4 MiB chunk is a fresh mapping as it grows, whose every page the kernel zeroes on first
    touch (~1,000 page faults per chunk; ~11,000 of a replay's ~16,000 on bags/panda_free).
    ``getvalue`` is a view of the bytes written (read before the next write)."""

    __slots__ = ("buf", "pos")

    def __init__(self) -> None:
        self.buf = bytearray()
        self.pos = 0

    def write(self, data: bytes | memoryview) -> int:
        end = self.pos + len(data)
        self.buf[self.pos:end] = data  # in place, or longer where it passes the end
        self.pos = end
        return len(data)

    def tell(self) -> int:
        return self.pos

    def getvalue(self) -> memoryview:
        return memoryview(self.buf)[:self.pos]


class _JazzyMcapWriter(McapWriter):
    """rosbags' MCAP storage whose embedded rosbag2 metadata says ros_distro: jazzy, writing each
    message record with one ``struct.pack_into`` (the bytes rosbags writes, without its
    per-field buffers) into chunks of ``CHUNK_BYTES`` held in one reused buffer
    (``_ChunkBuffer``), compressed at ``ZSTD_LEVEL``."""

    def __init__(self, path: Path, compression: CompressionMode) -> None:
        super().__init__(path, compression)
        if compression == CompressionMode.STORAGE:
            self.compressor = functools.partial(zstd.compress, level=ZSTD_LEVEL)
        self._buffer = _ChunkBuffer()
        self._buffer.write(self.chunk.bio.getvalue())  # (nothing yet: no topic added)
        self.chunk.bio = self._buffer  # type: ignore[assignment]

    def close_chunk(self) -> None:
        super().close_chunk()  # compressed from the buffer's view; then a new chunk, reset:
        self._buffer.pos = 0
        self.chunk.bio = self._buffer  # type: ignore[assignment]

    def write(self, connection: Connection, timestamp: int, data: bytes | memoryview) -> None:
        self.write_many(timestamp, ((connection.id, data),))

    def write_many(self, timestamp: int,
                   items: Sequence[tuple[int, bytes | memoryview]]) -> None:
        """``write`` of each ``(connection id, data)`` in order, all at ``timestamp``: the same
        records, index entries and chunk boundaries, with the times compared once."""
        if timestamp < self.message_start_time:
            self.message_start_time = timestamp
        if timestamp > self.message_end_time:
            self.message_end_time = timestamp
        stats, head = self.channel_stats, _MESSAGE_RECORD.size
        pack_into = _MESSAGE_RECORD.pack_into
        chunk, out = self.chunk, self._buffer
        buf, pos = out.buf, out.pos
        for cid, data in items:
            stats[cid] += 1
            if timestamp < chunk.message_start_time:
                chunk.message_start_time = timestamp
            if timestamp > chunk.message_end_time:
                chunk.message_end_time = timestamp
            chunk.msgs[cid].append((timestamp, pos))
            size = len(data)
            start, end = pos + head, pos + head + size
            if end > len(buf):  # the buffer's first chunk (or a larger one): grow it
                buf.extend(bytes(end - len(buf)))
            pack_into(buf, pos, 0x05, 22 + size, cid, 0, timestamp, timestamp)
            buf[start:end] = data
            pos = end
            if pos > CHUNK_BYTES:
                out.pos = pos
                self.close_chunk()
                chunk, pos = self.chunk, 0
        out.pos = pos

    def close(self, version: int, metadata: str) -> None:
        super().close(version, _with_distro(metadata))


class BagWriter(Writer):
    """rosbag2 v9 MCAP writer (zstd-compressed chunks by default) with ros_distro jazzy."""

    STORAGE_PLUGINS = {**Writer.STORAGE_PLUGINS, StoragePlugin.MCAP: _JazzyMcapWriter}

    def __init__(self, path: Path | str, *, compress: bool = True) -> None:
        super().__init__(path, version=BAG_VERSION, storage_plugin=StoragePlugin.MCAP)
        self._own: dict[int, Connection] = {}  # connection id -> connection (``write``)
        if compress:
            # STORAGE mode = compressed MCAP chunks: readable by mcap, rosbags and rosbag2.
            self.compression_mode = CompressionMode.STORAGE
            self.compression_format = "zstd"

    def add_topic(self, topic: str, msgtype: str, qos: Sequence[Qos] = (),
                  rihs01: str | None = None) -> Connection:
        """Add a topic with its ros2msg schema (for Foxglove) and RIHS01 hash."""
        info = type_info(msgtype)
        with _libyaml_in_rosbags():  # its QoS profiles dumped as YAML into the MCAP channel
            return self.add_connection(topic, msgtype, msgdef=info.msgdef,
                                       rihs01=rihs01 or info.rihs01,
                                       offered_qos_profiles=list(qos))

    def write(self, connection: Connection, timestamp: int, data: bytes | memoryview) -> None:
        """``Writer.write`` without its linear search of the connection list (a connection of
        this writer is recognised by identity; anything else takes rosbags' checks)."""
        storage = self.storage
        if (storage is None or self.compression_mode == CompressionMode.MESSAGE
                or self._own.get(connection.id) is not connection):
            self._own = {c.id: c for c in self.connections}
            super().write(connection, timestamp, data)
            return
        storage.write(connection, timestamp, data)
        self.counts[connection.id] += 1
        if timestamp < self.min_timestamp:
            self.min_timestamp = timestamp
        if timestamp > self.max_timestamp:
            self.max_timestamp = timestamp

    def write_many(self, timestamp: int, items: Sequence[tuple[Connection, bytes]]) -> None:
        """``write(connection, timestamp, data)`` for each ``(connection, data)`` in order (the
        same bag; one call per joint state of the replay instead of one per message)."""
        storage, own = self.storage, self._own
        records = []   # (connection id, data), each connection checked to be this writer's
        fast = (isinstance(storage, _JazzyMcapWriter)
                and self.compression_mode != CompressionMode.MESSAGE)
        if fast:
            for connection, data in items:
                cid = connection.id
                if own.get(cid) is not connection:
                    break
                records.append((cid, data))
        if not fast or len(records) != len(items):   # (no items, not fast: write's own path)
            for connection, data in items:
                self.write(connection, timestamp, data)
            return
        counts = self.counts
        for cid, _ in records:
            counts[cid] += 1
        if timestamp < self.min_timestamp:
            self.min_timestamp = timestamp
        if timestamp > self.max_timestamp:
            self.max_timestamp = timestamp
        storage.write_many(timestamp, records)

    def close(self) -> None:
        with _libyaml_in_rosbags():  # metadata.yaml, and its copy in the MCAP's metadata record
            super().close()
        self.metapath.write_text(_with_distro(self.metapath.read_text()), "utf8")


# ----------------------------------------------------------------------------- QoS
def _ns_to_time(ns: int) -> QosTime:
    return QosTime(*sec_nanosec(ns))


def qos_from_rclpy(profile) -> Qos:
    """A rosbags Qos from an rclpy QoSProfile (e.g. one `get_publishers_info_by_topic` reports)."""
    return Qos(
        history=QosHistory(int(profile.history)),
        depth=int(profile.depth),
        reliability=QosReliability(int(profile.reliability)),
        durability=QosDurability(int(profile.durability)),
        deadline=_ns_to_time(profile.deadline.nanoseconds),
        lifespan=_ns_to_time(profile.lifespan.nanoseconds),
        liveliness=QosLiveliness(int(profile.liveliness)),
        liveliness_lease_duration=_ns_to_time(profile.liveliness_lease_duration.nanoseconds),
        avoid_ros_namespace_conventions=bool(profile.avoid_ros_namespace_conventions),
    )


def _uniform(values: list, wanted, otherwise):
    """`wanted` when every offered profile has it, else `otherwise` (rosbag2's adaptation)."""
    return wanted if values and all(v == wanted for v in values) else otherwise


def playback_qos(offered: Sequence[Qos]):
    """rclpy QoSProfile to republish a topic recorded with these offered profiles.

    Reliability and durability are kept when every recorded publisher agreed (else best effort /
    volatile, which any subscriber can match). History is keep-last with the recorded depth, or
    (when the graph reported none: remote endpoints report depth 0, history unknown) 100 for
    volatile topics and 10 for latched ones.
    """
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

    reliable = _uniform([q.reliability for q in offered], QosReliability.RELIABLE, None)
    latched = _uniform([q.durability for q in offered], QosDurability.TRANSIENT_LOCAL, None)
    depth = max((q.depth for q in offered), default=0) or (
        LATCHED_PLAYBACK_DEPTH if latched else DEFAULT_PLAYBACK_DEPTH)
    return QoSProfile(
        history=HistoryPolicy.KEEP_LAST,
        depth=depth,
        reliability=ReliabilityPolicy.RELIABLE if reliable else ReliabilityPolicy.BEST_EFFORT,
        durability=DurabilityPolicy.TRANSIENT_LOCAL if latched else DurabilityPolicy.VOLATILE,
    )


# ----------------------------------------------------------------------------- types
def message_class(type_name: str):
    """The rosidl Python class of `pkg/msg/Name`; BagError when it is not installed."""
    try:
        pkg, kind, name = type_name.split("/")
        return getattr(importlib.import_module(f"{pkg}.{kind}"), name)
    except (ValueError, ImportError, AttributeError) as exc:
        raise BagError(f"message type {type_name!r} is not available in this environment") from exc


# ----------------------------------------------------------------------------- reading
@dataclass(frozen=True)
class BagMessage:
    """One recorded message: topic, type, log time [ns] and the raw CDR bytes."""

    topic: str
    msgtype: str
    timestamp: int
    data: bytes


@dataclass(frozen=True)
class TopicSummary:
    """A topic of a bag with its type, hash, offered QoS and message count."""

    topic: str
    msgtype: str
    rihs01: str
    qos: tuple[Qos, ...]
    count: int


def open_reader(path: Path | str) -> Reader:
    """An opened rosbags rosbag2 Reader; BagError with the reason when it cannot be."""
    try:
        reader = Reader(Path(path))
        reader.open()
    except Exception as exc:  # rosbags raises several types (ReaderError, FileNotFoundError...)
        raise BagError(f"cannot open bag {path}: {exc}") from exc
    return reader


@contextmanager
def opened_bag(path: Path | str) -> Iterator[Reader]:
    """``open_reader(path)`` as a context manager (closed on exit)."""
    reader = open_reader(path)
    try:
        yield reader
    finally:
        reader.close()


def topics(source: Path | str | Reader) -> list[TopicSummary]:
    """The topics of a bag (one entry per topic, QoS profiles of all its connections);
    ``source``: the bag's path, or a Reader opened already (left open)."""
    if not isinstance(source, Reader):
        with opened_bag(source) as reader:
            return topics(reader)
    out: dict[str, TopicSummary] = {}
    for conn in source.connections:
        prev = out.get(conn.topic)
        qos = tuple(getattr(conn.ext, "offered_qos_profiles", ()))
        out[conn.topic] = TopicSummary(
            conn.topic, conn.msgtype, conn.digest,
            (prev.qos if prev else ()) + qos, (prev.count if prev else 0) + conn.msgcount)
    return list(out.values())


def read_bag(source: Path | str | Reader,
             topic_names: Sequence[str] | None = None) -> Iterator[BagMessage]:
    """Every message (of `topic_names`, default all) in log-time order, as raw bytes;
    ``source``: the bag's path, or a Reader opened already (left open)."""
    if not isinstance(source, Reader):
        with opened_bag(source) as reader:
            yield from read_bag(reader, topic_names)
        return
    conns = [c for c in source.connections if topic_names is None or c.topic in topic_names]
    for conn, timestamp, data in source.messages(connections=conns):
        yield BagMessage(conn.topic, conn.msgtype, int(timestamp), bytes(data))


def metadata(path: Path | str) -> dict:
    """The parsed metadata.yaml mapping `rosbag2_bagfile_information`."""
    meta = Path(path) / "metadata.yaml"
    if not meta.is_file():
        raise BagError(f"{path} is not a rosbag2 directory (no metadata.yaml)")
    return _load_yaml(meta.read_text())["rosbag2_bagfile_information"]
