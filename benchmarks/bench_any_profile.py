#!/usr/bin/env python3
"""The `any` truth's profile stage, direction by direction, against cached truths.

    PYTHONPATH=. python benchmarks/bench_any_profile.py --truths CACHE [--configs 1]
        [--horizons 0.25] [--every 25] [--maxiter 20 100] [--rows segment whole]
        [--segments 4] [--cached-version 2]

For each configuration i (``sample_state(panda, 0, i)``, the states of ``evaluate --truth
--seed 0``) and horizon, it loads the cached `any` truth of ``evaluate --truth --truth-cache
CACHE`` (the default TruthSettings; ``--cached-version`` its TRUTH_VERSION["any"], 2 for
session 8's cache) and, in every ``--every``-th of its directions, runs one segment-by-segment
SLSQP solve (``_Problem._solve``, untied) from that truth's own profile, with each
``--maxiter`` (the solves' iteration limit) and each ``--rows`` (``segment``: each segment's
own smallest margins, ``_Problem._row_steps``; ``whole``: the smallest over the whole
trajectory, TRUTH_VERSION["any"] 2's rows). ``--segments 8`` splits each cached segment in two.
Prints per setting the support gain over the cached truth in mm (median, min, max, the
directions gaining > 1 mm, and each) and the CPU time.
"""
from __future__ import annotations

import argparse
import time

import numpy as np

from reachable_space_ros.core.robot_model import RobotModel
from reachable_space_ros.evaluation import truth as truth_module
from reachable_space_ros.evaluation import truth_run
from reachable_space_ros.evaluation.evaluate import sample_state
from reachable_space_ros.evaluation.truth import GroundTruth, TruthSettings, TruthSolver, _Problem
from reachable_space_ros.evaluation.truth_run import truth_cache_path, truth_seed


def cached_truth(cache, robot, i: int, horizon: float, version: int):
    q, dq = sample_state(robot, 0, i)
    saved = truth_run.TRUTH_VERSION["any"]
    truth_run.TRUTH_VERSION["any"] = version
    try:
        path = truth_cache_path(cache, q, dq, horizon, "any", truth_seed(0, i, horizon),
                                TruthSettings())
    finally:
        truth_run.TRUTH_VERSION["any"] = saved
    return q, dq, GroundTruth.load(path)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--truths", required=True)
    ap.add_argument("--configs", type=int, nargs="+", default=[1])
    ap.add_argument("--horizons", type=float, nargs="+", default=[0.25])
    ap.add_argument("--every", type=int, default=25)
    ap.add_argument("--maxiter", type=int, nargs="+", default=[20, 100])
    ap.add_argument("--rows", nargs="+", default=["whole", "segment"],
                    choices=["whole", "segment"])
    ap.add_argument("--segments", type=int, default=4)
    ap.add_argument("--cached-version", type=int, default=2)
    args = ap.parse_args()
    robot = RobotModel.panda()
    for i in args.configs:
        for h in args.horizons:
            q, dq, old = cached_truth(args.truths, robot, i, h, args.cached_version)
            idx = range(0, old.directions.shape[0], args.every)
            for rows in args.rows:
                for maxiter in args.maxiter:
                    solver = TruthSolver(robot, TruthSettings(maxiter=maxiter,
                                                              segments=args.segments))
                    prob = _Problem(solver, q, dq, h, "any")
                    if rows == "whole":    # version 2's rows: over the whole trajectory
                        prob._row_steps = lambda m, p=prob: p._smallest(  # type: ignore
                            m, np.arange(m.shape[1]))
                        prob.n_rows = 4 * prob.n * prob.rows
                    # the iteration limit as given (PROFILE_MAXITER is a floor otherwise)
                    floor, truth_module.PROFILE_MAXITER = truth_module.PROFILE_MAXITER, 0
                    c0 = time.process_time()
                    try:
                        gains = []
                        for j in idx:
                            split = args.segments // old.profiles.shape[1]
                            prof = np.repeat(old.profiles[j], split, axis=0)
                            v, _, _ = prob._solve(old.directions[j], prob.u_of(prof), False,
                                                  prob._direct)
                            gains.append((v - old.support_values[j]) * 1e3)
                    finally:
                        truth_module.PROFILE_MAXITER = floor
                    cpu = time.process_time() - c0
                    g = np.array(gains)
                    print(f"config {i} t_h {h} rows {rows:7s} maxiter {maxiter:3d} K "
                          f"{args.segments}: gain mm median {np.median(g):+.2f} min "
                          f"{g.min():+.2f} max {g.max():+.1f}, > 1 mm in {int((g > 1).sum())}/"
                          f"{g.size}; CPU {cpu:.1f} s; {np.round(g, 1).tolist()}", flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
