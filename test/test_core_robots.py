"""Any arm from its URDF: default chain and tip, grippers, continuous/prismatic joints, missing
limits, floating roots, locked joints, frame look-ups (core/robot_model.py, core/frames.py,
core/urdf_source.py)."""
import numpy as np
import pinocchio as pin
import pytest

from reachable_space_ros.core import (
    ModelError,
    ReachableSpaceComputer,
    RobotModel,
    StateEvaluator,
    Status,
)
from reachable_space_ros.core.frames import find_frame
from reachable_space_ros.core.robot_catalog import EXAMPLE_ROBOT_DATA


def urdf_file(relative: str) -> str:
    return f"{EXAMPLE_ROBOT_DATA}/{relative}"

INERTIAL = """<inertial><origin xyz="0 0 {z}"/><mass value="{m}"/>
      <inertia ixx="{i}" iyy="{i}" izz="{i}" ixy="0" ixz="0" iyz="0"/></inertial>"""


def _link(name: str, m: float = 1.0, z: float = 0.1, i: float = 0.01) -> str:
    return f'<link name="{name}">{INERTIAL.format(z=z, m=m, i=i)}</link>'


def _joint(name, kind, parent, child, z=0.3, axis="0 1 0", limit=True, extra=""):
    lim = ('<limit lower="-2" upper="2" effort="30" velocity="2"/>' if limit is True
           else (limit or ""))
    return (f'<joint name="{name}" type="{kind}"><parent link="{parent}"/><child link="{child}"/>'
            f'<origin xyz="0 0 {z}"/><axis xyz="{axis}"/>{lim}{extra}</joint>')


def arm_xml(*, wrist="revolute", root="", wrist_limit=True, gripper=True, branch=False) -> str:
    """A 5-joint arm: base - j1..j4 - wrist (j5) - tool0, with a two-finger gripper (one mimic)."""
    parts = [_link("world"), _link("base")] if root else [_link("base")]
    if root:
        parts.append(f'<joint name="root" type="{root}"><parent link="world"/>'
                     '<child link="base"/></joint>')
    names = ["base", "l1", "l2", "l3", "l4", "l5"]
    parts += [_link(n) for n in names[1:]]
    axes = ["0 0 1", "0 1 0", "0 1 0", "0 1 0", "0 0 1"]
    for k in range(5):
        kind = wrist if k == 4 else "revolute"
        limit = wrist_limit if k == 4 else True
        if kind == "continuous" and limit is True:
            limit = '<limit effort="10" velocity="3"/>'
        parts.append(_joint(f"j{k + 1}", kind, names[k], names[k + 1], axis=axes[k],
                            limit=limit))
    parts += [_link("tool0", 0.01), '<joint name="tool_fixed" type="fixed"><parent link="l5"/>'
              '<child link="tool0"/><origin xyz="0 0 0.1"/></joint>']
    if gripper:
        parts += [_link("left_finger", 0.05), _link("right_finger", 0.05),
                  _joint("finger_joint_l", "prismatic", "l5", "left_finger", z=0.05,
                         axis="1 0 0", limit='<limit lower="0" upper="0.04" effort="20" '
                         'velocity="0.2"/>'),
                  _joint("finger_joint_r", "prismatic", "l5", "right_finger", z=0.05,
                         axis="-1 0 0", limit='<limit lower="0" upper="0.04" effort="20" '
                         'velocity="0.2"/>', extra='<mimic joint="finger_joint_l"/>')]
    if branch:
        parts += [_link("head"), _joint("head_pan", "revolute", "l1", "head", axis="0 0 1")]
    return '<robot name="arm">' + "".join(parts) + "</robot>"


def test_default_chain_locks_the_gripper_and_picks_tool0() -> None:
    robot = RobotModel.from_urdf(urdf_xml=arm_xml())
    assert robot.joint_names == ("j1", "j2", "j3", "j4", "j5")
    assert robot.tip_frame == "tool0"
    assert any("finger_joint_l" in n for n in robot.notes)


def test_continuous_wrist_is_an_unbounded_revolute_joint_with_the_same_dynamics() -> None:
    cont = RobotModel.from_urdf(urdf_xml=arm_xml(wrist="continuous"))
    rev = RobotModel.from_urdf(urdf_xml=arm_xml())
    assert cont.model.nq == cont.model.nv == cont.n == 5
    assert np.isinf(cont.limits.q_min[4]) and np.isinf(cont.limits.q_max[4])
    assert cont.limits.tau_max[4] == 10.0 and cont.limits.dq_max[4] == 3.0
    q = np.array([0.2, -0.4, 0.7, 0.3, 5.0])  # beyond +-pi on the continuous joint
    dq = np.array([0.1, 0.2, -0.1, 0.3, 1.0])
    a, b = StateEvaluator(cont).evaluate(q, dq), StateEvaluator(rev).evaluate(q, dq)
    np.testing.assert_allclose(a.M, b.M, atol=1e-12)
    np.testing.assert_allclose(a.tau_d, b.tau_d, atol=1e-12)
    # the same as Pinocchio's own continuous joint at (cos, sin)
    native = pin.buildModelFromXML(arm_xml(wrist="continuous"))
    reduced = pin.buildReducedModel(native, [native.getJointId("finger_joint_l"),
                                             native.getJointId("finger_joint_r")],
                                    pin.neutral(native))
    qn = np.concatenate([q[:4], [np.cos(q[4]), np.sin(q[4])]])
    np.testing.assert_allclose(pin.crba(reduced, reduced.createData(), qn), a.M, atol=1e-12)
    poly = ReachableSpaceComputer(cont).compute(q, dq)
    assert poly.status == Status.OK and poly.volume > 0


def test_prismatic_joint_in_the_chain() -> None:
    xml = arm_xml().replace(
        '<joint name="j3" type="revolute"', '<joint name="j3" type="prismatic"'
    )
    robot = RobotModel.from_urdf(urdf_xml=xml)
    assert robot.n == 5 and robot.model.joints[3].shortname().startswith("JointModelP")
    poly = ReachableSpaceComputer(robot).compute(robot.working_configuration(), np.zeros(5))
    assert poly.status == Status.OK


def test_missing_limits_name_the_joints_or_come_from_overrides() -> None:
    xml = arm_xml(wrist="continuous", wrist_limit=None)
    with pytest.raises(ModelError, match=r"no effort limit .* j5: give them in effort_limits"):
        RobotModel.from_urdf(urdf_xml=xml)
    with pytest.raises(ModelError, match=r"no velocity limit .* j5"):
        RobotModel.from_urdf(urdf_xml=xml, effort_limits={"j5": 12.0})
    robot = RobotModel.from_urdf(urdf_xml=xml, effort_limits={"j5": 12.0, "j1": 50.0},
                                 velocity_limits={"j5": 4.0})
    assert robot.limits.tau_max[4] == 12.0 and robot.limits.tau_max[0] == 50.0
    assert robot.limits.dq_min[4] == -4.0
    with pytest.raises(ModelError, match="not a controlled joint"):
        RobotModel.from_urdf(urdf_xml=arm_xml(), effort_limits={"nope": 1.0})
    with pytest.raises(ModelError, match="> 0"):
        RobotModel.from_urdf(urdf_xml=arm_xml(), velocity_limits={"j1": -1.0})


def test_branching_needs_the_frame_and_lists_candidate_tips() -> None:
    with pytest.raises(ModelError) as err:
        RobotModel.from_urdf(urdf_xml=arm_xml(branch=True))
    message = str(err.value)
    assert "\n" not in message and "tool0 (5 joints)" in message and "head (2 joints)" in message
    robot = RobotModel.from_urdf(urdf_xml=arm_xml(branch=True), tip_frame="tool0")
    assert robot.joint_names == ("j1", "j2", "j3", "j4", "j5")


@pytest.mark.parametrize("root, nq", [("floating", 7), ("planar", 4)])
def test_floating_and_planar_roots_are_locked_at_the_given_state(root, nq) -> None:
    xml = arm_xml(root=root)
    robot = RobotModel.from_urdf(urdf_xml=xml, tip_frame="tool0")
    assert robot.joint_names == ("j1", "j2", "j3", "j4", "j5")
    state = [0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0] if nq == 7 else [0.5, 0.0, 1.0, 0.0]
    raised = RobotModel.from_urdf(urdf_xml=xml, tip_frame="tool0", locked_joints={"root": state})
    q = np.zeros(5)
    a = StateEvaluator(robot)
    a.evaluate(q, q)
    b = StateEvaluator(raised)
    b.evaluate(q, q)
    shift = [0, 0, 1.0] if nq == 7 else [0.5, 0.0, 0.0]  # planar: x y (cos, sin) in its plane
    np.testing.assert_allclose(b.point("tool0").x - a.point("tool0").x, shift, atol=1e-12)
    with pytest.raises(ModelError, match=f"needs {nq} finite value"):
        RobotModel.from_urdf(urdf_xml=xml, tip_frame="tool0", locked_joints={"root": [1.0]})


def test_locked_joints_on_the_path_follow_given_values() -> None:
    robot = RobotModel.from_urdf(urdf_xml=arm_xml(), locked_joints=["j2"], tip_frame="tool0")
    assert robot.joint_names == ("j1", "j3", "j4", "j5")
    assert robot.locked_joint_names() == ("j2",) and robot.locked_values() == {"j2": 0.0}
    bent = robot.with_locked_values({"j2": 0.5})
    assert bent.locked_values() == {"j2": 0.5} and bent.joint_names == robot.joint_names
    direct = RobotModel.from_urdf(urdf_xml=arm_xml(), locked_joints={"j2": 0.5},
                                  tip_frame="tool0")
    q = np.array([0.1, 0.2, 0.3, 0.4])
    e1, e2 = StateEvaluator(bent), StateEvaluator(direct)
    e1.evaluate(q, q)
    e2.evaluate(q, q)
    np.testing.assert_allclose(e1.point("tool0").x, e2.point("tool0").x, atol=1e-12)
    with pytest.raises(ModelError, match="not locked"):
        robot.with_locked_values({"j1": 0.1})


def test_frame_lookup_prefers_the_link_and_lists_close_matches() -> None:
    robot = RobotModel.from_urdf(urdf_file("so_arm_description/urdf/so100.urdf"))
    match = find_frame(robot.model, "gripper")  # a link and a joint named "gripper"
    assert robot.model.frames[match.index].type == pin.FrameType.BODY
    assert "using the link (BODY) frame" in match.note
    with pytest.raises(ModelError, match=r"frame 'grippr' not in the model; close matches: "
                                         r"gripper"):
        robot.frame_id("grippr")
    with pytest.raises(ModelError, match=r"close matches: .*tool0"):
        RobotModel.from_urdf(urdf_xml=arm_xml(), tip_frame="tool")


def test_the_panda_keeps_its_tcp_whichever_way_it_is_built() -> None:
    from reachable_space_ros.core.robot_model import panda_urdf_path
    assert RobotModel.from_urdf(panda_urdf_path()).tip_frame == "panda_hand_tcp"
    assert RobotModel.panda().tip_frame == "panda_hand_tcp"


def test_working_configuration_leaves_a_singular_mid_range_pose() -> None:
    kinova = RobotModel.from_urdf(urdf_file("kinova_description/robots/kinova.urdf"))
    q = kinova.working_configuration()
    assert (q >= kinova.limits.q_min).all() and (q <= kinova.limits.q_max).all()
    fid = kinova.frame_id(kinova.tip_frame)
    for pose, singular in ((kinova.neutral(), True), (q, False)):
        J = pin.computeFrameJacobian(kinova.model, kinova.model.createData(), pose, fid,
                                     pin.LOCAL_WORLD_ALIGNED)[:3]
        s = np.linalg.svd(J, compute_uv=False)
        assert (s[-1] < 0.05 * s[0]) == singular
    panda = RobotModel.panda()  # well conditioned at mid-range: unchanged
    assert np.array_equal(panda.working_configuration(), panda.neutral())


def test_node_config_locks_a_floating_root_at_the_given_pose(tmp_path) -> None:
    from reachable_space_ros.app.config import NodeConfig
    from reachable_space_ros.app.engine import ReachableSpaceEngine
    urdf = tmp_path / "arm.urdf"
    urdf.write_text(arm_xml(root="floating"))
    config = NodeConfig().with_params({
        "robot.urdf_path": str(urdf), "end_effector_frame": "tool0",
        "robot.locked_joints": ["root:0.0,0.0,1.0,0.0,0.0,0.0,1.0", "j2:0.5"]})
    assert config.locked_joints() == {"root": (0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0), "j2": 0.5}
    engine = ReachableSpaceEngine(config, warm_up=False)
    direct = RobotModel.from_urdf(str(urdf), tip_frame="tool0", locked_joints={
        "root": [0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0], "j2": 0.5})
    assert engine.robot.joint_names == direct.joint_names == ("j1", "j3", "j4", "j5")
    q = np.array([0.1, 0.2, 0.3, 0.4])
    got = engine.compute(q, np.zeros(4), 0).ee
    want = ReachableSpaceComputer(direct).compute(q, np.zeros(4))
    np.testing.assert_allclose(got.current_position, want.current_position, atol=1e-12)
    assert got.current_position[2] > 1.0  # the root raised by 1 m
