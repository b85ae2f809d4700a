"""Iterative convex hull method (ICHM, Skuric et al. 2022 [10], §2.4) on a support oracle.

For a convex body P ⊂ R^3 known only through its support oracle

    support(D) -> (points, values, witnesses):  points[i] ∈ argmax_{x∈P} D[i].x,
                                                 values[i] = D[i].points[i],

ICHM grows an inner hull H = CH(found points) ⊆ P until every facet (n, d) of H is certified:
h_P(n) - d <= δ, so H ⊆ P ⊆ {x | n.x <= d + δ for every facet}, and then until the Hausdorff
distance d_H(H, P) is certified <= δ (facet gaps alone bound nothing at sharp angles: thin
sets; see `max_gap` below and docs/CORE.md). Each iteration queries the
oracle once, in a batch, along the normals of the facets not yet certified, adds the support
points that lie more than δ beyond their facet, and re-hulls. A facet is certified without a new
query when its normal was queried before (exactly, or nearly: see `_certify_known`). Optionally
the Hausdorff distance is certified too, from the outer polytope of all queries (see
`iterative_convex_hull`).

The oracle is generic: one point's polytope (eq. 10 as an LP in y) or the convex hull of a union
of polytopes (eq. 11/13: the union's support is the max of the supports).

Two implementations of the same loop and certificate:
- `native_iterative_convex_hull`: the default of ReachableSpaceComputer, in C (core/_ichm.c,
  GIL released) on sources "native simplex solver + affine map": the hull grows incrementally
  (beneath-beyond) instead of being re-hulled by qhull every round, and the final mesh is merged
  in C; it hands DEGENERATE (flat / lower-dimensional), LP and hull failures back to the caller;
- `iterative_convex_hull`: Python/qhull on any oracle: the fallback (other LP backends,
  degenerate hulls, `certify_hausdorff`) and the reference in tests.
"""
from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from enum import IntEnum

import numpy as np
from scipy.spatial import ConvexHull, QhullError

from .hull import HullGeometry, clean_mesh, hull_facets

__all__ = ["IchmResult", "iterative_convex_hull", "default_directions", "outer_vertices",
           "SupportOracle", "NativeStatus", "native_iterative_convex_hull", "native_available",
           "initial_directions_for"]

SupportOracle = Callable[[np.ndarray], tuple[np.ndarray, np.ndarray, np.ndarray]]


@dataclass(frozen=True)
class IchmResult:
    """The certified inner hull H ⊆ P of an ICHM run and its bookkeeping.

    Attributes
    ----------
    hull : HullGeometry
        H = CH(support points found), V-rep and H-rep.
    witnesses : numpy.ndarray
        (N, w) the oracle's witness of each hull vertex (e.g. the LP's y and its source).
    lp_count : int
        Support directions queried (LPs solved).
    iterations : int
        Query rounds.
    max_gap : float
        Bounds the Hausdorff distance d_H(H, P) [m] (so also every facet's h_P(n) - d).
    converged : bool
        max_gap <= tolerance.
    stop_reason : str
        "converged", or which budget ran out.
    directions, values : numpy.ndarray
        (Q, 3) every queried unit direction d_j and (Q,) its support value h_P(d_j) (warm
        starts, diagnostics; P ⊆ {x | d_j . x <= h_P(d_j)}).
    hausdorff_bound : float
        d_H(H, P) <= this [m] (nan: not computed).
    """

    hull: HullGeometry
    witnesses: np.ndarray   # (N, w) oracle witness (e.g. the LP's y) of each hull vertex
    lp_count: int           # support directions queried
    iterations: int         # hull/query rounds
    max_gap: float          # bounds d_H(hull, P) (so also every facet's h_P(n) - d)
    converged: bool         # max_gap <= tolerance
    stop_reason: str        # "converged" or which budget ran out
    directions: np.ndarray  # (Q, 3) every queried direction (for warm starts / diagnostics)
    values: np.ndarray      # (Q,) support values along them
    hausdorff_bound: float = float("nan")  # d_H(hull, P) <= this (nan: not computed)


def default_directions() -> np.ndarray:
    """The 6 ± axes and the 8 cube diagonals (unit vectors), the classic ICHM start.

    Returns
    -------
    numpy.ndarray
        (14, 3) +x +y +z -x -y -z, then the diagonals (±1, ±1, ±1)/√3.
    """
    axes = np.vstack([np.eye(3), -np.eye(3)])
    diag = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)], float)
    return np.vstack([axes, diag / np.sqrt(3.0)])


def outer_vertices(dirs: np.ndarray, vals: np.ndarray, center: np.ndarray) -> np.ndarray | None:
    """Vertices of the outer approximation O = ∩_j {x | d_j . x <= h_P(d_j)} ⊇ P.

    Polar duality around an interior point c: the facets of CH(d_j / (h_j - d_j . c)) are the
    vertices of O - c.

    Parameters
    ----------
    dirs : numpy.ndarray
        (Q, 3) queried unit directions d_j.
    vals : numpy.ndarray
        (Q,) their support values h_j = h_P(d_j) [m].
    center : numpy.ndarray
        (3,) a point c strictly inside O.

    Returns
    -------
    numpy.ndarray or None
        (V, 3) the vertices of O [m]; None when c is not strictly inside or O is unbounded.
    """
    slack = vals - dirs @ center
    if slack.min() <= 1e-12:
        return None
    pts = dirs / slack[:, None]
    try:
        dual = ConvexHull(pts, qhull_options="QJ")
    except QhullError:
        return None
    eq = dual.equations
    # the origin on (or outside) the dual hull: O is unbounded (joggle moves planes ~1e-11)
    if (eq[:, 3] >= -1e-9 * np.abs(pts).max()).any():
        return None
    return center - eq[:, :3] / eq[:, 3:]


_AXES = np.vstack([np.eye(3), -np.eye(3)])
_KEY_WEIGHTS = np.array([0.7548776662466927, 0.5698402909980532, 0.4301597090019468])
_DEFAULT_DIRECTIONS = default_directions()


def _unit_rows(D: np.ndarray) -> np.ndarray:
    D = np.asarray(D, dtype=float).reshape(-1, 3)
    norms = np.sqrt(np.einsum("ij,ij->i", D, D))
    ok = np.isfinite(norms) & (norms > 1e-12)
    if ok.all():
        return D / norms[:, None]
    return D[ok] / norms[ok, None]


def _dedupe_directions(D: np.ndarray, tol: float = 1e-9, keep_axes: bool = False) -> np.ndarray:
    """Drop repeated directions and (unless keep_axes) the ± axes (always queried first)."""
    if not keep_axes:
        D = D[np.abs(D).max(axis=1) < 1.0 - tol]
    # one scalar key per rounded row (fixed weights 1/rho, 1/rho^2, 1 - 1/rho^2, rho the plastic
    # number as in the R2 sequence: no small integer relation between them, so distinct rounded
    # unit rows do not share a key in practice;
    # np.unique on rows costs ~100 us here, on scalars a few)
    keys = np.round(D * (1.0 / tol)) @ _KEY_WEIGHTS
    _, idx = np.unique(keys, return_index=True)
    return D if idx.size == D.shape[0] else D[np.sort(idx)]


def initial_directions_for(warm: np.ndarray | None) -> np.ndarray:
    """The first query batch of ICHM.

    Parameters
    ----------
    warm : numpy.ndarray or None
        (K, 3) a previous polytope's facet normals (a temporal warm start), or None.

    Returns
    -------
    numpy.ndarray
        (6 + K', 3) unit directions: the ± axes (always first: they bound P exactly), then
        either the 8 diagonals (`warm` None) or the deduplicated unit rows of `warm`.
    """
    if warm is None:
        return _DEFAULT_DIRECTIONS
    return np.concatenate([_AXES, _dedupe_directions(_unit_rows(warm))])



def _certify_known(normals: np.ndarray, offsets: np.ndarray, dirs: np.ndarray,
                   vals: np.ndarray, ball: tuple[np.ndarray, float]) -> np.ndarray:
    """Upper bounds on h_P(n) - d for each facet (n, d) from the directions already queried.

    For a queried d with value h_P(d) and a ball B(c, R) ⊇ P:
        h_P(n) <= h_P(d) + (n - d).c + |n - d| R
    (h_P(n) = h_P(d) + h_{P-c}(n) - h_{P-c}(d) and h_{P-c}(n) - h_{P-c}(d) <= h_{P-c}(n - d)),
    using the nearest queried direction; |n - d| = sqrt(2 - 2 n.d) for unit vectors. A
    (numerically) identical direction gives the exact gap h_P(d) - d_facet.
    """
    c, R = ball
    S = normals @ dirs.T                       # (F, Q) cosines
    j = np.argmax(S, axis=1)
    best = S[np.arange(S.shape[0]), j]
    gap = vals[j] - offsets
    slack = (normals @ c - dirs[j] @ c) + np.sqrt(np.maximum(2.0 - 2.0 * best, 0.0)) * R
    return np.where(best > 1.0 - 1e-14, gap, gap + slack)


def iterative_convex_hull(
    support: SupportOracle,
    tolerance: float,
    initial_directions: np.ndarray | None = None,
    max_iterations: int = 100,
    max_lps: int = 20000,
    time_limit: float | None = None,
    *,
    bounding_ball: tuple[np.ndarray, float] | None = None,
    flat_tolerance: float | None = None,
    certify_hausdorff: bool = False,
) -> IchmResult:
    """Run ICHM (module docstring) until every facet gap is <= `tolerance` or a budget runs out.

    `initial_directions`: the first batch of queries (default ± axes and diagonals; a previous
    polytope's facet normals give a temporal warm start; the ± axes are always added so the
    first hull spans every direction P extends in and bound it exactly). A ball ⊇ P (the
    bounding box's, or `bounding_ball` (centre, radius) when smaller) lets nearly-repeated
    normals be certified without a query. `flat_tolerance` (default tolerance·1e-3): thinner
    hulls are treated as lower-dimensional.

    Facet gaps alone do not bound the Hausdorff distance: pushing three orthogonal faces out by
    δ moves their corner by √3 δ, and on thin sets sliver facets with nearly opposite normals
    leave the set far beyond H. So once the facets are certified the Hausdorff distance is,
    always (3-D hulls): every queried direction d_j gives P ⊆ {d_j . x <= h_P(d_j)}, so P lies
    in their intersection O, and d_H(H, P) <= d_H(H, O) = max over vertices w of O of
    dist(w, H) (exact point-to-mesh distances). Vertices of O farther than δ are queried
    (direction: from their closest hull point to w) until none is left; that bound is
    `max_gap` (= `hausdorff_bound`). Flat / lower-dimensional hulls: `_low_dimensional_bound`.
    `certify_hausdorff` is kept for the caller's API (the certificate is always on here).
    The final mesh goes through hull.clean_mesh (the C path's hull code).

    Parameters
    ----------
    support : SupportOracle
        support(D) -> (points, values, witnesses) for a batch D (Q, 3) of unit directions:
        points[i] ∈ argmax_{x ∈ P} D[i] . x, values[i] = h_P(D[i]).
    tolerance : float
        δ > 0 [m]: the certified bound on d_H(H, P).
    initial_directions : numpy.ndarray, optional
        (K, 3) the first batch besides the ± axes (default: the 8 diagonals).
    max_iterations, max_lps : int
        Budgets of query rounds and of queried directions.
    time_limit : float, optional
        Budget of wall time [s] (None: none).
    bounding_ball : tuple of (numpy.ndarray, float), optional
        (centre, radius) of a ball ⊇ P, used when smaller than the bounding box's.
    flat_tolerance : float, optional
        Hulls thinner than this [m] are lower-dimensional (default tolerance·1e-3).
    certify_hausdorff : bool
        Kept for the callers' API (the certificate is always on).

    Returns
    -------
    IchmResult
        The inner hull H ⊆ P with max_gap >= d_H(H, P), converged when max_gap <= δ.

    Raises
    ------
    ValueError
        `tolerance` not finite and > 0.
    FloatingPointError
        The oracle returned NaN or inf; anything else the oracle raises (the caller maps it
        to a status).
    """
    if not (tolerance > 0 and np.isfinite(tolerance)):
        raise ValueError(f"tolerance must be > 0, got {tolerance}")
    flat_tol = tolerance * 1e-3 if flat_tolerance is None else flat_tolerance
    start = time.perf_counter()
    D = initial_directions_for(initial_directions)
    pts, vals, wit = support(D)
    if not (np.isfinite(pts).all() and np.isfinite(vals).all()):
        raise FloatingPointError("the support oracle returned NaN or inf")
    ball = _bounding_ball(vals, bounding_ball)
    state = _LoopState(cloud=pts, cloud_w=wit, dirs=D, dvals=vals, lp_count=int(D.shape[0]))
    stop: str | None = None
    hausdorff = float("nan")
    rehull = True
    while True:
        if rehull:
            hull = hull_facets(state.cloud, flat_tolerance=flat_tol, joggle=True)
        Q, O, gaps, bound = _open_queries(hull, state, ball, tolerance)
        if bound is not None:
            hausdorff = bound
        if Q.shape[0] == 0:
            break
        state.rounds += 1
        stop = _budget_stop(state, Q.shape[0], max_iterations, max_lps, time_limit, start)
        if stop is not None:
            break
        rehull = state.add(Q, O, *support(Q), tolerance)
    return _loop_result(hull, gaps, hausdorff, stop or "converged", state, tolerance, flat_tol)


@dataclass
class _LoopState:
    """What the reference loop has learnt so far."""

    cloud: np.ndarray     # support points found (the hull's input)
    cloud_w: np.ndarray   # their witnesses
    dirs: np.ndarray      # every direction queried
    dvals: np.ndarray     # its support value h_P(d)
    lp_count: int
    rounds: int = 0

    def add(self, Q: np.ndarray, O: np.ndarray, pts: np.ndarray, vals: np.ndarray,
            wit: np.ndarray, tolerance: float) -> bool:
        """Record the answers to the queries Q (facet offsets O); True when a point lies more
        than `tolerance` beyond its facet (the hull grows).
        """
        self.lp_count += int(Q.shape[0])
        self.dirs = np.vstack([self.dirs, Q])
        self.dvals = np.concatenate([self.dvals, vals])
        grow = vals - O > tolerance
        if not grow.any():
            return False
        self.cloud = np.vstack([self.cloud, pts[grow]])
        self.cloud_w = np.vstack([self.cloud_w, wit[grow]])
        return True


def _bounding_ball(vals: np.ndarray, bounding_ball: tuple[np.ndarray, float] | None
                   ) -> tuple[np.ndarray, float]:
    """A ball ⊇ P: around P's exact bounding box (the first queries are the ± axes, whose
    support values bound it), or `bounding_ball` when smaller (see _certify_known).
    """
    hi, lo = vals[:3], -vals[3:6]
    ball = (0.5 * (hi + lo), float(np.linalg.norm(0.5 * (hi - lo))))
    if bounding_ball is not None and bounding_ball[1] < ball[1]:
        ball = bounding_ball
    return ball


def _open_queries(hull, state: _LoopState, ball: tuple[np.ndarray, float], tolerance: float
                  ) -> tuple[np.ndarray, np.ndarray, np.ndarray, float | None]:
    """The next queries (directions Q, the hull's offsets O along them), the facet gaps, and the
    Hausdorff bound once every facet is certified (3-D hulls: the outer polytope's vertices
    farther than `tolerance` are queried next; None otherwise).
    """
    normals, offsets = hull.normals, hull.offsets
    gaps = _certify_known(normals, offsets, state.dirs, state.dvals, ball)
    todo = gaps > tolerance
    Q, O = normals[todo], offsets[todo]
    if Q.shape[0] or hull.dimension != 3:
        return Q, O, gaps, None
    Q, O, hausdorff = _outer_queries(hull, state.dirs, state.dvals, tolerance)
    return Q, O, gaps, hausdorff


def _budget_stop(state: _LoopState, queries: int, max_iterations: int, max_lps: int,
                 time_limit: float | None, start: float) -> str | None:
    """Why the loop stops before the round it is about to run (None: it runs)."""
    if state.rounds > max_iterations:
        return "iteration limit"
    if state.lp_count + queries > max_lps:
        return "LP limit"
    if time_limit is not None and time.perf_counter() - start > time_limit:
        return "time limit"
    return None


def _loop_result(hull, gaps: np.ndarray, hausdorff: float, stop: str, state: _LoopState,
                 tolerance: float, flat_tol: float) -> IchmResult:
    """The final mesh (hull.clean_mesh) and its certified accuracy max_gap."""
    geometry = clean_mesh(hull.geometry(), flat_tolerance=flat_tol)
    if hull.dimension == 3:
        if not np.isfinite(hausdorff) or stop != "converged":  # a budget ran out first
            hausdorff = _outer_queries(hull, state.dirs, state.dvals, tolerance)[2]
        max_gap = float(hausdorff)
    else:
        max_gap = _low_dimensional_bound(geometry, gaps)
    if not np.isfinite(max_gap):
        max_gap = float("inf")
    converged = stop == "converged" and max_gap <= tolerance
    return IchmResult(
        hull=geometry, witnesses=state.cloud_w[geometry.source_indices],
        lp_count=state.lp_count, iterations=state.rounds, max_gap=max_gap, converged=converged,
        stop_reason=stop, directions=state.dirs, values=state.dvals, hausdorff_bound=max_gap)


def _low_dimensional_bound(g: HullGeometry, gaps: np.ndarray) -> float:
    """A bound of d_H(H, P) for a flat, segment or point hull H from its facet gaps.

    Flat (hull.py's _hull2: normals ±w then one in-plane normal m_k per polygon edge k, edge k
    from vertex k to k+1): at the vertex between edges k-1 and k, the in-plane part of any u in
    its normal cone is a non-negative combination of m_{k-1}, m_k and gains at most |w_k|,
    w_k.m_{k-1} = g_{k-1}, w_k.m_k = g_k (the 2-D vertex cone, as in _ichm.c), when w_k lies
    in the cone (else max(g_{k-1}, g_k)); the part along ±w at most the larger ±w gap (h_P is
    sublinear). Segment / point: H-rep = ± three orthonormal axes: the norm of the larger gap
    per axis.
    """
    gaps = np.maximum(np.asarray(gaps, dtype=float), 0.0)
    if gaps.size == 0:
        return 0.0
    if not np.isfinite(gaps).all():
        return float("inf")
    if g.dimension == 2:
        m, ge = g.normals[2:], gaps[2:]
        mp, gp = np.roll(m, 1, axis=0), np.roll(ge, 1)
        c = np.einsum("ij,ij->i", m, mp)
        det = 1.0 - c * c
        with np.errstate(divide="ignore", invalid="ignore"):
            a = (gp - c * ge) / det
            b = (ge - c * gp) / det
        inside = (det > 1e-12) & (a >= 0) & (b >= 0)
        corner = np.where(inside, np.sqrt(np.maximum(a * gp + b * ge, 0.0)),
                          np.maximum(ge, gp))
        return float(corner.max(initial=0.0) + gaps[:2].max())
    per_axis = np.maximum(gaps[:3], gaps[3:6])
    return float(np.linalg.norm(per_axis))


def _closest_points_on_mesh(W: np.ndarray, V: np.ndarray, T: np.ndarray
                            ) -> tuple[np.ndarray, np.ndarray]:
    """Exact Euclidean distance from each point of W (K, 3) to the triangle mesh (V, T), and the
    closest mesh points: the minimum over triangle interiors and edges (which include the
    vertices).
    """
    A, B, C = V[T[:, 0]], V[T[:, 1]], V[T[:, 2]]
    e0, e1 = B - A, C - A
    n = np.cross(e0, e1)
    nn = np.einsum("ij,ij->i", n, n)
    ok = nn > 1e-30
    A, e0, e1, n, nn = A[ok], e0[ok], e1[ok], n[ok], nn[ok]
    rel = W[:, None, :] - A[None]                              # (K, T, 3)
    s = np.einsum("ktd,td->kt", rel, n) / nn                  # signed offset along n / |n|^2
    p = rel - s[..., None] * n[None]                           # projection, relative to A
    d00 = np.einsum("ij,ij->i", e0, e0)
    d01 = np.einsum("ij,ij->i", e0, e1)
    d11 = np.einsum("ij,ij->i", e1, e1)
    d20 = np.einsum("ktd,td->kt", p, e0)
    d21 = np.einsum("ktd,td->kt", p, e1)
    den = d00 * d11 - d01 * d01
    bv = (d11 * d20 - d01 * d21) / den
    bw = (d00 * d21 - d01 * d20) / den
    inside = (bv >= 0) & (bw >= 0) & (bv + bw <= 1)
    face_d = np.where(inside, np.abs(s) * np.sqrt(nn), np.inf)
    edges = np.unique(np.sort(np.vstack([T[:, [0, 1]], T[:, [1, 2]], T[:, [2, 0]]]), axis=1),
                      axis=0)
    P0 = V[edges[:, 0]]
    seg = V[edges[:, 1]] - P0
    ss = np.maximum(np.einsum("ij,ij->i", seg, seg), 1e-300)
    t = np.clip(np.einsum("ked,ed->ke", W[:, None, :] - P0[None], seg) / ss, 0.0, 1.0)
    closest_e = P0[None] + t[..., None] * seg[None]           # (K, E, 3)
    edge_d = np.linalg.norm(W[:, None, :] - closest_e, axis=2)
    kf, ke = np.argmin(face_d, axis=1), np.argmin(edge_d, axis=1)
    rows = np.arange(W.shape[0])
    use_face = face_d[rows, kf] < edge_d[rows, ke]
    closest = np.where(use_face[:, None], (A[kf] + p[rows, kf]), closest_e[rows, ke])
    return np.minimum(face_d[rows, kf], edge_d[rows, ke]), closest


def _outer_queries(hull, dirs: np.ndarray, vals: np.ndarray, tolerance: float
                   ) -> tuple[np.ndarray, np.ndarray, float]:
    """Directions towards the outer polytope's vertices farther than `tolerance` from the hull
    (with the hull's support along them), and the Hausdorff bound (inf if unknown).
    """
    g = hull.geometry()
    W = outer_vertices(dirs, vals, g.vertices.mean(axis=0))
    if W is None:
        return np.zeros((0, 3)), np.zeros(0), float("inf")
    dist, closest = _closest_points_on_mesh(W, g.vertices, g.triangles)
    far = dist > tolerance
    U = _unit_rows(W[far] - closest[far])
    if U.shape[0]:
        U = _dedupe_directions(U, keep_axes=True)
    return U, (U @ g.vertices.T).max(axis=1), float(dist.max())


def native_available() -> bool:
    """Whether the native modules of the C ICHM are built: the simplex (core/_simplex.c) and the
    ICHM itself (core/_ichm.c).

    Returns
    -------
    bool
        True when ``core._simplex`` and ``core._ichm`` import.
    """
    try:
        from . import _ichm, _simplex  # noqa: F401
    except ImportError:
        return False
    return True


class NativeStatus(IntEnum):
    """Outcome codes of the C ICHM (core/_ichm.h; the ICHM_* constants of ``core._ichm``,
    checked equal by test/test_core_ichm_native.py).
    """

    CONVERGED = 0
    ROUND_CAP = 1
    LP_CAP = 2
    TIME_CAP = 3
    DEGENERATE = 4      # fewer than 4 affinely independent support points: use the Python path
    LP_FAILURE = 5      # an LP the C walks could not certify: use the Python path (HiGHS backup)
    HULL_FAILURE = 6    # numerical trouble in the incremental hull: use the Python path
    NO_MEMORY = 7
    UNCERTIFIED = 8     # the vertex-cone (Hausdorff) bound stays above the tolerance and
                        # refining found no new point (thin sets): use the Python path


_STOP_REASONS = {NativeStatus.CONVERGED: "converged", NativeStatus.ROUND_CAP: "iteration limit",
                 NativeStatus.LP_CAP: "LP limit", NativeStatus.TIME_CAP: "time limit"}
_NATIVE_STATUS = {int(s): s for s in NativeStatus}  # code -> member, without the enum call


def native_iterative_convex_hull(
    solvers: Sequence, P: np.ndarray, o: np.ndarray, tolerance: float,
    initial_directions: np.ndarray | None = None, max_iterations: int = 100,
    max_lps: int = 20000, time_limit: float | None = None, *,
    bound: tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray] | None = None,
    flat_tolerance: float | None = None, merge_tolerance: float = 1e-9, check_mesh: bool = True,
    cuts: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None,
) -> tuple[NativeStatus, IchmResult | None]:
    """ICHM in C (core/_ichm.c) on the support of CH(∪_i {P[i] y + o[i] | y ∈ Y_i}) (eq. 10-13).

    `solvers`: the C `_simplex.Solver` of each source's set Y_i (may repeat), P (S, 3, n),
    o (S, 3). Same loop and certificate as `iterative_convex_hull` (a facet (n, d) is certified
    when h(n) - d <= δ, measured by an LP along n; the ball of the ± axis supports bounds the
    others), but the hull grows incrementally (beneath-beyond) instead of being re-hulled every
    round. `bound` = (mid, rad, zc, zg): max c.y <= min(c.mid + |c|.rad, c.zc + |c zg|_1) over
    every Y_i (YConstraints.support_bound), which lets the union skip sources that cannot win.
    The final mesh is merged in C by core/hull.py's rule (adjacent triangles within
    `merge_tolerance` of each other's plane are one facet). `check_mesh`: the safety net on the
    final mesh (in C): it must bound a convex body exactly once (no vertex beyond a triangle's
    plane, winding number 1 about the vertex centroid), else HULL_FAILURE; tests switch it off
    to check the raw C mesh themselves.

    Parameters
    ----------
    solvers : sequence of _simplex.Solver
        The feasible set Y_i of each source (eq. 10's constraints on y; may repeat).
    P : numpy.ndarray
        (S, 3, n) the affine maps' matrices (eq. 14's projection J M^-1 t_h²/2 per source).
    o : numpy.ndarray
        (S, 3) their offsets (x* of eq. 6 per source) [m].
    tolerance : float
        δ > 0 [m]: the certified bound on d_H(H, P).
    initial_directions : numpy.ndarray, optional
        (K, 3) the first batch besides the ± axes (default: the 8 diagonals).
    max_iterations, max_lps : int
        Budgets of query rounds and of queried directions.
    time_limit : float, optional
        Budget of wall time [s] (None: none).
    bound : tuple of numpy.ndarray, optional
        (mid, rad, zc, zg), the sources' common support bound (above).
    flat_tolerance : float, optional
        Hulls thinner than this [m] are DEGENERATE (default tolerance·1e-3).
    merge_tolerance : float
        Coplanarity tolerance of the facet merge [m].
    check_mesh : bool
        Run the final mesh's safety net (above).
    cuts : tuple of numpy.ndarray, optional
        (start (S + 1,) int32, A (K, 3), b (K,)): source i's set also has the environment planes
        A[start[i]:start[i+1]] x <= b[...] (with `bound`): before a source is solved along d its
        bound is tightened by weak duality, max d.x over P_i ∩ {a.x <= b} <= max (d - s a).x
        over P_i + s b with s = d.a (one bound of P_i per plane; still an upper bound, so the
        answer and the certificate are unchanged; fewer sources are solved).

    Returns
    -------
    tuple of (NativeStatus, IchmResult or None)
        The C outcome and the result; the result is None for DEGENERATE / LP_FAILURE /
        HULL_FAILURE / UNCERTIFIED (the caller then runs the Python path, which handles
        those cases).

    Raises
    ------
    ValueError
        `tolerance` not finite and > 0, or arrays of the wrong shapes.
    MemoryError
        The C side ran out of memory.
    """
    from . import _ichm

    if not (tolerance > 0 and np.isfinite(tolerance)):
        raise ValueError(f"tolerance must be > 0, got {tolerance}")
    flat_tol = tolerance * 1e-3 if flat_tolerance is None else flat_tolerance
    # the C side normalises and drops zero / non-finite rows; repeated directions only cost an
    # LP without pivots there, so no dedupe (~10 us in numpy)
    D = _DEFAULT_DIRECTIONS if initial_directions is None else np.concatenate(
        [_AXES, np.asarray(initial_directions, dtype=float).reshape(-1, 3)])
    P = np.ascontiguousarray(P, dtype=float)
    n = P.shape[2]
    out = _ichm.ichm(
        list(solvers), P, np.ascontiguousarray(o, dtype=float), D, float(tolerance),
        float(flat_tol), float(merge_tolerance), int(max_iterations), int(max_lps),
        0.0 if time_limit is None else float(time_limit), bound, bool(check_mesh), cuts)
    status = _NATIVE_STATUS.get(out.status)
    if status is None:
        status = NativeStatus(out.status)  # not a code of core/_ichm.h: ValueError
    if status not in _STOP_REASONS:
        return status, None
    nv = out.nv
    geometry = HullGeometry(
        vertices=np.frombuffer(out.V).reshape(nv, 3),
        triangles=np.frombuffer(out.T, dtype=np.int32).reshape(out.nf, 3).astype(np.intp),
        normals=np.frombuffer(out.Fn).reshape(out.nk, 3), offsets=np.frombuffer(out.Fo),
        volume=out.volume, dimension=3, source_indices=np.arange(nv),
        triangle_facets=np.frombuffer(out.TF, dtype=np.int32).astype(np.intp))
    converged = status == NativeStatus.CONVERGED and out.max_gap <= tolerance
    return status, IchmResult(
        hull=geometry, witnesses=np.frombuffer(out.W).reshape(nv, n + 1),
        lp_count=int(out.lp_count), iterations=int(out.rounds), max_gap=float(out.max_gap),
        converged=converged, stop_reason=_STOP_REASONS[status],
        directions=np.frombuffer(out.Q).reshape(out.nq, 3), values=np.frombuffer(out.Qv),
        hausdorff_bound=float(out.max_gap))
