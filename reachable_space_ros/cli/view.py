"""`reachable-space view`: a Foxglove WebSocket view of a running reachable_space graph.

Attaches to the live graph over DDS (this machine's ROS_DOMAIN_ID) and serves what the node and
the robot publish to the Foxglove app at ws://HOST:PORT (viewer/bridge.py): the robot from the
parameters file's URDF with /tf from Pinocchio at every joint state, the polytope messages, the
markers and the diagnostics. No ROS installation is needed besides this package's venv. It runs
at idle CPU priority unless ``--priority normal`` (viewer/priority.py): it only observes, and
must not slow down the node it watches.
"""
from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

from .demo import _share_dir, add_view_arguments
from .errors import CliError

PROFILE_ENV = "RSR_VIEW_PROFILE"  # a path: the view's loop runs under cProfile, stats saved there
HELP = "serve a live Foxglove WebSocket view of a running reachable_space node (over DDS)"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--params", type=Path, nargs="+",
                        default=[_share_dir() / "config" / "panda.yaml"],
                        help="the node's parameters file(s): which robot, frame prefix "
                             "(default: config/panda.yaml)")
    parser.add_argument("--namespace", default="",
                        help="namespace of the node (its relative topics resolve in it)")
    parser.add_argument("--duration", type=float, default=None,
                        help="stop after this many seconds (default: until Ctrl-C)")
    parser.add_argument("--quiet", action="store_true",
                        help="print only the ws:// line (no live line once a second)")
    parser.add_argument("--priority", choices=("idle", "normal"), default="idle",
                        help="CPU priority of the view: idle (SCHED_IDLE, else nice 19; the "
                             "default: it never takes CPU time from the node) or normal")
    add_view_arguments(parser)


def _profiler():
    """A running ``cProfile.Profile`` of the view's loop when ``RSR_VIEW_PROFILE`` names a
    file (benchmarks/bench_live_view.py --profile), else None."""
    if not os.environ.get(PROFILE_ENV):
        return None
    import cProfile

    profile = cProfile.Profile(time.thread_time)  # CPU time of this thread, not wall
    profile.enable()
    return profile


def run(args: argparse.Namespace) -> int:
    from reachable_space_ros.app.config import NodeConfig
    from reachable_space_ros.core.errors import ReachableSpaceError
    from reachable_space_ros.ros.session import ros_session
    from reachable_space_ros.viewer.bridge import VIEW_NODE_NAME, LiveView
    from reachable_space_ros.viewer.priority import lower_priority

    for path in args.params:
        if not path.is_file():
            raise CliError(f"no parameters file at {path}")
    if args.duration is not None and not args.duration > 0:
        raise CliError(f"--duration must be > 0, got {args.duration}")
    try:
        view = LiveView(NodeConfig.from_yaml_files(args.params), namespace=args.namespace,
                        host=args.host, port=args.port)
    except ReachableSpaceError as exc:  # ViewerError, ConfigError, ModelError
        raise CliError(str(exc)) from exc
    print(f"[view] Foxglove live view on ws://{args.host}:{view.port} "
          f"(layout: {_share_dir() / 'config' / 'foxglove_layout.json'}); Ctrl-C stops",
          flush=True)
    with ros_session(VIEW_NODE_NAME) as session:
        view.attach(session.node)
        # after start-up (an idle-priority start can starve on a busy machine), over every
        # thread there is by now (DDS, the WebSocket server); later threads inherit it
        priority = lower_priority() if args.priority == "idle" else "normal"
        if not args.quiet:
            print(f"[view] CPU priority {priority}", flush=True)
        profile = _profiler()
        try:
            start = time.monotonic()
            next_line = start + 1.0
            while not session.stop:
                view.poll(0.05)  # the view's own wait set (viewer/intake.py), not spin_once
                now = time.monotonic()
                if now >= next_line and view.stats is not None:
                    if not args.quiet:
                        print(view.stats.line("[view]"), flush=True)
                    next_line += 1.0
                if args.duration is not None and now - start > args.duration:
                    break
        finally:
            if profile is not None:
                profile.disable()
                profile.dump_stats(os.environ[PROFILE_ENV])
            view.close()
    if not args.quiet:
        print("[view] stopped", file=sys.stderr)
    return 0
