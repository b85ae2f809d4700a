#!/usr/bin/env python3
"""`model: outer`: cost per end-effector polytope, and tightness against the `any` ground truth.

    PYTHONPATH=.:test python benchmarks/bench_outer.py [--truths DIR ...] [--configs 20]
        [--horizons 0.05,0.15,0.25,0.5,1.0] [--tables cost,truth,acceleration,coupled,tube]

Tables, one run:

1. Cost, per horizon over random Panda states (positions in the middle 70 % of the ranges,
   velocities up to half the limits): median CPU time of the outer polytope and, as the
   reference measured in the same run on the same states, of the linear one; `coverage` and
   `vol/CH(samples)` against the positions of sampled `any` trajectories (velocity-tracking and
   bang-bang laws within the torque box that keep the limits, test/support/any_trajectories.py):
   the coverage must be 1.0, the ratio is an upper estimate of Vol(outer) / Vol(CH(truth)).
2. Against the `any` ground truths of ``--truths`` directories (evaluation/truth.py, cached:
   ``states.json`` with {"i": {"q": [...], "dq": [...]}} and ``truth-any-c<i>-h<t_h>.npz`` from
   ``GroundTruth.save``, the layout of engineer truth's cache): per horizon, the metrics of
   evaluation/metrics.py (coverage with 1 mm slack, must be 1.0; hausdorff_out_mm, must be <= 1;
   median volume_ratio, target <= 2 up to 0.25 s and <= 3 at 1 s) and how much the box image
   itself (the hull of forward kinematics of the joint box's corners and random points: what
   any bound from the joint box cannot beat) is larger than the truth.
3. What a per-joint acceleration bound could give at best: the exact largest |q̈_i| over the
   torque box at the start state (a lower bound of any valid bound over a box) and the width
   of the joint intervals it would leave, relative to the velocity-only intervals.
4. What the coupled (momentum) bound of docs/CORE.md could give at best, on the states and
   horizons of the ``--truths`` (needs them): its parallelotope L <= M_c (q - q_0) <= U over
   the joint box, with every bound of M, ∂M/∂q and g over the box *sampled* (300 random points
   and 100 corners; ∂M/∂q exact at 150 of them from Pinocchio's RNEA derivatives at v = 0,
   a = e_j, gravity off). A rigorous bound of any of these is larger, so its parallelotope
   contains the sampled one, and any bound built from the inequality (interval tightening,
   cells, a Jacobian image) contains the image of box ∩ parallelotope: the hull of the
   forward kinematics of that set's LP vertices (200 objectives) and of convex combinations
   of them, an inner estimate of it, is a lower bound of what the inequality can give. Printed
   against the truth's volume, with the same set without the velocity-product terms
   (C(q, q̇) q̇, the step change of M, ∫(M(q) - M_c) q̇: not valid, only to show which terms
   keep it open), the share of the joint box inside, and each term's half-width.

    PYTHONPATH=.:test python benchmarks/bench_outer.py --tables coupled --truths DIR

5. What the linearised tube (docs/CORE.md, "The linearised tube: measured, not built") could
   give at best, on the cached `any` truths: the nominal LTI set with the velocity limits at
   every instant, alone (not valid) and enlarged by the remainder of the dynamics *sampled*
   over a growing tube, each imaged by the exact forward kinematics of its points (not in the
   default run: minutes per horizon):

    PYTHONPATH=.:test python benchmarks/bench_outer.py --tables tube --truths DIR \
        [--tube-dt 0.01] [--tube-directions 20] [--tube-horizons 0.05,0.15]

6-7. ``cut`` (the plane cut against HalfspaceIntersection) and ``split`` (where one polytope's
   time goes, qhull path).
8. ``native``: the whole ``compute`` with the C arc cover and hulls (core/_outer.c) against
   numpy and qhull throughout, back to back, with the volumes' largest difference:

    PYTHONPATH=.:test python benchmarks/bench_outer.py --tables native --configs 10 \
        --horizons 0.05,0.15,0.25,0.5,1.0

10. ``arcs``: the whole ``compute`` (C path) with other arc steps and reduction thresholds
   (``--arcs STEP:ABOVE,...``; default session 10's 0.35:1000 against today's 0.37:800),
   alternated on the same states (10 rounds), CPU ms p50 / p90 and the volume against the
   first configuration's (median, max):

    PYTHONPATH=.:test python benchmarks/bench_outer.py --tables arcs --configs 10 \
        --horizons 0.05,0.15,0.25,0.5,1.0

11. ``parallelotope``: issue #10's candidate for 0.05 s, the start-state parallelotope
   L <= M(q_0)(q - q_0) <= U with a *sampled* remainder (``_start_parallelotope``), imaged
   like table 4, on the cached `any` truths at ``--horizons`` (docs/CORE.md: closed):

    PYTHONPATH=.:test python benchmarks/bench_outer.py --tables parallelotope \
        --truths /work/coord/any_s10_cache --horizons 0.05,0.15

9. ``bracket``: for horizons without a truth, outer against the joint box's image (about a
   lower bound of outer / truth) and against sampled `any` trajectories (a weak upper one).
"""
from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np
import pinocchio as pin
from scipy.spatial import ConvexHull

from reachable_space_ros.core import ReachableSpaceComputer, ReachableSpaceOptions, RobotModel
from reachable_space_ros.core.nonlinear import fibonacci_directions
from reachable_space_ros.core.outer import joint_intervals
from reachable_space_ros.core.simulation import TorqueSimulator
from reachable_space_ros.evaluation.evaluate import sample_state
from reachable_space_ros.evaluation.metrics import truth_metrics
from reachable_space_ros.evaluation.truth import GroundTruth, TruthSettings
from reachable_space_ros.evaluation.truth_run import truth_cache_path, truth_seed
from support.any_trajectories import bang_bang_targets, tracking_positions


def _any_samples(robot, q, dq, th: float, rng, tracking: int, bang: int) -> np.ndarray:
    """Positions of sampled `any` trajectories from (q, dq) over t_h (test/support/
    any_trajectories.py): ``tracking`` velocity-tracking laws to random targets within the
    velocity limits, ``bang`` bang-bang pushes along random directions, and those switched off
    at a random step."""
    steps = int(round(th / 0.005))
    targets = robot.limits.dq_max * rng.uniform(-0.97, 0.97, (tracking, robot.n))
    pushes = bang_bang_targets(robot, q, rng.normal(size=(bang, 3)))
    return np.vstack([tracking_positions(robot, q, dq, targets, th),
                      tracking_positions(robot, q, dq, pushes, th),
                      tracking_positions(robot, q, dq, pushes, th,
                                         switch=rng.integers(1, steps + 1, bang))])


def _box_image_volume(robot, sim, q, th: float, rng, n: int) -> float:
    """Volume of the hull of the forward kinematics of n corners and n random points of the
    joint box (``joint_intervals``): an inner estimate of the box's image."""
    lo, hi = joint_intervals(q, robot.limits, th)
    Q = np.vstack([np.where(rng.random((n, robot.n)) < 0.5, lo, hi),
                   rng.uniform(lo, hi, (n, robot.n))])
    return float(ConvexHull(sim.positions(Q)).volume)


def cost_table(robot, states, horizons, rng) -> None:
    print("| t_h [s] | outer ms p50 (CPU) | linear ms p50 (same run) | ratio | "
          "coverage (samples) | vol/CH(samples) p50 | max | n |")
    print("| --- | --- | --- | --- | --- | --- | --- | --- |")
    for th in horizons:
        outer = ReachableSpaceComputer(robot, ReachableSpaceOptions(model="outer", horizon=th))
        linear = ReachableSpaceComputer(robot, ReachableSpaceOptions(horizon=th))
        outer.compute(*states[0])
        linear.compute(*states[0])
        t_o, t_l, cov, ratio = [], [], [], []
        for q, dq in states:
            t0 = time.process_time()
            p = outer.compute(q, dq)
            t_o.append(time.process_time() - t0)
            t0 = time.process_time()
            linear.compute(q, dq)
            t_l.append(time.process_time() - t0)
            X = _any_samples(robot, q, dq, th, rng, 16, 24)
            cov.append(float(((X @ p.normals.T - p.offsets) <= 1e-3).all(axis=1).mean()))
            ratio.append(p.volume / ConvexHull(X).volume)
        print(f"| {th:g} | {np.median(t_o) * 1e3:.2f} | {np.median(t_l) * 1e3:.2f} | "
              f"{np.median(t_o) / np.median(t_l):.1f} | {min(cov):.4f} | "
              f"{np.median(ratio):.2f} | {max(ratio):.2f} | {len(states)} |", flush=True)


def _truths(dirs: list[str], robot=None, configs: int = 0,
            horizons=()) -> list[tuple[str, np.ndarray, np.ndarray, GroundTruth]]:
    """The `any` truths of each directory: its states.json and truth-any-c<i>-h<t_h>.npz, or
    else, an ``evaluate --truth --truth-cache`` directory: the truths of configurations
    0..configs-1 (``sample_state(robot, 0, i)``, ``evaluate --truth --seed 0``) at ``horizons``
    under today's TRUTH_VERSION and default TruthSettings, where cached."""
    found = []
    for d in dirs:
        root = Path(d)
        if not (root / "states.json").exists():
            n = 0
            for i in range(configs if robot is not None else 0):
                q, dq = sample_state(robot, 0, i)
                for th in horizons:
                    f = truth_cache_path(root, q, dq, th, "any", truth_seed(0, i, th),
                                         TruthSettings())
                    if f.is_file():
                        t = GroundTruth.load(f)
                        if t.ok:
                            found.append((f"{root.name}/c{i}", q, dq, t))
                            n += 1
            if not n:
                print(f"(no states.json nor cached `any` truths in {root}: skipped)")
            continue
        states = json.loads((root / "states.json").read_text())
        for f in sorted(root.glob("truth-any-c*-h*.npz")):
            i = f.stem.split("-c")[1].split("-h")[0]
            t = GroundTruth.load(f)
            if t.ok and i in states:
                found.append((f"{root.name}/c{i}", np.array(states[i]["q"], float),
                              np.array(states[i]["dq"], float), t))
    return found


def truth_table(robot, dirs, rng, configs: int = 0, horizons=()) -> None:
    truths = _truths(dirs, robot, configs, horizons)
    if not truths:
        print("no `any` truths found")
        return
    sim = TorqueSimulator(robot, dt=0.005)
    print("| truths | t_h [s] | coverage min | hausdorff_out_mm max | volume_ratio p50 | min | "
          "max | box image / truth p50 | truth directions | n |")
    print("| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |")
    groups = sorted({(name.split("/")[0], t.horizon) for name, *_x, t in truths})
    for source, th in groups:
        outer = ReachableSpaceComputer(robot, ReachableSpaceOptions(model="outer", horizon=th))
        cov, out, ratio, box, dirs_n = [], [], [], [], []
        for _name, q, dq, t in (x for x in truths
                                if x[3].horizon == th and x[0].split("/")[0] == source):
            p = outer.compute(q, dq)
            m = truth_metrics(p, t.points, t.hull)
            cov.append(m.coverage)
            out.append(m.hausdorff_out_mm)
            ratio.append(m.volume_ratio)
            box.append(_box_image_volume(robot, sim, q, th, rng, 3000) / t.volume)
            dirs_n.append(len(t.directions))
        print(f"| {source} | {th:g} | {min(cov):.4f} | {max(out):.2f} | {np.median(ratio):.2f} | "
              f"{min(ratio):.2f} | {max(ratio):.2f} | {np.median(box):.2f} | "
              f"{min(dirs_n)}-{max(dirs_n)} | {len(cov)} |", flush=True)


def _reach(s: float, v0: np.ndarray, a: np.ndarray, cap: np.ndarray) -> np.ndarray:
    """∫₀ˢ of the velocity v0 + a u capped at ``cap`` (same sign as a): the farthest move."""
    ts = np.where(a != 0, (cap - v0) / np.where(a != 0, a, 1.0), np.inf)
    s1 = np.clip(ts, 0.0, s)
    return v0 * s1 + 0.5 * a * s1 * s1 + cap * (s - s1)


def acceleration_table(robot, states, horizons) -> None:
    lim, model, data = robot.limits, robot.model, robot.model.createData()
    print("| t_h [s] | best per-joint acceleration bound: width / velocity-only width, "
          "min over states, per joint | median per joint | max |a_i| at state 0 [rad/s^2] |")
    print("| --- | --- | --- | --- |")
    for th in horizons:
        rows, amax0 = [], None
        for q, dq in states:
            M = pin.crba(model, data, q)
            M = np.triu(M) + np.triu(M, 1).T
            Mi = np.linalg.inv(M)
            h = pin.rnea(model, data, q, dq, np.zeros(robot.n))
            c = Mi @ (0.5 * (lim.tau_max + lim.tau_min) - h)
            e = np.abs(Mi) @ (0.5 * (lim.tau_max - lim.tau_min))
            hi = q + _reach(th, dq, c + e, lim.dq_max)
            lo = q - _reach(th, -dq, -(c - e), -lim.dq_min)
            l0, h0 = joint_intervals(q, lim, th)
            rows.append((np.minimum(hi, h0) - np.maximum(lo, l0)) / (h0 - l0))
            amax0 = np.abs(c) + e if amax0 is None else amax0
        r = np.array(rows)
        print(f"| {th:g} | {np.array2string(r.min(axis=0), precision=2)} | "
              f"{np.array2string(np.median(r, axis=0), precision=2)} | "
              f"{np.array2string(amax0, precision=0)} |", flush=True)


def _mass(model, data, q: np.ndarray) -> np.ndarray:
    M = pin.crba(model, data, q)
    return np.triu(M) + np.triu(M, 1).T


def _mass_derivative(model0, data0, q: np.ndarray) -> np.ndarray:
    """(n, n, n) with [a, b, l] = ∂M_ab/∂q_l (RNEA derivatives at v = 0, a = e_b, no gravity)."""
    n = model0.nv
    out = np.zeros((n, n, n))
    for b in range(n):
        e = np.zeros(n)
        e[b] = 1.0
        pin.computeRNEADerivatives(model0, data0, q, np.zeros(n), e)
        out[:, b, :] = data0.dtau_dq
    return out


def _coupled_box(robot, model0, data0, q0, dq0, th, rng):
    """The joint box (lo, hi) and the sampled momentum parallelotope L <= M_c (q - q_0) <= U
    (table 4): (lo, hi, M_c, L, U, L0, U0, terms), (L0, U0) without the velocity terms.
    """
    model, data, lim = robot.model, robot.model.createData(), robot.limits
    V = np.maximum(lim.dq_max, -lim.dq_min)
    lo, hi = joint_intervals(q0, lim, th)
    qc = 0.5 * (lo + hi)
    Qs = np.vstack([rng.uniform(lo, hi, (300, robot.n)),
                    np.where(rng.random((100, robot.n)) < 0.5, lo, hi)])
    Mc = _mass(model, data, qc)
    gc = pin.computeGeneralizedGravity(model, data, qc)
    D = np.abs([_mass_derivative(model0, data0, q) for q in Qs[:150]]).max(axis=0)
    dM = np.max([np.abs(_mass(model, data, q) - Mc) for q in Qs], axis=0)
    G = np.max([np.abs(pin.computeGeneralizedGravity(model, data, q) - gc) for q in Qs], axis=0)
    gamma = 0.5 * (D + D.transpose(0, 2, 1) + D.transpose(2, 1, 0))   # Christoffel symbols
    t2 = 0.5 * th * th
    C, E = t2 * np.einsum("iab,a,b->i", gamma, V, V), t2 * np.einsum("ibl,l,b->i", D, V, V)
    p0 = th * (_mass(model, data, q0) @ dq0)
    L0 = np.minimum(0.0, p0) + t2 * np.minimum(0.0, lim.tau_min - gc) - t2 * G
    U0 = np.maximum(0.0, p0) + t2 * np.maximum(0.0, lim.tau_max - gc) + t2 * G
    w = C + E + th * dM @ V
    terms = [0.5 * (U0 - L0) - t2 * G, t2 * G, C, E, th * dM @ V]
    return lo, hi, Mc, L0 - w, U0 + w, L0, U0, terms


def _image_volume(sim, q0, lo, hi, Mc, L, U, rng) -> float:
    """Volume of the hull of the forward kinematics of points of {box} ∩ {L <= M_c Δq <= U}:
    its vertices maximising 200 objectives (100 of them J^T u, u Fibonacci) by LP, and 3000
    random convex combinations of them (an inner estimate of the set's image).
    """
    from scipy.optimize import linprog  # benchmark only: the core never imports it
    robot = sim.robot
    data = robot.model.createData()
    pin.computeJointJacobians(robot.model, data, q0)
    pin.updateFramePlacements(robot.model, data)
    J = pin.getFrameJacobian(robot.model, data, sim.frame_id(), pin.LOCAL_WORLD_ALIGNED)[:3]
    A, b = np.vstack([Mc, -Mc]), np.concatenate([U, -L])
    P = []
    for c in np.vstack([fibonacci_directions(100) @ J, rng.normal(size=(100, robot.n))]):
        r = linprog(-c, A_ub=A, b_ub=b, bounds=list(zip(lo - q0, hi - q0)), method="highs")
        if r.status == 0:
            P.append(q0 + r.x)
    if len(P) < 4:
        return 0.0
    Pa = np.array(P)
    X = sim.positions(np.vstack([Pa, rng.dirichlet(np.full(len(Pa), 0.3), 3000) @ Pa]))
    return float(ConvexHull(X).volume)


def coupled_table(robot, dirs, rng) -> None:
    """Table 4 (module docstring) on the states and horizons of the cached `any` truths."""
    truths = _truths(dirs)
    if not truths:
        print("coupled table: no `any` truths found (--truths DIR)")
        return
    model0 = pin.Model(robot.model)
    model0.gravity.linear[:] = 0.0
    data0 = model0.createData()
    sim = TorqueSimulator(robot, dt=0.005)
    print("| truth | t_h [s] | outer / truth | box image / truth | the same by the LP estimate "
          "| box ∩ parallelotope image / truth (LP estimate) | same without velocity terms (not "
          "valid) | box share inside | half-widths (joints 1-4 mean, N m s): torque, Ḡ, C̄, Ē, "
          "ΔM̄ V t |")
    print("| --- | --- | --- | --- | --- | --- | --- | --- | --- |")
    for name, q, dq, t in sorted(truths, key=lambda x: (x[3].horizon, x[0])):
        th = t.horizon
        lo, hi, Mc, L, U, L0, U0, terms = _coupled_box(robot, model0, data0, q, dq, th, rng)
        outer = ReachableSpaceComputer(robot, ReachableSpaceOptions(model="outer", horizon=th))
        Qb = np.vstack([rng.uniform(lo, hi, (3000, robot.n)),
                        np.where(rng.random((3000, robot.n)) < 0.5, lo, hi)])
        Y = (rng.uniform(lo, hi, (20000, robot.n)) - q) @ Mc.T
        share = ((Y >= L) & (Y <= U)).all(axis=1).mean()
        half = ", ".join(f"{float(np.mean(x[:4])):.3f}" for x in terms)
        print(f"| {name} | {th:g} | {outer.compute(q, dq).volume / t.volume:.2f} | "
              f"{ConvexHull(sim.positions(Qb)).volume / t.volume:.2f} | "
              f"{_image_volume(sim, q, lo, hi, Mc, L - 1e9, U + 1e9, rng) / t.volume:.2f} | "
              f"{_image_volume(sim, q, lo, hi, Mc, L, U, rng) / t.volume:.2f} | "
              f"{_image_volume(sim, q, lo, hi, Mc, L0, U0, rng) / t.volume:.2f} | "
              f"{share:.3f} | {half} |", flush=True)


def _start_parallelotope(robot, q0, dq0, th, rng, nq: int = 300, nv: int = 16):
    """Table 11 (issue #10's candidate): for any torque profile, M_0 (q(t) - q_0 - q̇_0 t) =
    ∫₀ᵗ (t - s)(τ(s) - b_0) ds + ∫₀ᵗ (t - s) M_0 ρ(s) ds, ρ = M(q)⁻¹(τ - b(q, q̇)) -
    M_0⁻¹(τ - b_0), M_0 = M(q_0), b_0 = b(q_0, q̇_0): the first term lies in (t²/2)(T - b_0)
    (a weighted mean of τ(s) ∈ T), the second within (t²/2) r, r_i >= |(M_0 ρ)_i| over the
    joint box, the velocity box and T. So with 0 ∈ T - b_0 ± r, for every t ∈ [0, t_h],
    L <= M_0 (q - q_0) <= U with L, U = t_h q̇_0-part + (t_h²/2)(τ_min/max - b_0 ∓ r).
    Here r is *sampled* (nq joint points, corners included, times nv velocities, corners
    included; exact over T: M_0 ρ is affine in τ), so any rigorous r is larger.
    Returns (lo, hi, M_0, L, U, L_nominal, U_nominal, r / torque half-width per joint, and
    L, U and r / half-width with q̇ = q̇_0 throughout: the variation of M⁻¹ and g over the box
    alone, the velocity terms dropped, not valid).
    """
    model, data, lim = robot.model, robot.model.createData(), robot.limits
    lo, hi = joint_intervals(q0, lim, th)
    n = robot.n
    M0 = _mass(model, data, q0)
    b0 = pin.rnea(model, data, q0, dq0, np.zeros(n))
    tc, tr = 0.5 * (lim.tau_max + lim.tau_min), 0.5 * (lim.tau_max - lim.tau_min)
    Qs = np.vstack([rng.uniform(lo, hi, (nq // 2, n)),
                    np.where(rng.random((nq - nq // 2, n)) < 0.5, lo, hi)])
    r, r0 = np.zeros(n), np.zeros(n)
    for q in Qs:
        A = M0 @ np.linalg.inv(_mass(model, data, q)) - np.eye(n)   # M_0 M⁻¹ - I
        Vs = np.vstack([dq0, rng.uniform(lim.dq_min, lim.dq_max, (nv // 2, n)),
                        np.where(rng.random((nv - nv // 2, n)) < 0.5, lim.dq_min, lim.dq_max)])
        for k, v in enumerate(Vs):
            b = pin.rnea(model, data, q, v, np.zeros(n))
            # M_0 ρ = (M_0 M⁻¹ - I) τ - M_0 M⁻¹ b + b_0, its largest |.| over the box T
            c = np.abs(A @ tc - (A + np.eye(n)) @ b + b0) + np.abs(A) @ tr
            r = np.maximum(r, c)
            if k == 0:
                r0 = np.maximum(r0, c)
    t2 = 0.5 * th * th
    p0 = th * (M0 @ dq0)
    Ln = np.minimum(0.0, p0) + t2 * np.minimum(0.0, lim.tau_min - b0)
    Un = np.maximum(0.0, p0) + t2 * np.maximum(0.0, lim.tau_max - b0)
    return (lo, hi, M0, Ln - t2 * r, Un + t2 * r, Ln, Un, r / tr, Ln - t2 * r0, Un + t2 * r0,
            r0 / tr)


def parallelotope_table(robot, dirs, rng, horizons) -> None:
    """Table 11 (``_start_parallelotope``) on the cached `any` truths at ``horizons``."""
    truths = [x for x in _truths(dirs, robot, 100, horizons) if x[3].horizon in horizons]
    if not truths:
        print("parallelotope table: no `any` truths found (--truths DIR)")
        return
    sim = TorqueSimulator(robot, dt=0.005)
    print("| truth | t_h [s] | outer / truth | box image / truth (LP estimate) | box ∩ nominal "
          "(r = 0, not valid) / truth | box ∩ parallelotope, r of q̇ = q̇_0 only (not valid) / "
          "truth | box ∩ parallelotope, sampled r / truth | box share inside (sampled r) | "
          "r / torque half-width, joints 1-7 | the same, q̇ = q̇_0 only |")
    print("| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |")
    for name, q, dq, t in sorted(truths, key=lambda x: (x[3].horizon, x[0])):
        th = t.horizon
        lo, hi, M0, L, U, Ln, Un, rel, L0, U0, rel0 = _start_parallelotope(robot, q, dq, th, rng)
        outer = ReachableSpaceComputer(robot, ReachableSpaceOptions(model="outer", horizon=th))
        Y = (rng.uniform(lo, hi, (20000, robot.n)) - q) @ M0.T
        share = ((Y >= L) & (Y <= U)).all(axis=1).mean()
        print(f"| {name} | {th:g} | {outer.compute(q, dq).volume / t.volume:.2f} | "
              f"{_image_volume(sim, q, lo, hi, M0, L - 1e9, U + 1e9, rng) / t.volume:.2f} | "
              f"{_image_volume(sim, q, lo, hi, M0, Ln, Un, rng) / t.volume:.2f} | "
              f"{_image_volume(sim, q, lo, hi, M0, L0, U0, rng) / t.volume:.2f} | "
              f"{_image_volume(sim, q, lo, hi, M0, L, U, rng) / t.volume:.2f} | {share:.3f} | "
              f"{np.array2string(rel, precision=2)} | {np.array2string(rel0, precision=2)} |",
              flush=True)


def _tube_velocity(w, s, dq0, Mi0, b0, R, lim):
    """argmax of w·v over V(s) = (q̇_0 + s (M_0⁻¹ (T − b_0) ⊕ [−R, R])) ∩ [q̇_min, q̇_max]
    (table 5), by LP over (τ, r).
    """
    from scipy.optimize import linprog  # benchmark only: the core never imports it
    n = len(dq0)
    G = s * np.hstack([Mi0, np.eye(n)])
    off = dq0 - s * Mi0 @ b0
    res = linprog(-np.concatenate([Mi0.T @ w, w]), A_ub=np.vstack([G, -G]),
                  b_ub=np.concatenate([lim.dq_max - off, off - lim.dq_min]),
                  bounds=list(zip(lim.tau_min, lim.tau_max)) + list(zip(-R, R)), method="highs")
    return off + G @ res.x


def _tube_remainder(robot, q0, dq0, Mi0, b0, qlo, qhi, vlo, vhi, rng, m=200):
    """max over m sampled (q, q̇) of the tube (half of them velocity corners) of
    |M⁻¹(q)(τ − b(q, q̇)) − M_0⁻¹(τ − b_0)| over the torque box, per joint (exact in τ).
    """
    model, data, lim = robot.model, robot.model.createData(), robot.limits
    tc, te = 0.5 * (lim.tau_max + lim.tau_min), 0.5 * (lim.tau_max - lim.tau_min)
    Q = rng.uniform(qlo, qhi, (m, robot.n))
    V = rng.uniform(vlo, vhi, (m, robot.n))
    V[: m // 2] = np.where(rng.random((m // 2, robot.n)) < 0.5, vlo, vhi)
    R = np.zeros(robot.n)
    for q, v in zip(Q, V):
        Mi = np.linalg.inv(_mass(model, data, q))
        D = Mi - Mi0
        bq = pin.rnea(model, data, q, v, np.zeros(robot.n))
        R = np.maximum(R, np.abs(D @ tc - (Mi @ bq - Mi0 @ b0)) + np.abs(D) @ te)
    return R


def _tube_points(robot, sim, q0, dq0, th, dt, ndir, remainder, rng):
    """Joint positions of the linearised tube's set (table 5): per segment k of width dt the
    velocity set V(s_k) at its right end s_k, Δq(t_j) = dt Σ_{k<=j} v_k, maximising J^T d
    (d: ``ndir`` Fibonacci directions, J at q_0 then at the first answer) and random joint
    directions; (points, R at t_h, the nominal acceleration half-range |M_0⁻¹| (τ_max −
    τ_min)/2).
    """
    model, data, lim = robot.model, robot.model.createData(), robot.limits
    Mi0 = np.linalg.inv(_mass(model, data, q0))
    b0 = pin.rnea(model, data, q0, dq0, np.zeros(robot.n))
    ss = dt * np.arange(1, int(round(th / dt)) + 1)
    Rs = np.zeros((len(ss), robot.n))
    eye = np.eye(robot.n)
    for _it in range(2 if remainder else 0):   # the growing tube, iterated twice
        qlo, qhi, new = q0.copy(), q0.copy(), []
        for s, R in zip(ss, Rs):
            vhi = np.array([_tube_velocity(e, s, dq0, Mi0, b0, R, lim) @ e for e in eye])
            vlo = np.array([_tube_velocity(-e, s, dq0, Mi0, b0, R, lim) @ e for e in eye])
            qlo, qhi = qlo + dt * vlo, qhi + dt * vhi
            new.append(_tube_remainder(robot, q0, dq0, Mi0, b0, np.minimum(qlo, q0),
                                       np.maximum(qhi, q0), np.minimum(vlo, dq0),
                                       np.maximum(vhi, dq0), rng))
        Rs = np.maximum.accumulate(np.array(new), axis=0)
    fid = sim.frame_id()

    def jac(q):
        pin.computeJointJacobians(model, data, q)
        pin.updateFramePlacements(model, data)
        return pin.getFrameJacobian(model, data, fid, pin.LOCAL_WORLD_ALIGNED)[:3]

    def path(w):
        v = np.array([_tube_velocity(w, s, dq0, Mi0, b0, R, lim) for s, R in zip(ss, Rs)])
        return q0 + dt * np.cumsum(v, axis=0)

    P = [q0[None]]
    J0 = jac(q0)
    for d in fibonacci_directions(ndir):
        P.append(path(J0.T @ d))
        P.append(path(jac(P[-1][-1]).T @ d))
    P += [path(w) for w in rng.normal(size=(ndir // 2, robot.n))]
    return np.vstack(P), Rs[-1], np.abs(Mi0) @ (0.5 * (lim.tau_max - lim.tau_min))


def tube_table(robot, dirs, rng, dt: float, ndir: int, horizons: set[float]) -> None:
    """Table 5: the best case of the linearised tube (docs/CORE.md) on the cached `any` truths.

    The nominal is the linear time-invariant system q̈ = M_0⁻¹ (τ − b_0) with the velocity
    limits at every instant: q̇(s) ∈ V(s), Δq(t) = ∫ q̇; the remainder r = M⁻¹(q)(τ − b(q, q̇))
    − M_0⁻¹(τ − b_0) enlarges the acceleration set by [−R, R], R *sampled* over the growing
    tube (a rigorous R is larger). Positions: the exact forward kinematics of points of the
    joint set (an inner estimate of its image: no kinematic remainder). Both columns are
    therefore below what a rigorous version could give.
    """
    truths = [x for x in _truths(dirs) if x[3].horizon in horizons]
    if not truths:
        print("tube table: no `any` truths found (--truths DIR, --tube-horizons)")
        return
    sim = TorqueSimulator(robot, dt=0.005)
    print(f"segments {dt:g} s, {ndir} directions")
    print("| truth | t_h [s] | outer / truth | nominal (R = 0, not valid) / truth | its truth "
          "coverage | nominal ⊕ sampled R / truth | its truth coverage | max_i R_i / "
          "nominal half-range_i at t_h |")
    print("| --- | --- | --- | --- | --- | --- | --- | --- |")
    for name, q, dq, t in sorted(truths, key=lambda x: (x[3].horizon, x[0])):
        th = t.horizon
        outer = ReachableSpaceComputer(robot, ReachableSpaceOptions(model="outer", horizon=th))
        row = [f"{outer.compute(q, dq).volume / t.volume:.2f}"]
        for remainder in (False, True):
            P, R, half = _tube_points(robot, sim, q, dq, th, dt, ndir, remainder, rng)
            h = ConvexHull(sim.positions(P))
            inside = ((t.points @ h.equations[:, :3].T + h.equations[:, 3]) <= 1e-3).all(axis=1)
            row += [f"{h.volume / t.volume:.2f}", f"{inside.mean():.3f}"]
        row.append(f"{np.max(R / half):.2f}")
        print(f"| {name} | {th:g} | " + " | ".join(row) + " |", flush=True)


def _cut_by_qhull(free, A, b):
    """The cut as core/outer.py made it before clip_hull (the reference of table 6): qhull's
    HalfspaceIntersection of the hull's facets and the planes about the Chebyshev centre, and
    the hull of its points; (volume, vertices) or None (empty).
    """
    from scipy.spatial import HalfspaceIntersection

    from reachable_space_ros.core.clipping import chebyshev_center
    HA, Hb = np.vstack([free.normals, A]), np.concatenate([free.offsets, b])
    V = free.vertices
    found = chebyshev_center(HA, Hb, V.min(axis=0), V.max(axis=0))
    if found is None or found[1] <= 1e-9:
        return None
    hs = HalfspaceIntersection(np.hstack([HA, -Hb[:, None]]), found[0])
    h = ConvexHull(hs.intersections)
    return h.volume, h.points[h.vertices]


def cut_table(robot, states, horizons, rng) -> None:
    """Table 6: the cut by environment planes, ``core.outer.cut`` (clipping.clip_hull, today)
    against qhull's HalfspaceIntersection (before), on the same uncut (capped) hull: CPU per
    cut, the largest volume difference and whether the statuses agree.
    """
    from reachable_space_ros.core.outer import OuterBound, cut
    from reachable_space_ros.core.planes import Planes
    bound = OuterBound(robot)
    print("| t_h [s] | planes | cut by clip_hull ms p50 (CPU) | by HalfspaceIntersection | "
          "ratio | max volume difference | statuses equal | n |")
    print("| --- | --- | --- | --- | --- | --- | --- | --- |")
    for th in horizons:
        for k in (1, 10, 100):
            t_c, t_q, diff, same = [], [], 0.0, True
            for q, _dq in states:
                S = bound.vertices(q, th, [robot.tip_frame], [np.zeros(3)])
                hull = bound._bounded_hull(S)   # capped above MAX_VERTICES, as polytope does
                free = cut(hull, None)
                c = free.vertices.mean(axis=0)
                A = rng.normal(size=(k, 3))
                A /= np.linalg.norm(A, axis=1)[:, None]
                b = A @ c + ((free.vertices @ A.T).max(axis=0) - A @ c) * rng.uniform(0.0, 0.9, k)
                planes = Planes(A, b)
                t0 = time.process_time()
                new = cut(hull, planes)
                t1 = time.process_time()
                old = _cut_by_qhull(free, planes.A, planes.b)
                t2 = time.process_time()
                t_c.append(t1 - t0)
                t_q.append(t2 - t1)
                same &= (new is None) == (old is None)
                if new is not None and old is not None:
                    diff = max(diff, abs(new.volume - old[0]))
            print(f"| {th:g} | {k} | {np.median(t_c) * 1e3:.2f} | {np.median(t_q) * 1e3:.2f} | "
                  f"{np.median(t_q) / np.median(t_c):.2f} | {diff:.1e} | {same} | "
                  f"{len(states)} |", flush=True)


def split_table(robot, states, horizons) -> None:
    """Where one outer polytope's time goes (CPU ms, medians over the states, 3 rounds): the
    sweep (``OuterBound.vertices``, its reductions included), qhull of the final set and of
    its vertices alone, the whole ``polytope`` call, and the sizes."""
    from reachable_space_ros.core.hull import _qhull
    from reachable_space_ros.core.outer import OuterBound

    ob = OuterBound(robot)
    args = ([robot.tip_frame], [np.zeros(3)])

    def cpu(fn, *a) -> float:
        t0 = time.process_time()
        fn(*a)
        return (time.process_time() - t0) * 1e3

    print("| t_h [s] | final points p50 | hull vertices p50 | sweep ms | qhull(all) ms | "
          "qhull(vertices) ms | polytope ms | n |")
    print("| --- | --- | --- | --- | --- | --- | --- | --- |")
    for th in horizons:
        rows = []
        for _ in range(3):
            for q, _dq in states:
                S = ob.vertices(q, th, *args)
                V = S[_qhull(S, False).vertices]
                rows.append((len(S), len(V), cpu(ob.vertices, q, th, *args),
                             cpu(_qhull, S, False), cpu(_qhull, V, False),
                             cpu(ob.polytope, q, th, *args, None)))
        m = np.median(np.array(rows, float), axis=0)
        print(f"| {th:g} | {m[0]:.0f} | {m[1]:.0f} | {m[2]:.2f} | {m[3]:.2f} | {m[4]:.2f} | "
              f"{m[5]:.2f} | {len(states)} |", flush=True)


def native_table(robot, states, horizons) -> None:
    """Table 8: the whole ``compute`` of `model: outer` with the C arc cover and hulls
    (core/_outer.c, the default) against numpy and qhull throughout (``OuterBound(native=
    False)``, the path before them), back to back on the same states (alternating, 3 rounds;
    CPU ms, medians), with the largest relative volume difference and whether the statuses
    agree.
    """
    from reachable_space_ros.core.outer import OuterBound

    print("| t_h [s] | qhull path ms p50 (CPU) | C path ms p50 | speed-up | C path p90 | "
          "max rel. volume difference | statuses equal | n |")
    print("| --- | --- | --- | --- | --- | --- | --- | --- |")
    for th in horizons:
        comps = []
        for native in (False, True):
            comp = ReachableSpaceComputer(robot, ReachableSpaceOptions(model="outer",
                                                                       horizon=th))
            comp._outer = OuterBound(robot, native=native)   # the path under test
            comp.compute(*states[0])
            comps.append(comp)
        t = [[], []]
        diff, same = 0.0, True
        for _ in range(3):
            for q, dq in states:
                out = []
                for k, comp in enumerate(comps):
                    t0 = time.process_time()
                    out.append(comp.compute(q, dq))
                    t[k].append(time.process_time() - t0)
                same &= out[0].status == out[1].status
                diff = max(diff, abs(out[1].volume - out[0].volume) / max(out[0].volume, 1e-300))
        a, b = np.median(t[0]) * 1e3, np.median(t[1]) * 1e3
        print(f"| {th:g} | {a:.2f} | {b:.2f} | {a / b:.1f} | {np.percentile(t[1], 90) * 1e3:.2f} "
              f"| {diff:.1e} | {same} | {len(states)} |", flush=True)


def arcs_table(robot, states, horizons, arcs: str) -> None:
    """Table 10: the whole ``compute`` of `model: outer` (C path) per (max_arc_step,
    reduce_above) of ``arcs``, alternated on the same states (10 rounds, the order reversed
    every other round; CPU ms), with each one's volume against the first configuration's.
    """
    from reachable_space_ros.core.outer import OuterBound

    cfgs = [(float(a), int(b)) for a, b in (c.split(":") for c in arcs.split(","))]
    print("| t_h [s] | " + " | ".join(f"step {a:g}, reduce > {b}: ms p50 / p90 / vol x p50 (max)"
                                      for a, b in cfgs) + " | n |")
    print("| --- | " + " | ".join("---" for _ in cfgs) + " | --- |")
    for th in horizons:
        comps = []
        for step, above in cfgs:
            comp = ReachableSpaceComputer(robot, ReachableSpaceOptions(model="outer",
                                                                       horizon=th))
            comp._outer = OuterBound(robot, max_arc_step=step, reduce_above=above)
            comp.compute(*states[0])
            comps.append(comp)
        t: list[list[float]] = [[] for _ in cfgs]
        vol: list[list[float]] = [[] for _ in cfgs]
        for r in range(10):
            for q, dq in states:
                order = range(len(cfgs)) if r % 2 == 0 else reversed(range(len(cfgs)))
                for k in order:
                    t0 = time.process_time()
                    p = comps[k].compute(q, dq)
                    t[k].append(time.process_time() - t0)
                    if r == 0:
                        vol[k].append(p.volume)
        base = np.array(vol[0])
        cells = []
        for k in range(len(cfgs)):
            x = np.array(vol[k]) / base
            cells.append(f"{np.median(t[k]) * 1e3:.2f} / {np.percentile(t[k], 90) * 1e3:.2f} / "
                         f"{np.median(x):.4f} ({x.max():.4f})")
        print(f"| {th:g} | " + " | ".join(cells) + f" | {len(states)} |", flush=True)


def bracket_table(robot, horizons, configs: int, rng) -> None:
    """Table 9, for horizons without a truth: on the states of ``evaluate --truth --seed 0``
    (configurations 0..configs-1, at rest), Vol(outer) / the joint box's image (as table 2:
    the hull of the forward kinematics of 4,000 box corners and 4,000 random box points; the
    `any` set lies inside the box image, so outer / truth is at least about this) and Vol(outer)
    / CH(sampled `any` trajectories) (tracking and bang-bang laws as table 1: an inner estimate,
    so an upper one of outer / truth, if a weak one), and how far a sample lies outside.
    """
    sim = TorqueSimulator(robot, dt=0.005)
    print("| t_h [s] | configuration | outer [L] | outer / box image | outer / CH(samples) | "
          "samples outside [mm] |")
    print("| --- | --- | --- | --- | --- | --- |")
    for th in horizons:
        outer = ReachableSpaceComputer(robot, ReachableSpaceOptions(model="outer", horizon=th))
        for i in range(configs):
            q, dq = sample_state(robot, 0, i)
            p = outer.compute(q, dq)
            box = _box_image_volume(robot, sim, q, th, rng, 4000)
            X = _any_samples(robot, q, dq, th, rng, 48, 64)
            out = max(0.0, float((X @ p.normals.T - p.offsets).max()))
            print(f"| {th:g} | {i} | {p.volume * 1e3:.1f} | {p.volume / box:.2f} | "
                  f"{p.volume / ConvexHull(X).volume:.2f} | {out * 1e3:.2f} |", flush=True)


TABLES = ("cost", "truth", "acceleration", "coupled", "tube", "cut", "split", "native",
          "bracket", "arcs", "parallelotope")


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--configs", type=int, default=20)
    ap.add_argument("--horizons", default="0.05,0.15,0.25,0.5,1.0")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--truths", nargs="*", default=[],
                    help="directories of cached `any` truths (states.json, truth-any-c*-h*.npz)")
    ap.add_argument("--tube-dt", type=float, default=0.01, help="table 5: segment width [s]")
    ap.add_argument("--tube-directions", type=int, default=20, help="table 5: directions")
    ap.add_argument("--tube-horizons", default="0.05,0.15",
                    help="table 5: the truths' horizons it runs on (minutes per horizon)")
    ap.add_argument("--arcs", default="0.35:1000,0.37:800",
                    help="table arcs: max_arc_step:reduce_above configurations, the first the "
                         "reference of the volumes")
    ap.add_argument("--tables", default=",".join(TABLES[:4]),
                    help=f"comma-separated subset of {','.join(TABLES)}")
    args = ap.parse_args()
    tables = args.tables.split(",")
    if not set(tables) <= set(TABLES):
        ap.error(f"--tables: choose from {','.join(TABLES)}")
    robot = RobotModel.panda()
    lim = robot.limits
    rng = np.random.default_rng(args.seed)
    states = [(lim.q_min + (lim.q_max - lim.q_min) * rng.uniform(0.15, 0.85, robot.n),
               lim.dq_max * rng.uniform(-0.5, 0.5, robot.n)) for _ in range(args.configs)]
    horizons = [float(h) for h in args.horizons.split(",")]
    print(f"command: PYTHONPATH=.:test python benchmarks/bench_outer.py --configs {args.configs} "
          f"--horizons {args.horizons} --seed {args.seed} --tables {args.tables}"
          + (f" --tube-dt {args.tube_dt:g} --tube-directions {args.tube_directions} "
             f"--tube-horizons {args.tube_horizons}" if "tube" in tables else "")
          + (f" --arcs {args.arcs}" if "arcs" in tables else "")
          + (f" --truths {' '.join(args.truths)}" if args.truths else ""))
    for name in tables:
        if name == "cost":
            cost_table(robot, states, horizons, rng)
        elif name == "truth":
            truth_table(robot, args.truths, rng, args.configs, horizons)
        elif name == "acceleration":
            acceleration_table(robot, states, horizons)
        elif name == "cut":
            cut_table(robot, states, horizons, rng)
        elif name == "split":
            split_table(robot, states, horizons)
        elif name == "native":
            native_table(robot, states, horizons)
        elif name == "bracket":
            bracket_table(robot, horizons, args.configs, rng)
        elif name == "arcs":
            arcs_table(robot, states, horizons, args.arcs)
        elif name == "parallelotope":
            parallelotope_table(robot, args.truths, rng, horizons)
        elif name == "tube":
            keep = {float(h) for h in args.tube_horizons.split(",")}
            tube_table(robot, args.truths, rng, args.tube_dt, args.tube_directions, keep)
        else:
            coupled_table(robot, args.truths, rng)
        print()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
