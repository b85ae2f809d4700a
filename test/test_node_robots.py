"""The robot matrix over DDS, kept cheap: one node process for each of a few representative arms
(UR5: a tool0 tip found alone; Kinova: continuous joints; Z1: a frame name used twice; PR2: a
branching URDF with the frame named; Tiago: the same with its torso locked, its value taken from
joint_states), each built from a latched
robot_description and fed joint_states named as its URDF names them. The CLI matrix
(test_robot_matrix.py) covers every arm."""
from __future__ import annotations

import time

import numpy as np
import pytest
from sensor_msgs.msg import JointState
from std_msgs.msg import String

from reachable_space_msgs.msg import ReachablePolytope
from reachable_space_ros.core import ReachableSpaceComputer, RobotModel
from reachable_space_ros.core.robot_catalog import EXAMPLE_ROBOT_DATA, resolve_urdf_path
from reachable_space_ros.core.urdf_source import read_urdf
from reachable_space_ros.ros import qos
from reachable_space_ros.ros.messages import joint_state_msg
from support.node_harness import NodeProcess, RosSide, polytope_problems

WAIT = 30.0
# Five node processes start at once and each builds its model from robot_description: under a
# loaded machine (load 13-16) the first one matched only after more than 30 s.
STARTUP = 120.0
TORSO = 0.25  # Tiago's torso_lift_joint in the joint states [m]; locked at 0 in the URDF's model
ROBOTS = {
    # namespace: (URDF, extra node parameters, expected end effector, locked values to send)
    "ur5": ("ur_description/urdf/ur5_robot.urdf", {}, "tool0", {}),
    "kinova": ("kinova_description/robots/kinova.urdf", {}, "j2s6s200_end_effector", {}),
    "z1": ("z1_description/urdf/z1.urdf", {}, "gripperStator", {}),  # a name used twice
    "pr2": ("pr2_description/urdf/pr2.urdf", {"end_effector_frame": "l_gripper_tool_frame"},
            "l_gripper_tool_frame", {}),  # continuous forearm/wrist rolls, a prismatic torso
    "tiago": ("tiago_description/robots/tiago.urdf",
              {"end_effector_frame": "arm_tool_link", "robot.locked_joints": ["torso_lift_joint"]},
              "arm_tool_link", {"torso_lift_joint": TORSO}),
}


def _path(relative: str) -> str:
    return resolve_urdf_path(f"{EXAMPLE_ROBOT_DATA}/{relative}")


@pytest.fixture(scope="module")
def graph():
    ros = RosSide("robots_test")
    nodes = {}
    try:
        for ns, (urdf, params, _, _) in ROBOTS.items():
            desc = ros.publisher(String, f"/{ns}/robot_description", qos.ROBOT_DESCRIPTION)
            with open(_path(urdf), encoding="utf-8") as fh:
                desc.publish(String(data=fh.read()))
            nodes[ns] = NodeProcess({"robot.use_robot_description": True, **params},
                                    namespace=f"/{ns}")
        yield ros, nodes
    finally:
        for n in nodes.values():
            n.kill()
        ros.close()


def _offline(ns: str) -> tuple[RobotModel, list[str], np.ndarray]:
    """The model the node should build, every movable joint name of the URDF, and the state."""
    urdf, params, tip, locked = ROBOTS[ns]
    robot = RobotModel.from_urdf(_path(urdf), tip_frame=params.get("end_effector_frame"),
                                 locked_joints={k: v for k, v in locked.items()} or None)
    model = read_urdf(_path(urdf)).model
    names = [model.names[j] for j in range(1, model.njoints) if model.joints[j].nv == 1]
    q = dict.fromkeys(names, 0.0)
    q.update(zip(robot.joint_names, robot.working_configuration()))
    q.update(locked)
    return robot, names, np.array([q[n] for n in names])


@pytest.mark.parametrize("ns", list(ROBOTS))
def test_node_publishes_from_robot_description_with_urdf_joint_names(graph, ns) -> None:
    ros, nodes = graph
    robot, names, position = _offline(ns)
    out = ros.collector(ReachablePolytope, f"/{ns}/reachable_space/polytope")
    js = ros.publisher(JointState, f"/{ns}/joint_states")
    ros.wait_matched(js, STARTUP, nodes[ns])
    deadline, stamp = time.monotonic() + WAIT, time.time_ns()
    while not out.messages:
        assert time.monotonic() < deadline, nodes[ns].output()[-3000:]
        stamp += 10_000_000
        js.publish(joint_state_msg(names, list(position), [0.0] * len(names), stamp))
        out.wait_count(1, 0.3)
    msg = out.messages[-1]
    assert msg.status == ReachablePolytope.STATUS_OK, msg.status_message
    assert msg.frame == ROBOTS[ns][2] and polytope_problems(msg) == []
    assert "Traceback" not in nodes[ns].output()
    # the same polytope offline: the node placed the chain where the joint states say
    q = np.array([position[names.index(n)] for n in robot.joint_names])
    expected = ReachableSpaceComputer(robot).compute(q, np.zeros(robot.n))
    got = [msg.current_position.x, msg.current_position.y, msg.current_position.z]
    np.testing.assert_allclose(got, expected.current_position, atol=1e-9)
    assert msg.volume == pytest.approx(expected.volume, rel=0.02)
