"""Torque-driven nonlinear robot simulation (paper eq. 18-19).

One step of the discretised rigid-body dynamics, for a torque ``tau`` held over the step:

    ddq_k   = M(q_k)^-1 (tau - C(q_k, dq_k) dq_k - tau_g(q_k))      (forward dynamics, pin.aba)
    dq_k+1  = dq_k + ddq_k dt                                       (eq. 18)
    q_k+1   = q_k + dq_k dt + ddq_k dt^2 / 2
    x_k     = f_DK(q_k)                                             (eq. 19, forward kinematics)

(The paper prints ``+ tau_g``; Pinocchio's ABA uses the standard sign of M ddq + C dq + g = tau.)

Hardware limits (``limits=``) are an explicit choice:

- ``"clamp"`` (default, what the evaluator reports): the robot's limits are enforced like hardware
  would. The torque is saturated to [tau_min, tau_max]; the new velocity is saturated to
  [dq_min, dq_max] and the position is advanced with the mean of the old and the saturated new
  velocity, ``q_k+1 = q_k + (dq_k + dq_k+1) dt / 2`` (identical to eq. 18 whenever nothing
  saturates); a joint that passes a position limit is stopped there: position clamped to the limit
  and the velocity component pointing out of the range zeroed.
- ``"none"``: eq. 18 verbatim, limits ignored.

Batches of states (one per row) are integrated together: the accelerations of a whole batch come
from one ``pin.abaInParallel`` call (the loop over rows runs in C++), the integration is vectorised
in numpy, and only forward kinematics loops over rows in Python (one ~1.5 us Pinocchio call each).
"""
from __future__ import annotations

import math
from typing import Literal

import numpy as np
import pinocchio as pin

from .errors import ReachableSpaceError
from .frames import frame_index

DEFAULT_DT = 0.005  # [s] the paper's simulation sample time (section 4)
LimitMode = Literal["clamp", "none"]
LIMIT_MODES: tuple[str, ...] = ("clamp", "none")


class SimulationError(ReachableSpaceError, ValueError):
    """Bad simulation input (shape, non-finite value, horizon) or diverging dynamics."""


def steps_for(horizon: float, dt: float) -> int:
    """Number of steps N = t_h / dt of a rollout; t_h must be a whole number of steps."""
    if not (math.isfinite(horizon) and horizon > 0.0):
        raise SimulationError(
            f"horizon must be a positive finite number of seconds, got {horizon!r}"
        )
    steps = int(round(horizon / dt))
    if steps < 1 or abs(steps * dt - horizon) > 1e-9 * max(1.0, horizon):
        raise SimulationError(f"horizon {horizon} s is not a whole number of {dt} s steps")
    return steps


class TorqueSimulator:
    """Integrates the robot's nonlinear dynamics under held joint torques (eq. 18).

    ``robot`` is a ``core.robot_model.RobotModel`` (only ``model``, ``limits`` and ``tip_frame``
    are used). The simulator owns its Pinocchio data, so it never disturbs ``robot.data``.
    """

    def __init__(self, robot, dt: float = DEFAULT_DT, limits: LimitMode = "clamp") -> None:
        if not (isinstance(dt, (int, float)) and math.isfinite(dt) and dt > 0.0):
            raise SimulationError(f"dt must be a positive finite number of seconds, got {dt!r}")
        if limits not in LIMIT_MODES:
            raise SimulationError(f"limits must be one of {LIMIT_MODES}, got {limits!r}")
        self.robot = robot
        self.dt = float(dt)
        self.limit_mode: str = limits
        self._model: pin.Model = robot.model
        self._data = self._model.createData()
        self._pool: pin.ModelPool | None = None  # built on the first batched step
        self.n: int = int(self._model.nv)
        lim = robot.limits
        self._q_lo, self._q_hi = np.asarray(lim.q_min, float), np.asarray(lim.q_max, float)
        self._dq_lo, self._dq_hi = np.asarray(lim.dq_min, float), np.asarray(lim.dq_max, float)
        self._tau_lo, self._tau_hi = np.asarray(lim.tau_min, float), np.asarray(lim.tau_max, float)
        self._frame_ids: dict[str, int] = {}

    # ------------------------------------------------------------------ helpers
    def _state(self, name: str, value, batch: int | None = None) -> np.ndarray:
        """Validated float array of shape (n,) or (B, n)."""
        arr = np.asarray(value, dtype=float)
        if arr.ndim not in (1, 2) or arr.shape[-1] != self.n:
            raise SimulationError(
                f"{name} must have shape ({self.n},) or (B, {self.n}), got {arr.shape}"
            )
        if batch is not None and arr.ndim == 2 and arr.shape[0] != batch:
            raise SimulationError(f"{name} has {arr.shape[0]} rows, expected {batch}")
        if not np.all(np.isfinite(arr)):
            raise SimulationError(f"{name} contains non-finite values")
        return arr

    def frame_id(self, frame: str | None = None) -> int:
        """Pinocchio frame index of ``frame`` (default: the robot's tip frame)."""
        name = self.robot.tip_frame if frame is None else frame
        if name not in self._frame_ids:
            try:
                self._frame_ids[name] = frame_index(self._model, name)
            except ValueError as exc:  # ModelError: unknown name, with close matches
                raise SimulationError(f"unknown frame: {exc}") from None
        return self._frame_ids[name]

    # ------------------------------------------------------------------ dynamics
    def acceleration(self, q, dq, tau) -> np.ndarray:
        """Forward dynamics ddq = M^-1 (tau - C dq - g) by ABA, for one state or a batch (rows)."""
        q = self._state("q", q)
        batch = q.shape[0] if q.ndim == 2 else None
        dq = self._state("dq", dq, batch)
        tau = self._state("tau", tau, batch)
        if q.ndim == 1 and dq.ndim == 1 and tau.ndim == 1:
            return np.array(pin.aba(self._model, self._data, q, dq, tau), dtype=float)
        rows = max(a.shape[0] for a in (q, dq, tau) if a.ndim == 2)
        return self.aba_rows(*(np.broadcast_to(a, (rows, self.n)) for a in (q, dq, tau)))

    def aba_rows(self, q: np.ndarray, dq: np.ndarray, tau: np.ndarray) -> np.ndarray:
        """``acceleration`` of (B, n) float arrays, without validation (the rollout loop's
        path): one ``pin.abaInParallel`` call (one ``pin.aba`` for B = 1).
        """
        if q.shape[0] == 1:
            return np.array(pin.aba(self._model, self._data, q[0], dq[0], tau[0]),
                            dtype=float)[None, :]
        Q, V, T = (np.asfortranarray(a.T) for a in (q, dq, tau))
        if self._pool is None:
            self._pool = pin.ModelPool(self._model, 1)
        return np.asarray(pin.abaInParallel(1, self._pool, Q, V, T), dtype=float).T

    def step(self, q, dq, tau) -> tuple[np.ndarray, np.ndarray]:
        """One step of eq. 18 with the configured limit handling; rows are independent states.

        Shapes: (n,) or (B, n) each (a single tau broadcasts over a batch).
        Returns ``(q_next, dq_next)`` of the broadcast shape.
        """
        q = self._state("q", q)
        dq = self._state("dq", dq)
        tau = self._state("tau", tau)
        if self.limit_mode == "clamp":
            tau = np.clip(tau, self._tau_lo, self._tau_hi)
        q_next, dq_next = self.integrate(q, dq, self.acceleration(q, dq, tau))
        if not (np.all(np.isfinite(q_next)) and np.all(np.isfinite(dq_next))):
            raise SimulationError("the simulated dynamics diverged (non-finite state)")
        return q_next, dq_next

    def integrate(self, q: np.ndarray, dq: np.ndarray, ddq: np.ndarray
                  ) -> tuple[np.ndarray, np.ndarray]:
        """Eq. 18 from the acceleration ddq (already computed for the applied torque), with the
        configured limit handling (module docstring); no validation, no finiteness check.

        The single integration step of the package (``core.rollout`` uses it too).
        """
        clamp = self.limit_mode == "clamp"
        dq_next = dq + ddq * self.dt
        if clamp:
            dq_next = np.clip(dq_next, self._dq_lo, self._dq_hi)
        # Mean of old and new velocity: equals q + dq dt + ddq dt^2/2 (eq. 18) when unsaturated.
        q_next = q + 0.5 * (dq + dq_next) * self.dt
        if clamp:
            above, below = q_next > self._q_hi, q_next < self._q_lo
            q_next = np.where(above, self._q_hi, np.where(below, self._q_lo, q_next))
            dq_next = np.where(above, np.minimum(dq_next, 0.0), dq_next)
            dq_next = np.where(below, np.maximum(dq_next, 0.0), dq_next)
        return q_next, dq_next

    # ------------------------------------------------------------------ kinematics
    def positions(self, q, frame: str | None = None) -> np.ndarray:
        """Forward kinematics x = f_DK(q) (eq. 19) of ``frame``: (n,) -> (3,), (B, n) -> (B, 3)."""
        q = self._state("q", q)
        fid = self.frame_id(frame)
        rows = np.atleast_2d(q)
        out = np.empty((rows.shape[0], 3))
        model, data = self._model, self._data
        for i, qi in enumerate(rows):
            pin.forwardKinematics(model, data, qi)
            out[i] = pin.updateFramePlacement(model, data, fid).translation
        return out[0] if q.ndim == 1 else out

