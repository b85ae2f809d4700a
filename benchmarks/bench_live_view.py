"""The demo's own output rate and latency with and without the Foxglove live view, in one run.

    PYTHONPATH=. python benchmarks/bench_live_view.py [--duration 15] [--pairs 2]

Runs `reachable-space demo --duration D` alternately without and with `--foxglove` (a real
WebSocket client, subprotocol foxglove.sdk.v1, subscribed to every channel the server
advertises, as the Foxglove app would be), and prints for each run the demo's own numbers: the
median output rate of its per-second live lines (the first 2 s and the final line left out) and
the latency p50 / p99 of its last line (joint state -> polytope receipt, the last 500 states),
then the medians per mode, the spread (max/min) of the runs without the view (the noise a
ratio must be read against) and the ratios with/without. With --foxglove it also gives the CPU
time the view process used (user + system, from /proc) per polytope the demo received, from its
first live line to its last (start-up left out): what the view takes from the 2 cores the node
needs, nearly independent of the machine's load.
"""
from __future__ import annotations

import argparse
import asyncio
import json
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
                out["view_cpu_s"] = cpu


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


def run_demo(duration: float, foxglove: bool, workdir: Path) -> dict:
    out = workdir / f"demo-{time.monotonic_ns()}"
    cmd = [sys.executable, "-m", "reachable_space_ros.cli.main", "demo", "--duration",
           str(duration), "-o", str(out)]
    if foxglove:
        cmd += ["--foxglove", "--port", "0"]
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True)
    lines: list[str] = []
    stop, counts, thread = threading.Event(), {}, None
    cpu: dict = {}
    watcher = threading.Thread(target=_watch_cpu, args=(proc.pid, stop, cpu), daemon=True)
    watcher.start()
    assert proc.stdout is not None
    marks: list[tuple[int, float]] = []  # (polytopes so far, view CPU s) at each live line
    for line in proc.stdout:
        lines.append(line)
        if (m := POLYTOPES.search(line)) and "view_cpu_s" in cpu:
            marks.append((int(m.group(1)), cpu["view_cpu_s"]))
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
        out["view_ms"] = 1e3 * out["view_cpu_s"] / (marks[-1][0] - marks[0][0])
    return out


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--duration", type=float, default=15.0)
    parser.add_argument("--pairs", type=int, default=2)
    args = parser.parse_args()
    os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    results: dict[bool, list[dict]] = {False: [], True: []}
    with tempfile.TemporaryDirectory() as tmp:
        for i in range(args.pairs):
            for foxglove in (False, True):
                r = run_demo(args.duration, foxglove, Path(tmp))
                results[foxglove].append(r)
                view = ""
                if "view_ms" in r:
                    view = (f" | view CPU {r['view_cpu_s']:.1f} s, "
                            f"{r['view_ms']:.2f} ms per polytope")
                print(f"run {i + 1} {'with   ' if foxglove else 'without'} --foxglove: "
                      f"{r['rate']:6.1f} ticks/s | latency p50 {r['p50']:5.2f} ms "
                      f"p99 {r['p99']:6.2f} ms | client received {r['client_messages']} messages"
                      f"{view}", flush=True)
    med = {k: {m: statistics.median(r[m] for r in v) for m in ("rate", "p50", "p99")}
           for k, v in results.items()}
    for key, label in ((False, "without"), (True, "with")):
        m = med[key]
        print(f"median {label:7s}: {m['rate']:6.1f} ticks/s | latency p50 {m['p50']:5.2f} ms "
              f"p99 {m['p99']:6.2f} ms")
    view_ms = [r["view_ms"] for r in results[True] if "view_ms" in r]
    if view_ms:
        print(f"view CPU per polytope (median): {statistics.median(view_ms):.2f} ms "
              "(the demo's view process, user + system)")
    if len(results[False]) > 1:  # the run-to-run spread of the same mode: what "unchanged" means
        spread = {m: max(r[m] for r in results[False]) / min(r[m] for r in results[False])
                  for m in ("p50", "p99")}
        print(f"spread of the runs without (max/min): p50 {spread['p50']:.2f} | "
              f"p99 {spread['p99']:.2f}")
    print(f"ratio with/without: rate {med[True]['rate'] / med[False]['rate']:.3f} | "
          f"p50 {med[True]['p50'] / med[False]['p50']:.2f} | "
          f"p99 {med[True]['p99'] / med[False]['p99']:.2f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
