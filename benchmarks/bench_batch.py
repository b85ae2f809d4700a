#!/usr/bin/env python3
"""Benchmark: many bags on a local Dask cluster, 2 worker processes against 1, in the same run.

    PYTHONPATH=. python benchmarks/bench_batch.py              # 8 bags, ~1-2 min on 2 cores
    PYTHONPATH=. python benchmarks/bench_batch.py --bags 4 --rate 10
    PYTHONPATH=. python benchmarks/bench_batch.py --dask-defaults   # also with Dask's monitoring

Workload: ``--bags`` bags (the four bundled clean bags, repeated under distinct names through
symbolic links), replayed by ``bag.batch.replay_batch`` at the tick rate ``--rate`` (every other
parameter the node's default: every output on) on a LocalCluster of 1 worker process, then of 2
(``--rounds`` times each, alternating, best kept: 2 by default, so a burst of load from other
processes during one run does not decide the ratio). Timed: the batch alone, on a cluster opened as
``reachable-space replay --out-dir`` opens it (``open_cluster(spec, bag.batch.PRELOAD)``: each
worker imports the package as it joins, before the command submits a bag), so the ratio is that
of the work spread over the workers; the cluster's start-up is printed beside it. Printed: wall
time of each, the speed-up 1 -> 2 workers (target >= 1.8x on a 2-core machine), states computed
(equal in both: no state lost), the CPU time of this process (the client and the local
scheduler) during the batch, the CPU time the tasks took on their workers (their sum over wall
time: cores kept busy; a 2-worker run whose tasks are not slower per bag but whose cores are
below 2 lost them to other processes, the load) and the load average.

``--dask-defaults``: the same rounds also on clusters with Dask's own monitoring settings (the
statistical profiler and the 20-500 ms monitors that ``app/cluster.py`` ``LOCAL_SETTINGS`` turns
down), alternating, so their cost on the tasks' CPU and on the speed-up is measured in one run.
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
CLEAN = ("panda_free", "panda_payload", "panda_planes", "panda_scene")


def _batch(workers: int, bags: list[Path], params: list[str], out: Path, dask_defaults: bool
           ) -> tuple[float, int, float, float, float]:
    from unittest import mock

    from reachable_space_ros.app import cluster
    from reachable_space_ros.bag.batch import PRELOAD, replay_batch

    if out.exists():
        shutil.rmtree(out)
    start = time.perf_counter()
    with mock.patch.dict(cluster.LOCAL_SETTINGS, clear=dask_defaults), \
            cluster.open_cluster(cluster.SchedulerSpec(workers=workers), PRELOAD) as session:
        t0, c0 = time.perf_counter(), time.process_time()
        result = replay_batch(bags, out, session, params)
        seconds, cpu = time.perf_counter() - t0, time.process_time() - c0
    if result.errors:
        raise SystemExit(f"bags failed: {result.errors}")
    tasks_cpu = sum(s.cpu_seconds for s in result.summaries.values())
    return seconds, result.states, t0 - start, cpu, tasks_cpu


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--bags", type=int, default=8)
    parser.add_argument("--rate", type=float, default=20.0, help="tick rate, Hz (20)")
    parser.add_argument("--rounds", type=int, default=2, help="rounds of 1 and 2 workers (2)")
    parser.add_argument("--dask-defaults", action="store_true",
                        help="also run with Dask's default monitoring (module docstring)")
    args = parser.parse_args(argv)
    with tempfile.TemporaryDirectory() as tmp:
        root = Path(tmp)
        bags = []
        for i in range(args.bags):
            name = CLEAN[i % len(CLEAN)]
            link = root / "in" / f"{name}_{i}"
            link.parent.mkdir(exist_ok=True)
            link.symlink_to(REPO / "bags" / name, target_is_directory=True)
            bags.append(link)
        params = root / "rate.yaml"
        params.write_text(f"/**:\n  ros__parameters:\n    rate: {args.rate}\n")
        modes = ("local", "dask") if args.dask_defaults else ("local",)
        times: dict[tuple[str, int], list[tuple[float, float, float, float]]] = {
            (m, w): [] for m in modes for w in (1, 2)}
        states: dict[tuple[str, int], int] = {}
        for _ in range(max(1, args.rounds)):
            for mode in modes:
                for workers in (1, 2):
                    seconds, states[mode, workers], startup, cpu, tasks = _batch(
                        workers, bags, [str(params)], root / "out", mode == "dask")
                    times[mode, workers].append((seconds, startup, cpu, tasks))
    load = os.getloadavg()
    counts = set(states.values())
    print(f"{args.bags} bags at {args.rate:g} Hz: {sorted(counts)} states in every run "
          f"(equal: {len(counts) == 1})")
    for mode in modes:
        if args.dask_defaults:
            print("LOCAL_SETTINGS (app/cluster.py):" if mode == "local" else
                  "Dask's default monitoring:")
        (one, *_), (two, *_) = min(times[mode, 1]), min(times[mode, 2])
        for n in (1, 2):
            wall, start, cpu, tasks = min(times[mode, n])
            print(f"{n} worker{'s' if n > 1 else ' '}: {wall:.2f} s wall (cluster start-up "
                  f"{start:.2f} s; this process {cpu:.2f} s CPU during the batch; the tasks "
                  f"{tasks:.2f} s CPU on the workers = {tasks / wall:.2f} cores busy)")
        print(f"speed-up:  {one / two:.2f}x (target >= 1.8x)")
    print(f"load average: {load[0]:.2f} {load[1]:.2f} {load[2]:.2f} on {os.cpu_count()} cores")
    return 0


if __name__ == "__main__":
    sys.exit(main())
