"""Environment half-spaces A_e x <= b_e (eq. 8): validation, normalisation and pruning.

Planes act on x only, so P_x(planes) = P_x ∩ {A_e x <= b_e} (eq. 10). A plane matters only if it
cuts P_x. Every feasible y lies in the box [lower, upper] and in the torque-box image, so P_x lies
in both zonotopes x_free + J(box) and x_free + J(torque image); their supports bound P_x's:

    max_{x in P_x} a.x  <=  a.x_free + min(h_box(J^T a), h_torque(J^T a)) =: ub(a)
    min_{x in P_x} a.x  >=  a.x_free - min(h_box(-J^T a), h_torque(-J^T a)) =: lb(a)

A plane with ub <= b cannot cut P_x and is dropped (exact: it removes nothing); a plane with
lb > b excludes all of P_x (the polytope is empty). Both tests are one matrix product for any
number of planes.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .errors import ReachableSpaceError

__all__ = ["PlaneError", "Planes", "PrunedPlanes", "prune_planes", "prune_planes_many",
           "pruned_for"]

_MIN_NORMAL = 1e-12


class PlaneError(ReachableSpaceError, ValueError):
    """A plane is malformed (wrong shape, NaN/inf, zero normal)."""


@dataclass(frozen=True)
class Planes:
    """k half-spaces a_i . x <= b_i in the base frame, with unit normals (k may be 0)."""

    A: np.ndarray  # (k, 3)
    b: np.ndarray  # (k,)

    def __post_init__(self) -> None:
        A = np.asarray(self.A, dtype=float)
        b = np.asarray(self.b, dtype=float).reshape(-1)
        if A.size == 0 and b.size == 0:
            A = A.reshape(0, 3)
        if A.ndim != 2 or A.shape[1] != 3 or A.shape[0] != b.size:
            raise PlaneError(f"planes need A (k, 3) and b (k,), got {A.shape} and {b.shape}")
        if not (np.isfinite(A).all() and np.isfinite(b).all()):   # (one pass when all are)
            bad = np.flatnonzero(~(np.isfinite(A).all(axis=1) & np.isfinite(b)))
            raise PlaneError(f"plane {int(bad[0])} has a NaN or infinite coefficient")
        # np.linalg.norm(A, axis=1)'s bits (its sum of three squares in this order), ~4x faster
        norms = np.sqrt((A[:, 0] * A[:, 0] + A[:, 1] * A[:, 1]) + A[:, 2] * A[:, 2])
        bad = np.flatnonzero(norms < _MIN_NORMAL)
        if bad.size:
            raise PlaneError(f"plane {int(bad[0])} has a zero normal")
        A = A / norms[:, None]
        b = b / norms
        A.setflags(write=False)
        b.setflags(write=False)
        object.__setattr__(self, "A", A)
        object.__setattr__(self, "b", b)

    def __len__(self) -> int:
        return int(self.b.size)

    @classmethod
    def unit(cls, A: np.ndarray, b: np.ndarray) -> Planes:
        """Planes from rows the caller made finite with unit normals (A (k, 3), b (k,): the
        obstacles' separating planes, each tick), kept as given: no validation, no copy.
        """
        planes = object.__new__(cls)
        A.setflags(write=False)
        b.setflags(write=False)
        object.__setattr__(planes, "A", A)
        object.__setattr__(planes, "b", b)
        return planes

    @classmethod
    def from_rows(cls, rows) -> Planes:
        """From (k, 4) rows [a, b, c, d] meaning a x + b y + c z <= d."""
        arr = np.asarray(rows, dtype=float)
        if arr.size == 0:
            return cls(np.zeros((0, 3)), np.zeros(0))
        arr = arr.reshape(-1, 4) if arr.ndim == 1 and arr.size == 4 else arr
        if arr.ndim != 2 or arr.shape[1] != 4:
            raise PlaneError(f"plane rows must be (k, 4), got shape {arr.shape}")
        return cls(arr[:, :3], arr[:, 3])

    @classmethod
    def coerce(cls, value) -> Planes | None:
        """None, a Planes, an (A, b) pair or (k, 4) rows -> Planes (None/empty -> None)."""
        if value is None:
            return None
        if isinstance(value, Planes):
            planes = value
        elif isinstance(value, tuple) and len(value) == 2:
            planes = cls(value[0], value[1])
        else:
            planes = cls.from_rows(value)
        return planes if len(planes) else None

    def as_rows(self) -> np.ndarray:
        """(k, 4) rows a, b, c, d of a x + b y + c z <= d."""
        return np.hstack([self.A, self.b[:, None]])


@dataclass(frozen=True)
class PrunedPlanes:
    """The planes that can cut one point's polytope, and whether some plane excludes all of it."""

    A: np.ndarray
    b: np.ndarray
    excluded_by: int | None   # index (in the input) of a plane that excludes every point
    dropped: int              # planes that cannot cut P_x


def prune_planes(planes: Planes | None, J: np.ndarray, x_free: np.ndarray,
                 support_bound, support_bounds=None) -> PrunedPlanes:
    """The planes that can cut P = x_free + J(Y), and whether one excludes all of P.

    For a plane a.x <= b, the values a.x over P lie in [a.x_free - u(-a J), a.x_free + u(a J)]
    with u(c) >= max c.y over Y (``support_bound``). The plane cannot cut P when the upper end
    is <= b (dropped), and excludes every point of P when the lower end is > b.

    Parameters
    ----------
    planes : Planes or None
        Unit-normal planes A x <= b in the base frame (eq. 8).
    J : ndarray, shape (3, n)
        The point's translational Jacobian.
    x_free : ndarray, shape (3,)
        The point reached with tau = tau_d (eq. 6).
    support_bound : callable
        ``support_bound(C (K, n)) -> (K,)`` upper bounds of max c.y over the feasible set Y
        (``YConstraints.support_bound``).
    support_bounds : callable, optional
        ``support_bounds(C) -> (u(C), u(-C))`` in one pass (``YConstraints.support_bounds``:
        half the work of ``support_bound`` on [C; -C]); used instead when given.

    Returns
    -------
    PrunedPlanes
        The kept rows ``A``, ``b``, ``excluded_by`` (index of a plane that excludes all of P,
        else None) and the count of ``dropped`` planes.
    """
    if planes is None or len(planes) == 0:
        return PrunedPlanes(np.zeros((0, 3)), np.zeros(0), None, 0)
    keep, excluded = prune_planes_many(planes, J[None], x_free[None], support_bound,
                                       support_bounds)
    return pruned_for(planes, keep[0], int(excluded[0]))


def prune_planes_many(planes: Planes, J: np.ndarray, x_free: np.ndarray, support_bound,
                      support_bounds=None) -> tuple[np.ndarray, np.ndarray]:
    """`prune_planes` of P points at once (one support_bound call: the whole arm's 128
    points cost one batch instead of 128): J (P, 3, n), x_free (P, 3). Returns keep (P, k)
    bool and excluded (P,) (index of a plane excluding point p's polytope, -1: none).
    """
    A, b = planes.A, planes.b
    k, P, n = b.size, J.shape[0], J.shape[2]
    # (a batched matmul: einsum's loop cost ~10x as much, 0.4 ms for 10,000 planes)
    C = np.matmul(A[None], J).reshape(P * k, n)
    centre = x_free @ A.T                                          # (P, k)
    if support_bounds is not None:
        up, down = support_bounds(C)
    else:
        bounds = support_bound(np.vstack([C, -C]))
        up, down = bounds[:P * k], bounds[P * k:]
    ub = centre + up.reshape(P, k)
    lb = centre - down.reshape(P, k)
    # a tiny margin so a plane through a vertex of the bounding zonotope is not kept for noise
    margin = 1e-12 * (1.0 + np.abs(b))
    out = lb > b + margin
    excluded = np.where(out.any(axis=1), np.argmax(out, axis=1), -1)
    return ub > b + margin, excluded


def pruned_for(planes: Planes, keep: np.ndarray, excluded: int) -> PrunedPlanes:
    """One point's PrunedPlanes from a row of `prune_planes_many`."""
    return PrunedPlanes(planes.A[keep], planes.b[keep], None if excluded < 0 else excluded,
                        int(keep.size - np.count_nonzero(keep)))
