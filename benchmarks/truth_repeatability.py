#!/usr/bin/env python3
"""Target check: two independent ground truths agree on Vol(CH(truth)) within 2 %.

    PYTHONPATH=. python benchmarks/truth_repeatability.py [--horizon 0.15] [--semantics all]

Panda at q = [0, 0, 0, -pi/2, 0, 3pi/5, 0], at rest. Run A: seed 0, the Fibonacci directions as
they are, the linear model's LP optima among the starts. Run B: seed 1, the directions turned by
a random rotation, no LP starts (only random admissible profiles, the holding torque and the
neighbours' solutions). Prints per semantics both volumes, their relative difference, the
convergence statistics and the CPU time of each run.
"""
from __future__ import annotations

import argparse
import math
import time

import numpy as np

from reachable_space_ros.core.robot_model import RobotModel
from reachable_space_ros.evaluation.truth import (
    SEMANTICS,
    TruthSettings,
    TruthSolver,
    linear_start,
)

Q_STAR = np.array([0.0, 0.0, 0.0, -math.pi / 2, 0.0, 3 * math.pi / 5, 0.0])


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--horizon", type=float, default=0.15)
    ap.add_argument("--semantics", default="all", help=f"one of {SEMANTICS} or 'all'")
    ap.add_argument("--directions", type=int, default=200)
    ap.add_argument("--tolerance", type=float, default=0.02, help="relative target (0.02)")
    args = ap.parse_args()
    robot = RobotModel.panda()
    solver = TruthSolver(robot, TruthSettings(directions=args.directions))
    dq = np.zeros(robot.n)
    linear = linear_start(robot, Q_STAR, dq, args.horizon)
    names = SEMANTICS if args.semantics == "all" else (args.semantics,)
    failed = 0
    for sem in names:
        runs = []
        for seed, lin, rotate in ((0, linear, False), (1, None, True)):
            c0 = time.process_time()
            t = solver.solve(Q_STAR, dq, args.horizon, sem, linear=lin, seed=seed, rotate=rotate)
            runs.append((t, time.process_time() - c0))
        (a, ca), (b, cb) = runs
        if not (a.ok and b.ok):
            print(f"{sem}: truth not OK ({a.status}: {a.reason} / {b.status}: {b.reason})")
            failed += 1
            continue
        rel = abs(a.volume - b.volume) / max(a.volume, b.volume)
        met = rel <= args.tolerance
        failed += not met
        print(f"{sem:10s} t_h {args.horizon} s: Vol A {a.volume * 1e3:.4f} L, Vol B "
              f"{b.volume * 1e3:.4f} L, difference {100 * rel:.2f}% "
              f"({'met' if met else 'MISSED'}, target {100 * args.tolerance:.0f}%); "
              f"last-round gain max {a.last_round_gain_mm:.2f}/{b.last_round_gain_mm:.2f} mm, "
              f"restart spread median {a.restart_spread_mm:.3f}/{b.restart_spread_mm:.3f} mm "
              f"max {a.restart_spread_max_mm:.1f}/{b.restart_spread_max_mm:.1f} mm; "
              f"CPU {ca:.1f}/{cb:.1f} s, rollouts {a.rollouts}/{b.rollouts}")
    return 1 if failed else 0


if __name__ == "__main__":
    raise SystemExit(main())
