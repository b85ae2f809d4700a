#!/usr/bin/env python3
"""`model: outer`: cost per end-effector polytope and tightness against sampled `any` trajectories.

    PYTHONPATH=.:test python benchmarks/bench_outer.py [--configs 20] [--horizons
    0.05,0.15,0.25,0.5,1.0]

Per horizon over random Panda states (positions in the middle 70 % of the ranges, velocities up
to half the limits): the median compute time of the outer polytope and, as the reference
measured in the same run on the same states, of the linear one; `coverage` = share of the
sampled positions inside the outer polytope (1 mm slack; it must be 1.0); `vol/CH(samples)` =
Vol(outer) / Vol(CH(sampled positions)), the positions of velocity-tracking and bang-bang laws
within the torque box that keep the limits (test/support/any_trajectories.py). The reachable set
contains the samples, so this is an upper estimate of Vol(outer) / Vol(CH(truth)) (the `any`
truth of `evaluate --truth` is the reference for the issue's target).
"""
from __future__ import annotations

import argparse
import time

import numpy as np
from scipy.spatial import ConvexHull

from reachable_space_ros.core import ReachableSpaceComputer, ReachableSpaceOptions, RobotModel
from support.any_trajectories import bang_bang_targets, tracking_positions


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--configs", type=int, default=20)
    ap.add_argument("--horizons", default="0.05,0.15,0.25,0.5,1.0")
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args()
    robot = RobotModel.panda()
    lim = robot.limits
    rng = np.random.default_rng(args.seed)
    states = [(lim.q_min + (lim.q_max - lim.q_min) * rng.uniform(0.15, 0.85, robot.n),
               lim.dq_max * rng.uniform(-0.5, 0.5, robot.n)) for _ in range(args.configs)]
    print(f"command: PYTHONPATH=.:test python benchmarks/bench_outer.py --configs {args.configs} "
          f"--horizons {args.horizons} --seed {args.seed}")
    print("| t_h [s] | outer ms p50 | linear ms p50 (same run) | ratio | coverage | "
          "vol/CH(samples) p50 | max | n |")
    print("| --- | --- | --- | --- | --- | --- | --- | --- |")
    for th in (float(h) for h in args.horizons.split(",")):
        outer = ReachableSpaceComputer(robot, ReachableSpaceOptions(model="outer", horizon=th))
        linear = ReachableSpaceComputer(robot, ReachableSpaceOptions(horizon=th))
        outer.compute(*states[0])
        linear.compute(*states[0])
        t_o, t_l, cov, ratio = [], [], [], []
        for q, dq in states:
            t0 = time.perf_counter()
            p = outer.compute(q, dq)
            t_o.append(time.perf_counter() - t0)
            t0 = time.perf_counter()
            linear.compute(q, dq)
            t_l.append(time.perf_counter() - t0)
            steps = int(round(th / 0.005))
            targets = lim.dq_max * rng.uniform(-0.97, 0.97, (16, robot.n))
            bang = bang_bang_targets(robot, q, rng.normal(size=(24, 3)))
            X = np.vstack([tracking_positions(robot, q, dq, targets, th),
                           tracking_positions(robot, q, dq, bang, th),
                           tracking_positions(robot, q, dq, bang, th,
                                              switch=rng.integers(1, steps + 1, 24))])
            cov.append(float(((X @ p.normals.T - p.offsets) <= 1e-3).all(axis=1).mean()))
            ratio.append(p.volume / ConvexHull(X).volume)
        print(f"| {th:g} | {np.median(t_o) * 1e3:.2f} | {np.median(t_l) * 1e3:.2f} | "
              f"{np.median(t_o) / np.median(t_l):.1f} | {min(cov):.4f} | "
              f"{np.median(ratio):.2f} | {max(ratio):.2f} | {len(states)} |", flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
