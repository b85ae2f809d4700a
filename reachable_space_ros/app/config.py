"""Every parameter of the reachable-space node, validated, as one frozen dataclass.

API (pure Python, no rclpy; used by the node and by the offline replay tool):

- ``PARAMETERS``: tuple of ``ParamSpec`` (ROS name, default, kind, description, range, runtime).
  The node declares exactly these (``ros/node.py`` turns them into ParameterDescriptors).
- ``NodeConfig``: frozen dataclass, one field per parameter (dots in the ROS name become ``_``:
  ``payload.mass`` -> ``payload_mass``), made from ``PARAMETERS``: adding a parameter is one
  ``ParamSpec`` line there (its field, default, ROS descriptor and docs/NODE.md row follow).
  Construct with ``NodeConfig()`` (defaults),
  ``NodeConfig.from_params({"horizon": 0.1, ...})`` (ROS names), ``NodeConfig.from_yaml(path)``
  (a ROS 2 params file such as ``config/panda.yaml``), or ``config.with_params({...})`` for a
  run-time change. All of them validate and raise ``ConfigError`` with the reason.
- ``config.payload() -> Payload | None``, ``config.static_planes() -> Planes | None``,
  ``config.to_params() -> dict`` (ROS name -> value).

Plane convention of the ``planes`` parameter: 4 numbers per plane ``a, b, c, d`` meaning
``a x + b y + c z <= d`` in the base frame (the paper's ``A_e x <= b_e``, eq. 8). The normal need
not be unit length (it is normalised); a zero or non-finite normal is rejected.
"""
from __future__ import annotations

import array
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, make_dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any, cast

import numpy as np

from reachable_space_ros.core.errors import ReachableSpaceError
from reachable_space_ros.core.nonlinear import NONLINEAR_PRESETS
from reachable_space_ros.core.obstacles import Obstacle, ObstacleError, parse_obstacle
from reachable_space_ros.core.planes import PlaneError, Planes
from reachable_space_ros.core.reachable_space import (
    KNOWN_BACKENDS,
    KNOWN_MODELS,
    MODELS,
    PLANE_METHODS,
    OptionsError,
    check_model,
    check_nonlinear_preset,
)
from reachable_space_ros.core.robot_model import Payload


class ConfigError(ReachableSpaceError, ValueError):
    """A parameter value that the node cannot use; the message names the parameter and why."""


# kinds of parameter values (names follow rcl_interfaces ParameterType)
BOOL, INTEGER, DOUBLE, STRING = "bool", "integer", "double", "string"
DOUBLE_ARRAY, STRING_ARRAY = "double_array", "string_array"


@dataclass(frozen=True)
class ParamSpec:
    """One node parameter: its ROS name, default, value kind and documentation."""

    name: str
    default: Any
    kind: str
    description: str
    range: tuple[float, float] | None = None  # inclusive, for scalar numbers
    runtime: bool = False  # may change while the node runs (else read-only)
    length: int | None = None  # exact array length
    multiple_of: int | None = None  # array length must be a multiple of this

    @property
    def field_name(self) -> str:
        return self.name.replace(".", "_")


_COLOUR = "RGBA in [0, 1], alpha > 0"

PARAMETERS: tuple[ParamSpec, ...] = (
    # --- robot model (read-only: the model is built once) ---
    ParamSpec("robot.urdf_path", "", STRING,
              "URDF file of the robot, or a package:// URI (e.g. package://example-robot-data/"
              "robots/ur_description/urdf/ur5_robot.urdf). Empty: use robot_description if "
              "robot.use_robot_description, else the built-in Franka Panda model."),
    ParamSpec("robot.use_robot_description", False, BOOL,
              "Build the model from the robot_description topic (std_msgs/String, "
              "transient local, "
              "as robot_state_publisher publishes it); no output until it arrives."),
    ParamSpec("robot.locked_joints", [], STRING_ARRAY,
              "Joints of the URDF held fixed, as 'name' (at its neutral value) or 'name:value' "
              "('name:x,y,z,qx,qy,qz,qw' for a floating root, 'name:x,y,cos,sin' planar). "
              "One between the root and the end effector (a torso, a lift) follows its value in "
              "joint_states when they carry it. Mimic joints, multi-dof roots and the joints off "
              "the chain are locked anyway, gripper joints too when end_effector_frame is empty."),
    ParamSpec("robot.effort_limits", [], STRING_ARRAY,
              "Effort (torque/force) limits by joint name, 'name:value' [N m or N], overriding "
              "the URDF; required for controlled joints whose URDF gives none."),
    ParamSpec("robot.velocity_limits", [], STRING_ARRAY,
              "Velocity limits by joint name, 'name:value' [rad/s or m/s], overriding the URDF; "
              "required for controlled joints whose URDF gives none."),
    ParamSpec("base_frame", "", STRING,
              "Frame the polytopes and planes are expressed in (before frame_prefix). Empty: the "
              "URDF root link. Must be the root link or a frame rigidly fixed to it."),
    ParamSpec("end_effector_frame", "", STRING,
              "Frame whose origin's reachable space is published on reachable_space/polytope; the "
              "controlled joints are those between the root and it. Empty: the tip of the URDF's "
              "serial chain (a TCP/tool frame when it has one: panda_hand_tcp, UR's tool0); a "
              "branching URDF (two arms, arm + head, humanoid) must name it."),
    ParamSpec("envelope_links", [], STRING_ARRAY,
              "Links whose reachable-space envelope (their bounding box, eq. 13) is computed too "
              "and published on reachable_space/polytopes. Empty: none."),
    ParamSpec("arm_envelope", False, BOOL,
              "Also publish the whole-arm envelope (kind ARM, frame 'arm') on "
              "reachable_space/polytopes: the hull of the envelope_links envelopes, or of every "
              "moving link's collision boxes when envelope_links is empty."),
    ParamSpec("arm_geometry", "boxes", STRING,
              "Link geometry of the default whole-arm envelope: 'boxes' (every moving link's "
              "collision boxes, eq. 12-13; accurate, slower) or 'segments' (the chain of joint "
              "origins to the end effector, eq. 11; fast)."),
    # --- computation (run-time) ---
    ParamSpec("horizon", 0.15, DOUBLE,
              "Horizon t_h [s] over which a constant torque is held (eq. 4-7). The linear "
              "model is "
              "accurate up to about 0.25 s.", range=(0.001, 2.0), runtime=True),
    ParamSpec("model", "linear", STRING,
              "Reachable-space model (docs/CORE.md, Models), one of: "
              + "; ".join(f"'{k}': {MODELS[k]}" for k in KNOWN_MODELS) + ".", runtime=True),
    ParamSpec("nonlinear_preset", "default", STRING,
              "Settings of model 'nonlinear' (docs/CORE.md), one of: "
              + ", ".join(f"'{k}'" for k in NONLINEAR_PRESETS) + " ('accurate': more of the "
              "reachable set, ~2x the CPU of a cold call; 'fast': less). Other models ignore "
              "it.", runtime=True),
    ParamSpec("tolerance", 1e-3, DOUBLE,
              "ICHM accuracy delta [m]: stop when every facet is within this of the true "
              "polytope.",
              range=(1e-6, 0.1), runtime=True),
    ParamSpec("backend", "native", STRING,
              f"LP backend of the ICHM support queries: {', '.join(KNOWN_BACKENDS[:-1])} or "
              f"{KNOWN_BACKENDS[-1]}."),
    ParamSpec("time_limit", 0.25, DOUBLE,
              "Wall-time budget of one polytope [s]; ICHM then stops early and reports the "
              "uncertified gap in max_gap and status_message. 0: no limit.", range=(0.0, 10.0),
              runtime=True),
    ParamSpec("rate", 0.0, DOUBLE,
              "Compute rate [Hz] on the newest joint state; 0: on every new joint state (states "
              "arriving while computing are dropped and counted).", range=(0.0, 1000.0),
              runtime=True),
    ParamSpec("joint_limit_margin", 0.02, DOUBLE,
              "Positions [rad] / velocities [rad/s] beyond their limit by at most this "
              "are clamped "
              "(warning, noted in status_message); beyond it the state is rejected.",
              range=(0.0, 1.0), runtime=True),
    # --- payload (run-time; eq. 1 with the object's mass and inertia, section 2.1) ---
    ParamSpec("payload.mass", 0.0, DOUBLE, "Carried object's mass [kg]; 0: no payload.",
              range=(0.0, 1000.0), runtime=True),
    ParamSpec("payload.com", [0.0, 0.0, 0.0], DOUBLE_ARRAY,
              "Payload centre of mass [m] in the end-effector frame (x, y, z).", runtime=True,
              length=3),
    ParamSpec("payload.inertia", [0.0] * 6, DOUBLE_ARRAY,
              "Payload inertia about its centre of mass [kg m^2] as URDF's ixx, ixy, ixz, iyy, "
              "iyz, izz; must be positive semi-definite.", runtime=True, length=6),
    # --- environment (run-time) ---
    ParamSpec("planes", [], DOUBLE_ARRAY,
              "Static environment planes in the base frame, 4 numbers per plane a, b, c, "
              "d meaning "
              "a*x + b*y + c*z <= d (eq. 8). Combined with the latest environment_planes message.",
              runtime=True, multiple_of=4),
    ParamSpec("obstacles", [], STRING_ARRAY,
              "Static obstacles in the base frame, one per entry: 'box cx cy cz sx sy sz "
              "[qx qy qz qw]', 'sphere cx cy cz r', 'cylinder cx cy cz r length [qx qy qz qw]' "
              "(axis z), 'points x1 y1 z1 x2 y2 z2 ...' (their convex hull). Each computation "
              "turns every obstacle (these and the latest environment_obstacles message) into "
              "one plane separating it from the current geometry (conservative: docs/NODE.md).",
              runtime=True),
    ParamSpec("obstacle_margin", 0.0, DOUBLE,
              "Distance [m] the obstacle planes keep from the obstacles (towards the robot).",
              range=(0.0, 1.0), runtime=True),
    ParamSpec("plane_method", "auto", STRING,
              "How planes cut the end-effector polytope: 'clip' (exact intersection of the "
              "plane-free polytope with the planes), 'lp' (every plane in every ICHM LP) or "
              "'auto' (clip above 200 planes). Envelopes always use 'lp'.", runtime=True),
    # --- cube baseline C_x (paper section 4) ---
    ParamSpec("cube.publish", False, BOOL,
              "Publish the cube baseline C_x (constant Cartesian limits) as a marker.",
              runtime=True),
    ParamSpec("cube.max_velocity", 1.7, DOUBLE,
              "Cartesian speed limit of the cube baseline [m/s] (Panda datasheet: 1.7).",
              range=(1e-3, 100.0), runtime=True),
    ParamSpec("cube.max_acceleration", 13.0, DOUBLE,
              "Cartesian acceleration limit of the cube baseline [m/s^2] (Panda datasheet: 13).",
              range=(1e-3, 1000.0), runtime=True),
    # --- markers (run-time) ---
    ParamSpec("markers.mesh_color", [0.1, 0.5, 1.0, 0.35], DOUBLE_ARRAY,
              f"Colour of the end-effector polytope mesh, {_COLOUR}.", runtime=True, length=4),
    ParamSpec("markers.envelope_color", [1.0, 0.55, 0.1, 0.25], DOUBLE_ARRAY,
              f"Colour of link/arm envelope meshes, {_COLOUR}.", runtime=True, length=4),
    ParamSpec("markers.edge_color", [0.05, 0.15, 0.45, 0.9], DOUBLE_ARRAY,
              f"Colour of polytope edges, {_COLOUR}.", runtime=True, length=4),
    ParamSpec("markers.cube_color", [0.9, 0.2, 0.2, 0.15], DOUBLE_ARRAY,
              f"Colour of the cube baseline, {_COLOUR}.", runtime=True, length=4),
    ParamSpec("markers.text_color", [1.0, 1.0, 1.0, 1.0], DOUBLE_ARRAY,
              f"Colour of the volume text, {_COLOUR}.", runtime=True, length=4),
    ParamSpec("markers.edge_width", 0.002, DOUBLE, "Edge line width [m].",
              range=(1e-5, 0.1), runtime=True),
    ParamSpec("markers.show_vertices", False, BOOL, "Draw the vertices as spheres.",
              runtime=True),
    ParamSpec("markers.vertex_size", 0.006, DOUBLE, "Vertex sphere diameter [m].",
              range=(1e-5, 0.1), runtime=True),
    ParamSpec("markers.show_volume", True, BOOL,
              "Draw the volume as text above each polytope.", runtime=True),
    ParamSpec("markers.text_size", 0.025, DOUBLE, "Height of the volume text [m].",
              range=(1e-4, 1.0), runtime=True),
    # --- output ---
    ParamSpec("frame_prefix", "", STRING,
              "Prepended to every frame_id the node writes, as robot_state_publisher's "
              "frame_prefix (e.g. 'robot1/')."),
    ParamSpec("publish.polytope", True, BOOL,
              "Publish reachable_space/polytope (end effector, ReachablePolytope).", runtime=True),
    ParamSpec("publish.polytopes", True, BOOL,
              "Publish reachable_space/polytopes (all polytopes, ReachablePolytopeArray).",
              runtime=True),
    ParamSpec("publish.markers", True, BOOL, "Publish reachable_space/markers (MarkerArray).",
              runtime=True),
    ParamSpec("publish.diagnostics", True, BOOL, "Publish /diagnostics (DiagnosticArray).",
              runtime=True),
    ParamSpec("diagnostics_period", 1.0, DOUBLE,
              "Period of /diagnostics [s]; rates and latency percentiles cover this window.",
              range=(0.1, 60.0)),
    ParamSpec("warning_throttle", 5.0, DOUBLE,
              "Minimum time between two identical warnings in the log [s].", range=(0.0, 3600.0)),
)

SPECS: dict[str, ParamSpec] = {s.name: s for s in PARAMETERS}
RUNTIME_PARAMETERS: frozenset[str] = frozenset(s.name for s in PARAMETERS if s.runtime)


def _coerce(spec: ParamSpec, value: Any) -> Any:
    """Return ``value`` as the spec's kind (ints accepted for doubles), or raise ConfigError."""
    name = spec.name
    if spec.kind == BOOL:
        if not isinstance(value, (bool, np.bool_)):
            raise ConfigError(f"{name}: expected a bool, got {value!r}")
        return bool(value)
    if spec.kind == STRING:
        if not isinstance(value, str):
            raise ConfigError(f"{name}: expected a string, got {value!r}")
        return value
    if spec.kind == DOUBLE:
        if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
            raise ConfigError(f"{name}: expected a number, got {value!r}")
        x = float(value)
        if not math.isfinite(x):
            raise ConfigError(f"{name}: must be finite, got {x}")
        if spec.range is not None and not spec.range[0] <= x <= spec.range[1]:
            raise ConfigError(f"{name}: {x} outside [{spec.range[0]}, {spec.range[1]}]")
        return x
    if spec.kind == STRING_ARRAY:
        if isinstance(value, str) or not all(isinstance(v, str) for v in _as_list(name, value)):
            raise ConfigError(f"{name}: expected a list of strings, got {value!r}")
        return tuple(value)
    if spec.kind == DOUBLE_ARRAY:
        items = _as_list(name, value)
        if any(isinstance(v, bool) or not isinstance(v, (int, float, np.integer, np.floating))
               for v in items):
            raise ConfigError(f"{name}: expected a list of numbers, got {value!r}")
        arr = tuple(float(v) for v in items)
        if not all(math.isfinite(v) for v in arr):
            raise ConfigError(f"{name}: all values must be finite, got {list(arr)}")
        if spec.length is not None and len(arr) != spec.length:
            raise ConfigError(f"{name}: expected {spec.length} numbers, got {len(arr)}")
        if spec.multiple_of is not None and len(arr) % spec.multiple_of:
            raise ConfigError(f"{name}: length {len(arr)} is not a multiple of {spec.multiple_of}")
        return arr
    raise ConfigError(f"{name}: unknown parameter kind {spec.kind}")  # pragma: no cover


def _as_list(name: str, value: Any) -> list:
    if isinstance(value, (list, tuple, np.ndarray, array.array)):
        return list(value)
    raise ConfigError(f"{name}: expected a list, got {value!r}")


def inertia_matrix(six: tuple[float, ...]) -> np.ndarray:
    """URDF (ixx, ixy, ixz, iyy, iyz, izz) -> symmetric 3x3 inertia matrix."""
    ixx, ixy, ixz, iyy, iyz, izz = six
    return np.array([[ixx, ixy, ixz], [ixy, iyy, iyz], [ixz, iyz, izz]], dtype=float)


def planes_from_flat(flat: tuple[float, ...], what: str = "planes") -> Planes | None:
    """Flat ``[a, b, c, d, ...]`` (``a x + b y + c z <= d``) -> unit-normal Planes (None if empty).

    Raises ConfigError naming the plane with a zero or non-finite normal.
    """
    if len(flat) % 4:
        raise ConfigError(f"{what}: length {len(flat)} is not a multiple of 4")
    try:
        return Planes.coerce(np.asarray(flat, dtype=float).reshape(-1, 4))
    except PlaneError as exc:
        raise ConfigError(f"{what}: {exc}") from exc


def _defaults() -> dict[str, Any]:
    return {s.field_name: default(s.name) for s in PARAMETERS}


def default(name: str) -> Any:
    """The validated default of parameter ``name`` (ROS name), as NodeConfig holds it."""
    spec = SPECS[name]
    return _coerce(spec, spec.default)


class _NodeConfigMethods:
    """The behaviour of NodeConfig; its fields come from PARAMETERS (below the class)."""

    if TYPE_CHECKING:  # the fields (made from PARAMETERS at import), for type checkers
        def __getattr__(self, name: str) -> Any: ...

    def __post_init__(self) -> None:
        # Every construction path validates: coerce each field through its spec, then cross-check.
        for spec in PARAMETERS:
            object.__setattr__(self, spec.field_name,
                               _coerce(spec, getattr(self, spec.field_name)))
        self._cross_check()

    # ---------------------------------------------------------------- construction
    @classmethod
    def from_params(cls, params: Mapping[str, Any], base: NodeConfig | None = None
                    ) -> NodeConfig:
        """Config from ROS parameter names -> values (unknown names raise ConfigError).

        ``None`` values (declared but unset parameters) keep the base/default value.
        """
        values = (base.to_fields() if base is not None else _defaults())
        for name, value in params.items():
            spec = SPECS.get(name)
            if spec is None:
                raise ConfigError(f"unknown parameter {name!r}")
            if value is not None:
                values[spec.field_name] = _coerce(spec, value)
        return cast("NodeConfig", cls(**values))

    @classmethod
    def from_yaml(cls, path: str | Path, node_name: str = "reachable_space_node") -> NodeConfig:
        """Config from a ROS 2 params file (``/**`` and ``node_name`` sections are merged)."""
        return cls.from_yaml_files([path], node_name)

    @classmethod
    def from_yaml_files(cls, paths: Sequence[str | Path],
                        node_name: str = "reachable_space_node") -> NodeConfig:
        """Config from several params files, later ones overriding earlier ones parameter by
        parameter, as several ``--params-file`` arguments do for the node."""
        merged: dict[str, Any] = {}
        for path in paths:
            merged.update(_read_params_file(Path(path), node_name))
        return cls.from_params(merged)

    def with_params(self, params: Mapping[str, Any]) -> NodeConfig:
        """A copy with some parameters (ROS names) changed; validated as a whole."""
        return NodeConfig.from_params(params, base=cast("NodeConfig", self))

    # ---------------------------------------------------------------- views
    def to_fields(self) -> dict[str, Any]:
        return {s.field_name: getattr(self, s.field_name) for s in PARAMETERS}

    def to_params(self) -> dict[str, Any]:
        """ROS parameter name -> value (arrays as lists), e.g. to write a params file."""
        out = {}
        for s in PARAMETERS:
            v = getattr(self, s.field_name)
            out[s.name] = list(v) if isinstance(v, tuple) else v
        return out

    def payload(self) -> Payload | None:
        """The carried object (eq. 1 augmented, section 2.1), or None when mass is 0."""
        if self.payload_mass <= 0.0:
            return None
        return Payload(mass=self.payload_mass, com=np.array(self.payload_com),
                       inertia=inertia_matrix(self.payload_inertia))

    def _joint_values(self, name: str) -> dict[str, Any]:
        """A 'joint' / 'joint:value' list parameter as joint -> value (None: no value; for
        robot.locked_joints, 'joint:v1,v2,...' gives a multi-dof joint's values as a tuple)."""
        spec = SPECS[name]
        out: dict[str, Any] = {}
        for item in getattr(self, spec.field_name):
            joint, sep, text = item.rpartition(":") if ":" in item else (item, "", "")
            joint = joint.strip()
            value: Any = None
            if sep:
                try:
                    values = tuple(float(v) for v in text.split(","))
                except ValueError:
                    raise ConfigError(f"{name}: {item!r} is not 'joint:number'") from None
                if not all(math.isfinite(v) for v in values):
                    raise ConfigError(f"{name}: {item!r} has a non-finite value")
                if len(values) > 1 and name != "robot.locked_joints":
                    raise ConfigError(f"{name}: {item!r} is not 'joint:number'")
                value = values[0] if len(values) == 1 else values
            if not joint:
                raise ConfigError(f"{name}: {item!r} has no joint name")
            if joint in out:
                raise ConfigError(f"{name}: joint {joint!r} given twice")
            if name != "robot.locked_joints" and (value is None or value <= 0.0):
                raise ConfigError(f"{name}: {item!r} must be 'joint:value' with a value > 0")
            out[joint] = value
        return out

    def locked_joints(self) -> dict[str, Any]:
        """``robot.locked_joints`` as joint -> value (None: neutral; a tuple for a multi-dof
        joint such as a floating root, x y z qx qy qz qw)."""
        return self._joint_values("robot.locked_joints")

    def effort_limits(self) -> dict[str, float]:
        """``robot.effort_limits`` as joint -> limit."""
        return {k: float(v) for k, v in self._joint_values("robot.effort_limits").items()
                if v is not None}

    def velocity_limits(self) -> dict[str, float]:
        """``robot.velocity_limits`` as joint -> limit."""
        return {k: float(v) for k, v in self._joint_values("robot.velocity_limits").items()
                if v is not None}

    def static_planes(self) -> Planes | None:
        """The ``planes`` parameter as unit-normal ``A_e x <= b_e`` (eq. 8); None when empty."""
        return planes_from_flat(self.planes, "planes")

    def static_obstacles(self) -> list[Obstacle]:
        """The ``obstacles`` parameter as core Obstacles (ConfigError when malformed)."""
        out = []
        for i, text in enumerate(self.obstacles):
            try:
                out.append(parse_obstacle(text, name=f"obstacles[{i}]"))
            except ObstacleError as exc:
                raise ConfigError(f"obstacles[{i}]: {exc}") from exc
        return out

    def frame_id(self, frame: str) -> str:
        """``frame`` with ``frame_prefix`` applied (as robot_state_publisher does)."""
        return f"{self.frame_prefix}{frame}"

    def changed(self, other: NodeConfig) -> set[str]:
        """ROS names of the parameters whose value differs in ``other``."""
        return {s.name for s in PARAMETERS
                if getattr(self, s.field_name) != getattr(other, s.field_name)}

    # ---------------------------------------------------------------- validation
    def _cross_check(self) -> None:
        for s in PARAMETERS:
            if s.name.startswith("markers.") and s.name.endswith("_color"):
                rgba = getattr(self, s.field_name)
                if not all(0.0 <= c <= 1.0 for c in rgba) or rgba[3] <= 0.0:
                    raise ConfigError(f"{s.name}: {list(rgba)} is not {_COLOUR}")
        eig = np.linalg.eigvalsh(inertia_matrix(self.payload_inertia))
        if eig.min() < -1e-12:
            raise ConfigError(f"payload.inertia: not positive semi-definite "
                              f"(eigenvalues {np.round(eig, 9).tolist()})")
        planes_from_flat(self.planes, "planes")
        self.static_obstacles()
        if self.plane_method not in PLANE_METHODS:
            raise ConfigError(f"plane_method: {self.plane_method!r} is not one of "
                              f"{', '.join(PLANE_METHODS)}")
        if self.robot_urdf_path and self.robot_use_robot_description:
            raise ConfigError("robot.urdf_path and robot.use_robot_description are exclusive")
        for name in ("robot.locked_joints", "robot.effort_limits", "robot.velocity_limits"):
            self._joint_values(name)
        if self.backend not in KNOWN_BACKENDS:
            raise ConfigError(f"backend: {self.backend!r} is not one of "
                              f"{', '.join(KNOWN_BACKENDS)}")
        try:
            check_model(self.model)
        except OptionsError as exc:
            raise ConfigError(f"model: {exc}") from exc
        try:
            check_nonlinear_preset(self.nonlinear_preset)
        except OptionsError as exc:
            raise ConfigError(f"nonlinear_preset: {exc}") from exc
        if self.arm_geometry not in ("boxes", "segments"):
            raise ConfigError(f"arm_geometry: {self.arm_geometry!r} is not 'boxes' or 'segments'")
        if len(set(self.envelope_links)) != len(self.envelope_links):
            raise ConfigError(f"envelope_links: duplicate names in {list(self.envelope_links)}")


_FIELD_TYPES: dict[str, Any] = {BOOL: bool, INTEGER: int, DOUBLE: float, STRING: str,
                               DOUBLE_ARRAY: tuple[float, ...], STRING_ARRAY: tuple[str, ...]}
_NODE_CONFIG_DOC = """All node parameters, one field per ParamSpec of ``PARAMETERS`` (see there
for units, ranges and meaning); every construction validates (``ConfigError``)."""

if TYPE_CHECKING:
    class NodeConfig(_NodeConfigMethods):  # the fields, for type checkers
        def __init__(self, **fields: Any) -> None: ...
        def __getattr__(self, name: str) -> Any: ...
else:
    NodeConfig = make_dataclass(
        "NodeConfig",
        [(s.field_name, _FIELD_TYPES[s.kind], field(default=default(s.name)))
         for s in PARAMETERS],
        bases=(_NodeConfigMethods,), frozen=True, namespace={"__doc__": _NODE_CONFIG_DOC})
    NodeConfig.__module__ = __name__


def _read_params_file(path: Path, node_name: str) -> dict[str, Any]:
    """The flat ``ros__parameters`` of a params file that apply to ``node_name``."""
    import yaml  # local: only the offline tools need it

    try:
        doc = yaml.safe_load(path.read_text()) or {}
    except (OSError, yaml.YAMLError) as exc:
        first = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
        raise ConfigError(f"cannot read params file {path}: {first}") from exc
    if not isinstance(doc, dict):
        raise ConfigError(f"{path}: not a ROS 2 params file")
    merged: dict[str, Any] = {}
    # wildcard first, so a section naming the node overrides it
    for key in sorted(doc, key=lambda k: 0 if str(k) in ("/**", "**") else 1):
        if not _section_matches(str(key), node_name):
            continue
        section = doc[key]
        params = section.get("ros__parameters", {}) if isinstance(section, dict) else None
        if not isinstance(params, dict):
            raise ConfigError(f"{path}: section {key!r} has no ros__parameters mapping")
        merged.update(_flatten(params))
    merged.pop("use_sim_time", None)  # a standard ROS parameter, not ours
    return merged


def _section_matches(key: str, node_name: str) -> bool:
    key = key.strip("/")
    return key in ("**", node_name) or key.endswith("/" + node_name) or key == f"**/{node_name}"


def _flatten(d: Mapping[str, Any], prefix: str = "") -> dict[str, Any]:
    out: dict[str, Any] = {}
    for k, v in d.items():
        name = f"{prefix}{k}"
        if isinstance(v, dict):
            out.update(_flatten(v, name + "."))
        else:
            out[name] = v
    return out


def parameter_table_markdown() -> str:
    """The parameters as a Markdown table (docs/NODE.md is generated from this)."""
    rows = ["| parameter | default | range / length | run-time | description |",
            "| --- | --- | --- | --- | --- |"]
    for s in PARAMETERS:
        if s.range is not None:
            rng = f"[{s.range[0]:g}, {s.range[1]:g}]"
        elif s.length is not None:
            rng = f"{s.length} values"
        elif s.multiple_of is not None:
            rng = f"{s.multiple_of} per item"
        else:
            rng = ""
        rows.append(f"| `{s.name}` | `{s.default!r}` | {rng} | {'yes' if s.runtime else 'no'} | "
                    f"{s.description} |")
    return "\n".join(rows)


__all__ = ["BOOL", "ConfigError", "DOUBLE", "DOUBLE_ARRAY", "NodeConfig", "PARAMETERS", "default",
           "ParamSpec", "RUNTIME_PARAMETERS", "SPECS", "STRING", "STRING_ARRAY", "inertia_matrix",
           "planes_from_flat", "parameter_table_markdown"]
