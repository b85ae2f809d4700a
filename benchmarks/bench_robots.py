"""The robot matrix's README table: every arm of core.robot_catalog.ROBOT_MATRIX at its working
pose (mid-range, moved off a singular pose if need be), dq = 0, t_h = 0.15 s, delta = 1 mm.

    PYTHONPATH=. python benchmarks/bench_robots.py [--reps 40] [--markdown]

The arms are computed in turns (rep 1 of every arm, then rep 2, ...) so that a change of the
host's load falls on all of them alike; each median is also given as a ratio to the Panda's,
measured in the same run, and per joint (ms / n against the Panda's ms / 7) to show how the time
grows with the chain length. Times are this thread's CPU time (time.thread_time): on a shared
2-core host a wall-clock sample is often a 20-30 ms scheduler slice given to another process.
The LP count (support queries of ICHM) says how much of a difference is the polytope's shape
rather than the chain: the time per LP is the chain-length cost.
"""
from __future__ import annotations

import argparse
import statistics
import sys
import time

import numpy as np

from reachable_space_ros.core import ReachableSpaceComputer, ReachableSpaceOptions, RobotModel
from reachable_space_ros.core.robot_catalog import ROBOT_MATRIX


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--reps", type=int, default=40)
    parser.add_argument("--markdown", action="store_true", help="print the README table only")
    args = parser.parse_args(argv)
    options = ReachableSpaceOptions(horizon=0.15, tolerance=1e-3)
    arms = []
    for entry in ROBOT_MATRIX:
        robot = RobotModel.from_urdf(entry.urdf, tip_frame=entry.tip_frame)
        computer = ReachableSpaceComputer(robot, options)
        q = robot.working_configuration()
        first = computer.compute(q, np.zeros(robot.n))  # warm-up, and the volume
        arms.append((entry, robot, computer, q, first, []))
    for _ in range(args.reps):
        for _entry, robot, computer, q, _first, times in arms:
            t0 = time.thread_time()
            computer.compute(q, np.zeros(robot.n))
            times.append((time.thread_time() - t0) * 1e3)
    panda = next(a for a in arms if a[0].label == "Panda")
    panda_ms = statistics.median(panda[5])
    panda_lp = panda_ms / panda[4].lp_count
    rows = [
        "| robot | chain | joints | tip | volume [L] | median compute [ms] | x Panda | "
        "LPs | ms per LP, x Panda |",
        "| --- | --- | --- | --- | --- | --- | --- | --- | --- |",
    ]
    for entry, robot, _computer, _q, first, times in arms:
        ms = statistics.median(times)
        rows.append(f"| {entry.label} | {entry.chain} | {robot.n} | `{robot.tip_frame}` | "
                    f"{first.volume * 1e3:.3f} | {ms:.2f} | {ms / panda_ms:.2f} | "
                    f"{first.lp_count} | {ms / first.lp_count / panda_lp:.2f} |")
    print("\n".join(rows))
    if not args.markdown:
        sevens = [statistics.median(a[5]) / panda_ms for a in arms if a[1].n == 7]
        print(f"\n{args.reps} reps; Panda median {panda_ms:.3f} ms; 7-joint chains: worst "
              f"{max(sevens):.2f} x the Panda (target <= 1.5)", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
