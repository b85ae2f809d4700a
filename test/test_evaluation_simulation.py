"""The torque-driven simulation of eq. 18-19 (core/simulation.py), checked against hand
formulas."""

from __future__ import annotations

import numpy as np
import pytest

from reachable_space_ros.core.robot_model import RobotModel
from reachable_space_ros.core.rollout import HeldTorques, rollout, rollout_batch
from reachable_space_ros.core.simulation import SimulationError, TorqueSimulator, steps_for

L1, L2, M1, M2, G = 0.7, 0.5, 2.0, 1.5, 9.81

# Two links in the y-z plane, joints about x, point masses at the link ends, gravity -z.
PLANAR_URDF = f"""<?xml version="1.0"?>
<robot name="planar2">
  <link name="base"/>
  <link name="link1">
    <inertial><origin xyz="0 {L1} 0"/><mass value="{M1}"/>
      <inertia ixx="0" ixy="0" ixz="0" iyy="0" iyz="0" izz="0"/></inertial>
  </link>
  <link name="link2">
    <inertial><origin xyz="0 {L2} 0"/><mass value="{M2}"/>
      <inertia ixx="0" ixy="0" ixz="0" iyy="0" iyz="0" izz="0"/></inertial>
  </link>
  <link name="tip"/>
  <joint name="j1" type="revolute"><parent link="base"/><child link="link1"/>
    <origin xyz="0 0 0"/><axis xyz="1 0 0"/>
    <limit lower="-3" upper="3" velocity="2" effort="50"/></joint>
  <joint name="j2" type="revolute"><parent link="link1"/><child link="link2"/>
    <origin xyz="0 {L1} 0"/><axis xyz="1 0 0"/>
    <limit lower="-2" upper="2" velocity="3" effort="20"/></joint>
  <joint name="tip_joint" type="fixed"><parent link="link2"/><child link="tip"/>
    <origin xyz="0 {L2} 0"/></joint>
</robot>
"""


@pytest.fixture(scope="module")
def planar() -> RobotModel:
    return RobotModel.from_urdf(urdf_xml=PLANAR_URDF, tip_frame="tip")


def hand_acceleration(q, dq, tau):
    """Textbook 2-link point-mass dynamics M(q) ddq + h(q, dq) + g(q) = tau."""
    c1, c2, c12, s2 = np.cos(q[0]), np.cos(q[1]), np.cos(q[0] + q[1]), np.sin(q[1])
    m11 = M1 * L1**2 + M2 * (L1**2 + L2**2 + 2 * L1 * L2 * c2)
    m12 = M2 * (L2**2 + L1 * L2 * c2)
    m22 = M2 * L2**2
    h = np.array(
        [-M2 * L1 * L2 * s2 * (2 * dq[0] * dq[1] + dq[1] ** 2), M2 * L1 * L2 * s2 * dq[0] ** 2]
    )
    g = np.array([(M1 + M2) * G * L1 * c1 + M2 * G * L2 * c12, M2 * G * L2 * c12])
    return np.linalg.solve(np.array([[m11, m12], [m12, m22]]), tau - h - g)


def hand_tip(q):
    return np.array([0.0, L1 * np.cos(q[0]) + L2 * np.cos(q[0] + q[1]),
                     L1 * np.sin(q[0]) + L2 * np.sin(q[0] + q[1])])


def test_two_steps_of_eq18_match_hand_computation(planar):
    dt = 0.01
    q, dq, tau = np.array([0.3, -0.5]), np.array([0.2, 0.1]), np.array([5.0, 1.0])
    expected = [hand_tip(q)]
    for _ in range(2):  # eq. 18, written out
        ddq = hand_acceleration(q, dq, tau)
        q, dq = q + dq * dt + ddq * dt**2 / 2, dq + ddq * dt
        expected.append(hand_tip(q))
    sim = TorqueSimulator(planar, dt=dt, limits="none")
    q_sim, dq_sim = np.array([0.3, -0.5]), np.array([0.2, 0.1])
    for _ in range(2):
        q_sim, dq_sim = sim.step(q_sim, dq_sim, tau)
    np.testing.assert_allclose(q_sim, q, atol=1e-12)
    np.testing.assert_allclose(dq_sim, dq, atol=1e-12)
    positions = rollout(planar, [0.3, -0.5], [0.2, 0.1], tau, horizon=2 * dt, dt=dt, limits="none")
    assert positions.shape == (3, 3)
    np.testing.assert_allclose(positions, np.array(expected), atol=1e-12)


def test_batch_rollout_equals_single_rollouts(planar):
    rng = np.random.default_rng(3)
    taus = rng.uniform(-20, 20, size=(6, 2))
    q0, dq0 = np.array([0.1, 0.4]), np.array([-0.3, 0.2])
    batch = rollout_batch(planar, q0, dq0, taus, horizon=0.1)
    assert batch.shape == (6, 21, 3)
    for i, tau in enumerate(taus):
        np.testing.assert_allclose(batch[i], rollout(planar, q0, dq0, tau, horizon=0.1), atol=1e-9)
    np.testing.assert_allclose(batch[:, 0], np.tile(hand_tip(q0), (6, 1)), atol=1e-12)


def test_clamp_mode_enforces_hardware_limits(planar):
    sim = TorqueSimulator(planar, dt=0.005, limits="clamp")
    free = TorqueSimulator(planar, dt=0.005, limits="none")
    lim = planar.limits
    # Joint 2 sits at its upper limit moving outwards: it stays there, its velocity zeroed.
    q, dq = np.array([0.0, lim.q_max[1]]), np.array([0.0, 1.0])
    q1, dq1 = sim.step(q, dq, np.array([0.0, 20.0]))
    assert q1[1] == lim.q_max[1] and dq1[1] == 0.0
    q2, _ = free.step(q, dq, np.array([0.0, 20.0]))
    assert q2[1] > lim.q_max[1]
    # Far beyond the torque limits: torque saturated, velocities never beyond the limits
    # (while the unclamped simulation at the torque limits exceeds them).
    q, dq = np.array([0.0, 0.0]), np.zeros(2)
    peak_clamped, peak_free = 0.0, 0.0
    qf, dqf = q.copy(), dq.copy()
    for _ in range(100):
        q, dq = sim.step(q, dq, np.array([1e4, -1e4]))
        qf, dqf = free.step(qf, dqf, np.array([lim.tau_max[0], lim.tau_min[1]]))
        peak_clamped = max(peak_clamped, np.max(np.abs(dq) / lim.dq_max))
        peak_free = max(peak_free, np.max(np.abs(dqf) / lim.dq_max))
        assert np.all(q >= lim.q_min) and np.all(q <= lim.q_max)
    assert peak_clamped <= 1.0 + 1e-12 and peak_free > 1.0


def test_clamp_equals_eq18_away_from_limits(planar):
    q0, dq0, tau = np.array([0.2, 0.3]), np.array([0.1, -0.1]), np.array([2.0, 0.5])
    a = rollout(planar, q0, dq0, tau, 0.05, limits="clamp")
    b = rollout(planar, q0, dq0, tau, 0.05, limits="none")
    np.testing.assert_allclose(a, b, atol=1e-12)


def test_bad_inputs_raise_clear_errors(planar):
    sim = TorqueSimulator(planar)
    with pytest.raises(SimulationError, match="shape"):
        sim.step(np.zeros(3), np.zeros(2), np.zeros(2))
    with pytest.raises(SimulationError, match="non-finite"):
        sim.step(np.array([np.nan, 0.0]), np.zeros(2), np.zeros(2))
    with pytest.raises(SimulationError, match="whole number"):
        HeldTorques(sim).positions(np.zeros(2), np.zeros(2), np.zeros(2), 0.0123)
    with pytest.raises(SimulationError, match="unknown frame"):
        HeldTorques(sim).positions(np.zeros(2), np.zeros(2), np.zeros(2), 0.01, frame="nope")
    with pytest.raises(SimulationError, match="dt"):
        TorqueSimulator(planar, dt=0.0)
    with pytest.raises(SimulationError, match="limits"):
        TorqueSimulator(planar, limits="soft")
    assert steps_for(2.0, 0.005) == 400
