"""`reachable-space record`: record live topics into a rosbag2 MCAP directory."""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

from reachable_space_ros.cli.errors import CliError

HELP = "Record topics of the live ROS 2 graph into a rosbag2 MCAP bag (metadata v9, jazzy)."


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("-o", "--output", required=True, help="new bag directory to create")
    parser.add_argument("--topics", nargs="+", required=True, metavar="TOPIC",
                        help="topics to record (subscribed as soon as a publisher appears)")
    parser.add_argument("--duration", type=float, default=None,
                        help="stop after this many seconds (default: until SIGINT/SIGTERM)")
    parser.add_argument("--robot-tf", nargs="+", type=Path, default=[], metavar="PARAMS",
                        help="also write the robot of these node parameters files (as "
                             "robot_state_publisher would): /robot_description, /tf_static and "
                             "/tf from the recorded joint_states")
    parser.add_argument("--no-compression", action="store_true",
                        help="write uncompressed MCAP chunks (default: zstd chunks)")


def run(args: argparse.Namespace) -> int:
    from reachable_space_ros.bag.recorder import record
    from reachable_space_ros.core.errors import ReachableSpaceError

    if args.duration is not None and not args.duration > 0:
        raise CliError(f"--duration must be > 0, got {args.duration}")
    for path in args.robot_tf:
        if not path.is_file():
            raise CliError(f"no parameters file at {path}")
    try:
        result = record(args.output, args.topics, args.duration, compress=not args.no_compression,
                        robot_params=args.robot_tf)
    except ReachableSpaceError as exc:  # BagError, ConfigError, ModelError
        raise CliError(str(exc)) from exc
    for t in result.topics.values():
        print(f"{t.topic}: {t.count} messages [{t.msgtype}]")
    for topic in result.missing:
        print(f"{topic}: no publisher appeared, not recorded", file=sys.stderr)
    print(f"recorded {result.total} messages on {len(result.topics)} topics into {result.path}")
    return 0 if result.topics else 1
