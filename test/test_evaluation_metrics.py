"""Metrics m1-m3 (eq. 20-22) on cases with known answers, and the cube C_x (eq. 24)."""
from __future__ import annotations

import itertools

import numpy as np
import pytest

from reachable_space_ros.core.cube import CartesianLimits, cube_polytope
from reachable_space_ros.core.polytope import CONTAINS_BLOCK, Status
from reachable_space_ros.core.reachable_space import ReachableSpaceComputer, ReachableSpaceOptions
from reachable_space_ros.core.robot_model import RobotModel
from reachable_space_ros.core.rollout import HeldTorques
from reachable_space_ros.core.simulation import TorqueSimulator
from reachable_space_ros.evaluation.evaluate import ConfigurationEvaluator, EvaluationSettings
from reachable_space_ros.evaluation.metrics import (
    MetricsError,
    hull_volume,
    inside,
    set_metrics,
    simulated_points,
)


def _link(name: str, mass: float) -> str:
    return (
        f'<link name="{name}"><inertial><mass value="{mass}"/>'
        '<inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/></inertial></link>'
    )


def _prismatic(name, parent, child, axis, lower, upper, velocity, effort) -> str:
    return (
        f'<joint name="{name}" type="prismatic"><parent link="{parent}"/><child link="{child}"/>'
        f'<origin xyz="0 0 0.1"/><axis xyz="{axis}"/>'
        f'<limit lower="{lower}" upper="{upper}" velocity="{velocity}" effort="{effort}"/></joint>'
    )


# A redundant Cartesian robot: x, y, z and a diagonal (1 1 0) slide. Prismatic joints only, so M is
# constant, C = 0 and gravity is constant: the linear model of eq. 6 is exact.
CARTESIAN_URDF = (
    '<?xml version="1.0"?><robot name="cartesian"><link name="base"/>'
    + _link("l1", 3.0)
    + _link("l2", 2.0)
    + _link("l3", 1.5)
    + _link("l4", 1.0)
    + '<link name="tip"/>'
    + _prismatic("px", "base", "l1", "1 0 0", -1.0, 0.32, 1.0, 60.0)
    + _prismatic("py", "l1", "l2", "0 1 0", -1.0, 1.0, 0.4, 40.0)
    + _prismatic("pz", "l2", "l3", "0 0 1", -1.0, 1.0, 1.0, 40.0)
    + _prismatic("pd", "l3", "l4", "1 1 0", -1.0, 1.0, 1.0, 10.0)
    + '<joint name="tip_joint" type="fixed"><parent link="l4"/><child link="tip"/>'
    '<origin xyz="0 0 0.05"/></joint></robot>'
)


@pytest.fixture(scope="module")
def cartesian() -> RobotModel:
    return RobotModel.from_urdf(urdf_xml=CARTESIAN_URDF, tip_frame="tip")


def test_linear_robot_scores_perfectly(cartesian):
    """Constant M, no velocity terms: the simulated points lie in P_x and fill it: m1=m2=m3=1."""
    horizon, dt = 0.2, 0.005
    q0, dq0 = np.array([0.3, 0.0, 0.1, -0.2]), np.zeros(4)
    poly = ReachableSpaceComputer(cartesian).compute(
        q0, dq0, options=ReachableSpaceOptions(horizon=horizon, warm_start=False, time_limit=None))
    assert poly.status == Status.OK, poly.status_message
    # the position limit of px (0.32) and the velocity limit of py bind (not just the torques)
    relaxed = ReachableSpaceComputer(cartesian.with_limits(q_max=5.0, dq_min=-5.0, dq_max=5.0))
    loose = relaxed.compute(
        q0, dq0, options=ReachableSpaceOptions(horizon=horizon, warm_start=False, time_limit=None)
    )
    assert loose.volume > 1.5 * poly.volume
    positions = HeldTorques(TorqueSimulator(cartesian, dt, "clamp")).positions_batch(
        q0, dq0, poly.torques, horizon
    )
    np.testing.assert_allclose(positions[:, -1], poly.vertices, atol=1e-9)
    X = simulated_points(positions)
    assert X.shape == (poly.vertices.shape[0] * 40, 3)
    m = set_metrics(X, poly.contains(X, 1e-9), poly.volume)
    assert m.n_inside == m.n_points
    assert m.m1 == 1.0
    assert m.m2 == pytest.approx(1.0, rel=1e-6)
    assert m.m3 == pytest.approx(1.0, rel=1e-6)


def test_nonlinear_panda_leaves_the_polytope():
    """The Panda's dynamics are not linear: some simulated points leave P_x (m1 < 1)."""
    settings = EvaluationSettings(configs=1, horizons=(0.5,), plane_counts=(), workers=1)
    ev = ConfigurationEvaluator(settings)
    sample, _ = ev.evaluate_horizon(0, np.array([0, -0.3, 0, -2.2, 0, 2.0, 0.8]), np.zeros(7), 0.5)
    assert sample.status == "OK"
    assert 0.0 < sample.polytope.m1 < 1.0
    assert sample.polytope.n_points == 100 * sample.n_vertices
    assert sample.polytope.m3 > 1.0


def test_metrics_known_answer():
    """S = [0, 1]^3; X = corners of [0.25, 0.75]^3 (inside) and of [-0.5, 1.5]^3 (outside)."""
    cube = cube_polytope((0.5, 0.5, 0.5), (0, 0, 0), 1.0, CartesianLimits(v_max=10.0, a_max=1.0))
    assert cube.volume == pytest.approx(1.0)
    inner = np.array(list(itertools.product((0.25, 0.75), repeat=3)))
    outer = np.array(list(itertools.product((-0.5, 1.5), repeat=3)))
    X = np.vstack([inner, outer])
    m = set_metrics(X, cube.contains(X, 1e-9), cube.volume)
    assert (m.n_points, m.n_inside) == (16, 8)
    assert m.m1 == pytest.approx(0.5)
    assert m.m2 == pytest.approx(0.125)   # Vol([0.25, 0.75]^3) / 1
    assert m.m3 == pytest.approx(1 / 8)   # 1 / Vol([-0.5, 1.5]^3)
    assert m.reason == ""


def test_inside_in_blocks_is_contains_mask():
    """``inside`` (``Polytope.contains``, CONTAINS_BLOCK points at a time): the same mask as one
    product over every point."""
    robot = RobotModel.panda()
    poly = ReachableSpaceComputer(robot, ReachableSpaceOptions(horizon=0.25)).compute(
        robot.working_configuration(), np.zeros(robot.n))
    assert poly.ok and poly.normals.shape[0] >= 6
    rng = np.random.default_rng(5)
    lo, hi = poly.vertices.min(axis=0), poly.vertices.max(axis=0)
    X = rng.uniform(lo - 0.2 * (hi - lo), hi + 0.2 * (hi - lo), (2 * CONTAINS_BLOCK + 123, 3))
    nv = poly.vertices.shape[0]
    X[:nv] = poly.vertices                             # on the boundary, within the tolerance
    for tol in (1e-9, 1e-6):
        mask = inside(poly, X, tol)
        one = (X @ poly.normals.T <= poly.offsets + tol).all(axis=1)
        assert mask.dtype == bool and np.array_equal(mask, one)
        assert 0 < mask.sum() < X.shape[0] and mask[:nv].all()
    assert inside(poly, np.zeros((0, 3)), 1e-6).shape == (0,)
    with pytest.raises(MetricsError):
        inside(poly, np.full((3, 3), np.nan), 1e-6)


def test_degenerate_sets_give_zero_volume_and_no_nan():
    assert hull_volume(np.zeros((3, 3))) == 0.0
    assert (
        hull_volume(np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [1, 1, 0], [0.5, 0.2, 0]])) == 0.0
    )
    assert hull_volume(np.array(list(itertools.product((0, 2), repeat=3)))) == pytest.approx(8.0)
    flat = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [1, 1, 0]], float)
    m = set_metrics(flat, np.array([True, False, True, True]), 1.0)
    assert m.m1 == pytest.approx(0.75) and m.m2 == 0.0 and m.m3 is None
    assert "m3 undefined" in m.reason
    m = set_metrics(flat, np.zeros(4, bool), 0.0)
    assert m.m1 == 0.0 and m.m2 is None and m.volume_r1 == 0.0
    with pytest.raises(MetricsError):
        set_metrics(np.array([[np.nan, 0, 0]]), np.array([True]), 1.0)
    with pytest.raises(MetricsError):
        set_metrics(flat, np.ones(3, bool), 1.0)


def test_simulated_points_leave_out_the_shared_start():
    positions = np.arange(2 * 4 * 3, dtype=float).reshape(2, 4, 3)
    X = simulated_points(positions)
    np.testing.assert_array_equal(X, np.vstack([positions[0, 1:], positions[1, 1:]]))
    with pytest.raises(MetricsError):
        simulated_points(positions[:, :1])


@pytest.mark.parametrize("horizon", [0.05, 0.5, 2.0])
def test_evaluator_cube_follows_eq24(horizon):
    """C_x of the tip: x + J dq t_h + [a_lo, a_hi] t_h^2/2 with the Panda datasheet limits
    (1.7 m/s, 13 m/s^2), a_lo/a_hi also bounded by the end-of-horizon velocity."""
    ev = ConfigurationEvaluator(EvaluationSettings(configs=1, horizons=(horizon,), plane_counts=(),
                                                   workers=1))
    q = np.array([0.2, -0.4, 0.1, -2.0, 0.3, 1.8, 0.5])
    dq = np.array([0.3, -0.2, 0.1, 0.4, 0.0, -0.3, 0.2])
    cube = ev._cube(q, dq, horizon)
    # tip velocity by central differences of the forward kinematics (independent of J)
    sim = TorqueSimulator(ev.robot)
    eps = 1e-6
    x = sim.positions(q)
    dx = (sim.positions(q + eps * dq) - sim.positions(q - eps * dq)) / (2 * eps)
    a_lo = np.maximum(-13.0, (-1.7 - dx) / horizon)
    a_hi = np.minimum(13.0, (1.7 - dx) / horizon)
    lo = x + dx * horizon + a_lo * horizon**2 / 2
    hi = x + dx * horizon + a_hi * horizon**2 / 2
    np.testing.assert_allclose(cube.vertices.min(axis=0), lo, atol=1e-7)
    np.testing.assert_allclose(cube.vertices.max(axis=0), hi, atol=1e-7)
    assert cube.volume == pytest.approx(np.prod(hi - lo), rel=1e-6)
