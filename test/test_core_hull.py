"""Convex hull geometry (V-rep + merged H-rep, outward winding, degenerate inputs) and ICHM."""
import numpy as np
import pytest
from scipy.spatial import ConvexHull

from reachable_space_ros.core import HullError, convex_hull, iterative_convex_hull
from reachable_space_ros.core.ichm import default_directions, outer_vertices

CUBE = np.array([[x, y, z] for x in (0, 1) for y in (0, 1) for z in (0, 1)], float)


def _mesh_volume(g):
    v = g.vertices[g.triangles]
    return float(np.einsum("ij,ij->i", v[:, 0], np.cross(v[:, 1], v[:, 2])).sum() / 6.0)


def _check_geometry(g, points, tol=1e-9):
    # every input point inside the H-rep, every vertex on it
    assert (points @ g.normals.T <= g.offsets + tol).all()
    np.testing.assert_allclose(np.linalg.norm(g.normals, axis=1), 1.0)
    if g.dimension == 3:
        # outward winding: the signed mesh volume is the hull volume
        assert _mesh_volume(g) == pytest.approx(g.volume, rel=1e-9)
        # each triangle lies in its facet, each facet has >= 3 vertices on it
        tri = g.vertices[g.triangles]
        n = g.normals[g.triangle_facets]
        d = g.offsets[g.triangle_facets]
        assert np.abs(np.einsum("ijk,ik->ij", tri, n) - d[:, None]).max() < tol
        on = np.abs(g.vertices @ g.normals.T - g.offsets) < tol
        assert (on.sum(axis=0) >= 3).all()
        # Euler: V - E + F = 2 for the triangulation
        edges = {
            tuple(sorted(e))
            for t in g.triangles
            for e in ((t[0], t[1]), (t[1], t[2]), (t[2], t[0]))
        }
        assert len(g.vertices) - len(edges) + len(g.triangles) == 2


@pytest.mark.parametrize("joggle", [False, True])
def test_cube_facets_merged(joggle):
    g = convex_hull(CUBE, joggle=joggle)
    assert g.dimension == 3 and len(g.normals) == 6 and len(g.triangles) == 12
    assert g.volume == pytest.approx(1.0, rel=1e-9)
    _check_geometry(g, CUBE, tol=1e-9)


def test_random_clouds_match_qhull():
    rng = np.random.default_rng(0)
    for _ in range(20):
        pts = rng.normal(size=(rng.integers(4, 80), 3)) * rng.uniform(0.01, 1.0, 3)
        g = convex_hull(pts)
        ref = ConvexHull(pts)
        assert g.volume == pytest.approx(ref.volume, rel=1e-12)
        assert set(g.source_indices) == set(ref.vertices)
        _check_geometry(g, pts)


def test_zonotope_coplanar_facets_merged():
    rng = np.random.default_rng(1)
    G = rng.normal(size=(3, 4))
    corners = np.array([[a, b, c, d] for a in (-1, 1) for b in (-1, 1) for c in (-1, 1)
                        for d in (-1, 1)], float) @ G.T
    g = convex_hull(corners)
    # a zonotope with 4 generators in general position has 2 * C(4, 2) = 12 facets
    assert len(g.normals) == 12
    _check_geometry(g, corners)


def test_flat_cloud_is_a_polygon():
    rng = np.random.default_rng(2)
    uv = rng.normal(size=(30, 2))
    basis = np.linalg.qr(rng.normal(size=(3, 3)))[0]
    pts = uv @ basis[:, :2].T + np.array([0.3, -0.2, 0.5])
    g = convex_hull(pts)
    assert g.dimension == 2 and g.volume == 0.0
    assert (pts @ g.normals.T <= g.offsets + 1e-9).all()
    w = basis[:, 2]
    # the two plane normals are there and squeeze the set to its plane
    k = np.argmax(np.abs(g.normals @ w))
    assert abs(abs(g.normals[k] @ w) - 1) < 1e-9
    assert len(g.triangles) == len(g.vertices) - 2
    # the polygon area from the fan equals the 2-d hull area
    v = g.vertices[g.triangles]
    area = 0.5 * np.linalg.norm(np.cross(v[:, 1] - v[:, 0], v[:, 2] - v[:, 0]), axis=1).sum()
    assert area == pytest.approx(ConvexHull(uv).volume, rel=1e-9)


def test_segment_and_point():
    seg = convex_hull(np.array([[0, 0, 0], [1, 2, 3], [0.5, 1, 1.5]], float))
    assert seg.dimension == 1 and len(seg.vertices) == 2
    assert (np.array([[0.25, 0.5, 0.75]]) @ seg.normals.T <= seg.offsets + 1e-9).all()
    assert not (np.array([[0.25, 0.5, 0.8]]) @ seg.normals.T <= seg.offsets + 1e-9).all()
    pt = convex_hull(np.array([[1.0, 2.0, 3.0]] * 3))
    assert pt.dimension == 0 and len(pt.vertices) == 1
    assert (np.array([1.0, 2.0, 3.0]) @ pt.normals.T <= pt.offsets + 1e-12).all()


def test_nearly_flat_cloud_respects_tolerance():
    square = CUBE[CUBE[:, 2] == 0]
    pts = np.vstack([square, square + [0, 0, 1e-8]])
    assert convex_hull(pts, flat_tolerance=1e-6).dimension == 2
    assert convex_hull(pts, flat_tolerance=1e-10).dimension == 3


@pytest.mark.parametrize("bad", [np.zeros((0, 3)), np.zeros((3, 2)), np.full((4, 3), np.nan)])
def test_bad_hull_input(bad):
    with pytest.raises(HullError):
        convex_hull(bad)


# --- ICHM on a known body --------------------------------------------------------------------
def _cloud_oracle(points):
    def support(D):
        idx = np.argmax(D @ points.T, axis=1)
        return points[idx], np.einsum("ij,ij->i", D, points[idx]), idx[:, None].astype(float)
    return support


def test_ichm_recovers_a_polytope_exactly():
    rng = np.random.default_rng(4)
    pts = rng.normal(size=(200, 3)) * [0.3, 0.2, 0.1]
    res = iterative_convex_hull(_cloud_oracle(pts), tolerance=1e-3)
    ref = ConvexHull(pts)
    assert res.converged and res.max_gap <= 1e-3
    assert res.hull.volume <= ref.volume * (1 + 1e-9)  # joggled qhull: volume exact to ~1e-11
    # the certificate: the true body is inside the hull's facets pushed out by max_gap
    assert (pts @ res.hull.normals.T <= res.hull.offsets + res.max_gap + 1e-12).all()
    # witnesses identify the generating points
    np.testing.assert_allclose(pts[res.witnesses[:, 0].astype(int)], res.hull.vertices)


def test_ichm_on_a_smooth_body_converges_within_tolerance():
    def ellipsoid(D):
        A = np.diag([0.3, 0.2, 0.1])
        p = (D @ A @ A) / np.linalg.norm(D @ A, axis=1, keepdims=True)
        return p, np.einsum("ij,ij->i", D, p), np.zeros((len(D), 0))
    for tol in (1e-2, 1e-3):
        res = iterative_convex_hull(ellipsoid, tolerance=tol)
        assert res.converged
        # sampled directions: support of the hull within tol of the ellipsoid's
        rng = np.random.default_rng(5)
        U = rng.normal(size=(2000, 3))
        U /= np.linalg.norm(U, axis=1, keepdims=True)
        gap = ellipsoid(U)[1] - (U @ res.hull.vertices.T).max(axis=1)
        assert gap.min() >= -1e-12 and gap.max() <= tol * 1.0001


def test_ichm_flat_body_gives_dimension_two():
    square = np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0.0]]) @ np.linalg.qr(
        np.random.default_rng(6).normal(size=(3, 3)))[0].T
    res = iterative_convex_hull(_cloud_oracle(square), tolerance=1e-3)
    assert res.converged and res.hull.dimension == 2 and len(res.hull.vertices) == 4


def test_ichm_budgets_stop_uncertified():
    def ellipsoid(D):
        a = np.array([0.3, 0.2, 0.1])
        p = D * a ** 2 / np.linalg.norm(D * a, axis=1, keepdims=True)
        return p, np.einsum("ij,ij->i", D, p), np.zeros((len(D), 0))
    res = iterative_convex_hull(ellipsoid, tolerance=1e-6, max_lps=60)
    assert not res.converged and res.stop_reason == "LP limit" and res.lp_count <= 60
    res = iterative_convex_hull(ellipsoid, tolerance=1e-6, max_iterations=2)
    assert not res.converged and res.stop_reason == "iteration limit"


def test_outer_vertices_of_a_cube():
    # the 6 axis half-spaces |x_i| <= 1 intersect in the 8 corners of the cube
    dirs = np.vstack([np.eye(3), -np.eye(3)])
    W = outer_vertices(dirs, np.ones(6), np.array([0.1, -0.2, 0.3]))
    assert sorted(map(tuple, np.round(W, 9))) == sorted(map(tuple, (CUBE * 2 - 1).astype(float)))
    assert outer_vertices(dirs[:5], np.ones(5), np.zeros(3)) is None  # unbounded
    assert outer_vertices(dirs, np.ones(6), np.array([2.0, 0, 0])) is None  # centre outside
    assert default_directions().shape == (14, 3)


def test_ichm_hausdorff_certificate_on_a_spiky_body():
    # a flat wide slab plus a thin needle: facet gaps alone can miss most of the needle
    rng = np.random.default_rng(7)
    slab = rng.uniform(-1, 1, size=(300, 3)) * [0.2, 0.2, 0.01]
    needle = np.array([[0.05, 0.05, 0.25], [0.051, 0.05, 0.25]])
    pts = np.vstack([slab, needle])
    U = rng.normal(size=(4000, 3))
    U /= np.linalg.norm(U, axis=1, keepdims=True)
    for tol in (1e-2, 1e-3):
        res = iterative_convex_hull(_cloud_oracle(pts), tolerance=tol, certify_hausdorff=True)
        assert res.converged and res.hausdorff_bound <= tol
        true = (U @ pts.T).max(1) - (U @ res.hull.vertices.T).max(1)
        assert true.min() >= -1e-12 and true.max() <= res.hausdorff_bound + 1e-12


def test_closest_points_on_mesh_match_brute_force():
    from reachable_space_ros.core.ichm import _closest_points_on_mesh
    rng = np.random.default_rng(8)
    g = convex_hull(rng.normal(size=(40, 3)))
    W = rng.normal(size=(50, 3)) * 3
    dist, closest = _closest_points_on_mesh(W, g.vertices, g.triangles)
    # brute force: dense barycentric samples of every triangle
    a = np.linspace(0, 1, 61)
    bu, bv = np.meshgrid(a, a)
    keep = bu + bv <= 1
    bu, bv = bu[keep], bv[keep]
    tri = g.vertices[g.triangles]
    S = (tri[:, None, 0] * (1 - bu - bv)[None, :, None] + tri[:, None, 1] * bu[None, :, None]
         + tri[:, None, 2] * bv[None, :, None]).reshape(-1, 3)
    brute = np.sqrt(((W[:, None] - S[None]) ** 2).sum(2)).min(1)
    assert (dist <= brute + 1e-12).all() and (brute - dist).max() < 0.05
    np.testing.assert_allclose(np.linalg.norm(W - closest, axis=1), dist, atol=1e-12)
