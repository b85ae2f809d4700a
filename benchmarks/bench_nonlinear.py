#!/usr/bin/env python3
"""Benchmark: cost / accuracy of ``model: nonlinear`` against its knobs, measured in one run.

    PYTHONPATH=. python benchmarks/bench_nonlinear.py [--configs 10] [--horizon 0.5]

Workload (fixed seed): random Panda states q ~ U(0.8 [q_min, q_max]), dq = 0, end-effector
frame, δ = 1 mm. For each knob setting (``NonlinearSettings``: directions m, SQP iterations,
model step dt_model) the median ms per polytope (cold: no warm start), and its accuracy against
a reference computed with much more effort in the same run (m = 80, 25 iterations, 300 extra
directions): the median volume ratio Vol(P) / Vol(P_ref) and the median over 100 Fibonacci
directions of the support deficit max(0, h_ref(d) - h_P(d)) in mm. A warm-started stream (the
node's case: 20 states 10 ms apart on a smooth trajectory) is timed
for the default setting. Accuracy against the method-independent ground truth:
``reachable-space evaluate --truth --models nonlinear`` (docs/EVALUATION.md).
"""
from __future__ import annotations

import argparse
import time

import numpy as np

from reachable_space_ros.core import ReachableSpaceOptions, RobotModel, StateEvaluator
from reachable_space_ros.core.nonlinear import (
    NonlinearModel,
    NonlinearSettings,
    fibonacci_directions,
)

GRID = [
    ("default", NonlinearSettings()),
    ("m=14", NonlinearSettings(directions=14)),
    ("extra=0", NonlinearSettings(extra_directions=0)),
    ("extra=300", NonlinearSettings(extra_directions=300)),
    ("m=26 extra=60 it=10", NonlinearSettings(directions=26, extra_directions=60, iterations=10)),
    ("iterations=3", NonlinearSettings(iterations=3)),
    ("iterations=20", NonlinearSettings(iterations=20)),
    ("model dt=5 ms", NonlinearSettings(model_dt=0.005)),
    ("model dt=10 ms", NonlinearSettings(model_dt=0.01)),
    ("model dt=50 ms", NonlinearSettings(model_dt=0.05)),
    ("constraint stride 1", NonlinearSettings(constraint_stride=1)),
]
REFERENCE = NonlinearSettings(directions=80, iterations=25, extra_directions=300)


def support(poly, D):
    return (poly.vertices @ D.T).max(axis=0)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--configs", type=int, default=10)
    ap.add_argument("--horizon", type=float, default=0.5)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--stream-only", action="store_true",
                    help="only the warm-started stream, compared with cold calls")
    ap.add_argument("--stream", type=int, default=20, help="states of the warm stream")
    args = ap.parse_args()
    robot = RobotModel.panda()
    ev = StateEvaluator(robot)
    rng = np.random.default_rng(args.seed)
    lim = robot.limits
    mid, half = 0.5 * (lim.q_min + lim.q_max), 0.5 * (lim.q_max - lim.q_min)
    states = [mid + 0.8 * half * rng.uniform(-1, 1, robot.n) for _ in range(args.configs)]
    opts = ReachableSpaceOptions(horizon=args.horizon, time_limit=None)
    D = fibonacci_directions(100)
    ref_model = NonlinearModel(robot, REFERENCE)
    models = {name: NonlinearModel(robot, s) for name, s in GRID}
    rows: dict[str, dict[str, list[float]]] = {name: {"ms": [], "vol": [], "def": []}
                                               for name in models}
    ref_ms = []
    for q in ([] if args.stream_only else states):
        dq = np.zeros(robot.n)
        tau_d = ev.evaluate(q, dq).tau_d
        ref = ref_model.compute(q, dq, tau_d, robot.tip_frame, opts)
        ref_ms.append(ref.compute_ms)
        if not ref.ok or ref.volume <= 0:
            continue
        h_ref = support(ref, D)
        for name, model in models.items():
            t0 = time.perf_counter()
            p = model.compute(q, dq, tau_d, robot.tip_frame, opts)
            rows[name]["ms"].append((time.perf_counter() - t0) * 1e3)
            if p.ok:
                rows[name]["vol"].append(p.volume / ref.volume)
                rows[name]["def"].append(1e3 * np.median(np.maximum(h_ref - support(p, D), 0)))
    if not args.stream_only:
        print(f"model nonlinear, Panda, t_h = {args.horizon} s, {args.configs} states, cold")
        print(f"reference (m=80, 25 iterations, 300 extra): median {np.median(ref_ms):.0f} ms")
        print(f"{'setting':22s} {'ms median':>10s} {'vol/ref':>8s} {'deficit mm':>11s}")
        for name, r in rows.items():
            print(f"{name:22s} {np.median(r['ms']):10.1f} {np.median(r['vol']):8.3f} "
                  f"{np.median(r['def']):11.1f}")
    # warm-started stream at 100 Hz (the node's use); every 5th state also computed cold (a
    # fresh model) for the accuracy of the warm calls: volume ratio and support deficit (mm)
    model = NonlinearModel(robot)
    q0 = states[0]
    ts, cold_ms, vol, deficit = [], [], [], []
    for k in range(args.stream):
        q = q0 + 0.2 * np.sin(np.arange(robot.n) + 2 * np.pi * 0.5 * k * 0.01)
        q = np.clip(q, lim.q_min, lim.q_max)
        dq = 0.2 * 2 * np.pi * 0.5 * np.cos(np.arange(robot.n) + 2 * np.pi * 0.5 * k * 0.01)
        tau_d = ev.evaluate(q, dq).tau_d
        t0 = time.process_time()
        p = model.compute(q, dq, tau_d, robot.tip_frame, opts, warm_start=True)
        ts.append((time.process_time() - t0) * 1e3)
        if k % 5 == 4 and p.ok:
            t0 = time.process_time()
            c = NonlinearModel(robot).compute(q, dq, tau_d, robot.tip_frame, opts)
            cold_ms.append((time.process_time() - t0) * 1e3)
            if c.ok and c.volume > 0:
                vol.append(p.volume / c.volume)
                deficit.append(1e3 * np.median(np.maximum(support(c, D) - support(p, D), 0)))
    print(f"warm-started stream (default), t_h = {args.horizon} s, {args.stream} states 10 ms "
          f"apart: median {np.median(ts[1:]):.1f} CPU ms per polytope (first, cold: "
          f"{ts[0]:.0f}; cold calls at every 5th state: median {np.median(cold_ms):.0f}); "
          f"warm vs cold at those states: volume ratio median {np.median(vol):.3f} "
          f"(min {np.min(vol):.3f}), support deficit median {np.median(deficit):.2f} mm")


if __name__ == "__main__":
    main()
