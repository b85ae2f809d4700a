"""`reachable-space replay`: bags in, the node's outputs (+ TF) and Parquet results out, offline.

    reachable-space replay IN OUT [--params YAML ...]
    reachable-space replay BAG [BAG ...] --out-dir DIR [--params YAML ...]
                           [--scheduler local | local:N | tcp://HOST:PORT | tls://HOST:PORT]

The first form replays one bag in this process. The second replays every bag as one task on a
Dask cluster (bag/batch.py, app/cluster.py): a local cluster of N worker processes on the
loopback interface (default one per core) or an existing cluster's scheduler.
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

from reachable_space_ros.cli.errors import CliError
from reachable_space_ros.ros.topics import ENVIRONMENT_PLANES_TOPIC, JOINT_STATES_TOPIC, absolute

HELP = (
    "Replay rosbag2 bags (MCAP or sqlite3) through the node's computation offline: an MCAP bag "
    "with the inputs, reachable_space/{polytope,polytopes,markers}, /tf and /tf_static, and "
    "the Parquet results (one row per computed state); many bags at once on a Dask cluster "
    "with --out-dir."
)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("bags", nargs="+", metavar="BAG",
                        help="IN OUT (one bag into a new output directory), or with --out-dir "
                             "any number of input bag directories")
    parser.add_argument("--out-dir", default=None, metavar="DIR",
                        help="replay every BAG into DIR/<bag name> (+ DIR/<bag name>.parquet, "
                             "DIR/states.parquet) as tasks on --scheduler")
    parser.add_argument("--scheduler", default="local",
                        help="with --out-dir: local (one worker process per core), local:N, or "
                             "tcp://HOST:PORT / tls://HOST:PORT of a running Dask scheduler "
                             "(default local)")
    parser.add_argument("--params", action="append", default=[], metavar="YAML",
                        help="ROS 2 params file of the node (repeatable; later files override), "
                             "e.g. config/panda.yaml")
    parser.add_argument("--joint-states-topic", default=absolute(JOINT_STATES_TOPIC))
    parser.add_argument("--planes-topic", default=absolute(ENVIRONMENT_PLANES_TOPIC))
    parser.add_argument("--reports", type=int, default=10,
                        help="print at most this many malformed-input reports (default 10)")
    parser.add_argument("--quiet", action="store_true", help="no progress bar")


def _print_reports(summary, limit: int, indent: str = "  ") -> None:
    for line in summary.reports[:limit]:
        print(f"{indent}{line}", file=sys.stderr)
    hidden = sum(summary.rejected.values()) - min(limit, len(summary.reports))
    if hidden > 0:
        print(f"{indent}... and {hidden} more reports", file=sys.stderr)


def _run_one(args: argparse.Namespace) -> int:
    from reachable_space_ros.bag.replay import replay, results_path
    from reachable_space_ros.core.errors import ReachableSpaceError

    if len(args.bags) != 2:
        raise CliError("replay takes IN OUT, or BAG [BAG ...] with --out-dir DIR")
    source, output = args.bags
    for existing in (Path(output), results_path(output)):
        if existing.exists():
            raise CliError(f"{existing} exists already; choose a new output directory")
    try:
        summary = replay(source, output, args.params, args.joint_states_topic,
                         args.planes_topic, progress=None if args.quiet else sys.stderr)
    except ReachableSpaceError as exc:
        raise CliError(str(exc)) from exc
    _print_reports(summary, args.reports)
    for line in summary.lines():
        print(line)
    print(f"wrote {output} and {results_path(output)}")
    return 0


def _run_batch(args: argparse.Namespace) -> int:
    from reachable_space_ros.app.cluster import ClusterError, open_cluster, parse_scheduler
    from reachable_space_ros.app.progress import ProgressBar
    from reachable_space_ros.bag.batch import PRELOAD, plan, replay_batch
    from reachable_space_ros.core.errors import ReachableSpaceError

    if (args.joint_states_topic, args.planes_topic) != (
            absolute(JOINT_STATES_TOPIC), absolute(ENVIRONMENT_PLANES_TOPIC)):
        raise CliError("--joint-states-topic/--planes-topic apply to the IN OUT form only")
    try:
        spec = parse_scheduler(args.scheduler)
        plan(args.bags, args.out_dir, args.params)  # names and outputs checked before a cluster
    except ReachableSpaceError as exc:
        raise CliError(str(exc)) from exc
    print(f"replaying {len(args.bags)} bag(s) on {spec.describe()}", file=sys.stderr)
    bar = None if args.quiet else ProgressBar(len(args.bags), "bags", label="replay")
    try:
        with open_cluster(spec, PRELOAD) as session:
            result = replay_batch(args.bags, args.out_dir, session, args.params,
                                  on_done=(lambda i, outcome: bar.update()) if bar else None)
    except ClusterError as exc:
        raise CliError(str(exc)) from exc
    except ReachableSpaceError as exc:
        raise CliError(str(exc)) from exc
    finally:
        if bar:
            bar.close()
    for i, bag in enumerate(args.bags):
        if i in result.errors:
            print(f"{bag}: SKIPPED: {result.errors[i]}")
            continue
        summary = result.summaries[i]
        _print_reports(summary, args.reports, indent=f"  {Path(bag).name}: ")
        statuses = ", ".join(f"{k} {v}" for k, v in sorted(summary.statuses.items())) or "none"
        rejected = sum(summary.rejected.values())
        print(f"{bag}: {summary.polytopes} polytopes ({statuses}), {rejected} inputs rejected, "
              f"{summary.seconds:.1f} s")
    print(f"{result.states} states from {len(result.summaries)} of {len(args.bags)} bag(s); "
          f"wrote {args.out_dir} ({result.states_file})")
    return 1 if result.errors else 0


def run(args: argparse.Namespace) -> int:
    for path in args.params:
        if not Path(path).is_file():
            raise CliError(f"params file not found: {path}")
    if args.out_dir is None:
        return _run_one(args)
    return _run_batch(args)
