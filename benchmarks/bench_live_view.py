"""The demo's own output rate and latency with and without the Foxglove live view, in one run.

    ROS_DOMAIN_ID=K PYTHONPATH=. python benchmarks/bench_live_view.py [--duration 10]
        [--pairs 4] [--profile FILE]

Runs `reachable-space demo --duration D` in pairs, without and with `--foxglove` (a real
WebSocket client, subprotocol foxglove.sdk.v1, subscribed to every channel the server
advertises, as the Foxglove app would be), the order alternating from pair to pair, and prints
for each run the demo's own numbers: the median output rate of its per-second live lines (the
first 2 s and the final line left out) and the latency p50 / p99 of its last line (joint state
-> polytope receipt, the last 500 states). With --foxglove it also gives the CPU time the view
process used (user + system, from /proc) per polytope the demo received, from its first live
line to its last (start-up left out), split by thread (main: the Python loop; dds; websocket:
the SDK's server; other): what the view takes from the 2 cores the node needs, nearly
independent of the machine's load.

The verdict is a paired test per metric (rate, p50, p99): the differences with - without of the
pairs, their median and its distribution-free sign-test interval (at least 85 % coverage; with
4 pairs [min, max] at 87.5 %), against a margin: the median absolute difference between two runs
without the view (the demo's own run-to-run noise; at least the live line's resolution). A
metric is UNCHANGED iff its whole interval lies within +-margin, HIGHER / LOWER iff beyond it,
else INCONCLUSIVE; the target is met iff all three are unchanged. With 4-6 pairs the interval is
[min, max], so one pair disturbed by the machine's load makes a metric inconclusive; 7 pairs
give [2nd, 6th] at 87.5 % (one outlier on each side tolerated). --profile runs the view's loop
under cProfile (its thread's CPU time) and prints the top functions of the last run.
"""
from __future__ import annotations

import argparse
import asyncio
import itertools
import json
import math
import os
import re
import statistics
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

import websockets

from reachable_space_ros.cli.view import PROFILE_ENV

LINE = re.compile(r"\]\s+([\d.]+) s \|\s*([\d.]+) ticks/s \| latency p50\s+([\d.na]+) ms "
                  r"p99\s+([\d.na]+) ms")
URL = re.compile(r"ws://[\d.]+:(\d+)")
POLYTOPES = re.compile(r"\| polytopes (\d+)")
TICK_S = 1.0 / os.sysconf("SC_CLK_TCK")


def _cpu_s(pid: int) -> float | None:
    """User + system CPU seconds of process ``pid`` so far (None once it is gone)."""
    try:
        fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    except OSError:
        return None
    return (int(fields[11]) + int(fields[12])) * TICK_S


def _thread_group(pid: int, tid: int, name: str) -> str:
    """Which part of the view a thread is: the Python main thread (rclpy's executor, the
    parsing, the SDK's log calls), DDS (Cyclone's dds.* threads), the WebSocket server
    (the SDK's tokio threads), or other."""
    if tid == pid:
        return "main"
    if name.startswith("dds."):
        return "dds"
    if name.startswith("tokio"):
        return "websocket"
    return "other"


def _threads_cpu_s(pid: int) -> dict[str, float]:
    """CPU seconds of process ``pid`` so far, per thread group (``_thread_group``)."""
    out: dict[str, float] = {}
    for task in Path(f"/proc/{pid}/task").glob("*"):
        try:
            name, fields = task.joinpath("stat").read_text().rsplit(")", 1)
        except OSError:
            continue
        group = _thread_group(pid, int(task.name), name.split("(", 1)[1])
        fields_ = fields.split()
        out[group] = out.get(group, 0.0) + (int(fields_[11]) + int(fields_[12])) * TICK_S
    return out


def _view_pids(demo_pid: int) -> list[int]:
    """The demo's `reachable-space view` child processes."""
    pids = []
    for task in Path(f"/proc/{demo_pid}/task").glob("*/children"):
        for child in task.read_text().split():
            try:
                cmd = Path(f"/proc/{child}/cmdline").read_bytes().split(b"\0")
            except OSError:
                continue
            if b"view" in cmd:
                pids.append(int(child))
    return pids


def _watch_cpu(demo_pid: int, stop: threading.Event, out: dict) -> None:
    """The view's CPU seconds, sampled every 0.2 s until ``stop`` (the last sample kept)."""
    while not stop.wait(0.2):
        try:
            pids = _view_pids(demo_pid)
        except OSError:
            return
        for pid in pids:
            if (cpu := _cpu_s(pid)) is not None:
                threads = _threads_cpu_s(pid)  # exited threads drop out: the rest is "other"
                threads["other"] = threads.get("other", 0.0) + cpu - sum(threads.values())
                out["view_cpu_s"], out["threads"] = cpu, threads


async def _client(port: int, stop: threading.Event, counts: dict) -> None:
    async with websockets.connect(f"ws://127.0.0.1:{port}", subprotocols=["foxglove.sdk.v1"],
                                  max_size=None) as ws:
        subscribed: set[int] = set()
        while not stop.is_set():
            try:
                msg = await asyncio.wait_for(ws.recv(), 0.5)
            except TimeoutError:
                continue
            except websockets.ConnectionClosed:
                return
            if isinstance(msg, str):
                data = json.loads(msg)
                if data.get("op") == "advertise":
                    new = [c["id"] for c in data["channels"] if c["id"] not in subscribed]
                    subscribed.update(new)
                    await ws.send(json.dumps({"op": "subscribe", "subscriptions": [
                        {"id": cid, "channelId": cid} for cid in new]}))
            else:
                counts["messages"] = counts.get("messages", 0) + 1
                counts["bytes"] = counts.get("bytes", 0) + len(msg)


def run_demo(duration: float, foxglove: bool, workdir: Path, env: dict | None = None) -> dict:
    out = workdir / f"demo-{time.monotonic_ns()}"
    cmd = [sys.executable, "-m", "reachable_space_ros.cli.main", "demo", "--duration",
           str(duration), "-o", str(out)]
    if foxglove:
        cmd += ["--foxglove", "--port", "0"]
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True,
                            env=env)
    lines: list[str] = []
    stop, counts, thread = threading.Event(), {}, None
    cpu: dict = {}
    watcher = threading.Thread(target=_watch_cpu, args=(proc.pid, stop, cpu), daemon=True)
    watcher.start()
    assert proc.stdout is not None
    marks: list[tuple[int, float, dict]] = []  # (polytopes so far, view CPU s, per thread group)
    for line in proc.stdout:
        lines.append(line)
        if (m := POLYTOPES.search(line)) and "view_cpu_s" in cpu:
            marks.append((int(m.group(1)), cpu["view_cpu_s"], cpu["threads"]))
        m = URL.search(line)
        if m and thread is None:
            port = int(m.group(1))
            thread = threading.Thread(
                target=lambda port=port: asyncio.run(_client(port, stop, counts)), daemon=True)
            thread.start()
    proc.wait()
    stop.set()
    watcher.join(timeout=5)
    if thread is not None:
        thread.join(timeout=10)
    rows = [m.groups() for line in lines if (m := LINE.search(line))]
    if proc.returncode != 0 or len(rows) < 4:
        raise SystemExit(f"demo failed (exit {proc.returncode}):\n{''.join(lines[-20:])}")
    rates = [float(r[1]) for r in rows[:-1] if float(r[0]) >= 2.0]
    out = {"rate": statistics.median(rates), "p50": float(rows[-1][2]),
           "p99": float(rows[-1][3]), "client_messages": counts.get("messages", 0)}
    if len(marks) >= 2 and marks[-1][0] > marks[0][0]:
        out["view_cpu_s"] = marks[-1][1] - marks[0][1]
        n = marks[-1][0] - marks[0][0]
        out["view_ms"] = 1e3 * out["view_cpu_s"] / n
        first, last = marks[0][2], marks[-1][2]
        out["view_split_ms"] = {g: 1e3 * (last.get(g, 0.0) - first.get(g, 0.0)) / n
                                for g in sorted(set(first) | set(last))}
    return out


METRICS = ("rate", "p50", "p99")
RESOLUTION = {"rate": 1.0, "p50": 0.01, "p99": 0.01}  # of the demo's live line (ticks/s, ms)
CONFIDENCE = 0.85  # least coverage of the sign-test interval (4 pairs: [min, max], 87.5 %)


def sign_interval(values: list[float], confidence: float = CONFIDENCE
                  ) -> tuple[float, float, float]:
    """The distribution-free (sign-test) confidence interval of the median of ``values``:
    (low, high, coverage), the narrowest order-statistic interval [x_(k), x_(n+1-k)] whose
    coverage 1 - 2 P(Bin(n, 1/2) <= k - 1) is at least ``confidence`` ([min, max] if none)."""
    x, n = sorted(values), len(values)
    best = (x[0], x[-1], 1.0 - 2.0 * 0.5 ** n)
    for k in range(2, n // 2 + 1):
        coverage = 1.0 - 2.0 * sum(math.comb(n, i) for i in range(k)) / 2.0 ** n
        if coverage < confidence:
            break
        best = (x[k - 1], x[n - k], coverage)
    return best


def noise(values: list[float], floor: float) -> float:
    """The runs' own spread: the median absolute difference between two runs of one mode
    (what a paired difference is without any effect), at least ``floor``."""
    diffs = [abs(a - b) for a, b in itertools.combinations(values, 2)]
    return max(statistics.median(diffs) if diffs else 0.0, floor)


def verdict(without: list[float], with_: list[float], floor: float) -> dict:
    """The paired test of one metric: the median difference with - without over the pairs,
    its sign-test interval, and the margin (``noise`` of the runs without). "unchanged" iff the
    whole interval (of at least CONFIDENCE coverage: 4 pairs or more) lies within +-margin;
    "higher"/"lower" iff it lies beyond it on one side; else "inconclusive" (more pairs narrow
    the interval)."""
    d = [w - o for o, w in zip(without, with_, strict=True)]
    low, high, coverage = sign_interval(d)
    margin = noise(without, floor)
    if coverage < CONFIDENCE:  # too few pairs for an interval of that coverage
        result = "inconclusive"
    elif -margin <= low and high <= margin:
        result = "unchanged"
    elif low > margin:
        result = "higher"
    elif high < -margin:
        result = "lower"
    else:
        result = "inconclusive"
    return {"median": statistics.median(d), "low": low, "high": high, "coverage": coverage,
            "margin": margin, "positive": sum(v > 0 for v in d), "n": len(d),
            "verdict": result}


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--duration", type=float, default=10.0,
                        help="seconds of input per demo run (default 10)")
    parser.add_argument("--pairs", type=int, default=4,
                        help="with/without pairs, their order alternating (default 4: the "
                             "sign-test interval is then [min, max] at 87.5 %%)")
    parser.add_argument("--profile", type=Path, default=None,
                        help="run the view under cProfile (RSR_VIEW_PROFILE) and save the "
                             "last run's stats here; prints the top functions by own time")
    args = parser.parse_args()
    if args.pairs < 2:
        parser.error("--pairs must be >= 2 (the verdict is paired; it needs 4 for a verdict "
                     "other than inconclusive)")
    os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    results: dict[bool, list[dict]] = {False: [], True: []}
    with tempfile.TemporaryDirectory() as tmp:
        for i in range(args.pairs):
            # alternating order (without first in odd pairs): a drift in the machine's load
            # does not favour one mode
            for foxglove in ((False, True) if i % 2 == 0 else (True, False)):
                env = os.environ.copy()
                if foxglove and args.profile is not None:
                    env[PROFILE_ENV] = str(args.profile.resolve())
                r = run_demo(args.duration, foxglove, Path(tmp), env)
                results[foxglove].append(r)
                view = ""
                if "view_ms" in r:
                    split = ", ".join(f"{g} {v:.2f}" for g, v in r["view_split_ms"].items())
                    view = (f" | view CPU {r['view_cpu_s']:.1f} s, "
                            f"{r['view_ms']:.2f} ms per polytope ({split})")
                print(f"run {i + 1} {'with   ' if foxglove else 'without'} --foxglove: "
                      f"{r['rate']:6.1f} ticks/s | latency p50 {r['p50']:5.2f} ms "
                      f"p99 {r['p99']:6.2f} ms | client received {r['client_messages']} messages"
                      f"{view}", flush=True)
    med = {k: {m: statistics.median(r[m] for r in v) for m in METRICS}
           for k, v in results.items()}
    for key, label in ((False, "without"), (True, "with")):
        m = med[key]
        print(f"median {label:7s}: {m['rate']:6.1f} ticks/s | latency p50 {m['p50']:5.2f} ms "
              f"p99 {m['p99']:6.2f} ms")
    view_ms = [r["view_ms"] for r in results[True] if "view_ms" in r]
    if view_ms:
        splits = [r["view_split_ms"] for r in results[True] if "view_split_ms" in r]
        split = ", ".join(f"{g} {statistics.median(sp.get(g, 0.0) for sp in splits):.2f}"
                          for g in sorted({g for sp in splits for g in sp}))
        print(f"view CPU per polytope (median): {statistics.median(view_ms):.2f} ms "
              f"(the demo's view process, user + system; by thread: {split})")
    spread = {m: max(r[m] for r in results[False]) / min(r[m] for r in results[False])
              for m in ("p50", "p99")}
    print(f"spread of the runs without (max/min): p50 {spread['p50']:.2f} | "
          f"p99 {spread['p99']:.2f}")
    print(f"ratio with/without: rate {med[True]['rate'] / med[False]['rate']:.3f} | "
          f"p50 {med[True]['p50'] / med[False]['p50']:.2f} | "
          f"p99 {med[True]['p99'] / med[False]['p99']:.2f}")
    print("paired test (difference with - without per pair; unchanged iff its sign-test "
          "interval lies within +-margin, the median difference between two runs without):")
    unit = {"rate": "ticks/s", "p50": "ms", "p99": "ms"}
    verdicts = {}
    for m in METRICS:
        v = verdict([r[m] for r in results[False]], [r[m] for r in results[True]],
                    RESOLUTION[m])
        verdicts[m] = v["verdict"]
        print(f"  {m:4s}: median {v['median']:+.2f} {unit[m]}, "
              f"{100 * v['coverage']:.1f} % interval [{v['low']:+.2f}, {v['high']:+.2f}], "
              f"margin +-{v['margin']:.2f}, higher in {v['positive']} of {v['n']} pairs: "
              f"{v['verdict'].upper()}")
    met = all(v == "unchanged" for v in verdicts.values())
    print(f"target (rate and latency unchanged with the view on): {'MET' if met else 'NOT MET'}")
    if args.profile is not None and args.profile.is_file():
        import pstats

        print(f"profile of the view's loop (last run with the view): {args.profile}")
        pstats.Stats(str(args.profile)).sort_stats("tottime").print_stats(20)
    return 0


if __name__ == "__main__":
    sys.exit(main())
