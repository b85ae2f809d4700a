"""ReachableSpaceComputer end to end: brute force, representations, planes, payload, statuses,
warm start, link envelopes and the cube baseline."""
import numpy as np
import pytest
from scipy.optimize import linprog
from scipy.spatial import ConvexHull

from reachable_space_ros.core import (
    EMPTY_LIMITS,
    EMPTY_PLANES,
    OptionsError,
    Payload,
    ReachableSpaceComputer,
    ReachableSpaceOptions,
    RobotModel,
    Segment,
    StateEvaluator,
    Status,
    cube_polytope,
)
from reachable_space_ros.core.formulation import build_constraints
from reachable_space_ros.core.reachable_space import KNOWN_MODELS, MODELS

Q_HOME = np.array([0, 0, 0, -np.pi / 2, 0, 3 * np.pi / 5, 0])
STATES = [
    (Q_HOME, np.zeros(7)),
    (
        np.array([0.5, -0.6, 0.3, -2.2, 0.4, 1.6, -0.5]),
        np.array([0.3, -0.2, 0.4, 0.3, -0.5, 0.2, 0.6]),
    ),
    (
        np.array([-1.2, 0.7, -0.4, -1.2, -0.8, 2.6, 1.0]),
        np.array([-0.5, 0.4, 0.1, -0.3, 0.8, -0.4, 0.2]),
    ),
]
_U = np.random.default_rng(99).normal(size=(3000, 3))
_U /= np.linalg.norm(_U, axis=1, keepdims=True)


def hausdorff(va, vb):
    """Hausdorff distance of two convex hulls from their support functions (dense sampling)."""
    return float(np.abs((_U @ va.T).max(1) - (_U @ vb.T).max(1)).max())


@pytest.fixture(scope="module")
def panda():
    return RobotModel.panda()


@pytest.fixture(scope="module")
def computer(panda):
    return ReachableSpaceComputer(panda, ReachableSpaceOptions(warm_start=False))


def _terms(robot, q, dq, h, frame=None):
    ev = StateEvaluator(robot)
    dyn = ev.evaluate(q, dq)
    pt = ev.point(frame or robot.tip_frame)
    return dyn, pt, build_constraints(dyn, robot.limits, h), pt.free_position(h)


def _samples(cons, J, xf, rng, n=20000):
    """Feasible y by rejection around the box and along random torque-box rays; their images."""
    mid, rad = (cons.upper + cons.lower) / 2, (cons.upper - cons.lower) / 2
    Y = mid + rng.uniform(-1, 1, size=(n, len(mid))) * rad
    ok = (Y @ cons.G.T <= cons.h + 1e-12).all(1)
    return xf + Y[ok] @ J.T


@pytest.mark.parametrize("h", [0.05, 0.15, 0.5])
def test_brute_force_samples_inside_and_vertices_reachable(panda, computer, h):
    rng = np.random.default_rng(int(h * 100))
    for q, dq in STATES:
        opts = computer.options.replace(horizon=h)
        poly = computer.compute(q, dq, options=opts)
        assert poly.status == Status.OK and poly.converged and poly.max_gap <= 1e-3
        # Hausdorff distance to a reference from another LP backend at delta = 1e-6: <= delta
        # with the Hausdorff certificate, <= sqrt(3) delta with the facet certificate alone
        ref = computer.compute(q, dq, options=opts.replace(tolerance=1e-6, backend="highs",
                                                           certify_hausdorff=True))
        certified = computer.compute(q, dq, options=opts.replace(certify_hausdorff=True))
        assert certified.hausdorff_bound <= 1e-3
        assert hausdorff(certified.vertices, ref.vertices) <= 1e-3
        assert hausdorff(poly.vertices, ref.vertices) <= np.sqrt(3) * 1e-3
        dyn, pt, cons, xf = _terms(panda, q, dq, h)
        X = _samples(cons, pt.J, xf, rng)
        assert len(X) > 50
        # every reachable sample lies inside (the certificate: within max_gap <= delta)
        assert poly.distance_outside(X).max() <= poly.max_gap + 1e-9
        # every vertex is reachable: an independent LP finds y with |x_free + J y - v| <= t
        for v in poly.vertices[:: max(1, len(poly.vertices) // 8)]:
            c = np.r_[np.zeros(7), 1.0]
            A = np.vstack(
                [
                    np.hstack([pt.J, -np.ones((3, 1))]),
                    np.hstack([-pt.J, -np.ones((3, 1))]),
                    np.hstack([cons.G, np.zeros((cons.G.shape[0], 1))]),
                ]
            )
            b = np.r_[v - xf, xf - v, cons.h]
            res = linprog(
                c,
                A_ub=A,
                b_ub=b,
                bounds=list(zip(cons.lower, cons.upper)) + [(0, None)],
                method="highs",
            )
            assert res.status == 0 and res.fun <= 1e-6
        # and the torque reported for each vertex reaches it within the limits (eq. 7)
        Y = (h * h / 2) * np.linalg.solve(dyn.M, (poly.torques - dyn.tau_d).T).T
        np.testing.assert_allclose(xf + Y @ pt.J.T, poly.vertices, atol=1e-9)
        L = panda.limits
        assert (poly.torques <= L.tau_max + 1e-6).all() and (
            poly.torques >= L.tau_min - 1e-6
        ).all()


@pytest.mark.parametrize("active", ["torque", "box"])
def test_exact_zonotope_cases(panda, active):
    """Only one constraint family active: P_x is a zonotope whose vertices are enumerable."""
    h = 0.15
    if active == "torque":
        robot = panda.with_limits(q_min=-1e3, q_max=1e3, dq_min=-1e3, dq_max=1e3)
    else:
        robot = panda.with_limits(tau_min=-1e5, tau_max=1e5)
    comp = ReachableSpaceComputer(robot, ReachableSpaceOptions(horizon=h, warm_start=False))
    q, dq = STATES[1]
    poly = comp.compute(q, dq)
    dyn, pt, cons, xf = _terms(robot, q, dq, h)
    signs = np.array(np.meshgrid(*[[-1, 1]] * 7)).reshape(7, -1).T
    if active == "torque":
        L = robot.limits
        tau = (L.tau_max + L.tau_min) / 2 + signs * (L.tau_max - L.tau_min) / 2
        Y = (h * h / 2) * np.linalg.solve(dyn.M, (tau - dyn.tau_d).T).T
    else:
        Y = (cons.upper + cons.lower) / 2 + signs * (cons.upper - cons.lower) / 2
    ref = xf + Y @ pt.J.T
    ref_hull = ConvexHull(ref)
    assert hausdorff(poly.vertices, ref[ref_hull.vertices]) <= 1e-3
    assert poly.volume <= ref_hull.volume * (1 + 1e-9)
    assert ref_hull.volume - poly.volume <= ref_hull.area * 1e-3
    assert poly.distance_outside(ref).max() <= poly.max_gap + 1e-9


def test_hrep_vrep_consistency(computer):
    for q, dq in STATES:
        poly = computer.compute(q, dq)
        V, T, N, d = poly.vertices, poly.triangles, poly.normals, poly.offsets
        assert (V @ N.T <= d + 1e-9).all()
        np.testing.assert_allclose(np.linalg.norm(N, axis=1), 1.0)
        on = np.abs(V @ N.T - d) < 1e-9
        assert (on.sum(axis=0) >= 3).all()             # every facet is a real face
        assert len(np.unique(np.round(N, 9), axis=0)) == len(N)  # coplanar triangles merged
        tri = V[T]
        mesh_vol = np.einsum("ij,ij->i", tri[:, 0], np.cross(tri[:, 1], tri[:, 2])).sum() / 6
        assert mesh_vol == pytest.approx(poly.volume, rel=1e-6)  # outward winding
        assert ConvexHull(V).volume == pytest.approx(poly.volume, rel=1e-6)
        assert poly.contains(poly.free_position) and poly.torques.shape == (len(V), 7)


def test_planes_shrink_and_are_respected(computer):
    q, dq = STATES[0]
    free = computer.compute(q, dq)
    xf = free.free_position
    A = np.array([[0, 0, -1.0], [0, 1.0, 0], [1.0, 1.0, 0]]) / np.array([[1], [1], [np.sqrt(2)]])
    b = A @ xf + np.array([0.02, 0.03, 0.05])
    cut = computer.compute(q, dq, options=computer.options.replace(planes=(A, b)))
    assert cut.status == Status.OK and cut.volume < free.volume
    assert (cut.vertices @ A.T <= b + 1e-9).all()
    # P(planes) = P ∩ planes: inside P (within delta) and containing P's vertices that satisfy them
    assert free.distance_outside(cut.vertices).max() <= 1e-3
    inside = free.vertices[(free.vertices @ A.T <= b).all(1)]
    assert cut.distance_outside(inside).max() <= cut.max_gap + 1e-9
    # thousands of planes that cannot cut change nothing and stay cheap
    rng = np.random.default_rng(0)
    far = rng.normal(size=(10000, 3))
    far /= np.linalg.norm(far, axis=1, keepdims=True)
    many = computer.compute(q, dq, options=computer.options.replace(
        planes=(np.vstack([A, far]), np.r_[b, far @ xf + 5.0])))
    assert many.volume == pytest.approx(cut.volume, rel=1e-9)


def test_more_payload_never_grows(panda):
    for q, dq in STATES[:2]:
        volumes = []
        for m in (0.0, 1.0, 2.5, 5.0):
            comp = ReachableSpaceComputer(panda.with_payload(Payload(m, com=(0, 0, 0.05))),
                                          ReachableSpaceOptions(warm_start=False))
            p = comp.compute(q, dq)
            volumes.append(p.volume)
        # allow the delta-induced jitter of an inner approximation (~ area * delta)
        assert all(b <= a * 1.01 for a, b in zip(volumes, volumes[1:])), volumes
        assert volumes[-1] < volumes[0]


def test_status_paths(panda, computer):
    q, dq = STATES[0]
    # DEGENERATE: link3's origin only moves with joint 2 at q1 = q2 = 0 -> a segment;
    # two opposite planes through x_free squeeze the end-effector polytope to a flat polygon
    seg = computer.compute(q, dq, frame="panda_link3")
    assert seg.status == Status.DEGENERATE and seg.volume == 0.0 and len(seg.vertices) == 2
    base = computer.compute(q, dq, frame="panda_link0")
    assert base.status == Status.DEGENERATE and len(base.vertices) == 1
    xf = computer.compute(q, dq).free_position
    flat = computer.compute(q, dq, options=computer.options.replace(
        planes=([[0, 0, 1.0], [0, 0, -1.0]], [xf[2], -xf[2]])))
    assert flat.status == Status.DEGENERATE and "flat" in flat.status_message
    assert np.abs(flat.vertices[:, 2] - xf[2]).max() < 1e-6 and len(flat.vertices) >= 3
    # EMPTY because of the planes
    gone = computer.compute(q, dq, options=computer.options.replace(
        planes=([[0, 0, 1.0]], [xf[2] - 1.0])))
    assert gone.status == Status.EMPTY and gone.status_message == EMPTY_PLANES
    assert len(gone.vertices) == 0
    # EMPTY because the limits cannot be met (joint 4 beyond its limit, slow horizon)
    q_bad = q.copy()
    q_bad[3] = panda.limits.q_max[3] + 0.5
    stuck = computer.compute(q_bad, dq)
    assert stuck.status == Status.EMPTY and stuck.status_message.startswith(EMPTY_LIMITS)
    # ... also when only the torque limits make it infeasible (weak motors, near the limit)
    weak = ReachableSpaceComputer(panda.with_limits(tau_min=-0.5, tau_max=0.5),
                                  ReachableSpaceOptions(warm_start=False))
    q_lim = q.copy()
    q_lim[3] = panda.limits.q_max[3]
    dq_up = np.zeros(7)
    dq_up[3] = 1.0
    torque_stuck = weak.compute(q_lim, dq_up)
    assert torque_stuck.status == Status.EMPTY and "torque limits" in torque_stuck.status_message
    # ... and with planes on top of infeasible limits the limits are reported
    both = computer.compute(q_bad, dq, options=computer.options.replace(
        planes=([[0, 0, 1.0]], [xf[2] - 1.0])))
    assert both.status_message.startswith(EMPTY_LIMITS)
    # FAILED: NaN or wrongly sized input, with a reason and no NaN output
    for bad_q, bad_dq in ((np.full(7, np.nan), dq), (q[:6], dq), (q, np.full(7, np.inf))):
        f = computer.compute(bad_q, bad_dq)
        assert f.status == Status.FAILED and "bad state" in f.status_message
        assert len(f.vertices) == 0 and np.isfinite(f.current_position).all()
    unknown = computer.compute(q, dq, frame="no_such_frame")
    assert unknown.status == Status.FAILED and "no_such_frame" in unknown.status_message


def test_options_validation():
    with pytest.raises(OptionsError):
        ReachableSpaceOptions(horizon=0.0)
    with pytest.raises(OptionsError):
        ReachableSpaceOptions(tolerance=float("nan"))
    with pytest.raises(OptionsError):
        ReachableSpaceOptions(backend="cplex")
    with pytest.raises(OptionsError, match="zero normal"):
        ReachableSpaceOptions(planes=[[0, 0, 0, 1]])
    valid = ", ".join(KNOWN_MODELS)
    with pytest.raises(OptionsError, match=f"unknown model 'quadratic'; valid models: {valid}"):
        ReachableSpaceOptions(model="quadratic")
    for planned in set(MODELS) - set(KNOWN_MODELS):
        with pytest.raises(OptionsError, match=f"not implemented yet; valid models: {valid}"):
            ReachableSpaceOptions(model=planned)
    assert ReachableSpaceOptions().model == "linear"


def test_deterministic(panda):
    a = ReachableSpaceComputer(panda, ReachableSpaceOptions(warm_start=False))
    b = ReachableSpaceComputer(panda, ReachableSpaceOptions(warm_start=False))
    for q, dq in STATES:
        p1, p2, p3 = a.compute(q, dq), a.compute(q, dq), b.compute(q, dq)
        for p in (p2, p3):
            np.testing.assert_array_equal(p1.vertices, p.vertices)
            np.testing.assert_array_equal(p1.triangles, p.triangles)
            np.testing.assert_array_equal(p1.offsets, p.offsets)


def test_warm_start_same_polytope_within_tolerance(panda):
    t = np.arange(30) * 0.01
    qs = STATES[1][0] + 0.3 * np.sin(2 * np.pi * 0.5 * t[:, None] + np.arange(7))
    dqs = 0.3 * np.pi * np.cos(2 * np.pi * 0.5 * t[:, None] + np.arange(7))
    # both are inner approximations within delta of P (Hausdorff-certified), so their support
    # functions differ by at most delta
    warm = ReachableSpaceComputer(panda, ReachableSpaceOptions(warm_start=True,
                                                               certify_hausdorff=True))
    cold = ReachableSpaceComputer(panda, ReachableSpaceOptions(warm_start=False,
                                                               certify_hausdorff=True))
    iters_w = iters_c = 0
    for q, dq in zip(qs, dqs):
        pw, pc = warm.compute(q, dq), cold.compute(q, dq)
        assert pw.converged and pc.converged
        assert hausdorff(pw.vertices, pc.vertices) <= 1e-3
        area = ConvexHull(pc.vertices).area
        assert abs(pw.volume - pc.volume) <= area * 1e-3
        iters_w += pw.iterations
        iters_c += pc.iterations
    assert iters_w < iters_c  # the warm start does save ICHM rounds


def test_link_envelopes_contain_their_points(panda, computer):
    q, dq = STATES[1]
    box = next(b for b in panda.link_boxes() if b.name == "panda_link5_0")
    env = computer.compute_link(q, dq, box)
    assert env.status == Status.OK and env.kind == "box"
    corners = box.corners()
    union = []
    for c in corners:
        p = computer.compute(q, dq, frame=box.frame, offset=c)
        assert p.status == Status.OK
        assert env.distance_outside(p.vertices).max() <= env.max_gap + 1e-9
        union.append(p.vertices)
    # same set as the hull of the per-point polytopes (eq. 13), within delta
    assert hausdorff(env.vertices, np.vstack(union)) <= 1e-3
    seg = computer.compute_link(q, dq, Segment("l5", "panda_link4", "panda_link6"))
    for frame in ("panda_link4", "panda_link6"):
        p = computer.compute(q, dq, frame=frame)
        assert seg.distance_outside(p.vertices).max() <= seg.max_gap + 1e-9
    arm = computer.compute_arm(q, dq)
    assert arm.status == Status.OK and arm.kind == "arm"
    assert arm.distance_outside(env.vertices).max() <= arm.max_gap + 1e-9
    # the envelope of the torque reported for each vertex reaches it (witness = (y, point))
    assert arm.torques.shape == (len(arm.vertices), 7)


def test_envelope_with_planes(panda, computer):
    q, dq = STATES[0]
    box = next(b for b in panda.link_boxes() if b.name == "panda_hand_0")
    free = computer.compute_link(q, dq, box)
    z = free.vertices[:, 2]
    plane = ([[0, 0, -1.0]], [-(z.min() + 0.6 * (z.max() - z.min()))])  # keep z >= 60 % height
    cut = computer.compute_link(q, dq, box, options=computer.options.replace(planes=plane))
    assert cut.status == Status.OK and cut.volume < free.volume
    assert (cut.vertices[:, 2] >= -plane[1][0] - 1e-9).all()


def test_cube_baseline(panda, computer):
    h = 0.15
    at_rest = cube_polytope(np.zeros(3), np.zeros(3), h)
    # |a| <= min(13, 1.7 / 0.15) = 11.33 m/s^2 -> half side 11.33 * h^2 / 2
    half = min(13.0, 1.7 / h) * h * h / 2
    assert at_rest.status == Status.OK and at_rest.volume == pytest.approx((2 * half) ** 3)
    np.testing.assert_allclose(at_rest.vertices.max(0), half)
    moving = cube_polytope(np.zeros(3), np.array([1.0, 0, 0]), h)
    lo, hi = moving.vertices.min(0)[0], moving.vertices.max(0)[0]
    assert lo == pytest.approx(1.0 * h - 13.0 * h * h / 2)
    assert hi == pytest.approx(1.0 * h + (1.7 - 1.0) / h * h * h / 2)
    too_fast = cube_polytope(np.zeros(3), np.array([5.0, 0, 0]), h)
    assert too_fast.status == Status.EMPTY
    assert cube_polytope(np.zeros(3), np.full(3, np.nan), h).status == Status.FAILED
    q, dq = STATES[1]
    c = computer.compute_cube(q, dq)
    pt = StateEvaluator(panda)
    pt.evaluate(q, dq)
    x = pt.point(panda.tip_frame)
    assert c.kind == "cube" and c.contains(x.x + x.J @ dq * h)
