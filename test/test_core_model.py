"""Robot model (URDF, limits, payload, link boxes) and state terms (M, tau_d, J, J̇q̇, x*)."""
import numpy as np
import pinocchio as pin
import pytest

from reachable_space_ros.core import (
    JointLimits,
    ModelError,
    Payload,
    RobotModel,
    StateError,
    StateEvaluator,
    x_star,
)

TWO_LINK_URDF = """<?xml version="1.0"?>
<robot name="two_link">
  <link name="base"/>
  <link name="l1">
    <inertial><origin xyz="0 0 0.25"/><mass value="2.0"/>
      <inertia ixx="0.05" iyy="0.05" izz="0.01" ixy="0" ixz="0" iyz="0"/></inertial>
    <collision><origin xyz="0 0 0.25"/><geometry><box size="0.1 0.1 0.5"/></geometry></collision>
  </link>
  <link name="l2">
    <inertial><origin xyz="0 0 0.2"/><mass value="1.0"/>
      <inertia ixx="0.02" iyy="0.02" izz="0.005" ixy="0" ixz="0" iyz="0"/></inertial>
    <collision><origin xyz="0 0 0.2"/>
      <geometry><cylinder radius="0.04" length="0.4"/></geometry></collision>
  </link>
  <link name="slider"><inertial><mass value="0.5"/>
      <inertia ixx="0.001" iyy="0.001" izz="0.001" ixy="0" ixz="0" iyz="0"/></inertial></link>
  <link name="tip"/>
  <joint name="j1" type="revolute"><parent link="base"/><child link="l1"/>
    <axis xyz="0 1 0"/><limit lower="-2" upper="2" effort="40" velocity="2"/></joint>
  <joint name="j2" type="revolute"><parent link="l1"/><child link="l2"/>
    <origin xyz="0 0 0.5"/><axis xyz="0 1 0"/>
    <limit lower="-2.5" upper="2.5" effort="20" velocity="3"/></joint>
  <joint name="j3" type="prismatic"><parent link="l2"/><child link="slider"/>
    <origin xyz="0 0 0.4"/><axis xyz="0 0 1"/>
    <limit lower="0" upper="0.1" effort="50" velocity="0.5"/></joint>
  <joint name="jtip" type="fixed"><parent link="slider"/><child link="tip"/>
    <origin xyz="0 0 0.05"/></joint>
</robot>
"""


@pytest.fixture(scope="module")
def panda():
    return RobotModel.panda()


def test_panda_loads_with_fingers_locked(panda):
    assert panda.n == 7
    assert panda.joint_names == tuple(f"panda_joint{i}" for i in range(1, 8))
    assert panda.base_frame == "panda_link0"
    assert panda.tip_frame == "panda_hand_tcp"
    np.testing.assert_allclose(panda.limits.tau_max, [87, 87, 87, 87, 12, 12, 12])
    np.testing.assert_allclose(panda.limits.dq_max, [2.175] * 4 + [2.61] * 3)
    np.testing.assert_allclose(panda.limits.q_max[3], -0.0698)
    assert "panda_leftfinger" in panda.frame_names()


def test_generic_urdf_chain_and_locking():
    robot = RobotModel.from_urdf(urdf_xml=TWO_LINK_URDF, tip_frame="tip")
    assert robot.joint_names == ("j1", "j2", "j3") and robot.base_frame == "base"
    np.testing.assert_allclose(robot.limits.q_max, [2, 2.5, 0.1])
    locked = RobotModel.from_urdf(urdf_xml=TWO_LINK_URDF, tip_frame="tip",
                                  locked_joints={"j3": 0.05})
    assert locked.joint_names == ("j1", "j2")
    ev = StateEvaluator(locked)
    ev.evaluate(np.zeros(2), np.zeros(2))
    # tip = base + 0.5 + 0.4 + locked slide 0.05 + 0.05 along z
    np.testing.assert_allclose(ev.point("tip").x, [0, 0, 1.0], atol=1e-12)
    chosen = RobotModel.from_urdf(urdf_xml=TWO_LINK_URDF, tip_frame="tip", joint_names=["j2"])
    assert chosen.joint_names == ("j2",)


@pytest.mark.parametrize("kwargs, match", [
    (dict(tip_frame="nope"), "not in the URDF"),
    (dict(tip_frame="tip", joint_names=["jtip"]), "not movable"),
    (dict(tip_frame="tip", locked_joints=["zz"]), "not in the URDF"),
    (dict(tip_frame="tip", limits={"tau_max": [1, 2]}), "3 entries"),
    (dict(tip_frame="tip", limits={"tau_min": 0.0, "tau_max": 0.0}), "torque limit"),
    (dict(tip_frame="tip", limits={"bogus": 1.0}), "unknown limit"),
])
def test_model_errors(kwargs, match):
    with pytest.raises(ModelError, match=match):
        RobotModel.from_urdf(urdf_xml=TWO_LINK_URDF, **kwargs)


def test_missing_urdf_file_and_bad_xml():
    with pytest.raises(ModelError, match="not found"):
        RobotModel.from_urdf("/nonexistent/robot.urdf")
    with pytest.raises(ModelError, match="cannot parse"):
        RobotModel.from_urdf(urdf_xml="<robot><oops")


def test_limit_overrides(panda):
    r = panda.with_limits(tau_max=50.0, tau_min=-50.0)
    np.testing.assert_allclose(r.limits.tau_max, 50.0)
    np.testing.assert_allclose(panda.limits.tau_max[0], 87.0)  # original untouched
    with pytest.raises(ModelError, match="q_min > q_max"):
        panda.with_limits(q_min=1.0, q_max=0.0)
    full = JointLimits(*(np.full(7, v) for v in (-1, 1, -2, 2, -10, 10)))
    assert RobotModel.panda(limits=full).limits.tau_max[3] == 10


def test_limits_derive_their_bounds_and_torque_box_once_per_instance(panda):
    lim = panda.limits
    assert lim.bounds_lists == (lim.q_min.tolist(), lim.q_max.tolist(), lim.dq_min.tolist(),
                                lim.dq_max.tolist())
    assert lim.bounds_lists is lim.bounds_lists and lim.torque_box is lim.torque_box
    mid, rad = lim.torque_box
    np.testing.assert_array_equal(mid, 0.5 * (lim.tau_max + lim.tau_min))
    np.testing.assert_array_equal(rad, 0.5 * (lim.tau_max - lim.tau_min))
    assert not mid.flags.writeable and not rad.flags.writeable
    other = lim.replace(tau_min=-50.0, q_max=1.0)  # a new instance derives its own
    np.testing.assert_array_equal(other.torque_box[0], 0.5 * (lim.tau_max - 50.0))
    assert other.bounds_lists[1] == [1.0] * 7 and lim.bounds_lists[1] != [1.0] * 7


def test_payload_changes_dynamics(panda):
    q = np.array([0.1, -0.4, 0.2, -2.0, 0.1, 1.8, 0.3])
    dq = np.array([0.2, -0.1, 0.3, 0.1, -0.2, 0.1, 0.4])
    base = StateEvaluator(panda).evaluate(q, dq)
    loaded_robot = panda.with_payload(Payload(2.0, com=(0, 0, 0.05)))
    loaded = StateEvaluator(loaded_robot).evaluate(q, dq)
    # M grows (PSD difference), gravity torque changes
    assert np.linalg.eigvalsh(loaded.M - base.M).min() > -1e-12
    assert np.abs(loaded.M - base.M).max() > 1e-3
    assert np.abs(loaded.tau_d - base.tau_d).max() > 1.0
    # same result as adding the body by hand with pinocchio
    model = pin.Model(panda.model)
    f = model.frames[model.getFrameId("panda_hand_tcp")]
    model.appendBodyToJoint(
        f.parentJoint, pin.Inertia(2.0, np.array([0, 0, 0.05]), np.zeros((3, 3))), f.placement
    )
    data = model.createData()
    np.testing.assert_allclose(pin.rnea(model, data, q, dq, np.zeros(7)), loaded.tau_d, atol=1e-9)
    # replacing, not stacking; None removes it
    again = loaded_robot.with_payload(Payload(2.0, com=(0, 0, 0.05)))
    np.testing.assert_allclose(StateEvaluator(again).evaluate(q, dq).M, loaded.M)
    np.testing.assert_allclose(StateEvaluator(loaded_robot.with_payload(None)).evaluate(q, dq).M,
                               base.M)


@pytest.mark.parametrize("payload", [
    dict(mass=-1.0), dict(mass=1.0, com=(0, 0)), dict(mass=1.0, inertia=-np.eye(3)),
    dict(mass=float("nan"))])
def test_bad_payload(payload):
    with pytest.raises(ModelError):
        Payload(**payload)


def test_state_terms_match_pinocchio(panda):
    rng = np.random.default_rng(3)
    ev = StateEvaluator(panda)
    m, d = panda.model, panda.model.createData()
    for _ in range(3):
        q = rng.uniform(panda.limits.q_min, panda.limits.q_max)
        dq = rng.uniform(-1, 1, 7)
        dyn = ev.evaluate(q, dq)
        np.testing.assert_allclose(dyn.M, dyn.M.T)
        np.testing.assert_allclose(dyn.tau_d, pin.nonLinearEffects(m, d, q, dq), atol=1e-9)
        pin.forwardKinematics(m, d, q, dq, np.zeros(7))
        pin.computeJointJacobians(m, d, q)
        pin.updateFramePlacements(m, d)
        for frame in ("panda_hand_tcp", "panda_link4"):
            fid = m.getFrameId(frame)
            pt = ev.point(frame)
            np.testing.assert_allclose(pt.x, d.oMf[fid].translation, atol=1e-12)
            np.testing.assert_allclose(
                pt.J, pin.getFrameJacobian(m, d, fid, pin.LOCAL_WORLD_ALIGNED)[:3], atol=1e-12)
            np.testing.assert_allclose(
                pt.dJdq,
                pin.getFrameClassicalAcceleration(m, d, fid, pin.LOCAL_WORLD_ALIGNED).linear,
                atol=1e-10,
            )


def test_offset_point_terms_by_finite_differences(panda):
    q = np.array([0.3, -0.5, 0.1, -1.9, 0.4, 1.5, -0.2])
    dq = np.array([0.5, 0.2, -0.4, 0.3, 0.6, -0.2, 0.1])
    offset = np.array([0.05, -0.08, 0.12])
    ev = StateEvaluator(panda)
    ev.evaluate(q, dq)
    pt = ev.point("panda_link6", offset)
    m = panda.model
    fid = m.getFrameId("panda_link6")

    def pos(t):
        d = m.createData()
        pin.framesForwardKinematics(m, d, q + dq * t)
        return d.oMf[fid].act(offset)
    h = 1e-4
    np.testing.assert_allclose(pos(0.0), pt.x, atol=1e-12)
    np.testing.assert_allclose((pos(h) - pos(-h)) / (2 * h), pt.J @ dq, atol=1e-7)
    np.testing.assert_allclose((pos(h) - 2 * pos(0.0) + pos(-h)) / h ** 2, pt.dJdq, atol=1e-4)
    # batch evaluation gives the same numbers
    ps = ev.points(["panda_link6", "panda_hand_tcp"], [offset, np.zeros(3)])
    np.testing.assert_allclose(ps.J[0], pt.J)
    np.testing.assert_allclose(ps.x[1], ev.point("panda_hand_tcp").x)


def test_free_position_and_x_star(panda):
    q, dq, h = panda.neutral(), np.full(7, 0.2), 0.15
    ev = StateEvaluator(panda)
    dyn = ev.evaluate(q, dq)
    pt = ev.point(panda.tip_frame)
    xf = pt.free_position(h)
    np.testing.assert_allclose(xf, pt.x + pt.J @ dq * h + pt.dJdq * h * h / 2)
    # eq. 6: x* = x_free - J M^-1 t^2/2 tau_d, i.e. the position with tau = 0
    np.testing.assert_allclose(x_star(pt, h, dyn),
                               xf + pt.J @ np.linalg.solve(dyn.M, -dyn.tau_d) * h * h / 2)


@pytest.mark.parametrize("q, dq", [(np.zeros(6), np.zeros(7)), (np.full(7, np.nan), np.zeros(7)),
                                   (np.zeros(7), np.full(7, np.inf))])
def test_bad_state_raises(panda, q, dq):
    with pytest.raises(StateError):
        StateEvaluator(panda).evaluate(q, dq)


def test_link_boxes(panda):
    boxes = panda.link_boxes()
    names = {b.name for b in boxes}
    assert {"panda_link1_0", "panda_hand_0", "panda_leftfinger_0"} <= names
    finger = next(b for b in boxes if b.name == "panda_leftfinger_0")
    np.testing.assert_allclose(
        sorted(finger.half_extents), sorted([0.011, 0.0075, 0.01]), atol=1e-9
    )
    for b in boxes:
        assert b.corners().shape == (8, 3) and (b.half_extents > 0).all()
    # the link-4 mesh box is ~ 0.19 x 0.18 x 0.17 m (its mesh AABB)
    l4 = next(b for b in boxes if b.name == "panda_link4_0")
    assert 0.05 < l4.half_extents.min() and l4.half_extents.max() < 0.15
    generic = RobotModel.from_urdf(urdf_xml=TWO_LINK_URDF, tip_frame="tip").link_boxes()
    np.testing.assert_allclose(generic[0].half_extents, [0.05, 0.05, 0.25], atol=1e-9)
    np.testing.assert_allclose(generic[0].center, [0, 0, 0.25], atol=1e-9)
    np.testing.assert_allclose(generic[1].half_extents, [0.04, 0.04, 0.2], atol=1e-9)
