#!/usr/bin/env python3
"""Benchmark: offline replay throughput, end to end, against its polytope-only share (same run).

    PYTHONPATH=. python benchmarks/bench_replay.py                  # bags/panda_free, ~1 min
    PYTHONPATH=. python benchmarks/bench_replay.py --rounds 3 --bag bags/panda_scene

Workload: ``bag.replay.replay`` of the bag with the node's defaults (rate 0: every valid joint
state computed; every output on: polytope, polytopes, markers, /tf, /tf_static,
/robot_description, the input topics copied), in this process, the output verified as the
replay always does. CPU time (``time.process_time``: one core) and wall time of each round;
the best round is reported.

Polytope only: the same joint states, decoded beforehand, through ``ReachableSpaceEngine.compute``
alone (a fresh engine, the same warm-start sequence), so ``share`` = polytope CPU / replay CPU is
what the replay would cost if everything around the polytope were free.

Printed: states computed, ms per state end to end (CPU and wall), ms per state of the polytope
alone, its share, x real time (bag duration / replay CPU time: the rate on one core), and the
load average. The issue's target: >= 20x real time on one core (<= 0.5 ms per state end to end
for a 100 Hz bag).
"""
from __future__ import annotations

import argparse
import os
import shutil
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]


def _replay_round(bag: Path, params: list[str], out_dir: Path) -> tuple[float, float, object]:
    from reachable_space_ros.bag.replay import replay

    out = out_dir / "out"
    if out.exists():
        shutil.rmtree(out)
    c0, w0 = time.process_time(), time.perf_counter()
    summary = replay(bag, out, params, progress=None)
    return time.process_time() - c0, time.perf_counter() - w0, summary


def _polytope_only(bag: Path, params: list[str]) -> tuple[float, int]:
    """CPU seconds of engine.compute alone over the states the replay computes (rate 0)."""
    from reachable_space_ros.app.engine import ReachableSpaceEngine
    from reachable_space_ros.bag.bagio import read_bag
    from reachable_space_ros.bag.replay import JOINT_STATES_TOPIC, load_config
    from reachable_space_ros.ros import inputs

    config = load_config(params)
    engine = ReachableSpaceEngine(config)
    states = []
    for msg in read_bag(bag, [JOINT_STATES_TOPIC]):
        got = inputs.read_joint_state(engine, msg.data)
        if got.problem is None:
            states.append((got.reading, got.stamp_ns))
    c0 = time.process_time()
    for reading, stamp_ns in states:
        engine.compute(reading.q, reading.dq, stamp_ns, notes=reading.note_text)
    return time.process_time() - c0, len(states)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--bag", default=str(REPO / "bags" / "panda_free"))
    parser.add_argument("--params", action="append", default=[],
                        help="params files (default: none, the node's defaults, rate 0)")
    parser.add_argument("--rounds", type=int, default=2, help="replay rounds (best kept; 2)")
    args = parser.parse_args(argv)
    from reachable_space_ros.bag.bagio import metadata

    bag = Path(args.bag)
    meta = metadata(bag)
    duration_s = int(meta["duration"]["nanoseconds"]) * 1e-9
    rounds = []
    with tempfile.TemporaryDirectory() as tmp:
        for _ in range(max(1, args.rounds)):
            rounds.append(_replay_round(bag, args.params, Path(tmp)))
            size = sum(f.stat().st_size for f in (Path(tmp) / "out").iterdir())
    cpu, wall, summary = min(rounds, key=lambda r: r[0])
    poly_cpu, poly_states = _polytope_only(bag, args.params)
    states = summary.polytopes
    load = os.getloadavg()
    ms = 1e3 * cpu / states
    poly_ms = 1e3 * poly_cpu / poly_states
    print(f"bag {bag.name}: {duration_s:.1f} s, {states} states computed, "
          f"{sum(summary.output_counts.values())} messages out, {size / 1e6:.1f} MB")
    print(f"replay end to end: {ms:.3f} ms/state CPU ({1e3 * wall / states:.3f} ms wall), "
          f"{cpu:.2f} s CPU / {wall:.2f} s wall (best of {len(rounds)})")
    print(f"polytope only:     {poly_ms:.3f} ms/state CPU (engine.compute alone)")
    print(f"polytope share:    {poly_ms / ms:.2f} of the replay's CPU time")
    print(f"x real time:       {duration_s / cpu:.1f}x on one core (CPU), "
          f"{duration_s / wall:.1f}x wall; target >= 20x")
    print(f"load average:      {load[0]:.2f} {load[1]:.2f} {load[2]:.2f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
