"""The state-dependent terms of §2 at one robot state (q, dq).

One set of Pinocchio passes per state (CRBA, RNEA with ddq = 0, forward kinematics with
ddq = 0, joint Jacobians) serves every frame and every point asked for afterwards:

- M(q) (eq. 1), symmetrised from CRBA's upper triangle;
- tau_d = C(q, dq) dq + tau_g(q) (eq. 1) = RNEA(q, dq, 0);
- for a point p attached to a frame: x, J (3 x n, LOCAL_WORLD_ALIGNED, i.e. base axes, velocity
  of p itself) and the drift J̇ q̇ (eq. 5: the classical acceleration of p when ddq = 0).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from .errors import ReachableSpaceError
from .frames import frame_by_name
from .robot_model import RobotModel

try:  # the C arithmetic of one point's terms (core/_terms.c); numpy below is the reference
    from . import _terms
except ImportError:  # not built: the numpy path
    _terms = None  # type: ignore[assignment]

__all__ = ["DynamicsTerms", "JointState", "PointTerms", "PointSet", "StateEvaluator", "StateError",
           "x_star"]


class StateError(ReachableSpaceError, ValueError):
    """q or dq have the wrong size or are not finite."""


@dataclass(frozen=True)
class JointState:
    """One evaluated state (q, dq): what ``StateEvaluator.evaluate_kinematics`` returns.

    Attributes
    ----------
    q, dq : numpy.ndarray
        (n,) joint positions [rad or m] and velocities [rad/s or m/s].
    """

    q: np.ndarray
    dq: np.ndarray


@dataclass(frozen=True)
class DynamicsTerms(JointState):
    """Joint-space terms of eq. 1 at one state (q, dq).

    Attributes
    ----------
    q, dq : numpy.ndarray
        (n,) joint positions [rad or m] and velocities [rad/s or m/s].
    M : numpy.ndarray
        (n, n) symmetric positive definite mass matrix M(q) of eq. 1.
    tau_d : numpy.ndarray
        (n,) torque holding the state: tau_d = C(q, dq) dq + tau_g(q) (eq. 1) [N m or N].
    """

    M: np.ndarray       # (n, n) symmetric positive definite mass matrix
    tau_d: np.ndarray   # (n,) C(q, dq) dq + tau_g(q)


@dataclass(frozen=True)
class PointTerms:
    """Cartesian terms of one point at one state (eq. 5).

    Attributes
    ----------
    x : numpy.ndarray
        (3,) position x_k in the base frame [m].
    J : numpy.ndarray
        (3, n) Jacobian J_k of the point (base axes): x_dot = J dq.
    dJdq : numpy.ndarray
        (3,) drift J̇_k q̇_k: the point's acceleration when ddq = 0 (eq. 5).
    dq : numpy.ndarray
        (n,) the state's joint velocities q̇_k.
    """

    x: np.ndarray
    J: np.ndarray
    dJdq: np.ndarray
    dq: np.ndarray

    def free_position(self, horizon: float) -> np.ndarray:
        """The position reached in `horizon` with tau = tau_d (eq. 6 without its torque term).

        x_free = x + J q̇ t_h + J̇q̇ t_h²/2 (eq. 6: x_k + Δx_{k,vel}), so that
        x_free = x* + J M^-1 (t_h²/2) tau_d.

        Parameters
        ----------
        horizon : float
            t_h [s].

        Returns
        -------
        numpy.ndarray
            (3,) x_free [m].
        """
        return self.x + self.J @ self.dq * horizon + self.dJdq * (0.5 * horizon * horizon)

    def x_star(self, horizon: float, dyn: DynamicsTerms) -> np.ndarray:
        """The paper's x*_{k+1} of eq. 6 (the module function `x_star`).

        Parameters
        ----------
        horizon : float
            t_h [s].
        dyn : DynamicsTerms
            M and tau_d of the same state.

        Returns
        -------
        numpy.ndarray
            (3,) x* = x_free - J M^-1 (t_h²/2) tau_d [m].
        """
        return x_star(self, horizon, dyn)


@dataclass(frozen=True)
class PointSet:
    """The terms of P points at one state (`PointTerms` stacked).

    Attributes
    ----------
    x : numpy.ndarray
        (P, 3) positions [m].
    J : numpy.ndarray
        (P, 3, n) Jacobians (base axes).
    dJdq : numpy.ndarray
        (P, 3) drifts J̇q̇ (eq. 5).
    dq : numpy.ndarray
        (n,) the state's joint velocities.
    """

    x: np.ndarray
    J: np.ndarray
    dJdq: np.ndarray
    dq: np.ndarray
    #: (horizon, (P, 3) x_free) computed with the terms (`StateEvaluator.points` given a
    #: horizon), or None
    free: tuple[float, np.ndarray] | None = None

    def free_positions(self, horizon: float) -> np.ndarray:
        """x_free = x + J q̇ t_h + J̇q̇ t_h²/2 of every point (`PointTerms.free_position`).

        Parameters
        ----------
        horizon : float
            t_h [s].

        Returns
        -------
        numpy.ndarray
            (P, 3) positions reached with tau = tau_d [m].
        """
        if self.free is not None and self.free[0] == horizon:
            return self.free[1].copy()   # a copy, as the numpy path's: never a view of the set
        return self.x + self.J @ self.dq * horizon + self.dJdq * (0.5 * horizon * horizon)

    def __len__(self) -> int:
        return int(self.x.shape[0])

    def __getitem__(self, i: int) -> PointTerms:
        return PointTerms(self.x[i], self.J[i], self.dJdq[i], self.dq)


def x_star(point: PointTerms, horizon: float, dyn: DynamicsTerms) -> np.ndarray:
    """The paper's x*_{k+1} of eq. 6: where the point goes in t_h when tau = 0.

    x* = x_k + Δx_{k,vel} + Δx_{k,dyn} = x_free - J M^-1 (t_h²/2) tau_d, so that eq. 6 reads
    x_{k+1} = J M^-1 (t_h²/2) tau + x* (the projection P = J M^-1 t_h²/2 of eq. 14).

    Parameters
    ----------
    point : PointTerms
        x, J, J̇q̇ and q̇ of the point.
    horizon : float
        t_h [s].
    dyn : DynamicsTerms
        M and tau_d of the same state.

    Returns
    -------
    numpy.ndarray
        (3,) x*_{k+1} [m].
    """
    return point.free_position(horizon) - point.J @ np.linalg.solve(dyn.M, dyn.tau_d) * (
        0.5 * horizon * horizon)


def _skew(v: np.ndarray) -> np.ndarray:
    """[v]_x, so that [v]_x r = v x r (built from floats: np.cross is slow on tiny arrays)."""
    x, y, z = float(v[0]), float(v[1]), float(v[2])
    return np.array([[0.0, -z, y], [z, 0.0, -x], [-y, x, 0.0]])


def _skew_batch(r: np.ndarray) -> np.ndarray:
    """[r]_x for each row of r (P, 3) -> (P, 3, 3)."""
    s = np.zeros((r.shape[0], 3, 3))
    s[:, 0, 1], s[:, 0, 2] = -r[:, 2], r[:, 1]
    s[:, 1, 0], s[:, 1, 2] = r[:, 2], -r[:, 0]
    s[:, 2, 0], s[:, 2, 1] = -r[:, 1], r[:, 0]
    return s


class StateEvaluator:
    """Evaluates the terms of one state; `point`/`points` reuse the passes of `evaluate`.

    Parameters
    ----------
    robot : RobotModel
        The chain (its Pinocchio model; a private Pinocchio data is made here).
    native : bool
        One point's terms by the C arithmetic of core/_terms.c when it is built (the same
        formulas; equal to the numpy path's to rounding); False: numpy (the reference).
    """

    def __init__(self, robot: RobotModel, native: bool = True) -> None:
        self.robot = robot
        self.native = native and _terms is not None
        self.model = robot.model
        self.data = robot.model.createData()
        self._zero = np.zeros(robot.n)
        self._dyn: DynamicsTerms | None = None
        self._state: JointState | None = None   # the last evaluated state (either pass)
        self._joint_cache: dict[int, tuple] = {}
        self._lower = np.tril_indices(robot.n, -1)
        self._frames: dict[str, tuple[int, pin.SE3]] = {}
        self._origins: dict[str, np.ndarray] = {}   # frame -> its placement's translation
        # the proxies of data.oMi, .v and .a (the passes update them in place; the attribute
        # access costs ~1 us each): what _point_native reads
        self._oMi, self._v, self._a = self.data.oMi, self.data.v, self.data.a

    def evaluate(self, q, dq) -> DynamicsTerms:
        """Run the Pinocchio passes for (q, dq); later `point` calls refer to this state.

        M(q) from CRBA (symmetrised), tau_d = RNEA(q, dq, 0) = C(q, dq) dq + tau_g(q) (eq. 1),
        forward kinematics with ddq = 0 (the drifts of eq. 5) and the joint Jacobians.

        Parameters
        ----------
        q, dq : array_like
            (n,) joint positions and velocities, finite.

        Returns
        -------
        DynamicsTerms
            M and tau_d at (q, dq).

        Raises
        ------
        StateError
            Wrong sizes, or a NaN or inf.
        """
        q, dq = self._checked(q, dq)
        model, data = self.model, self.data
        M = pin.crba(model, data, q).copy()
        M[self._lower] = M.T[self._lower]  # CRBA fills the upper triangle only
        tau_d = pin.rnea(model, data, q, dq, self._zero).copy()
        self._kinematics(q, dq)
        self._dyn = DynamicsTerms(q=q, dq=dq, M=M, tau_d=tau_d)
        self._state = self._dyn
        return self._dyn

    def evaluate_kinematics(self, q, dq) -> JointState:
        """The kinematic passes of `evaluate` alone (forward kinematics with ddq = 0, the joint
        Jacobians): what `point` and `points` need, without M and tau_d (`model: outer`, which
        bounds positions from the limits only). `dynamics` raises until the next `evaluate`.
        Parameters and errors as `evaluate`'s; returns the checked (q, dq) as a JointState.
        """
        q, dq = self._checked(q, dq)
        self._kinematics(q, dq)
        self._dyn = None
        self._state = JointState(q=q, dq=dq)
        return self._state

    def _checked(self, q, dq) -> tuple[np.ndarray, np.ndarray]:
        """(q, dq) as fresh float vectors; StateError on wrong sizes or a NaN or inf."""
        n = self.robot.n
        q = np.array(q, dtype=float).reshape(-1)
        dq = np.array(dq, dtype=float).reshape(-1)
        if q.shape != (n,) or dq.shape != (n,):
            raise StateError(f"q and dq must have {n} entries, got {q.size} and {dq.size}")
        if not (np.isfinite(q).all() and np.isfinite(dq).all()):
            raise StateError("q or dq contains NaN or inf")
        return q, dq

    def _kinematics(self, q: np.ndarray, dq: np.ndarray) -> None:
        """Forward kinematics with ddq = 0 and the joint Jacobians (the passes `points` reads;
        after RNEA, which leaves gravity in the accelerations, they are recomputed
        gravity-free).
        """
        model, data = self.model, self.data
        pin.forwardKinematics(model, data, q, dq, self._zero)
        pin.computeJointJacobians(model, data, q)
        self._joint_cache.clear()

    @property
    def dynamics(self) -> DynamicsTerms:
        """The terms of the last ``evaluate(q, dq)`` (StateError before any, and after an
        ``evaluate_kinematics``).
        """
        if self._dyn is None:
            raise StateError("evaluate(q, dq) first")
        return self._dyn

    @property
    def state(self) -> JointState:
        """The last evaluated state, of either pass (StateError before any)."""
        if self._state is None:
            raise StateError("evaluate(q, dq) first")
        return self._state

    def _joint(self, jid: int) -> tuple:
        """Per-joint quantities in base axes: R, t, Jv, Jw, [omega]x, [alpha]x, classical
        acceleration of the joint origin.
        """
        cached = self._joint_cache.get(jid)
        if cached is not None:
            return cached
        data = self.data
        if jid == 0:
            z3, zj = np.zeros(3), np.zeros((3, self.robot.n))
            out = (np.eye(3), z3, zj, zj, np.zeros((3, 3)), np.zeros((3, 3)), z3)
        else:
            oMi = data.oMi[jid]
            R, t = oMi.rotation.copy(), oMi.translation.copy()
            Jl = np.asarray(pin.getJointJacobian(self.model, data, jid, pin.LOCAL_WORLD_ALIGNED)
                            ).reshape(6, -1)  # a 1-joint chain comes back as a 1-d array
            v, a = data.v[jid], data.a[jid]
            w_loc, v_loc = v.angular, v.linear
            a_origin = R @ (a.linear + _skew(w_loc) @ v_loc)  # classical acceleration
            out = (R, t, Jl[:3].copy(), Jl[3:].copy(), _skew(R @ w_loc), _skew(R @ a.angular),
                   a_origin)
        self._joint_cache[jid] = out
        return out

    def _frame(self, name: str) -> tuple[int, pin.SE3]:
        cached = self._frames.get(name)
        if cached is None:
            frame = frame_by_name(self.model, name)
            cached = self._frames[name] = (int(frame.parentJoint), pin.SE3(frame.placement))
        return cached

    def points(self, frames, offsets=None, horizon: float | None = None) -> PointSet:
        """Terms of P points of the last evaluated state (eq. 5).

        For a point at r (base axes) from its joint's origin t: x = t + r,
        J = Jv - [r]x Jw, J̇q̇ = a_o + alpha x r + omega x (omega x r) (a_o, omega, alpha the
        joint's classical acceleration, angular velocity and acceleration with ddq = 0).

        Parameters
        ----------
        frames : str or sequence of str
            The frame of each point (one name: one point).
        offsets : array_like, optional
            (P, 3) point i's offset in `frames[i]` (frame coordinates) [m]; default: the
            frame origins.
        horizon : float, optional
            t_h [s]: also compute the free positions (`PointSet.free_positions` then returns
            them for this horizon).

        Returns
        -------
        PointSet
            x, J and J̇q̇ of every point.

        Raises
        ------
        StateError
            No state evaluated yet.
        """
        dyn = self.state  # raises if no state
        frames = [frames] if isinstance(frames, str) else list(frames)
        P = len(frames)
        if P == 1 and self.native:  # the common case in C (core/_terms.c)
            jid, placement = self._frame(frames[0])
            if jid != 0:
                return self._point_native(frames[0], jid, placement, offsets, dyn.dq, horizon)
        if P == 1:  # the common case, without the grouping machinery
            jid, placement = self._frame(frames[0])
            R, t, Jv, Jw, Sw, Sa, a0 = self._joint(jid)
            r = R @ (placement.translation if offsets is None else
                     placement.act(np.asarray(offsets, float).reshape(3)))
            wxr = Sw @ r
            return PointSet(x=(t + r)[None], J=(Jv - _skew(r) @ Jw)[None],
                            dJdq=(a0 + Sa @ r + Sw @ wxr)[None], dq=dyn.dq)
        offs = np.zeros((P, 3)) if offsets is None else np.asarray(offsets, float).reshape(P, 3)
        n = self.robot.n
        x = np.empty((P, 3))
        J = np.empty((P, 3, n))
        dJdq = np.empty((P, 3))
        # group points by parent joint so the vector algebra runs once per joint
        jids = np.empty(P, dtype=int)
        local = np.empty((P, 3))
        for i, name in enumerate(frames):
            jid, placement = self._frame(name)
            jids[i] = jid
            local[i] = placement.act(offs[i])
        groups = [(jids[0], slice(None))] if P == 1 or (jids == jids[0]).all() else [
            (jid, np.flatnonzero(jids == jid)) for jid in np.unique(jids)]
        for jid, idx in groups:
            R, t, Jv, Jw, Sw, Sa, a0 = self._joint(int(jid))
            r = local[idx] @ R.T
            x[idx] = t + r
            J[idx] = Jv[None] - _skew_batch(r) @ Jw
            wxr = r @ Sw.T
            dJdq[idx] = a0 + r @ Sa.T + wxr @ Sw.T
        return PointSet(x=x, J=J, dJdq=dJdq, dq=dyn.dq)

    def _origin(self, name: str, placement: pin.SE3) -> np.ndarray:
        """Frame `name`'s origin in its joint's coordinates (placement.translation, kept)."""
        cached = self._origins.get(name)
        if cached is None:
            cached = self._origins[name] = np.array(placement.translation, dtype=float)
        return cached

    def _point_native(self, name: str, jid: int, placement: pin.SE3, offset, dq: np.ndarray,
                      horizon: float | None) -> PointSet:
        """`points` of one point on joint `jid` (> 0) by core/_terms.c: x, J, J̇q̇ and, with a
        horizon, x_free, from the joint's placement, Jacobian, velocity and acceleration.
        """
        n, data = self.robot.n, self.data
        p = placement.act(np.asarray(offset, float).reshape(3)) if offset is not None and \
            np.asarray(offset).any() else self._origin(name, placement)
        out = np.empty(9 + 3 * n)
        Jl = pin.getJointJacobian(self.model, data, jid, pin.LOCAL_WORLD_ALIGNED)
        _terms.point(self._oMi[jid].homogeneous, Jl.reshape(6, n), self._v[jid].vector,
                     self._a[jid].vector, p, dq, 0.0 if horizon is None else horizon, out)
        m = 3 + 3 * n
        free = None if horizon is None else (horizon, out[None, m + 3:])
        return PointSet(x=out[None, :3], J=out[3:m].reshape(1, 3, n), dJdq=out[None, m:m + 3],
                        dq=dq, free=free)

    def point(self, frame: str, offset=None) -> PointTerms:
        """Terms of one point of the last evaluated state (`points` with one point).

        Parameters
        ----------
        frame : str
            The point's frame.
        offset : array_like, optional
            (3,) the point in `frame` (frame coordinates) [m]; default: the frame origin.

        Returns
        -------
        PointTerms
            x, J and J̇q̇ of the point (eq. 5).
        """
        ps = self.points([frame], None if offset is None else [offset])
        return ps[0]
