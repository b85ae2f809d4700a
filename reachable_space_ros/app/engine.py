"""ReachableSpaceEngine: the node's computation without ROS, shared with the offline replay.

API (pure Python, no rclpy; one engine per robot, not thread-safe: callers serialise ``compute``
and ``update``):

- ``ReachableSpaceEngine(config, *, urdf_xml=None)``: the robot comes from ``urdf_xml``
  (robot_description), else ``config.robot_urdf_path``, else the Panda (with the payload).
  Raises ``EngineError`` (or core ``ModelError``) when the model or the frames are unusable.
- ``engine.read(names, position, velocity, stamp_ns) -> JointReading``: validates one joint state
  (app.joint_input) and rejects stamps going backwards; counts them in ``engine.counters``
  (``EngineCounters``: states read, computed, rejected/corrected by kind, statuses).
- ``engine.compute(q, dq, stamp_ns, notes="", on_end_effector=None) -> TickResult``: every
  polytope of one state (``on_end_effector(p)`` is called as soon as the first one is ready):
  the end effector first, then one envelope per ``envelope_links`` entry, then the arm envelope;
  ``cube`` holds the cube baseline when ``cube.publish``. Never raises on numeric trouble.
- ``engine.process(names, position, velocity, stamp_ns) -> TickResult | None``: read + compute.
- ``engine.set_environment_planes(planes | None)``: the latest EnvironmentPlanes (replaces the
  previous set); combined with the static ``planes`` parameter (eq. 8-10). With
  ``background_hulls`` (the node), a set that replaces planes in use while a thread builds its
  kept dual hull takes effect at the first tick after that build, at most PLANE_SWAP_WAIT later
  (``set_environment_planes``).
- ``engine.set_environment_obstacles(obstacles | None)``: the latest environment_obstacles set
  (core Obstacles in the output base frame; replaces the previous set); combined with the static
  ``obstacles`` parameter. Every computation adds one plane per obstacle separating it from the
  current geometry (core/obstacles.py). ``engine.input_frames``: the frame names inputs may use.
- ``engine.update(new_config)``: applies the run-time parameters (horizon, model, tolerance, time
limit,
  payload, planes, limit margin, cube limits); raises ``EngineError`` if a read-only one changed.

``envelope_links`` entries: ``"link"`` is the envelope of that link's collision boxes (eq. 12-13;
one box: kind "box", several: their hull, kind "arm" named after the link), ``"frame_a:frame_b"``
is the segment between two frame origins (eq. 11, kind "segment").

``arm_envelope`` adds the whole-arm envelope (kind "arm", frame "arm"): the hull of the
``envelope_links`` geometry, else of ``arm_geometry``: "boxes" (every moving link's collision
boxes) or "segments" (the chain of joint origins to the end effector).

``base_frame`` other than the URDF root must be rigidly fixed to it; polytopes are then expressed
in it (x' = R^T (x - p), normals n' = R^T n, offsets d' = d - n.p) and planes given in it are
moved to the root frame before the computation.
"""
from __future__ import annotations

import dataclasses
import math
import time
from collections import Counter
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from reachable_space_ros.core.cube import CartesianLimits
from reachable_space_ros.core.errors import ReachableSpaceError
from reachable_space_ros.core.link_envelope import LinkSpec, Segment
from reachable_space_ros.core.obstacles import Obstacle, ObstacleSet
from reachable_space_ros.core.planes import Planes
from reachable_space_ros.core.polytope import Polytope, Status
from reachable_space_ros.core.reachable_space import (
    OptionsError,
    ReachableSpaceComputer,
    ReachableSpaceOptions,
)
from reachable_space_ros.core.robot_model import ModelError, RobotModel

from .config import RUNTIME_PARAMETERS, ConfigError, NodeConfig
from .joint_input import STAMP_BACKWARDS, JointReading, StampMonitor, read_joint_state

LOCKED_JOINT_TOLERANCE = 1e-3  # [rad or m] a locked joint moving less keeps the model


class EngineError(ReachableSpaceError, ValueError):
    """The configuration does not fit the robot model (unknown frame, read-only change, ...)."""


@dataclass
class EngineCounters:
    """What an engine counted since it was built (the node publishes them on /diagnostics)."""

    read: int = 0       # joint states validated (accepted or rejected)
    computed: int = 0   # states computed
    rejected: Counter[str] = field(default_factory=Counter)   # app.joint_input problem -> count
    corrected: Counter[str] = field(default_factory=Counter)  # app.joint_input note -> count
    statuses: Counter[str] = field(default_factory=Counter)   # end-effector Status name -> count
    relocked: int = 0   # model rebuilt: a locked joint (torso) moved in the joint states
    relock_failed: int = 0  # ... and its value could not be used (the model kept)

    def copy(self) -> EngineCounters:
        return EngineCounters(self.read, self.computed, Counter(self.rejected),
                              Counter(self.corrected), Counter(self.statuses), self.relocked,
                              self.relock_failed)

    def totals(self) -> dict[str, int]:
        """The counters counted at least once, by their /diagnostics name (``total <name>``)."""
        out = {"read": self.read, "computed": self.computed, "relocked": self.relocked,
               "relock failed": self.relock_failed}
        out.update({f"rejected {k}": v for k, v in self.rejected.items()})
        out.update({f"corrected {k}": v for k, v in self.corrected.items()})
        out.update({f"status {k}": v for k, v in self.statuses.items()})
        return {k: v for k, v in out.items() if v}


@dataclass
class TickResult:
    """Every polytope computed from one joint state; an OK or DEGENERATE one is finite
    (``ReachableSpaceEngine`` made any other FAILED), so it may be published as it is."""

    stamp_ns: int
    polytopes: list[Polytope]      # [end effector, envelopes..., arm]
    cube: Polytope | None = None   # cube baseline C_x of the end effector (cube.publish)
    compute_ms: float = 0.0  # the engine's computation, without the on_end_effector callback

    @property
    def ee(self) -> Polytope:
        return self.polytopes[0]


@dataclass(frozen=True)
class _Envelope:
    name: str
    links: tuple[LinkSpec, ...]


@dataclass(frozen=True)
class _RigidTransform:
    """Pose (R, p) of the output base frame in the model root frame."""

    R: np.ndarray
    p: np.ndarray

    def polytope(self, poly: Polytope, base_frame: str) -> Polytope:
        """``poly`` expressed in the output base frame (see module docstring)."""
        R, p = self.R, self.p

        def pts(a):
            a = np.asarray(a, float)
            return (a.reshape(-1, 3) - p) @ R if a.size else a.reshape(-1, 3)

        normals = np.asarray(poly.normals, float).reshape(-1, 3)
        return dataclasses.replace(
            poly, vertices=pts(poly.vertices), normals=normals @ R,
            offsets=np.asarray(poly.offsets, float) - normals @ p,
            current_position=pts(poly.current_position)[0],
            free_position=pts(poly.free_position)[0], base_frame=base_frame)

    def obstacles_to_root(self, obstacles: ObstacleSet) -> ObstacleSet:
        """Obstacles given in the output base frame -> the model root frame (x = R x' + p)."""
        return obstacles.transformed(self.R, self.p)

    def planes_to_root(self, planes: Planes) -> Planes:
        """a'.x' <= b' with x' = R^T (x - p)  ->  (R a').x <= b' + (R a').p."""
        A = planes.A @ self.R.T
        return Planes(A, planes.b + A @ self.p)


def build_robot(config: NodeConfig, urdf_xml: str | None = None) -> RobotModel:
    """The robot model the configuration asks for (ModelError when unusable)."""
    kw: dict[str, Any] = dict(tip_frame=config.end_effector_frame or None,
                              locked_joints=config.locked_joints() or None,
                              effort_limits=config.effort_limits() or None,
                              velocity_limits=config.velocity_limits() or None,
                              payload=config.payload())
    if urdf_xml is not None:
        return RobotModel.from_urdf(urdf_xml=urdf_xml, **kw)
    if config.robot_urdf_path:
        return RobotModel.from_urdf(config.robot_urdf_path, **kw)
    return RobotModel.panda(**kw)


#: background_hulls (the node): the longest a new plane set whose kept dual hull a thread builds
#: waits for it while the previous set stays in use [s] (set_environment_planes); then it is
#: used without it (a cold clip of its cutting planes on the tick).
PLANE_SWAP_WAIT = 0.1


class ReachableSpaceEngine:
    """Planes state + one tick -> polytopes (see the module docstring)."""

    def __init__(self, config: NodeConfig, *, urdf_xml: str | None = None,
                 robot: RobotModel | None = None, warm_up: bool = True,
                 background_hulls: bool = False) -> None:
        """``robot``: a model built already (else ``build_robot(config, urdf_xml)``);
        ``background_hulls``: the computer's (ReachableSpaceComputer): a new plane message's
        kept dual hull built in a thread, off the ticks (the node).
        """
        self.config = config
        self._background_hulls = background_hulls
        self.robot = robot if robot is not None else build_robot(config, urdf_xml)
        self.base_frame, self._transform = self._resolve_base_frame(config.base_frame)
        self._envelopes = self._resolve_envelopes(config.envelope_links)
        self._arm_links = self._resolve_arm(config)
        self.dynamic_planes: Planes | None = None
        # (static, dynamic, their combined set): planes() of the sets it was built from
        self._planes_cache: tuple[Planes | None, Planes | None, Planes | None] | None = None
        # background_hulls: (static set, dynamic set, their planes() set, deadline) waiting for
        # its kept dual hull while the set in use stays (set_environment_planes)
        self._incoming: tuple[Planes | None, Planes | None, Planes | None, float] | None = None
        #: how long such a set may wait [s] (0: used from the next tick on, as without a build)
        self.plane_swap_wait = PLANE_SWAP_WAIT
        self.dynamic_obstacles: list[Obstacle] = []
        self.stamps = StampMonitor()
        self.counters = EngineCounters()
        self._apply(config)
        self._locked = self.robot.locked_values()  # followed from joint_states (read)
        if warm_up:  # the first computation pays one-off costs (imports, allocations)
            q0 = self.robot.neutral()
            self.compute(q0, np.zeros(self.robot.n), 0)
            self.counters = EngineCounters()

    # ------------------------------------------------------------------ setup
    def _resolve_base_frame(self, name: str) -> tuple[str, _RigidTransform | None]:
        root = self.robot.base_frame
        if not name or name == root:
            return root, None
        model = self.robot.model
        try:
            frame = model.frames[self.robot.frame_id(name)]
        except ModelError as exc:
            raise EngineError(f"base_frame: {exc}") from None
        if frame.parentJoint != 0:
            raise EngineError(f"base_frame {name!r} moves with joint "
                              f"{model.names[frame.parentJoint]!r}: it must be fixed to {root!r}")
        root_pose = model.frames[self.robot.frame_id(root)].placement
        pose = root_pose.inverse() * frame.placement
        return name, _RigidTransform(np.array(pose.rotation), np.array(pose.translation))

    def _resolve_envelopes(self, entries: Sequence[str]) -> tuple[_Envelope, ...]:
        frames = set(self.robot.frame_names())
        boxes = self.robot.link_boxes() if any(":" not in e for e in entries) else ()
        out = []
        for entry in entries:
            if ":" in entry:
                a, b = entry.split(":", 1)
                for f in (a, b):
                    if f not in frames:
                        raise EngineError(f"envelope_links {entry!r}: no frame {f!r}")
                out.append(_Envelope(entry, (Segment(entry, a, b),)))
                continue
            if entry not in frames:
                raise EngineError(f"envelope_links: {entry!r} is not a link of the robot model")
            mine = tuple(b for b in boxes if b.frame == entry)
            if not mine:
                raise EngineError(f"envelope_links: link {entry!r} has no collision geometry; "
                                  "use 'frame_a:frame_b' for a segment envelope")
            out.append(_Envelope(entry, mine))
        return tuple(out)

    def _resolve_arm(self, config: NodeConfig) -> list[LinkSpec] | None:
        """Links of the whole-arm envelope: envelope_links', else by arm_geometry (None: the
        core's default, every moving link's collision boxes)."""
        if config.envelope_links:
            return [link for env in self._envelopes for link in env.links]
        if config.arm_geometry == "boxes":
            return None
        model = self.robot.model
        chain = [name for name in self.robot.joint_names if model.existFrame(name)]
        chain.append(self.robot.tip_frame)
        return [Segment(f"{a}:{b}", a, b) for a, b in zip(chain, chain[1:])]

    def _apply(self, config: NodeConfig) -> None:
        """Build the computer and options of the run-time parameters of ``config``.

        Everything is built first and assigned last, so a rejected change leaves the engine as
        it was."""
        try:
            options = ReachableSpaceOptions(
                horizon=config.horizon, tolerance=config.tolerance, backend=config.backend,
                planes=None, time_limit=config.time_limit or None, model=config.model,
                nonlinear_preset=config.nonlinear_preset,
                plane_method=config.plane_method, obstacle_margin=config.obstacle_margin,
                torques=False)   # no output carries them (ReachablePolytope has none)
            cube_limits = CartesianLimits(v_max=config.cube_max_velocity,
                                          a_max=config.cube_max_acceleration)
        except (OptionsError, ValueError) as exc:
            raise ConfigError(str(exc)) from exc
        static_planes = config.static_planes()
        static_obstacles = config.static_obstacles()
        robot = self.robot
        computer: ReachableSpaceComputer | None = getattr(self, "_computer", None)
        payload_key = (config.payload_mass, config.payload_com, config.payload_inertia)
        if payload_key != getattr(self, "_payload_key", None):
            if hasattr(self, "_payload_key"):  # at construction build_robot set it already
                robot = robot.with_payload(config.payload())
            computer = ReachableSpaceComputer(robot, options,
                                              background_hulls=self._background_hulls)
        assert computer is not None  # built at construction, kept while the payload is the same
        self._options, self._cube_limits, self._static_planes = options, cube_limits, static_planes
        self._static_obstacles = static_obstacles
        self.robot, self._computer, self._payload_key = robot, computer, payload_key
        self.config = config
        self._take_incoming()   # (its set was combined with the static planes of before)
        # rebuilt with the planes at the next tick
        self._tick_options: ReachableSpaceOptions | None = None

    def update(self, config: NodeConfig) -> None:
        """Apply a run-time parameter change (validated NodeConfig)."""
        changed = self.config.changed(config)
        fixed = sorted(changed - RUNTIME_PARAMETERS)
        if fixed:
            raise EngineError(f"read-only parameters cannot change at run time: {fixed}")
        self._apply(config)

    # ------------------------------------------------------------------ planes
    def set_environment_planes(self, planes: Planes | None) -> None:
        """The latest environment_planes set, in the output base frame (None clears it).

        The combined set is built here (the message's callback), not on the tick. With
        background_hulls its kept dual hull starts building now in a thread (clipped,
        obstacle-free ticks only: separating planes make a new set every tick); while that
        build runs, planes already in use stay in use, and the new set replaces them at the
        first tick after the build (~15 ms for 10,000 planes), at most PLANE_SWAP_WAIT later:
        its first ticks then clip through its kept hull instead of clipping cold on the tick
        (4-16 ms for 10,000 planes). Otherwise (no planes in use, no build) it is used from the
        next tick on.
        """
        new = planes if planes is not None and len(planes) else None
        combined = self._combined(self._static_planes, new)
        in_use = self.planes() is not None
        building = False
        if self.config.plane_method != "lp" and not self.active_obstacle_count:
            building = self._computer.prepare_planes(combined)
        if building and in_use:
            # a set replacing one that waits keeps its deadline: a stream of sets faster
            # than their builds still brings a newer set into use PLANE_SWAP_WAIT after the
            # first of them (a fresh deadline each time would hold the old set for ever)
            waiting = self._incoming
            deadline = (waiting[3] if waiting is not None
                        else time.monotonic() + self.plane_swap_wait)
            self._incoming = (self._static_planes, new, combined, deadline)
            return
        self._incoming = None
        self._use_planes(new, combined)

    def _use_planes(self, dynamic: Planes | None, combined: Planes | None) -> None:
        """Make ``dynamic`` the set in use (``combined``: planes() of it, the same object)."""
        self.dynamic_planes = dynamic
        self._planes_cache = (self._static_planes, dynamic, combined)
        self._tick_options = None

    def _take_incoming(self, ready: Callable[[Planes | None], bool] | None = None) -> None:
        """The waiting set (set_environment_planes) in use now, if any; with ``ready``, only
        once ``ready(its combined set)`` or its deadline has passed."""
        incoming = self._incoming
        if incoming is None:
            return
        static, dynamic, combined, deadline = incoming
        if ready is not None and not ready(combined) and time.monotonic() < deadline:
            return
        self._incoming = None
        if static is self._static_planes:
            self._use_planes(dynamic, combined)
        else:   # the static planes changed since (update): combined again by planes()
            self.dynamic_planes, self._tick_options = dynamic, None

    @property
    def input_frames(self) -> tuple[str, ...]:
        """Frame names an input (planes, obstacles) may be expressed in: the base frame with or
        without ``frame_prefix``, or empty (the prefixed name last)."""
        return ("", self.base_frame, self.config.frame_id(self.base_frame))

    def set_environment_obstacles(self, obstacles: Sequence[Obstacle] | None) -> None:
        """The latest environment_obstacles set, in the output base frame (None/empty clears
        it)."""
        self.dynamic_obstacles = list(obstacles or ())
        self._take_incoming()   # separating planes make a new set every tick: nothing to wait for
        self._tick_options = None

    def obstacles(self) -> ObstacleSet | None:
        """Static + dynamic obstacles in the model root frame (None when there are none)."""
        obs = [*self._static_obstacles, *self.dynamic_obstacles]
        if not obs:
            return None
        oset = ObstacleSet(obs)
        return self._transform.obstacles_to_root(oset) if self._transform is not None else oset

    def apply_environment_planes(self, frame_id: str, planes: Planes | None) -> str | None:
        """Take the planes of one environment_planes message expressed in ``frame_id``.

        They must be in the base frame (its name with or without ``frame_prefix``, or empty);
        otherwise they are ignored and the reason is returned (the previous set stays).
        """
        allowed = self.input_frames
        if frame_id not in allowed:
            return (f"environment_planes in frame {frame_id!r} ignored: they must be in the base "
                    f"frame {allowed[2]!r}")
        self.set_environment_planes(planes)
        return None

    def planes(self) -> Planes | None:
        """Static + dynamic planes in the model root frame (what the computation uses); built
        once per change of either set (validating 10,000 rows costs ~1 ms) and the same object
        until then (the computer keeps a plane set's dual hull by identity)."""
        key = (self._static_planes, self.dynamic_planes)
        cached = self._planes_cache
        if cached is not None and cached[0] is key[0] and cached[1] is key[1]:
            return cached[2]
        out = self._combined(*key)
        self._planes_cache = (key[0], key[1], out)
        return out

    def _combined(self, static: Planes | None, dynamic: Planes | None) -> Planes | None:
        """The static and dynamic sets as one set in the model root frame (planes())."""
        cached = self._planes_cache
        if cached is not None and cached[0] is static and cached[1] is dynamic:
            return cached[2]
        sets = [p for p in (static, dynamic) if p is not None]
        if not sets:
            return None
        if self._transform is not None:
            sets = [self._transform.planes_to_root(p) for p in sets]
        # one set is used as it is: validated already (its unit rows normalised again cost
        # ~1 ms for 10,000 planes in the message's callback)
        return sets[0] if len(sets) == 1 else Planes(np.vstack([p.A for p in sets]),
                                                     np.concatenate([p.b for p in sets]))

    @property
    def active_plane_count(self) -> int:
        # counted, not built: planes() validates every row again (~1 ms for 10,000 planes,
        # in the node's diagnostics callback each period, on the tick thread)
        return sum(len(p) for p in (self._static_planes, self.dynamic_planes) if p is not None)

    @property
    def pending_plane_count(self) -> int:
        """Planes of a newer set that waits for its kept hull (set_environment_planes) while
        the set in use (active_plane_count) stays; 0 when none waits."""
        waiting = self._incoming
        return len(waiting[1]) if waiting is not None and waiting[1] is not None else 0

    @property
    def active_obstacle_count(self) -> int:
        return len(self._static_obstacles) + len(self.dynamic_obstacles)

    # ------------------------------------------------------------------ ticks
    def read(self, names: Sequence[str], position: Sequence[float],
             velocity: Sequence[float], stamp_ns: int) -> JointReading:
        """Validate one joint state (module docstring of app.joint_input); counts the outcome."""
        reading = read_joint_state(names, position, velocity, self.robot.joint_names,
                                   self.robot.limits, self.config.joint_limit_margin)
        if reading.ok:
            why = self.stamps.check(stamp_ns)
            if why is not None:
                reading = JointReading(problem=STAMP_BACKWARDS, reason=why)
        if reading.ok and self._locked:
            self._follow_locked_joints(names, position)
        counters = self.counters
        counters.read += 1
        if reading.problem is not None:
            counters.rejected[reading.problem] += 1
        for note in reading.notes:
            counters.corrected[note] += 1
        return reading

    def _follow_locked_joints(self, names: Sequence[str], position: Sequence[float]) -> None:
        """Locked joints between the root and the chain (a torso, a lift) take their value from
        the joint state when it names them: the model is rebuilt when one moved by more than
        LOCKED_JOINT_TOLERANCE since the model was built."""
        index = {n: i for i, n in enumerate(names)}
        moved = {}
        for name, value in self._locked.items():
            i = index.get(name)
            if i is None:
                continue
            new = float(position[i])
            if math.isfinite(new) and abs(new - value) > LOCKED_JOINT_TOLERANCE:
                moved[name] = new
        if not moved:
            return
        try:
            robot = self.robot.with_locked_values(moved)
        except ReachableSpaceError:  # never fatal: keep the model as it is
            self.counters.relock_failed += 1
            return
        self._locked.update(moved)
        self.robot = robot
        self._computer = ReachableSpaceComputer(robot, self._options,
                                                background_hulls=self._background_hulls)
        self.counters.relocked += 1

    def compute(self, q: np.ndarray, dq: np.ndarray, stamp_ns: int, notes: str = "",
                on_end_effector: Callable[[Polytope], None] | None = None) -> TickResult:
        """Every polytope at (q, dq); ``notes`` (input corrections) are added to status messages.

        ``on_end_effector(p)`` is called as soon as the end-effector polytope is ready, before
        the envelopes are computed (the node publishes it right away: lower latency).
        """
        t0 = time.perf_counter()
        if self._incoming is not None:   # a new plane set whose kept hull is being built
            comp = self._computer
            self._take_incoming(lambda planes: not comp.building(planes))
        if self._tick_options is None:  # planes or options changed since the last tick
            self._tick_options = self._options.replace(planes=self.planes(),
                                                       obstacles=self.obstacles())
        opts, comp = self._tick_options, self._computer
        ee = self._finish(comp.compute(q, dq, options=opts), notes)
        if on_end_effector is not None:
            t_callback = time.perf_counter()
            on_end_effector(ee)
            t0 += time.perf_counter() - t_callback  # publishing is not part of compute_ms
        polys = [ee]
        for env in self._envelopes:
            if len(env.links) == 1:
                polys.append(comp.compute_link(q, dq, env.links[0], options=opts))
                polys[-1].frame = env.name
            else:
                polys.append(comp.compute_arm(q, dq, links=env.links, options=opts,
                                              name=env.name))
        if self.config.arm_envelope:
            polys.append(comp.compute_arm(q, dq, links=self._arm_links, options=opts,
                                          name="arm"))
        cube = (comp.compute_cube(q, dq, limits=self._cube_limits, options=opts)
                if self.config.cube_publish else None)
        polys = [ee] + [self._finish(p, notes) for p in polys[1:]]
        cube = self._finish(cube, "") if cube is not None else None
        self.counters.computed += 1
        self.counters.statuses[polys[0].status.name] += 1
        return TickResult(stamp_ns, polys, cube, (time.perf_counter() - t0) * 1e3)

    def process(self, names: Sequence[str], position: Sequence[float],
                velocity: Sequence[float], stamp_ns: int) -> TickResult | None:
        """read + compute; None when the state is rejected (see ``counters``)."""
        reading = self.read(names, position, velocity, stamp_ns)
        if not reading.ok:
            return None
        assert reading.q is not None and reading.dq is not None  # an ok reading has both
        return self.compute(reading.q, reading.dq, stamp_ns, reading.note_text)

    def _finish(self, p: Polytope, notes: str) -> Polytope:
        """Express in the output base frame, add input notes, and never let a NaN through."""
        if self._transform is not None:
            p = self._transform.polytope(p, self.base_frame)
        if p.status in (Status.OK, Status.DEGENERATE) and not p.is_finite():
            p = Polytope(status=Status.FAILED, status_message="non-finite numbers in the result",
                         frame=p.frame, base_frame=p.base_frame, kind=p.kind, horizon=p.horizon,
                         tolerance=p.tolerance, compute_ms=p.compute_ms)
        if notes:
            p.status_message = f"{p.status_message}; {notes}" if p.status_message else notes
        return p

