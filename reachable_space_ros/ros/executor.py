"""The executor every ROS entry point spins: rclpy's single-threaded one, safe to abandon.

A SIGINT/SIGTERM during start-up shuts the context down; rclpy's `Executor.__init__` then fails
before it sets `_sigint_gc`, and its `__del__` prints an `AttributeError` traceback to the user on
the way out. The class default below makes that `__del__` a no-op instead.
"""
from __future__ import annotations

from rclpy.executors import SingleThreadedExecutor

__all__ = ["Executor"]


class Executor(SingleThreadedExecutor):
    """`SingleThreadedExecutor` whose finaliser survives a failed `__init__`."""

    _sigint_gc = None  # read by rclpy's __del__; __init__ sets the real guard condition
