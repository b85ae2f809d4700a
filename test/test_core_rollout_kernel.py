"""The compiled rollout kernel (core/_rollout.cpp) against the Python loop of core/rollout.py,
the reference: trajectories, positions, divergence flags and forward sensitivities, on the Panda
and two other arms (UR5, Kinova), under every semantics. Differences beyond round-off would mean
a different model, scheme or an ABI mismatch with Pinocchio's headers (Eigen alignment)."""
import numpy as np
import pinocchio as pin
import pytest

from reachable_space_ros.core import RobotModel
from reachable_space_ros.core.robot_catalog import EXAMPLE_ROBOT_DATA
from reachable_space_ros.core.rollout import Rollout, build_kernel, kernel_available
from reachable_space_ros.core.simulation import SimulationError

ARMS = {
    "panda": lambda: RobotModel.panda(),
    "ur5": lambda: RobotModel.from_urdf(
        f"{EXAMPLE_ROBOT_DATA}/ur_description/urdf/ur5_robot.urdf"),
    "kinova": lambda: RobotModel.from_urdf(
        f"{EXAMPLE_ROBOT_DATA}/kinova_description/robots/kinova.urdf"),
}


def test_kernel_is_built() -> None:
    # tools/setup_env.sh builds it (setup.py, the pinned cmeel-eigen and pin's headers)
    assert kernel_available(), "core/_rollout.cpp is not built: rerun tools/setup_env.sh"


def _close(a: np.ndarray, b: np.ndarray, tol: float) -> None:
    scale = max(1.0, float(np.abs(b).max()))
    assert np.abs(a - b).max() <= tol * scale, float(np.abs(a - b).max())


@pytest.mark.parametrize("arm", sorted(ARMS))
def test_kernel_matches_python(arm: str) -> None:
    robot = ARMS[arm]()
    fast, ref = Rollout(robot, engine="kernel"), Rollout(robot, engine="python")
    assert fast.engine == "kernel" and ref.engine == "python"
    lim = robot.limits
    rng = np.random.default_rng(3)
    q = robot.working_configuration()
    dq = rng.normal(0.0, 0.2, robot.n)
    g = np.array(pin.computeGeneralizedGravity(robot.model, robot.model.createData(), q))
    span = 0.02 * (lim.tau_max - lim.tau_min)  # fast but not chaotic (round-off stays small)
    cases = [("admissible", g + rng.normal(0, 1, (4, robot.n)) * span),
             ("clamp", g + rng.normal(0, 1, (3, robot.n)) * 25 * span),  # torques clipped too
             ("any", g + rng.normal(0, 1, (3, 4, robot.n)) * span)]
    for semantics, tau in cases:
        for sens in (False, True):
            a = fast.simulate(q, dq, tau, 0.25, semantics, sensitivities=sens)
            b = ref.simulate(q, dq, tau, 0.25, semantics, sensitivities=sens)
            for name in ("q", "dq", "x"):
                _close(getattr(a, name), getattr(b, name), 1e-9)
            assert np.array_equal(a.diverged, b.diverged)
            assert np.array_equal(a.admissible(), b.admissible())
            if sens:
                for name in ("sens_q", "sens_dq", "sens_x"):
                    _close(getattr(a, name), getattr(b, name), 1e-9)
        last = fast.simulate(q, dq, tau, 0.25, semantics, positions="last")
        assert last.x.shape[1] == 1
        _close(last.x[:, 0], a.x[:, -1], 1e-12)


def test_kernel_divergence_is_frozen_like_python() -> None:
    robot = RobotModel.panda()
    fast, ref = Rollout(robot, engine="kernel"), Rollout(robot, engine="python")
    q = robot.neutral()
    tau = np.vstack([np.zeros(robot.n), np.full(robot.n, 1e9)])  # row 1 diverges
    for sens in (False, True):
        a = fast.simulate(q, np.zeros(robot.n), tau, 0.1, "any", sensitivities=sens)
        b = ref.simulate(q, np.zeros(robot.n), tau, 0.1, "any", sensitivities=sens)
        assert a.diverged.tolist() == b.diverged.tolist() == [False, True]
        assert np.isfinite(a.q).all() and np.isfinite(a.dq).all() and np.isfinite(a.x).all()
        np.testing.assert_allclose(a.q, b.q, rtol=0, atol=1e-9)
        if sens:
            assert np.isfinite(a.sens_q).all() and np.isfinite(a.sens_x).all()
            np.testing.assert_allclose(a.sens_q, b.sens_q, rtol=1e-9, atol=1e-9)


@pytest.mark.parametrize("engine", ["kernel", "python"])
def test_like_sensitivities_gives_the_values_of_a_sensitive_run_bit_for_bit(engine) -> None:
    # the truth simulates an optimiser's trial points without sensitivities first
    # (evaluation/truth.py): their q, dq and x must be those of the run with them, exactly
    robot = RobotModel.panda()
    ro = Rollout(robot, engine=engine)
    lim = robot.limits
    rng = np.random.default_rng(7)
    q = robot.working_configuration()
    dq = rng.normal(0.0, 0.2, robot.n)
    g = np.array(pin.computeGeneralizedGravity(robot.model, robot.model.createData(), q))
    span = lim.tau_max - lim.tau_min
    big = np.full((1, robot.n), 1e9)                       # a row that diverges
    cases = [("admissible", np.vstack([g + rng.normal(0, 0.05, (5, robot.n)) * span, big])),
             ("clamp", g + rng.normal(0, 0.5, (4, robot.n)) * span),
             ("any", g + rng.normal(0, 0.05, (4, 4, robot.n)) * span)]
    for semantics, tau in cases:
        for horizon in (0.05, 0.5):
            a = ro.simulate(q, dq, tau, horizon, semantics, sensitivities=True)
            b = ro.simulate(q, dq, tau, horizon, semantics, like_sensitivities=True)
            assert b.sens_q is None and b.x.shape == a.x.shape
            for name in ("q", "dq", "x", "diverged"):
                assert np.array_equal(getattr(a, name), getattr(b, name)), (semantics, name)
            assert np.array_equal(a.admissible(1e-6), b.admissible(1e-6))
    assert ro.simulate(q, dq, big, 0.05, "admissible", like_sensitivities=True).diverged.all()
    with pytest.raises(SimulationError, match="like_sensitivities"):
        ro.simulate(q, dq, g, 0.05, sensitivities=True, like_sensitivities=True)


def test_engine_choice_errors() -> None:
    robot = RobotModel.panda()
    with pytest.raises(SimulationError, match="engine"):
        Rollout(robot, engine="fortran")
    # a joint the kernel does not rebuild (a spherical joint): no kernel, the Python loop runs
    model = pin.Model()
    jid = model.addJoint(0, pin.JointModelSpherical(), pin.SE3.Identity(), "ball")
    model.inertias[jid] = pin.Inertia.FromSphere(1.0, 0.1)
    fid = model.addFrame(pin.Frame("tip", jid, pin.SE3.Identity(), pin.FrameType.OP_FRAME))
    assert build_kernel(model, fid) is None
    assert build_kernel(robot.model, robot.frame_id(robot.tip_frame)) is not None
