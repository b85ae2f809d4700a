#!/usr/bin/env python3
"""Benchmark: reachable_space_ros core vs pycapacity, measured side by side in one run.

    PYTHONPATH=. python benchmarks/bench_reachable_space.py            # full run (~2 min)
    PYTHONPATH=. python benchmarks/bench_reachable_space.py --configs 20 --quick
    PYTHONPATH=. python benchmarks/bench_reachable_space.py --quick --no-pycapacity \
        --baseline ../old-checkout --rounds 3      # this code vs an older checkout, same run

With --baseline DIR (a checkout of another commit, its C extension built in place), the
workload runs in child processes alternately importing this checkout and DIR, `--rounds` times
each, and the report gives both medians (over the rounds' medians) and their ratio.

Workload (fixed seed): 100 random Panda configurations q ~ U(q_min, q_max), dq ~ U(-0.5, 0.5),
δ = 1 mm, end-effector frame panda_hand_tcp. For every configuration both implementations run
back to back (same machine load); ms per end-effector polytope:

- ours: ReachableSpaceComputer.compute() wall time, *including* the Pinocchio terms (M, tau_d,
  J, J̇q̇) and the LP set-up; cold start (no warm start) unless stated;
- pycapacity: reachable_space_approximation() given M, J, tau_d precomputed (its own cost only).

Environment planes ("planes that matter"): for plane count k, k random unit normals a_i; each
plane a_i.x <= b_i sits at a random fraction f_i ~ U(0.3, 1.0) of the plane-free polytope's
extent from x_free along a_i: b_i = a_i.x_free + f_i (h_P(a_i) - a_i.x_free), h_P the support of
the plane-free polytope (computed with our code, highs-independent of the timing). Every plane
therefore intersects the polytope's support range.

Warm start: 100 consecutive states of a smooth trajectory at 100 Hz (sinusoids), warm vs cold.
Whole-arm envelope: compute_arm() (all moving collision boxes, 8 points each) on random
states and along the 100 Hz trajectory.
"""
from __future__ import annotations

import argparse
import json
import os
import platform
import subprocess
import sys
import time
import warnings

import numpy as np

from reachable_space_ros.core import (
    ReachableSpaceComputer,
    ReachableSpaceOptions,
    RobotModel,
    StateEvaluator,
)

HORIZONS = (0.05, 0.15, 0.25, 0.5, 1.0, 2.0)
PLANE_COUNTS = (0, 10, 100, 500, 1000)


def _pycapacity():
    warnings.filterwarnings("ignore", category=PendingDeprecationWarning)
    from pycapacity.robot import reachable_space_approximation
    return reachable_space_approximation


def states(robot: RobotModel, count: int, seed: int = 2022):
    rng = np.random.default_rng(seed)
    L = robot.limits
    return [(rng.uniform(L.q_min, L.q_max), rng.uniform(-0.5, 0.5, robot.n)) for _ in range(count)]


def stats(ms) -> tuple[float, float, float]:
    a = np.asarray(ms)
    return float(np.median(a)), float(np.percentile(a, 99)), float(a.max())


def run_pycapacity(rsa, robot, ev, q, dq, h, tol, planes=None, return_poly=False):
    """pycapacity on the same problem (dq folded into the bias, limits and reference): its ms
    (and its polytope with `return_poly`)."""
    L = robot.limits
    dyn = ev.evaluate(q, dq)
    pt = ev.point(robot.tip_frame)
    x0 = pt.free_position(h)
    kw = {}
    if planes is not None:
        kw = dict(A_x=planes[0], b_x=planes[1])
    t0 = time.perf_counter()
    poly = rsa(M=dyn.M, J=pt.J, q0=q + dq * h, horizon=h, t_max=L.tau_max, t_min=L.tau_min,
               t_bias=dyn.tau_d, q_max=L.q_max, q_min=L.q_min, dq_max=L.dq_max - dq,
               dq_min=L.dq_min - dq, x0=x0, options={"tolerance": tol}, **kw)
    ms = (time.perf_counter() - t0) * 1e3
    return (ms, poly) if return_poly else ms


def run_ours(computer, q, dq, options):
    t0 = time.perf_counter()
    poly = computer.compute(q, dq, options=options)
    ms = (time.perf_counter() - t0) * 1e3
    return ms, poly


def random_planes(poly, k, rng):
    """k random planes at a random fraction of the polytope's extent along their normal."""
    A = rng.normal(size=(k, 3))
    A /= np.linalg.norm(A, axis=1, keepdims=True)
    xf = poly.free_position
    support = (A @ poly.vertices.T).max(axis=1)
    frac = rng.uniform(0.3, 1.0, k)
    b = A @ xf + frac * (support - A @ xf)
    return A, b


def bench_horizons(robot, configs, tol, rsa, table):
    ev = StateEvaluator(robot)
    ours = ReachableSpaceComputer(robot, ReachableSpaceOptions(tolerance=tol, warm_start=False))
    ours.warmup()
    for h in HORIZONS:
        opts = ours.options.replace(horizon=h)
        mine, theirs, lps = [], [], []
        for q, dq in configs:
            ms, poly = run_ours(ours, q, dq, opts)
            mine.append(ms)
            lps.append(poly.lp_count)
            if rsa is not None:
                theirs.append(run_pycapacity(rsa, robot, ev, q, dq, h, tol))
        table.append(("horizon", h, 0, stats(mine), stats(theirs) if theirs else None,
                      float(np.mean(lps))))


def bench_planes(robot, configs, tol, rsa, table, h=0.15):
    ev = StateEvaluator(robot)
    ours = ReachableSpaceComputer(robot, ReachableSpaceOptions(tolerance=tol, horizon=h,
                                                               warm_start=False))
    ours.warmup()
    rng = np.random.default_rng(7)
    free = [ours.compute(q, dq) for q, dq in configs]
    for k in PLANE_COUNTS:
        mine, theirs, lps = [], [], []
        for (q, dq), p0 in zip(configs, free):
            planes = random_planes(p0, k, rng) if k else None
            ms, poly = run_ours(ours, q, dq, ours.options.replace(planes=planes))
            mine.append(ms)
            lps.append(poly.lp_count)
            if rsa is not None:
                theirs.append(run_pycapacity(rsa, robot, ev, q, dq, h, tol, planes))
        table.append(("planes", h, k, stats(mine), stats(theirs) if theirs else None,
                      float(np.mean(lps))))


def trajectory(robot, steps=100, rate=100.0):
    t = np.arange(steps) / rate
    q0 = np.array([0.0, -0.3, 0.0, -2.2, 0.0, 2.0, 0.8])
    w = 2 * np.pi * 0.5
    phase = np.arange(robot.n)
    qs = q0 + 0.4 * np.sin(w * t[:, None] + phase)
    dqs = 0.4 * w * np.cos(w * t[:, None] + phase)
    return list(zip(qs, dqs))


def bench_warm(robot, tol, table, h=0.15):
    traj = trajectory(robot)
    for warm in (False, True):
        comp = ReachableSpaceComputer(robot, ReachableSpaceOptions(tolerance=tol, horizon=h,
                                                                   warm_start=warm))
        comp.warmup()
        ms, lps, its = [], [], []
        for _ in range(2):  # second pass measured (first fills the warm-start cache)
            ms, lps, its = [], [], []
            for q, dq in traj:
                t, p = run_ours(comp, q, dq, None)
                ms.append(t)
                lps.append(p.lp_count)
                its.append(p.iterations)
        table.append(("warm" if warm else "cold", h, 0, stats(ms), None, float(np.mean(lps)),
                      float(np.mean(its))))


def bench_arm(robot, configs, tol, table, h=0.15):
    """Whole-arm envelope on the random states and along the 100 Hz trajectory (envelopes never
    warm-start: see ReachableSpaceComputer._solve)."""
    for kind, states_ in (("arm", configs), ("arm-traj", trajectory(robot))):
        comp = ReachableSpaceComputer(robot, ReachableSpaceOptions(tolerance=tol, horizon=h))
        comp.warmup()
        ms, lps = [], []
        for q, dq in states_:
            t0 = time.perf_counter()
            p = comp.compute_arm(q, dq)
            ms.append((time.perf_counter() - t0) * 1e3)
            lps.append(p.lp_count)
        table.append((kind, h, 0, stats(ms), None, float(np.mean(lps))))


ARM_PLANE_COUNTS = (1, 3, 7)


def bench_arm_planes(robot, configs, tol, table, h=0.15):
    """Whole-arm envelope with k planes at a random fraction U(0.3, 1) of the plane-free
    envelope's extent along random normals (as random_planes, on the envelope)."""
    comp = ReachableSpaceComputer(robot, ReachableSpaceOptions(tolerance=tol, horizon=h))
    comp.warmup()
    rng = np.random.default_rng(11)
    free = [comp.compute_arm(q, dq) for q, dq in configs]
    for k in ARM_PLANE_COUNTS:
        ms, lps = [], []
        for (q, dq), p0 in zip(configs, free):
            opts = comp.options.replace(planes=random_planes(p0, k, rng))
            t0 = time.perf_counter()
            p = comp.compute_arm(q, dq, options=opts)
            ms.append((time.perf_counter() - t0) * 1e3)
            lps.append(p.lp_count)
        table.append(("arm-planes", h, k, stats(ms), None, float(np.mean(lps))))


def report(table, args) -> str:
    out = [
        f"Command: `PYTHONPATH=. python benchmarks/bench_reachable_space.py "
        f"{' '.join(sys.argv[1:])}`".replace(" `", "`"),
        f"Machine: {platform.processor() or platform.machine()}, Python "
        f"{platform.python_version()}, "
        f"{args.configs} configurations, δ = {args.tolerance * 1e3:g} mm, LP backend "
        f"{args.backend_used}",
        "",
        "| case | t_h (s) | planes | ours median / p99 / max (ms) | pycapacity median / "
        "p99 / max (ms) "
        "| speed-up (median) | LPs (ours, mean) |",
        "|---|---|---|---|---|---|---|",
    ]
    for row in table:
        kind, h, k, mine, theirs, lps = row[:6]
        m = f"{mine[0]:.2f} / {mine[1]:.2f} / {mine[2]:.2f}"
        if theirs:
            t = f"{theirs[0]:.2f} / {theirs[1]:.2f} / {theirs[2]:.2f}"
            ratio = f"{theirs[0] / mine[0]:.1f}x"
        else:
            t, ratio = "-", "-"
        label = {"horizon": "end effector", "planes": "end effector + planes",
                 "cold": "100 Hz trajectory, cold", "warm": "100 Hz trajectory, warm start",
                 "arm": "whole-arm envelope (16 boxes, 128 points), random states",
                 "arm-traj": "whole-arm envelope, 100 Hz trajectory",
                 "arm-planes": "whole-arm envelope + planes, random states"}[kind]
        extra = f" ({row[6]:.2f} rounds)" if len(row) > 6 else ""
        out.append(f"| {label} | {h:g} | {k} | {m} | {t} | {ratio} | {lps:.0f}{extra} |")
    return "\n".join(out)


def compare(args, argv) -> int:
    """Run the workload in child processes alternating this checkout and args.baseline."""
    here = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    child = [a for a in argv if a not in ("--baseline", args.baseline, "--rounds",
                                           str(args.rounds))]
    runs: dict[str, list] = {"new": [], "old": []}
    for r in range(args.rounds):
        for which, root in (("old", args.baseline), ("new", here)):
            env = dict(os.environ, PYTHONPATH=os.path.abspath(root))
            out = subprocess.run([sys.executable, os.path.abspath(__file__), *child, "--json"],
                                 env=env, check=True, capture_output=True, text=True).stdout
            runs[which].append(json.loads(out.strip().splitlines()[-1]))
            print(f"[bench] round {r + 1}/{args.rounds} {which} done", file=sys.stderr)
    print(f"Command: `PYTHONPATH=. python benchmarks/bench_reachable_space.py {' '.join(argv)}`")
    print(f"Baseline: {args.baseline}; {args.rounds} alternating rounds; median over rounds of "
          "each round's median (ms)\n")
    print("| case | t_h (s) | planes | baseline median (ms) | this median (ms) | ratio | "
          "baseline p99 | this p99 | LPs baseline / this |")
    print("|---|---|---|---|---|---|---|---|---|")
    for i, row in enumerate(runs["new"][0]):
        old = np.median([run[i][3][0] for run in runs["old"]])
        new = np.median([run[i][3][0] for run in runs["new"]])
        old99 = np.median([run[i][3][1] for run in runs["old"]])
        new99 = np.median([run[i][3][1] for run in runs["new"]])
        print(f"| {row[0]} | {row[1]:g} | {row[2]} | {old:.3f} | {new:.3f} | {new / old:.2f}x "
              f"| {old99:.2f} | {new99:.2f} | {runs['old'][0][i][5]:.0f} / {row[5]:.0f} |")
    return 0


def main(argv=None) -> int:
    argv = sys.argv[1:] if argv is None else list(argv)
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--configs", type=int, default=100)
    ap.add_argument("--tolerance", type=float, default=1e-3)
    ap.add_argument("--quick", action="store_true", help="horizons 0.15 only, planes 0/100/1000")
    ap.add_argument("--no-pycapacity", action="store_true")
    ap.add_argument("--baseline", metavar="DIR", help="compare with the checkout in DIR")
    ap.add_argument("--rounds", type=int, default=3, help="alternating rounds with --baseline")
    ap.add_argument("--json", action="store_true", help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    if args.baseline:
        return compare(args, argv)
    global HORIZONS, PLANE_COUNTS
    if args.quick:
        HORIZONS, PLANE_COUNTS = (0.15,), (0, 100, 1000)
    robot = RobotModel.panda()
    rsa = None if args.no_pycapacity else _pycapacity()
    configs = states(robot, args.configs)
    probe = ReachableSpaceComputer(robot).compute(*configs[0])
    args.backend_used = probe.backend
    table: list = []
    bench_horizons(robot, configs, args.tolerance, rsa, table)
    bench_planes(robot, configs, args.tolerance, rsa, table)
    bench_warm(robot, args.tolerance, table)
    bench_arm(robot, configs[: max(10, args.configs // 4)], args.tolerance, table)
    bench_arm_planes(robot, configs[: max(10, args.configs // 4)], args.tolerance, table)
    if args.json:
        print(json.dumps(table))
    else:
        print(report(table, args))
    return 0


if __name__ == "__main__":
    sys.exit(main())
