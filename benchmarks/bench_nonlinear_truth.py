#!/usr/bin/env python3
"""Benchmark: ``model: nonlinear`` against cached ``admissible`` ground truths, per knob setting.

    PYTHONPATH=. python benchmarks/bench_nonlinear_truth.py (--truths DIR | --cache DIR)
        [--horizons 0.25 0.5] [--configs 0 1 2] [--settings default fast ...] [--profile N]

``--truths DIR`` holds GroundTruth.save files named ``truth-admissible-c<i>-h<t_h>.npz`` and
``states.json`` ({"<i>": {"q": [...], "dq": [...]}}); ``--cache DIR`` is the truth cache of
``reachable-space evaluate --truth --semantics admissible --truth-cache DIR`` (seed 0, at rest,
default TruthSettings: configuration i is ``sample_state(robot, 0, i)``, its file
``truth_cache_path``), read in place. For every truth found and every setting of ``SETTINGS``
(NonlinearSettings: directions m, SQP iterations, extra directions and their steps, neighbour
exchange, the convergence threshold, the model step dt_model) it
prints coverage (share of truth points within 1 mm of the polytope), hausdorff_out_mm,
volume_ratio and the cold compute time (CPU ms, time.process_time), then per setting and
horizon the issue's summary: mean coverage, median hausdorff_out, median volume ratio,
median ms. Metrics: evaluation.metrics.truth_metrics (the same as ``evaluate --truth``).
``--profile N``: the first polytope of each setting also runs under cProfile and its N most
expensive functions (own time) are printed, with the shares of the rollout kernel, the LPs and
the hull (where the time goes).
"""
from __future__ import annotations

import argparse
import cProfile
import json
import pstats
import time
from pathlib import Path

import numpy as np

from reachable_space_ros.core import ReachableSpaceOptions, RobotModel, StateEvaluator
from reachable_space_ros.core.nonlinear import (
    NONLINEAR_PRESETS,
    NonlinearModel,
    NonlinearSettings,
)
from reachable_space_ros.evaluation.evaluate import sample_state
from reachable_space_ros.evaluation.metrics import COVERAGE_SLACK, distance_to_set, truth_metrics
from reachable_space_ros.evaluation.truth import GroundTruth, TruthSettings
from reachable_space_ros.evaluation.truth_run import truth_cache_path, truth_seed

SETTINGS = {
    "default": NONLINEAR_PRESETS["default"],
    "accurate": NONLINEAR_PRESETS["accurate"],
    "fast": NONLINEAR_PRESETS["fast"],
    "no-corners": NonlinearSettings(corner_starts=False),
    "extra-it=10": NonlinearSettings(extra_iterations=10),
    "extra-it=30": NonlinearSettings(extra_iterations=30),
    "no-facet": NonlinearSettings(facet_rounds=0),
    "facet=1 it=10": NonlinearSettings(facet_rounds=1, facet_iterations=10),
    "facet=3": NonlinearSettings(facet_rounds=3, facet_iterations=10),
    "facet=2 it=5": NonlinearSettings(facet_rounds=2, facet_iterations=5),
    "facet=1 it=3": NonlinearSettings(facet_rounds=1, facet_iterations=3),
    "facet=2 angle=6": NonlinearSettings(facet_rounds=2, facet_iterations=10, facet_angle=6.0),
    "no-exchange": NonlinearSettings(exchange_rounds=0),
    "m=20 it=20": NonlinearSettings(directions=20, iterations=20),
    "extra=100": NonlinearSettings(extra_directions=100),
    "dt_model=10ms": NonlinearSettings(model_dt=0.01),
    "second-starts": NonlinearSettings(second_starts=200),
    "second-starts/50": NonlinearSettings(second_starts=200, second_directions=50),
    "second-starts/25": NonlinearSettings(second_starts=200, second_directions=25),
    "accurate+second-starts": NonlinearSettings(facet_rounds=2, facet_iterations=10,
                                                second_starts=200),
    "light": NonlinearSettings(directions=20, iterations=15, extra_directions=100,
                               extra_iterations=4, exchange_rounds=1),
}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    src = ap.add_mutually_exclusive_group(required=True)
    src.add_argument("--truths", type=Path, help="directory of named truths and states.json")
    src.add_argument("--cache", type=Path,
                     help="truth cache of evaluate --truth (seed 0, at rest, default settings)")
    ap.add_argument("--horizons", type=float, nargs="+", default=[0.25, 0.5, 1.0])
    ap.add_argument("--configs", type=int, nargs="+", default=[0, 1, 2])
    ap.add_argument("--settings", nargs="+", default=["default"], choices=sorted(SETTINGS))
    ap.add_argument("--profile", type=int, default=0, metavar="N",
                    help="profile the first polytope of each setting, print its N top functions")
    ap.add_argument("--diagnose", action="store_true",
                    help="per polytope, where the truth points outside it come from (below)")
    args = ap.parse_args()
    profiled: set[str] = set()
    robot = RobotModel.panda()
    ev = StateEvaluator(robot)
    states = (json.loads((args.truths / "states.json").read_text()) if args.truths else {})
    rows: dict[tuple[str, float], list[tuple[float, float, float, float]]] = {}
    print(f"{'setting':10s} {'cfg':>3s} {'t_h':>5s} {'coverage':>9s} {'h_out mm':>9s} "
          f"{'vol ratio':>9s} {'cpu ms':>9s}")
    for h in args.horizons:
        for c in args.configs:
            if args.cache is not None:
                q, dq = sample_state(robot, 0, c, 0.0)
                path = truth_cache_path(args.cache, q, dq, float(h), "admissible",
                                        truth_seed(0, c, float(h)), TruthSettings())
                if not path.is_file():
                    continue
            else:
                path = args.truths / f"truth-admissible-c{c}-h{float(h)}.npz"
                if not path.is_file() or str(c) not in states:
                    continue
                q = np.asarray(states[str(c)]["q"], float)
                dq = np.asarray(states[str(c)]["dq"], float)
            truth = GroundTruth.load(path)
            tau_d = ev.evaluate(q, dq).tau_d
            opts = ReachableSpaceOptions(horizon=h, time_limit=None)
            for name in args.settings:
                model = NonlinearModel(robot, SETTINGS[name])
                if args.profile > 0 and name not in profiled:
                    profiled.add(name)
                    _profile(model, q, dq, tau_d, robot.tip_frame, opts, args.profile,
                             f"{name} config {c} t_h {h:g} s")
                t0 = time.process_time()
                poly = model.compute(q, dq, tau_d, robot.tip_frame, opts)
                ms = (time.process_time() - t0) * 1e3
                m = truth_metrics(poly if poly.ok else None, truth.points, truth.hull)
                hout = np.nan if m.hausdorff_out_mm is None else m.hausdorff_out_mm
                vr = np.nan if m.volume_ratio is None else m.volume_ratio
                rows.setdefault((name, h), []).append((m.coverage, hout, vr, ms))
                print(f"{name:10s} {c:3d} {h:5.2f} {m.coverage:9.3f} {hout:9.1f} {vr:9.3f} "
                      f"{ms:9.0f}", flush=True)
                if args.diagnose and poly.ok:
                    print("    " + _diagnose(poly, truth, model.stepped_back), flush=True)
    print("\nsummary (issue's targets: coverage >= 0.95, h_out <= 10 mm, volume ratio in "
          "[0.85, 1], cost <= 25 ms at 0.5 s", end="")
    print("; cpu ratio: the summed CPU against the first setting's on the same polytopes)")
    print(f"{'setting':10s} {'t_h':>5s} {'n':>3s} {'coverage':>9s} {'h_out mm':>9s} "
          f"{'vol ratio':>9s} {'cpu ms':>9s} {'cpu ratio':>9s}")
    first = args.settings[0]
    for (name, h), r in sorted(rows.items(), key=lambda kv: (kv[0][1],
                                                              args.settings.index(kv[0][0]))):
        a = np.array(r)
        ref = np.array(rows.get((first, h), r))
        k = min(len(a), len(ref))
        ratio = a[:k, 3].sum() / max(ref[:k, 3].sum(), 1e-9)
        print(f"{name:10s} {h:5.2f} {a.shape[0]:3d} {a[:, 0].mean():9.3f} "
              f"{np.nanmedian(a[:, 1]):9.1f} {np.nanmedian(a[:, 2]):9.3f} "
              f"{np.median(a[:, 3]):9.0f} {ratio:9.2f}")


def _diagnose(poly, truth: GroundTruth, stepped_back: int) -> str:
    """Where the truth points outside the polytope P (by more than the 1 mm slack) come from:
    interior samples, or support points p_j of direction d_j that are (b) short in their own
    direction, h_T(d_j) - h_P(d_j) > 1 mm (the SQP's value below the truth's: local optimum or
    too few steps), or (a) within 1 mm of it there but outside another facet of P (a direction
    between the fixed ones, never asked); (c) torques that fell back at the reference step.
    """
    out = distance_to_set(truth.points, poly)
    ns = truth.support_points.shape[0]
    so, io = out[:ns], out[ns:]
    V = np.asarray(poly.vertices, float)
    short = truth.support_values - (truth.directions @ V.T).max(axis=1)
    bad = so > COVERAGE_SLACK
    b = bad & (short > COVERAGE_SLACK)
    a = bad & ~b
    normals = np.asarray(poly.normals, float)
    viol = truth.support_points[a] @ normals.T - np.asarray(poly.offsets, float)
    ang = np.degrees(np.arccos(np.clip(np.einsum(
        "kd,kd->k", truth.directions[a], normals[viol.argmax(axis=1)]), -1.0, 1.0)))

    def q(x: np.ndarray) -> str:
        return f"{1e3 * np.median(x):.1f}/{1e3 * x.max():.1f}" if x.size else "-"
    return (f"outside: support {bad.sum()}/{ns} = (b) own direction short {b.sum()} "
            f"[out mm median/max {q(so[b])}] + (a) another facet {a.sum()} [{q(so[a])}, "
            f"{np.median(ang) if ang.size else 0:.0f} deg off]; interior "
            f"{(io > COVERAGE_SLACK).sum()}/{io.size}; (c) stepped back {stepped_back}")


#: Where the time goes: (label, substring of the profiled function's name).
_SPLIT = (("rollout kernel", "_rollout.simulate"), ("LP solve (C)", "maximize_into"),
          ("LP set-up + Python", "_lp_step"), ("LP set-up + Python", "lp_backends"),
          ("hull", "hull.py"), ("linearisation (Python)", "_linearise"),
          ("linearisation (Python)", "_rows"), ("linearisation (Python)", "residuals"))


def _profile(model, q, dq, tau_d, frame, opts, top: int, what: str) -> None:
    """One cold polytope under cProfile: its ``top`` functions by own time and the split."""
    model.reset_warm_start()
    prof = cProfile.Profile()
    prof.enable()
    model.compute(q, dq, tau_d, frame, opts)
    prof.disable()
    st = pstats.Stats(prof)
    raw: dict = st.stats   # {(file, line, function): (cc, nc, own, cum, callers)}
    total = sum(v[2] for v in raw.values()) or 1.0
    split: dict[str, float] = {}
    for (file, _, func), v in raw.items():
        key = f"{file}:{func}"
        label = next((lab for lab, sub in _SPLIT if sub in key), "other")
        split[label] = split.get(label, 0.0) + v[2]
    print(f"\nprofile of {what} (own time, {total:.2f} s under cProfile):")
    for label, t in sorted(split.items(), key=lambda kv: -kv[1]):
        print(f"  {label:24s} {100 * t / total:5.1f} %")
    st.sort_stats("tottime").print_stats(top)
    model.reset_warm_start()


if __name__ == "__main__":
    main()
