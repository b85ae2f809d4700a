"""Trajectories of the `any` semantics for tests and benchmarks of `model: outer`.

``tracking_positions(robot, q0, dq0, targets, horizon)``: end-effector positions of B
velocity-tracking laws tau = clip(g + C dq + M K (v_cmd - dq)) within the torque box (v_cmd: the
target, slowed down near the position limits so that the joint can stop; with ``switch[b]`` the
target's sign flips at that step: bang-bang), simulated by eq. 18 (core/simulation.py, limits not
enforced) and cut at the first step that leaves the limits: every position returned is one of an
admissible `any` trajectory.
``bang_bang_targets(robot, q0, directions)``: full-speed joint targets pushing the end effector
along each direction (the sign of J^T d), at 97 % of the velocity limits.
"""
from __future__ import annotations

import numpy as np
import pinocchio as pin

from reachable_space_ros.core.simulation import TorqueSimulator

DT = 0.005


def bang_bang_targets(robot, q0: np.ndarray, directions: np.ndarray) -> np.ndarray:
    model, data = robot.model, robot.model.createData()
    pin.computeJointJacobians(model, data, q0)
    pin.framesForwardKinematics(model, data, q0)
    J = pin.getFrameJacobian(model, data, model.getFrameId(robot.tip_frame),
                             pin.LOCAL_WORLD_ALIGNED)[:3]
    lim = robot.limits
    return 0.97 * np.where(directions @ J > 0, lim.dq_max, lim.dq_min)


def tracking_positions(robot, q0, dq0, targets, horizon: float, switch=None,
                       gain: float = 30.0) -> np.ndarray:
    sim = TorqueSimulator(robot, dt=DT, limits="none")
    lim, model = robot.limits, robot.model
    data = model.createData()
    B, n = targets.shape
    steps = int(round(horizon / DT))
    q, dq = np.tile(q0, (B, 1)), np.tile(dq0, (B, 1))
    alive = np.ones(B, dtype=bool)
    pts = [sim.positions(q)]
    for k in range(steps):
        tgt = targets if switch is None else np.where((k >= switch)[:, None], -targets, targets)
        # the speed from which the joint still stops at 20 rad/s^2 before its limit
        room_hi = np.sqrt(np.maximum(lim.q_max - q, 0.0) * 40.0)
        room_lo = -np.sqrt(np.maximum(q - lim.q_min, 0.0) * 40.0)
        v_cmd = np.clip(tgt, room_lo, room_hi)
        tau = np.empty((B, n))
        for b in range(B):
            M = pin.crba(model, data, q[b])
            M = np.triu(M) + np.triu(M, 1).T
            bias = pin.rnea(model, data, q[b], dq[b], np.zeros(n))
            tau[b] = bias + M @ (gain * (v_cmd[b] - dq[b]))
        tau = np.clip(tau, lim.tau_min, lim.tau_max)
        q, dq = sim.integrate(q, dq, sim.aba_rows(q, dq, tau))
        alive &= ((q >= lim.q_min) & (q <= lim.q_max) & (dq >= lim.dq_min)
                  & (dq <= lim.dq_max)).all(axis=1)
        if not alive.any():
            break
        pts.append(sim.positions(q[alive]))
    return np.vstack(pts)
