"""`reachable-space play`: publish a bag over DDS at the recorded timing."""
from __future__ import annotations

import argparse

from reachable_space_ros.cli.errors import CliError

HELP = "Play a rosbag2 bag (MCAP or sqlite3) over DDS at the recorded timing, QoS from the bag."


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("bag", help="rosbag2 bag directory")
    parser.add_argument(
        "--rate", type=float, default=1.0, help="playback speed factor (default 1)"
    )
    parser.add_argument("--loop", action="store_true", help="play again and again until SIGINT")
    parser.add_argument("--topics", nargs="+", metavar="TOPIC", help="only these topics")
    parser.add_argument("--delay", type=float, default=0.0,
                        help="seconds to wait after creating the publishers (discovery)")
    parser.add_argument("--wait-for-subscribers", type=float, default=0.0, metavar="TIMEOUT",
                        help="wait up to TIMEOUT s until every topic has a subscriber")


def run(args: argparse.Namespace) -> int:
    from reachable_space_ros.bag.bagio import BagError
    from reachable_space_ros.bag.player import play

    if not args.rate > 0:
        raise CliError(f"--rate must be > 0, got {args.rate}")
    if args.delay < 0 or args.wait_for_subscribers < 0:
        raise CliError("--delay and --wait-for-subscribers must be >= 0")
    try:
        result = play(args.bag, rate=args.rate, loop=args.loop, topic_names=args.topics,
                      delay=args.delay, wait_for_subscribers=args.wait_for_subscribers)
    except BagError as exc:
        raise CliError(str(exc)) from exc
    for topic, count in result.published.items():
        print(f"{topic}: {count} messages")
    print(f"published {result.total} messages ({result.loops} pass(es))"
          + (", interrupted" if result.interrupted else ""))
    return 0
