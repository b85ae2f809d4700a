#!/usr/bin/env python3
"""Benchmark of the LP support oracles (core/lp_backends.py) on realistic Panda LPs.

Each feasible set is the y-formulation of docs/DESIGN.md (core/formulation.build_constraints at a
random Panda state: q within limits, random dq, M = crba, tau_d = rnea(q, dq, 0)) for a horizon
t_h, plus k random environment planes (core/formulation.plane_rows).  The objectives are the ones
ICHM really asks: one ICHM run (core/ichm.iterative_convex_hull, tolerance 1 mm) is recorded per
set with the native oracle, and its batches of directions d (unit, 3-D) are replayed as
c = J^T d for every backend, so every backend solves the same LP sequence.

Columns: microseconds per LP, median and p99 over LPs, for one `maximize(c)` call per LP
("single", Python call overhead included) and one `maximize(C)` call per ICHM batch ("batched",
time / batch size), each the min over --repeats passes with a fresh solver (1 pass for the slow
backends); max relative error of the optimal value vs highs (|v - v_highs| divided by
the largest |v_highs| of that set, i.e. relative to the polytope size); the LP speed ratio
glpk / backend (glpk = the reference implementation's LP, pycapacity/cvxopt); and the time to
build one solver (phase 1 included).  Slow backends replay only the first --slow-lps LPs of
each set.

    PYTHONPATH=. python benchmarks/bench_lp_backends.py            # full table (~1-2 min)
    PYTHONPATH=. python benchmarks/bench_lp_backends.py --quick    # smoke run
"""
from __future__ import annotations

import argparse
import time
from dataclasses import dataclass, field

import numpy as np

from reachable_space_ros.core.formulation import build_constraints, plane_rows
from reachable_space_ros.core.ichm import iterative_convex_hull
from reachable_space_ros.core.lp_backends import LpError, available_backends, make_solver
from reachable_space_ros.core.robot_model import RobotModel
from reachable_space_ros.core.state_terms import StateEvaluator

HORIZONS = (0.05, 0.15, 0.5, 2.0)
PLANES = (0, 10, 100, 1000)
SLOW = ("glpk", "osqp", "scipy")
MAX_LPS = 600  # ICHM budget per recorded polytope (a guard; converged runs need far fewer)


@dataclass
class LpSet:
    """One feasible set and the ICHM batches of objectives c = J^T d asked on it."""

    horizon: float
    planes: int
    lower: np.ndarray
    upper: np.ndarray
    G: np.ndarray
    h: np.ndarray
    batches: list[np.ndarray]

    @property
    def lps(self) -> int:
        return sum(b.shape[0] for b in self.batches)


@dataclass
class Stats:
    single: list[float] = field(default_factory=list)
    batched: list[float] = field(default_factory=list)
    build: list[float] = field(default_factory=list)
    err: float = 0.0
    failures: int = 0
    solved: int = 0


def random_planes(rng, k, J, x_free, cons):
    """k planes A x <= b around x_free, cutting into the polytope's zonotope bound."""
    A = rng.normal(size=(k, 3))
    A /= np.linalg.norm(A, axis=1, keepdims=True)
    reach = cons.support_bound(A @ J)            # how far P_x extends along each normal
    b = A @ x_free + rng.uniform(0.1, 1.0, k) * reach
    return A, b


def record_ichm(solver, J, x_free) -> list[np.ndarray]:
    """Run ICHM once with `solver` and return its batches of objectives (J^T d)."""
    batches: list[np.ndarray] = []

    def support(D):
        C = D @ J
        batches.append(C)
        Y, _ = solver.maximize(C)
        pts = x_free + Y @ J.T
        return pts, np.einsum("kd,kd->k", D, pts), Y

    iterative_convex_hull(support, 1e-3, max_lps=MAX_LPS)
    return batches


def build_sets(n_states: int, seed: int, horizons, planes) -> list[LpSet]:
    robot = RobotModel.panda()
    ev = StateEvaluator(robot)
    lim = robot.limits
    rng = np.random.default_rng(seed)
    sets: list[LpSet] = []
    while len(sets) < n_states * len(horizons) * len(planes):
        q = rng.uniform(lim.q_min + 0.1, lim.q_max - 0.1)
        dq = rng.uniform(0.3 * lim.dq_min, 0.3 * lim.dq_max)
        dyn = ev.evaluate(q, dq)
        pt = ev.point(robot.tip_frame)
        for th in horizons:
            cons = build_constraints(dyn, lim, th, robot.joint_names)
            if cons.box_conflict is not None:
                continue
            x_free = pt.free_position(th)
            for k in planes:
                G, h = cons.G, cons.h
                if k:
                    A, b = random_planes(rng, k, pt.J, x_free, cons)
                    Gp, hp = plane_rows(A, b, pt.J, x_free)
                    G, h = np.vstack([G, Gp]), np.concatenate([h, hp])
                solver = make_solver("native", cons.lower, cons.upper, G, h)
                if not solver.feasible:
                    continue
                batches = record_ichm(solver, pt.J, x_free)
                sets.append(LpSet(th, k, cons.lower, cons.upper, G, h, batches))
    return sets


def truncate(batches: list[np.ndarray], limit: int | None) -> list[np.ndarray]:
    if limit is None:
        return batches
    out, left = [], limit
    for b in batches:
        if left <= 0:
            break
        out.append(b[:left])
        left -= b.shape[0]
    return out


def timed_pass(name: str, s: LpSet, batches: list[np.ndarray], single: bool
               ) -> tuple[list[float], list[np.ndarray]]:
    """One pass over the LP sequence with a fresh solver: µs per LP (per batch when batched)."""
    solver = make_solver(name, s.lower, s.upper, s.G, s.h)
    times: list[float] = []
    values: list[np.ndarray] = []
    for C in batches:
        if single:                              # one maximize(c) call per LP
            for c in C:
                t0 = time.perf_counter()
                solver.maximize(c)
                times.append((time.perf_counter() - t0) * 1e6)
        else:                                   # one maximize(C) call per ICHM batch
            t0 = time.perf_counter()
            _, v = solver.maximize(C)
            times.append((time.perf_counter() - t0) * 1e6 / C.shape[0])
            values.append(v)
    return times, values


def run_backend(name: str, s: LpSet, ref: list[np.ndarray] | None, limit: int | None,
                stats: Stats, repeats: int) -> list[np.ndarray]:
    """Times `name` on the set; each timing is the min over `repeats` passes (shared machine:
    the min filters preemptions out)."""
    batches = truncate(s.batches, limit)
    build = np.inf
    for _ in range(repeats):
        t0 = time.perf_counter()
        make_solver(name, s.lower, s.upper, s.G, s.h)
        build = min(build, time.perf_counter() - t0)
    stats.build.append(build * 1e6)
    try:
        runs = [timed_pass(name, s, batches, False) for _ in range(repeats)]
        stats.batched += list(np.min([r[0] for r in runs], axis=0))
        stats.single += list(np.min([timed_pass(name, s, batches, True)[0]
                                     for _ in range(repeats)], axis=0))
    except LpError:
        stats.failures += 1
        return []
    values = runs[0][1]
    stats.solved += sum(b.shape[0] for b in batches)
    if ref is not None:
        v, r = np.concatenate(values), np.concatenate(ref)[: sum(len(x) for x in values)]
        scale = max(np.abs(np.concatenate(ref)).max(), 1e-12)
        stats.err = max(stats.err, float(np.abs(v - r).max() / scale))
    return values


def polytope_ms(s: LpSet, repeats: int) -> float:
    """Native time for all the LPs of one polytope (fresh solver, build included), min of runs."""
    best = np.inf
    for _ in range(repeats):
        t0 = time.perf_counter()
        solver = make_solver("native", s.lower, s.upper, s.G, s.h)
        for C in s.batches:
            solver.maximize(C)
        best = min(best, time.perf_counter() - t0)
    return best * 1e3


def fmt(x: list[float]) -> str:
    if not x:
        return "n/a"
    return f"{np.median(x):.2f} / {np.percentile(x, 99):.1f}"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--states", type=int, default=3, help="random Panda states per (t_h, k)")
    ap.add_argument("--slow-lps", type=int, default=30, help="LPs per set for glpk/osqp/scipy")
    ap.add_argument("--backends", default=",".join(available_backends()))
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--repeats", type=int, default=3, help="timing passes (min) for fast backends")
    ap.add_argument("--quick", action="store_true", help="1 state, t_h 0.15, k in {0, 100}")
    args = ap.parse_args()
    horizons, planes = (HORIZONS, PLANES) if not args.quick else ((0.15,), (0, 100))
    states = 1 if args.quick else args.states
    names = [b for b in args.backends.split(",") if b]
    if "highs" not in names:
        names.insert(0, "highs")
    sets = build_sets(states, args.seed, horizons, planes)
    total = sum(s.lps for s in sets)
    print(f"{len(sets)} feasible sets (t_h in {horizons}, planes in {planes}, {states} states "
          f"each), {total} ICHM LPs ({total / len(sets):.0f} per polytope), "
          f"rows per set {min(s.G.shape[0] for s in sets)}..{max(s.G.shape[0] for s in sets)}\n")

    stats = {b: Stats() for b in names}
    for s in sets:
        ref = run_backend("highs", s, None, None, stats["highs"], args.repeats)
        for b in names:
            if b != "highs":
                slow = b in SLOW
                run_backend(b, s, ref, args.slow_lps if slow else None, stats[b],
                            1 if slow else args.repeats)

    glpk = (
        np.median(stats["glpk"].batched) if stats.get("glpk") and stats["glpk"].batched else None
    )
    print("| backend | µs/LP single (median / p99) | µs/LP batched (median / p99) "
          "| max rel. error vs highs | speed vs glpk (batched) | build µs (median) "
          "| sets failed |")
    print("|---|---|---|---|---|---|---|")
    for b in names:
        st = stats[b]
        ratio = f"{glpk / np.median(st.batched):.1f}x" if glpk and st.batched else "n/a"
        err = "reference" if b == "highs" else f"{st.err:.1e}"
        print(f"| {b} | {fmt(st.single)} | {fmt(st.batched)} | {err} | {ratio} "
              f"| {np.median(st.build):.0f} | {st.failures}/{len(sets)} |")

    if "native" in names:
        print("\nnative per case: batched µs/LP (median) | all LPs of one polytope incl. "
              "building the solver, ms (median over states)")
        print("| t_h \\ planes | " + " | ".join(str(k) for k in planes) + " |")
        print("|---|" + "---|" * len(planes))
        for th in horizons:
            cells = []
            for k in planes:
                sel = [s for s in sets if s.horizon == th and s.planes == k]
                if not sel:
                    cells.append("-")
                    continue
                per = Stats()
                for s in sel:
                    run_backend("native", s, None, None, per, args.repeats)
                poly = [polytope_ms(s, args.repeats) for s in sel]
                cells.append(f"{np.median(per.batched):.2f} µs, {np.median(poly):.3f} ms")
            print(f"| {th} | " + " | ".join(cells) + " |")

if __name__ == "__main__":
    main()
