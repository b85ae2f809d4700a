"""Exact clipping (core/clipping.py) against an independent half-space intersection, and the
clipped reachable space against the in-LP one (same statuses, each inside the other's
certificate)."""
from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest
from scipy.spatial import ConvexHull, HalfspaceIntersection

from reachable_space_ros.core import (
    ReachableSpaceComputer,
    ReachableSpaceOptions,
    RobotModel,
    StateEvaluator,
    Status,
)
from reachable_space_ros.core.clipping import clip_hull
from reachable_space_ros.core.hull import convex_hull


def _random_planes(rng, centre, k, dist):
    A = rng.normal(size=(k, 3))
    A /= np.linalg.norm(A, axis=1, keepdims=True)
    return A, A @ centre + dist


def _exact_volume(hull, A, b, interior):
    """Volume of H ∩ {A x <= b} by scipy's HalfspaceIntersection (qhull, another code path)."""
    hs = np.vstack([np.hstack([hull.normals, -hull.offsets[:, None]]),
                    np.hstack([A, -b[:, None]])])
    pts = HalfspaceIntersection(hs, interior).intersections
    return ConvexHull(pts).volume


@pytest.mark.parametrize("seed,k", [(0, 1), (1, 5), (2, 50), (3, 400)])
def test_clip_equals_exact_intersection(seed, k):
    rng = np.random.default_rng(seed)
    hull = convex_hull(rng.normal(size=(60, 3)))
    c = hull.vertices.mean(axis=0)
    A, b = _random_planes(rng, c, k, rng.uniform(0.2, 1.0, k))
    W = np.hstack([hull.vertices, np.ones((hull.vertices.shape[0], 1))])   # witness = (x, 1)
    res = clip_hull(hull, W, A, b)
    assert res is not None
    g = res.hull
    assert g.dimension == 3
    assert abs(g.volume - _exact_volume(hull, A, b, c)) <= 1e-9 * g.volume
    # both representations agree: every vertex on or inside every facet and plane, the mesh
    # closed with outward triangles (divergence volume == qhull volume of the vertices)
    assert (g.vertices @ g.normals.T <= g.offsets + 1e-12).all()
    assert (g.vertices @ A.T <= b + 1e-9).all()
    assert (g.vertices @ hull.normals.T <= hull.offsets + 1e-9).all()
    assert abs(ConvexHull(g.vertices).volume - g.volume) <= 1e-9 * g.volume
    edges = np.sort(np.concatenate([g.triangles[:, [0, 1]], g.triangles[:, [1, 2]],
                                    g.triangles[:, [2, 0]]]), axis=1)
    _, counts = np.unique(edges, axis=0, return_counts=True)
    assert (counts == 2).all()
    # the witnesses are the same convex combination of H's: here they reproduce (x, 1)
    np.testing.assert_allclose(res.witnesses[:, :3], g.vertices, atol=1e-9)
    np.testing.assert_allclose(res.witnesses[:, 3], 1.0, atol=1e-9)
    # plane facets are exactly the planes' normals
    on_plane = (np.abs(g.normals @ A.T - 1.0) < 1e-12).any(axis=1)
    np.testing.assert_array_equal(on_plane, res.plane_facets)


@pytest.mark.parametrize("seed,k,dup", [(0, 8, False), (1, 300, True), (2, 3000, False),
                                        (3, 2000, True)])
def test_native_clip_matches_qhull_path(seed, k, dup):
    """The C dual quickhull (core/_clip.c) gives the qhull path's polytope (same volume, same
    vertex set, the same facets up to which of two duplicate planes is kept) and the C
    witnesses the Python ones; planes tangent to one sphere (all extreme in the dual) too."""
    from reachable_space_ros.core import clipping

    assert clipping._native() is not None
    rng = np.random.default_rng(seed)
    hull = convex_hull(rng.normal(size=(80, 3)))
    c = hull.vertices.mean(axis=0)
    dist = 0.6 if seed % 2 == 0 else rng.uniform(0.2, 1.5, k)   # seed 0, 2: one sphere
    A, b = _random_planes(rng, c, k, dist)
    if dup:   # exact duplicates and near-duplicates
        A = np.vstack([A, A[: k // 3], A[: k // 3] + 1e-13])
        b = np.concatenate([b, b[: k // 3], b[: k // 3]])
        A /= np.linalg.norm(A, axis=1, keepdims=True)
    cut = clipping.violating_planes(hull.vertices, A, b)
    HA = np.vstack([hull.normals, A[cut]])
    Hb = np.concatenate([hull.offsets, b[cut]])
    size = float(np.ptp(hull.vertices, axis=0).max())
    mine = clipping.halfspace_mesh(HA, Hb, c, size)
    ref = clipping._mesh_qhull(HA, Hb, c, size)
    assert mine is not None and ref is not None
    V, T, TF, used, vol = mine
    assert abs(vol - ref[4]) <= 1e-9 * ref[4]
    assert abs(ConvexHull(V).volume - vol) <= 1e-9 * vol
    # the same set as the exact intersection: its points (scipy, another qhull path) inside
    # the mesh's H-rep, the mesh's vertices inside every half-space
    exact = HalfspaceIntersection(np.hstack([HA, -Hb[:, None]]), c).intersections
    assert (exact @ HA[used].T <= Hb[used] + 1e-9).all()
    assert (V @ HA.T <= Hb + 1e-12).all()
    if not dup:   # the same facets as qhull's (with near-duplicates either copy may be kept)
        np.testing.assert_array_equal(used, ref[3])
    # closed, outward, each triangle in its facet's plane
    edges = np.sort(np.concatenate([T[:, [0, 1]], T[:, [1, 2]], T[:, [2, 0]]]), axis=1)
    _, counts = np.unique(edges, axis=0, return_counts=True)
    assert (counts == 2).all()
    np.testing.assert_allclose(np.einsum("ij,ij->i", V[T[:, 0]], HA[used][TF]), Hb[used][TF],
                               atol=1e-9)
    W = np.hstack([hull.vertices, np.ones((hull.vertices.shape[0], 1)),
                   rng.normal(size=(hull.vertices.shape[0], 3))])
    wc = clipping._witnesses(hull, W, V)
    np.testing.assert_allclose(wc[:, :3], V, atol=1e-9)
    np.testing.assert_allclose(wc[:, 3], 1.0, atol=1e-9)
    np.testing.assert_allclose(wc[:, :4], clipping._witnesses(hull, W, V, native=False)[:, :4],
                               atol=1e-9)


def test_clip_without_witnesses_is_the_same_hull():
    """The witness-free variant (an outer bound has no torques): the same clipped hull, bit for
    bit, and no witnesses; no cut and empty behave as with witnesses."""
    rng = np.random.default_rng(8)
    hull = convex_hull(rng.normal(size=(80, 3)))
    A, b = _random_planes(rng, hull.vertices.mean(axis=0), 300, rng.uniform(0.2, 1.0, 300))
    W = np.hstack([hull.vertices, np.ones((hull.vertices.shape[0], 1))])
    with_w, without = clip_hull(hull, W, A, b), clip_hull(hull, None, A, b)
    assert without.witnesses is None and with_w.witnesses is not None
    for name in ("vertices", "triangles", "normals", "offsets", "triangle_facets"):
        np.testing.assert_array_equal(getattr(without.hull, name), getattr(with_w.hull, name))
    assert without.hull.volume == with_w.hull.volume
    np.testing.assert_array_equal(without.plane_facets, with_w.plane_facets)
    assert without.planes_applied == with_w.planes_applied > 0
    far = clip_hull(hull, None, np.array([[0.0, 0, 1]]), np.array([100.0]))
    assert far.hull is hull and far.witnesses is None
    assert clip_hull(hull, None, np.array([[0.0, 0, 1]]), np.array([-10.0])) is None


def test_clip_no_cut_empty_and_flat():
    rng = np.random.default_rng(5)
    hull = convex_hull(rng.normal(size=(40, 3)))
    W = np.zeros((hull.vertices.shape[0], 2))
    far = clip_hull(hull, W, np.array([[0.0, 0, 1]]), np.array([100.0]))
    assert far.hull is hull and far.planes_applied == 0
    # two planes leaving nothing (z <= -10 and, trivially, H): empty
    assert clip_hull(hull, W, np.array([[0.0, 0, 1]]), np.array([-10.0])) is None
    # z <= 0 and z >= 0: flat
    assert clip_hull(hull, W, np.array([[0.0, 0, 1], [0, 0, -1]]), np.zeros(2)) is None


def test_clip_interior_point_off_the_centroid_without_scipy_optimize():
    """Planes cutting away H's vertex centroid need the Chebyshev centre: it is solved on the
    native simplex, exact as before, and the clipping never imports scipy.optimize (its import
    was a 50-500 ms tail on the first such tick)."""
    code = (
        "import sys, numpy as np\n"
        "from reachable_space_ros.core.clipping import clip_hull\n"
        "from reachable_space_ros.core.hull import convex_hull\n"
        "rng = np.random.default_rng(4)\n"
        "h = convex_hull(rng.normal(size=(60, 3)))\n"
        "c = h.vertices.mean(axis=0)\n"
        "A = np.array([[-1.0, 0, 0], [0, -1.0, 0]]); b = -(c[:2] + 0.3)\n"
        "r = clip_hull(h, np.zeros((h.vertices.shape[0], 1)), A, b)\n"
        "assert (A @ c > b).any() and r is not None and r.planes_applied == 2\n"
        "print('scipy.optimize' in sys.modules)\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.split() == ["False"]
    rng = np.random.default_rng(4)
    hull = convex_hull(rng.normal(size=(60, 3)))
    c = hull.vertices.mean(axis=0)
    A = np.array([[-1.0, 0, 0], [0, -1.0, 0]])
    b = -(c[:2] + 0.3)
    res = clip_hull(hull, np.zeros((hull.vertices.shape[0], 1)), A, b)
    inside = np.array([c[0] + 0.6, c[1] + 0.6, c[2]])
    assert (hull.normals @ inside < hull.offsets).all() and (A @ inside < b).all()
    assert abs(res.hull.volume - _exact_volume(hull, A, b, inside)) <= 1e-9 * res.hull.volume


@pytest.fixture(scope="module")
def panda():
    return RobotModel.panda()


Q0 = np.array([0, -0.3, 0, -2, 0, 1.9, 0.7])


def test_clip_matches_in_lp_within_certificates(panda):
    """Same statuses; the clipped polytope lies in the in-LP certificate and vice versa
    (both are inner polytopes of P_x ∩ Π certified by their max_gap)."""
    comp = ReachableSpaceComputer(panda, ReachableSpaceOptions(warm_start=False))
    rng = np.random.default_rng(11)
    ev = StateEvaluator(panda)
    L = panda.limits
    for i in range(6):
        q = Q0 if i == 0 else rng.uniform(L.q_min, L.q_max)
        dq = rng.uniform(-0.5, 0.5, panda.n)
        free = comp.compute(q, dq)
        k = [1, 10, 100][i % 3]
        A, b = _random_planes(rng, free.vertices.mean(axis=0), k, rng.uniform(0.0, 0.12, k))
        clip = comp.compute(q, dq, options=comp.options.replace(planes=(A, b),
                                                                plane_method="clip"))
        lp = comp.compute(q, dq, options=comp.options.replace(planes=(A, b),
                                                              plane_method="lp"))
        assert clip.status == lp.status == Status.OK
        assert clip.converged and lp.converged
        assert (clip.vertices @ lp.normals.T <= lp.offsets + lp.max_gap + 1e-9).all()
        assert (lp.vertices @ clip.normals.T <= clip.offsets + clip.max_gap + 1e-9).all()
        assert (clip.vertices @ A.T <= b + 1e-9).all()
        # the vertex torques reach the vertices under the linear model (eq. 6)
        dyn = ev.evaluate(q, dq)
        pt = ev.point(panda.tip_frame)
        h = clip.horizon
        Y = np.linalg.solve(dyn.M, (clip.torques - dyn.tau_d).T).T * (0.5 * h * h)
        np.testing.assert_allclose(pt.free_position(h) + Y @ pt.J.T, clip.vertices, atol=1e-7)
        assert (clip.torques <= L.tau_max + 1e-6).all() and (
            clip.torques >= L.tau_min - 1e-6
        ).all()


def test_clip_statuses_like_in_lp(panda):
    """A plane excluding everything: EMPTY with the same reason; planes squeezing the polytope
    flat: DEGENERATE, as on the in-LP path (which decides those cases)."""
    comp = ReachableSpaceComputer(panda, ReachableSpaceOptions(warm_start=False))
    dq = np.zeros(panda.n)
    free = comp.compute(Q0, dq)
    z = free.vertices[:, 2]
    cases = {
        "empty": [[0, 0, 1, z.min() - 0.05]],
        "flat": [[0, 0, 1, z.mean()], [0, 0, -1, -z.mean()]],
    }
    for rows in cases.values():
        clip = comp.compute(Q0, dq, options=comp.options.replace(planes=rows,
                                                                 plane_method="clip"))
        lp = comp.compute(Q0, dq, options=comp.options.replace(planes=rows, plane_method="lp"))
        assert clip.status == lp.status
        assert clip.status_message == lp.status_message
    assert clip.status == Status.DEGENERATE


def test_clip_warm_start_keeps_plane_free_normals(panda):
    """Repeated ticks at one state with 1,000 planes: the warm start is the plane-free
    polytope's, so the work does not grow tick after tick (it did with the planes in the LPs)."""
    comp = ReachableSpaceComputer(panda, ReachableSpaceOptions())
    free = comp.compute(Q0, np.zeros(panda.n))
    rng = np.random.default_rng(3)
    planes = _random_planes(rng, free.vertices.mean(axis=0), 1000, 0.12)
    opts = comp.options.replace(planes=planes)
    ticks = [comp.compute(Q0, np.zeros(panda.n), options=opts) for _ in range(12)]
    cold = ReachableSpaceComputer(panda, ReachableSpaceOptions(warm_start=False)).compute(
        Q0, np.zeros(panda.n), options=opts.replace(warm_start=False))
    assert len({p.lp_count for p in ticks[1:]}) == 1          # no growth
    assert len({p.vertices.shape[0] for p in ticks[1:]}) == 1
    # the previous plane-free facets (plus the 6 ± axes every start has) certify at once
    assert ticks[-1].lp_count <= cold.lp_count + 6
    assert abs(ticks[-1].volume - cold.volume) <= cold.max_gap * 1.0  # same set within δ
    assert ticks[-1].status == cold.status == Status.OK


@pytest.mark.parametrize("seed,k,degenerate", [(0, 500, False), (1, 3000, False),
                                               (2, 400, True)])
def test_kept_dual_hull_clip_equals_clip_hull(seed, k, degenerate):
    """The clip through a kept dual hull of the planes (clip_hull_kept: H's facets inserted
    into a copy of it) is clip_hull's polytope (volume, vertex set, facets, witnesses), for H
    moving tick after tick about one centre; with many planes through one vertex too (the
    walk crosses plateaus)."""
    from reachable_space_ros.core import clipping

    rng = np.random.default_rng(seed)
    hull0 = convex_hull(rng.normal(size=(80, 3)) * 0.3)
    c = hull0.vertices.mean(axis=0)
    A, b = _random_planes(rng, c, k, 0.4 if seed != 1 else rng.uniform(0.3, 1.0, k))
    if degenerate:   # 40 planes through each of two points, and duplicates
        apex = []
        for p in (c + [0.35, 0.0, 0.0], c - [0.0, 0.0, 0.35]):
            n = rng.normal(size=(40, 3)) + 3.0 * (p - c) / np.linalg.norm(p - c)
            n /= np.linalg.norm(n, axis=1, keepdims=True)
            apex.append((n, n @ p))
        A = np.vstack([A] + [n for n, _ in apex] + [A[:50]])
        b = np.concatenate([b] + [o for _, o in apex] + [b[:50]])
    dual = clipping.dual_hull(A, b, c)
    assert dual is not None
    for step in range(4):   # H moves; the kept hull stays while c is deep enough inside it
        hull = convex_hull(hull0.vertices + step * np.array([0.01, -0.005, 0.008]))
        assert clipping.kept_hull_fits(dual, hull)
        W = np.hstack([hull.vertices, np.ones((hull.vertices.shape[0], 1))])
        kept = clipping.clip_hull_kept(hull, W, dual)
        ref = clip_hull(hull, W, A, b)
        assert kept is not None and ref is not None
        g, r = kept.hull, ref.hull
        assert abs(g.volume - r.volume) <= 1e-9 * r.volume
        assert abs(g.volume - _exact_volume(hull, A, b, c)) <= 1e-9 * g.volume
        assert abs(ConvexHull(g.vertices).volume - g.volume) <= 1e-9 * g.volume
        assert g.vertices.shape == r.vertices.shape
        np.testing.assert_allclose(np.sort(g.vertices, axis=0), np.sort(r.vertices, axis=0),
                                   atol=1e-9)
        assert (g.vertices @ A.T <= b + 1e-9).all()
        assert (g.vertices @ hull.normals.T <= hull.offsets + 1e-9).all()
        edges = np.sort(np.concatenate([g.triangles[:, [0, 1]], g.triangles[:, [1, 2]],
                                        g.triangles[:, [2, 0]]]), axis=1)
        _, counts = np.unique(edges, axis=0, return_counts=True)
        assert (counts == 2).all()
        np.testing.assert_allclose(np.einsum("ij,ij->i", g.vertices[g.triangles[:, 0]],
                                             g.normals[g.triangle_facets]),
                                   g.offsets[g.triangle_facets], atol=1e-9)
        np.testing.assert_allclose(kept.witnesses[:, :3], g.vertices, atol=1e-9)
        on_plane = (np.abs(g.normals @ A.T - 1.0) < 1e-12).any(axis=1)
        np.testing.assert_array_equal(on_plane, kept.plane_facets)
        assert kept.plane_facets.sum() == ref.plane_facets.sum()
    # H far off the kept centre: the same faces about its new centroid (recentred)
    hull = convex_hull(hull0.vertices + np.array([0.1, 0.05, -0.05]))
    moved = clipping.recentred(dual, hull.vertices.mean(axis=0))
    assert moved is not None and clipping.kept_hull_fits(moved, hull)
    # in C (clip_recentre) as in numpy; a centre outside a plane has no kept hull in either
    ref_moved = clipping.recentred(dual, hull.vertices.mean(axis=0), native=False)
    assert ref_moved is not None
    np.testing.assert_allclose(moved.P, ref_moved.P, rtol=1e-12, atol=1e-12 * moved.scale)
    np.testing.assert_allclose(moved.Fn, ref_moved.Fn, atol=1e-9)
    np.testing.assert_allclose(moved.Fo, ref_moved.Fo, rtol=1e-9)
    assert abs(moved.scale - ref_moved.scale) <= 1e-12 * moved.scale
    np.testing.assert_array_equal(moved.Fv, dual.Fv)
    beyond = c + (b[0] - A[0] @ c + 1e-6) * A[0]
    assert clipping.recentred(dual, beyond) is None
    assert clipping.recentred(dual, beyond, native=False) is None
    kept = clipping.clip_hull_kept(hull, None, moved)
    ref = clip_hull(hull, None, A, b)
    assert kept is not None and ref is not None
    assert abs(kept.hull.volume - ref.hull.volume) <= 1e-9 * ref.hull.volume
    assert kept.hull.vertices.shape == ref.hull.vertices.shape
    assert abs(kept.hull.volume - _exact_volume(hull, A, b, hull.vertices.mean(axis=0))) \
        <= 1e-9 * kept.hull.volume
    # planes on one side only leave the region around c unbounded: nothing to keep
    assert clipping.dual_hull(np.tile([[0.0, 0.0, 1.0]], (300, 1)) + 0.0,
                              np.linspace(1.0, 2.0, 300), np.zeros(3)) is None


def _assert_same_tick(a, p):
    """Two computers' polytopes of one tick are the same up to rounding and row order."""
    assert a.status == p.status == Status.OK
    assert abs(a.volume - p.volume) <= 1e-9 * p.volume
    assert a.vertices.shape == p.vertices.shape
    assert abs(a.max_gap - p.max_gap) <= 1e-12 and a.lp_count == p.lp_count
    np.testing.assert_allclose(np.sort(a.vertices, axis=0), np.sort(p.vertices, axis=0),
                               atol=1e-9)
    np.testing.assert_allclose(np.sort(a.torques, axis=0), np.sort(p.torques, axis=0),
                               atol=1e-6)


def test_kept_dual_hull_ticks_equal_clip_without_it(panda):
    """Warm ticks along a trajectory with one 1,000-plane set: through the kept dual hull
    (the default) and without it, the same polytopes tick by tick."""
    opts = ReachableSpaceOptions()
    kept = ReachableSpaceComputer(panda, opts)
    plain = ReachableSpaceComputer(panda, opts)
    plain._clip_kept = lambda *args: None   # type: ignore[method-assign]
    free = kept.compute(Q0, np.zeros(panda.n))
    plain.compute(Q0, np.zeros(panda.n))
    planes = _random_planes(np.random.default_rng(4), free.vertices.mean(axis=0), 1000, 0.12)
    o = opts.replace(planes=planes)
    used = 0
    for i in range(8):
        q = Q0 + 0.01 * i
        a = kept.compute(q, np.zeros(panda.n), options=o)
        p = plain.compute(q, np.zeros(panda.n), options=o)
        used += any(d is not None for _, d, _ in kept._dual.values())
        _assert_same_tick(a, p)
    assert used >= 7   # kept from the second tick on


def test_kept_dual_hull_recentred_about_the_last_clipped_centroid(panda, monkeypatch):
    """When H moves off the kept centre, the kept dual hull moves to the last clipped
    polytope's vertex centroid (clipping.recentred) without the Chebyshev LP, and the ticks
    stay those of a computer without the kept hull; a new plane set's first clip takes the
    last centroid as its interior point too."""
    from reachable_space_ros.core import reachable_space as rs

    opts = ReachableSpaceOptions()
    comp = ReachableSpaceComputer(panda, opts)
    plain = ReachableSpaceComputer(panda, opts)
    plain._clip_kept = lambda *args: None   # type: ignore[method-assign]
    free = comp.compute(Q0, np.zeros(panda.n))
    plain.compute(Q0, np.zeros(panda.n))
    g = free.vertices.mean(axis=0)
    rng = np.random.default_rng(8)
    # planes around a point off H's centroid: the centroid is cut off, a centre is needed
    centre = g + 0.8 * (free.vertices[np.argmax(free.vertices[:, 0])] - g)
    A, b = _random_planes(rng, centre, 1000, 0.05)
    assert (A @ g > b).any()
    o = opts.replace(planes=(A, b))
    lps, real_lp = [], rs.chebyshev_center
    monkeypatch.setattr(rs, "chebyshev_center", lambda *a: lps.append(1) or real_lp(*a))
    moved, real_fits = [], rs.kept_hull_fits

    def fits(dual, hull):   # on tick 3 the kept centre is taken as off H once: a refit
        if tick == 3 and not moved:
            moved.append(dual)
            return False
        return real_fits(dual, hull)

    monkeypatch.setattr(rs, "kept_hull_fits", fits)
    for tick in range(6):
        q = Q0 + 0.01 * tick
        before = len(lps)
        _assert_same_tick(comp.compute(q, np.zeros(panda.n), options=o),
                          plain.compute(q, np.zeros(panda.n), options=o))
        if tick == 3:
            dual = next(iter(comp._dual.values()))[1]
            assert moved and dual is not None and dual is not moved[0]
            assert len(lps) == before   # moved to the last clipped centroid: no LP
            np.testing.assert_array_equal(dual.Fv, moved[0].Fv)   # the same faces
    # a new plane set: its first clip (no kept hull yet) about the last centroid, no LP
    A2, b2 = _random_planes(rng, centre, 1000, 0.05)
    o2 = opts.replace(planes=(A2, b2))
    comp._clip_kept = lambda *args: None   # type: ignore[method-assign]
    last, hints, real_clip = comp._inner[("frame", panda.tip_frame)], [], rs.clip_hull
    monkeypatch.setattr(rs, "clip_hull", lambda *a, **kw: hints.append(kw["centres"]) or
                        real_clip(*a, **kw))
    before = len(lps)
    _assert_same_tick(comp.compute(Q0, np.zeros(panda.n), options=o2),
                      plain.compute(Q0, np.zeros(panda.n), options=o2))
    assert len(lps) == before and hints[0][0] is last


def _background_and_plain(panda):
    """(options, a background_hulls computer, one without the kept hull (the reference), the
    plane-free polytope of their first tick at Q0, which both have computed)."""
    opts = ReachableSpaceOptions()
    bg = ReachableSpaceComputer(panda, opts, background_hulls=True)
    plain = ReachableSpaceComputer(panda, opts)
    plain._clip_kept = lambda *args: None   # type: ignore[method-assign]
    free = bg.compute(Q0, np.zeros(panda.n))
    plain.compute(Q0, np.zeros(panda.n))
    return opts, bg, plain, free


def _gate_dual_hull(monkeypatch):
    """Hold every kept dual hull build (reachable_space.dual_hull) until the test sets the
    returned gate: (gate, an event set when a build starts, the names of the builds' threads).
    """
    import threading

    from reachable_space_ros.core import reachable_space as rs

    gate, started, threads = threading.Event(), threading.Event(), []
    real = rs.dual_hull

    def gated(A, b, c):   # the build waits until the test lets it finish
        threads.append(threading.current_thread().name)
        started.set()
        assert gate.wait(60)
        return real(A, b, c)

    monkeypatch.setattr(rs, "dual_hull", gated)
    return gate, started, threads


def test_kept_dual_hull_built_in_the_background_ticks_stay_exact(panda, monkeypatch):
    """background_hulls (the node): a new plane set's kept dual hull is built in a thread; the
    ticks while it runs clip without it and equal a computer without the kept hull, tick by
    tick; once built it serves (same polytopes again); a build for planes replaced meanwhile
    is dropped, never used for the new ones."""
    from reachable_space_ros.core import reachable_space as rs

    gate, started, threads = _gate_dual_hull(monkeypatch)
    opts, bg, plain, free = _background_and_plain(panda)
    rng = np.random.default_rng(5)
    first = opts.replace(planes=_random_planes(rng, free.vertices.mean(axis=0), 1000, 0.12))
    second = opts.replace(planes=_random_planes(rng, free.vertices.mean(axis=0), 1000, 0.12))

    def tick(i, o):
        q = Q0 + 0.01 * i
        a = bg.compute(q, np.zeros(panda.n), options=o)
        p = plain.compute(q, np.zeros(panda.n), options=o)
        _assert_same_tick(a, p)
        return a, p

    def kept_of(o):
        return [d for p, d, _ in bg._dual.values() if p is o.planes and d is not None]

    for i in range(3):   # the first set's build is held: every tick clips without it
        a, p = tick(i, first)
        assert started.wait(60) and not kept_of(first)
        # clip_hull's polytope bit for bit, rows in its order: no kept hull served this tick
        np.testing.assert_array_equal(a.vertices, p.vertices)
        np.testing.assert_array_equal(a.normals, p.normals)
    for i in range(3, 5):   # a new set arrives while the first one's build still runs
        tick(i, second)
        assert not kept_of(first) and not kept_of(second)
    gate.set()
    bg._builder.submit(lambda: None).result(60)   # the queue drained: both builds are done
    pruned, real_prune = [], rs.prune_planes_many
    monkeypatch.setattr(rs, "prune_planes_many", lambda *a: pruned.append(1) or real_prune(*a))
    q5 = Q0 + 0.05
    _assert_same_tick(bg.compute(q5, np.zeros(panda.n), options=second),
                      plain.compute(q5, np.zeros(panda.n), options=second))
    # the finished build is taken before the planes' pruning, which its clip does not need
    assert len(pruned) == 1   # plain's only
    for i in range(6, 9):
        tick(i, second)
    assert kept_of(second) and not kept_of(first)   # the new set's hull serves
    assert threads and all(t.startswith("kept-dual-hull") for t in threads)


def test_no_torques_same_polytopes(panda):
    """torques=False (the node's engine): the same polytopes, bit for bit, through the kept
    dual hull, the clip without it, the in-LP path and without planes; torques (0, n)."""
    free = ReachableSpaceComputer(panda).compute(Q0, np.zeros(panda.n))
    planes = _random_planes(np.random.default_rng(6), free.vertices.mean(axis=0), 1000, 0.12)
    for opts in (ReachableSpaceOptions(planes=planes), ReachableSpaceOptions(),
                 ReachableSpaceOptions(planes=planes, plane_method="lp", time_limit=None),
                 ReachableSpaceOptions(planes=planes, warm_start=False)):
        with_t = ReachableSpaceComputer(panda, opts)
        without = ReachableSpaceComputer(panda, opts.replace(torques=False))
        for i in range(3):
            q = Q0 + 0.01 * i
            a, b = with_t.compute(q, np.zeros(panda.n)), without.compute(q, np.zeros(panda.n))
            assert a.status == b.status == Status.OK, b.status_message
            for name in ("vertices", "triangles", "normals", "offsets"):
                np.testing.assert_array_equal(getattr(a, name), getattr(b, name))
            assert (a.volume, a.max_gap, a.lp_count) == (b.volume, b.max_gap, b.lp_count)
            assert a.torques.shape == (len(a.vertices), panda.n)
            assert b.torques.shape == (0, panda.n)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_clip_about_a_hinted_centre_equals_the_chebyshev_one(seed, monkeypatch):
    """clip_hull's `centres` (tried when H's vertex centroid is outside a plane, before the
    Chebyshev LP): a point well inside gives the same polytope (volume, vertices, facets,
    witnesses); points outside or too close to a plane are passed over (the LP decides)."""
    rng = np.random.default_rng(seed)
    hull = convex_hull(rng.normal(size=(60, 3)))
    g0 = hull.vertices.mean(axis=0)
    A, b = _random_planes(rng, g0 + [0.6, 0.0, 0.0], 400, rng.uniform(0.3, 0.8, 400))
    assert (A @ g0 > b).any()   # the centroid is cut off: a centre is needed
    W = np.hstack([hull.vertices, np.ones((hull.vertices.shape[0], 1))])
    ref = clip_hull(hull, W, A, b)
    assert ref is not None
    inner = ref.hull.vertices.mean(axis=0)
    outside = g0 + 10.0
    near = inner + (b[0] - A[0] @ inner - 1e-9) * A[0]   # 1 nm inside plane 0
    from reachable_space_ros.core import clipping

    lps, real = [], clipping.chebyshev_center
    monkeypatch.setattr(clipping, "chebyshev_center", lambda *a: lps.append(1) or real(*a))
    for centres, lp in (((inner,), 0), ((None, outside, near, inner), 0), ((outside,), 1),
                        ((near, None), 1)):
        del lps[:]
        got = clip_hull(hull, W, A, b, centres=centres)
        assert got is not None and len(lps) == lp   # the LP only when no hint serves
        assert abs(got.hull.volume - ref.hull.volume) <= 1e-9 * ref.hull.volume
        assert abs(got.hull.volume - _exact_volume(hull, A, b, inner)) <= 1e-9 * ref.hull.volume
        np.testing.assert_allclose(np.sort(got.hull.vertices, axis=0),
                                   np.sort(ref.hull.vertices, axis=0), atol=1e-9)
        assert got.hull.normals.shape == ref.hull.normals.shape
        assert got.plane_facets.sum() == ref.plane_facets.sum()
        np.testing.assert_allclose(got.witnesses[:, :3], got.hull.vertices, atol=1e-9)


def test_prepare_planes_builds_a_new_sets_kept_hull_before_its_first_tick(panda, monkeypatch):
    """background_hulls: prepare_planes (the node's planes callback) starts the kept dual hull
    of a new set about the frame's last plane-free hull before any tick with it; once built,
    that set's first tick clips through it (no cold clip, no pruning) and equals a computer
    without the kept hull. Nothing starts for a set that barely cuts H, for few planes, or a
    second time for the same set."""
    from reachable_space_ros.core import reachable_space as rs

    opts, bg, plain, free = _background_and_plain(panda)
    key = ("frame", panda.tip_frame)
    assert bg._free[key] is not None and not bg._building
    rng = np.random.default_rng(21)
    g = free.vertices.mean(axis=0)
    far = opts.replace(planes=_random_planes(rng, g, 1000, 5.0))   # none cuts H
    bg.prepare_planes(far.planes)
    few = opts.replace(planes=_random_planes(rng, g, rs.CLIP_MIN_PLANES, 0.12))
    bg.prepare_planes(few.planes)
    assert not bg._building
    o = opts.replace(planes=_random_planes(rng, g, 1000, 0.12))
    bg.prepare_planes(o.planes)
    planes, future = bg._building[key]
    assert planes is o.planes
    assert future.result(60) is not None
    bg.prepare_planes(o.planes)   # the same set again: the build in hand is kept
    assert bg._building[key][1] is future
    cold, pruned = [], []
    real_clip, real_prune = rs.clip_hull, rs.prune_planes_many
    monkeypatch.setattr(rs, "clip_hull", lambda *a, **kw: cold.append(1) or real_clip(*a, **kw))
    monkeypatch.setattr(rs, "prune_planes_many", lambda *a: pruned.append(1) or real_prune(*a))
    q = Q0 + 0.01
    a = bg.compute(q, np.zeros(panda.n), options=o)
    assert not cold and not pruned   # through the prepared kept hull
    _assert_same_tick(a, plain.compute(q, np.zeros(panda.n), options=o))
    assert bg._dual[key][0] is o.planes and bg._dual[key][1] is not None
    bg.prepare_planes(o.planes)   # kept already: nothing to build
    assert key not in bg._building


def test_ticks_while_a_prepared_hull_builds_clip_unpruned_bit_for_bit(panda, monkeypatch):
    """While the thread builds a new set's kept hull (prepare_planes), its ticks take the
    planes that cut H from the whole set without the pruning: the polytope of a computer that
    prunes, bit for bit (the same rows in the same order); an empty set is still EMPTY."""
    from reachable_space_ros.core import reachable_space as rs

    gate, _, _ = _gate_dual_hull(monkeypatch)
    opts, bg, plain, free = _background_and_plain(panda)
    rng = np.random.default_rng(22)
    o = opts.replace(planes=_random_planes(rng, free.vertices.mean(axis=0), 1000, 0.12))
    bg.prepare_planes(o.planes)
    pruned, real_prune = [], rs.prune_planes_many
    monkeypatch.setattr(rs, "prune_planes_many", lambda *a: pruned.append(1) or real_prune(*a))
    try:
        for i in range(1, 4):
            q = Q0 + 0.01 * i
            before = len(pruned)
            a = bg.compute(q, np.zeros(panda.n), options=o)
            assert len(pruned) == before   # none for bg
            p = plain.compute(q, np.zeros(panda.n), options=o)
            _assert_same_tick(a, p)
            np.testing.assert_array_equal(a.vertices, p.vertices)
            np.testing.assert_array_equal(a.normals, p.normals)
        # a plane excluding every reachable point while the build is held: EMPTY as in-LP
        A, b = o.planes.A, o.planes.b
        g = free.vertices.mean(axis=0)
        wall = opts.replace(planes=(np.vstack([A, [[1.0, 0.0, 0.0]]]),
                                    np.append(b, g[0] - 10.0)))
        bg.prepare_planes(wall.planes)
        e = bg.compute(Q0, np.zeros(panda.n), options=wall)
        assert e.status == plain.compute(Q0, np.zeros(panda.n), options=wall).status \
            == Status.EMPTY
    finally:
        gate.set()
