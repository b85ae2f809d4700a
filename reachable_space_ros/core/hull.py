"""Convex hull of a 3-D point cloud as a mesh plus a minimal H-representation.

`convex_hull(points)` returns both representations of CH(points):
- V-rep: the hull vertices and triangles wound counter-clockwise seen from outside
  ((v1 - v0) x (v2 - v0) points outward);
- H-rep: one unit normal n_k and offset d_k per facet, {x | n_k . x <= d_k}; qhull triangulates
  every facet, so coplanar triangles are merged back into one facet here.

Lower-dimensional inputs never raise: a flat cloud gives dimension 2 (a polygon: its fan
triangulation, the two plane normals +-w and one in-plane normal per edge), a collinear one
dimension 1 (a segment) and a single point dimension 0. In every case the H-rep describes the
lower-dimensional set exactly, so an outer loop (ICHM) can treat all dimensions alike.

`hull_facets(points)` is the cheap part of it (H-rep and vertex indices only, no mesh), for loops
that re-hull often; `FacetSet.geometry()` completes it into a HullGeometry without re-hulling.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import cast

import numpy as np
from scipy.spatial import ConvexHull, QhullError

from .errors import ReachableSpaceError

try:  # scipy's qhull binding without the ConvexHull wrapper (~45 % cheaper per call)
    from scipy.spatial._qhull import _Qhull
except ImportError:  # pragma: no cover - other scipy layouts: the public class is used
    _Qhull = None

__all__ = ["HullError", "HullGeometry", "FacetSet", "convex_hull", "hull_facets", "clean_mesh"]


class HullError(ReachableSpaceError, ValueError):
    """The input cannot be hulled (no points, NaN)."""


@dataclass(frozen=True)
class HullGeometry:
    """Both representations of a convex hull H = CH(points) (see the module docstring).

    V-rep: the vertices and their outward triangles; H-rep: H = {x | normals @ x <= offsets}
    (one row per merged facet; the polytope's H-representation of eq. 14's P_x).

    Attributes
    ----------
    vertices : numpy.ndarray
        (N, 3) hull vertices [m].
    triangles : numpy.ndarray
        (F, 3) indices into `vertices`, wound so that (v1 - v0) x (v2 - v0) points outward.
    normals : numpy.ndarray
        (K, 3) unit outward facet normals n_k.
    offsets : numpy.ndarray
        (K,) facet offsets d_k: n_k . x <= d_k on H, with equality on facet k.
    volume : float
        Volume of H [m^3]; 0 below dimension 3.
    dimension : int
        Affine dimension of H, 0 to 3.
    source_indices : numpy.ndarray
        (N,) index of each vertex in the input points.
    triangle_facets : numpy.ndarray
        (F,) the H-rep facet each triangle lies in.
    """

    vertices: np.ndarray        # (N, 3)
    triangles: np.ndarray       # (F, 3) int indices into vertices, outward winding
    normals: np.ndarray         # (K, 3) unit outward facet normals
    offsets: np.ndarray         # (K,) n_k . x <= offsets_k
    volume: float
    dimension: int              # affine dimension of the hull: 0..3
    source_indices: np.ndarray  # (N,) index of each vertex in the input points
    triangle_facets: np.ndarray  # (F,) the H-rep facet each triangle lies in


class _Triangulation:
    """What the hull code needs from qhull: triangles, their neighbours and planes."""

    __slots__ = ("simplices", "neighbors", "equations", "_vertices")

    def __init__(self, simplices, neighbors, equations) -> None:
        self.simplices = simplices      # (F, 3) point indices
        self.neighbors = neighbors      # (F, 3) triangle opposite each vertex
        self.equations = equations      # (F, 4) unit outward normal, offset: n.x + e <= 0
        self._vertices: np.ndarray | None = None

    @property
    def vertices(self) -> np.ndarray:
        if self._vertices is None:
            self._vertices = np.unique(self.simplices)
        return self._vertices


def _qhull(points: np.ndarray, joggle: bool) -> _Triangulation:
    """Triangulated 3-D hull by qhull (option QJ when `joggle`); raises QhullError."""
    if _Qhull is not None:
        try:
            q = _Qhull(b"i", np.ascontiguousarray(points), b"QJ" if joggle else b"",
                       required_options=b"Qt")
        except (TypeError, AttributeError):  # private API changed: use the public one
            pass
        else:
            try:
                q.triangulate()
                simplices, neighbors, equations, _, _ = q.get_simplex_facet_array()
            finally:
                q.close()
            return _Triangulation(simplices, neighbors, equations)
    hull = ConvexHull(points, qhull_options="QJ" if joggle else None)
    return _Triangulation(hull.simplices, hull.neighbors, hull.equations)


class FacetSet:
    """H-rep of CH(points) plus what is needed to build the mesh later (`geometry()`).

    A plain slotted class (built once per ICHM round: a frozen dataclass costs ~7 us here).

    Parameters
    ----------
    normals : numpy.ndarray
        (K, 3) unit outward normals n_k, one per merged facet.
    offsets : numpy.ndarray
        (K,) offsets d_k: CH(points) = {x | n_k . x <= d_k for every k}.
    dimension : int
        Affine dimension of the hull, 0 to 3.
    points : numpy.ndarray
        (P, 3) the points hulled.
    vertex_indices, qhull, rep, geometry, merge_tolerance
        What `hull_facets` already knows (the hull vertices as indices into `points`, qhull's
        triangulation and each triangle's representative, a finished geometry, the merge
        tolerance), so that `geometry()` need not hull again.
    """

    __slots__ = ("normals", "offsets", "dimension", "points", "_qhull", "_rep", "_geometry",
                 "_merge_tolerance", "_vertex_indices")

    def __init__(self, normals: np.ndarray, offsets: np.ndarray, dimension: int,
                 points: np.ndarray, *, vertex_indices: np.ndarray | None = None,
                 qhull: _Triangulation | None = None, rep: np.ndarray | None = None,
                 geometry: HullGeometry | None = None, merge_tolerance: float = 1e-9) -> None:
        self.normals = normals          # (K, 3) unit, one per merged facet
        self.offsets = offsets          # (K,)
        self.dimension = dimension
        self.points = points
        self._qhull = qhull
        self._rep = rep                 # representative triangle of each qhull triangle
        self._geometry = geometry
        self._merge_tolerance = merge_tolerance
        self._vertex_indices = vertex_indices

    @property
    def vertex_indices(self) -> np.ndarray:
        """The hull vertices as indices into `points`.

        Returns
        -------
        numpy.ndarray
            (N,) int indices.
        """
        if self._vertex_indices is None:
            self._vertex_indices = cast(_Triangulation, self._qhull).vertices
        return self._vertex_indices

    def geometry(self) -> HullGeometry:
        """The full HullGeometry (outward triangles, facet of each triangle), built once.

        Returns
        -------
        HullGeometry
            Both representations of CH(points), without hulling again.
        """
        if self._geometry is None:
            self._geometry = _mesh3(self)
        return self._geometry


def _triangle_normals(p: np.ndarray, s: np.ndarray) -> np.ndarray:
    """(v1 - v0) x (v2 - v0) of each triangle s (F, 3) of points p (np.cross is slow here)."""
    a = p[s[:, 1]] - p[s[:, 0]]
    b = p[s[:, 2]] - p[s[:, 0]]
    out = np.empty_like(a)
    out[:, 0] = a[:, 1] * b[:, 2] - a[:, 2] * b[:, 1]
    out[:, 1] = a[:, 2] * b[:, 0] - a[:, 0] * b[:, 2]
    out[:, 2] = a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0]
    return out


def _coplanar_representatives(points: np.ndarray, simplices: np.ndarray, neighbors: np.ndarray,
                              eq: np.ndarray, tol: float) -> np.ndarray:
    """For each triangle, the smallest index of the triangles forming one planar facet with it.

    Adjacent triangles i, j are coplanar when each one's vertices are within `tol` metres of the
    other's plane (a distance test: with joggled input tiny triangles have noisy normals but
    exact vertices; symmetric, so a sliver's ill-defined plane never stands for its
    neighbours'). Facets are the connected components of that relation over the adjacency
    (qhull's `neighbors`), found by propagating the smallest index.
    """
    F = simplices.shape[0]
    n, e = eq[:, :3], eq[:, 3]
    J = neighbors                                                     # (F, 3)
    idx = np.arange(F)
    # distance of each neighbour's vertices to triangle i's plane: O(F), not O(N F)
    corners = points[simplices[J]]                                    # (F, 3 neighbours, 3, 3)
    dist = np.abs(np.einsum("fnvd,fd->fnv", corners, n) + e[:, None, None]).max(axis=2)
    near = (dist <= tol) & (np.einsum("id,ind->in", n, n[J]) > 0.0)
    back = np.argmax(J[J] == idx[:, None, None], axis=2)             # slot of i in j's list
    near &= near[J, back]
    lab = idx
    while True:
        new = np.minimum(lab, np.where(near, lab[J], F).min(axis=1))
        if (new == lab).all():
            return lab
        lab = new


# random weights that turn a rounded plane equation into one scalar key (collisions between
# different planes have probability ~0; np.unique on rows costs ~10x more)
_KEY_WEIGHTS = np.array([0.7548776662466927, 0.5698402909980532, 0.4301597090019468,
                         0.3247179572447460])


def _facets3(points: np.ndarray, merge_tolerance: float, flat_tolerance: float,
             joggle: bool, force: bool = False) -> FacetSet | None:
    """Full-dimensional H-rep with qhull; None when the cloud may be flat (unless `force`).

    Flatness test: if the cloud's width along some facet normal is <= flat_tolerance it may be
    flat, and the caller decides from the principal extents. `joggle` runs qhull with QJ: ~2x
    faster on the coplanar-rich clouds of ICHM (no facet merging inside qhull); planes move by
    ~1e-11 m.
    """
    hull = _qhull(points, joggle)
    eq = hull.equations  # unit outward normals: n.x + eq[:, 3] <= 0
    # width of the cloud along each facet normal (>= its minimal width): thin -> maybe flat;
    # a linear function's minimum over the cloud is at a hull vertex, so only those are used
    # (a (points x facets) product costs ~0.1-1 s on the ~30,000 trajectory points of a
    # nonlinear polytope, mostly allocating it)
    if not force:
        verts = points[np.unique(hull.simplices)]
        if (-(verts @ eq[:, :3].T + eq[:, 3]).min(axis=0)).min() <= flat_tolerance:
            return None
    if joggle:
        # quick merge for ICHM rounds: planes equal to ~1e-7 (joggled coplanar triangles agree
        # to ~1e-11 m); the exact distance-based merge runs once, for the final mesh
        keys = np.round(eq * 1e7) @ _KEY_WEIGHTS
        _, first = np.unique(keys, return_index=True)
        rep = None
    else:
        rep = _coplanar_representatives(points, hull.simplices, hull.neighbors, eq,
                                        merge_tolerance)
        first = np.flatnonzero(rep == np.arange(rep.size))
    return FacetSet(eq[first, :3], -eq[first, 3], 3, points, qhull=hull, rep=rep,
                    merge_tolerance=merge_tolerance)


def _mesh3(fs: FacetSet) -> HullGeometry:
    hull, points = cast(_Triangulation, fs._qhull), fs.points  # 3-D sets come from qhull
    simplices = hull.simplices
    eq = hull.equations
    flip = np.einsum("ij,ij->i", _triangle_normals(points, simplices), eq[:, :3]) < 0
    if flip.any():
        simplices = simplices.copy()
        simplices[flip, 1], simplices[flip, 2] = simplices[flip, 2], simplices[flip, 1].copy()
    rep = fs._rep
    if rep is None:
        rep = _coplanar_representatives(points, hull.simplices, hull.neighbors, eq,
                                        fs._merge_tolerance)
    first = np.flatnonzero(rep == np.arange(rep.size))
    inverse = np.searchsorted(first, rep)
    verts = fs.vertex_indices
    unit = eq[first, :3]
    offsets = (points[verts] @ unit.T).max(axis=0)  # every vertex satisfies the H-rep exactly
    remap = np.empty(points.shape[0], dtype=np.intp)
    remap[verts] = np.arange(verts.size)
    tri = remap[simplices]
    V = points[verts]
    cross = _triangle_normals(V, tri)  # outward, |cross| = 2 area
    # divergence theorem about the vertex centroid (about the origin the ~|x|^3 terms cancel to
    # rounding for a small polytope far from it)
    volume = float(np.einsum("ij,ij->i", V[tri[:, 0]] - V.mean(axis=0), cross).sum() / 6.0)
    return HullGeometry(
        vertices=V, triangles=tri, normals=unit, offsets=offsets, volume=volume, dimension=3,
        source_indices=verts, triangle_facets=inverse)


def _principal_axes(points: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Centroid, principal axes (rows, by decreasing extent) and the extent along each."""
    center = points.mean(axis=0)
    centered = points - center
    _, _, vt = np.linalg.svd(centered, full_matrices=False)
    if vt.shape[0] < 3:  # fewer than 3 points: complete the basis
        q, _ = np.linalg.qr(np.vstack([vt, np.eye(3)]).T)
        vt = q.T[:3]
    proj = centered @ vt.T
    extent = proj.max(axis=0) - proj.min(axis=0)
    order = np.argsort(-extent)
    return center, vt[order], extent[order]


def _hull2(points: np.ndarray, center: np.ndarray, axes: np.ndarray) -> HullGeometry:
    """Flat cloud: polygon in the plane spanned by axes[0], axes[1] with normal axes[2]."""
    u, v, w = axes
    uv = (points - center) @ np.stack([u, v]).T
    hull = ConvexHull(uv)
    ring = hull.vertices  # counter-clockwise in (u, v)
    m = ring.size
    # make (u, v, w) right-handed so CCW in (u, v) is CCW seen from +w
    if np.dot(np.cross(u, v), w) < 0:
        w = -w
    tri = np.stack([np.zeros(m - 2, dtype=np.intp), np.arange(1, m - 1), np.arange(2, m)], axis=1)
    e = uv[np.roll(ring, -1)] - uv[ring]
    n2 = np.stack([e[:, 1], -e[:, 0]], axis=1)
    n2 /= np.linalg.norm(n2, axis=1, keepdims=True)
    edge_normals = n2[:, :1] * u + n2[:, 1:] * v
    normals = np.vstack([w, -w, edge_normals])
    verts = points[ring]
    offsets = (verts @ normals.T).max(axis=0)
    return HullGeometry(
        vertices=verts, triangles=tri, normals=normals, offsets=offsets, volume=0.0,
        dimension=2, source_indices=ring, triangle_facets=np.zeros(m - 2, dtype=np.intp))


def _hull_low(points: np.ndarray, center: np.ndarray, axes: np.ndarray, dim: int) -> HullGeometry:
    """Segment (dim 1) or point (dim 0): vertices plus a box-like exact H-rep."""
    if dim == 1:
        s = (points - center) @ axes[0]
        idx = np.array([int(np.argmin(s)), int(np.argmax(s))])
    else:
        idx = np.array([0])
    verts = points[idx]
    normals = np.vstack([axes, -axes])
    offsets = (verts @ normals.T).max(axis=0)
    return HullGeometry(
        vertices=verts, triangles=np.zeros((0, 3), dtype=np.intp), normals=normals,
        offsets=offsets, volume=0.0, dimension=dim, source_indices=idx,
        triangle_facets=np.zeros(0, dtype=np.intp))


def _as_facets(g: HullGeometry, points: np.ndarray) -> FacetSet:
    return FacetSet(g.normals, g.offsets, g.dimension, points, vertex_indices=g.source_indices,
                    geometry=g)


def hull_facets(points, *, flat_tolerance: float = 1e-9, merge_tolerance: float = 1e-9,
                joggle: bool = False) -> FacetSet:
    """H-rep and vertex indices of CH(points) (module docstring), without the mesh.

    The cheap part of `convex_hull`, for loops that re-hull often (the Python ICHM hulls its
    support points every round); `FacetSet.geometry()` completes it.

    Parameters
    ----------
    points : array_like
        (P, 3) finite points, P >= 1 [m].
    flat_tolerance : float
        A cloud whose extent along some principal axis is <= this [m] is treated as
        lower-dimensional (dimension 2, 1 or 0, its H-rep exact in that subspace).
    merge_tolerance : float
        Adjacent triangles whose planes agree within this [m] form one facet.
    joggle : bool
        qhull option QJ (faster; planes exact to ~1e-11 m).

    Returns
    -------
    FacetSet
        CH(points) = {x | normals @ x <= offsets}, its dimension and vertex indices.

    Raises
    ------
    HullError
        Not an (P, 3) array with P >= 1, or NaN/inf in it.
    """
    pts = np.asarray(points, dtype=float)
    if pts.ndim != 2 or pts.shape[1] != 3 or pts.shape[0] == 0:
        raise HullError(f"need an (N, 3) array with N >= 1, got shape {pts.shape}")
    if not np.isfinite(pts).all():
        raise HullError("points contain NaN or inf")
    qhull_ok = pts.shape[0] >= 4
    if qhull_ok:
        try:
            fs = _facets3(pts, merge_tolerance, flat_tolerance, joggle)
            if fs is not None:
                return fs
        except QhullError:
            qhull_ok = False  # flat at qhull's own precision
    center, axes, extent = _principal_axes(pts)
    dim = int(np.count_nonzero(extent > flat_tolerance))
    if dim == 3 and qhull_ok:  # thin but not flat: the qhull result stands
        return cast(FacetSet, _facets3(pts, merge_tolerance, flat_tolerance, joggle, force=True))
    dim = min(dim, 2)
    if dim == 2:
        try:
            return _as_facets(_hull2(pts, center, axes), pts)
        except QhullError:
            dim = 1
    return _as_facets(_hull_low(pts, center, axes, dim), pts)


def convex_hull(points, *, flat_tolerance: float = 1e-9, merge_tolerance: float = 1e-9,
                joggle: bool = False) -> HullGeometry:
    """CH(points) with outward triangles and merged facets (module docstring).

    Parameters
    ----------
    points : array_like
        (P, 3) finite points, P >= 1 [m].
    flat_tolerance : float
        A cloud whose extent across some direction is <= this [m] is treated as
        lower-dimensional.
    merge_tolerance : float
        Planes equal within this [m] are one facet.
    joggle : bool
        qhull option QJ (faster; planes exact to ~1e-11 m).

    Returns
    -------
    HullGeometry
        The V-rep (vertices, outward triangles) and H-rep (normals @ x <= offsets) of
        CH(points), its volume and affine dimension.

    Raises
    ------
    HullError
        Not an (P, 3) array with P >= 1, or NaN/inf in it.
    """
    return hull_facets(points, flat_tolerance=flat_tolerance, merge_tolerance=merge_tolerance,
                       joggle=joggle).geometry()


def clean_mesh(g: HullGeometry, *, flat_tolerance: float = 1e-9,
               merge_tolerance: float = 1e-9) -> HullGeometry:
    """The one mesh clean-up of every path: `g`'s vertices re-hulled by the C ICHM's incremental
    hull, export and safety net (core/_ichm.c `ichm_hull_mesh`), the code that builds the C
    path's own meshes.

    Result: vertices within ~1e-9 of the hull's scale merged (one kept), every triangle with an
    area, each directed edge used once and its reverse once (closed, one consistent outward
    winding, Euler characteristic 2), coplanar triangles merged into facets that each have
    their triangles, offsets = max over the vertices, volume about the centroid.
    `source_indices` still index the points `g` was built from. Returns `g` unchanged when it
    is not 3-D, when the C extension is not built, or when the C hull declines (flat at its
    precision, numerical trouble): qhull's mesh is then the best there is.

    Parameters
    ----------
    g : HullGeometry
        A hull (qhull's, or the Python ICHM's).
    flat_tolerance : float
        Kept for the callers' signature: `g` is 3-D already, so the C hull only meshes it,
        however thin (its flat test is set at ~1e-13 of the hull's scale).
    merge_tolerance : float
        Adjacent triangles whose vertices lie within this of each other's plane [m] form one
        facet.

    Returns
    -------
    HullGeometry
        The cleaned mesh of CH(g.vertices), or `g` itself (above).
    """
    if g.dimension != 3 or g.vertices.shape[0] < 4:
        return g
    try:
        from . import _ichm
        hull_mesh = _ichm.hull_mesh
    except (ImportError, AttributeError):
        return g
    # g is 3-D already: the C hull only has to mesh it, however thin (its flat test would
    # otherwise decline a hull thinner than flat_tolerance, leaving qhull's mesh)
    scale = float(np.abs(g.vertices).max()) + float(np.ptp(g.vertices, axis=0).max())
    r = hull_mesh(np.ascontiguousarray(g.vertices, dtype=float), 1e-13 * scale,
                  float(merge_tolerance))
    # DEGENERATE: thin, but the mesh is complete
    if r.status not in (_ichm.ICHM_CONVERGED, _ichm.ICHM_DEGENERATE) or r.nv < 4 or r.nf < 4:
        return g
    idx = np.frombuffer(r.src).astype(np.intp)
    return HullGeometry(
        vertices=np.frombuffer(r.V).reshape(r.nv, 3).copy(),
        triangles=np.frombuffer(r.T, dtype=np.int32).reshape(r.nf, 3).astype(np.intp),
        normals=np.frombuffer(r.Fn).reshape(r.nk, 3).copy(), offsets=np.frombuffer(r.Fo).copy(),
        volume=float(r.volume), dimension=3, source_indices=g.source_indices[idx],
        triangle_facets=np.frombuffer(r.TF, dtype=np.int32).astype(np.intp))
