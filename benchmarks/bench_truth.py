#!/usr/bin/env python3
"""Benchmark: the ground truth's cost (where its CPU goes) and its support values against cached
truths.

    PYTHONPATH=. python benchmarks/bench_truth.py [--configs 0] [--horizons 0.05 0.15 0.25 0.5 1.0]
        [--semantics admissible] [--truths DIR] [--split] [--set key=value ...]

For each configuration i (``evaluation.evaluate.sample_state(panda, 0, i)``, at rest: the states
of ``evaluate --truth --seed 0``) and horizon it computes the truth exactly as ``evaluate
--truth`` does (the same truth seed and LP starts; ``--set`` changes TruthSettings fields, e.g.
``--set rounds=2``) and prints its CPU time, volume and convergence. With ``--truths DIR``
(files ``truth-<semantics>-c<i>-h<t_h>.npz`` of ``GroundTruth.save``, or an ``evaluate --truth
--truth-cache`` directory, whose file of the same truth at the default TruthSettings is looked
up; same directions) it also
prints, per horizon, the change of the support values new - cached in mm (median, worst = most
negative, best) and the volume ratio. With ``--split`` it attributes the CPU (time.process_time)
to: the linear model (LP starts), the first-step LP, the start set (corners, interior samples,
LP starts made admissible), the rollouts with sensitivities and the plain ones, the limit
margins (numpy), SLSQP (its C core, the Python of scipy's wrapper, our callbacks and the
lockstep threads), the clamp polish and the hull.

    PYTHONPATH=. python benchmarks/bench_truth.py --m123 [--configs 0] [--horizons 1.0]

times one task's m1-m3 over every model (CPU), session 8's way against today's, back to back,
and checks that the values agree.

    PYTHONPATH=. python benchmarks/bench_truth.py --continue-rounds R --truths CACHE [--configs 0]
        [--horizons 1.0]

continues each cached truth (an ``evaluate --truth --truth-cache`` directory, default
TruthSettings) by up to R more refinement rounds, one ``TruthSolver.refine`` call per round,
and prints each round's gain (max / median over the directions, mm), the volume and the CPU;
a truth whose last round gained < 0.1 mm is converged and left as it is.

    PYTHONPATH=. python benchmarks/bench_truth.py --eval-dir DIR

prints where an ``evaluate --truth --out DIR`` run spent its time: its wall time, the truths'
CPU (sum of GroundTruth.cpu_s) and each model's compute time (sum of compute_ms), per horizon;
for runs that record their tasks' timing (truth_results.json's ``task_*`` and ``worker*``
fields), per worker its set-up, its tasks' wall time split into computed truths, models and
the rest (cached truths' loading, m1-m3, metrics), and its idle time.
"""
from __future__ import annotations

import argparse
import sys
import time
from collections import defaultdict
from pathlib import Path

import numpy as np

from reachable_space_ros.core.robot_model import RobotModel
from reachable_space_ros.evaluation import truth as truth_module
from reachable_space_ros.evaluation.evaluate import sample_state
from reachable_space_ros.evaluation.truth import GroundTruth, TruthSettings, TruthSolver
from reachable_space_ros.evaluation.truth_run import TRUTH_HORIZONS, truth_cache_path, truth_seed


class Split:
    """CPU time per (phase, leaf): phases are entered from the main thread, leaves (rollouts,
    margins, SLSQP's core) run inside them (in the lockstep threads too: only one of them runs
    at a time, so process_time deltas of a leaf are its own)."""

    def __init__(self) -> None:
        self.phase = "other"
        self.incl: dict[str, float] = defaultdict(float)
        self.leaf: dict[tuple[str, str], float] = defaultdict(float)
        self.count: dict[str, int] = defaultdict(int)

    def wrap_phase(self, owner, name: str, label=None) -> None:
        fn = getattr(owner, name)
        split = self

        def wrapped(*a, **k):
            lab = label(sys._getframe(1)) if label else name
            if lab is None:     # keep the caller's phase
                return fn(*a, **k)
            prev, split.phase = split.phase, lab
            t0 = time.process_time()
            try:
                return fn(*a, **k)
            finally:
                dt = time.process_time() - t0
                split.incl[lab] += dt
                split.phase = prev
                if prev != "other":   # a nested phase: counted once, in its own line
                    split.incl[prev] -= dt
        setattr(owner, name, wrapped)

    def wrap_leaf(self, owner, name: str, key=None) -> None:
        fn = getattr(owner, name)
        split = self

        def wrapped(*a, **k):
            lab = key(a, k) if key else name
            t0 = time.process_time()
            try:
                return fn(*a, **k)
            finally:
                split.leaf[(split.phase, lab)] += time.process_time() - t0
                split.count[lab] += 1
        setattr(owner, name, wrapped)

    def report(self, total: float) -> None:
        phases = sorted(self.incl, key=lambda p: -self.incl[p])
        leaves = sorted({lf for _, lf in self.leaf})
        print(f"\nCPU split (total {total:.1f} s); per phase: inclusive s, then its leaves (s) "
              f"and the rest (Python around them)")
        print(f"{'phase':28s} {'incl':>7s} {'share':>6s} "
              + " ".join(f"{lf:>12s}" for lf in leaves) + f" {'rest':>8s}")
        for p in phases:
            row = [self.leaf.get((p, lf), 0.0) for lf in leaves]
            print(f"{p:28s} {self.incl[p]:7.1f} {100 * self.incl[p] / total:5.1f}% "
                  + " ".join(f"{v:12.1f}" for v in row) + f" {self.incl[p] - sum(row):8.1f}")
        tot = {lf: sum(v for (p, lf2), v in self.leaf.items() if lf2 == lf) for lf in leaves}
        print("leaf totals: " + ", ".join(f"{lf} {tot[lf]:.1f} s ({100 * tot[lf] / total:.0f}%, "
                                          f"{self.count[lf]} calls)" for lf in leaves))


def install_split() -> Split:
    import scipy.optimize._slsqp_py as slsqp_py

    from reachable_space_ros.core import hull, rollout
    from reachable_space_ros.evaluation import truth

    sp = Split()
    src = Path(truth.__file__).read_text().splitlines()

    def solve_label(frame) -> str:
        # the caller's code line names the stage: first pass, rounds, restarts
        for back in range(0, 60):     # the nearest stage comment above the call
            line = src[frame.f_lineno - 1 - back] if frame.f_lineno - 1 - back >= 0 else ""
            for word, lab in (("first pass", "SLSQP first pass"),
                              ("refinement rounds", "SLSQP rounds"),
                              ("restarts from random", "SLSQP restarts")):
                if word in line:
                    return lab
        return "SLSQP other"

    sp.wrap_phase(truth, "linear_start", lambda f: "linear model (LP starts)")
    sp.wrap_phase(truth.TruthSolver, "_first_step_feasible", lambda f: "first-step LP")
    sp.wrap_phase(truth.TruthSolver, "_corner_starts", lambda f: "starts: corners")
    sp.wrap_phase(truth.TruthSolver, "_scaled_admissible",
                  lambda f: "starts: scaled" if f.f_code.co_name == "_search" else None)
    sp.wrap_phase(truth._Problem, "solve_many", solve_label)
    sp.wrap_phase(truth.TruthSolver, "_polish", lambda f: "clamp polish")
    sp.wrap_phase(truth, "convex_hull", lambda f: "hull")
    sp.wrap_phase(truth.TruthSolver, "_trajectory_points",
                  lambda f: "starts: points" if f.f_code.co_name == "_search" else None)
    sp.wrap_leaf(rollout.Rollout, "simulate",
                 lambda a, k: "roll+sens" if k.get("sensitivities") else "roll plain")
    sp.wrap_leaf(truth._Problem, "_margins", lambda a, k: "margins")
    sp.wrap_leaf(slsqp_py, "slsqp", lambda a, k: "slsqp core")
    del hull
    return sp


def _m123_s8(ev, polys: dict, q, dq, h: float) -> list:
    """m1-m3 of every model as session 8 computed them (the reference of --m123)."""
    from reachable_space_ros.evaluation.metrics import set_metrics, simulated_points

    def one(poly, fallback):
        X = fallback
        if poly.torques.shape[0] and poly.torques.shape[0] == poly.vertices.shape[0]:
            X = simulated_points(ev.held.positions_batch(q, dq, poly.torques, h))
        sm = set_metrics(X, poly.contains(X, 1e-6), poly.volume)
        return (sm.m1, sm.m2, sm.m3), X
    X_lin = one(polys["linear"], None)[1]
    return [one(p, X_lin)[0] for p in polys.values()]


def _m123_now(ev, polys: dict, q, dq, h: float) -> list:
    """m1-m3 of every model as TruthConfigurationEvaluator.evaluate_horizon computes them."""
    lin = polys["linear"]
    m_lin, X_lin = ev._m123(lin, q, dq, h, None)
    return [tuple((m_lin if p is lin else ev._m123(p, q, dq, h, X_lin)[0]).values())
            for p in polys.values()]


def m123_split(configs: list[int], horizons: list[float]) -> int:
    """m1-m3 of one evaluate --truth task (every model), CPU s, two ways back to back: as
    session 8 did it (one ``contains`` product over all of X, P_x simulated twice, Vol(CH(X))
    once per set) and as ``TruthConfigurationEvaluator`` does it now; the values must agree."""
    from reachable_space_ros.evaluation.truth_run import (
        TruthConfigurationEvaluator,
        TruthRunSettings,
    )
    models = ("linear", "nonlinear", "outer", "cube")
    same = True
    for i in configs:
        for h in horizons:
            ev = TruthConfigurationEvaluator(TruthRunSettings(configs=i + 1, horizons=(h,),
                                                              models=models, workers=1))
            q, dq = sample_state(ev.robot, 0, i, 0.0)
            c0 = time.process_time()
            polys = {m: ev._model(m, q, dq, ev.options.replace(horizon=h)) for m in models}
            t_models = time.process_time() - c0
            times: dict[str, float] = {}
            values = {}
            for name, fn in (("old", _m123_s8), ("new", _m123_now)) * 2:
                c0 = time.process_time()
                values[name] = fn(ev, polys, q, dq, h)
                times[name] = min(times.get(name, np.inf), time.process_time() - c0)
            same = same and values["old"] == values["new"]
            sizes = ", ".join(f"{m} {p.vertices.shape[0]} v / {p.normals.shape[0]} f"
                              for m, p in polys.items())
            print(f"c{i} t_h {h:4.2f} s: m1-m3 CPU {times['old']:.2f} -> {times['new']:.2f} s "
                  f"({times['old'] / max(times['new'], 1e-9):.1f}x; best of 2), values "
                  f"{'equal' if values['old'] == values['new'] else 'DIFFERENT'}; models "
                  f"{t_models:.1f} s ({sizes})")
    return 0 if same else 1


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--configs", type=int, nargs="+", default=[0])
    ap.add_argument("--horizons", type=float, nargs="+",
                    default=list(TRUTH_HORIZONS))
    ap.add_argument("--semantics", default="admissible")
    ap.add_argument("--truths", type=Path, default=None)
    ap.add_argument("--split", action="store_true")
    ap.add_argument("--set", nargs="*", default=[], help="TruthSettings field=value")
    ap.add_argument("--eval-dir", type=Path, default=None)
    ap.add_argument("--m123", action="store_true",
                    help="time a task's m1-m3 (every model) against session 8's way")
    ap.add_argument("--continue-rounds", type=int, default=0,
                    help="continue cached truths (--truths) by up to this many rounds")
    args = ap.parse_args()
    if args.eval_dir is not None:
        return eval_split(args.eval_dir)
    if args.continue_rounds:
        if args.truths is None:
            ap.error("--continue-rounds needs --truths CACHE")
        return continue_rounds(args.truths, args.configs, args.horizons, args.semantics,
                               args.continue_rounds)
    if args.m123:
        return m123_split(args.configs, args.horizons)
    changes = {}
    for kv in args.set:
        k, v = kv.split("=", 1)
        changes[k] = type(getattr(TruthSettings(), k))(float(v) if "." in v else int(v))
    sp = install_split() if args.split else None
    robot = RobotModel.panda()
    solver = TruthSolver(robot, TruthSettings().replace(**changes))
    c_all = time.process_time()
    cmp: dict[float, list[np.ndarray]] = defaultdict(list)
    vr: dict[float, list[float]] = defaultdict(list)
    for i in args.configs:
        q, dq = sample_state(robot, 0, i, 0.0)
        for h in args.horizons:
            seed = truth_seed(0, i, h, args.horizons)
            c0 = time.process_time()
            lin = truth_module.linear_start(robot, q, dq, h)   # looked up: split wraps it
            t = solver.solve(q, dq, h, args.semantics, linear=lin, seed=seed)
            cpu = time.process_time() - c0
            line = (f"c{i} t_h {h:5.2f} s: {t.status} vol {t.volume * 1e3:9.4f} L  "
                    f"cpu {cpu:6.1f} s"
                    f"  rollouts {t.rollouts:6d} solves {t.solves:4d}  gain "
                    f"{t.last_round_gain_mm:6.2f} mm spread {t.restart_spread_mm:6.2f} mm")
            path = None if args.truths is None else (
                args.truths / f"truth-{args.semantics}-c{i}-h{float(h)}.npz")
            if path is not None and not path.is_file():   # a --truth-cache directory: the
                # truth of the default settings (what --set changes is compared against it)
                path = truth_cache_path(args.truths, q, dq, h, args.semantics, seed,
                                        TruthSettings())
            if path is not None and path.is_file():
                old = GroundTruth.load(path)
                if old.ok and t.ok and np.allclose(old.directions, t.directions):
                    dmm = (t.support_values - old.support_values) * 1e3
                    cmp[h].append(dmm)
                    vr[h].append(t.volume / old.volume)
                    same = (np.array_equal(t.support_values, old.support_values)
                            and np.array_equal(t.support_points, old.support_points))
                    line += (f"  vs cached: median {np.median(dmm):+.3f} worst {dmm.min():+.2f} "
                             f"best {dmm.max():+.2f} mm, vol x{t.volume / old.volume:.4f} "
                             f"{'bit-identical' if same else 'DIFFERENT'} "
                             f"(cached cpu {old.cpu_s:.1f} s)")
            print(line, flush=True)
    total = time.process_time() - c_all
    print(f"total CPU {total:.1f} s")
    if cmp:
        print("\nsupport change new - cached (mm), pooled over configurations, per horizon:")
        for h in sorted(cmp):
            d = np.concatenate(cmp[h])
            print(f"  t_h {h:5.2f}: median {np.median(d):+.3f}  worst {d.min():+.2f}  "
                  f"5th pct {np.percentile(d, 5):+.3f}  best {d.max():+.2f}  "
                  f"volume ratio {min(vr[h]):.4f}-{max(vr[h]):.4f}")
    if sp is not None:
        sp.report(total)
    return 0


def continue_rounds(cache: Path, configs: list[int], horizons: list[float], semantics: str,
                    rounds: int) -> int:
    """Each cached truth continued round by round (TruthSolver.refine), its gains printed."""
    robot = RobotModel.panda()
    solver = TruthSolver(robot)
    for i in configs:
        q, dq = sample_state(robot, 0, i, 0.0)
        for h in horizons:
            path = truth_cache_path(cache, q, dq, h, semantics, truth_seed(0, i, h, horizons),
                                    TruthSettings())
            if not path.is_file():
                print(f"c{i} t_h {h:4.2f} s: no cached truth ({path.name})")
                continue
            t = GroundTruth.load(path)
            print(f"c{i} t_h {h:4.2f} s: cached vol {t.volume * 1e3:9.3f} L, last round gain "
                  f"max {t.last_round_gain_mm:7.2f} / median {t.last_round_gain_median_mm:6.2f} "
                  f"mm, cpu {t.cpu_s:6.1f} s", flush=True)
            base = t
            for r in range(1, rounds + 1):
                c0 = time.process_time()
                nxt = solver.refine(t, q, dq, 1)
                if nxt is t:
                    print(f"    converged (last round < 0.1 mm): no round {r}")
                    break
                dmm = (nxt.support_values - base.support_values) * 1e3
                print(f"    round +{r}: gain max {nxt.last_round_gain_mm:7.2f} / median "
                      f"{nxt.last_round_gain_median_mm:6.2f} mm, vol {nxt.volume * 1e3:9.3f} L "
                      f"(x{nxt.volume / base.volume:.4f}; support vs cached median "
                      f"{np.median(dmm):+.2f} max {dmm.max():+.1f} mm), cpu "
                      f"{time.process_time() - c0:5.1f} s", flush=True)
                t = nxt
    return 0


def eval_split(out_dir: Path) -> int:
    """The time split of an ``evaluate --truth`` output directory (truth_results.json)."""
    import json
    res = json.loads((out_dir / "truth_results.json").read_text())
    truths, samples = res["truths"], res["samples"]
    horizons = sorted({t["horizon"] for t in truths})
    models = list(dict.fromkeys(r["model"] for r in samples))
    n_cfg = len({t["config"] for t in truths})
    print(f"{out_dir}: {n_cfg} configurations, {res['workers']} workers, wall "
          f"{res['wall_time_s']:.1f} s")
    print(f"{'t_h':>6s} {'truth cpu s':>12s} " + " ".join(f"{m + ' s':>12s}" for m in models))
    tot = defaultdict(float)
    for h in horizons:
        tc = sum(t["cpu_s"] for t in truths if t["horizon"] == h)
        ms = {m: sum((r["compute_ms"] or 0.0) for r in samples
                     if r["horizon"] == h and r["model"] == m) / 1e3 for m in models}
        tot["truth"] += tc
        for m in models:
            tot[m] += ms[m]
        print(f"{h:6.2f} {tc:12.1f} " + " ".join(f"{ms[m]:12.1f}" for m in models))
    whole = sum(tot.values())
    print(f"{'all':>6s} {tot['truth']:12.1f} " + " ".join(f"{tot[m]:12.1f}" for m in models))
    print("shares of truth + models: " + ", ".join(
        f"{k} {100 * v / whole:.0f}%" for k, v in tot.items()))
    # the same task times (truth wall + the models' compute times) scheduled both ways on the
    # run's workers: whole configurations in index order (the scheduler before session 6) and
    # (configuration, horizon) tasks longest horizon first (evaluate --truth now)
    task = defaultdict(float)
    for t in truths:
        task[(t["config"], t["horizon"])] += t["compute_s"]
    for r in samples:
        task[(r["config"], r["horizon"])] += (r["compute_ms"] or 0.0) / 1e3
    W = max(1, int(res["workers"]))
    per_cfg = defaultdict(float)
    for (c, _), v in task.items():
        per_cfg[c] += v
    by_cfg = [per_cfg[c] for c in sorted(per_cfg)]
    longest = [task[k] for k in sorted(task, key=lambda k: (-k[1], k[0]))]
    print(f"task times scheduled on {W} worker(s): whole configurations in order "
          f"{_makespan(by_cfg, W):.1f} s, tasks longest first {_makespan(longest, W):.1f} s "
          f"(serial sum {sum(longest):.1f} s)")
    if all("task_wall_s" in t for t in truths):
        pool_split(res)
    return 0


def pool_split(res: dict) -> None:
    """The run's wall time per worker (the task fields of truth_results.json): start-up (the
    process's spawn and imports, then its evaluator's set-up: worker_setup_s), tasks (split
    into computed truths, models and the rest: loading cached truths, m1-m3, metrics) and idle
    (between tasks and after its last one, waiting for the others)."""
    truths, samples = res["truths"], res["samples"]
    wall, t_run = res["wall_time_s"], res.get("started", 0.0)
    model_s: dict = defaultdict(float)
    for r in samples:
        model_s[(r["config"], r["horizon"])] += (r["compute_ms"] or 0.0) / 1e3
    by_worker: dict = defaultdict(list)
    for t in truths:
        by_worker[t["worker"]].append(t)
    print(f"per worker (wall s of the run's {wall:.1f} s): start-up (of it the evaluator's "
          f"set-up), tasks = computed truths + models + rest, idle; the tasks' CPU s")
    tot: dict = defaultdict(float)
    for w, ts in sorted(by_worker.items(), key=lambda kv: min(t["task_start"] for t in kv[1])):
        setup = ts[0]["worker_setup_s"]
        first = min(t["task_start"] for t in ts) - t_run if t_run else setup
        busy = sum(t["task_wall_s"] for t in ts)
        tr = sum(t["compute_s"] for t in ts if not t.get("truth_cached", False))
        mo = sum(model_s[(t["config"], t["horizon"])] for t in ts)
        last = max(t["task_start"] + t["task_wall_s"] for t in ts) - t_run if t_run else busy
        idle = wall - first - busy
        for k, v in (("start", first), ("setup", setup), ("busy", busy), ("truth", tr),
                     ("models", mo), ("idle", idle), ("cpu", sum(t["task_cpu_s"] for t in ts))):
            tot[k] += v
        print(f"  worker {w}: {len(ts):3d} tasks, start-up {first:6.1f} ({setup:.1f}), tasks "
              f"{busy:8.1f} = "
              f"truths {tr:8.1f} + models {mo:8.1f} + rest {busy - tr - mo:7.1f}, idle "
              f"{idle:7.1f} (last task ends at {last:.1f} s); CPU "
              f"{sum(t['task_cpu_s'] for t in ts):8.1f}")
    W = max(1, len(by_worker))
    print(f"  all: start-up {tot['start']:.1f} (set-up {tot['setup']:.1f}), truths "
          f"{tot['truth']:.1f}, models {tot['models']:.1f}, rest "
          f"{tot['busy'] - tot['truth'] - tot['models']:.1f}, idle "
          f"{tot['idle']:.1f} worker-s ({100 * tot['idle'] / (W * wall):.0f}% of {W} x wall); "
          f"task CPU / task wall {tot['cpu'] / max(tot['busy'], 1e-9):.2f} (below 1: the "
          f"machine's load)")


def _makespan(durations: list[float], workers: int) -> float:
    """The finish time of ``durations`` handed in order to the first free of ``workers``."""
    free = [0.0] * workers
    for d in durations:
        k = free.index(min(free))
        free[k] += d
    return max(free)


if __name__ == "__main__":
    raise SystemExit(main())
