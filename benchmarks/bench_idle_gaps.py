#!/usr/bin/env python3
"""How much slower the same end-effector computation runs after the CPU idled.

    PYTHONPATH=. python benchmarks/bench_idle_gaps.py [--states 400] [--gap-ms 10]

The node at 100 Hz computes for ~0.5 ms and then waits ~9 ms for the next joint state; this
measures `ReachableSpaceEngine.compute` on the same trajectory three ways in one run: back to
back (the reference), after `gap` ms of busy waiting, and after `gap` ms asleep, and prints
p50/p99 and the ratios to the reference. The difference between the last two is the cost of a
CPU that went idle (power states, frequency, other work on the core), which CPU settings on a
robot PC remove; the first two differ by the caches the waiting loop itself evicts.
"""
from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))
sys.path.insert(0, str(REPO / "benchmarks"))

from bench_node_latency import state_at  # noqa: E402

from reachable_space_ros.app.config import NodeConfig  # noqa: E402
from reachable_space_ros.app.engine import ReachableSpaceEngine  # noqa: E402


def run(engine: ReachableSpaceEngine, states: int, gap_s: float, busy: bool) -> np.ndarray:
    times = []
    for i in range(states):
        if gap_s > 0 and busy:
            end = time.perf_counter() + gap_s
            while time.perf_counter() < end:
                pass
        elif gap_s > 0:
            time.sleep(gap_s)
        q, dq = (np.array(v) for v in state_at(i * 0.01))
        t = time.perf_counter()
        engine.compute(q, dq, i + 1)
        times.append((time.perf_counter() - t) * 1e3)
    return np.array(times[states // 10:])  # the first tenth warms up


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--states", type=int, default=400)
    parser.add_argument("--gap-ms", type=float, default=10.0)
    args = parser.parse_args()
    engine = ReachableSpaceEngine(NodeConfig.from_params({"rate": 0.0}))
    gap = args.gap_ms * 1e-3
    cases = [("back to back (reference)", 0.0, False),
             (f"after {args.gap_ms:g} ms busy", gap, True),
             (f"after {args.gap_ms:g} ms asleep", gap, False)]
    print(f"command: PYTHONPATH=. python benchmarks/bench_idle_gaps.py --states {args.states} "
          f"--gap-ms {args.gap_ms:g}")
    print("| case | compute p50 ms | compute p99 ms | p50 ratio | p99 ratio |")
    print("| --- | --- | --- | --- | --- |")
    ref = None
    for name, g, busy in cases:
        t = run(engine, args.states, g, busy)
        p50, p99 = float(np.percentile(t, 50)), float(np.percentile(t, 99))
        ref = ref or (p50, p99)
        print(f"| {name} | {p50:.3f} | {p99:.3f} | {p50 / ref[0]:.2f} | {p99 / ref[1]:.2f} |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
