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

Reference (in the same run, after the batch; ``--reference`` names them, ``none`` for none): what
two processes at once achieve on this machine without Dask. Each workload is a fixed amount of
work in a fresh process (``--work NAME``), run alone, then two copies at once; printed: the
speed-up 2 x wall alone / wall of the pair (the most any 2-process batch of it can reach), CPU
seconds per copy alone and in the pair (more CPU for the same work: the copies slow each other
down), and the share of the machine's time the hypervisor stole during each (/proc/stat
``steal``). The workloads, from no memory traffic to streaming memory:

- ``python``: a pure-Python integer loop (interpreter only, no memory traffic);
- ``flops``: numpy arithmetic on a 32 KiB array (vector floating point, in L1);
- ``l2``: numpy arithmetic on 2 x 1 MiB arrays (in each core's L2);
- ``memory``: numpy arithmetic on 2 x 256 MiB arrays (streaming DRAM: memory bandwidth);
- ``small``: a loop of numpy on 7x7 matrices (the per-state work of the polytope: Python,
  numpy's call overhead and small arithmetic);
- ``replay``: ``bag.replay.replay`` of bags/panda_free at the batch's rate (the batch's task
  itself, without Dask: the batch's own ceiling).
"""
from __future__ import annotations

import argparse
import json
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
CLEAN = ("panda_free", "panda_payload", "panda_planes", "panda_scene")
REFERENCE = ("python", "flops", "l2", "memory", "small", "replay")


# ----------------------------------------------------------------------------- reference
def _work(name: str, rate: float) -> None:
    """One fixed amount of the reference workload ``name`` (module docstring), ~1-2 s alone on
    a quiet machine; prints its CPU and wall seconds as JSON."""
    import numpy as np

    def arrays(size_bytes: int) -> tuple[np.ndarray, np.ndarray]:
        n = size_bytes // 8
        return np.full(n, 1.0), np.full(n, 1e-9)

    t0, c0 = time.perf_counter(), time.process_time()
    if name == "python":
        total = 0
        for i in range(12_000_000):
            total += i * i
    elif name in ("flops", "l2", "memory"):
        size, passes = {"flops": (32 << 10, 200_000), "l2": (1 << 20, 8_000),
                        "memory": (256 << 20, 5)}[name]
        a, b = arrays(size)
        for _ in range(passes):
            np.multiply(a, 0.999999, out=a)
            np.add(a, b, out=a)
    elif name == "small":
        rng = np.random.default_rng(0)
        m = rng.normal(size=(7, 7))
        m = m @ m.T + 7 * np.eye(7)
        v = rng.normal(size=7)
        for _ in range(60_000):
            x = np.linalg.solve(m, v)
            v = np.minimum(np.maximum(m @ x - v, -1.0), 1.0) + np.abs(x).sum() * 1e-3
    elif name == "replay":
        from reachable_space_ros.bag.replay import replay
        with tempfile.TemporaryDirectory() as tmp:
            params = Path(tmp) / "rate.yaml"
            params.write_text(f"/**:\n  ros__parameters:\n    rate: {rate}\n")
            replay(REPO / "bags" / "panda_free", Path(tmp) / "out", [str(params)],
                   progress=None, results=False)
    else:
        raise SystemExit(f"unknown workload {name!r} (one of {', '.join(REFERENCE)})")
    import resource

    use = resource.getrusage(resource.RUSAGE_SELF)
    print(json.dumps({"cpu": time.process_time() - c0, "wall": time.perf_counter() - t0,
                      "minflt": use.ru_minflt, "nivcsw": use.ru_nivcsw}))


def _steal() -> tuple[int, int]:
    """(steal, total) jiffies of every CPU so far (/proc/stat; zeros where it is missing)."""
    try:
        fields = [int(v) for v in Path("/proc/stat").read_text().split("\n")[0].split()[1:]]
    except (OSError, ValueError):
        return 0, 0
    return (fields[7] if len(fields) > 7 else 0), sum(fields[:8])


def _copies(name: str, count: int, rate: float) -> tuple[float, list[dict], float]:
    """(wall of the whole, each copy's CPU seconds and counts, share stolen) of ``count``
    copies at once."""
    s0, j0 = _steal()
    t0 = time.perf_counter()
    procs = [subprocess.Popen([sys.executable, __file__, "--work", name, "--rate", str(rate)],
                              stdout=subprocess.PIPE, text=True, cwd=REPO)
             for _ in range(count)]
    outs = [json.loads(p.communicate()[0].strip().splitlines()[-1]) for p in procs]
    wall = time.perf_counter() - t0
    s1, j1 = _steal()
    return wall, outs, (s1 - s0) / max(1, j1 - j0)


def _reference(names: list[str], rate: float) -> None:
    print("reference, without Dask (2 copies at once against 1 alone; module docstring):")
    print(f"  {'workload':8s} {'speed-up':>8s}  {'CPU s alone':>11s}  {'CPU s each, pair':>16s}"
          f"  {'CPU x':>6s}  stolen alone / pair  page faults, preemptions alone / pair")
    for name in names:
        one, (alone,), st1 = _copies(name, 1, rate)
        pair, both, st2 = _copies(name, 2, rate)
        cpu1, cpus = alone["cpu"], [o["cpu"] for o in both]
        print(f"  {name:8s} {2 * one / pair:7.2f}x  {cpu1:11.2f}  "
              f"{' / '.join(f'{c:.2f}' for c in cpus):>16s}  "
              f"{sum(cpus) / len(cpus) / cpu1:5.2f}x  {100 * st1:5.1f} % / {100 * st2:4.1f} %  "
              f"{alone['minflt']}, {alone['nivcsw']} / "
              f"{' '.join(str(o['minflt']) for o in both)}, "
              f"{' '.join(str(o['nivcsw']) for o in both)}")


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
    parser.add_argument("--reference", default=",".join(REFERENCE),
                        help=f"reference workloads after the batch, comma-separated "
                             f"({','.join(REFERENCE)}; 'none': none)")
    parser.add_argument("--no-batch", action="store_true", help="only the reference")
    parser.add_argument("--work", help=argparse.SUPPRESS)  # one reference copy (internal)
    args = parser.parse_args(argv)
    if args.work:
        _work(args.work, args.rate)
        return 0
    names = [] if args.reference == "none" else [n for n in args.reference.split(",") if n]
    for name in names:
        if name not in REFERENCE:
            parser.error(f"unknown reference workload {name!r} (one of {', '.join(REFERENCE)})")
    if args.no_batch:
        _reference(names, args.rate)
        return 0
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
    if names:
        _reference(names, args.rate)
        load = os.getloadavg()
        print(f"load average: {load[0]:.2f} {load[1]:.2f} {load[2]:.2f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
