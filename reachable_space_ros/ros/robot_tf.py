"""The robot itself as ROS messages: its TF tree from Pinocchio, its URDF, as CDR bytes.

What robot_state_publisher would publish for the robot the node computes on, so a bag or a live
view shows the arm under its polytope:

- ``RobotTf(robot, prefix).tf(q, stamp_ns)``: ``tf2_msgs/TFMessage`` of every moving link
  (relative to its parent link) at the joint positions ``q``; ``.tf_static(stamp_ns)``: the fixed
  links and the tool frame. Links are the URDF BODY frames, rooted at the URDF root link (the
  base frame), each child frame named ``prefix + link``.
- ``robot_description_cdr(urdf)``: the URDF as ``std_msgs/String`` (latched QoS, ``qos.LATCHED``).
- ``urdf_text(config)``: the URDF the node's configuration loads.

Bytes are written with ``ros/cdr.py`` (no message objects: tf2_msgs has no Python package here,
and a /tf at every joint state stays cheap); test/test_robot_tf.py checks them against rosbags.
"""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pinocchio as pin

from reachable_space_ros.app.config import NodeConfig
from reachable_space_ros.core.robot_model import RobotModel, panda_urdf_path

from . import _cdr, topics
from .cdr import CdrWriter

# as a bag (the root namespace) names them (ros/topics.py)
TF_TOPIC = topics.TF_TOPIC
TF_STATIC_TOPIC = topics.TF_STATIC_TOPIC
ROBOT_DESCRIPTION_TOPIC = topics.absolute(topics.ROBOT_DESCRIPTION_TOPIC)
JOINT_STATES_TOPIC = topics.absolute(topics.JOINT_STATES_TOPIC)


@dataclass(frozen=True)
class _Link:
    name: str
    parent: str
    frame_id: int
    parent_id: int
    static: bool


def _self_parented(model: pin.Model, fid: int) -> bool:
    """Whether the frame above `fid` is its own parent (a broken link of a reduced model)."""
    above = model.frames[fid].parentFrame
    return model.frames[above].parentFrame == above and above != 0


def _parent_body(model: pin.Model, fid: int) -> int:
    """Index of the nearest BODY frame above frame `fid` (the root link at worst).

    Follows `parentFrame`; a reduced model can leave a frame whose parentFrame is itself (locked
    joints), then the nearest earlier BODY frame on the same joint is its parent.
    """
    seen, current = {fid}, model.frames[fid].parentFrame
    while True:
        frame = model.frames[current]
        if frame.type == pin.FrameType.BODY or current == 0:
            return current
        if current in seen or frame.parentFrame == current:
            joint = frame.parentJoint
            earlier = [i for i in range(current - 1, 0, -1)
                       if model.frames[i].type == pin.FrameType.BODY
                       and model.frames[i].parentJoint == joint and not _self_parented(model, i)]
            return earlier[0] if earlier else 1
        seen.add(current)
        current = frame.parentFrame


def quaternions(R: np.ndarray) -> np.ndarray:
    """(N, 4) unit quaternions (x, y, z, w) of the (N, 3, 3) rotation matrices ``R``.

    Markley's method as scipy's ``Rotation.from_matrix(R).as_quat()`` computes it, operation
    for operation (the same bits for rotation matrices, without scipy's per-call overhead; in
    C, ros/_cdr.c, built without contracted multiply-adds): the largest of
    (R_00, R_11, R_22, trace) picks the best-conditioned component; that component is
    ``1 - trace + 2 R_ii`` (or ``1 + trace`` for w), the others sums/differences of symmetric
    off-diagonal entries; then the quaternion is normalised.
    """
    R = np.ascontiguousarray(R, "<f8").reshape(-1, 3, 3)
    return np.frombuffer(_cdr.quaternions(R), "<f8").reshape(-1, 4)


class _TfTemplate:
    """A TFMessage's bytes with fixed frame names: only stamps and poses change per message.

    Every member before a pose has a fixed size (the stamp) or fixed contents (the names), so
    the layout is the same for every message; the stamps and the 7 doubles of each transform are
    written into a copy of the template.
    """

    def __init__(self, pairs: list[tuple[str, str]]) -> None:
        w = CdrWriter()
        w.u32(len(pairs))
        stamps, poses = [], []
        for parent, child in pairs:
            w.u32(0)
            stamps.append(w.tell() - 4)
            w.u32(0)
            w.string(parent)
            w.string(child)
            w.f64s(np.zeros(7))
            poses.append(w.tell() - 56)
        self._template = w.data()
        self._stamps = np.array(stamps, np.int64)
        self._poses = np.array(poses, np.int64)

    def fill(self, stamp_ns: int, poses: np.ndarray) -> bytes:
        """The template with every stamp ``stamp_ns`` and the (N, 7) ``poses`` (ros/_cdr.c)."""
        return _cdr.fill(self._template, self._stamps, self._poses, stamp_ns, poses)


class RobotTf:
    """The robot's links (URDF BODY frames) as a TF tree from Pinocchio forward kinematics.

    Each link's transform is relative to its parent link; a link whose transform involves no
    controlled joint is static (/tf_static). The root is the URDF root link (the base frame).
    With ``p`` and ``c`` the parent and child frames, ``i(f)`` the joint a frame is attached to
    and ``F_f`` its constant placement on that joint: ``p_T_c = (oMi[i(p)] F_p)^-1 oMi[i(c)] F_c``.
    """

    def __init__(self, robot: RobotModel, prefix: str = "") -> None:
        self.robot, self.prefix = robot, prefix
        model = robot.model
        self._data = model.createData()
        self._model = model
        self._oMi = self._data.oMi  # its proxy (FK updates it in place): the attribute costs µs
        links = []
        for fid, frame in enumerate(model.frames):
            if frame.type != pin.FrameType.BODY or frame.name == robot.base_frame:
                continue
            parent = _parent_body(model, fid)
            pframe = model.frames[parent]
            links.append(_Link(frame.name, pframe.name, fid, parent,
                               static=frame.parentJoint == pframe.parentJoint))
        self.links = links
        tip = robot.frame_id(robot.tip_frame)
        self._pairs: dict[bool, list[tuple[int, int]]] = {
            static: [(link.parent_id, link.frame_id) for link in links if link.static == static]
            for static in (True, False)}
        if robot.tip_frame not in {link.name for link in links}:
            # The tool frame (a fixed frame, not a link) so Foxglove can show it too.
            self._pairs[True].append((_parent_body(model, tip), tip))
        self._templates: dict[bool, _TfTemplate] = {}
        self._joints: dict[bool, np.ndarray] = {}
        self._placements: dict[bool, tuple[np.ndarray, np.ndarray]] = {}
        self._unique: dict[bool, list[int]] = {}
        self._joint_idx: dict[bool, tuple[np.ndarray, np.ndarray]] = {}
        for static, pairs in self._pairs.items():
            names = [(prefix + model.frames[p].name, prefix + model.frames[c].name)
                     for p, c in pairs]
            self._templates[static] = _TfTemplate(names)
            self._joints[static] = np.array(
                [[model.frames[p].parentJoint, model.frames[c].parentJoint] for p, c in pairs],
                int).reshape(-1, 2)
            unique, inverse = np.unique(self._joints[static], return_inverse=True)
            self._unique[static] = [int(j) for j in unique]
            inverse = inverse.reshape(-1, 2)
            self._joint_idx[static] = (np.ascontiguousarray(inverse[:, 0], np.int64),
                                       np.ascontiguousarray(inverse[:, 1], np.int64))
            self._placements[static] = (
                np.array([model.frames[p].placement.homogeneous for p, _ in pairs]).reshape(
                    -1, 4, 4
                ),
                np.array([model.frames[c].placement.homogeneous for _, c in pairs]).reshape(
                    -1, 4, 4
                ),
            )

    def child_frames(self) -> list[str]:
        """Every frame the TF tree names as a child (links and the tool frame), with prefix."""
        frames = self.robot.model.frames
        return [self.prefix + frames[c].name for static in (True, False)
                for _, c in self._pairs[static]]

    def poses(self, q: np.ndarray, static: bool) -> np.ndarray:
        """(N, 7) translation + quaternion (x, y, z, w) of each parent_T_child at ``q``.

        ``p_T_c = (oMi[i(p)] F_p)^-1 oMi[i(c)] F_c`` (class docstring) in C (ros/_cdr.c
        ``tf_poses``: the 4x4 products, ``R_p^T R_c``, ``R_p^T (t_c - t_p)`` and Markley's
        quaternion in one pass, sums in index order; numpy's stacked matmul runs through BLAS,
        so the last bits may differ from the numpy expression, within 1e-12:
        test/test_ros_robot_tf.py).
        """
        pin.forwardKinematics(self._model, self._data, np.asarray(q, float))
        placements = self._oMi.tolist()  # one call (indexing the vector: ~1.4 us a joint)
        oMi = np.array([placements[j].homogeneous for j in self._unique[static]])
        Fp, Fc = self._placements[static]
        parent_idx, child_idx = self._joint_idx[static]
        return np.frombuffer(_cdr.tf_poses(oMi, parent_idx, child_idx, Fp, Fc),
                             "<f8").reshape(-1, 7)

    def message(self, q: np.ndarray, stamp_ns: int, static: bool) -> bytes:
        """tf2_msgs/TFMessage CDR of the static or the moving links at ``q``."""
        return self._templates[static].fill(stamp_ns, self.poses(q, static))

    def tf(self, q: np.ndarray, stamp_ns: int) -> bytes:
        """/tf: the moving links at ``q``."""
        return self.message(q, stamp_ns, False)

    def tf_static(self, stamp_ns: int = 0) -> bytes:
        """/tf_static: the fixed links and the tool frame (independent of q)."""
        return self.message(self.robot.neutral(), stamp_ns, True)


def urdf_text(config: NodeConfig, urdf_xml: str | None = None) -> str:
    """The URDF the configuration's robot comes from (robot.urdf_path, else the Panda's)."""
    if urdf_xml is not None:
        return urdf_xml
    return Path(urdf_path(config)).read_text()


def urdf_path(config: NodeConfig) -> str:
    """The URDF file of the configuration's robot (robot.urdf_path, a package:// URI resolved;
    else the Panda's)."""
    from reachable_space_ros.core.robot_catalog import resolve_urdf_path

    if config.robot_urdf_path:
        return resolve_urdf_path(config.robot_urdf_path)
    return panda_urdf_path()


def robot_description_cdr(urdf: str) -> bytes:
    """std_msgs/String CDR of the URDF (what robot_state_publisher latches)."""
    w = CdrWriter()
    w.string(urdf)
    return w.data()
