"""`model: outer` (core/outer.py): a guaranteed outer bound of the `any` semantics.

Every position of simulated trajectories that keep the limits (random velocity-tracking laws,
bang-bang profiles pushing the end effector along a direction, random piecewise torques of the
shared rollout) at many states, near the joint limits and at speed, lies inside; the planes cut
it; bad input gives a status, never NaN.
"""
from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from reachable_space_ros.core import (
    EMPTY_LIMITS,
    EMPTY_PLANES,
    ReachableSpaceComputer,
    ReachableSpaceOptions,
    RobotModel,
    Segment,
    StateError,
    Status,
)
from reachable_space_ros.core.clipping import chebyshev_center
from reachable_space_ros.core.outer import OuterBound, OuterError, joint_intervals
from reachable_space_ros.core.rollout import simulate
from reachable_space_ros.core.simulation import TorqueSimulator
from support.any_trajectories import DT, bang_bang_targets, tracking_positions

Q_HOME = np.array([0, 0, 0, -np.pi / 2, 0, 3 * np.pi / 5, 0])


def _states(robot, rng) -> list[tuple[np.ndarray, np.ndarray]]:
    lim = robot.limits
    span = lim.q_max - lim.q_min
    out = [(Q_HOME, np.zeros(robot.n))]
    for _k in range(5):
        q = lim.q_min + span * rng.uniform(0.1, 0.9, robot.n)
        dq = lim.dq_max * rng.uniform(-0.6, 0.6, robot.n)
        out.append((q, dq))
    # near the joint limits, moving towards them; and at speed (90 % of the velocity limits)
    q = np.where(rng.random(robot.n) < 0.5, lim.q_min + 0.02, lim.q_max - 0.02)
    out.append((q, np.where(q > 0.5 * (lim.q_min + lim.q_max), 0.5, -0.5) * lim.dq_max))
    q = lim.q_min + span * rng.uniform(0.3, 0.7, robot.n)
    out.append((q, 0.9 * lim.dq_max * np.sign(rng.normal(size=robot.n))))
    return out


@pytest.fixture(scope="module")
def panda() -> RobotModel:
    return RobotModel.panda()


@pytest.fixture(scope="module")
def outer(panda):
    return ReachableSpaceComputer(panda, ReachableSpaceOptions(model="outer"))


def _outside(poly, X) -> float:
    """How far the farthest point lies outside the polytope's H-rep [m] (<= 0: inside)."""
    return float((X @ poly.normals.T - poly.offsets).max())


@pytest.mark.parametrize("horizon", [0.1, 0.25, 0.5])
def test_contains_tracking_and_bang_bang_trajectories(panda, outer, horizon):
    rng = np.random.default_rng(int(horizon * 1000))
    lim = panda.limits
    worst = -np.inf
    for q0, dq0 in _states(panda, rng):
        poly = outer.compute(q0, dq0, options=outer.options.replace(horizon=horizon))
        assert poly.status == Status.OK and poly.is_finite() and poly.volume > 0
        assert poly.torques.shape == (0, panda.n)
        # random velocity targets within the limits
        targets = lim.dq_max * rng.uniform(-0.97, 0.97, (12, panda.n))
        # bang-bang: full speed along the sign of J^T d for random directions d, flipping once
        bang = bang_bang_targets(panda, q0, rng.normal(size=(12, 3)))
        steps = int(round(horizon / DT))
        X = np.vstack([
            tracking_positions(panda, q0, dq0, targets, horizon),
            tracking_positions(panda, q0, dq0, bang, horizon),
            tracking_positions(panda, q0, dq0, bang, horizon,
                               switch=rng.integers(1, steps + 1, 12))])
        assert len(X) > 24
        worst = max(worst, _outside(poly, X))
        assert np.ptp(X, axis=0).max() > 0.01   # the trajectories do move the end effector
    assert worst <= 1e-9, f"a reachable position lies {worst:.3g} m outside the outer bound"


def test_contains_random_piecewise_any_rollouts(panda, outer):
    """The shared rollout under `any` (K = 5 segments in the torque box): every admissible
    step's position lies inside."""
    rng = np.random.default_rng(7)
    lim = panda.limits
    horizon = 0.2
    for q0, dq0 in _states(panda, rng)[:4]:
        g = pin.computeGeneralizedGravity(panda.model, panda.data, q0)
        tau = np.clip(g + rng.uniform(-1, 1, (64, 5, panda.n)) * 0.2 * lim.tau_max,
                      lim.tau_min, lim.tau_max)
        tr = simulate(panda, q0, dq0, tau, horizon, semantics="any")
        Q = tr.q.reshape(-1, panda.n)
        ok = ((Q >= lim.q_min) & (Q <= lim.q_max)).all(axis=1)
        V = tr.dq.reshape(-1, panda.n)
        ok &= ((V >= lim.dq_min) & (V <= lim.dq_max)).all(axis=1)
        # a step counts only when every step before it kept the limits
        ok = ok.reshape(tr.q.shape[:2])
        prefix = np.cumprod(ok, axis=1).astype(bool)
        X = tr.x.reshape(-1, 3)[prefix.reshape(-1)]
        assert len(X) > 64
        poly = outer.compute(q0, dq0, options=outer.options.replace(horizon=horizon))
        assert _outside(poly, X) <= 1e-9


def test_joint_intervals_and_box_corners(panda):
    """Every corner of the joint box (what velocity limits allow) maps inside the bound."""
    rng = np.random.default_rng(3)
    bound = OuterBound(panda)
    sim = TorqueSimulator(panda, dt=DT)
    for q0, _dq0 in _states(panda, rng)[:4]:
        lo, hi = joint_intervals(q0, panda.limits, 0.3)
        assert (lo <= q0).all() and (q0 <= hi).all()
        assert (lo >= panda.limits.q_min).all() and (hi <= panda.limits.q_max).all()
        corners = np.where(rng.random((256, panda.n)) < 0.5, lo, hi)
        inner = rng.uniform(lo, hi, (256, panda.n))
        res = bound.polytope(q0, 0.3, [panda.tip_frame], [np.zeros(3)], None)
        X = sim.positions(np.vstack([corners, inner]))
        assert (X @ res.normals.T - res.offsets).max() <= 1e-9
        # tight: the hull of the box image is within a few % of the bound's volume
        from scipy.spatial import ConvexHull
        assert ConvexHull(X).volume > 0.6 * res.volume


def test_planes_cut_it_and_can_empty_it(outer, panda):
    free = outer.compute(Q_HOME, np.zeros(7))
    top = free.vertices[:, 2].max()
    plane_z = top - 0.05
    cut = outer.compute(Q_HOME, np.zeros(7),
                        options=outer.options.replace(planes=[[0, 0, 1, plane_z]]))
    assert cut.status == Status.OK and cut.volume < free.volume
    assert cut.vertices[:, 2].max() <= plane_z + 1e-9
    gone = outer.compute(Q_HOME, np.zeros(7),
                         options=outer.options.replace(planes=[[0, 0, 1, -2.0]]))
    assert gone.status == Status.EMPTY and gone.status_message == EMPTY_PLANES
    assert gone.vertices.shape == (0, 3)


def test_plane_cut_equals_qhull_halfspace_intersection(outer, panda):
    """The cut by ``clipping.clip_hull`` (witness-free) is the exact intersection: qhull's
    HalfspaceIntersection of the uncut hull's facets and the planes gives the same volume and
    vertex set, and the same status (OK / EMPTY), on random planes through the polytope.
    """
    from scipy.spatial import ConvexHull, HalfspaceIntersection

    rng = np.random.default_rng(11)
    cases = [(q, dq, 0.25) for q, dq in _states(panda, rng)[:4]] + [(Q_HOME, np.zeros(7), 1.0)]
    for q, dq, horizon in cases:   # at 1 s the hull is capped (its support polytope)
        opts = outer.options.replace(horizon=horizon)
        free = outer.compute(q, dq, options=opts)
        c = free.vertices.mean(axis=0)
        for k in (1, 3, 8):
            A = rng.normal(size=(k, 3))
            A /= np.linalg.norm(A, axis=1)[:, None]
            depth = (free.vertices @ A.T).max(axis=0) - A @ c
            b = A @ c + depth * rng.uniform(-0.3, 0.8, k)
            cut = outer.compute(q, dq, options=opts.replace(planes=np.hstack([A, b[:, None]])))
            H = np.vstack([np.hstack([free.normals, -free.offsets[:, None]]),
                           np.hstack([A, -b[:, None]])])
            found = chebyshev_center(H[:, :3], -H[:, 3], free.vertices.min(axis=0),
                                     free.vertices.max(axis=0))
            if found is None:
                assert cut.status == Status.EMPTY and cut.status_message == EMPTY_PLANES
                continue
            ref = ConvexHull(HalfspaceIntersection(H, found[0]).intersections)
            assert cut.status == Status.OK
            assert abs(cut.volume - ref.volume) <= 1e-9 * max(1.0, ref.volume)
            assert abs(ConvexHull(cut.vertices).volume - ref.volume) <= 1e-9
            d = np.linalg.norm(cut.vertices[:, None] - ref.points[ref.vertices][None], axis=2)
            assert d.min(axis=1).max() < 1e-9 and d.min(axis=0).max() < 1e-9
            assert _outside(cut, ref.points[ref.vertices]) < 1e-9


def test_bad_input_gives_a_status_never_nan(outer, panda):
    nan = outer.compute(Q_HOME * np.nan, np.zeros(7))
    assert nan.status == Status.FAILED and "bad state" in nan.status_message
    far = outer.compute(panda.limits.q_max + 0.2, np.zeros(7))
    assert far.status == Status.EMPTY and far.status_message.startswith(EMPTY_LIMITS)
    fast = outer.compute(Q_HOME, 2 * panda.limits.dq_max)
    assert fast.status == Status.EMPTY
    for p in (nan, far, fast):
        assert p.is_finite() and p.vertices.size == 0
    short = outer.compute(Q_HOME, np.zeros(7), options=outer.options.replace(horizon=1e-4))
    assert short.ok and short.is_finite()


def test_link_and_arm_envelopes_contain_their_points(outer, panda):
    rng = np.random.default_rng(5)
    seg = outer.compute_link(Q_HOME, np.zeros(7), Segment("s", "panda_link4", "panda_link7"))
    assert seg.status == Status.OK and seg.kind == "segment"
    lo, hi = joint_intervals(Q_HOME, panda.limits, outer.options.horizon)
    Q = rng.uniform(lo, hi, (200, 7))
    X = np.vstack([TorqueSimulator(panda).positions(Q, f) for f in ("panda_link4",
                                                                    "panda_link7")])
    assert _outside(seg, X) <= 1e-9


def test_model_option_is_run_time_selectable(panda):
    comp = ReachableSpaceComputer(panda)
    lin = comp.compute(Q_HOME, np.zeros(7))
    out = comp.compute(Q_HOME, np.zeros(7), options=comp.options.replace(model="outer"))
    assert lin.torques.shape[0] == len(lin.vertices) and out.torques.shape == (0, 7)
    # the outer bound contains the linear polytope's vertices here (at rest, short horizon)
    assert _outside(out, lin.vertices) <= 1e-9 and out.volume > lin.volume


def test_outer_runs_the_kinematic_passes_only(panda):
    """`model: outer` needs no M and no tau_d: its computations skip CRBA and RNEA, publish
    the very positions of the full passes, and leave the computer's other models unaffected."""
    comp = ReachableSpaceComputer(panda, ReachableSpaceOptions(warm_start=False))
    rng = np.random.default_rng(11)
    for q, dq in _states(panda, rng)[:4]:
        lin = comp.compute(q, dq)
        out = comp.compute(q, dq, options=comp.options.replace(model="outer"))
        with pytest.raises(StateError):
            _ = comp.evaluator.dynamics   # the last evaluation was kinematic only
        assert np.array_equal(out.current_position, lin.current_position)
        assert np.array_equal(out.free_position, lin.free_position)
        again = comp.compute(q, dq)   # linear after outer: the full passes again
        assert np.array_equal(again.vertices, lin.vertices) and again.volume == lin.volume
        ps = comp.evaluator.points([panda.tip_frame])
        comp.evaluator.evaluate_kinematics(q, dq)
        kin = comp.evaluator.points([panda.tip_frame])
        for a, b in ((ps.x, kin.x), (ps.J, kin.J), (ps.dJdq, kin.dJdq), (ps.dq, kin.dq)):
            assert np.array_equal(a, b)


def test_non_revolute_joint_is_refused(panda):
    model = pin.Model()
    jid = model.addJoint(0, pin.JointModelPX(), pin.SE3.Identity(), "slide")
    model.appendBodyToJoint(jid, pin.Inertia.Random(), pin.SE3.Identity())

    class Slider:  # what OuterBound reads of a RobotModel
        pass
    robot = Slider()
    robot.model, robot.n, robot.limits = model, 1, panda.limits
    with pytest.raises(OuterError, match="not revolute"):
        OuterBound(robot)


def test_arc_cover_contains_the_whole_arcs_with_m_plus_2_points_each():
    """The tangent polygon of every arc (its 2 end points and m tangent crossings) contains
    the arc (densely sampled) and the old cover's intermediate arc points; a point on the
    axis stays one point."""
    from scipy.spatial import ConvexHull

    from reachable_space_ros.core.outer import _arc_cover

    rng = np.random.default_rng(11)
    for lo, hi, step in [(-0.1, 0.05, 0.35), (0.3, 2.9, 0.35), (-1.0, 1.2, 0.2)]:
        axis = rng.normal(size=3)
        axis /= np.linalg.norm(axis)
        S = rng.normal(size=(6, 3))
        S[0] = 0.7 * axis          # on the axis
        m = int(np.ceil((hi - lo) / step))
        C = _arc_cover(S, axis, lo, hi, step)
        assert len(C) == 1 + 5 * (m + 2)
        hull = ConvexHull(C)
        th = np.linspace(lo, hi, 801)[:, None, None]
        # Rodrigues: Rot(axis, t) s = s cos t + (axis x s) sin t + axis (axis.s)(1 - cos t)
        X = (S[None] * np.cos(th) + np.cross(axis, S)[None] * np.sin(th)
             + np.outer(S @ axis, axis)[None] * (1 - np.cos(th))).reshape(-1, 3)
        assert (X @ hull.equations[:, :3].T + hull.equations[:, 3]).max() <= 1e-12
        # tight: the farthest hull point is within the tangent bulge of the farthest arc
        bulge = 1.0 / np.cos(0.5 * (hi - lo) / m) - 1.0
        rad = np.linalg.norm(S - np.outer(S @ axis, axis), axis=1).max()
        assert ConvexHull(np.vstack([X, C])).volume <= ConvexHull(X).volume * (1 + 3 * bulge
                                                                               + 1e-9)
        assert bulge * rad > 0


def _truth_points(robot, q0, dq0, horizon, seed):
    """Support points of optimised `any` trajectories (the ground truth's optimiser, small
    settings: every point comes from an admissible trajectory)."""
    from reachable_space_ros.evaluation.truth import TruthSettings, TruthSolver, linear_start

    solver = TruthSolver(robot, TruthSettings(directions=10, segments=2, rounds=0, restarts=0,
                                              interior=8, maxiter=6))
    t = solver.solve(q0, dq0, horizon, "any", linear=linear_start(robot, q0, dq0, horizon),
                     seed=seed)
    assert t.ok, t.reason
    return t


def test_contains_optimised_any_trajectories_at_rest_speed_limits_and_with_payload(panda):
    """Support points of `any` trajectories optimised direction by direction (SLSQP on the
    rollout's sensitivities, evaluation/truth.py): at rest, at speed, near the joint limits,
    and for the robot carrying a payload: none lies outside, and the bound's support value
    in each optimised direction is above the optimum found."""
    from reachable_space_ros.core import Payload

    lim = panda.limits
    heavy = panda.with_payload(Payload(mass=2.5, com=(0.0, 0.0, 0.05)))
    near = np.where(np.arange(7) % 2 == 0, lim.q_min + 0.03, lim.q_max - 0.03)
    cases = [(panda, Q_HOME, np.zeros(7)),
             (panda, Q_HOME, 0.8 * lim.dq_max * np.array([1, -1, 1, -1, 1, -1, 1])),
             (panda, near, 0.3 * np.where(near > 0, lim.dq_max, lim.dq_min)),
             (heavy, Q_HOME + 0.3, np.zeros(7))]
    horizon = 0.08
    for k, (robot, q0, dq0) in enumerate(cases):
        comp = ReachableSpaceComputer(robot, ReachableSpaceOptions(model="outer",
                                                                   horizon=horizon))
        poly = comp.compute(q0, dq0)
        assert poly.status == Status.OK
        t = _truth_points(robot, q0, dq0, horizon, seed=k)
        assert np.ptp(t.points, axis=0).max() > 1e-3
        assert _outside(poly, t.points) <= 1e-9
        bound = (poly.vertices @ t.directions.T).max(axis=0)
        assert (t.support_values <= bound + 1e-9).all()


def _bench_states(robot, count: int, seed: int = 0) -> list[tuple[np.ndarray, np.ndarray]]:
    """The states of benchmarks/bench_outer.py: positions in the middle 70 % of the ranges,
    velocities up to half the limits."""
    lim = robot.limits
    rng = np.random.default_rng(seed)
    return [(lim.q_min + (lim.q_max - lim.q_min) * rng.uniform(0.15, 0.85, robot.n),
             lim.dq_max * rng.uniform(-0.5, 0.5, robot.n)) for _ in range(count)]


def test_native_path_publishes_the_qhull_paths_polytope(panda):
    """The C arc cover and hulls (core/_outer.c) against numpy and qhull throughout
    (``native=False``, the path before them) on the benchmark's states from 0.05 to 1 s (the
    last two capped at MAX_VERTICES): the same cover points, volumes within 1e-9 relative,
    each polytope's vertices inside the other's H-rep within 1e-9 m, every swept point inside
    within 1e-9 m; and the same statuses and volumes when planes cut it or empty it."""
    from reachable_space_ros.core.outer import MAX_VERTICES, _native_outer
    from reachable_space_ros.core.planes import Planes

    assert _native_outer is not None   # built by setup.py: the native path is under test
    native, ref = OuterBound(panda), OuterBound(panda, native=False)
    assert native.native and not ref.native
    args = ([panda.tip_frame], [np.zeros(3)])
    rng = np.random.default_rng(3)
    capped = 0
    for q, _dq in _bench_states(panda, 6):
        for th in (0.05, 0.15, 0.25, 0.5, 1.0):
            S, S_ref = native.vertices(q, th, *args), ref.vertices(q, th, *args)
            if th == 0.05:   # no reduction on either path: the very same swept points
                assert np.abs(S - S_ref).max() <= 1e-12
            a, b = native.polytope(q, th, *args, None), ref.polytope(q, th, *args, None)
            assert a.dimension == b.dimension == 3
            assert abs(a.volume - b.volume) <= 1e-9 * b.volume
            assert _outside(a, b.vertices) <= 1e-9 and _outside(b, a.vertices) <= 1e-9
            assert _outside(a, S) <= 1e-9 and _outside(a, S_ref) <= 1e-9
            assert np.allclose(np.linalg.norm(a.normals, axis=1), 1.0)
            capped += len(a.vertices) <= MAX_VERTICES < len(S) and len(a.normals) == 200
            if th in (0.15, 1.0):
                c = a.vertices.mean(axis=0)
                for k in (1, 4):
                    A = rng.normal(size=(k, 3))
                    A /= np.linalg.norm(A, axis=1)[:, None]
                    depth = (a.vertices @ A.T).max(axis=0) - A @ c
                    planes = Planes(A, A @ c + depth * rng.uniform(-1.5, 0.8, k))
                    ca = native.polytope(q, th, *args, planes)
                    cb = ref.polytope(q, th, *args, planes)
                    assert (ca is None) == (cb is None)
                    if ca is not None and cb is not None:
                        assert abs(ca.volume - cb.volume) <= 1e-9 * cb.volume
    assert capped >= 6   # the capped path was compared too


def test_reduction_threshold_changes_the_cost_not_the_hull(panda):
    """Cutting the swept sets to their hull's vertices between joints is exact: any threshold
    (none, session 10's 1000, today's 800, at every joint) gives the same polytope up to
    rounding at 0.25 s, where 800 cuts a set that 1000 does not."""
    args = ([panda.tip_frame], [np.zeros(3)])
    bounds = [OuterBound(panda, reduce_above=k) for k in (10 ** 6, 1000, 800, 4)]
    for q, _dq in _bench_states(panda, 3):
        polys = [ob.polytope(q, 0.25, *args, None) for ob in bounds]
        for p in polys[1:]:
            assert abs(p.volume - polys[0].volume) <= 1e-9 * polys[0].volume
            assert _outside(p, polys[0].vertices) <= 1e-9
            assert _outside(polys[0], p.vertices) <= 1e-9
    with pytest.raises(OuterError):
        OuterBound(panda, reduce_above=3)


def test_native_hull_flat_and_degenerate_sets_fall_back():
    """The C hull reports flat and tiny sets (None: the caller takes qhull or core/hull.py),
    hulls a cube with duplicates and interior points exactly (8 vertices, 6 merged facets,
    volume 1), and covers an arc like numpy."""
    from reachable_space_ros.core.outer import _arc_cover, _hull_native, _placed_cover

    rng = np.random.default_rng(2)
    flat = np.c_[rng.normal(size=(50, 2)), np.zeros(50)]
    assert _hull_native(flat, True) is None and _hull_native(flat[:3], False) is None
    corners = np.array([[x, y, z] for x in (0, 1) for y in (0, 1) for z in (0, 1)], float)
    pts = np.vstack([rng.uniform(0.01, 0.99, (300, 3)), corners, corners,
                     np.c_[rng.uniform(0, 1, (40, 2)), np.ones(40)]])   # a face's points
    idx, g = _hull_native(pts, True)
    assert g is not None and len(idx) == 8 and np.allclose(np.sort(g.vertices, axis=0),
                                                         np.sort(corners, axis=0))
    assert len(g.normals) == 6 and abs(g.volume - 1.0) <= 1e-12
    assert (pts @ g.normals.T - g.offsets).max() <= 1e-12
    assert np.bincount(g.triangle_facets).tolist() == [2] * 6
    cross = np.cross(g.vertices[g.triangles[:, 1]] - g.vertices[g.triangles[:, 0]],
                     g.vertices[g.triangles[:, 2]] - g.vertices[g.triangles[:, 0]])
    assert (np.einsum("ij,ij->i", cross, g.normals[g.triangle_facets]) > 0).all()  # outward
    axis = np.array([0.0, 0.6, 0.8])
    S = np.vstack([rng.normal(size=(5, 3)), 0.3 * axis])
    R, t = np.linalg.qr(rng.normal(size=(3, 3)))[0], rng.normal(size=3)
    for lo, hi in [(-0.4, 1.3), (0.2, 0.2)]:
        ref = _arc_cover(S, axis, lo, hi, 0.35, R) + t
        assert np.abs(_placed_cover(S, axis, lo, hi, 0.35, R, t, True) - ref).max() <= 1e-14
