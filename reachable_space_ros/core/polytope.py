"""The result type: one reachable-space polytope with both representations and its provenance."""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from enum import IntEnum

import numpy as np

__all__ = ["Status", "Polytope", "KINDS"]

KINDS = ("frame", "segment", "box", "arm", "cube")


class Status(IntEnum):
    """Same codes as reachable_space_msgs/ReachablePolytope."""

    OK = 0          # a full-dimensional polytope, certified within the tolerance
    DEGENERATE = 1  # valid but lower-dimensional (flat, a segment or a point): volume 0
    EMPTY = 2       # no feasible torque: status_message says which constraints conflict
    FAILED = 3      # bad input or solver failure: status_message says why


def _empty3() -> np.ndarray:
    return np.zeros((0, 3))


#: Points per block of ``Polytope.contains``: one block's (points x facets) products stay in
#: cache. In one product, ``evaluate --truth`` at 1.0 s tested 137,000 simulated points against a
#: nonlinear polytope's ~1,400 facets through a 1.5 GB temporary, ~9x slower than block by block.
CONTAINS_BLOCK = 4096


@dataclass
class Polytope:
    """A reachable-space polytope in `base_frame` coordinates.

    V-rep: `vertices` (N, 3) and `triangles` (F, 3), wound counter-clockwise seen from outside.
    H-rep: {x | normals @ x <= offsets}, unit normals, one row per facet (coplanar triangles
    merged). `torques[i]` is the joint torque that reaches `vertices[i]` under the linear model
    (tau = tau_d + (2/t_h^2) M y, clipped to the torque limits); (0, n) when not computed
    (ReachableSpaceOptions torques False, the node's engine). `max_gap` certifies the
    approximation: it bounds the Hausdorff distance to the exact polytope (core/ichm.py), so the
    exact polytope also lies in {normals @ x <= offsets + max_gap}; max_gap <= tolerance when
    `converged`. The polytope of the linear model is an inner approximation (its vertices are
    reachable); that of `model: outer` contains every reachable position (core/outer.py; no
    torques, max_gap 0); `hausdorff_bound` = max_gap (nan when no ICHM ran).
    """

    vertices: np.ndarray = field(default_factory=_empty3)
    triangles: np.ndarray = field(default_factory=lambda: np.zeros((0, 3), dtype=np.int64))
    normals: np.ndarray = field(default_factory=_empty3)
    offsets: np.ndarray = field(default_factory=lambda: np.zeros(0))
    volume: float = 0.0
    status: Status = Status.FAILED
    status_message: str = ""
    frame: str = ""
    base_frame: str = ""
    kind: str = "frame"
    horizon: float = 0.0
    tolerance: float = 0.0
    lp_count: int = 0
    max_gap: float = 0.0
    iterations: int = 0
    compute_ms: float = 0.0
    torques: np.ndarray = field(default_factory=lambda: np.zeros((0, 0)))
    current_position: np.ndarray = field(default_factory=lambda: np.zeros(3))
    free_position: np.ndarray = field(default_factory=lambda: np.zeros(3))
    converged: bool = False
    backend: str = ""
    hausdorff_bound: float = float("nan")  # certified d_H to the exact polytope (nan: not asked)

    @property
    def ok(self) -> bool:
        """True when there is geometry to use (OK or DEGENERATE)."""
        return self.status in (Status.OK, Status.DEGENERATE)

    def is_finite(self) -> bool:
        """Every number a consumer sees (geometry, positions, volume, certificate, horizon and
        tolerance) is finite; an OK/DEGENERATE result that is not must not be published.
        """
        arrays = (self.vertices, self.normals, self.offsets, self.current_position,
                  self.free_position)
        scalars = (self.volume, self.max_gap, self.horizon, self.tolerance)
        # one isfinite over every number (the engine checks each polytope of a tick)
        values = [np.asarray(a, float).ravel() for a in arrays if a is not None]
        values.append(np.asarray(scalars, float))
        return bool(np.isfinite(np.concatenate(values)).all())

    def contains(self, points, tol: float = 1e-9) -> np.ndarray | bool:
        """Whether each point satisfies the H-rep within `tol` (an array for (K, 3) input)."""
        p = np.asarray(points, dtype=float)
        single = p.ndim == 1
        p = p.reshape(-1, 3)
        if not self.ok or self.normals.shape[0] == 0:
            inside = np.zeros(p.shape[0], dtype=bool)
        else:   # block by block: each point's test is its own, the mask the same
            inside = np.empty(p.shape[0], dtype=bool)
            for start in range(0, p.shape[0], CONTAINS_BLOCK):
                block = p[start:start + CONTAINS_BLOCK]
                inside[start:start + CONTAINS_BLOCK] = (
                    block @ self.normals.T <= self.offsets + tol).all(axis=1)
        return bool(inside[0]) if single else inside

    def distance_outside(self, points) -> np.ndarray:
        """max_k (n_k . x - d_k), clipped at 0: how far each point violates the H-rep."""
        p = np.asarray(points, dtype=float).reshape(-1, 3)
        if self.normals.shape[0] == 0:
            return np.full(p.shape[0], np.inf)
        return np.maximum((p @ self.normals.T - self.offsets).max(axis=1), 0.0)

    def to_dict(self) -> dict:
        """JSON-friendly dict (lists, ints, floats; non-finite floats become None)."""
        def num(v: float):
            v = float(v)
            return v if math.isfinite(v) else None

        return {
            "frame": self.frame,
            "base_frame": self.base_frame,
            "kind": self.kind,
            "horizon": num(self.horizon),
            "tolerance": num(self.tolerance),
            "status": self.status.name,
            "status_code": int(self.status),
            "status_message": self.status_message,
            "vertices": np.asarray(self.vertices, float).tolist(),
            "triangles": np.asarray(self.triangles, int).tolist(),
            "normals": np.asarray(self.normals, float).tolist(),
            "offsets": np.asarray(self.offsets, float).tolist(),
            "volume": num(self.volume),
            "lp_count": int(self.lp_count),
            "iterations": int(self.iterations),
            "max_gap": num(self.max_gap),
            "converged": bool(self.converged),
            "compute_ms": num(self.compute_ms),
            "torques": np.asarray(self.torques, float).tolist(),
            "current_position": np.asarray(self.current_position, float).tolist(),
            "free_position": np.asarray(self.free_position, float).tolist(),
            "backend": self.backend,
            "hausdorff_bound": num(self.hausdorff_bound),
        }
