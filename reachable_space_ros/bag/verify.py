"""Cross-check a rosbag2 MCAP bag with two independent readers: rosbags and the `mcap` library.

`cross_read(path)` reads every message with both and raises `BagVerifyError` unless they agree
message by message (topic, log time, bytes) and agree with metadata.yaml's counts. Replay runs it
on its output; the tests run it on every bundled and produced bag.
"""
from __future__ import annotations

from collections import defaultdict
from dataclasses import dataclass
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
