#!/usr/bin/env python3
"""Benchmark: cost of the rollouts of core/rollout.py (Panda, dt = 5 ms), compiled kernel
(core/_rollout.cpp) against the Python loop, in one run.

    PYTHONPATH=. python benchmarks/bench_rollout.py [--horizon 0.5] [--repeats 20]

For each case (a single constant torque without / with sensitivities, batches of 10 and 100
constant torques without and 50 with sensitivities, a K = 5 profile of the `any` semantics with
sensitivities) prints the median CPU ms per trajectory and us per step of both engines, and
their ratio (python / kernel). Random states q ~ U(q_min, q_max), torques = gravity +-
N(0, 5) N m (fixed seed). CPU time (time.process_time), so that a loaded machine inflates it
less than wall time; the engines alternate on the same inputs.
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
    engines = {e: Rollout(robot, engine=e) for e in ("kernel", "python")}
    rng = np.random.default_rng(0)
    lim = robot.limits
    data = robot.model.createData()
    cases = {"1 torque": (1, 1, False), "1 torque + sensitivities": (1, 1, True),
             "batch of 10 (per row)": (10, 1, False), "batch of 100 (per row)": (100, 1, False),
             "batch of 50 + sens. (per row)": (50, 1, True),
             "any K=5 + sensitivities": (1, 5, True)}
    times = {(c, e): [] for c in cases for e in engines}
    for r in range(args.repeats):
        q = rng.uniform(lim.q_min, lim.q_max)
        g = np.array(pin.computeGeneralizedGravity(robot.model, data, q))
        for name, (rows, segments, sens) in cases.items():
            if sens and rows > 1 and r >= max(2, args.repeats // 4):
                continue  # the slow Python batch with sensitivities: a few repeats suffice
            tau = g + rng.normal(0, 5, (rows, segments, 7))
            semantics = "any" if segments > 1 else "admissible"
            for eng, ro in engines.items():
                t0 = time.process_time()
                ro.simulate(q, np.zeros(7), tau, args.horizon, semantics, sensitivities=sens)
                times[(name, eng)].append((time.process_time() - t0) * 1e3 / rows)
    steps = engines["kernel"].steps(args.horizon)
    print(f"rollout cost, Panda, t_h = {args.horizon} s, dt = {engines['kernel'].dt} s "
          f"({steps} steps), {args.repeats} states, CPU time")
    print(f"  {'case':30s} {'kernel ms':>10s} {'python ms':>10s} {'kernel us/step':>15s} "
          f"{'python us/step':>15s} {'ratio':>7s}")
    for name in cases:
        k = float(np.median(times[(name, "kernel")]))
        p = float(np.median(times[(name, "python")]))
        print(f"  {name:30s} {k:10.3f} {p:10.3f} {k * 1e3 / steps:15.2f} "
              f"{p * 1e3 / steps:15.2f} {p / k:6.1f}x")


if __name__ == "__main__":
    main()
