#!/usr/bin/env python3
"""`model: outer`: cost per end-effector polytope, and tightness against the `any` ground truth.

    PYTHONPATH=.:test python benchmarks/bench_outer.py [--truths DIR ...] [--configs 20]
        [--horizons 0.05,0.15,0.25,0.5,1.0]

Three tables, one run:

1. Cost, per horizon over random Panda states (positions in the middle 70 % of the ranges,
   velocities up to half the limits): median CPU time of the outer polytope and, as the
   reference measured in the same run on the same states, of the linear one; `coverage` and
   `vol/CH(samples)` against the positions of sampled `any` trajectories (velocity-tracking and
   bang-bang laws within the torque box that keep the limits, test/support/any_trajectories.py):
   the coverage must be 1.0, the ratio is an upper estimate of Vol(outer) / Vol(CH(truth)).
2. Against the `any` ground truths of ``--truths`` directories (evaluation/truth.py, cached:
   ``states.json`` with {"i": {"q": [...], "dq": [...]}} and ``truth-any-c<i>-h<t_h>.npz`` from
   ``GroundTruth.save``, the layout of engineer truth's cache): per horizon, the metrics of
   evaluation/metrics.py (coverage with 1 mm slack, must be 1.0; hausdorff_out_mm, must be <= 1;
   median volume_ratio, target <= 2 up to 0.25 s and <= 3 at 1 s) and how much the box image
   itself (the hull of forward kinematics of the joint box's corners and random points: what
   any bound from the joint box cannot beat) is larger than the truth.
3. What a per-joint acceleration bound could give at best: the exact largest |q̈_i| over the
   torque box at the start state (a lower bound of any valid bound over a box) and the width
   of the joint intervals it would leave, relative to the velocity-only intervals.
"""
from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np
import pinocchio as pin
from scipy.spatial import ConvexHull

from reachable_space_ros.core import ReachableSpaceComputer, ReachableSpaceOptions, RobotModel
from reachable_space_ros.core.outer import joint_intervals
from reachable_space_ros.core.simulation import TorqueSimulator
from reachable_space_ros.evaluation.metrics import truth_metrics
from reachable_space_ros.evaluation.truth import GroundTruth
from support.any_trajectories import bang_bang_targets, tracking_positions


def cost_table(robot, states, horizons, rng) -> None:
    lim = robot.limits
    print("| t_h [s] | outer ms p50 (CPU) | linear ms p50 (same run) | ratio | "
          "coverage (samples) | vol/CH(samples) p50 | max | n |")
    print("| --- | --- | --- | --- | --- | --- | --- | --- |")
    for th in horizons:
        outer = ReachableSpaceComputer(robot, ReachableSpaceOptions(model="outer", horizon=th))
        linear = ReachableSpaceComputer(robot, ReachableSpaceOptions(horizon=th))
        outer.compute(*states[0])
        linear.compute(*states[0])
        t_o, t_l, cov, ratio = [], [], [], []
        for q, dq in states:
            t0 = time.process_time()
            p = outer.compute(q, dq)
            t_o.append(time.process_time() - t0)
            t0 = time.process_time()
            linear.compute(q, dq)
            t_l.append(time.process_time() - t0)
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


def _truths(dirs: list[str]) -> list[tuple[str, np.ndarray, np.ndarray, GroundTruth]]:
    found = []
    for d in dirs:
        root = Path(d)
        if not (root / "states.json").exists():
            print(f"(no states.json in {root}: skipped)")
            continue
        states = json.loads((root / "states.json").read_text())
        for f in sorted(root.glob("truth-any-c*-h*.npz")):
            i = f.stem.split("-c")[1].split("-h")[0]
            t = GroundTruth.load(f)
            if t.ok and i in states:
                found.append((f"{root.name}/c{i}", np.array(states[i]["q"], float),
                              np.array(states[i]["dq"], float), t))
    return found


def truth_table(robot, dirs, rng) -> None:
    truths = _truths(dirs)
    if not truths:
        print("no `any` truths found")
        return
    sim = TorqueSimulator(robot, dt=0.005)
    print("| truths | t_h [s] | coverage min | hausdorff_out_mm max | volume_ratio p50 | min | "
          "max | box image / truth p50 | truth directions | n |")
    print("| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |")
    groups = sorted({(name.split("/")[0], t.horizon) for name, *_x, t in truths})
    for source, th in groups:
        outer = ReachableSpaceComputer(robot, ReachableSpaceOptions(model="outer", horizon=th))
        cov, out, ratio, box, dirs_n = [], [], [], [], []
        for _name, q, dq, t in (x for x in truths
                                if x[3].horizon == th and x[0].split("/")[0] == source):
            p = outer.compute(q, dq)
            m = truth_metrics(p, t.points, t.hull)
            cov.append(m.coverage)
            out.append(m.hausdorff_out_mm)
            ratio.append(m.volume_ratio)
            lo, hi = joint_intervals(q, robot.limits, th)
            Q = np.vstack([np.where(rng.random((3000, robot.n)) < 0.5, lo, hi),
                           rng.uniform(lo, hi, (3000, robot.n))])
            box.append(ConvexHull(sim.positions(Q)).volume / t.volume)
            dirs_n.append(len(t.directions))
        print(f"| {source} | {th:g} | {min(cov):.4f} | {max(out):.2f} | {np.median(ratio):.2f} | "
              f"{min(ratio):.2f} | {max(ratio):.2f} | {np.median(box):.2f} | "
              f"{min(dirs_n)}-{max(dirs_n)} | {len(cov)} |", flush=True)


def _reach(s: float, v0: np.ndarray, a: np.ndarray, cap: np.ndarray) -> np.ndarray:
    """∫₀ˢ of the velocity v0 + a u capped at ``cap`` (same sign as a): the farthest move."""
    ts = np.where(a != 0, (cap - v0) / np.where(a != 0, a, 1.0), np.inf)
    s1 = np.clip(ts, 0.0, s)
    return v0 * s1 + 0.5 * a * s1 * s1 + cap * (s - s1)


def acceleration_table(robot, states, horizons) -> None:
    lim, model, data = robot.limits, robot.model, robot.model.createData()
    print("| t_h [s] | best per-joint acceleration bound: width / velocity-only width, "
          "min over states, per joint | median per joint | max |a_i| at state 0 [rad/s^2] |")
    print("| --- | --- | --- | --- |")
    for th in horizons:
        rows, amax0 = [], None
        for q, dq in states:
            M = pin.crba(model, data, q)
            M = np.triu(M) + np.triu(M, 1).T
            Mi = np.linalg.inv(M)
            h = pin.rnea(model, data, q, dq, np.zeros(robot.n))
            c = Mi @ (0.5 * (lim.tau_max + lim.tau_min) - h)
            e = np.abs(Mi) @ (0.5 * (lim.tau_max - lim.tau_min))
            hi = q + _reach(th, dq, c + e, lim.dq_max)
            lo = q - _reach(th, -dq, -(c - e), -lim.dq_min)
            l0, h0 = joint_intervals(q, lim, th)
            rows.append((np.minimum(hi, h0) - np.maximum(lo, l0)) / (h0 - l0))
            amax0 = np.abs(c) + e if amax0 is None else amax0
        r = np.array(rows)
        print(f"| {th:g} | {np.array2string(r.min(axis=0), precision=2)} | "
              f"{np.array2string(np.median(r, axis=0), precision=2)} | "
              f"{np.array2string(amax0, precision=0)} |", flush=True)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--configs", type=int, default=20)
    ap.add_argument("--horizons", default="0.05,0.15,0.25,0.5,1.0")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--truths", nargs="*", default=[],
                    help="directories of cached `any` truths (states.json, truth-any-c*-h*.npz)")
    args = ap.parse_args()
    robot = RobotModel.panda()
    lim = robot.limits
    rng = np.random.default_rng(args.seed)
    states = [(lim.q_min + (lim.q_max - lim.q_min) * rng.uniform(0.15, 0.85, robot.n),
               lim.dq_max * rng.uniform(-0.5, 0.5, robot.n)) for _ in range(args.configs)]
    horizons = [float(h) for h in args.horizons.split(",")]
    print(f"command: PYTHONPATH=.:test python benchmarks/bench_outer.py --configs {args.configs} "
          f"--horizons {args.horizons} --seed {args.seed}"
          + (f" --truths {' '.join(args.truths)}" if args.truths else ""))
    cost_table(robot, states, horizons, rng)
    print()
    truth_table(robot, args.truths, rng)
    print()
    acceleration_table(robot, states, horizons)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
