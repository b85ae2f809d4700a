"""The messages of one engine tick, in publication order (the node and the offline replay).

- ``end_effector(p, stamp_ns, frame_id) -> bytes``: the serialized ``reachable_space/polytope``
  message, built first so the node can publish it before the envelopes are computed (latency);
- ``rest(result, frame_id, config, read=None)``: the ``(topic, bytes)`` pairs that follow it:
  ``reachable_space/polytopes`` and ``reachable_space/markers`` (or, once, a clear when markers
  were switched off), as the ``publish.*`` parameters ask; ``read``: the topics someone
  subscribes to (the node: a topic without subscribers is not built, a 10,000-plane polytope's
  markers cost 1.5-3 ms), None for every topic (a bag records them all).

Every message is serialized CDR (ros/cdr.py), which a publisher sends and a bag writer writes as
it is. Topic names are relative, as the node advertises them.
"""
from __future__ import annotations

from collections.abc import Container

from reachable_space_ros.app.config import NodeConfig
from reachable_space_ros.app.engine import TickResult
from reachable_space_ros.core.polytope import Polytope

from .markers import TickMarkers
from .messages import polytope_members, polytope_to_cdr, polytopes_to_array_cdr
from .topics import MARKERS_TOPIC, POLYTOPES_TOPIC


class TickOutputs:
    """Builds each tick's messages; remembers which markers are shown (see TickMarkers).

    The polytopes come from an engine tick (``TickResult``), whose OK and DEGENERATE ones are
    finite already: they are written without checking every number again (``finite=True``).
    """

    def __init__(self) -> None:
        self._markers = TickMarkers()
        # the end effector's polytope and its message members (``end_effector``), reused by
        # the array of ``rest`` where it comes first: its members computed once per tick
        self._ee: tuple[Polytope | None, tuple] = (None, ())

    def end_effector(self, p: Polytope, stamp_ns: int, frame_id: str) -> bytes:
        self._ee = (p, polytope_members(p, True))
        return polytope_to_cdr(p, stamp_ns, frame_id, members=self._ee[1])

    def rest(self, result: TickResult, frame_id: str, config: NodeConfig,
             read: Container[str] | None = None) -> list[tuple[str, bytes]]:
        stamp = result.stamp_ns
        out: list[tuple[str, bytes]] = []
        finite = [True] * len(result.polytopes)
        ee, ee_members = self._ee
        self._ee = (None, ())
        if config.publish_polytopes and (read is None or POLYTOPES_TOPIC in read):
            members = [ee_members if p is ee else None for p in result.polytopes]
            out.append((POLYTOPES_TOPIC, polytopes_to_array_cdr(result.polytopes, stamp,
                                                                frame_id, finite, members)))
        if config.publish_markers:
            # unread: nothing built, and what is shown stays as the last message left it (the
            # next one deletes what has gone since, as after any tick)
            if read is None or MARKERS_TOPIC in read:
                out.append((MARKERS_TOPIC, self._markers.tick(result, stamp, frame_id, config,
                                                              finite)))
        elif (cleared := self._markers.clear(stamp, frame_id)) is not None:
            out.append((MARKERS_TOPIC, cleared))  # switched off: remove what rviz still shows
        return out
