"""Cross-check a rosbag2 MCAP bag with two independent readers: rosbags and the `mcap` library.

`cross_read(path)` reads every message with both and raises `BagVerifyError` unless they agree
message by message (topic, log time, bytes) and agree with metadata.yaml's counts; the tests run
it on every bundled and produced bag. `count_messages(path)` is the replay's cheap check of its
own output: the MCAP's records are read with the `mcap` library's stream reader (chunks as they
are), each chunk is decompressed and its message records counted per channel, and the counts
must equal the MCAP's summary statistics and metadata.yaml (no message objects: ~1 µs per
message instead of two full decodes).
"""
from __future__ import annotations

import struct
from collections import Counter, defaultdict
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

from .bagio import BagError, metadata, read_bag


class BagVerifyError(BagError):
    """The two readers disagree, or disagree with metadata.yaml."""


@dataclass(frozen=True)
class CrossRead:
    """Messages per topic as (log time ns, bytes), the schemas the MCAP embeds, its header."""

    messages: dict[str, list[tuple[int, bytes]]]
    schemas: dict[str, tuple[str, str]]  # type name -> (encoding, schema text)
    profile: str
    library: str

    def count(self, topic: str) -> int:
        return len(self.messages.get(topic, []))


def _mcap_files(path: Path) -> list[Path]:
    meta = metadata(path)
    if meta.get("storage_identifier") != "mcap":
        raise BagVerifyError(f"{path} is not an MCAP bag ({meta.get('storage_identifier')})")
    return [path / rel for rel in meta["relative_file_paths"]]


def read_with_mcap(path: Path | str) -> CrossRead:
    """Every message of an MCAP rosbag2 directory via the `mcap` library (log-time order)."""
    from mcap.reader import make_reader

    path = Path(path)
    messages: dict[str, list[tuple[int, bytes]]] = defaultdict(list)
    schemas: dict[str, tuple[str, str]] = {}
    profile = library = ""
    for file in _mcap_files(path):
        with file.open("rb") as stream:
            reader = make_reader(stream)
            header = reader.get_header()
            profile, library = header.profile, header.library
            for schema, channel, message in reader.iter_messages(log_time_order=True):
                messages[channel.topic].append((int(message.log_time), bytes(message.data)))
                if schema is not None:
                    schemas[schema.name] = (schema.encoding, schema.data.decode())
    return CrossRead(dict(messages), schemas, profile, library)


def cross_read(path: Path | str) -> CrossRead:
    """Read `path` with mcap and rosbags; raise BagVerifyError unless they and the metadata
    agree."""
    path = Path(path)
    via_mcap = read_with_mcap(path)
    via_rosbags: dict[str, list[tuple[int, bytes]]] = defaultdict(list)
    for msg in read_bag(path):
        via_rosbags[msg.topic].append((msg.timestamp, msg.data))
    for topic in set(via_mcap.messages) | set(via_rosbags):
        a, b = sorted(via_mcap.messages.get(topic, [])), sorted(via_rosbags.get(topic, []))
        if a != b:
            raise BagVerifyError(f"{path}: mcap and rosbags disagree on {topic} "
                                 f"({len(a)} vs {len(b)} messages)")
    for entry in metadata(path)["topics_with_message_count"]:
        topic, count = entry["topic_metadata"]["name"], int(entry["message_count"])
        if via_mcap.count(topic) != count:
            raise BagVerifyError(f"{path}: metadata.yaml says {count} messages on {topic}, "
                                 f"the MCAP holds {via_mcap.count(topic)}")
    return via_mcap


_RECORD_HEAD = struct.Struct("<BQ")  # opcode, length
_MESSAGE_CHANNEL = struct.Struct("<H")
_MESSAGE_OPCODE = 0x05


def _chunk_channel_counts(chunk) -> Counter[int]:
    """Message records per channel id in one MCAP Chunk record (decompressed here)."""
    from mcap.stream_reader import get_chunk_data_stream

    stream, length = get_chunk_data_stream(chunk)
    data = stream.read(length)
    counts: Counter[int] = Counter()
    pos, end = 0, len(data)
    while pos < end:
        opcode, size = _RECORD_HEAD.unpack_from(data, pos)
        pos += 9
        if opcode == _MESSAGE_OPCODE:
            counts[_MESSAGE_CHANNEL.unpack_from(data, pos)[0]] += 1
        pos += size
    if pos != end:
        raise BagVerifyError(f"a chunk's records overrun it ({pos} of {end} bytes)")
    return counts


@lru_cache(maxsize=1)
def _skipping_reader_class():
    """A subclass of the `mcap` library's StreamReader that skips the Message Index records
    unread (the count needs none of them: one per channel and chunk, whose entries the library
    parses one by one, ~2/3 of this check's time on a replay's output), or None when the
    library's internals it relies on - ``StreamReader._read_record(opcode, length)`` reading
    each record from ``self._stream`` - are not there (then the plain reader is used: the same
    counts, slower). test_bag_replay asserts the subclass is used with the pinned library."""
    import inspect

    from mcap.opcode import Opcode
    from mcap.stream_reader import StreamReader

    base = getattr(StreamReader, "_read_record", None)
    try:
        params = list(inspect.signature(base).parameters) if callable(base) else []
    except (TypeError, ValueError):
        params = []
    if params != ["self", "opcode", "length"]:
        return None

    class _Reader(StreamReader):
        def _read_record(self, opcode: int, length: int):
            stream = getattr(self, "_stream", None)
            if opcode == Opcode.MESSAGE_INDEX and stream is not None:
                stream.read(length)
                return None
            return super()._read_record(opcode, length)

    return _Reader


def _counting_reader(stream, skip_index: bool = True):
    """The `mcap` library's StreamReader (chunks emitted as they are), with the Message Index
    records skipped unread when ``skip_index`` and the library allows it
    (`_skipping_reader_class`); Message Index records, if read, are ignored by the count."""
    from mcap.stream_reader import StreamReader

    cls = _skipping_reader_class() if skip_index else None
    return (cls or StreamReader)(stream, emit_chunks=True)


def count_messages(path: Path | str, skip_index: bool = True) -> Counter[str]:
    """Messages per topic of an MCAP rosbag2 bag, counted record by record (module docstring);
    BagVerifyError unless the counts equal the MCAP's statistics and metadata.yaml.
    ``skip_index=False`` reads the Message Index records too (the plain reader: same counts)."""
    from mcap.records import Channel, Chunk, Message, Statistics

    path = Path(path)
    topics: Counter[str] = Counter()
    for file in _mcap_files(path):
        by_channel: Counter[int] = Counter()
        channels: dict[int, str] = {}
        stats: dict[int, int] | None = None
        with file.open("rb") as stream:
            for record in _counting_reader(stream, skip_index).records:
                if isinstance(record, Chunk):
                    by_channel.update(_chunk_channel_counts(record))
                elif isinstance(record, Message):
                    by_channel[record.channel_id] += 1
                elif isinstance(record, Channel):
                    channels[record.id] = record.topic
                elif isinstance(record, Statistics):
                    stats = dict(record.channel_message_counts)
        if stats is not None and {c: n for c, n in stats.items() if n} != dict(by_channel):
            raise BagVerifyError(f"{file}: the MCAP statistics say {stats}, its records hold "
                                 f"{dict(by_channel)} messages per channel")
        for cid, count in by_channel.items():
            if cid not in channels:
                raise BagVerifyError(f"{file}: {count} messages on an unknown channel {cid}")
            topics[channels[cid]] += count
    for entry in metadata(path)["topics_with_message_count"]:
        topic, count = entry["topic_metadata"]["name"], int(entry["message_count"])
        if topics[topic] != count:
            raise BagVerifyError(f"{path}: metadata.yaml says {count} messages on {topic}, "
                                 f"the MCAP holds {topics[topic]}")
    return topics
