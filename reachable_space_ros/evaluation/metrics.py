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
from typing import Optional

import numpy as np

from reachable_space_ros.core.errors import ReachableSpaceError
from reachable_space_ros.core.hull import convex_hull


class MetricsError(ReachableSpaceError, ValueError):
    """Bad metric input (shapes, non-finite points)."""


@dataclass(frozen=True)
class SetMetrics:
    """m1-m3 of one convex set S for one simulated point set X."""

    m1: Optional[float]
    m2: Optional[float]
    m3: Optional[float]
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


def set_metrics(points, inside, volume: float, volume_r2: Optional[float] = None) -> SetMetrics:
    """m1 (eq. 20), m2 (eq. 21), m3 (eq. 22) of a set S of volume ``volume``.

    ``points`` is X (K, 3); ``inside`` is the (K,) mask of X ∩ S (``Polytope.contains``, the H-rep);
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
