"""Robot model: a URDF reduced to its controlled joints, with limits, payload and link boxes.

The model is a Pinocchio model whose configuration is exactly the controlled joints (nq == nv == n):
every other joint (the Panda's fingers, or any joint the user locks) is frozen with
`pin.buildReducedModel`. The payload of §2.1 is added to the inertia of the joint that carries its
frame, so it changes M, C and g consistently (eq. 1).
"""
from __future__ import annotations

import dataclasses
import os
import site
from dataclasses import dataclass, field
from typing import Iterable, Mapping, Sequence

import numpy as np
import pinocchio as pin

from .errors import ReachableSpaceError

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
_PANDA_RELATIVE = "example-robot-data/robots/panda_description/urdf/panda.urdf"


class ModelError(ReachableSpaceError, ValueError):
    """The robot description, the joint selection, the limits or the payload are unusable."""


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
    com: Sequence[float] = (0.0, 0.0, 0.0)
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
        return int(self.q_min.size)

    def replace(self, **overrides) -> "JointLimits":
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
    rotated by `rotation` (3x3) from the frame's axes. Used as the link geometry L_i of eq. 12."""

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
        signs = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)], float)
        return self.center + (signs * self.half_extents) @ self.rotation.T


def panda_urdf_path() -> str:
    """The Panda URDF shipped by example-robot-data (found in the Python environment)."""
    try:
        import example_robot_data  # noqa: F401  (its presence locates the data)
    except ImportError:
        pass
    roots = list(site.getsitepackages()) + [site.getusersitepackages()]
    for root in roots:
        path = os.path.join(root, "cmeel.prefix", "share", _PANDA_RELATIVE)
        if os.path.isfile(path):
            return path
    raise ModelError("example-robot-data Panda URDF not found; pass urdf_path explicitly")


def _package_dirs(urdf_path: str | None) -> list[str]:
    """Directories under which `package://` mesh URIs are resolved."""
    dirs = []
    if urdf_path:
        # <share>/example-robot-data/robots/<robot>/urdf/x.urdf -> <share>; generic: walk up.
        d = os.path.dirname(os.path.abspath(urdf_path))
        for _ in range(5):
            dirs.append(d)
            d = os.path.dirname(d)
    dirs += [os.path.join(r, "cmeel.prefix", "share") for r in site.getsitepackages()]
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
    ) -> None:
        self.model = model
        self.data = model.createData()
        self.joint_names = joint_names
        self.base_frame = base_frame
        self.tip_frame = tip_frame
        self.limits = limits
        self.payload = payload
        self.name = name
        self._bare_model = bare_model  # without payload: `with_payload` replaces, never stacks
        self._geometry_source = geometry_source
        self._boxes: tuple[LinkBox, ...] | None = None

    # -- construction ---------------------------------------------------------------------
    @classmethod
    def from_urdf(
        cls,
        urdf_path: str | None = None,
        *,
        urdf_xml: str | None = None,
        tip_frame: str = PANDA_TIP_FRAME,
        joint_names: Sequence[str] | None = None,
        locked_joints: Iterable[str] | Mapping[str, float] | None = None,
        limits: JointLimits | Mapping[str, object] | None = None,
        payload: Payload | None = None,
    ) -> "RobotModel":
        """Load a fixed-base URDF (file or XML string).

        Controlled joints: `joint_names`, or by default the movable joints on the chain
        base -> `tip_frame` minus `locked_joints`. Every other joint is locked at its neutral
        value or at the value given in the `locked_joints` mapping. `limits`: a full
        JointLimits or a mapping of overrides (e.g. {"tau_max": [...]}) on the URDF limits.
        """
        if (urdf_path is None) == (urdf_xml is None):
            raise ModelError("give exactly one of urdf_path or urdf_xml")
        try:
            if urdf_path is not None:
                if not os.path.isfile(urdf_path):
                    raise ModelError(f"URDF file not found: {urdf_path}")
                full = pin.buildModelFromUrdf(urdf_path)
            else:
                full = pin.buildModelFromXML(urdf_xml)
        except ModelError:
            raise
        except Exception as exc:  # pinocchio raises plain RuntimeError/ValueError
            raise ModelError(f"cannot parse URDF: {exc}") from exc
        if not full.existFrame(tip_frame):
            raise ModelError(f"frame {tip_frame!r} not in the URDF")

        locked_values = dict(locked_joints) if isinstance(locked_joints, Mapping) else {
            name: None for name in (locked_joints or ())}
        for name in locked_values:
            if not full.existJointName(name):
                raise ModelError(f"locked joint {name!r} not in the URDF")
        if joint_names is not None:
            controlled = []
            for name in joint_names:
                if not full.existJointName(name):
                    if full.existFrame(name):  # pinocchio keeps fixed joints as frames only
                        raise ModelError(f"joint {name!r} is fixed, not movable")
                    raise ModelError(f"joint {name!r} not in the URDF")
                jid = full.getJointId(name)
                if full.joints[jid].nv == 0:
                    raise ModelError(f"joint {name!r} is not movable")
                if name in locked_values:
                    raise ModelError(f"joint {name!r} is both controlled and locked")
                controlled.append(jid)
        else:
            controlled = [j for j in _chain_joints(full, full.getFrameId(tip_frame))
                          if full.names[j] not in locked_values]
        if not controlled:
            raise ModelError(f"no movable joint between the base and {tip_frame!r}")
        for jid in controlled:
            jm = full.joints[jid]
            if jm.nq != 1 or jm.nv != 1:
                raise ModelError(
                    f"joint {full.names[jid]!r} has nq={jm.nq}, nv={jm.nv}; only 1-dof revolute or "
                    "prismatic joints can be controlled (lock continuous/multi-dof joints)")

        q_ref = pin.neutral(full)
        for name, value in locked_values.items():
            if value is not None:
                jid = full.getJointId(name)
                if full.joints[jid].nq != 1:
                    raise ModelError(f"locked joint {name!r} needs a 1-dof value")
                q_ref[full.joints[jid].idx_q] = float(value)
        to_lock = [j for j in range(1, full.njoints) if j not in controlled]
        reduced = pin.buildReducedModel(full, to_lock, q_ref) if to_lock else pin.Model(full)
        names = tuple(reduced.names[j] for j in range(1, reduced.njoints))
        if reduced.nq != reduced.nv or reduced.nv != len(controlled):
            raise ModelError("reduced model is not a chain of 1-dof joints")

        urdf_limits = JointLimits(
            q_min=reduced.lowerPositionLimit, q_max=reduced.upperPositionLimit,
            dq_min=-reduced.velocityLimit, dq_max=reduced.velocityLimit,
            tau_min=-reduced.effortLimit, tau_max=reduced.effortLimit)
        if isinstance(limits, JointLimits):
            final_limits = limits
            if limits.n != len(names):
                raise ModelError(f"limits are for {limits.n} joints, the model has {len(names)}")
        else:
            final_limits = urdf_limits.replace(**dict(limits or {}))
        cls._check_limits(final_limits, names)

        robot = cls(
            reduced,
            joint_names=names,
            base_frame=_root_link_name(full),
            tip_frame=tip_frame,
            limits=final_limits,
            payload=None,
            bare_model=reduced,
            geometry_source=(urdf_path, urdf_xml, full),
            name=full.name or "robot",
        )
        return robot.with_payload(payload) if payload is not None else robot

    @classmethod
    def panda(cls, **kwargs) -> "RobotModel":
        """The Franka Panda of example-robot-data, fingers locked, tip `panda_hand_tcp`."""
        kwargs.setdefault("tip_frame", PANDA_TIP_FRAME)
        return cls.from_urdf(panda_urdf_path(), **kwargs)

    @staticmethod
    def _check_limits(limits: JointLimits, names: Sequence[str]) -> None:
        for label, hi in (("torque", limits.tau_max - limits.tau_min),
                          ("velocity", limits.dq_max - limits.dq_min)):
            bad = np.flatnonzero(hi <= 0)
            if bad.size:
                raise ModelError(f"{label} limit of joint {names[int(bad[0])]!r} is zero; "
                                 "override it with limits=")

    # -- derived models ---------------------------------------------------------------------
    def _copy(self, model: pin.Model, **changes) -> "RobotModel":
        kw = dict(joint_names=self.joint_names, base_frame=self.base_frame,
                  tip_frame=self.tip_frame, limits=self.limits, payload=self.payload,
                  bare_model=self._bare_model, geometry_source=self._geometry_source,
                  name=self.name)
        kw.update(changes)
        robot = RobotModel(model, **kw)
        robot._boxes = self._boxes
        return robot

    def with_payload(self, payload: Payload | None) -> "RobotModel":
        """The same robot carrying `payload` (replacing any previous payload; None removes it).

        The payload's spatial inertia is expressed in its parent joint's frame and added to that
        joint's body inertia, so CRBA/RNEA see it in M, C dq and g (§2.1).
        """
        model = pin.Model(self._bare_model)
        if payload is not None and payload.mass > 0.0:
            frame_name = payload.frame or self.tip_frame
            if not model.existFrame(frame_name):
                raise ModelError(f"payload frame {frame_name!r} not in the model")
            frame = model.frames[model.getFrameId(frame_name)]
            if frame.parentJoint == 0:
                raise ModelError(f"payload frame {frame_name!r} is fixed to the base")
            inertia = pin.Inertia(payload.mass, np.asarray(payload.com), np.asarray(payload.inertia))
            jid = frame.parentJoint
            model.inertias[jid] = model.inertias[jid] + frame.placement.act(inertia)
        return self._copy(model, payload=payload)

    def with_limits(self, **overrides) -> "RobotModel":
        """The same robot with some limits overridden, e.g. `with_limits(tau_max=50.0)`."""
        limits = self.limits.replace(**overrides)
        self._check_limits(limits, self.joint_names)
        return self._copy(self.model, limits=limits)

    # -- queries -----------------------------------------------------------------------------
    @property
    def n(self) -> int:
        return int(self.model.nv)

    def frame_names(self) -> tuple[str, ...]:
        """Every frame of the reduced model (links, joints, fixed frames)."""
        return tuple(f.name for f in self.model.frames)

    def frame_id(self, name: str) -> int:
        if not self.model.existFrame(name):
            raise ModelError(f"frame {name!r} not in the model")
        return int(self.model.getFrameId(name))

    def neutral(self) -> np.ndarray:
        """Mid-range configuration (zero where limits are infinite), useful as a default."""
        lo, hi = self.limits.q_min, self.limits.q_max
        mid = np.where(np.isfinite(lo) & np.isfinite(hi), 0.5 * (lo + hi), 0.0)
        return mid

    def link_boxes(self) -> tuple[LinkBox, ...]:
        """One box per collision geometry: its local AABB (for meshes, the AABB of the mesh
        vertices computed by coal) placed in the geometry's parent link frame."""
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
                geom = pin.buildGeomFromUrdfString(full, urdf_xml, pin.COLLISION, package_dirs=dirs)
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
            if not self.model.existFrame(frame_name):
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
