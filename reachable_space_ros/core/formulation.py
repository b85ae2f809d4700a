"""The reachable-space polytope of eq. 7 / eq. 10, written in the displacement variable y.

Variable (docs/DESIGN.md): the joint displacement the torque adds over the horizon t_h,

    y = (t_h^2 / 2) M^-1 (tau - tau_d)        <=>     tau = tau_d + (2 / t_h^2) M y.

With it eq. 4 reads q_{k+1} = q + dq t_h + y and dq_{k+1} = dq + (2 / t_h) y, and eq. 6 reads
x_{k+1} = x_free + J y with x_free = x + J dq t_h + J̇q̇ t_h^2/2 (= x* + J M^-1 t_h^2/2 tau_d).
Because M is symmetric positive definite, tau <-> y is an affine bijection, so the set of
x_{k+1} over the feasible y below is exactly P_x of eq. 7 (and of eq. 10 with planes).

Constraints of eq. 7 in y:
- position (line 3): q_min - q - dq t_h <= y <= q_max - q - dq t_h;
- velocity (line 2): (t_h/2)(dq_min - dq) <= y <= (t_h/2)(dq_max - dq);
  both are boxes, intersected into one box [lower, upper];
- torque (line 1): s (tau_min - tau_d) <= M y <= s (tau_max - tau_d), s = t_h^2/2: 2n dense rows;
- planes (eq. 9/10): A_e J y <= b_e - A_e x_free, built per point by `plane_rows`.
Dense rows are scaled to unit norm (the LP backends see well-scaled data whatever t_h).
"""
from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np

from .robot_model import JointLimits
from .state_terms import DynamicsTerms

try:  # the C arithmetic of the constraints (core/_terms.c); numpy below is the reference
    from . import _terms
except ImportError:  # not built: the numpy path
    _terms = None  # type: ignore[assignment]

__all__ = ["YConstraints", "build_constraints", "plane_rows", "plane_rows_many"]


@dataclass(frozen=True)
class YConstraints:
    """{y | lower <= y <= upper, G y <= h}: eq. 7 in y (torque rows only; planes are per point)."""

    lower: np.ndarray      # (n,)
    upper: np.ndarray      # (n,)
    G: np.ndarray          # (2n, n) unit-norm torque rows
    h: np.ndarray          # (2n,)
    horizon: float
    M: np.ndarray
    tau_d: np.ndarray
    tau_mid: np.ndarray           # centre of the torque box [tau_min, tau_max]
    tau_rad: np.ndarray           # its half widths
    box_conflict: str | None      # why lower > upper somewhere (None: the box is non-empty)
    #: y = 0 is feasible (lower <= 0 <= upper, h >= 0), when build_constraints computed it
    zero_feasible: bool | None = None
    #: every h is finite, when build_constraints computed it
    h_finite: bool | None = None

    @property
    def n(self) -> int:
        """Number of variables (joints)."""
        return int(self.lower.size)

    @cached_property
    def _s_Minv(self) -> np.ndarray:
        return (0.5 * self.horizon * self.horizon) * np.linalg.inv(self.M)

    @cached_property
    def y_torque_center(self) -> np.ndarray:
        """Centre s M^-1 (tau_mid - tau_d) of the torque-box image in y (built on first use:
        only unions and plane pruning need it).
        """
        return self._s_Minv @ (self.tau_mid - self.tau_d)

    @cached_property
    def y_torque_gens(self) -> np.ndarray:
        """(n, n) generators (columns) s M^-1 diag(tau_rad) of the torque-box image in y."""
        return self._s_Minv * self.tau_rad[None, :]

    def torques(self, Y: np.ndarray) -> np.ndarray:
        """Tau = tau_d + (2 / t_h^2) M y for each row of Y (K, n)."""
        return self.tau_d + (2.0 / (self.horizon * self.horizon)) * (Y @ self.M)

    def support_bound(self, C: np.ndarray) -> np.ndarray:
        """Upper bounds of the support max c.y of the feasible set, one per row c of C.

        The feasible set lies in the y-box (centre m, half widths r) and in the image of the
        torque box under y = s M^-1 (tau - tau_d) (a zonotope, centre z_c, generators Z), so

            max c.y <= min(c.m + |c|.r,  c.z_c + |c Z|_1),

        exact when only one of the two constraint families is active.

        Parameters
        ----------
        C : ndarray, shape (K, n)
            Directions in y.

        Returns
        -------
        ndarray, shape (K,)
            The bounds (inf along an unbounded box direction the zonotope does not cap).
        """
        return self.support_bounds(C)[0]

    def support_bounds(self, C: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """`support_bound` of C and of -C in one pass: the two bounds share their spread terms
        |c|.r and |c Z|_1, so a plane's both ends (core/planes.py) cost one product.

        Parameters
        ----------
        C : ndarray, shape (K, n)
            Directions in y.

        Returns
        -------
        (ndarray, ndarray), each of shape (K,)
            Upper bounds of max c.y and of max -c.y over the feasible set.
        """
        mid = 0.5 * (self.lower + self.upper)
        rad = 0.5 * (self.upper - self.lower)
        absC = np.abs(C)
        finite = np.isfinite(rad)
        centre = C @ np.where(np.isfinite(mid), mid, 0.0)
        spread = absC @ np.where(finite, rad, 0.0)
        if not finite.all():
            spread = np.where((absC[:, ~finite] > 0).any(axis=1), np.inf, spread)
        zc = C @ self.y_torque_center
        zs = np.abs(C @ self.y_torque_gens).sum(axis=1)
        return np.minimum(centre + spread, zc + zs), np.minimum(spread - centre, zs - zc)


def _box_conflict(lo_p, hi_p, lo_v, hi_v, names) -> str | None:
    bad = np.flatnonzero(np.maximum(lo_p, lo_v) > np.minimum(hi_p, hi_v))
    if not bad.size:
        return None
    i = int(bad[0])
    name = names[i] if names is not None else f"#{i}"
    return (
        f"joint {name} must move by [{lo_p[i]:.4g}, {hi_p[i]:.4g}] rad to respect its position "
        f"limits but its velocity limits allow only [{lo_v[i]:.4g}, {hi_v[i]:.4g}] rad"
    )


def build_constraints(dyn: DynamicsTerms, limits: JointLimits, horizon: float,
                      joint_names=None, native: bool = True) -> YConstraints:
    """The constraints of eq. 7 in the displacement variable y at one state.

    With s = t_h^2 / 2, the feasible set is {y | lower <= y <= upper, G y <= h}:

        lower = max(q_min - q - dq t_h, (t_h/2)(dq_min - dq))        (position, velocity)
        upper = min(q_max - q - dq t_h, (t_h/2)(dq_max - dq))
        s (tau_min - tau_d) <= M y <= s (tau_max - tau_d)              (torque: the 2n rows)

    the torque rows scaled to unit norm (row i and its bound divided by |M_i|).

    Parameters
    ----------
    dyn : DynamicsTerms
        q, dq, the joint-space inertia M and the torque tau_d that keeps ddq = 0 (eq. 1).
    limits : JointLimits
        q_min/q_max [rad], dq_min/dq_max [rad/s], tau_min/tau_max [N m], each (n,).
    horizon : float
        t_h [s] over which the torque is held constant (eq. 4-6).
    joint_names : sequence of str, optional
        Names for the message when the two boxes do not intersect.
    native : bool
        By the C arithmetic of core/_terms.c when it is built (the same formulas, equal to the
        numpy path's to rounding; it also says whether y = 0 is feasible and h finite);
        False: numpy (the reference).

    Returns
    -------
    YConstraints
        ``lower``, ``upper`` (n,), ``G`` (2n, n), ``h`` (2n,), the torque box (``tau_mid``,
        ``tau_rad``) for ``support_bound``, and ``box_conflict``: why lower > upper somewhere
        (the joint limits cannot be met within the horizon: an empty P_x), else None.
    """
    t = float(horizon)
    if native and _terms is not None:
        return _native_constraints(dyn, limits, t, joint_names)
    s = 0.5 * t * t
    q, dq, M = dyn.q, dyn.dq, dyn.M
    dq_t = dq * t
    lo_p = limits.q_min - q - dq_t
    hi_p = limits.q_max - q - dq_t
    lo_v = 0.5 * t * (limits.dq_min - dq)
    hi_v = 0.5 * t * (limits.dq_max - dq)
    lower = np.maximum(lo_p, lo_v)
    upper = np.minimum(hi_p, hi_v)
    conflict = (_box_conflict(lo_p, hi_p, lo_v, hi_v, joint_names) if (lower > upper).any()
                else None)
    norms = np.sqrt(np.einsum("ij,ij->i", M, M))
    Mn = M / norms[:, None]
    G = np.concatenate((Mn, -Mn))  # (np.vstack's bytes, without its Python wrapper)
    h = np.concatenate([s * (limits.tau_max - dyn.tau_d) / norms,
                        -s * (limits.tau_min - dyn.tau_d) / norms])
    tau_mid, tau_rad = limits.torque_box
    return YConstraints(
        lower=lower, upper=upper, G=G, h=h, horizon=t, M=M, tau_d=dyn.tau_d,
        tau_mid=tau_mid, tau_rad=tau_rad, box_conflict=conflict)


def _native_constraints(dyn: DynamicsTerms, limits: JointLimits, t: float,
                        joint_names) -> YConstraints:
    """`build_constraints` by core/_terms.c (one call; the box conflict's message in numpy)."""
    n = dyn.q.size
    out = np.empty(4 * n + 2 * n * n)
    flags = _terms.constraints(dyn.M, dyn.tau_d, dyn.q, dyn.dq, limits.stacked, t, out)
    conflict = None
    if flags & _terms.BOX_CONFLICT:
        dq_t = dyn.dq * t
        conflict = _box_conflict(limits.q_min - dyn.q - dq_t, limits.q_max - dyn.q - dq_t,
                                 0.5 * t * (limits.dq_min - dyn.dq),
                                 0.5 * t * (limits.dq_max - dyn.dq), joint_names)
    tau_mid, tau_rad = limits.torque_box
    return YConstraints(
        lower=out[:n], upper=out[n:2 * n], G=out[2 * n:2 * n + 2 * n * n].reshape(2 * n, n),
        h=out[2 * n + 2 * n * n:], horizon=t, M=dyn.M, tau_d=dyn.tau_d, tau_mid=tau_mid,
        tau_rad=tau_rad, box_conflict=conflict,
        zero_feasible=bool(flags & _terms.ZERO_FEASIBLE),
        h_finite=bool(flags & _terms.H_FINITE))


def plane_rows(A: np.ndarray, b: np.ndarray, J: np.ndarray, x_free: np.ndarray
               ) -> tuple[np.ndarray, np.ndarray]:
    """The planes A_e x <= b_e of eq. 8 as rows in y (eq. 9): with x = x_free + J y,

        (A_e J) y <= b_e - A_e x_free,

    each row and its bound divided by |A_e,i J|.

    Parameters
    ----------
    A : ndarray, shape (k, 3)
        Unit plane normals A_e in the base frame.
    b : ndarray, shape (k,)
        Plane offsets b_e [m].
    J : ndarray, shape (3, n)
        The point's translational Jacobian.
    x_free : ndarray, shape (3,)
        The point reached with tau = tau_d (eq. 6).

    Returns
    -------
    G : ndarray, shape (k', n)
        Unit-norm rows; the rows whose A_e J vanishes (the point cannot move along that normal)
        are dropped: the caller decides beforehand whether such a plane excludes x_free
        (``planes.prune_planes``).
    h : ndarray, shape (k',)
        Their bounds.
    """
    G = A @ J
    h = b - A @ x_free
    norms = np.linalg.norm(G, axis=1)
    keep = norms > 1e-12
    return G[keep] / norms[keep, None], h[keep] / norms[keep]


def plane_rows_many(A: np.ndarray, b: np.ndarray, J: np.ndarray, x_free: np.ndarray
                    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """`plane_rows` of P points at once (J (P, 3, n), x_free (P, 3)): G (P, k, n), h (P, k)
    unit-scaled, and usable (P, k): False for the rows plane_rows drops.
    """
    G = np.einsum("kd,pdn->pkn", A, J)
    h = b - x_free @ A.T
    norms = np.linalg.norm(G, axis=2)
    usable = norms > 1e-12
    scale = np.where(usable, norms, 1.0)
    return G / scale[..., None], h / scale, usable
