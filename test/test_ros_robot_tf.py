"""ros/robot_tf.py: the robot's TF as CDR, checked against rosbags' encoder and Pinocchio."""
from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pinocchio as pin

from reachable_space_ros.bag.typestore import ROBOT_DESCRIPTION_TYPE, TF_TYPE, typestore
from reachable_space_ros.core.robot_model import RobotModel, panda_urdf_path
from reachable_space_ros.ros.robot_tf import RobotTf, robot_description_cdr


def _random_q(robot: RobotModel, rng: np.random.Generator) -> np.ndarray:
    lo, hi = robot.limits.q_min, robot.limits.q_max
    return lo + (hi - lo) * rng.random(robot.n)


def test_tf_bytes_are_rosbags_bytes_and_match_pinocchio() -> None:
    robot = RobotModel.panda()
    tree = RobotTf(robot, prefix="left/")
    store = typestore()
    model, data = robot.model, robot.model.createData()
    rng = np.random.default_rng(0)
    for _ in range(20):
        q = _random_q(robot, rng)
        pin.framesForwardKinematics(model, data, q)
        for static in (False, True):
            raw = tree.message(q, 1_700_000_000_123_456_789, static)
            msg = store.deserialize_cdr(raw, TF_TYPE)
            assert store.serialize_cdr(msg, TF_TYPE) == raw  # byte for byte, padding included
            for t in msg.transforms:
                assert (t.header.stamp.sec, t.header.stamp.nanosec) == (1_700_000_000, 123_456_789)
                parent = data.oMf[model.getFrameId(t.header.frame_id.removeprefix("left/"))]
                child = data.oMf[model.getFrameId(t.child_frame_id.removeprefix("left/"))]
                want = parent.actInv(child)
                r, p = t.transform.rotation, t.transform.translation
                got = pin.XYZQUATToSE3(np.array([p.x, p.y, p.z, r.x, r.y, r.z, r.w]))
                np.testing.assert_allclose(got.homogeneous, want.homogeneous, atol=1e-12)


def test_tf_tree_covers_every_urdf_link_and_robot_description_round_trips() -> None:
    robot = RobotModel.panda()
    tree = RobotTf(robot)
    urdf = Path(panda_urdf_path()).read_text()
    links = set(re.findall(r'<link\s+name="([^"]+)"', urdf))
    children = set(tree.child_frames())
    assert links - children == {robot.base_frame}  # the root: everything hangs from it
    moving = {link.name for link in tree.links if not link.static}
    assert moving == {f"panda_link{i}" for i in range(1, 8)}
    decoded = typestore().deserialize_cdr(robot_description_cdr(urdf), ROBOT_DESCRIPTION_TYPE)
    assert decoded.data == urdf


def test_quaternions_are_scipys_bit_for_bit() -> None:
    from scipy.spatial.transform import Rotation

    from reachable_space_ros.ros.robot_tf import quaternions

    R = Rotation.random(5000, rng=3).as_matrix()
    R = np.concatenate([R, np.eye(3)[None], np.diag([1.0, -1, -1])[None],
                        np.diag([-1.0, 1, -1])[None], np.diag([-1.0, -1, 1])[None]])
    np.testing.assert_array_equal(quaternions(R), Rotation.from_matrix(R).as_quat())


def _numpy_poses(tree: RobotTf, q: np.ndarray, static: bool) -> np.ndarray:
    """The numpy expression ros/_cdr.c tf_poses replaced (stacked matmul, einsum)."""
    from reachable_space_ros.ros.robot_tf import quaternions

    model, data = tree.robot.model, tree.robot.model.createData()
    pin.forwardKinematics(model, data, q)
    oMi = np.array([data.oMi[j].homogeneous for j in tree._unique[static]])
    Fp, Fc = tree._placements[static]
    parent, child = tree._joint_idx[static]
    Tp, Tc = oMi[parent] @ Fp, oMi[child] @ Fc
    Rp_T = np.transpose(Tp[:, :3, :3], (0, 2, 1))
    t = np.einsum("nij,nj->ni", Rp_T, Tc[:, :3, 3] - Tp[:, :3, 3])
    return np.concatenate([t, quaternions(Rp_T @ Tc[:, :3, :3])], axis=1)


def test_c_poses_equal_the_numpy_expression_within_1e_12() -> None:
    """/tf's poses in C (sums in index order) differ from numpy's BLAS products in the last
    bits only: translations within 1e-12, quaternions within 1e-12 up to their sign (q and -q
    are the same rotation; Markley's method picks its branch by the largest of four numbers,
    which two products rounded differently can order differently when two of them tie)."""
    robot = RobotModel.panda()
    tree = RobotTf(robot)
    rng = np.random.default_rng(1)
    worst = 0.0
    for _ in range(200):
        q = _random_q(robot, rng)
        for static in (False, True):
            got, want = tree.poses(q, static), _numpy_poses(tree, q, static)
            assert got.shape == want.shape == (len(tree._pairs[static]), 7)
            quat = np.minimum(np.abs(got[:, 3:] - want[:, 3:]).max(axis=1),
                              np.abs(got[:, 3:] + want[:, 3:]).max(axis=1))
            worst = max(worst, float(np.abs(got[:, :3] - want[:, :3]).max()),
                        float(quat.max()))
    assert worst <= 1e-12
