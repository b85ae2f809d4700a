"""core/rollout.py: the shared rollout, its sensitivities (against finite differences), its
semantics (limit residuals, clamp) and its agreement with TorqueSimulator's step."""
from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from reachable_space_ros.core.robot_model import RobotModel
from reachable_space_ros.core.rollout import (
    DIVERGENCE_SPEED,
    SEMANTICS,
    HeldTorques,
    Rollout,
    segment_of_step,
    simulate,
)
from reachable_space_ros.core.simulation import SimulationError, TorqueSimulator

Q0 = np.array([0.0, 0.0, 0.0, -np.pi / 2, 0.0, 3 * np.pi / 5, 0.0])


@pytest.fixture(scope="module")
def panda() -> RobotModel:
    return RobotModel.panda()


def gravity(robot, q) -> np.ndarray:
    return np.array(pin.computeGeneralizedGravity(robot.model, robot.model.createData(), q))


def finite_difference(ro: Rollout, q0, dq0, tau, horizon, semantics, eps=1e-6):
    """Central differences of (x, q, dq) at every step w.r.t. vec(tau) (one profile)."""
    tau = np.asarray(tau, float)
    flat = tau.reshape(-1)
    cols = []
    for j in range(flat.size):
        plus, minus = flat.copy(), flat.copy()
        plus[j] += eps
        minus[j] -= eps
        tp = ro.simulate(q0, dq0, plus.reshape((1,) + tau.shape), horizon, semantics)
        tm = ro.simulate(q0, dq0, minus.reshape((1,) + tau.shape), horizon, semantics)
        cols.append(
            [(a - b)[0] / (2 * eps) for a, b in ((tp.x, tm.x), (tp.q, tm.q), (tp.dq, tm.dq))]
        )
    return [np.stack([c[i] for c in cols], axis=-1) for i in range(3)]


def test_sensitivities_match_finite_differences_constant_torque(panda):
    ro = Rollout(panda, dt=0.005)
    rng = np.random.default_rng(1)
    dq0 = rng.uniform(-0.3, 0.3, 7)
    tau = gravity(panda, Q0) + rng.normal(0, 3, 7)
    traj = ro.simulate(Q0, dq0, tau, 0.1, "admissible", sensitivities=True)
    fx, fq, fv = finite_difference(ro, Q0, dq0, tau[None, :], 0.1, "admissible")
    for got, want in ((traj.sens_x[0], fx), (traj.sens_q[0], fq), (traj.sens_dq[0], fv)):
        assert got.shape == want.shape
        np.testing.assert_allclose(got, want, atol=1e-6 * max(1.0, np.abs(want).max()))
    assert np.abs(traj.sens_x[0, -1]).max() > 1e-3  # the check is not vacuous
    assert np.all(traj.sens_x[0, 0] == 0.0)          # x_0 does not depend on the torque


def test_sensitivities_of_a_profile_of_segments(panda):
    ro = Rollout(panda, dt=0.01)
    rng = np.random.default_rng(2)
    prof = gravity(panda, Q0) + rng.normal(0, 2, (3, 7))
    traj = ro.simulate(Q0, np.zeros(7), prof[None], 0.1, "any", sensitivities=True)
    assert traj.sens_x.shape == (1, 11, 3, 21)
    fx, fq, fv = finite_difference(ro, Q0, np.zeros(7), prof, 0.1, "any")
    np.testing.assert_allclose(traj.sens_x[0], fx, atol=1e-6)
    np.testing.assert_allclose(traj.sens_dq[0], fv, atol=1e-5)
    # segment 3 (steps 7..9) cannot move anything before step 8
    assert np.all(traj.sens_q[0, :8, :, 14:] == 0.0)
    assert np.abs(traj.sens_q[0, 10, :, 14:]).max() > 0


def test_clamp_sensitivities_match_finite_differences(panda):
    ro = Rollout(panda, dt=0.005)
    tau = gravity(panda, Q0) + np.array([30.0, -20, 10, 15, 5, -4, 3])  # saturates velocities
    traj = ro.simulate(Q0, np.zeros(7), tau, 0.2, "clamp", sensitivities=True)
    assert traj.admissible()[0]
    fx, _, _ = finite_difference(ro, Q0, np.zeros(7), tau[None, :], 0.2, "clamp")
    np.testing.assert_allclose(traj.sens_x[0], fx, atol=1e-5)


@pytest.mark.parametrize("engine", ["python", "kernel"])
def test_rollout_is_torque_simulator_step_by_step(panda, engine):
    """Both semantics' integration is TorqueSimulator.step, in a batch: bit for bit in the
    Python loop (the same pin.aba); the compiled kernel (core/_rollout.cpp) runs the same
    scheme on its own build of Pinocchio's ABA, equal to round-off."""
    rng = np.random.default_rng(4)
    taus = gravity(panda, Q0) + rng.normal(0, 20, (4, 7))
    for limits, semantics in (("clamp", "clamp"), ("none", "admissible")):
        sim = TorqueSimulator(panda, 0.005, limits)
        traj = Rollout(panda, 0.005, engine=engine).simulate(
            Q0, np.zeros(7), taus, 0.05, semantics, sensitivities=(semantics == "admissible"))
        q, dq = np.tile(Q0, (4, 1)), np.zeros((4, 7))
        for k in range(10):
            q, dq = sim.step(q, dq, taus)
            if engine == "python":
                np.testing.assert_array_equal(traj.q[:, k + 1], q)
                np.testing.assert_array_equal(traj.dq[:, k + 1], dq)
            else:
                np.testing.assert_allclose(traj.q[:, k + 1], q, rtol=1e-12, atol=1e-13)
                np.testing.assert_allclose(traj.dq[:, k + 1], dq, rtol=1e-12, atol=1e-12)
        held = HeldTorques(sim).positions_batch(Q0, np.zeros(7), taus, 0.05)
        np.testing.assert_allclose(traj.x, held, atol=1e-12)
        for b in range(4):  # a batch equals its rows simulated alone
            one = Rollout(panda, 0.005).simulate(Q0, np.zeros(7), taus[b], 0.05, semantics)
            np.testing.assert_allclose(one.x[0], traj.x[b], atol=1e-12)


def test_admissible_residuals_and_violation(panda):
    ro = Rollout(panda, 0.005)
    g = gravity(panda, Q0)
    hold = ro.simulate(Q0, np.zeros(7), g, 0.1)
    assert hold.admissible()[0] and hold.violation()[0] == 0.0
    assert np.abs(hold.x[0] - hold.x[0, 0]).max() < 1e-9   # gravity compensation holds still
    lim = panda.limits
    fast = ro.simulate(Q0, np.zeros(7), lim.tau_max, 0.5)   # wrists far past their speed
    assert not fast.admissible()[0] and fast.state_violation()[0] > 1.0
    res = fast.residuals()
    assert res.shape == (1, 101, 28)
    assert fast.state_violation()[0] == pytest.approx(res.max())
    out = ro.simulate(Q0, np.zeros(7), lim.tau_max + 1.0, 0.005)
    assert out.torque_violation()[0] == pytest.approx(1.0)
    assert not out.admissible()[0]
    clamp = ro.simulate(Q0, np.zeros(7), lim.tau_max, 0.5, "clamp")
    assert clamp.admissible()[0]
    assert np.all(clamp.dq <= lim.dq_max + 1e-12) and np.all(clamp.q <= lim.q_max + 1e-12)


def test_state_violation_and_residuals_at_steps_equal_the_full_residuals(panda):
    """state_violation (per-joint extremes, no residual array) equals the residuals' maximum bit
    for bit, and residuals(steps) equals residuals()[:, steps], on admissible and violating
    rows."""
    ro = Rollout(panda, 0.005)
    lim = panda.limits
    rng = np.random.default_rng(3)
    mid, half = 0.5 * (lim.tau_max + lim.tau_min), 0.5 * (lim.tau_max - lim.tau_min)
    taus = np.vstack([gravity(panda, Q0), mid + half * rng.uniform(-1, 1, (6, 7)) * 0.05,
                      lim.tau_max])
    tr = ro.simulate(Q0, np.zeros(7), taus, 0.25)
    full = tr.residuals()
    assert np.array_equal(tr.state_violation(), np.maximum(full.max(axis=(1, 2)), 0.0))
    assert (tr.state_violation() > 0).any() and (tr.state_violation() == 0).any()
    ks = np.array([0, 3, 17, 50])
    assert np.array_equal(tr.residuals(ks), full[:, ks])


def test_bad_inputs_raise_clear_errors(panda):
    ro = Rollout(panda, 0.005)
    with pytest.raises(SimulationError, match="whole number"):
        ro.simulate(Q0, np.zeros(7), np.zeros(7), 0.0123)
    with pytest.raises(SimulationError, match="segments"):
        ro.simulate(Q0, np.zeros(7), np.zeros((1, 5, 7)), 0.02, "any")
    with pytest.raises(SimulationError, match="constant torque"):
        ro.simulate(Q0, np.zeros(7), np.zeros((1, 2, 7)), 0.02, "admissible")
    with pytest.raises(SimulationError, match="semantics"):
        ro.simulate(Q0, np.zeros(7), np.zeros(7), 0.02, "none")
    with pytest.raises(SimulationError, match="non-finite"):
        ro.simulate(Q0, np.zeros(7), np.full(7, np.nan), 0.02)
    with pytest.raises(SimulationError):
        ro.simulate(Q0[:6], np.zeros(7), np.zeros(7), 0.02)
    assert SEMANTICS == ("admissible", "clamp", "any")
    np.testing.assert_array_equal(segment_of_step(10, 3), [0, 0, 0, 0, 1, 1, 1, 2, 2, 2])


def test_diverging_rollout_is_flagged_never_nan(panda):
    light = panda.with_limits(tau_max=1e15, tau_min=-1e15)
    ro = Rollout(light, 0.005)
    tau = np.array([[1e14, -1e14, 1e14, 1e14, -1e14, 1e14, 1e14], gravity(light, Q0)])
    for sens in (False, True):
        traj = ro.simulate(Q0, np.zeros(7), tau, 0.1, sensitivities=sens)
        assert traj.diverged.tolist() == [True, False]
        assert np.isfinite(traj.x).all() and np.isfinite(traj.q).all()
        assert np.abs(traj.dq).max() <= DIVERGENCE_SPEED
        assert traj.admissible().tolist() == [False, True]
        assert np.isinf(traj.violation()[0])
    with pytest.raises(SimulationError, match="diverged"):
        HeldTorques(TorqueSimulator(light, 0.005, "none")).positions_batch(
            Q0, np.zeros(7), tau, 0.1)
    one = simulate(light, Q0, np.zeros(7), tau[1], 0.1)
    assert one.admissible()[0]
