"""Accuracy metrics m1, m2, m3 of a convex set against simulated positions (paper eq. 20-22).

X is the set of simulated end-effector positions: for each of the n_v vertex torques, the N
positions x_1 .. x_N after each simulation step (the start x_0, shared by every rollout, is left
out so that |X| = N n_v as in eq. 20). For a convex set S (the polytope P_x or the cube C_x):

    m1 = |X ∩ S| / |X|                       (eq. 20)  share of simulated positions inside S
    m2 = Vol(CH(X ∩ S)) / Vol(S)             (eq. 21)  share of S actually reached, R1 = CH(X ∩ S)
    m3 = Vol(S) / Vol(CH(X))                 (eq. 22)  volume ratio to the reached space R2 = CH(X)

A hull of fewer than 4 points, or of coplanar/collinear points, has volume 0. A metric whose
denominator is 0 is undefined: it is reported as ``None`` with a reason, never as NaN or inf.
"""
from __future__ import annotations

from dataclasses import asdict, dataclass
from typing import Protocol

import numpy as np

from reachable_space_ros.core.errors import ReachableSpaceError
from reachable_space_ros.core.hull import convex_hull
from reachable_space_ros.core.polytope import Polytope


class MetricsError(ReachableSpaceError, ValueError):
    """Bad metric input (shapes, non-finite points)."""


@dataclass(frozen=True)
class SetMetrics:
    """m1-m3 of one convex set S for one simulated point set X."""

    m1: float | None
    m2: float | None
    m3: float | None
    n_points: int          # |X|
    n_inside: int          # |X ∩ S|
    volume: float          # Vol(S)                [m^3]
    volume_r1: float       # Vol(CH(X ∩ S))        [m^3]
    volume_r2: float       # Vol(CH(X))            [m^3]
    reason: str = ""       # why a metric is None ("" when all are defined)

    def to_dict(self) -> dict:
        return asdict(self)


def _points(points) -> np.ndarray:
    arr = np.asarray(points, dtype=float)
    if arr.ndim != 2 or arr.shape[1] != 3:
        raise MetricsError(f"points must have shape (K, 3), got {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise MetricsError("points contain non-finite values")
    return arr


def simulated_points(positions) -> np.ndarray:
    """X of eq. 20 from rollouts (B, N + 1, 3): every position after a step, shape (B N, 3)."""
    arr = np.asarray(positions, dtype=float)
    if arr.ndim != 3 or arr.shape[2] != 3 or arr.shape[1] < 2:
        raise MetricsError(f"positions must have shape (B, N + 1, 3) with N >= 1, got {arr.shape}")
    return _points(arr[:, 1:].reshape(-1, 3))


def hull_volume(points) -> float:
    """Vol(CH(points)) [m^3]; 0 for fewer than 4 points or a flat (dimension < 3) set."""
    arr = _points(points)
    if arr.shape[0] < 4:
        return 0.0
    hull = convex_hull(arr)
    return float(hull.volume) if hull.dimension == 3 else 0.0


def inside(convex: Polytope, points, tol: float) -> np.ndarray:
    """The mask X ∩ S of eq. 20 (``Polytope.contains``, block by block) of validated points."""
    return np.asarray(convex.contains(_points(points), tol), dtype=bool)


def set_metrics(points, inside, volume: float, volume_r2: float | None = None) -> SetMetrics:
    """m1 (eq. 20), m2 (eq. 21), m3 (eq. 22) of a set S of volume ``volume``.

    ``points`` is X (K, 3); ``inside`` is the (K,) mask of X ∩ S (``inside``: the H-rep);
    ``volume_r2``: Vol(CH(X)) when already known (it is the same for every set S compared
    against one X), computed here otherwise.
    """
    arr = _points(points)
    mask = np.asarray(inside, dtype=bool).reshape(-1)
    if mask.shape[0] != arr.shape[0]:
        raise MetricsError(f"inside mask has {mask.shape[0]} entries for {arr.shape[0]} points")
    vol = float(volume)
    if not (np.isfinite(vol) and vol >= 0.0):
        raise MetricsError(f"set volume must be finite and >= 0, got {volume!r}")
    n_points, n_inside = int(arr.shape[0]), int(mask.sum())
    vol_r2 = hull_volume(arr) if volume_r2 is None else float(volume_r2)
    if n_inside == n_points:
        vol_r1 = vol_r2  # X ∩ S = X: R1 = R2
    else:
        vol_r1 = hull_volume(arr[mask]) if n_inside else 0.0
    reasons = []
    m1 = n_inside / n_points if n_points else None
    if m1 is None:
        reasons.append("no simulated points")
    m2 = vol_r1 / vol if vol > 0.0 else None
    if m2 is None:
        reasons.append("set volume is 0 (m2 undefined)")
    m3 = vol / vol_r2 if vol_r2 > 0.0 else None
    if m3 is None:
        reasons.append("simulated points span no volume (m3 undefined)")
    return SetMetrics(m1=m1, m2=m2, m3=m3, n_points=n_points, n_inside=n_inside, volume=vol,
                      volume_r1=vol_r1, volume_r2=vol_r2, reason="; ".join(reasons))


# ---------------------------------------------------------------------------- against a truth
#: A point counts as inside a set when it is within this distance of it (coverage, m).
COVERAGE_SLACK = 1e-3


class ConvexSet(Protocol):
    """What the truth metrics need of a convex set: a Polytope or a core.hull.HullGeometry."""

    vertices: np.ndarray    # (V, 3)
    triangles: np.ndarray   # (F, 3) indices into vertices, the boundary mesh
    normals: np.ndarray     # (K, 3) unit outward facet normals
    offsets: np.ndarray     # (K,)   x inside iff normals @ x <= offsets
    volume: float


@dataclass(frozen=True)
class TruthMetrics:
    """A convex set S against a ground truth T (points) and its hull CH(T).

    coverage = |{t in T : dist(t, S) <= slack}| / |T|; volume_ratio = Vol(S) / Vol(CH(T));
    hausdorff_out_mm = max_{t in T} dist(t, S) (how far the truth leaves S, the directed
    Hausdorff distance from CH(T) to S, since dist(., S) is convex its maximum over CH(T) is at a
    point of T); hausdorff_in_mm = max_{v in vert(S)} dist(v, CH(T)) (how far S leaves the truth,
    the directed Hausdorff distance from S to CH(T)). Undefined values are None with a reason.
    """

    coverage: float | None
    volume_ratio: float | None
    hausdorff_out_mm: float | None
    hausdorff_in_mm: float | None
    n_truth: int
    volume: float           # Vol(S)      [m^3]
    truth_volume: float     # Vol(CH(T))  [m^3]
    reason: str = ""

    def to_dict(self) -> dict:
        return asdict(self)


def _segment_distance(p: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """|p - closest point of segment [a, b]|: p (P, 1, 3), a and b (1, F, 3) -> (P, F)."""
    ab = b - a
    denom = np.einsum("...i,...i->...", ab, ab)
    t = np.einsum("...i,...i->...", p - a, ab) / np.where(denom > 0, denom, 1.0)
    t = np.clip(t, 0.0, 1.0)[..., None]
    return np.linalg.norm(p - (a + t * ab), axis=-1)


def distance_to_set(points, convex: ConvexSet, chunk: int = 256) -> np.ndarray:
    """Euclidean distance of each point (K, 3) to a closed convex set given by its H-rep and its
    boundary mesh: 0 inside (H-rep within 1e-12 m), else the distance to the nearest boundary
    triangle (its plane when the projection falls inside it, else its nearest edge), exact."""
    p = _points(points)
    out = np.zeros(p.shape[0])
    normals = np.asarray(convex.normals, float).reshape(-1, 3)
    if normals.shape[0] == 0:
        raise MetricsError("the set has no H-representation (empty)")
    outside = (p @ normals.T - np.asarray(convex.offsets, float)).max(axis=1) > 1e-12
    tri = np.asarray(convex.vertices, float)[np.asarray(convex.triangles, int)]  # (F, 3, 3)
    if not outside.any():
        return out
    if tri.shape[0] == 0:
        raise MetricsError("the set has no boundary triangles")
    a, b, c = (tri[None, :, i] for i in range(3))
    n = np.cross(b - a, c - a)
    area2 = np.linalg.norm(n, axis=-1)
    n = n / np.where(area2 > 0, area2, 1.0)[..., None]
    idx = np.flatnonzero(outside)
    for start in range(0, idx.size, chunk):
        sel = idx[start:start + chunk]
        q = p[sel][:, None, :]
        dist = np.minimum(np.minimum(_segment_distance(q, a, b), _segment_distance(q, b, c)),
                          _segment_distance(q, c, a))
        h = np.einsum("pfi,pfi->pf", q - a, np.broadcast_to(n, (q.shape[0],) + n.shape[1:]))
        proj = q - h[..., None] * n
        # inside the triangle: the three edge cross products point along n
        inside = np.ones(h.shape, dtype=bool)
        for u, v in ((a, b), (b, c), (c, a)):
            inside &= np.einsum("pfi,pfi->pf", np.cross(v - u, proj - u), np.broadcast_to(
                n, h.shape + (3,))) >= 0.0
        inside &= area2 > 0
        dist = np.where(inside, np.minimum(dist, np.abs(h)), dist)
        out[sel] = dist.min(axis=1)
    return out


def truth_metrics(convex: ConvexSet | None, truth_points, truth_hull: ConvexSet,
                  slack: float = COVERAGE_SLACK) -> TruthMetrics:
    """coverage, volume_ratio, hausdorff_out_mm, hausdorff_in_mm of ``convex`` (S) against the
    truth points T (K, 3) and their hull CH(T) (``truth_hull``, e.g. core.hull.convex_hull(T)).

    S = None (no set: EMPTY or FAILED computation) gives coverage 0 and no distances. A flat S
    (volume 0) keeps its distances (its H-rep and mesh describe it exactly).
    """
    T = _points(truth_points)
    truth_volume = float(truth_hull.volume)
    if T.shape[0] == 0:
        raise MetricsError("no truth points")
    if convex is None or np.asarray(convex.normals).size == 0:
        return TruthMetrics(coverage=0.0, volume_ratio=0.0 if truth_volume > 0 else None,
                            hausdorff_out_mm=None, hausdorff_in_mm=None, n_truth=int(T.shape[0]),
                            volume=0.0, truth_volume=truth_volume,
                            reason="no set (empty or failed): nothing is covered")
    volume = float(convex.volume)
    out = distance_to_set(T, convex)
    verts = np.asarray(convex.vertices, float).reshape(-1, 3)
    inn = distance_to_set(verts, truth_hull) if verts.shape[0] else np.zeros(1)
    reasons = []
    ratio = volume / truth_volume if truth_volume > 0 else None
    if ratio is None:
        reasons.append("the truth spans no volume (volume_ratio undefined)")
    return TruthMetrics(coverage=float(np.mean(out <= slack)), volume_ratio=ratio,
                        hausdorff_out_mm=float(out.max()) * 1e3,
                        hausdorff_in_mm=float(inn.max()) * 1e3, n_truth=int(T.shape[0]),
                        volume=volume, truth_volume=truth_volume, reason="; ".join(reasons))
