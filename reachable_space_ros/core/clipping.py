"""Exact clipping of a convex polytope by environment half-spaces (eq. 10 projected).

Environment planes constrain x only, so the constrained reachable space is the plane-free one
cut by the half-spaces:  P_x(planes) = P_x ∩ {A_e x <= b_e}.  ICHM computes an inner polytope
H ⊆ P_x with facets (n_k, d_k) certified by  P_x ⊆ {n_k . x <= d_k + δ_k}.  Then

    H ∩ Π  ⊆  P_x ∩ Π  ⊆  ∩_k {n_k . x <= d_k + δ_k} ∩ Π,        Π = {A_e x <= b_e}

so H ∩ Π is an inner polytope of the constrained set with the same certificate: its plane
facets have gap 0, the facets it keeps from H keep their ICHM gap (max_gap still bounds the
true set). Its vertices are reachable too: x = Σ λ_j v_j (a convex combination of H's vertices)
is reached by y = Σ λ_j y_j, because x = x_free + J y is affine and the feasible set of y is
convex; the torque is affine in y (tau = tau_d + (2/t_h^2) M y), so the vertex witnesses are
combined with the same weights (`clip_hull` returns them).

Algorithm (`clip_hull`): drop the planes no vertex of H violates (they cut nothing); take a
point c strictly inside H ∩ Π (the vertex centroid, else the Chebyshev centre of an LP); by
polar duality about c, the half-spaces a.x <= b become the points a / (b - a.c), whose convex
hull (one qhull call) has one vertex per facet of H ∩ Π and one triangle per vertex (facet
plane n.p + e = 0 -> vertex c - n / e). The mesh is built from the dual triangulation without a
second hull: each primal facet (a dual vertex) is fanned from one of its vertices across the
primal edges (the dual edges around it).

Kept dual hull (`dual_hull`, `clip_hull_kept`): the planes' dual points do not depend on H, so
for a plane set that stays while H changes tick after tick (a 10,000-plane message in the
node) their hull about one point c is built once and kept; each tick inserts only H's ~60
facets' dual points into a copy of it (core/_clip.c: each point at the face that a walk over
the hull finds it most beyond: the face maximising n_f.p / e_f, which is the linear function
p.(x - c) over the primal vertices, so climbing to a face no neighbour improves on finds the
maximum). The result is the same polytope H ∩ Π (its rows in another order), valid while c
stays strictly inside H (the caller rebuilds the kept hull about a new c when it does not).

The clipping is exact up to rounding: nothing is approximated beyond H itself.
"""
from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from scipy.spatial import QhullError

from .hull import _KEY_WEIGHTS, HullGeometry, _qhull, _triangle_normals

__all__ = ["ClipResult", "DualHull", "clip_hull", "clip_hull_kept", "dual_hull", "halfspace_mesh",
           "recentred", "violating_planes", "chebyshev_center"]

# a plane must cut H deeper than this (relative to H's size) to be applied
_CUT_TOL = 1e-12
# the interior point must be at least this far (relative to H's size) inside every half-space
_INTERIOR_TOL = 1e-9
# a hinted interior point (clip_hull `centres`) must lie this far (relative to H's size)
# inside every half-space: its dual points stay well scaled, as the Chebyshev centre's
_HINT_SLACK = 1e-3
# clipped vertices closer than this (relative to H's size) are one (several planes through one
# vertex: their dual triangles are coplanar up to rounding)
_MERGE_TOL = 1e-11


@dataclass(frozen=True)
class ClipResult:
    """H ∩ Π (module docstring) and where its facets come from."""

    hull: HullGeometry          # the clipped polytope, both representations
    witnesses: np.ndarray | None  # (N, w) witness (LP solution y) of each vertex, combined
    #                             from H's; None when clip_hull was given none (no torques)
    plane_facets: np.ndarray    # (K,) bool: facet k lies on an environment plane (gap 0)
    planes_applied: int         # planes that cut H (the others were dropped)


@dataclass(frozen=True)
class DualHull:
    """The dual hull of k planes A x <= b about c (module docstring), kept for
    `clip_hull_kept`: dual points P (k, 3), faces (vertex indices Fv, neighbours Fnb, unit
    normals Fn, offsets Fo; nf of them), scale = max |P|.
    """

    A: np.ndarray
    b: np.ndarray
    c: np.ndarray
    P: np.ndarray
    Fv: np.ndarray
    Fnb: np.ndarray
    Fn: np.ndarray
    Fo: np.ndarray
    nf: int
    scale: float


# c must lie this far (relative to H's size) inside every facet of H for the kept hull to be
# used: H's dual points stay within ~1 / (this * size) of c's, well scaled against the planes'
KEPT_INTERIOR = 0.02


def dual_hull(A: np.ndarray, b: np.ndarray, c: np.ndarray) -> DualHull | None:
    """The dual hull of the planes {A x <= b} ((k, 3) unit rows) about c, strictly inside
    every one of them; None when the planes do not bound a region around c (their dual hull
    does not hold the origin: the kept hull is for many planes all around), when the C
    clipping is not built, or on numerical trouble.
    """
    lib = _native()
    A = np.ascontiguousarray(A, dtype=float).reshape(-1, 3)
    b = np.ascontiguousarray(b, dtype=float).reshape(-1)
    c = np.ascontiguousarray(c, dtype=float)
    k = b.size
    if lib is None or k < 4:
        return None
    P = np.empty((k, 3))
    Fv = np.empty((2 * k, 3), dtype=np.int32)
    Fnb = np.empty((2 * k, 3), dtype=np.int32)
    Fn = np.empty((2 * k, 3))
    Fo = np.empty(2 * k)
    st, nf, scale = lib.clip_dual_hull(A, b, c, P, Fv, Fnb, Fn, Fo)
    if st != 0:
        return None
    return DualHull(A, b, c, P, Fv[:nf].copy(), Fnb[:nf].copy(), Fn[:nf].copy(), Fo[:nf].copy(),
                    int(nf), float(scale))


def recentred(dual: DualHull, c: np.ndarray, native: bool = True) -> DualHull | None:
    """The kept dual hull of the same planes about another point c (strictly inside every
    plane), without a new hull: the dual points about c and about dual.c are related by a
    projective map that keeps c's side of every plane, so the faces (which planes meet at
    which vertex of Π) stay and only their points and planes are recomputed, O(k); in C
    (core/_clip.c clip_recentre: 0.6 against 4.4 ms for this numpy path on a 10,000-plane
    hull) when built and `native`. None when c is not inside every plane or a face loses its area.
    """
    c = np.ascontiguousarray(c, dtype=float)
    lib = _native() if native else None
    if lib is not None:
        P = np.empty_like(dual.P)
        n = np.empty_like(dual.Fn)
        off = np.empty_like(dual.Fo)
        st, scale = lib.clip_recentre(dual.A, dual.b, c, dual.Fv, P, n, off)
        if st != 0:
            return None
        return DualHull(dual.A, dual.b, c, P, dual.Fv, dual.Fnb, n, off, dual.nf, float(scale))
    slack = dual.b - dual.A @ c
    if not slack.min() > 0:
        return None
    P = dual.A / slack[:, None]
    p0, p1, p2 = P[dual.Fv[:, 0]], P[dual.Fv[:, 1]], P[dual.Fv[:, 2]]
    n = np.cross(p1 - p0, p2 - p0)
    length = np.linalg.norm(n, axis=1)
    scale = float(np.abs(P).max())
    if not length.min() > 1e-20 * scale * scale:
        return None
    n /= length[:, None]
    off = np.maximum(np.maximum(np.einsum("ij,ij->i", n, p0), np.einsum("ij,ij->i", n, p1)),
                     np.einsum("ij,ij->i", n, p2))
    if not off.min() > 1e-11 * scale:
        return None
    return DualHull(dual.A, dual.b, c, P, dual.Fv, dual.Fnb, n, off, dual.nf, scale)


def kept_hull_fits(dual: DualHull, hull: HullGeometry) -> bool:
    """Whether `clip_hull_kept` can use `dual` for H: its c at least KEPT_INTERIOR (relative
    to H's size) inside every facet of H.
    """
    size = float(np.ptp(hull.vertices, axis=0).max())
    return bool((hull.offsets - hull.normals @ dual.c).min() > KEPT_INTERIOR * size)


def clip_hull_kept(hull: HullGeometry, witnesses: np.ndarray | None, dual: DualHull
                   ) -> ClipResult | None:
    """`clip_hull`(hull, witnesses, dual.A, dual.b) by inserting H's facets into the kept dual
    hull of the planes (module docstring): the same polytope up to rounding, its facet rows
    numbered planes first. Requires `kept_hull_fits(dual, hull)`. None when H ∩ Π is empty or
    lower-dimensional, or on numerical trouble (the caller then uses clip_hull).
    """
    lib = _native()
    if lib is None:
        return None
    k = dual.b.size
    HA = np.vstack([dual.A, hull.normals])
    Hb = np.concatenate([dual.b, hull.offsets])
    m = HA.shape[0]
    size = float(np.ptp(hull.vertices, axis=0).max())
    V = np.empty((2 * m, 3))
    T = np.empty((6 * m, 3), dtype=np.int32)
    TF = np.empty(6 * m, dtype=np.int32)
    K = np.empty(m, dtype=np.int32)
    st, nv, nt, nk, volume = lib.clip_mesh_cached(
        dual.P, dual.Fv, dual.Fnb, dual.Fn, dual.Fo, dual.nf, dual.scale, HA, Hb, dual.c,
        _MERGE_TOL * size, V, T, TF, K)
    if st != 0:
        return None
    verts, used = V[:nv], K[:nk].astype(np.intp)
    out = HullGeometry(
        vertices=verts, triangles=T[:nt].astype(np.intp), normals=HA[used], offsets=Hb[used],
        volume=float(volume), dimension=3, source_indices=np.arange(nv),
        triangle_facets=TF[:nt].astype(np.intp))
    wit = None if witnesses is None else _witnesses(hull, witnesses, verts)
    plane_facets = used < k
    return ClipResult(out, wit, plane_facets, int(np.count_nonzero(plane_facets)))


def violating_planes(vertices: np.ndarray, A: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Indices of the planes a_i . x <= b_i that some vertex violates by more than
    _CUT_TOL (1 + |b_i|) (the ones that cut CH); in C (core/_clip.c) when built: a plane is
    decided at its first violating vertex, without the (k, N) product.
    """
    lib = _native()
    if lib is not None and vertices.shape[0] > 0:
        idx = np.empty(b.size, dtype=np.int32)
        n = lib.clip_cutting(np.ascontiguousarray(vertices, dtype=float),
                             np.ascontiguousarray(A, dtype=float),
                             np.ascontiguousarray(b, dtype=float), _CUT_TOL, idx)
        return idx[:n].astype(np.intp)
    scale = _CUT_TOL * (1.0 + np.abs(b))
    return np.flatnonzero((A @ vertices.T).max(axis=1) > b + scale)


def chebyshev_center(A: np.ndarray, b: np.ndarray, lower: np.ndarray, upper: np.ndarray
                     ) -> tuple[np.ndarray, float] | None:
    """Centre and radius of the largest ball in {A x <= b} (unit rows) within the box
    [lower, upper] (which must hold the set): the LP

        max r  s.t.  a_i . c + r <= b_i,   lower <= c <= upper,   0 <= r <= max(upper - lower)

    on the native simplex (core/_simplex.c, HiGHS when it cannot certify a vertex), so the
    clipping never pays scipy.optimize (its import alone is 50-500 ms: the 1,000-plane tail of
    benchmarks/bench_reachable_space.py). None when infeasible.
    """
    from .lp_backends import LpError, make_solver

    k = A.shape[0]
    G = np.hstack([A, np.ones((k, 1))])
    lo = np.append(np.asarray(lower, dtype=float), 0.0)
    up = np.append(np.asarray(upper, dtype=float), float(np.max(upper - lower)))
    try:
        try:
            solver = make_solver("native", lo, up, G, b)
        except ImportError:   # the C extension not built
            solver = make_solver("highs", lo, up, G, b)
        if not solver.feasible:
            return None
        x, _ = solver.maximize(np.array([0.0, 0.0, 0.0, 1.0]))
    except LpError:
        return None
    return np.asarray(x[:3]), float(x[3])


def clip_hull(hull: HullGeometry, witnesses: np.ndarray | None, A: np.ndarray, b: np.ndarray,
              cutting: bool = False, centres: Sequence[np.ndarray | None] = ()
              ) -> ClipResult | None:
    """H ∩ {A x <= b} for a full-dimensional hull H (module docstring).

    Parameters
    ----------
    hull : HullGeometry of H (dimension 3), with unit normals and its vertices' witnesses
        `witnesses` (N, w) (row j reaches hull.vertices[j]); None for a polytope without
        witnesses (an outer bound: no torques), which skips their combination and returns
        witnesses None (the same hull, bit for bit).
    A, b : (k, 3) unit normals and (k,) offsets of the planes a_i . x <= b_i.
    cutting : True when every plane is known to cut H (`violating_planes` already ran).
    centres : points to try as the interior point c when H's vertex centroid is not one
        (each accepted at least _HINT_SLACK of H's size inside every half-space), before
        the Chebyshev centre's LP (~40 % of a 10,000-plane clip): the previous tick's
        clipped centroid, the frame's free position. The same polytope about any c.

    Returns
    -------
    ClipResult, or None when H ∩ Π is empty or lower-dimensional (the caller decides: those
    cases need the constrained set itself, not its inner approximation).
    """
    V = hull.vertices
    A = np.asarray(A, dtype=float).reshape(-1, 3)
    b = np.asarray(b, dtype=float).reshape(-1)
    cut = np.arange(b.size) if cutting else violating_planes(V, A, b)
    if cut.size == 0:
        return ClipResult(hull, witnesses, np.zeros(hull.normals.shape[0], dtype=bool), 0)
    if not cutting:
        A, b = A[cut], b[cut]
    HA = np.vstack([hull.normals, A])
    Hb = np.concatenate([hull.offsets, b])
    size = float(np.ptp(V, axis=0).max())
    c = V.mean(axis=0)
    slack = Hb - HA @ c
    if slack.min() <= _INTERIOR_TOL * size:
        for hint in centres:
            if hint is not None and (Hb - HA @ hint).min() > _HINT_SLACK * size:
                c = np.asarray(hint, dtype=float)
                break
        else:
            cheb = chebyshev_center(HA, Hb, V.min(axis=0), V.max(axis=0))
            if cheb is None or cheb[1] <= _INTERIOR_TOL * size:
                return None   # empty, or flat: no interior point
            c = cheb[0]
    nH = hull.normals.shape[0]
    mesh = halfspace_mesh(HA, Hb, c, size)
    if mesh is None:
        mesh = _mesh_qhull(HA, Hb, c, size)
    if mesh is None:
        return None
    verts, tris, tri_facet, used, volume = mesh
    out = HullGeometry(
        vertices=verts, triangles=tris, normals=HA[used], offsets=Hb[used], volume=volume,
        dimension=3, source_indices=np.arange(verts.shape[0]), triangle_facets=tri_facet)
    wit = None if witnesses is None else _witnesses(hull, witnesses, verts)
    return ClipResult(out, wit, used >= nH, int(cut.size))


_NATIVE: list = []   # the C module (or None: not built), looked up once
#: The functions of core/_clip.c this module calls: a build that lacks one (an extension not
#: rebuilt after a change of _clip.c) counts as not built, so every path takes numpy alike.
_NATIVE_FUNCTIONS = ("clip_cutting", "clip_dual_hull", "clip_mesh", "clip_mesh_cached",
                     "clip_recentre", "clip_witnesses")


def _native():
    """The C clipping (the module ``core._clip``, core/_clip.c), or None when it is not built
    or lacks one of ``_NATIVE_FUNCTIONS`` (looked up once: an import statement per call cost
    ~10 µs, 4 calls per clip).
    """
    if not _NATIVE:
        try:
            from . import _clip
        except ImportError:
            _NATIVE.append(None)
        else:
            complete = all(hasattr(_clip, f) for f in _NATIVE_FUNCTIONS)
            _NATIVE.append(_clip if complete else None)
    return _NATIVE[0]


def halfspace_mesh(HA: np.ndarray, Hb: np.ndarray, c: np.ndarray, size: float
                 ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, float] | None:
    """(vertices, triangles, facet of each triangle, rows that are facets, volume) of
    {HA x <= Hb} by the C dual quickhull (core/_clip.c), or None (not built, or numerical
    trouble: the qhull path decides).
    """
    native = _native()
    if native is None:
        return None
    m = HA.shape[0]
    V = np.empty((2 * m, 3))
    T = np.empty((6 * m, 3), dtype=np.int32)
    TF = np.empty(6 * m, dtype=np.int32)
    K = np.empty(m, dtype=np.int32)
    st, nv, nt, nk, volume = native.clip_mesh(
        np.ascontiguousarray(HA, dtype=float), np.ascontiguousarray(Hb, dtype=float),
        np.ascontiguousarray(c, dtype=float), _MERGE_TOL * size, V, T, TF, K)
    if st != 0:
        return None
    return V[:nv], T[:nt].astype(np.intp), TF[:nt].astype(np.intp), K[:nk].astype(np.intp), \
        float(volume)


def _mesh_qhull(HA: np.ndarray, Hb: np.ndarray, c: np.ndarray, size: float
                ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, float] | None:
    """As halfspace_mesh, by qhull on the dual points (the reference path; None when H ∩ Π has
    no proper dual about c or no volume).
    """
    slack = Hb - HA @ c
    dual = HA / slack[:, None]
    try:
        tri = _qhull(dual, joggle=False)
    except QhullError:
        return None
    S = tri.simplices
    N = tri.neighbors
    eq = tri.equations
    # orient every dual triangle outward (qhull's are not consistently wound); its neighbour
    # columns follow the vertex columns
    flip = np.einsum("ij,ij->i", _triangle_normals(dual, S), eq[:, :3]) < 0
    if flip.any():
        S, N = S.copy(), N.copy()
        S[flip, 1], S[flip, 2] = S[flip, 2], S[flip, 1].copy()
        N[flip, 1], N[flip, 2] = N[flip, 2], N[flip, 1].copy()
    if (eq[:, 3] >= 0).any():   # c on the boundary of a half-space: no proper dual
        return None
    # primal vertex of each dual triangle; triangles of one merged dual facet share a vertex
    P = c - eq[:, :3] / eq[:, 3:4]
    # identical rows have identical keys (np.unique on rows costs ~10x more)
    _, first_t, vid = np.unique(P @ _KEY_WEIGHTS[:3], return_index=True, return_inverse=True)
    verts, vid = P[first_t], vid.reshape(-1)
    # primal facet f = S[t, s]; around it, triangle t's neighbour across the edge
    # (S[t, s], S[t, s+2]) is N[t, s+1]: each edge of facet f appears once, oriented. Fan
    # from the facet's first vertex (anchor) across every edge not touching it.
    T = S.shape[0]
    t_idx = np.repeat(np.arange(T), 3)
    facet = S.reshape(-1)
    nxt = N[:, [1, 2, 0]].reshape(-1)
    a_v, b_v = vid[t_idx], vid[nxt]
    anchor_t = np.empty(dual.shape[0], dtype=np.intp)
    anchor_t[facet[::-1]] = t_idx[::-1]          # the last write wins: the first triangle
    anc = vid[anchor_t[facet]]
    keep = (a_v != b_v) & (a_v != anc) & (b_v != anc)
    tris = np.stack([anc[keep], a_v[keep], b_v[keep]], axis=1)
    tri_facet = facet[keep]
    # outward winding: the fan follows the dual orientation, which may be the mirror of the
    # primal one; one global check decides, then each triangle is checked against its plane
    cross = _triangle_normals(verts, tris)
    wrong = np.einsum("ij,ij->i", cross, HA[tri_facet]) < 0
    if wrong.any():
        tris[wrong, 1], tris[wrong, 2] = tris[wrong, 2], tris[wrong, 1].copy()
        cross[wrong] *= -1.0
    area2 = np.linalg.norm(cross, axis=1)
    good = area2 > 1e-15 * size * size
    tris, tri_facet, cross = tris[good], tri_facet[good], cross[good]
    used = np.unique(tri_facet)
    remap = np.full(dual.shape[0], -1, dtype=np.intp)
    remap[used] = np.arange(used.size)
    # every vertex in use (a vertex only on degenerate triangles is a duplicate by rounding)
    in_use = np.zeros(verts.shape[0], dtype=bool)
    in_use[tris.reshape(-1)] = True
    if not in_use.all():
        vmap = np.cumsum(in_use) - 1
        verts, tris = verts[in_use], vmap[tris]
    volume = float(np.einsum("ij,ij->i", verts[tris[:, 0]], cross).sum() / 6.0)
    if not volume > 0:
        return None
    return verts, tris, remap[tri_facet], used, volume


def _witnesses(hull: HullGeometry, W: np.ndarray, X: np.ndarray, native: bool = True
               ) -> np.ndarray:
    """Witness of each point X[i] ∈ H as the same convex combination of H's vertex witnesses:
    the ray from the vertex centroid g through X[i] leaves H at z on a triangle (v0, v1, v2);
    z = Σ β_j v_j (barycentric) and X[i] = g + s (z - g), so w = (1 - s) w_g + s Σ β_j w_j.
    In C (core/_clip.c: exit facet from H's H-rep, then its triangles) when built and `native`.
    """
    V = hull.vertices
    if W.shape[1] == 0:
        return np.zeros((X.shape[0], 0))
    lib = _native() if native else None
    if lib is not None and V.shape[0] > 0:
        out = np.empty((X.shape[0], W.shape[1]))
        lib.clip_witnesses(np.ascontiguousarray(V, dtype=float),
                           np.ascontiguousarray(W, dtype=float),
                           np.ascontiguousarray(hull.normals, dtype=float),
                           np.ascontiguousarray(hull.offsets, dtype=float),
                           np.ascontiguousarray(hull.triangles, dtype=np.int32),
                           np.ascontiguousarray(hull.triangle_facets, dtype=np.int32),
                           np.ascontiguousarray(X, dtype=float), out)
        return out
    g = V.mean(axis=0)
    wg = W.mean(axis=0)
    U = X - g
    # the triangles' own planes (the mesh's facet labels are not relied on), zero-area ones out;
    # triangles in one plane form a group
    tri = hull.triangles
    cross = _triangle_normals(V, tri)
    area2 = np.linalg.norm(cross, axis=1)
    solid = area2 > 1e-300
    tri, cross = tri[solid], cross[solid] / area2[solid, None]
    off = np.einsum("fd,fd->f", cross, V[tri[:, 0]])
    keys = np.round(np.hstack([cross, off[:, None]]) * 1e9) @ _KEY_WEIGHTS
    _, first, group = np.unique(keys, return_index=True, return_inverse=True)
    group = group.reshape(-1)
    n, d = cross[first], off[first]
    nu = U @ n.T                                   # (R, K)
    with np.errstate(divide="ignore", invalid="ignore"):
        t = np.where(nu > 1e-300, (d - n @ g) / nu, np.inf)
    k_exit = np.argmin(t, axis=1)
    t_exit = t[np.arange(X.shape[0]), k_exit]
    s = np.where(np.isfinite(t_exit) & (t_exit > 0), 1.0 / np.maximum(t_exit, 1.0), 0.0)
    Z = g + U * np.where(np.isfinite(t_exit), t_exit, 0.0)[:, None]
    # candidate triangles of each point: those of its exit plane (a padded table, one pass)
    order = np.argsort(group, kind="stable")
    counts = np.bincount(group, minlength=n.shape[0])
    starts = np.concatenate([[0], np.cumsum(counts)[:-1]])
    table = np.full((n.shape[0], int(counts.max())), -1, dtype=np.intp)
    table[group[order], np.arange(order.size) - starts[group[order]]] = order
    cand = table[k_exit]                                        # (R, m)
    w_rest, worst = _combine(V, W, tri, cand, Z)
    for j in np.flatnonzero(worst < -1e-7):                     # a plane split by rounding
        w_rest[j], _ = _combine(V, W, tri, np.arange(tri.shape[0])[None], Z[j:j + 1])
    return (1.0 - s)[:, None] * wg + s[:, None] * w_rest


def _combine(V: np.ndarray, W: np.ndarray, tri: np.ndarray, cand: np.ndarray, Z: np.ndarray
             ) -> tuple[np.ndarray, np.ndarray]:
    """Witnesses of points Z (R, 3) from the triangle holding each one among its candidates
    cand (R, m) (indices into tri, -1 = none): the one whose smallest barycentric coordinate is
    largest; and that coordinate.
    """
    valid = cand >= 0
    T = tri[np.where(valid, cand, 0)]                           # (R, m, 3)
    a, b, c = V[T[..., 0]], V[T[..., 1]], V[T[..., 2]]          # (R, m, 3)
    e1, e2, r = b - a, c - a, Z[:, None, :] - a
    d11 = (e1 * e1).sum(axis=2)
    d12 = (e1 * e2).sum(axis=2)
    d22 = (e2 * e2).sum(axis=2)
    r1 = (r * e1).sum(axis=2)
    r2 = (r * e2).sum(axis=2)
    den = d11 * d22 - d12 * d12
    den = np.where(np.abs(den) > 1e-300, den, 1e-300)
    u = (d22 * r1 - d12 * r2) / den
    v = (d11 * r2 - d12 * r1) / den
    beta = np.stack([1.0 - u - v, u, v], axis=2)                 # (R, m, 3)
    lowest = np.where(valid, beta.min(axis=2), -np.inf)
    best = np.argmax(lowest, axis=1)
    rows = np.arange(Z.shape[0])
    bsel = np.clip(beta[rows, best], 0.0, None)
    bsel /= bsel.sum(axis=1, keepdims=True)
    return np.einsum("pj,pjw->pw", bsel, W[T[rows, best]]), lowest[rows, best]
