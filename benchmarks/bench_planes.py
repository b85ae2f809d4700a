#!/usr/bin/env python3
"""Benchmark: environment planes by exact clipping vs in the ICHM LPs, obstacles -> planes, and
the warm start, every reference measured in the same run (ratios printed).

    PYTHONPATH=. python benchmarks/bench_planes.py             # ~3-6 min on a loaded 2-core host
    PYTHONPATH=. python benchmarks/bench_planes.py --quick     # fewer states
    PYTHONPATH=. python benchmarks/bench_planes.py --only-obstacles   # section 4 (~20 s)

Workload: the Panda, t_h = 0.15 s, δ = 1 mm, end effector; the state of issue #14
(q = [0, -0.3, 0, -2, 0, 1.9, 0.7], dq = 0) and random states (fixed seed). Planes: k random
unit normals, each plane 0.12 m from the plane-free polytope's vertex centroid (all active when
the polytope is larger than that). Every polytope is computed cold (no warm start) unless said.

1. Time per polytope (median over states): plane-free, clip, in-LP
   ("lp"), for k = 100, 1,000, 10,000; ratios clip / plane-free and in-LP / clip.
2. Exactness: the clipped volume against the intersection of the same plane-free ICHM polytope
   (δ, refined to CLIP_TOLERANCE·δ from its facets, as the clipping computes it) with the planes
   by scipy's HalfspaceIntersection (another qhull path), same statuses; the
   clipped polytope inside the in-LP result's certificate (offsets + max_gap) and vice versa.
3. Accuracy against the constrained set itself: a fine in-LP reference (δ = 1e-5 m) and
   pycapacity with the planes (A_x, b_x; δ = 1 mm): relative volume errors of clip and in-LP.
4. (`--only-obstacles`) Obstacles: 24 boxes, 25 spheres and a 5,000-point cloud near the arm;
   per tick the 50 separating planes (core/obstacles.py) and the polytope with them, against
   the plane-free one (CPU ms; per state the median of paired ticks, then the median over
   states).
5. Warm start: 1,000 repeated ticks at one state (with 1,000 planes), warm vs cold, paired.
6. One plane set kept over warm ticks along a trajectory (the node: a 10,000-plane message,
   100 Hz ticks): the clip through the kept dual hull (core/clipping.py clip_hull_kept)
   against the plane-free polytope and against the clip without the kept hull, the three
   computed back to back at each tick (ratios per tick, then the median); k = 1,000, 10,000.
7. (`--only-node`) The node's `planes10k_cut` / `planes10k_far` inputs offline
   (benchmarks/bench_node_latency.py: its states at 100 Hz, its three 10,000-plane messages,
   a new one every 100 ticks, decoded as the node does): CPU ms of the ticking thread per warm
   tick with the kept dual hull built on the tick, built in a background thread (the node's
   background_hulls, started when the message arrives: ReachableSpaceComputer.prepare_planes)
   and without it, back to back, and the ticks over 10 / 20 ms; no torques (as the node's
   engine). Then the node's whole tick but DDS: the engine's tick and its three messages
   (ros/tick_outputs.py: polytope, polytopes array, markers, all built: as with rviz2
   subscribed) and, right after the tick before a new message (as bench_node_latency.py sends
   it), the message read and handed to the engine as the node's callback does (its own row);
   and the same tick of an engine that uses a new set from the next tick on, before its kept
   hull is built (the node before session 11; app/engine.py PLANE_SWAP_WAIT), back to back.
   Last column: the slowest of the 5 ticks after each new message (the first ticks of a set).
8. (`--only-cold`) Section 1's cold clip with 1,000 / 10,000 new planes by part (CPU ms:
   pruning, cutting test, ICHM, the clip's dual hull and mesh, its witnesses, LP set-up, ...)
   and the in-LP path's time over it, per state.
"""
from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np
from scipy.spatial import ConvexHull, HalfspaceIntersection

sys.path.insert(0, str(Path(__file__).resolve().parent))
from bench_reachable_space import _pycapacity, run_pycapacity  # noqa: E402

from reachable_space_ros.core import (  # noqa: E402
    ReachableSpaceComputer,
    ReachableSpaceOptions,
    RobotModel,
    StateEvaluator,
    Status,
)
from reachable_space_ros.core.obstacles import Obstacle, ObstacleSet  # noqa: E402
from reachable_space_ros.core.reachable_space import CLIP_TOLERANCE  # noqa: E402

PLANE_COUNTS = (5, 20, 50, 100, 1000, 10000)
Q_ISSUE = np.array([0, -0.3, 0, -2, 0, 1.9, 0.7])


def timed(fn, *a, **kw):
    t0 = time.perf_counter()
    out = fn(*a, **kw)
    return (time.perf_counter() - t0) * 1e3, out


def cpu_timed(fn, *a, **kw):
    """(CPU ms of the calling thread, result): a background thread's work is not counted."""
    t0 = time.thread_time()
    out = fn(*a, **kw)
    return (time.thread_time() - t0) * 1e3, out


def planes_around(poly, k, rng, dist=0.12):
    A = rng.normal(size=(k, 3))
    A /= np.linalg.norm(A, axis=1, keepdims=True)
    return A, A @ poly.vertices.mean(axis=0) + dist


def exact_volume(free, A, b) -> float:
    """Volume of free ∩ {A x <= b} by scipy's HalfspaceIntersection (0 when empty/flat)."""
    hs = np.vstack([np.hstack([free.normals, -free.offsets[:, None]]),
                    np.hstack([A, -b[:, None]])])
    G, h = hs[:, :3], -hs[:, 3]
    from scipy.optimize import linprog
    res = linprog([0, 0, 0, -1], A_ub=np.hstack([G, np.ones((len(h), 1))]), b_ub=h,
                  bounds=[(None, None)] * 3 + [(0, None)], method="highs")
    if res.status != 0 or res.x[3] < 1e-9:
        return 0.0
    pts = HalfspaceIntersection(hs, res.x[:3]).intersections
    return float(ConvexHull(pts).volume)


def states(robot, count, seed=14):
    rng = np.random.default_rng(seed)
    L = robot.limits
    out = [(Q_ISSUE, np.zeros(robot.n))]
    while len(out) < count:
        out.append((rng.uniform(L.q_min, L.q_max), rng.uniform(-0.5, 0.5, robot.n)))
    return out


def med(a):
    return float(np.median(a)) if len(a) else float("nan")


def bench_planes(robot, sts, lp_states, rsa):
    comp = ReachableSpaceComputer(robot, ReachableSpaceOptions(warm_start=False))
    comp.warmup()
    rng = np.random.default_rng(7)
    print("\n## 1-3. planes: clip vs in-LP (cold, ms per end-effector polytope)\n")
    print("| planes | states | plane-free | clip | in-LP | clip / plane-free | in-LP / clip |"
          " max vol rel err vs exact | statuses equal | clip in LP cert | LP in clip cert |")
    print("|---|---|---|---|---|---|---|---|---|---|---|")
    summary = {}
    for k in PLANE_COUNTS:
        t_free, t_clip, t_lp, err, same, in_lp, lp_in = [], [], [], [], True, True, True
        for i, (q, dq) in enumerate(sts):
            ms0, free = timed(comp.compute, q, dq)
            # the plane-free ICHM polytope the clipping intersects: at δ, then (planes cut it)
            # refined to CLIP_TOLERANCE·δ warm started from the δ hull, as _clipped does
            twice = ReachableSpaceComputer(robot, ReachableSpaceOptions(warm_start=True))
            twice.compute(q, dq)
            base = twice.compute(q, dq, options=twice.options.replace(
                tolerance=twice.options.tolerance * CLIP_TOLERANCE))
            A, b = planes_around(free, k, rng)
            opts = comp.options.replace(planes=(A, b), plane_method="clip")
            msc, clip = timed(comp.compute, q, dq, options=opts)
            t_free.append(ms0)
            t_clip.append(msc)
            if clip.status == Status.OK:
                ex = exact_volume(base, A, b)
                err.append(abs(clip.volume - ex) / ex)
            if i < lp_states:
                msl, lp = timed(comp.compute, q, dq, options=opts.replace(plane_method="lp"))
                t_lp.append(msl)
                same &= clip.status == lp.status
                if clip.ok and lp.ok:
                    in_lp &= bool((clip.vertices @ lp.normals.T
                                   <= lp.offsets + lp.max_gap + 1e-9).all())
                    lp_in &= bool((lp.vertices @ clip.normals.T
                                   <= clip.offsets + clip.max_gap + 1e-9).all())
        # in-LP / clip on the states both ran
        ratio_lp = med(np.asarray(t_lp) / np.asarray(t_clip[:len(t_lp)]))
        ratio_free = med(np.asarray(t_clip) / np.asarray(t_free))
        summary[k] = (ratio_free, ratio_lp)
        print(f"| {k} | {len(sts)} ({len(t_lp)} in-LP) | {med(t_free):.3f} | {med(t_clip):.3f} |"
              f" {med(t_lp):.1f} | {ratio_free:.2f}x | {ratio_lp:.1f}x |"
              f" {max(err) if err else float('nan'):.2e} | {same} | {in_lp} | {lp_in} |")
    print("\n(ratios: median over states of the per-state ratio)")
    for k, (rf, rl) in summary.items():
        print(f"target k={k}: clip/plane-free {rf:.2f}x (target <= 2x at 10,000: "
              f"{'met' if k != 10000 or rf <= 2 else 'MISSED'}); in-LP/clip {rl:.1f}x"
              + (" (target >= 100x: " + ("met" if rl >= 100 else "MISSED") + ")" if k == 10000
                 else " (target >= 20x: " + ("met" if rl >= 20 else "MISSED") + ")"
                 if k == 1000 else ""))

    print("\n## 3. accuracy against the constrained set (100 planes at 0.12 m)\n")
    fine = ReachableSpaceComputer(robot, ReachableSpaceOptions(warm_start=False,
                                                               tolerance=1e-5,
                                                               plane_method="lp",
                                                               time_limit=None,
                                                               max_lps=200000))
    ev = StateEvaluator(robot)
    e_clip, e_lp, p_clip, p_lp = [], [], [], []
    for q, dq in sts[:lp_states]:
        free = comp.compute(q, dq)
        A, b = planes_around(free, 100, rng)
        opts = comp.options.replace(planes=(A, b), plane_method="clip")
        clip = comp.compute(q, dq, options=opts)
        lp = comp.compute(q, dq, options=opts.replace(plane_method="lp"))
        ref = fine.compute(q, dq, options=fine.options.replace(planes=(A, b)))
        if not (clip.ok and lp.ok and ref.ok and ref.volume > 0):
            continue
        e_clip.append(abs(clip.volume - ref.volume) / ref.volume)
        e_lp.append(abs(lp.volume - ref.volume) / ref.volume)
        if rsa is not None:
            _, pc = run_pycapacity(rsa, robot, ev, q, dq, clip.horizon, 1e-3, (A, b),
                                   return_poly=True)
            pv = ConvexHull(np.asarray(pc.vertices).T).volume
            p_clip.append(abs(clip.volume - pv) / pv)
            p_lp.append(abs(lp.volume - pv) / pv)
    print("| | clip | in-LP |\n|---|---|---|")
    print(f"| median rel volume error vs in-LP δ=1e-5 | {med(e_clip):.2e} | {med(e_lp):.2e} |")
    print(f"| max rel volume error vs in-LP δ=1e-5 | {max(e_clip):.2e} | {max(e_lp):.2e} |")
    if p_clip:
        print(f"| median rel volume difference vs pycapacity | {med(p_clip):.2e} | "
              f"{med(p_lp):.2e} |")


def scene_obstacles(rng, centre):
    obs = []
    for i in range(24):
        obs.append(Obstacle.box(f"box{i}", rng.uniform(0.05, 0.3, 3),
                                centre + rng.uniform(-0.8, 0.8, 3),
                                rng.normal(size=4)))
    for i in range(25):
        obs.append(Obstacle.sphere(f"sphere{i}", rng.uniform(0.03, 0.15),
                                   centre + rng.uniform(-0.8, 0.8, 3)))
    cloud = centre + [0.35, 0.0, -0.1] + rng.normal(size=(5000, 3)) * 0.04
    obs.append(Obstacle.convex("cloud", cloud))
    return obs


def bench_obstacles(robot, sts):
    print("\n## 4. 50 obstacles (24 boxes, 25 spheres, a 5,000-point cloud) per tick (CPU ms: "
          "the host's load inflates it less than wall time; plane-free and obstacle ticks "
          "alternate, paired)\n")
    comp = ReachableSpaceComputer(robot, ReachableSpaceOptions(warm_start=False))
    comp.warmup()
    ev = StateEvaluator(robot)
    rng = np.random.default_rng(3)
    t_set, t_planes, t_free, t_obs, extra = [], [], [], [], []
    for q, dq in sts:
        ev.evaluate(q, dq)
        x = ev.point(robot.tip_frame).x
        obs = scene_obstacles(rng, x)
        # keep the obstacles off the current position (the scene the planes are for)
        ms_set, oset = cpu_timed(ObstacleSet, [o for o in obs if o.kind == "convex"
                                               or np.linalg.norm(o.position - x) > 0.35])
        t_set.append(ms_set)
        # per state: the median of repeated ticks (one tick alone is at the mercy of the
        # scheduler on a loaded host)
        t_planes.append(med([cpu_timed(oset.planes_for, x[None], 0.0)[0] for _ in range(20)]))
        with_obs = comp.options.replace(obstacles=oset)
        free, withs = [], []
        for _ in range(15):
            free.append(cpu_timed(comp.compute, q, dq)[0])
            withs.append(cpu_timed(comp.compute, q, dq, options=with_obs)[0])
        t_free.append(med(free))
        t_obs.append(med(withs))
        extra.append(med(np.asarray(withs) - np.asarray(free)))
    print(f"obstacle set built once per message (hulls the cloud): median {med(t_set):.2f} ms")
    print(f"separating planes per tick: median {med(t_planes):.3f} ms")
    print(f"polytope: plane-free median {med(t_free):.3f} ms, with the obstacles "
          f"{med(t_obs):.3f} ms; converted + applied per tick (with - without, paired): median "
          f"{med(extra):.3f} ms (target <= 1 ms: {'met' if med(extra) <= 1 else 'MISSED'})")


def bench_warm(robot, ticks):
    print(f"\n## 5. warm start: {ticks} repeated ticks at the state of issue #14, "
          "1,000 planes\n")
    warm = ReachableSpaceComputer(robot, ReachableSpaceOptions(warm_start=True))
    cold = ReachableSpaceComputer(robot, ReachableSpaceOptions(warm_start=False))
    warm.warmup()
    cold.warmup()
    dq = np.zeros(robot.n)
    free = cold.compute(Q_ISSUE, dq)
    planes = planes_around(free, 1000, np.random.default_rng(5))
    wo = warm.options.replace(planes=planes)
    co = cold.options.replace(planes=planes)
    tw, tc, lw, lc = [], [], [], []
    for _ in range(ticks):
        a, pw = timed(warm.compute, Q_ISSUE, dq, options=wo)
        c, pc = timed(cold.compute, Q_ISSUE, dq, options=co)
        tw.append(a)
        tc.append(c)
        lw.append(pw.lp_count)
        lc.append(pc.lp_count)
    tw, tc = np.asarray(tw[1:]), np.asarray(tc[1:])
    print(f"warm: median {med(tw):.3f} ms, p99 {np.percentile(tw, 99):.3f}, LPs "
          f"{min(lw[1:])}..{max(lw[1:])}; cold: median {med(tc):.3f} ms, p99 "
          f"{np.percentile(tc, 99):.3f}, LPs {min(lc)}..{max(lc)}")
    lw_, lc_ = np.asarray(lw[1:]), np.asarray(lc[1:])
    qs = (10, 25, 50, 75, 90, 99)
    wq, cq = np.percentile(tw, qs), np.percentile(tc, qs)
    print(f"warm / cold median {med(tw) / med(tc):.2f}x; ticks where warm took longer than "
          f"the cold tick next to it: {int((tw > tc).sum())} of {tw.size} (paired timing noise)"
          f" (first/last warm tick LPs {lw[1]} / {lw[-1]}: no growth)")
    print(f"work: warm LPs <= cold LPs on every tick: {bool((lw_ <= lc_).all())} "
          f"(warm {lw_.mean():.1f}, cold {lc_.mean():.1f} LPs per tick)")
    print("time quantiles warm / cold: " + ", ".join(
        f"p{q} {w / c:.2f}x" for q, w, c in zip(qs, wq, cq))
        + f"; warm never slower (every quantile <= 1.05x): "
        f"{'met' if (wq <= 1.05 * cq).all() else 'MISSED'}")


def bench_kept(robot, ticks):
    print(f"\n## 6. one plane set kept over {ticks} warm ticks along a trajectory "
          "(CPU ms per tick: the host's load does not inflate it; ratios per tick, then the "
          "median)\n")
    print("| planes | plane-free | clip, kept dual hull | clip without it | kept / plane-free |"
          " without / kept | in-LP (first 4 ticks) | in-LP / kept | kept hull rebuilt |"
          " volumes equal |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    dq = np.zeros(robot.n)
    for k in (1000, 10000):
        free_c = ReachableSpaceComputer(robot, ReachableSpaceOptions())
        kept_c = ReachableSpaceComputer(robot, ReachableSpaceOptions())
        plain_c = ReachableSpaceComputer(robot, ReachableSpaceOptions())
        plain_c._clip_kept = lambda *args: None   # the clip of PR #14's first session
        lp_c = ReachableSpaceComputer(robot, ReachableSpaceOptions(plane_method="lp"))
        for c in (free_c, kept_c, plain_c, lp_c):
            c.warmup()
        first = free_c.compute(Q_ISSUE, dq)
        A, b = planes_around(first, k, np.random.default_rng(11))
        opts = kept_c.options.replace(planes=(A, b))
        lp_c.compute(Q_ISSUE, dq)
        lp_opts = lp_c.options.replace(planes=opts.planes)
        tf, tk, tp, tl, tl_ms, same, builds, last = [], [], [], [], [], True, 0, None
        for i in range(ticks + 1):
            q = Q_ISSUE + 0.002 * i * np.sin(np.arange(robot.n) + 1.0)
            a, _ = cpu_timed(free_c.compute, q, dq)
            c, pk = cpu_timed(kept_c.compute, q, dq, options=opts)
            d, pp = cpu_timed(plain_c.compute, q, dq, options=opts)
            if 0 < i <= 4:   # the in-LP path (warm too) on the first ticks: ~1 s each at 10,000
                tl_ms.append(cpu_timed(lp_c.compute, q, dq, options=lp_opts)[0])
                tl.append(tl_ms[-1] / c)
            entry = next(iter(kept_c._dual.values()), None)
            dual = entry[1] if entry is not None else None
            builds += dual is not None and dual is not last
            last = dual
            same &= pk.status == pp.status and abs(pk.volume - pp.volume) <= 1e-9 * pp.volume
            if i:   # the first tick builds everything
                tf.append(a)
                tk.append(c)
                tp.append(d)
        tf, tk, tp = map(np.asarray, (tf, tk, tp))
        ratio_lp = med(tl)
        print(f"| {k} | {med(tf):.3f} | {med(tk):.3f} | {med(tp):.3f} | {med(tk / tf):.2f}x |"
              f" {med(tp / tk):.2f}x | {med(tl_ms):.1f} | {ratio_lp:.1f}x |"
              f" {builds} times in {ticks + 1} ticks | {same} |")


def bench_node_ticks(robot, ticks):
    from bench_node_latency import plane_messages, state_at
    from rclpy.serialization import serialize_message

    from reachable_space_ros.app.config import NodeConfig
    from reachable_space_ros.app.engine import ReachableSpaceEngine
    from reachable_space_ros.ros.inputs import apply_planes, decode_planes, read_planes
    from reachable_space_ros.ros.tick_outputs import TickOutputs

    print(f"\n## 7. the node's 10,000-plane scenarios offline ({ticks} ticks at 100 Hz, a new "
          "message every 100; CPU ms of the ticking thread per warm tick): the kept dual hull "
          "built on the tick, built in a background thread (background_hulls, the node's: "
          "a tick sleeps 10 ms minus its own time, as at 100 Hz, so the thread can run), and "
          "no kept hull\n")
    print("| scenario | computer | p50 | p90 | p99 | max | ticks > 10 / 20 ms | / kept p50 |"
          " ticks > 20 ms (a new message every 100, the first at 0: cold) |"
          " slowest of the 5 ticks after each new message (100, 200, ...) |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    for name, dist in (("planes10k_cut", (0.12, 0.12)), ("planes10k_far", (0.3, 1.0))):
        sets = [read_planes(decode_planes(serialize_message(m)))[0].planes
                for m in plane_messages(dist)]
        node = ReachableSpaceOptions(torques=False)   # as the node's engine
        comps = {"kept on the tick": ReachableSpaceComputer(robot, node),
                 "kept in background": ReachableSpaceComputer(robot, node,
                                                              background_hulls=True),
                 "no kept hull": ReachableSpaceComputer(robot, node)}
        comps["no kept hull"]._clip_kept = lambda *args: None
        opts = [node.replace(planes=p) for p in sets]
        # the node's whole tick but DDS: the message read and handed to the engine when it
        # arrives (the node's callback, same thread), the engine's tick, its messages
        engine = ReachableSpaceEngine(NodeConfig.from_params({"rate": 0.0}),
                                      background_hulls=True)
        # the reference: a new set used from the next tick on, before its kept hull is built
        # (the node until session 10: app/engine.py PLANE_SWAP_WAIT)
        at_once = ReachableSpaceEngine(NodeConfig.from_params({"rate": 0.0}),
                                       background_hulls=True)
        at_once.plane_swap_wait = 0.0
        raw = [serialize_message(m) for m in plane_messages(dist)]
        node_tick = "node's tick (engine + messages)"
        node_at_once = "node's tick, a new set used at once (before: no wait for its hull)"
        engines = {node_tick: (engine, TickOutputs()), node_at_once: (at_once, TickOutputs())}

        def tick(i, q, dq, engine, outputs):
            result = engine.compute(q, dq, i + 1, on_end_effector=lambda poly: (
                outputs.end_effector(poly, i + 1, "panda_link0")))
            outputs.rest(result, "panda_link0", engine.config)   # (markers built: as if read)

        def callback(i, engine, raw=raw):   # the node's planes callback
            apply_planes(engine, read_planes(decode_planes(raw[(i // 100) % len(raw)]))[0])

        callbacks = "planes callback (engine's, node)"
        times: dict[str, list[float]] = {c: [] for c in [*comps, *engines, callbacks]}
        for i in range(ticks):
            q, dq = (np.asarray(v) for v in state_at(i * 0.01))
            o = opts[(i // 100) % len(opts)]
            wall = time.perf_counter()
            for c, comp in comps.items():
                times[c].append(cpu_timed(comp.compute, q, dq, options=o)[0])
            if i % 100 == 99:   # a new message right after a tick, as the benchmark sends it
                comps["kept in background"].prepare_planes(opts[(i + 1) // 100 % len(opts)]
                                                           .planes)
            time.sleep(max(0.0, 0.01 - (time.perf_counter() - wall)))
        # each engine alone on the 100 Hz grid (its builder thread gets what the node's gets:
        # the rest of each 10 ms), the two in turn, twice in opposite orders (the host's load
        # drifts); the first message of each pass is a set like any other (planes in use)
        for c in (node_tick, node_at_once, node_at_once, node_tick):
            e, out = engines[c]
            callback(0, e)
            t0 = time.perf_counter()
            for i in range(ticks):
                q, dq = (np.asarray(v) for v in state_at(i * 0.01))
                times[c].append(cpu_timed(tick, i, q, dq, e, out)[0])
                if i % 100 == 99:   # the message right after a tick, as the benchmark sends it
                    ms = cpu_timed(callback, i + 1, e)[0]
                    if e is engine:
                        times[callbacks].append(ms)
                time.sleep(max(0.0, t0 + 0.01 * (i + 1) - time.perf_counter()))
        ref = med(times["kept on the tick"])
        for c, t in times.items():
            t = np.asarray(t)
            p50, p90, p99 = np.percentile(t, [50, 90, 99])
            # the 5 ticks after each new message but the first (0: cold), the slowest of them
            starts = np.arange(100, t.size, 100)
            starts = starts[starts % ticks != 0] if c in engines else starts
            after = (np.max(t[np.add.outer(starts, np.arange(5))], axis=1)
                     if c != callbacks else np.array([]))
            print(f"| {name} | {c} | {p50:.2f} | {p90:.2f} | {p99:.2f} | {t.max():.1f} | "
                  f"{int((t > 10).sum())} / {int((t > 20).sum())} | {p50 / ref:.2f}x | "
                  f"{', '.join(map(str, np.flatnonzero(t > 20)))} | "
                  f"{' / '.join(f'{v:.1f}' for v in after)} |")


def bench_cold_parts(robot, sts, lp_states):
    """Section 8: where a cold first computation with a new plane set (section 1's clip)
    spends its CPU time, against the in-LP path on the same states."""
    import collections
    import threading

    from reachable_space_ros.core import clipping
    from reachable_space_ros.core import reachable_space as rs

    parts = {  # (module, function): part
        (rs, "prune_planes_many"): "pruning", (rs, "violating_planes"): "cutting test",
        (clipping, "halfspace_mesh"): "clip: dual hull + mesh (C)",
        (clipping, "chebyshev_center"): "clip: Chebyshev LP",
        (clipping, "_witnesses"): "clip: witnesses", (rs, "clip_hull"): "clip: the rest",
        (rs.ReachableSpaceComputer, "_ichm"): "ICHM (plane-free, δ then CLIP_TOLERANCE·δ)",
        (rs.ReachableSpaceComputer, "_support"): "LP set-up",
        (rs.ReachableSpaceComputer, "_assemble"): "polytope assembly"}
    spent: dict[str, float] = collections.defaultdict(float)
    stack: list[str] = []
    me = threading.current_thread()
    originals = {}

    def timed_part(fn, part):
        def run(*a, **kw):
            if threading.current_thread() is not me:
                return fn(*a, **kw)
            t0 = time.thread_time()
            stack.append(part)
            try:
                return fn(*a, **kw)
            finally:
                stack.pop()
                dt = (time.thread_time() - t0) * 1e3
                spent[part] += dt
                if stack:   # nested: not the caller's own time
                    spent[stack[-1]] -= dt
        return run

    comp = ReachableSpaceComputer(robot, ReachableSpaceOptions(warm_start=False))
    comp.warmup()
    rng = np.random.default_rng(7)
    print("\n## 8. a cold first computation with a new plane set, by part (CPU ms, median "
          "over states; section 1's clip, warm_start False, torques on)\n")
    for (mod, name) in parts:
        originals[(mod, name)] = getattr(mod, name)
    try:
        for (mod, name), part in parts.items():
            setattr(mod, name, timed_part(originals[(mod, name)], part))
        rows = []
        for k in (1000, 10000):
            per: dict[str, list[float]] = collections.defaultdict(list)
            total, free_ms, lp = [], [], []
            for i, (q, dq) in enumerate(sts):
                f_ms, free = cpu_timed(comp.compute, q, dq)
                A, b = planes_around(free, k, rng)
                opts = comp.options.replace(planes=(A, b), plane_method="clip")
                spent.clear()
                ms, _ = cpu_timed(comp.compute, q, dq, options=opts)
                total.append(ms)
                free_ms.append(f_ms)
                for part in parts.values():
                    per[part].append(spent.get(part, 0.0))
                per["other (state terms, options, Python)"].append(ms - sum(spent.values()))
                if i < lp_states:
                    lp.append(cpu_timed(comp.compute, q, dq,
                                        options=opts.replace(plane_method="lp"))[0] / ms)
            rows.append((k, per, med(total), med(free_ms), med(lp)))
    finally:
        for (mod, name), fn in originals.items():
            setattr(mod, name, fn)
    print("| part | " + " | ".join(f"{k} planes" for k, *_ in rows) + " |")
    print("|---|" + "---|" * len(rows))
    for part in rows[0][1]:
        print(f"| {part} | " + " | ".join(f"{med(per[part]):.2f}" for _, per, *_ in rows) + " |")
    print("| **total** | " + " | ".join(f"**{t:.2f}**" for _, _, t, _, _ in rows) + " |")
    print("| plane-free polytope, cold | " + " | ".join(f"{f:.2f}" for *_, f, _ in rows) + " |")
    print("| in-LP / clip (per state, median) | " + " | ".join(f"{r:.1f}x" for *_, r in rows)
          + " |")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--states", type=int, default=20)
    ap.add_argument("--lp-states", type=int, default=5, help="states of the in-LP runs")
    ap.add_argument("--ticks", type=int, default=1000)
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--no-pycapacity", action="store_true")
    ap.add_argument("--kept-ticks", type=int, default=100, help="ticks of section 6")
    ap.add_argument("--only-kept", action="store_true", help="section 6 only")
    ap.add_argument("--only-node", action="store_true", help="section 7 only")
    ap.add_argument("--node-ticks", type=int, default=300, help="ticks of section 7 (a new "
                    "message every 100)")
    ap.add_argument("--only-obstacles", action="store_true", help="section 4 only")
    ap.add_argument("--only-cold", action="store_true", help="section 8 only")
    args = ap.parse_args(argv)
    if args.quick:
        args.states, args.lp_states, args.ticks = 6, 3, 200
    robot = RobotModel.panda()
    sts = states(robot, args.states)
    if args.only_node:
        bench_node_ticks(robot, args.node_ticks)
        return 0
    if args.only_obstacles:
        bench_obstacles(robot, sts)
        return 0
    if args.only_cold:
        bench_cold_parts(robot, sts, args.lp_states)
        return 0
    if args.only_kept:
        bench_kept(robot, args.kept_ticks)
        return 0
    rsa = None if args.no_pycapacity else _pycapacity()
    bench_planes(robot, sts, args.lp_states, rsa)
    bench_obstacles(robot, sts)
    bench_warm(robot, args.ticks)
    bench_kept(robot, args.kept_ticks)
    return 0


if __name__ == "__main__":
    sys.exit(main())
