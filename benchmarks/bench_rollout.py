#!/usr/bin/env python3
"""Benchmark: cost of one rollout of core/rollout.py (Panda, dt = 5 ms), per semantics.

    PYTHONPATH=. python benchmarks/bench_rollout.py [--horizon 0.5] [--repeats 20]

Prints the median ms per trajectory for: a single constant torque without / with
sensitivities, batches of 10 and 100 constant torques without sensitivities (per row), and a
K = 5 profile of the `any` semantics with sensitivities. Random states q ~ U(q_min, q_max),
torques = gravity +- N(0, 5) N m (fixed seed).
"""
from __future__ import annotations

import argparse
import time

import numpy as np
import pinocchio as pin

from reachable_space_ros.core import RobotModel
from reachable_space_ros.core.rollout import Rollout


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--horizon", type=float, default=0.5)
    ap.add_argument("--repeats", type=int, default=20)
    args = ap.parse_args()
    robot = RobotModel.panda()
    ro = Rollout(robot)
    rng = np.random.default_rng(0)
    lim = robot.limits
    data = robot.model.createData()
    cases = {"1 torque": (1, 1, False), "1 torque + sensitivities": (1, 1, True),
             "batch of 10 (per row)": (10, 1, False), "batch of 100 (per row)": (100, 1, False),
             "any K=5 + sensitivities": (1, 5, True)}
    times: dict[str, list[float]] = {k: [] for k in cases}
    for _ in range(args.repeats):
        q = rng.uniform(lim.q_min, lim.q_max)
        g = np.array(pin.computeGeneralizedGravity(robot.model, data, q))
        for name, (rows, segments, sens) in cases.items():
            tau = g + rng.normal(0, 5, (rows, segments, 7))
            t0 = time.perf_counter()
            ro.simulate(q, np.zeros(7), tau, args.horizon, "any" if segments > 1 else "admissible",
                        sensitivities=sens)
            times[name].append((time.perf_counter() - t0) * 1e3 / rows)
    steps = ro.steps(args.horizon)
    print(f"rollout cost, Panda, t_h = {args.horizon} s, dt = {ro.dt} s ({steps} steps), "
          f"{args.repeats} states")
    for name, ts in times.items():
        print(f"  {name:28s} median {np.median(ts):7.3f} ms per trajectory")


if __name__ == "__main__":
    main()
