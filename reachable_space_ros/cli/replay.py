"""`reachable-space replay`: a bag in, the node's outputs (+ TF) out, computed offline."""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

from reachable_space_ros.cli.errors import CliError
from reachable_space_ros.ros.topics import ENVIRONMENT_PLANES_TOPIC, JOINT_STATES_TOPIC, absolute

HELP = (
    "Replay a rosbag2 bag (MCAP or sqlite3) through the node's computation offline and write "
    "an MCAP bag with the inputs, reachable_space/{polytope,polytopes,markers}, /tf and "
    "/tf_static."
)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("input", help="input rosbag2 bag directory")
    parser.add_argument("output", help="output bag directory (must not exist)")
    parser.add_argument("--params", action="append", default=[], metavar="YAML",
                        help="ROS 2 params file of the node (repeatable; later files override), "
                             "e.g. config/panda.yaml")
    parser.add_argument("--joint-states-topic", default=absolute(JOINT_STATES_TOPIC))
    parser.add_argument("--planes-topic", default=absolute(ENVIRONMENT_PLANES_TOPIC))
    parser.add_argument("--reports", type=int, default=10,
                        help="print at most this many malformed-input reports (default 10)")
    parser.add_argument("--quiet", action="store_true", help="no progress bar")


def run(args: argparse.Namespace) -> int:
    from reachable_space_ros.bag.replay import replay
    from reachable_space_ros.core.errors import ReachableSpaceError

    for path in args.params:
        if not Path(path).is_file():
            raise CliError(f"params file not found: {path}")
    if Path(args.output).exists():
        raise CliError(f"{args.output} exists already; choose a new output directory")
    try:
        summary = replay(args.input, args.output, args.params, args.joint_states_topic,
                         args.planes_topic, progress=None if args.quiet else sys.stderr)
    except ReachableSpaceError as exc:
        raise CliError(str(exc)) from exc
    for line in summary.reports[: args.reports]:
        print(f"  {line}", file=sys.stderr)
    hidden = sum(summary.rejected.values()) - min(args.reports, len(summary.reports))
    if hidden > 0:
        print(f"  ... and {hidden} more reports", file=sys.stderr)
    for line in summary.lines():
        print(line)
    print(f"wrote {args.output}")
    return 0
