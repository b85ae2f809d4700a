"""Robot model: a URDF reduced to its controlled joints, with limits, payload and link boxes.

The model is a Pinocchio model whose configuration is exactly the controlled joints (nq == nv ==
n):
every other joint (the Panda's fingers, or any joint the user locks) is frozen with
`pin.buildReducedModel`. The payload of §2.1 is added to the inertia of the joint that carries its
frame, so it changes M, C and g consistently (eq. 1).
"""
from __future__ import annotations

import dataclasses
import os
import re
from collections import Counter
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from functools import cached_property

import numpy as np
import pinocchio as pin

from .errors import ModelError
from .frames import close_names, find_frame, frame_index
from .robot_catalog import EXAMPLE_ROBOT_DATA, resolve_urdf_path, share_directories
from .urdf_source import UrdfSource, read_urdf

__all__ = [
    "ModelError",
    "Payload",
    "JointLimits",
    "LinkBox",
    "RobotModel",
    "panda_urdf_path",
    "PANDA_TIP_FRAME",
]

PANDA_TIP_FRAME = "panda_hand_tcp"
_PANDA_RELATIVE = "panda_description/urdf/panda.urdf"


def _vec(value, n: int, name: str) -> np.ndarray:
    """`value` as a float (n,) array (a scalar is broadcast); ModelError otherwise."""
    arr = np.asarray(value, dtype=float)
    if arr.ndim == 0:
        arr = np.full(n, float(arr))
    if arr.shape != (n,):
        raise ModelError(f"{name} must have {n} entries, got shape {arr.shape}")
    if np.isnan(arr).any():
        raise ModelError(f"{name} contains NaN")
    arr.setflags(write=False)
    return arr


@dataclass(frozen=True)
class Payload:
    """A rigid object carried by the robot (§2.1).

    `com` (m) and `inertia` (kg m², about the centre of mass) are expressed in `frame`
    (None: the robot's tip frame).
    """

    mass: float
    com: Sequence[float] | np.ndarray = (0.0, 0.0, 0.0)
    inertia: np.ndarray = field(default_factory=lambda: np.zeros((3, 3)))
    frame: str | None = None

    def __post_init__(self) -> None:
        mass = float(self.mass)
        if not np.isfinite(mass) or mass < 0.0:
            raise ModelError(f"payload mass must be finite and >= 0, got {self.mass}")
        com = np.asarray(self.com, dtype=float)
        if com.shape != (3,) or not np.isfinite(com).all():
            raise ModelError(f"payload com must be 3 finite numbers, got {self.com}")
        inertia = np.asarray(self.inertia, dtype=float)
        if inertia.shape != (3, 3) or not np.isfinite(inertia).all():
            raise ModelError("payload inertia must be a finite 3x3 matrix")
        if not np.allclose(inertia, inertia.T, atol=1e-12):
            raise ModelError("payload inertia must be symmetric")
        if np.linalg.eigvalsh(inertia).min() < -1e-12:
            raise ModelError("payload inertia must be positive semi-definite")
        com.setflags(write=False)
        inertia.setflags(write=False)
        object.__setattr__(self, "mass", mass)
        object.__setattr__(self, "com", com)
        object.__setattr__(self, "inertia", inertia)


@dataclass(frozen=True)
class JointLimits:
    """Hardware limits of eq. 2 for the n controlled joints, as read-only (n,) arrays."""

    q_min: np.ndarray
    q_max: np.ndarray
    dq_min: np.ndarray
    dq_max: np.ndarray
    tau_min: np.ndarray
    tau_max: np.ndarray

    def __post_init__(self) -> None:
        n = np.asarray(self.q_min).size
        for name in ("q_min", "q_max", "dq_min", "dq_max", "tau_min", "tau_max"):
            object.__setattr__(self, name, _vec(getattr(self, name), n, name))
        for lo, hi in (("q_min", "q_max"), ("dq_min", "dq_max"), ("tau_min", "tau_max")):
            bad = np.flatnonzero(getattr(self, lo) > getattr(self, hi))
            if bad.size:
                raise ModelError(f"{lo} > {hi} for joint index {int(bad[0])}")
        if not (np.isfinite(self.tau_min).all() and np.isfinite(self.tau_max).all()):
            raise ModelError("torque limits must be finite (the polytope would be unbounded)")
        if np.any(self.dq_min > 0) or np.any(self.dq_max < 0):
            raise ModelError("velocity limits must contain zero (dq_min <= 0 <= dq_max)")

    @property
    def n(self) -> int:
        """Number of joints."""
        return int(self.q_min.size)

    @cached_property
    def bounds_lists(self) -> tuple[list[float], list[float], list[float], list[float]]:
        """(q_min, q_max, dq_min, dq_max) as lists of Python floats, computed once per limits
        (the joint-state check compares a few joints as floats, cheaper than numpy calls).
        Callers must not modify the lists.
        """
        return (self.q_min.tolist(), self.q_max.tolist(), self.dq_min.tolist(),
                self.dq_max.tolist())

    @cached_property
    def torque_box(self) -> tuple[np.ndarray, np.ndarray]:
        """(tau_mid, tau_rad) = 0.5 (tau_max + tau_min), 0.5 (tau_max - tau_min): the torque
        box of eq. 2 as centre and radius, read-only (n,) arrays computed once per limits.
        """
        mid = 0.5 * (self.tau_max + self.tau_min)
        rad = 0.5 * (self.tau_max - self.tau_min)
        mid.flags.writeable = rad.flags.writeable = False
        return mid, rad

    @cached_property
    def stacked(self) -> np.ndarray:
        """(6, n) read-only rows q_min, q_max, dq_min, dq_max, tau_min, tau_max, computed once
        per limits (core/_terms.c's constraints take them in one array).
        """
        rows = np.ascontiguousarray(np.vstack([self.q_min, self.q_max, self.dq_min, self.dq_max,
                                               self.tau_min, self.tau_max]), dtype=float)
        rows.flags.writeable = False
        return rows

    def replace(self, **overrides) -> JointLimits:
        """A copy with some fields overridden (scalars broadcast to every joint)."""
        unknown = set(overrides) - {f.name for f in dataclasses.fields(self)}
        if unknown:
            raise ModelError(f"unknown limit field(s): {sorted(unknown)}")
        values = {f.name: getattr(self, f.name) for f in dataclasses.fields(self)}
        for key, value in overrides.items():
            values[key] = _vec(value, self.n, key)
        return JointLimits(**values)


@dataclass(frozen=True)
class LinkBox:
    """A box attached to a frame: `center` and `half_extents` in the box's own axes, which are
    rotated by `rotation` (3x3) from the frame's axes. Used as the link geometry L_i of eq. 12.
    """

    name: str
    frame: str
    center: np.ndarray
    half_extents: np.ndarray
    rotation: np.ndarray = field(default_factory=lambda: np.eye(3))

    def __post_init__(self) -> None:
        c = np.asarray(self.center, dtype=float).reshape(3)
        h = np.asarray(self.half_extents, dtype=float).reshape(3)
        r = np.asarray(self.rotation, dtype=float).reshape(3, 3)
        if not (np.isfinite(c).all() and np.isfinite(h).all() and np.isfinite(r).all()):
            raise ModelError(f"link box {self.name!r} has non-finite values")
        if (h < 0).any():
            raise ModelError(f"link box {self.name!r} has negative half extents")
        object.__setattr__(self, "center", c)
        object.__setattr__(self, "half_extents", h)
        object.__setattr__(self, "rotation", r)

    def corners(self) -> np.ndarray:
        """The 8 vertices (8, 3) in the frame's coordinates."""
        signs = np.array(
            [[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)], float
        )
        return self.center + (signs * self.half_extents) @ self.rotation.T


def panda_urdf_path() -> str:
    """The Panda URDF shipped by example-robot-data (found in the Python environment)."""
    try:
        return resolve_urdf_path(f"{EXAMPLE_ROBOT_DATA}/{_PANDA_RELATIVE}")
    except ModelError:
        raise ModelError("example-robot-data Panda URDF not found; pass urdf_path explicitly"
                         ) from None


def _package_dirs(urdf_path: str | None) -> list[str]:
    """Directories under which `package://` mesh URIs are resolved."""
    dirs = []
    if urdf_path:
        # <share>/example-robot-data/robots/<robot>/urdf/x.urdf -> <share>; generic: walk up.
        d = os.path.dirname(os.path.abspath(urdf_path))
        for _ in range(5):
            dirs.append(d)
            d = os.path.dirname(d)
    dirs += share_directories()
    return [d for d in dirs if os.path.isdir(d)]


def _root_link_name(model: pin.Model) -> str:
    for frame in model.frames:
        if frame.parentJoint == 0 and frame.type == pin.FrameType.BODY:
            return frame.name
    return model.frames[0].name


def _chain_joints(model: pin.Model, frame_id: int) -> list[int]:
    """Movable joints on the chain from the root to `frame_id`, root first."""
    joint = model.frames[frame_id].parentJoint
    chain = []
    while joint > 0:
        if model.joints[joint].nv > 0:
            chain.append(joint)
        joint = model.parents[joint]
    return chain[::-1]


# Joint-name words of a gripper or a hand (locked by default when their whole subtree is one).
_GRIPPER_WORDS = frozenset((
    "gripper", "finger", "fingertip", "jaw", "knuckle", "thumb", "hand", "claw", "pinky",
    "index", "middle", "ring", "little", "mrl", "palm"))


def _words(name: str) -> set[str]:
    """Lower-case words of a name: split at non-letters and camelCase humps."""
    return {w.lower() for w in re.findall(r"[A-Z]?[a-z]+|[A-Z]+(?![a-z])", name)}


# Tip-frame preference on the chain's last body: the first class with a match wins.
_TIP_CLASSES = (re.compile(r"tcp", re.I), re.compile(r"(^|_)tool0$", re.I),
                re.compile(r"tool", re.I),
                re.compile(r"end_?effector|(^|_)eef?(_|$)|ee_link|grasp", re.I),
                re.compile(r"flange", re.I), re.compile(r"gripper|hand", re.I))
_LINK_FRAMES = (pin.FrameType.BODY, pin.FrameType.OP_FRAME)


@dataclass(frozen=True)
class _Chain:
    """The controlled chain chosen from a URDF: its tip frame and joint indices (full model)."""

    tip_frame: str
    joints: tuple[int, ...]
    notes: tuple[str, ...] = ()


def _is_one_dof(model: pin.Model, jid: int) -> bool:
    return model.joints[jid].nq == 1 and model.joints[jid].nv == 1


def _children(model: pin.Model) -> dict[int, list[int]]:
    kids: dict[int, list[int]] = {j: [] for j in range(model.njoints)}
    for j in range(1, model.njoints):
        kids[model.parents[j]].append(j)
    return kids


def _gripper_joints(model: pin.Model, mimic: Iterable[str]) -> set[int]:
    """Mimic joints, and the joints of a gripper hanging off the arm: named like a
    finger/jaw/gripper/hand, with a subtree of such joints only and a movable arm joint above.
    """
    kids = _children(model)
    named = {j for j in range(1, model.njoints) if _words(model.names[j]) & _GRIPPER_WORDS}

    def closed(j: int) -> bool:
        return j in named and all(closed(k) for k in kids[j])

    def on_arm(j: int) -> bool:
        a = model.parents[j]
        while a > 0:
            if a not in named and model.joints[a].nv > 0:
                return True
            a = model.parents[a]
        return False
    out = {model.getJointId(n) for n in mimic if model.existJointName(n)}
    out |= {j for j in named if closed(j) and on_arm(j)}
    return out


def _frame_depth(model: pin.Model, fid: int) -> int:
    depth = 0
    while fid > 0 and depth < len(model.frames):
        fid, depth = model.frames[fid].parentFrame, depth + 1
    return depth


def _tip_of(model: pin.Model, jid: int) -> str:
    """The preferred tip frame on joint `jid`'s body: a TCP/tool frame, else the deepest link."""
    frames = [i for i, f in enumerate(model.frames)
              if f.parentJoint == jid and f.type in _LINK_FRAMES]
    if not frames:
        return model.names[jid]
    for pattern in _TIP_CLASSES:
        hits = [i for i in frames if pattern.search(model.frames[i].name)]
        if hits:
            frames = hits
            break
    best = max(frames, key=lambda i: (_frame_depth(model, i), -i))
    return model.frames[best].name


def _default_chain(model: pin.Model, excluded: set[int], grippers: set[int]) -> _Chain:
    """The URDF's one serial chain of free 1-dof joints, tipped by its preferred tip frame.

    ModelError listing one candidate tip per branch when the free joints form a tree.
    """
    free = [j for j in range(1, model.njoints)
            if _is_one_dof(model, j) and j not in excluded and j not in grippers]
    if not free:
        raise ModelError("the URDF has no movable 1-dof joint to control")
    has_free_below: set[int] = set()
    for j in free:
        a = model.parents[j]
        while a > 0:
            has_free_below.add(a)
            a = model.parents[a]
    leaves = [j for j in free if j not in has_free_below]

    def length(j: int) -> int:
        return sum(1 for k in _chain_joints(model, _joint_frame(model, j)) if k in free)
    if len(leaves) > 1:
        leaves.sort(key=lambda j: (-length(j), j))
        tips = [f"{_tip_of(model, j)} ({length(j)} joints)" for j in leaves]
        shown = ", ".join(tips[:8]) + (f", ... ({len(tips) - 8} more)" if len(tips) > 8 else "")
        raise ModelError(f"the URDF branches into {len(leaves)} chains: name the end-effector "
                         f"frame (tip_frame / end_effector_frame / --tip-frame), e.g. {shown}")
    leaf = leaves[0]
    joints = tuple(j for j in _chain_joints(model, _joint_frame(model, leaf)) if j in free)
    tip = _tip_of(model, leaf)
    notes = [f"end effector: {tip!r} (the tip of the URDF's chain)"]
    if grippers:
        notes.append(
            "locked gripper joints: " + ", ".join(model.names[j] for j in sorted(grippers))
        )
    return _Chain(tip, joints, tuple(notes))


def _joint_frame(model: pin.Model, jid: int) -> int:
    for i, f in enumerate(model.frames):
        if f.parentJoint == jid and f.type == pin.FrameType.JOINT:
            return i
    return next(i for i, f in enumerate(model.frames) if f.parentJoint == jid)


def _named_chain(model: pin.Model, tip_frame: str, excluded: set[int]) -> _Chain:
    """The free 1-dof joints between the root and `tip_frame` (ModelError if unknown/fixed)."""
    match = find_frame(model, tip_frame, "end-effector frame", "the URDF")
    joints = tuple(j for j in _chain_joints(model, match.index)
                   if _is_one_dof(model, j) and j not in excluded)
    if not joints:
        raise ModelError(f"no movable joint between the base and {tip_frame!r}")
    return _Chain(tip_frame, joints, (match.note,) if match.note else ())


def _listed_chain(model: pin.Model, tip_frame: str, joint_names: Sequence[str],
                  locked: Mapping[str, object]) -> _Chain:
    """The joints the caller named (movable, not locked), in the given order."""
    note = find_frame(model, tip_frame, "end-effector frame", "the URDF").note
    joints = []
    for name in joint_names:
        if not model.existJointName(name):
            if any(f.name == name for f in model.frames):  # fixed joints survive as frames
                raise ModelError(f"joint {name!r} is fixed, not movable")
            close = close_names(name, model.names[1:])
            raise ModelError(f"joint {name!r} not in the URDF"
                             + (f"; close matches: {', '.join(close)}" if close else ""))
        jid = model.getJointId(name)
        if model.joints[jid].nv == 0:
            raise ModelError(f"joint {name!r} is not movable")
        if name in locked:
            raise ModelError(f"joint {name!r} is both controlled and locked")
        if not _is_one_dof(model, jid):
            raise ModelError(f"joint {name!r} has {model.joints[jid].nv} degrees of freedom; "
                             "only 1-dof revolute, continuous or prismatic joints can be "
                             "controlled (it is locked otherwise)")
        joints.append(jid)
    if not joints:
        raise ModelError("joint_names is empty")
    return _Chain(tip_frame, tuple(joints), (note,) if note else ())


def _select_chain(source: UrdfSource, tip_frame: str | None,
                  joint_names: Sequence[str] | None, locked: Mapping[str, object]) -> _Chain:
    """Step 2 of `from_urdf`: which joints are controlled and which frame is the tip.

    Locked joints, mimic joints and joints of more than one dof (floating, planar, spherical
    roots) are never chosen; with no tip frame, gripper joints are locked too and the URDF
    must hold one serial chain.
    """
    model = source.model
    excluded = {model.getJointId(n) for n in locked}
    excluded |= {model.getJointId(n) for n in source.mimic if model.existJointName(n)}
    if joint_names is not None:
        if tip_frame is None:
            tip_frame = _tip_of(model, model.getJointId(joint_names[-1])) if joint_names and \
                model.existJointName(joint_names[-1]) else model.frames[-1].name
        return _listed_chain(model, tip_frame, joint_names, locked)
    if tip_frame is not None:
        return _named_chain(model, tip_frame, excluded)
    return _default_chain(model, excluded, _gripper_joints(model, source.mimic))


def _locked_values(model: pin.Model, locked_joints) -> dict[str, object]:
    """Step 1: the caller's locked joints as name -> value (None: neutral), names checked."""
    values = dict(locked_joints) if isinstance(locked_joints, Mapping) else {
        name: None for name in (locked_joints or ())}
    for name in values:
        if not model.existJointName(name):
            close = close_names(name, model.names[1:])
            raise ModelError(f"locked joint {name!r} not in the URDF"
                             + (f"; close matches: {', '.join(close)}" if close else ""))
    return values


def _reference_configuration(model: pin.Model, locked: Mapping[str, object]) -> np.ndarray:
    """Step 3: the configuration locked joints are frozen at (neutral unless a value is given;
    a floating/planar root takes its nq numbers, e.g. x y z qx qy qz qw).
    """
    q_ref = pin.neutral(model)
    for name, value in locked.items():
        if value is None:
            continue
        jm = model.joints[model.getJointId(name)]
        arr = np.atleast_1d(np.asarray(value, dtype=float))
        if arr.size != jm.nq or not np.isfinite(arr).all():
            raise ModelError(f"locked joint {name!r} needs {jm.nq} finite value(s), got {value!r}")
        q_ref[jm.idx_q:jm.idx_q + jm.nq] = arr
    return q_ref


def _reduce(model: pin.Model, joints: Sequence[int], q_ref: np.ndarray) -> pin.Model:
    """Step 4: freeze every joint but `joints` at `q_ref` (pin.buildReducedModel).

    Pinocchio looks frames up by name there and fails when two share one (SO-100's ``gripper``
    link and joint, Z1's ``gripperStator``): all but the joint frame of such a name are renamed for
    the call and given their name back afterwards.
    """
    to_lock = [j for j in range(1, model.njoints) if j not in joints]
    if not to_lock:
        return pin.Model(model)
    model = pin.Model(model)
    counts = Counter(f.name for f in model.frames)
    renamed = {}
    for i, frame in enumerate(model.frames):
        if counts[frame.name] > 1 and frame.type != pin.FrameType.JOINT:
            renamed[f"{frame.name}\x00frame{i}"] = frame.name
            model.frames[i].name = f"{frame.name}\x00frame{i}"
    reduced = pin.buildReducedModel(model, to_lock, q_ref)
    for i, frame in enumerate(reduced.frames):
        if frame.name in renamed:
            reduced.frames[i].name = renamed[frame.name]
    if reduced.nq != reduced.nv or reduced.nv != len(joints):
        raise ModelError("reduced model is not a chain of 1-dof joints")
    return reduced


def _named_values(values: Mapping[str, float] | None, names: Sequence[str],
                  what: str) -> dict[int, float]:
    out: dict[int, float] = {}
    for name, value in dict(values or {}).items():
        if name not in names:
            raise ModelError(f"{what}: {name!r} is not a controlled joint "
                             f"(controlled: {', '.join(names)})")
        v = float(value)
        if not (np.isfinite(v) and v > 0.0):
            raise ModelError(f"{what}: {name!r} must be a finite number > 0, got {value!r}")
        out[names.index(name)] = v
    return out


def _joint_limits(reduced: pin.Model, names: Sequence[str], limits, effort_limits,
                  velocity_limits) -> JointLimits:
    """Step 5: the URDF's limits (continuous joints unbounded), with per-joint effort/velocity
    overrides; ModelError naming the controlled joints that still have none.
    """
    effort = np.array(reduced.effortLimit, dtype=float)
    velocity = np.array(reduced.velocityLimit, dtype=float)
    for k, v in _named_values(effort_limits, names, "effort_limits").items():
        effort[k] = v
    for k, v in _named_values(velocity_limits, names, "velocity_limits").items():
        velocity[k] = v
    for arr, label, key in ((effort, "effort", "effort_limits"),
                            (velocity, "velocity", "velocity_limits")):
        missing = [names[k] for k in np.flatnonzero(~(arr > 0.0)).tolist()]
        if missing and not isinstance(limits, JointLimits):
            raise ModelError(
                f"no {label} limit in the URDF for joint(s) {', '.join(missing)}: give them in "
                f"{key} (node: robot.{key} ['joint:value', ...]; CLI: "
                f"--{label}-limit joint=value)")
    urdf_limits = JointLimits(
        q_min=reduced.lowerPositionLimit, q_max=reduced.upperPositionLimit,
        dq_min=-velocity, dq_max=velocity, tau_min=-effort, tau_max=effort)
    if isinstance(limits, JointLimits):
        if limits.n != len(names):
            raise ModelError(f"limits are for {limits.n} joints, the model has {len(names)}")
        return limits
    return urdf_limits.replace(**dict(limits or {}))


@dataclass(frozen=True)
class _Build:
    """Everything `from_urdf` was given, to rebuild the chain with other locked values."""

    source: UrdfSource
    chain: _Chain
    locked: Mapping[str, object]
    limits: JointLimits | Mapping[str, object] | None
    effort_limits: Mapping[str, float] | None
    velocity_limits: Mapping[str, float] | None


class RobotModel:
    """A URDF robot reduced to its n controlled joints (see `from_urdf`)."""

    def __init__(
        self,
        model: pin.Model,
        *,
        joint_names: tuple[str, ...],
        base_frame: str,
        tip_frame: str,
        limits: JointLimits,
        payload: Payload | None,
        bare_model: pin.Model,
        geometry_source: tuple[str | None, str | None, pin.Model] | None = None,
        name: str = "robot",
        build: _Build | None = None,
        notes: tuple[str, ...] = (),
    ) -> None:
        self.model = model
        self.data = model.createData()
        self.joint_names = joint_names
        self.base_frame = base_frame
        self.tip_frame = tip_frame
        self.limits = limits
        self.payload = payload
        self.name = name
        self.notes = notes  # what the defaults chose (tip, locked grippers, ambiguous names)
        self._bare_model = bare_model  # without payload: `with_payload` replaces, never stacks
        self._geometry_source = geometry_source
        self._build = build
        self._boxes: tuple[LinkBox, ...] | None = None

    # -- construction ---------------------------------------------------------------------
    @classmethod
    def from_urdf(
        cls,
        urdf_path: str | None = None,
        *,
        urdf_xml: str | None = None,
        tip_frame: str | None = None,
        joint_names: Sequence[str] | None = None,
        locked_joints: Iterable[str] | Mapping[str, object] | None = None,
        limits: JointLimits | Mapping[str, object] | None = None,
        effort_limits: Mapping[str, float] | None = None,
        velocity_limits: Mapping[str, float] | None = None,
        payload: Payload | None = None,
    ) -> RobotModel:
        """Load a URDF (file or XML string) as the serial chain that reaches `tip_frame`.

        Steps (each a function of this module): read the URDF (`urdf_source.read_urdf`:
        continuous joints become revolute without position limits, mimic joints and missing
        limits are noted); `_locked_values`; `_select_chain`; `_reference_configuration`;
        `_reduce` (pin.buildReducedModel); `_joint_limits`.

        Controlled joints: `joint_names`, else the 1-dof joints on the path root -> `tip_frame`
        minus `locked_joints` and mimic joints. With no `tip_frame`, gripper joints (mimic
        joints, joints named like finger/jaw/gripper/hand whose subtree is all such) are
        locked too and the rest must be one serial chain; its tip frame is a TCP/tool frame of
        its last body when there is one (``panda_hand_tcp``, UR's ``tool0``), else its deepest
        link; a branching URDF raises ModelError listing one candidate tip per branch.
        Every other joint (multi-dof roots included) is locked at its neutral value or at the
        value given in the `locked_joints` mapping (a floating root: x y z qx qy qz qw).
        `limits`: a full JointLimits or a mapping of field overrides (e.g. {"tau_max": [...]});
        `effort_limits` / `velocity_limits`: values by joint name, required for controlled
        joints whose URDF has none.
        """
        source = read_urdf(urdf_path, urdf_xml)
        full = source.model
        locked = _locked_values(full, locked_joints)
        chain = _select_chain(source, tip_frame, joint_names, locked)
        build = _Build(source, chain, locked, limits, effort_limits, velocity_limits)
        robot = cls._from_build(build)
        return robot.with_payload(payload) if payload is not None else robot

    @classmethod
    def _from_build(cls, build: _Build) -> RobotModel:
        full = build.source.model
        reduced = _reduce(full, build.chain.joints, _reference_configuration(full, build.locked))
        names = tuple(reduced.names[j] for j in range(1, reduced.njoints))
        final_limits = _joint_limits(reduced, names, build.limits, build.effort_limits,
                                     build.velocity_limits)
        cls._check_limits(final_limits, names)
        return cls(
            reduced,
            joint_names=names,
            base_frame=_root_link_name(full),
            tip_frame=build.chain.tip_frame,
            limits=final_limits,
            payload=None,
            bare_model=reduced,
            geometry_source=(build.source.path,
                             None if build.source.path else build.source.xml, full),
            name=full.name or "robot",
            build=build,
            notes=build.chain.notes,
        )

    @classmethod
    def panda(cls, **kwargs) -> RobotModel:
        """The Franka Panda of example-robot-data, fingers locked, tip `panda_hand_tcp`."""
        if kwargs.get("tip_frame") is None:
            kwargs["tip_frame"] = PANDA_TIP_FRAME
        return cls.from_urdf(panda_urdf_path(), **kwargs)

    # -- locked joints ------------------------------------------------------------------------
    def locked_joint_names(self) -> tuple[str, ...]:
        """The locked 1-dof joints between the root and the tip (a torso, a lift, a joint the
        caller locked): their values place the chain, so a joint state naming them may set them
        with `with_locked_values`. Joints off that path (another arm, the head, fingers) do not
        move the chain.
        """
        if self._build is None:
            return ()
        full = self._build.source.model
        chain = set(self._build.chain.joints)
        j = full.frames[find_frame(full, self.tip_frame).index].parentJoint
        out = []
        while j > 0:
            if j not in chain and _is_one_dof(full, j):
                out.append(full.names[j])
            j = full.parents[j]
        return tuple(out[::-1])

    def locked_values(self) -> dict[str, float]:
        """The value each of `locked_joint_names()` is frozen at."""
        if self._build is None:
            return {}
        full = self._build.source.model
        q_ref = _reference_configuration(full, self._build.locked)
        return {n: float(q_ref[full.joints[full.getJointId(n)].idx_q])
                for n in self.locked_joint_names()}

    def with_locked_values(self, values: Mapping[str, float]) -> RobotModel:
        """The same chain with some locked joints frozen at new values (same payload, limits
        overrides and tip); ModelError for a joint that is not locked.
        """
        if self._build is None:
            raise ModelError("this model was not built from a URDF")
        allowed = set(self.locked_joint_names())
        bad = sorted(set(values) - allowed)
        if bad:
            raise ModelError(f"not locked joint(s) of this model: {', '.join(bad)}")
        locked = dict(self._build.locked)
        locked.update({k: float(v) for k, v in values.items()})
        build = dataclasses.replace(self._build, locked=locked,
                                    limits=self.limits)
        robot = RobotModel._from_build(build)
        return robot.with_payload(self.payload) if self.payload is not None else robot

    @staticmethod
    def _check_limits(limits: JointLimits, names: Sequence[str]) -> None:
        for label, hi in (("torque", limits.tau_max - limits.tau_min),
                          ("velocity", limits.dq_max - limits.dq_min)):
            bad = np.flatnonzero(hi <= 0)
            if bad.size:
                raise ModelError(f"{label} limit of joint {names[int(bad[0])]!r} is zero; "
                                 "override it with limits=")

    # -- derived models ---------------------------------------------------------------------
    def _copy(self, model: pin.Model, **changes) -> RobotModel:
        kw = dict(joint_names=self.joint_names, base_frame=self.base_frame,
                  tip_frame=self.tip_frame, limits=self.limits, payload=self.payload,
                  bare_model=self._bare_model, geometry_source=self._geometry_source,
                  name=self.name, build=self._build, notes=self.notes)
        kw.update(changes)
        robot = RobotModel(model, **kw)
        robot._boxes = self._boxes
        return robot

    def with_payload(self, payload: Payload | None) -> RobotModel:
        """The same robot carrying `payload` (replacing any previous payload; None removes it).

        The payload's spatial inertia is expressed in its parent joint's frame and added to that
        joint's body inertia, so CRBA/RNEA see it in M, C dq and g (§2.1).
        """
        model = pin.Model(self._bare_model)
        if payload is not None and payload.mass > 0.0:
            frame_name = payload.frame or self.tip_frame
            frame = model.frames[frame_index(model, frame_name, "payload frame")]
            if frame.parentJoint == 0:
                raise ModelError(f"payload frame {frame_name!r} is fixed to the base")
            inertia = pin.Inertia(
                payload.mass, np.asarray(payload.com), np.asarray(payload.inertia)
            )
            jid = frame.parentJoint
            model.inertias[jid] = model.inertias[jid] + frame.placement.act(inertia)
        return self._copy(model, payload=payload)

    def with_limits(self, **overrides) -> RobotModel:
        """The same robot with some limits overridden, e.g. `with_limits(tau_max=50.0)`."""
        limits = self.limits.replace(**overrides)
        self._check_limits(limits, self.joint_names)
        return self._copy(self.model, limits=limits)

    # -- queries -----------------------------------------------------------------------------
    @property
    def n(self) -> int:
        """Number of controlled joints (nq == nv == n)."""
        return int(self.model.nv)

    def frame_names(self) -> tuple[str, ...]:
        """Every frame of the reduced model (links, joints, fixed frames)."""
        return tuple(f.name for f in self.model.frames)

    def frame_id(self, name: str) -> int:
        """Pinocchio index of frame ``name`` (ModelError if the model has none)."""
        """Pinocchio index of frame ``name`` (ModelError if the model has none)."""
        """Index of frame `name` in the reduced model (`frames.find_frame`: a link frame first
        when several frames share the name; ModelError with close matches when unknown).
        """
        return frame_index(self.model, name)

    def neutral(self) -> np.ndarray:
        """Mid-range configuration (zero where limits are infinite), useful as a default."""
        lo, hi = self.limits.q_min, self.limits.q_max
        finite = np.isfinite(lo) & np.isfinite(hi)
        return np.where(finite, 0.5 * (np.where(finite, lo, 0.0) + np.where(finite, hi, 0.0)),
                        0.0)

    def working_configuration(self, min_ratio: float = 0.05) -> np.ndarray:
        """A mid-range pose where the tip can move in every direction: `neutral()` when the tip's
        position Jacobian J (3 x n) there has sigma_min(J) >= min_ratio sigma_max(J), else the
        first such pose of neutral + k * 0.1 * span * (+1, -1, +1, ...) for k = 1, -1, 2, -2, ...
        (span: the joint range, 2 pi without limits), clipped inside the limits. Many URDFs
        (Kinova, Talos' arm) are stretched straight, a singular pose, at mid-range.
        """
        q0 = self.neutral()
        lo, hi = self.limits.q_min, self.limits.q_max
        finite = np.isfinite(lo) & np.isfinite(hi)
        span = np.where(finite, np.where(finite, hi - lo, 0.0), 2.0 * np.pi)
        sign = np.where(np.arange(self.n) % 2 == 0, 1.0, -1.0)
        fid, data = self.frame_id(self.tip_frame), self.model.createData()
        for k in (0, 1, -1, 2, -2, 3, -3):
            q = q0 + k * 0.1 * span * sign
            q = np.where(finite, np.clip(q, lo + 0.05 * span, hi - 0.05 * span), q)
            J = np.asarray(pin.computeFrameJacobian(self.model, data, q, fid,
                                                    pin.LOCAL_WORLD_ALIGNED)).reshape(6, -1)[:3]
            s = np.linalg.svd(J, compute_uv=False)
            if s[0] > 0.0 and s[-1] >= min_ratio * s[0]:
                return q
        return q0

    def link_boxes(self) -> tuple[LinkBox, ...]:
        """One box per collision geometry: its local AABB (for meshes, the AABB of the mesh
        vertices computed by coal) placed in the geometry's parent link frame.
        """
        if self._boxes is None:
            self._boxes = self._load_boxes()
        return self._boxes

    def _load_boxes(self) -> tuple[LinkBox, ...]:
        if self._geometry_source is None:
            return ()
        urdf_path, urdf_xml, full = self._geometry_source
        dirs = _package_dirs(urdf_path)
        try:
            if urdf_path is not None:
                geom = pin.buildGeomFromUrdf(full, urdf_path, pin.COLLISION, package_dirs=dirs)
            else:
                geom = pin.buildGeomFromUrdfString(
                    full, urdf_xml, pin.COLLISION, package_dirs=dirs
                )
        except Exception as exc:
            raise ModelError(f"cannot load the collision geometry: {exc}") from exc
        boxes = []
        for obj in geom.geometryObjects:
            shape = obj.geometry
            shape.computeLocalAABB()
            lo = np.asarray(shape.aabb_local.min_, float)
            hi = np.asarray(shape.aabb_local.max_, float)
            if not (np.isfinite(lo).all() and np.isfinite(hi).all()):
                continue  # planes/half-spaces have no box
            frame = full.frames[obj.parentFrame]
            frame_name = frame.name
            if not any(f.name == frame_name for f in self.model.frames):
                continue
            # geometry placement is relative to the parent joint; express it in the frame
            placement = frame.placement.inverse() * obj.placement
            boxes.append(LinkBox(
                name=obj.name, frame=frame_name,
                center=placement.act(0.5 * (lo + hi)),
                half_extents=0.5 * (hi - lo),
                rotation=placement.rotation))
        return tuple(boxes)

    def __repr__(self) -> str:
        return (f"RobotModel({self.name!r}, n={self.n}, base={self.base_frame!r}, "
                f"tip={self.tip_frame!r}, payload={self.payload})")
