"""A private rclpy session for the command-line tools (record, play, simulate, demo).

Each tool runs one node on its own `rclpy.Context` with a single-threaded executor. SIGINT and
SIGTERM only set `session.stop` (rclpy's own handlers are off), so a tool finishes what it must
before exiting — flush and close a bag, wait for acknowledgements — instead of dying mid-write.
"""
from __future__ import annotations

import signal
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field
from typing import Any


@dataclass
class StopFlag:
    """Set by SIGINT/SIGTERM while installed; the tools' loops check `stop`."""

    stop: bool = False
    _old: dict = field(default_factory=dict)

    def install(self) -> None:
        for sig in (signal.SIGINT, signal.SIGTERM):
            self._old[sig] = signal.signal(sig, self._handler)

    def restore(self) -> None:
        for sig, handler in self._old.items():
            signal.signal(sig, handler)
        self._old.clear()

    def _handler(self, signum, frame) -> None:
        self.stop = True


@dataclass
class RosSession:
    """The node, its executor and the stop flag of one tool run."""

    node: Any
    executor: Any
    flag: StopFlag

    @property
    def stop(self) -> bool:
        return self.flag.stop


@contextmanager
def ros_session(node_name: str) -> Iterator[RosSession]:
    """Context, node and executor for `node_name`; all torn down (and signals restored) on exit."""
    import rclpy
    from rclpy.signals import SignalHandlerOptions

    from .executor import Executor

    flag = StopFlag()
    flag.install()
    context = rclpy.Context()
    rclpy.init(context=context, signal_handler_options=SignalHandlerOptions.NO)
    try:
        node = rclpy.create_node(node_name, context=context)
        executor = Executor(context=context)
        executor.add_node(node)
        try:
            yield RosSession(node, executor, flag)
        finally:
            executor.shutdown()
            node.destroy_node()
    finally:
        rclpy.try_shutdown(context=context)
        flag.restore()
