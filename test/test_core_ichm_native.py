"""The C ICHM (core/_ichm.c via ichm.native_iterative_convex_hull) against the Python ICHM
(ichm.iterative_convex_hull) on the same support oracles: geometry, certificates, mesh
topology, envelopes, degenerate fallbacks, caps, determinism and bad input."""
import numpy as np
import pytest

from reachable_space_ros.core import (
    ReachableSpaceComputer,
    ReachableSpaceOptions,
    RobotModel,
    StateEvaluator,
    Status,
    lp_backends,
)
from reachable_space_ros.core.formulation import build_constraints, plane_rows
from reachable_space_ros.core.ichm import (
    NativeStatus,
    _closest_points_on_mesh,
    iterative_convex_hull,
    native_iterative_convex_hull,
    outer_vertices,
)
from reachable_space_ros.core.planes import Planes, prune_planes

TOL = 1e-3


@pytest.fixture(scope="module")
def panda():
    return RobotModel.panda()


def _random_states(robot, count, seed):
    rng = np.random.default_rng(seed)
    L = robot.limits
    return [(rng.uniform(L.q_min, L.q_max), rng.uniform(-0.5, 0.5, robot.n)) for _ in range(count)]


def _problem(robot, q, dq, h, planes=None, frame=None):
    """(native solver, J, x_free, constraints) of one point's polytope (eq. 10 in y)."""
    ev = StateEvaluator(robot)
    dyn = ev.evaluate(q, dq)
    pt = ev.point(frame or robot.tip_frame)
    cons = build_constraints(dyn, robot.limits, h)
    xf = pt.free_position(h)
    G, hv = cons.G, cons.h
    if planes is not None:
        pruned = prune_planes(planes, pt.J, xf, cons.support_bound)
        if pruned.b.size:
            Gp, hp = plane_rows(pruned.A, pruned.b, pt.J, xf)
            G, hv = np.vstack([G, Gp]), np.concatenate([hv, hp])
    solver = lp_backends.make_solver("native", cons.lower, cons.upper, G, hv)
    return solver, pt.J, xf, cons


def _python_ichm(solver, J, xf, tol=TOL, certify_hausdorff=True, **kw):
    def support(D):
        Y, _ = solver.maximize(D @ J)
        pts = xf + Y @ J.T
        return pts, np.einsum("kd,kd->k", D, pts), Y
    return iterative_convex_hull(support, tol, certify_hausdorff=certify_hausdorff, **kw)


def _random_planes(rng, xf, k, extent):
    A = rng.normal(size=(k, 3))
    A /= np.linalg.norm(A, axis=1, keepdims=True)
    return Planes(A, A @ xf + rng.uniform(0.3, 1.0, k) * extent)


def _check_mesh(g):
    """Closed, outward, convex 2-manifold with Euler characteristic 2 and a consistent H-rep."""
    V, T = g.vertices, g.triangles
    edges = np.vstack([T[:, [0, 1]], T[:, [1, 2]], T[:, [2, 0]]])
    directed = {tuple(e) for e in edges.tolist()}
    assert len(directed) == len(edges), "a directed edge appears twice"
    assert all((b, a) in directed for a, b in directed), "an edge has no opposite twin"
    n_edges = len(edges) // 2
    used = np.unique(T)
    assert used.size == len(V), "vertices not on the mesh"
    assert len(V) - n_edges + len(T) == 2
    cross = np.cross(V[T[:, 1]] - V[T[:, 0]], V[T[:, 2]] - V[T[:, 0]])
    unit = cross / np.linalg.norm(cross, axis=1, keepdims=True)
    centroid = V.mean(axis=0)
    # outward: the centroid is below every triangle's plane; convex: every vertex too
    assert (np.einsum("ij,ij->i", unit, V[T[:, 0]] - centroid) > 0).all()
    assert ((V @ unit.T) - np.einsum("ij,ij->i", unit, V[T[:, 0]]) <= 1e-9).all()
    assert g.volume > 0
    assert (V @ g.normals.T <= g.offsets + 1e-9).all()
    np.testing.assert_allclose(np.linalg.norm(g.normals, axis=1), 1.0, atol=1e-12)
    # each triangle lies in its facet's plane
    tf = g.triangle_facets
    for k in range(3):
        dev = np.einsum("ij,ij->i", g.normals[tf], V[T[:, k]]) - g.offsets[tf]
        assert np.abs(dev).max() <= 1e-8


def _one_sided(Va, g):
    """max over the points Va of their exact distance to the mesh g (0 inside is not needed:
    Va are vertices of an inner approximation, so outside or on g)."""
    inside = (Va @ g.normals.T <= g.offsets[None] + 1e-12).all(axis=1)
    d, _ = _closest_points_on_mesh(Va, g.vertices, g.triangles)
    return float(np.where(inside, 0.0, d).max())


def _outer_bound(res):
    """Rigorous bound on d_H(hull, P): every query d_j gives P ⊆ {d_j.x <= h(d_j)}, so
    d_H(hull, P) <= max over the vertices w of their intersection O of dist(w, hull)."""
    W = outer_vertices(res.directions, res.values, res.hull.vertices.mean(axis=0))
    assert W is not None
    d, _ = _closest_points_on_mesh(W, res.hull.vertices, res.hull.triangles)
    return float(d.max())


def _compare(nat, ref, tol=TOL):
    """`ref`: the Python ICHM run with certify_hausdorff (d_H(ref, P) <= its bound <= tol)."""
    gn, gr = nat.hull, ref.hull
    _check_mesh(gn)
    assert nat.converged and nat.max_gap <= tol
    assert ref.converged and ref.hausdorff_bound <= tol
    # both are inner approximations of P, and P ⊆ {n.x <= d + max_gap} for both H-reps: each
    # one's (reachable) vertices satisfy the other's outer certificate
    assert (gn.vertices @ gr.normals.T <= gr.offsets + ref.max_gap + 1e-9).all()
    assert (gr.vertices @ gn.normals.T <= gn.offsets + nat.max_gap + 1e-9).all()
    # Hausdorff distance between them (both inside P): the C hull's vertices are within the
    # certified delta of the reference; the reference's vertices within the C hull's rigorous
    # outer bound, which facet certificates keep near delta (sqrt(3) delta at right-angled
    # corners, more at sharper ones: docs/CORE.md)
    assert _one_sided(gn.vertices, gr) <= ref.hausdorff_bound + 1e-9
    bound = _outer_bound(nat)
    assert _one_sided(gr.vertices, gn) <= bound + 1e-9  # (outer vertices: qhull QJ, ~1e-11)
    assert bound <= 4 * tol
    # volumes within the delta-induced tolerance (area * distance bound)
    tri = gr.vertices[gr.triangles]
    area = (
        0.5 * np.linalg.norm(np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]), axis=1).sum()
    )
    assert abs(gn.volume - gr.volume) <= area * max(bound, tol)


@pytest.mark.parametrize("h", [0.05, 0.15, 0.5, 2.0])
def test_native_matches_python_random_states(panda, h):
    for q, dq in _random_states(panda, 12, seed=int(h * 1000)):
        solver, J, xf, _ = _problem(panda, q, dq, h)
        status, nat = native_iterative_convex_hull([solver.c_solver], J[None], xf[None], TOL)
        assert status == NativeStatus.CONVERGED and nat.iterations >= 1
        _compare(nat, _python_ichm(solver, J, xf))
        # witnesses: the vertices are x_free + J y of their LP solutions, y feasible
        np.testing.assert_allclose(xf + nat.witnesses[:, :7] @ J.T, nat.hull.vertices, atol=1e-9)
        assert lp_backends.max_violation(solver.data, nat.witnesses[:, :7]).max() <= 1e-9
        assert (nat.witnesses[:, 7] == 0).all()


@pytest.mark.parametrize("k", [3, 10, 100])
def test_native_matches_python_with_planes(panda, k):
    rng = np.random.default_rng(k)
    for q, dq in _random_states(panda, 8, seed=100 + k):
        solver0, J, xf, _ = _problem(panda, q, dq, 0.15)
        _, free = native_iterative_convex_hull([solver0.c_solver], J[None], xf[None], TOL)
        extent = float(np.ptp(free.hull.vertices, axis=0).max())
        planes = _random_planes(rng, xf, k, extent)
        solver, _, _, _ = _problem(panda, q, dq, 0.15, planes=planes)
        status, nat = native_iterative_convex_hull([solver.c_solver], J[None], xf[None], TOL)
        if status == NativeStatus.DEGENERATE:   # squeezed flat: the Python path handles it
            assert _python_ichm(solver, J, xf, certify_hausdorff=False).hull.dimension < 3
            continue
        _compare(nat, _python_ichm(solver, J, xf))
        assert (nat.hull.vertices @ planes.A.T <= planes.b + 1e-9).all()


def test_warm_start_directions(panda):
    q, dq = _random_states(panda, 1, seed=5)[0]
    solver, J, xf, _ = _problem(panda, q, dq, 0.15)
    _, cold = native_iterative_convex_hull([solver.c_solver], J[None], xf[None], TOL)
    _, warm = native_iterative_convex_hull([solver.c_solver], J[None], xf[None], TOL,
                                           initial_directions=cold.hull.normals)
    assert warm.converged and warm.iterations <= cold.iterations
    _compare(warm, _python_ichm(solver, J, xf))


def test_union_envelope_matches_python(panda):
    """Multi-source (eq. 11-13): the 8 corners of a link box in one C ICHM, with and without the
    bound that skips sources, against the Python ICHM on the Python union oracle."""
    from reachable_space_ros.core.link_envelope import UnionSupport
    ev = StateEvaluator(panda)
    box = next(b for b in panda.link_boxes() if b.name == "panda_link5_0")
    for q, dq in _random_states(panda, 4, seed=11):
        dyn = ev.evaluate(q, dq)
        ps = ev.points((box.frame,) * 8, box.corners())
        h = 0.15
        cons = build_constraints(dyn, panda.limits, h)
        xf = ps.free_positions(h)
        solver = lp_backends.make_solver("native", cons.lower, cons.upper, cons.G, cons.h)
        union = UnionSupport([solver] * 8, ps.J, xf, cons.support_bound)
        ref = iterative_convex_hull(union, TOL, certify_hausdorff=True)
        mid = 0.5 * (cons.lower + cons.upper)
        bound = (mid, 0.5 * (cons.upper - cons.lower), cons.y_torque_center,
                 np.ascontiguousarray(cons.y_torque_gens))
        for b in (bound, None):
            status, nat = native_iterative_convex_hull([solver.c_solver] * 8, ps.J, xf, TOL,
                                                       bound=b)
            assert status == NativeStatus.CONVERGED
            _compare(nat, ref)
            src = nat.witnesses[:, 7].astype(int)
            pts = xf[src] + np.einsum("kdn,kn->kd", ps.J[src], nat.witnesses[:, :7])
            np.testing.assert_allclose(pts, nat.hull.vertices, atol=1e-9)


def test_computer_uses_native_and_python_fallbacks(panda):
    comp = ReachableSpaceComputer(panda, ReachableSpaceOptions(warm_start=False))
    q, dq = _random_states(panda, 1, seed=3)[0]
    nat = comp.compute(q, dq)
    ref = comp.compute(q, dq, options=comp.options.replace(backend="highs"))  # Python ICHM
    assert nat.status == ref.status == Status.OK and nat.backend == "native"
    assert nat.converged and nat.torques.shape == (len(nat.vertices), 7)
    tri = ref.vertices[ref.triangles]
    area = (
        0.5 * np.linalg.norm(np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]), axis=1).sum()
    )
    assert abs(nat.volume - ref.volume) <= area * np.sqrt(3) * TOL
    # degenerate (flat: two opposite planes through x_free): C reports it, Python handles it
    flat_planes = Planes(np.array([[0, 0, 1.0], [0, 0, -1.0]]),
                         np.array([nat.free_position[2], -nat.free_position[2]]))
    solver, J, xf, _ = _problem(panda, q, dq, 0.15, planes=flat_planes)
    status, res = native_iterative_convex_hull([solver.c_solver], J[None], xf[None], TOL)
    assert status == NativeStatus.DEGENERATE and res is None
    flat = comp.compute(q, dq, options=comp.options.replace(planes=flat_planes))
    assert flat.status == Status.DEGENERATE and "flat" in flat.status_message
    # a point that cannot move: lower-dimensional, the same fallback
    base = comp.compute(q, dq, frame="panda_link0")
    assert base.status == Status.DEGENERATE and len(base.vertices) == 1


def test_caps(panda):
    q, dq = _random_states(panda, 1, seed=8)[0]
    solver, J, xf, _ = _problem(panda, q, dq, 0.15)
    args = ([solver.c_solver], J[None], xf[None], 1e-6)
    status, res = native_iterative_convex_hull(*args, max_iterations=1)
    assert status == NativeStatus.ROUND_CAP and res.stop_reason == "iteration limit"
    assert not res.converged and res.iterations == 1 and np.isfinite(res.max_gap)
    assert res.max_gap > 1e-6
    _check_mesh(res.hull)
    status, res = native_iterative_convex_hull(*args, max_lps=40)
    assert status == NativeStatus.LP_CAP and res.lp_count <= 40 and not res.converged
    status, res = native_iterative_convex_hull(*args, time_limit=1e-9)
    assert status == NativeStatus.TIME_CAP and not res.converged
    # through the computer: OK but not certified, with the reason
    comp = ReachableSpaceComputer(panda, ReachableSpaceOptions(warm_start=False, max_iterations=1,
                                                               tolerance=1e-6))
    p = comp.compute(q, dq)
    assert p.status == Status.OK and not p.converged and "iteration limit" in p.status_message


def test_deterministic_and_bad_input(panda):
    q, dq = _random_states(panda, 1, seed=9)[0]
    solver, J, xf, _ = _problem(panda, q, dq, 0.15)
    solver.reset()
    _, a = native_iterative_convex_hull([solver.c_solver], J[None], xf[None], TOL)
    solver.reset()
    _, b = native_iterative_convex_hull([solver.c_solver], J[None], xf[None], TOL)
    np.testing.assert_array_equal(a.hull.vertices, b.hull.vertices)
    np.testing.assert_array_equal(a.hull.triangles, b.hull.triangles)
    with pytest.raises(ValueError):
        native_iterative_convex_hull([solver.c_solver], J[None], xf[None], 0.0)
    with pytest.raises(ValueError):   # P for 2 sources, 1 solver
        native_iterative_convex_hull([solver.c_solver], np.stack([J, J]), np.stack([xf, xf]), TOL)
    with pytest.raises(TypeError):
        native_iterative_convex_hull([solver], J[None], xf[None], TOL)


def test_prepare_lp_prenormalised_rows(panda):
    """normalized=True skips the rescaling of rows that are already unit norm (formulation.py)
    and gives the same LpData; rows with h = +inf still take the general path (dropped)."""
    q, dq = _random_states(panda, 1, seed=4)[0]
    _, _, _, cons = _problem(panda, q, dq, 0.15)
    a = lp_backends.prepare_lp(cons.lower, cons.upper, cons.G, cons.h)
    b = lp_backends.prepare_lp(cons.lower, cons.upper, cons.G, cons.h, normalized=True)
    np.testing.assert_allclose(a.G, b.G, rtol=0, atol=1e-15)
    np.testing.assert_allclose(a.h, b.h, rtol=1e-15)
    h = cons.h.copy()
    h[0] = np.inf
    c = lp_backends.prepare_lp(cons.lower, cons.upper, cons.G, h, normalized=True)
    assert c.m == cons.G.shape[0] - 1 and np.isfinite(c.h).all()


def test_lp_failure_hands_back_to_python(panda):
    """An LP the C walks cannot certify (pivot cap 1) stops the C loop with LP_FAILURE; the
    Python loop then solves the same problem through NativeSolver's HiGHS fallback."""
    q, dq = _random_states(panda, 1, seed=2)[0]
    ev = StateEvaluator(panda)
    dyn = ev.evaluate(q, dq)
    pt = ev.point(panda.tip_frame)
    cons = build_constraints(dyn, panda.limits, 0.15)
    solver = lp_backends.make_solver("native", cons.lower, cons.upper, cons.G, cons.h, max_iter=1)
    xf = pt.free_position(0.15)
    status, res = native_iterative_convex_hull([solver.c_solver], pt.J[None], xf[None], TOL)
    assert status == NativeStatus.LP_FAILURE and res is None
    ref = _python_ichm(solver, pt.J, xf, certify_hausdorff=False)
    assert ref.converged and solver.fallbacks > 0


def _area_and_winding(g):
    """(mesh area / area of qhull's hull of the same vertices, winding number of the mesh about
    the vertex centroid by Van Oosterom–Strackee solid angles): both 1 for the boundary of a
    convex body covered once; a branched double cover gives 2 and 2."""
    from scipy.spatial import ConvexHull
    V, T = g.vertices, g.triangles
    a, b, c = (V[T[:, k]] - V.mean(axis=0) for k in range(3))
    area = 0.5 * np.linalg.norm(np.cross(b - a, c - a), axis=1).sum()
    la, lb, lc = (np.linalg.norm(v, axis=1) for v in (a, b, c))
    num = np.einsum("ij,ij->i", a, np.cross(b, c))
    den = (la * lb * lc + np.einsum("ij,ij->i", a, b) * lc + np.einsum("ij,ij->i", a, c) * lb
           + np.einsum("ij,ij->i", b, c) * la)
    return area / ConvexHull(V).area, 2.0 * np.arctan2(num, den).sum() / (4.0 * np.pi)


def _raw_native_results(monkeypatch):
    """Disables the convexity safety net of native_iterative_convex_hull and records the C
    results the computer receives (so they are checked themselves, not the Python fallback)."""
    from reachable_space_ros.core import ichm, reachable_space
    seen = []

    def recording(*args, **kw):
        status, res = ichm.native_iterative_convex_hull(*args, **kw, check_mesh=False)
        seen.append((status, res))
        return status, res
    monkeypatch.setattr(reachable_space, "native_iterative_convex_hull", recording)
    return seen


# payload bag, states 148 -> 149 (q, dq): the warm start from 148's facet normals once gave a
# closed, oriented, locally convex mesh covering the polytope twice (area and volume 2x)
_FOLD_STATES = (
    [-0.5946838946749623, 0.23978410061461589, 0.5478085594329416, -1.8740537049529324,
     -1.4152233349102112, 2.742908412095834, -0.5542841100434241, -0.2618513119244921,
     0.1892088967925967, 0.17732174750889912, -0.06747648440781297, -0.24950338129962643,
     0.14626101216680087, -0.25549106528467336],
    [-0.6061247944811846, 0.2480510824171266, 0.5555561637195227, -1.8770019112907539,
     -1.4261247245797082, 2.749298899786924, -0.5654471157118605, -0.19667914066785652,
     0.14211669574676114, 0.13318813896878087, -0.05068226265878544, -0.1874044864122372,
     0.10985810983531219, -0.19190189577048244])


def test_warm_start_repeated_vertex_does_not_fold(monkeypatch):
    """Regression: a warm-start support point repeating a hull vertex that rounding leaves a
    hair beyond a far, near-coplanar triangle must be dropped, not fanned in (the fan folds)."""
    from reachable_space_ros.core import Payload
    seen = _raw_native_results(monkeypatch)
    robot = RobotModel.panda().with_payload(Payload(mass=2.0))
    comp = ReachableSpaceComputer(robot, ReachableSpaceOptions(horizon=0.15, tolerance=TOL))
    for s in _FOLD_STATES:
        p = comp.compute(np.array(s[:7]), np.array(s[7:]))
        assert p.status == Status.OK and p.backend == "native"
    assert len(seen) == 2 and all(st == NativeStatus.CONVERGED for st, _ in seen)
    g = seen[-1][1].hull
    _check_mesh(g)
    ratio, winding = _area_and_winding(g)
    assert abs(ratio - 1.0) <= 1e-9 and abs(winding - 1.0) <= 1e-9


def _smooth_trajectory(robot, count, dt, seed):
    """(q, dq) along q(t) = mid + sum_k a_k sin(w_k t + phi_k), inside the joint limits."""
    rng = np.random.default_rng(seed)
    L = robot.limits
    mid, half = 0.5 * (L.q_max + L.q_min), 0.5 * (L.q_max - L.q_min)
    amp = rng.uniform(0.1, 0.3, (3, robot.n)) * half
    w = rng.uniform(0.5, 3.0, (3, robot.n))
    phi = rng.uniform(0, 2 * np.pi, (3, robot.n))
    for t in dt * np.arange(count):
        yield (mid + (amp * np.sin(w * t + phi)).sum(axis=0),
               (amp * w * np.cos(w * t + phi)).sum(axis=0))


@pytest.mark.parametrize("mass", [0.0, 2.0, 5.0])
def test_warm_start_stress_single_cover(monkeypatch, mass):
    """Consecutive states of a smooth trajectory, warm-started as in the node, for three
    payloads and three horizons: every raw C mesh is convex and covers the polytope once."""
    from reachable_space_ros.core import Payload
    seen = _raw_native_results(monkeypatch)
    robot = RobotModel.panda().with_payload(Payload(mass=mass) if mass else None)
    comps = [ReachableSpaceComputer(robot, ReachableSpaceOptions(horizon=h, tolerance=TOL))
             for h in (0.05, 0.15, 0.5)]
    for q, dq in _smooth_trajectory(robot, 300, 0.02, seed=int(mass)):
        for comp in comps:
            assert comp.compute(q, dq).status == Status.OK
    assert len(seen) == 900
    for status, res in seen:
        assert status == NativeStatus.CONVERGED
        ratio, winding = _area_and_winding(res.hull)
        assert abs(ratio - 1.0) <= 1e-9 and abs(winding - 1.0) <= 1e-9


def test_native_status_codes_are_the_c_ones() -> None:
    """NativeStatus and the C outcome codes (_ichm.h, exported as _ichm.ICHM_*) are one list."""
    from reachable_space_ros.core import _ichm
    from reachable_space_ros.core.ichm import NativeStatus

    c_codes = {name[len("ICHM_"):]: getattr(_ichm, name) for name in dir(_ichm)
               if name.startswith("ICHM_")}
    assert c_codes == {s.name: int(s) for s in NativeStatus}
    assert _ichm.IchmResult.__match_args__[:4] == ("status", "rounds", "lp_count", "max_gap")


def test_hull_mesh_result_is_named() -> None:
    """_ichm.hull_mesh returns a HullMeshResult read by field name (core/hull.clean_mesh)."""
    import itertools

    from reachable_space_ros.core import _ichm

    cube = np.array(list(itertools.product((0.0, 2.0), repeat=3)))
    r = _ichm.hull_mesh(np.vstack([cube, cube[:2]]), 1e-12, 1e-9)   # repeats are merged
    assert isinstance(r, _ichm.HullMeshResult)
    assert r.__match_args__ == ("status", "nv", "nf", "nk", "volume", "V", "src", "T", "N",
                                "Fn", "Fo", "TF")
    assert (r.status, r.nv, r.nf, r.nk) == (_ichm.ICHM_CONVERGED, 8, 12, 6)
    assert abs(r.volume - 8.0) <= 1e-12
    V = np.frombuffer(r.V).reshape(r.nv, 3)
    src = np.frombuffer(r.src).astype(int)
    np.testing.assert_array_equal(V, np.vstack([cube, cube[:2]])[src])
    assert np.frombuffer(r.TF, dtype=np.int32).max() == r.nk - 1
    flat = _ichm.hull_mesh(cube * [1.0, 1.0, 0.0], 1e-12, 1e-9)
    assert flat.status == _ichm.ICHM_DEGENERATE


def test_union_plane_bounds_keep_the_result_certified(panda, monkeypatch):
    """Whole-arm envelopes with planes: the C union's bounds tightened by each source's planes
    (weak duality, native_iterative_convex_hull `cuts`) give a polytope certified as without
    them: each inside the other's certificate, same statuses, and fewer simplex pivots."""
    from reachable_space_ros.core import reachable_space as rs

    comp = ReachableSpaceComputer(panda, ReachableSpaceOptions(warm_start=False))
    rng = np.random.default_rng(11)
    plain = rs.native_iterative_convex_hull
    pivots = {"cuts": 0, "none": 0}
    for q, dq in _random_states(panda, 4, 5):
        free = comp.compute_arm(q, dq)
        centre = free.vertices.mean(axis=0)
        A = rng.normal(size=(7, 3))
        A /= np.linalg.norm(A, axis=1, keepdims=True)
        ext = (A @ free.vertices.T).max(axis=1) - A @ centre
        opts = comp.options.replace(planes=(A, A @ centre + rng.uniform(0.3, 1.0, 7) * ext))
        got = {}
        for mode in ("cuts", "none"):
            used = []

            def run(solvers, *a, _mode=mode, _used=used, **kw):
                _used.extend(solvers)
                if _mode == "none":
                    kw["cuts"] = None
                else:
                    assert kw.get("cuts") is not None
                return plain(solvers, *a, **kw)

            monkeypatch.setattr(rs, "native_iterative_convex_hull", run)
            before = {id(s): s.pivots for s in used}
            got[mode] = comp.compute_arm(q, dq, options=opts)
            once = {id(s): s for s in used}.values()
            pivots[mode] += sum(s.pivots - before.get(id(s), 0) for s in once)
        a, b = got["cuts"], got["none"]
        assert a.status == b.status == Status.OK and a.converged and b.converged
        assert (a.vertices @ b.normals.T <= b.offsets + b.max_gap + 1e-9).all()
        assert (b.vertices @ a.normals.T <= a.offsets + a.max_gap + 1e-9).all()
    assert pivots["cuts"] < pivots["none"]
