"""Rollouts of the nonlinear dynamics (eq. 18-19) with forward sensitivities, under a semantics.

The one simulation of the package: ``core.simulation.TorqueSimulator`` (the evaluator, the
simulated robot) and this module share the step of eq. 18 (``TorqueSimulator.integrate``), and
``HeldTorques`` (the evaluator's constant-torque positions) runs on ``simulate`` below.

What a rollout is
-----------------
From the state (q_0, dq_0), a torque *profile* of K piecewise-constant segments
tau = (tau_1, ..., tau_K) (K = 1: a constant torque) drives N = t_h / dt steps of

    ddq_k   = ABA(q_k, dq_k, tau_s(k)) = M(q_k)^-1 (tau_s(k) - C(q_k, dq_k) dq_k - g(q_k))
    dq_k+1  = dq_k + ddq_k dt
    q_k+1   = q_k + (dq_k + dq_k+1) dt / 2          (= q_k + dq_k dt + ddq_k dt^2 / 2, eq. 18)
    x_k     = f_DK(q_k)                              (eq. 19, the frame's position)

where step k (k = 0 .. N-1) uses segment s(k) = floor(k K / N) (``segment_of_step``): every
segment covers N / K steps when K divides N, else floor or ceil of it. Rule for the horizon:
t_h must be a whole number of steps (|N dt - t_h| <= 1e-9 t_h), otherwise ``SimulationError``
(``core.simulation.steps_for``); K must be between 1 and N.

Semantics (docs/EVALUATION.md states them once; these names are the only ones)
----------------------------------------------------------------------------------
- ``"admissible"`` (the paper's constraints (2)): K = 1, tau in [tau_min, tau_max], and q_k, dq_k
  within their limits at every step k = 0..N. The dynamics are eq. 18 verbatim; the constraints
  are *checked*, never enforced (``Trajectory.violation``, ``Trajectory.admissible``).
- ``"clamp"``: K = 1; the hardware saturates: the torque is clipped to its box, the velocity
  to its limits, a joint reaching a position limit stops there (``TorqueSimulator.integrate``).
  Every constant torque is admissible under it.
- ``"any"``: K >= 1 segments, each in the torque box, q_k and dq_k within limits at every step.

Sensitivities
-------------
With ``sensitivities=True`` the rollout also propagates, for the parameter vector
p = vec(tau_1, ..., tau_K) (K n entries, segment-major),

    S^q_k = d q_k / d p,   S^v_k = d dq_k / d p   (n x Kn),   S^x_k = d x_k / d p = J_k S^q_k (3 x
    Kn)

by the forward (variational) equations of the same discrete scheme (exact derivatives of the
computed trajectory, not of the continuous one):

    S^a_k   = A^q_k S^q_k + A^v_k S^v_k + M_k^-1 E_s(k)
    S^v_k+1 = S^v_k + S^a_k dt
    S^q_k+1 = S^q_k + (S^v_k + S^v_k+1) dt / 2

with (A^q, A^v, M^-1) = ``pin.computeABADerivatives`` at (q_k, dq_k, tau_s(k)), E_s the (n x Kn)
selector of segment s, and J_k the frame's translational Jacobian in LOCAL_WORLD_ALIGNED axes.
Under ``"clamp"`` the derivatives of the saturations are used (0 for a clipped torque, velocity
or position component), i.e. those of the piecewise-smooth map actually computed.

Use for the ground-truth optimiser (max d.x(t) over admissible torques)
------------------------------------------------------------------------
The support of the reachable positions in a direction d under ``"admissible"`` is

    max_{tau, k}  d . x_k(tau)   s.t.  tau_min <= tau <= tau_max,  g_k(tau) <= 0  (k = 0..N)

with the limit residuals g_k = (q_k - q_max, q_min - q_k, dq_k - dq_max, dq_min - dq_k)
(``Trajectory.residuals``). One ``simulate(..., sensitivities=True)`` call gives the objective
d . x_k for every k (``x``), its gradient d^T S^x_k (``sens_x``), the constraint values
(``residuals``) and their Jacobians (``residual_jacobians``, i.e. +-S^q_k, +-S^v_k): everything an
SQP / SLSQP step needs (scipy.optimize.minimize(method="SLSQP") with ``jac=True``). For
``"any"`` the same with K segments (p has K n entries, bounds repeated per segment). Many
candidates (restarts, random samples) are simulated at once by passing a batch of profiles:
without sensitivities the accelerations of a batch come from one ``pin.abaInParallel`` call per
step. Trajectories that diverge are frozen at their last finite state and flagged (``diverged``,
never admissible): no NaN ever comes out of a rollout.

Engines
-------
The loop runs in the compiled kernel (core/_rollout.cpp: the same scheme and operation order on
Pinocchio's C++ ``aba`` / ``computeABADerivatives`` / frame Jacobian, batched over the rows,
without the GIL) when it is built and the chain has only 1-dof revolute/prismatic joints, else
in Python (``engine="python"``: the reference; test/test_core_rollout_kernel.py compares both
to ~1e-10 on trajectories and sensitivities). ``Rollout.engine`` says which one runs.

Cost (Panda, dt = 5 ms, t_h = 0.5 s, 100 steps; ``benchmarks/bench_rollout.py`` prints both
engines): in Python ~1-2 ms per trajectory without sensitivities and ~2-5 ms with; the kernel is
~10-40x faster.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal, cast

import numpy as np
import pinocchio as pin

from .simulation import DEFAULT_DT, LimitMode, SimulationError, TorqueSimulator, steps_for

__all__ = [
    "ENGINES",
    "SEMANTICS",
    "Semantics",
    "Trajectory",
    "Rollout",
    "segment_of_step",
    "DIVERGENCE_SPEED",
]

Semantics = Literal["admissible", "clamp", "any"]
_Limits = tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]
#: The three semantics of the reachable positions (docs/EVALUATION.md), in this order.
SEMANTICS: tuple[str, ...] = ("admissible", "clamp", "any")
#: A joint speed above this (rad/s or m/s) counts as a diverged simulation (also in
#: core/_rollout.cpp).
DIVERGENCE_SPEED = 1e4
#: ``Rollout(engine=...)``: "auto" (the compiled kernel when available), "kernel", "python".
ENGINES: tuple[str, ...] = ("auto", "kernel", "python")
#: Joint models the kernel rebuilds (core/_rollout.cpp codes 0..7).
_JOINT_CODES = {"JointModelRX": 0, "JointModelRY": 1, "JointModelRZ": 2,
                "JointModelRevoluteUnaligned": 3, "JointModelPX": 4, "JointModelPY": 5,
                "JointModelPZ": 6, "JointModelPrismaticUnaligned": 7}


def kernel_available() -> bool:
    """Whether the compiled rollout kernel (core/_rollout.cpp) is built."""
    try:
        from . import _rollout  # noqa: F401
    except ImportError:
        return False
    return True


def _se3_row(M) -> np.ndarray:
    return np.concatenate([np.asarray(M.rotation, float).reshape(9),
                           np.asarray(M.translation, float).reshape(3)])


def build_kernel(model, frame_id: int):
    """The compiled kernel of a Pinocchio ``model`` and one frame, or None when it is not built
    or the model has a joint it does not rebuild (anything but 1-dof revolute/prismatic).

    The C++ model is rebuilt from the Python model's data (joint types and axes, placements,
    inertias, armature, gravity, the frame's parent and placement), so no Python/C++ object
    interop is involved.
    """
    try:
        from . import _rollout
    except ImportError:
        return None
    J = model.njoints - 1
    if model.nq != J or model.nv != J:
        return None
    codes = np.empty(J, np.int64)
    axes = np.zeros((J, 3))
    for j in range(1, J + 1):
        jm = model.joints[j]
        code = _JOINT_CODES.get(jm.shortname())
        if code is None:
            return None
        codes[j - 1] = code
        if code in (3, 7):
            axes[j - 1] = np.asarray(jm.extract().axis, float)
    parents = np.array([model.parents[j] for j in range(1, J + 1)], np.int64)
    placements = np.array([_se3_row(model.jointPlacements[j]) for j in range(1, J + 1)])
    inertias = np.array([np.concatenate([[model.inertias[j].mass],
                                         np.asarray(model.inertias[j].lever, float),
                                         np.asarray(model.inertias[j].inertia, float).reshape(9)])
                         for j in range(1, J + 1)])
    gravity = np.concatenate([np.asarray(model.gravity.linear, float),
                              np.asarray(model.gravity.angular, float)])
    fr = model.frames[frame_id]
    return _rollout.build(parents, codes, axes, placements, inertias,
                          np.ascontiguousarray(model.armature, float), gravity,
                          int(fr.parentJoint), _se3_row(fr.placement))


def segment_of_step(steps: int, segments: int) -> np.ndarray:
    """Segment index s(k) = floor(k K / N) of each step k = 0..N-1 (int array of shape (N,)).

    Raises ``SimulationError`` unless 1 <= K <= N.
    """
    if not (isinstance(segments, (int, np.integer)) and 1 <= segments <= steps):
        raise SimulationError(f"the torque profile must have 1..{steps} segments "
                              f"(one per step at most), got {segments!r}")
    return (np.arange(steps) * int(segments)) // int(steps)


@dataclass(frozen=True)
class Trajectory:
    """B simulated trajectories of N steps (``Rollout.simulate``); batch axis first.

    Attributes
    ----------
    t : (N+1,) times k dt.
    tau : (B, K, n) the torque profiles as given (before any clamp saturation).
    q, dq : (B, N+1, n) joint positions and velocities, index 0 the start state.
    x : (B, N+1, 3) the frame's positions x_k = f_DK(q_k) in the base frame (with
        ``positions="last"``: (B, 1, 3), x_N only).
    x_steps : the steps k of the rows of ``x`` along axis 1.
    segment : (N,) segment s(k) of each step.
    semantics : the semantics the rollout was run under.
    diverged : (B,) the trajectory became non-finite or faster than ``DIVERGENCE_SPEED``; it is
        frozen at its last finite state from then on and is never admissible.
    sens_q, sens_dq : (B, N+1, n, K n) or None: d q_k / d p, d dq_k / d p.
    sens_x : (B, N+1, 3, K n) or None: d x_k / d p.
    """

    t: np.ndarray
    tau: np.ndarray
    q: np.ndarray
    dq: np.ndarray
    x: np.ndarray
    segment: np.ndarray
    semantics: str
    diverged: np.ndarray
    limits: tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]
    sens_q: np.ndarray | None = None
    sens_dq: np.ndarray | None = None
    sens_x: np.ndarray | None = None
    x_steps: np.ndarray | None = None

    @property
    def steps(self) -> int:
        """Number of integration steps (samples - 1)."""
        return int(self.t.size - 1)

    def residuals(self, steps: np.ndarray | None = None) -> np.ndarray:
        """Limit residuals g_k <= 0 at every step: (B, N+1, 4n) stacked as
        (q_k - q_max, q_min - q_k, dq_k - dq_max, dq_min - dq_k) (non-finite limits give -inf);
        with ``steps`` (indices k), at those steps only: (B, len(steps), 4n).
        """
        q_lo, q_hi, v_lo, v_hi = self.limits[:4]
        q, dq = (self.q, self.dq) if steps is None else (self.q[:, steps], self.dq[:, steps])
        return np.concatenate([q - q_hi, q_lo - q, dq - v_hi, v_lo - dq], axis=-1)

    def residual_jacobians(self) -> np.ndarray:
        """D g_k / d p: (B, N+1, 4n, K n) (needs ``sensitivities=True``)."""
        if self.sens_q is None or self.sens_dq is None:
            raise SimulationError("residual_jacobians needs a rollout with sensitivities=True")
        return np.concatenate([self.sens_q, -self.sens_q, self.sens_dq, -self.sens_dq], axis=-2)

    def torque_violation(self) -> np.ndarray:
        """(B,) how far (N m) the profile leaves the torque box (0 inside)."""
        lo, hi = self.limits[4], self.limits[5]
        return np.maximum(np.maximum(self.tau - hi, lo - self.tau), 0.0).max(axis=(1, 2))

    def state_violation(self) -> np.ndarray:
        """(B,) the largest limit residual over every step and joint (rad or rad/s; 0 inside).

        Equal to ``max(residuals().max(axis=(1, 2)), 0)`` bit for bit (rounding is monotone, so
        max_k (q_k - c) = max_k q_k - c), without building the (B, N+1, 4n) residuals.
        """
        q_lo, q_hi, v_lo, v_hi = self.limits[:4]
        worst = np.maximum(np.maximum(self.q.max(axis=1) - q_hi, q_lo - self.q.min(axis=1)),
                           np.maximum(self.dq.max(axis=1) - v_hi, v_lo - self.dq.min(axis=1)))
        return np.maximum(worst.max(axis=1), 0.0)

    def violation(self) -> np.ndarray:
        """(B,) max of the torque and state violations (inf for a diverged trajectory)."""
        v = np.maximum(self.torque_violation(), self.state_violation())
        return np.where(self.diverged, np.inf, v)

    def admissible(self, tol: float = 1e-9) -> np.ndarray:
        """(B,) bool: the trajectory meets its semantics' constraints within ``tol``.

        ``"clamp"``: every finite trajectory (the saturation enforces the limits);
        ``"admissible"`` / ``"any"``: torque box and state limits at every step.
        """
        if self.semantics == "clamp":
            return ~self.diverged
        return self.violation() <= tol


class Rollout:
    """Simulates torque profiles of one robot's frame with optional sensitivities.

    Parameters
    ----------
    robot : core.robot_model.RobotModel
    dt : float
        Step (s), ``DEFAULT_DT`` (5 ms) by default.
    frame : str, optional
        The frame whose positions x_k are recorded (default: the robot's tip frame).
    engine : ``"auto"`` (the compiled kernel if built and the chain is supported, else Python),
        ``"kernel"`` (``SimulationError`` if unavailable) or ``"python"`` (the reference loop).

    Not thread-safe (one Pinocchio data per instance).
    """

    def __init__(self, robot, dt: float = DEFAULT_DT, frame: str | None = None,
                 engine: str = "auto") -> None:
        self._clamped = TorqueSimulator(robot, dt, "clamp")
        self._free = TorqueSimulator(robot, dt, "none")
        self.robot = robot
        self.dt = self._free.dt
        self.n = self._free.n
        self.frame = robot.tip_frame if frame is None else frame
        self._fid = self._free.frame_id(self.frame)
        self._model = robot.model
        self._data = self._model.createData()
        lim = robot.limits
        self._limits = cast(_Limits, tuple(np.asarray(a, float) for a in (
            lim.q_min, lim.q_max, lim.dq_min, lim.dq_max, lim.tau_min, lim.tau_max)))
        if engine not in ENGINES:
            raise SimulationError(f"engine must be one of {ENGINES}, got {engine!r}")
        self._kernel = None if engine == "python" else build_kernel(self._model, self._fid)
        if engine == "kernel" and self._kernel is None:
            raise SimulationError("the compiled rollout kernel is not built or does not support "
                                  "this chain's joints (core/_rollout.cpp)")
        #: "kernel" or "python": the loop that runs.
        self.engine = "python" if self._kernel is None else "kernel"
        self._limit_rows = np.ascontiguousarray(np.vstack(self._limits[:4] + self._limits[4:]))

    @classmethod
    def from_simulator(cls, sim: TorqueSimulator, frame: str | None = None) -> Rollout:
        """The rollout of a TorqueSimulator's robot and step."""
        return cls(sim.robot, sim.dt, frame)

    def steps(self, horizon: float) -> int:
        """N = t_h / dt (``SimulationError`` unless a whole number of steps)."""
        return steps_for(horizon, self.dt)

    # ------------------------------------------------------------------ inputs
    def _profiles(self, tau, semantics: str) -> np.ndarray:
        """Torques as a (B, K, n) float array: (n,) -> (1, 1, n), (B, n) -> (B, 1, n)."""
        arr = np.asarray(tau, dtype=float)
        if arr.ndim == 1:
            arr = arr[None, None, :]
        elif arr.ndim == 2:
            arr = arr[:, None, :]
        if arr.ndim != 3 or arr.shape[-1] != self.n or arr.shape[0] < 1:
            raise SimulationError(
                f"tau must have shape (n,), (B, n) or (B, K, n) with n={self.n}, "
                f"got {np.shape(tau)}"
            )
        if not np.isfinite(arr).all():
            raise SimulationError("tau contains non-finite values")
        if semantics != "any" and arr.shape[1] != 1:
            raise SimulationError(f"semantics {semantics!r} takes a constant torque (K = 1), "
                                  f"got K = {arr.shape[1]} segments; use 'any'")
        return arr

    # ------------------------------------------------------------------ simulation
    def simulate(self, q0, dq0, tau, horizon: float, semantics: Semantics = "admissible",
                 sensitivities: bool = False, positions: str = "all",
                 like_sensitivities: bool = False) -> Trajectory:
        """Roll out every torque profile of ``tau`` from (q0, dq0) over ``horizon``.

        Parameters
        ----------
        q0, dq0 : (n,) the start state (finite).
        tau : (n,), (B, n) constant torques, or (B, K, n) profiles of K segments (``"any"``).
        horizon : t_h (s), a whole number of steps ``dt``.
        semantics : ``"admissible"``, ``"clamp"`` or ``"any"`` (module docstring).
        sensitivities : also propagate d(q, dq, x)_k / d p (p = vec(tau), K n entries).
        positions : ``"all"`` (x at every step) or ``"last"`` (only x_N is computed: ``x`` is
            then (B, 1, 3) and ``x_steps`` is [N]; the forward kinematics of the other steps
            is the largest cost of a plain batch). Ignored with sensitivities.
        like_sensitivities : without sensitivities, but q, dq and x (at every step) bit for bit
            those of ``sensitivities=True`` (the kernel's ABA in the world convention, whose
            arithmetic is that of the ABA derivatives; about a third of their cost): for a
            rollout whose gradient may be asked for later, e.g. an optimiser's trial point.

        Returns
        -------
        Trajectory

        Raises
        ------
        SimulationError
            Bad shapes, non-finite input, an unknown semantics, a horizon that is not a whole
            number of steps, K outside 1..N.
        """
        if semantics not in SEMANTICS:
            raise SimulationError(f"semantics must be one of {SEMANTICS}, got {semantics!r}")
        sim = self._clamped if semantics == "clamp" else self._free
        q0 = sim._state("q0", q0)
        dq0 = sim._state("dq0", dq0)
        if q0.ndim != 1 or dq0.ndim != 1:
            raise SimulationError("q0 and dq0 must be single states of shape (n,)")
        profiles = self._profiles(tau, semantics)
        N = steps_for(horizon, self.dt)
        B, K, n = profiles.shape
        seg = segment_of_step(N, K)
        clamp = semantics == "clamp"
        if clamp:
            applied = np.clip(profiles, self._limits[4], self._limits[5])
        else:
            applied = profiles
        Q = np.empty((B, N + 1, n))
        V = np.empty((B, N + 1, n))
        Q[:, 0], V[:, 0] = q0, dq0
        diverged = np.zeros(B, dtype=bool)
        if positions not in ("all", "last"):
            raise SimulationError(f"positions must be 'all' or 'last', got {positions!r}")
        if like_sensitivities and sensitivities:
            raise SimulationError("like_sensitivities is for a rollout without sensitivities")
        if self._kernel is not None:
            X, sq, sv, sx = self._run_kernel(applied, profiles, seg, q0, dq0, Q, V, diverged,
                                             clamp, sensitivities, positions, like_sensitivities)
        elif like_sensitivities:    # the reference loop: its sensitive run, sensitivities dropped
            self._run_sensitive(applied, profiles, seg, Q, V, diverged, sim, clamp)
            X, sq, sv, sx = self._x_cache, None, None, None
        elif sensitivities:
            sq, sv, sx = self._run_sensitive(applied, profiles, seg, Q, V, diverged, sim, clamp)
            X = self._x_cache
        else:
            sq = sv = sx = None
            self._run_plain(applied, seg, Q, V, diverged, sim)
            if positions == "last":
                X = self.positions(Q[:, N:])
            else:
                X = self.positions(Q)
        x_steps = np.arange(N + 1) if X.shape[1] == N + 1 else np.array([N])
        return Trajectory(t=np.arange(N + 1) * self.dt, tau=profiles, q=Q, dq=V, x=X,
                          segment=seg, semantics=semantics, diverged=diverged,
                          limits=self._limits, sens_q=sq, sens_dq=sv, sens_x=sx,
                          x_steps=x_steps)

    def positions(self, Q: np.ndarray) -> np.ndarray:
        """X = f_DK(q) of the frame for every row of Q (..., n) -> (..., 3)."""
        flat = Q.reshape(-1, self.n)
        out = np.empty((flat.shape[0], 3))
        model, data, fid = self._model, self._data, self._fid
        for i, qi in enumerate(flat):
            pin.forwardKinematics(model, data, qi)
            out[i] = pin.updateFramePlacement(model, data, fid).translation
        return out.reshape(Q.shape[:-1] + (3,))

    def _run_kernel(self, applied, profiles, seg, q0, dq0, Q, V, diverged, clamp: bool,
                    sensitivities: bool, positions: str, like_sensitivities: bool = False):
        """The whole batch in core/_rollout.cpp (same scheme as the two Python loops below)."""
        from . import _rollout

        B, K, n = applied.shape
        N = seg.size
        X = np.empty((B, N + 1 if sensitivities or like_sensitivities or positions == "all"
                      else 1, 3))
        div = np.zeros(B, np.uint8)
        sq = sv = sx = None
        if sensitivities:
            P = K * n
            sq = np.empty((B, N + 1, n, P))
            sv = np.empty((B, N + 1, n, P))
            sx = np.empty((B, N + 1, 3, P))
        gain = None
        if clamp and sensitivities:
            lo, hi = self._limits[4], self._limits[5]
            gain = np.ascontiguousarray(((profiles >= lo) & (profiles <= hi)).astype(float))
        _rollout.simulate(self._kernel, np.ascontiguousarray(q0, float),
                          np.ascontiguousarray(dq0, float), np.ascontiguousarray(applied),
                          gain, np.ascontiguousarray(seg, np.int64), float(self.dt), clamp,
                          self._limit_rows, Q, V, X, div, sq, sv, sx, like_sensitivities)
        diverged |= div.astype(bool)
        return X, sq, sv, sx

    def _freeze(self, k: int, q1, v1, Q, V, diverged) -> tuple[np.ndarray, np.ndarray]:
        """Rows whose new state is non-finite or too fast: flagged, held at step k's state."""
        bad = ~(np.isfinite(q1).all(axis=1) & np.isfinite(v1).all(axis=1)
                & (np.abs(v1).max(axis=1) <= DIVERGENCE_SPEED)) | diverged
        if bad.any():
            diverged |= bad
            q1 = np.where(bad[:, None], Q[:, k], q1)
            v1 = np.where(bad[:, None], V[:, k], v1)
        return q1, v1

    def _run_plain(self, applied, seg, Q, V, diverged, sim: TorqueSimulator) -> None:
        K = applied.shape[1]
        const = applied[:, 0] if K == 1 else None
        with np.errstate(all="ignore"):
            for k in range(seg.size):
                tau = const if const is not None else applied[:, seg[k]]
                ddq = sim.aba_rows(Q[:, k], V[:, k], tau)
                q1, v1 = sim.integrate(Q[:, k], V[:, k], ddq)
                Q[:, k + 1], V[:, k + 1] = self._freeze(k, q1, v1, Q, V, diverged)

    def _run_sensitive(self, applied, profiles, seg, Q, V, diverged, sim: TorqueSimulator,
                       clamp: bool):
        B, K, n = applied.shape
        N = seg.size
        P = K * n
        model, data, fid = self._model, self._data, self._fid
        dt = self.dt
        SQ = np.zeros((B, N + 1, n, P))
        SV = np.zeros((B, N + 1, n, P))
        SX = np.zeros((B, N + 1, 3, P))
        X = np.empty((B, N + 1, 3))
        Aq = np.empty((B, n, n))
        Av = np.empty((B, n, n))
        Minv = np.empty((B, n, n))
        ddq = np.empty((B, n))
        Jx = np.empty((B, 3, n))
        # d tau_applied / d tau: 0 where the clamp clips the torque
        tau_gain = (((profiles >= self._limits[4]) & (profiles <= self._limits[5])).astype(float)
                    if clamp else np.ones_like(profiles))
        q_lo, q_hi, v_lo, v_hi = self._limits[:4]
        with np.errstate(all="ignore"):
            for k in range(N + 1):
                s = seg[k] if k < N else -1
                for b in range(B):
                    qb = Q[b, k]
                    Jx[b] = pin.computeFrameJacobian(model, data, qb, fid,
                                                     pin.LOCAL_WORLD_ALIGNED)[:3]
                    X[b, k] = data.oMf[fid].translation
                    if k < N:
                        if diverged[b]:
                            Aq[b] = Av[b] = Minv[b] = 0.0
                            ddq[b] = 0.0
                            continue
                        a_q, a_v, m_inv = pin.computeABADerivatives(
                            model, data, qb, V[b, k], applied[b, s])
                        Aq[b], Av[b], Minv[b] = a_q, a_v, m_inv
                        ddq[b] = data.ddq
                SX[:, k] = Jx @ SQ[:, k]
                if k == N:
                    break
                SA = Aq @ SQ[:, k] + Av @ SV[:, k]
                SA[:, :, s * n:(s + 1) * n] += Minv * tau_gain[:, s, None, :]
                q1, v1 = sim.integrate(Q[:, k], V[:, k], ddq)
                sv1 = SV[:, k] + SA * dt
                if clamp:  # derivatives of the saturations actually applied
                    v_free = V[:, k] + ddq * dt
                    sv1 = sv1 * ((v_free >= v_lo) & (v_free <= v_hi))[:, :, None]
                sq1 = SQ[:, k] + 0.5 * dt * (SV[:, k] + sv1)
                if clamp:  # a joint stopped at a position limit: position held, velocity cut
                    q_free = Q[:, k] + 0.5 * (V[:, k] + np.clip(v_free, v_lo, v_hi)) * dt
                    stopped = ((q_free > q_hi) | (q_free < q_lo))[:, :, None]
                    sq1 = np.where(stopped, 0.0, sq1)
                    sv1 = np.where(stopped & (v1[:, :, None] == 0.0), 0.0, sv1)
                Q[:, k + 1], V[:, k + 1] = self._freeze(k, q1, v1, Q, V, diverged)
                held = diverged[:, None, None]
                SQ[:, k + 1] = np.where(held, SQ[:, k], sq1)
                SV[:, k + 1] = np.where(held, SV[:, k], sv1)
        self._x_cache = X
        return SQ, SV, SX


def simulate(robot, q0, dq0, tau, horizon: float, semantics: Semantics = "admissible",
             dt: float = DEFAULT_DT, frame: str | None = None,
             sensitivities: bool = False) -> Trajectory:
    """One-shot ``Rollout(robot, dt, frame).simulate(...)`` (build a Rollout to reuse it)."""
    if not (isinstance(dt, (int, float)) and math.isfinite(dt) and dt > 0):
        raise SimulationError(f"dt must be a positive finite number of seconds, got {dt!r}")
    return Rollout(robot, dt, frame).simulate(q0, dq0, tau, horizon, semantics, sensitivities)


class HeldTorques:
    """Frame positions under held (constant) torques, with a simulator's limit mode (eq. 18-19).

    The evaluator's rollout: ``sim.limit_mode`` chooses the semantics (``"clamp"``: the hardware
    saturations; ``"none"``: eq. 18 verbatim, i.e. ``"admissible"``'s dynamics with the limits
    only checked). One ``Rollout`` per frame is built on first use and kept.

    Parameters
    ----------
    sim : TorqueSimulator
        The simulator whose robot, step ``dt`` and limit mode are used.
    """

    def __init__(self, sim: TorqueSimulator) -> None:
        self.sim = sim
        self._engines: dict[str, Rollout] = {}

    def positions_batch(self, q0, dq0, taus, horizon: float,
                        frame: str | None = None) -> np.ndarray:
        """Simulate every torque row of ``taus`` (B, n), each held constant, from (q0, dq0).

        Returns
        -------
        numpy.ndarray
            The frame positions at every step, shape (B, N + 1, 3) with N = horizon / dt;
            index 0 is the start position (identical for all rows).

        Raises
        ------
        SimulationError
            Bad shapes or values, an unknown frame, a horizon that is not a whole number of
            steps, or dynamics that diverged.
        """
        sim = self.sim
        taus = np.atleast_2d(sim._state("taus", taus))
        key = sim.robot.tip_frame if frame is None else frame
        sim.frame_id(key)
        engine = self._engines.get(key)
        if engine is None:
            engine = self._engines[key] = Rollout.from_simulator(sim, key)
        semantics: Semantics = "clamp" if sim.limit_mode == "clamp" else "admissible"
        traj = engine.simulate(q0, dq0, taus, horizon, semantics)
        if traj.diverged.any():
            raise SimulationError("the simulated dynamics diverged (non-finite state)")
        return traj.x

    def positions(self, q0, dq0, tau, horizon: float, frame: str | None = None) -> np.ndarray:
        """Simulate one held torque (n,) from (q0, dq0); positions (N + 1, 3), start included."""
        tau = self.sim._state("tau", tau)
        if tau.ndim != 1:
            raise SimulationError("positions takes one torque of shape (n,); use positions_batch")
        return self.positions_batch(q0, dq0, tau[None, :], horizon, frame)[0]


def rollout(robot, q0, dq0, tau, horizon: float, dt: float = DEFAULT_DT,
            frame: str | None = None, limits: LimitMode = "clamp") -> np.ndarray:
    """Positions (N + 1, 3) of ``frame`` under the torque ``tau`` held for ``horizon`` (eq.
    18-19); ``limits`` is ``TorqueSimulator``'s limit mode.
    """
    return HeldTorques(TorqueSimulator(robot, dt, limits)).positions(
        q0, dq0, tau, horizon, frame)


def rollout_batch(robot, q0, dq0, taus, horizon: float, dt: float = DEFAULT_DT,
                  frame: str | None = None, limits: LimitMode = "clamp") -> np.ndarray:
    """Positions (B, N + 1, 3) of ``frame`` for each held torque row of ``taus`` (eq. 18-19)."""
    return HeldTorques(TorqueSimulator(robot, dt, limits)).positions_batch(
        q0, dq0, taus, horizon, frame)
