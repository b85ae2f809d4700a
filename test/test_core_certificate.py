"""Issue #11: the certificate holds on every input (thin, flat, near-empty), one mesh clean-up,
volumes about the centroid, the emptiness decision; every reproducer of the issue, and a short
seeded property-based fuzz against independent ground-truth LPs (test/support/fuzz.py; the
long run is tools/fuzz_core.py)."""
from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial import ConvexHull

from reachable_space_ros.core import (
    Payload,
    ReachableSpaceComputer,
    ReachableSpaceOptions,
    RobotModel,
)
from reachable_space_ros.core.hull import clean_mesh, convex_hull
from reachable_space_ros.core.polytope import Status
from support.fuzz import Case, Tally, Truth, check_result, fuzz, mesh_defects


@pytest.fixture(scope="module")
def panda():
    return RobotModel.panda()


def _check(p, robot, q, dq, horizon, planes=None, probes=48, seed=0) -> Tally:
    truth = Truth(robot, q, dq, horizon, (robot.tip_frame,), np.zeros((1, 3)), planes)
    tally = Tally()
    check_result(p, truth, robot, Case(q, dq, horizon, planes), tally,
                 np.random.default_rng(seed), probes)
    return tally


# reproducer 1: two opposite planes 36 um apart (a thin slab)
Q1 = np.array([0.05957315778562222, -0.7908213688346302, 0.43542092014742195, -0.5378460056788468,
               2.494507588267155, 1.2101792667818925, 1.9303169351494094])
DQ1 = np.array([0.28400806836822967, 0.041855472582826625, -0.27260960006445667,
                0.21456709045417244, -0.008225502587132172, -0.3190408187944389,
                -0.07503470198853934])
N1 = [-0.8842294882089212, 0.4581059992397327, 0.09097859991423882]
PLANES1 = np.array([N1 + [0.46627715431512096], [-v for v in N1] + [-0.466241203419282]])
H1 = 1.7869366997400054


@pytest.mark.parametrize("backend", ["native", "highs"])
def test_thin_slab_certificate_bounds_the_true_set(panda, backend):
    comp = ReachableSpaceComputer(panda)
    opts = ReachableSpaceOptions(horizon=H1, warm_start=False, planes=PLANES1, backend=backend)
    p = comp.compute(Q1, DQ1, options=opts)
    assert p.status == Status.OK and p.converged and p.max_gap <= p.tolerance
    t = _check(p, panda, Q1, DQ1, H1, PLANES1, probes=64)
    assert t.bad == 0, t.problems
    assert t.worst_ratio <= 1.01


def test_thin_slab_warm_and_cold_within_the_certificate(panda):
    """Warm and cold runs of one state both bound the true set, so they differ by at most the
    sum of their certificates along any direction."""
    comp = ReachableSpaceComputer(panda)
    opts = ReachableSpaceOptions(horizon=H1, planes=PLANES1)
    cold = comp.compute(Q1, DQ1, options=opts.replace(warm_start=False))
    comp.compute(Q1 + 1e-3, DQ1, options=opts)
    warm = comp.compute(Q1, DQ1, options=opts)
    for p in (cold, warm):
        t = _check(p, panda, Q1, DQ1, H1, PLANES1, probes=32, seed=1)
        assert t.bad == 0, t.problems
    U = np.random.default_rng(3).normal(size=(200, 3))
    U /= np.linalg.norm(U, axis=1, keepdims=True)
    diff = np.abs((cold.vertices @ U.T).max(axis=0) - (warm.vertices @ U.T).max(axis=0))
    assert diff.max() <= cold.max_gap + warm.max_gap + 1e-9


def test_plane_just_missing_the_set_is_never_failed(panda):
    """Reproducer 2: a plane ~1e-9 m outside the set: EMPTY or DEGENERATE, never FAILED."""
    q = np.array([-2.6861924869951346, 1e-09, -0.8352431714574595, -0.069800001,
                  2.633164760925259, 0.0, 1.4288506094135216])
    dq = np.array([2.9778015417645234, 3.947190179818941, 2.0035122974683146,
                   1.8127542413395483, 4.309427945014979, 5.100527179543094, -1.7320947866513499])
    h = 0.01362464436695359
    planes = [[-0.41836093577999717, 0.6255282796939513, 0.6585503008247822, 0.4900455212496688]]
    comp = ReachableSpaceComputer(panda)
    for backend in ("native", "highs"):
        p = comp.compute(q, dq, options=ReachableSpaceOptions(
            horizon=h, warm_start=False, planes=planes, backend=backend))
        assert p.status in (Status.EMPTY, Status.DEGENERATE), (backend, p.status_message)
        assert p.is_finite()


def test_tiny_polytope_volume_about_the_centroid(panda):
    """Reproducer 3: a ~1e-18 m^3 polytope far from the base origin: the volume agrees with
    qhull's to 1e-6 (about the origin it was 11 % off, once negative)."""
    robot = panda.with_payload(Payload(20.0, com=(0, 0, 0.05)))
    q = np.array([-0.8813836175440226, 1.2370786967351428, 0.9793417741655186,
                  -1.1555395065275664, 0.0353341259414659, 1.2172326162238738,
                  1.1651975813857178])
    dq = np.array([-3.0851269949534847, 0.5772035515409302, 2.717031291975025,
                   0.41666959827897543, 0.4917536725963876, 2.469645234901585,
                   -3.562088611931708])
    comp = ReachableSpaceComputer(robot)
    for backend in ("native", "highs"):
        p = comp.compute(q, dq, options=ReachableSpaceOptions(
            horizon=0.0015849481554150071, warm_start=False, backend=backend))
        if p.status == Status.OK:
            ref = ConvexHull(p.vertices).volume
            assert p.volume > 0 and abs(p.volume - ref) <= 1e-6 * ref, (backend, p.volume, ref)


def test_python_path_meshes_are_clean(panda):
    """Reproducer 4: the qhull path's mesh had a coincident vertex pair and directed edges used
    twice; after the shared clean-up every check of support/fuzz.mesh_defects passes."""
    q = np.array([0, 0, 0, -1.5708, 0, 1.8675, 0])
    dq = np.array([-0.18363925878542986, 1.8013024004640021, 3.1110875114843406,
                   -0.3352675732621968, 0.02209626917111951, 2.3771186667265827,
                   0.8513907885265013])
    comp = ReachableSpaceComputer(panda)
    p = comp.compute(q, dq, options=ReachableSpaceOptions(
        horizon=0.06032740796408992, warm_start=False, backend="highs"))
    assert p.status == Status.OK
    assert mesh_defects(p) == []
    t = _check(p, panda, q, dq, 0.06032740796408992, probes=16)
    assert t.bad == 0, t.problems


def test_clean_mesh_merges_coincident_vertices_and_closes():
    rng = np.random.default_rng(0)
    pts = rng.normal(size=(60, 3))
    pts = np.vstack([pts, pts[:10] + 1e-13])   # repeats within rounding
    g = convex_hull(pts, joggle=True)
    c = clean_mesh(g)

    class P:  # the attributes mesh_defects reads
        vertices, triangles, normals, offsets = c.vertices, c.triangles, c.normals, c.offsets
    assert mesh_defects(P) == []
    assert abs(c.volume - ConvexHull(pts).volume) <= 1e-9 * c.volume
    assert np.allclose(pts[c.source_indices], c.vertices)


def test_torques_within_limits_at_tiny_horizons(panda):
    """Reproducer 5: at t_h = 1e-5 the highs path's torques broke the limits by up to 3 N m."""
    rng = np.random.default_rng(11)
    L = panda.limits
    comp = ReachableSpaceComputer(panda)
    for _ in range(4):
        q, dq = rng.uniform(L.q_min, L.q_max), rng.uniform(-1, 1, panda.n)
        for backend in ("native", "highs"):
            p = comp.compute(q, dq, options=ReachableSpaceOptions(
                horizon=1e-5, warm_start=False, backend=backend))
            if p.ok:
                assert (p.torques <= L.tau_max + 1e-6 * L.tau_max).all(), backend
                assert (p.torques >= L.tau_min - 1e-6 * np.abs(L.tau_min)).all(), backend


def test_short_fuzz_finds_nothing():
    """A short seeded run of the property-based fuzz (the long one: tools/fuzz_core.py)."""
    tally = fuzz(seed=20261214, cases=10, probes=8)
    assert tally.cases == 10 and tally.probes > 0
    assert tally.bad == 0, "\n".join(tally.problems)


def test_link_and_joint_of_one_name_do_not_break_the_computer():
    """Reproducer 6: the Z1 names a link and a joint "gripperStator"; pinocchio's getFrameId
    then raises "Several frames match", which escaped compute_arm() and warmup()."""
    from test_core_model import TWO_LINK_URDF
    urdf = TWO_LINK_URDF.replace('joint name="j2"', 'joint name="l2"')
    robot = RobotModel.from_urdf(urdf_xml=urdf, tip_frame="tip")
    assert [f.name for f in robot.model.frames].count("l2") == 2
    comp = ReachableSpaceComputer(robot)
    comp.warmup()
    q, dq = robot.neutral(), np.zeros(robot.n)
    arm = comp.compute_arm(q, dq)
    link = comp.compute(q, dq, frame="l2")
    assert arm.status in (Status.OK, Status.DEGENERATE), arm.status_message
    assert link.status in (Status.OK, Status.DEGENERATE), link.status_message


def test_batched_plane_rows_and_pruning_equal_the_per_point_ones(panda):
    """The whole-arm envelope builds every point's plane rows and pruning in one batch
    (formulation.plane_rows_many, planes.prune_planes_many): same rows as one point at a time."""
    from reachable_space_ros.core import StateEvaluator
    from reachable_space_ros.core.formulation import build_constraints, plane_rows, plane_rows_many
    from reachable_space_ros.core.planes import Planes, prune_planes, prune_planes_many
    rng = np.random.default_rng(4)
    ev = StateEvaluator(panda)
    dyn = ev.evaluate(panda.neutral(), rng.uniform(-0.5, 0.5, panda.n))
    comp = ReachableSpaceComputer(panda)
    spec = comp._arm_points()
    ps = ev.points(spec.frames, spec.offsets)
    xf = ps.free_positions(0.15)
    cons = build_constraints(dyn, panda.limits, 0.15, panda.joint_names)
    A = rng.normal(size=(5, 3))
    A /= np.linalg.norm(A, axis=1, keepdims=True)
    planes = Planes(A, A @ xf.mean(axis=0) + rng.uniform(-0.3, 0.3, 5))
    G, h, usable = plane_rows_many(planes.A, planes.b, ps.J, xf)
    keep, excluded = prune_planes_many(planes, ps.J, xf, cons.support_bound)
    assert keep.any() and (~keep).any()
    for i in range(len(ps)):
        Gi, hi = plane_rows(planes.A, planes.b, ps.J[i], xf[i])
        np.testing.assert_allclose(G[i, usable[i]], Gi, rtol=1e-12, atol=1e-15)
        np.testing.assert_allclose(h[i, usable[i]], hi, rtol=1e-12, atol=1e-15)
        one = prune_planes(planes, ps.J[i], xf[i], cons.support_bound)
        np.testing.assert_array_equal(one.b, planes.b[keep[i]])
        assert one.excluded_by == (None if excluded[i] < 0 else excluded[i])


@pytest.mark.parametrize("which", ["zero_slab_tiny_horizon", "needle_highs"])
def test_fuzz_found_slivers(which):
    """Two long-fuzz finds: a zero-thickness slab at t_h = 1.2e-5 (a sliver the ground truth
    calls empty by 1e-13 m: DEGENERATE is right) and a needle between slabs 8e-8 and 3e-7 m thin
    on the highs path (certified to the LP comparison's slack)."""
    from support.fuzz import run_case
    if which == "zero_slab_tiny_horizon":
        n = [0.9300676492000807, 0.26276297301860685, 0.2567679651394598]
        case = Case(q=np.array([-0.14783084314074513, 1.6330522364187168, -0.6811721857753787,
                                -1.6019101838312482, 1.4253404309668682, 1.7110988154825992,
                                -1.9291872222952384]), dq=np.zeros(7),
                    horizon=1.2184708823876587e-05,
                    payload=Payload(0.4366968510592931, com=(0.02936216, 0.01666771, -0.06549255)),
                    planes=np.array([[-0.8171587523088779, 0.576412596733958,
                                      -0.0003030699811116859, -0.3816736581031983],
                                     n + [0.12608749685022258],
                                     [-v for v in n] + [-0.12608749685022258]]))
    else:
        a = [0.22416949249448767, -0.7849376686130504, 0.5775992512348619]
        b = [-0.144563212717697, 0.47939502618381696, 0.8656107014119889]
        case = Case(q=np.array([1.9504948035592249, -0.6129905448060127, -2.8973,
                                -0.522141943094315, -1.1193680192770386, 3.0798577749174085,
                                -0.8750385353985792]), dq=np.zeros(7),
                    horizon=0.44050735322022216, backend="highs",
                    planes=np.array([a + [1.1357021620760746],
                                     [-v for v in a] + [-1.1357020821698898],
                                     b + [-0.07710282024985338],
                                     [-v for v in b] + [0.07710314754476166],
                                     [0.8807719735550332, 0.2989126093840953, 0.3672764388729057,
                                      1.1786122087207536]]))
    tally = Tally()
    run_case(case, tally, np.random.default_rng(0), probes=12)
    assert tally.results == 1 and tally.bad == 0, tally.problems


def test_thin_envelope_mesh_is_clean(panda):
    """Long-fuzz find: a whole-arm envelope in a 1.3e-6 m slab (3-D, thinner than the C hull's
    flat test) went through the Python path and kept qhull's defective mesh; clean_mesh now
    meshes any 3-D hull however thin."""
    q = np.array([1.5974190825164007, -0.08019072530638294, -1.8093963450250774,
                  -1.1637919408619872, 0.8485752883657427, 0.3716799581087269,
                  -0.1618203411985788])
    n = [-0.43726304353685896, 0.8984977105410747, -0.03876718856623946]
    planes = np.array([[-0.9922783974235291, -0.07536899763513605, -0.09850429534831434,
                        -0.38290776077253647],
                       n + [-0.14455144541155526], [-v for v in n] + [0.14455272595135513],
                       [-0.15421401153028347, 0.9437095305693612, -0.2926266572961074,
                        -0.2325169651430671]])
    comp = ReachableSpaceComputer(panda)
    p = comp.compute_arm(q, np.zeros(7), options=ReachableSpaceOptions(
        horizon=0.010670748796213141, planes=planes))
    assert p.status == Status.OK, p.status_message
    assert mesh_defects(p) == []
