"""ReachableSpaceComputer: robot state -> reachable-space polytope P_x (eq. 7/10), link envelopes
(eq. 11-13) and whole-arm envelopes, with a status instead of an exception on numeric trouble.

Pipeline of one call: Pinocchio terms (state_terms) -> y-constraints (formulation) -> plane
pruning (planes) -> LP support solver (lp_backends) -> ICHM (ichm) -> Polytope.
"""
from __future__ import annotations

import dataclasses
import logging
import time
from collections.abc import Sequence
from concurrent.futures import Future, ThreadPoolExecutor
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from . import lp_backends
from .clipping import (
    KEPT_INTERIOR,
    ClipResult,
    DualHull,
    chebyshev_center,
    clip_hull,
    clip_hull_kept,
    dual_hull,
    kept_hull_fits,
    recentred,
    violating_planes,
)
from .cube import FRANKA_PANDA_CARTESIAN, CartesianLimits, cube_polytope
from .errors import ReachableSpaceError
from .formulation import YConstraints, build_constraints, plane_rows_many
from .hull import HullGeometry
from .ichm import IchmResult, iterative_convex_hull, native_available, native_iterative_convex_hull
from .link_envelope import LinkSpec, PointSpec, Segment, UnionSupport, arm_links, envelope_points
from .nonlinear import NONLINEAR_PRESETS
from .obstacles import ObstacleSet
from .planes import PlaneError, Planes, PrunedPlanes, prune_planes_many, pruned_for
from .polytope import Polytope, Status
from .robot_model import ModelError, RobotModel

if TYPE_CHECKING:
    from .nonlinear import NonlinearModel
    from .outer import OuterBound

from .state_terms import DynamicsTerms, JointState, PointSet, StateError, StateEvaluator

__all__ = [
    "OptionsError",
    "ReachableSpaceOptions",
    "ReachableSpaceComputer",
    "EMPTY_PLANES",
    "EMPTY_LIMITS",
    "EMPTY_TOLERANCE",
    "KNOWN_BACKENDS",
    "MODELS",
    "KNOWN_MODELS",
    "check_nonlinear_preset",
    "PLANE_METHODS",
    "CLIP_MIN_PLANES",
    "CLIP_TOLERANCE",
]

_LOG = logging.getLogger(__name__)

KNOWN_BACKENDS = lp_backends.BACKENDS  # the registry of core/lp_backends.py
#: Every model of the reachable space (the ``model`` option, the CLI's ``--model``, the node's
#: ``model`` parameter): name -> what its polytope is. The one source of the list.
MODELS: dict[str, str] = {
    "linear": "the paper's linearised dynamics (eq. 7-10): an approximation, accurate up to "
              "about t_h = 0.25 s",
    "nonlinear": "every vertex reached by its own admissible constant torque under the nonlinear "
                 "dynamics (an inner set)",
    "outer": "a guaranteed outer bound of every position reachable under any torque profile "
             "within the limits (for separation distances)",
}
#: The models this version computes (the others of MODELS are planned: an OptionsError says so).
KNOWN_MODELS: tuple[str, ...] = ("linear", "nonlinear", "outer")
#: How planes enter a single-frame polytope: "clip" (ICHM on the plane-free set, then its exact
#: intersection with the planes, core/clipping.py), "lp" (every plane a row of every ICHM LP) or
#: "auto": clip when more than CLIP_MIN_PLANES planes can cut the polytope, else lp.
PLANE_METHODS = ("auto", "clip", "lp")
#: "auto" clips above this many planes that can cut the polytope (benchmarks/bench_planes.py:
#: the in-LP path is faster up to ~100 planes, the clipping from ~1,000)
CLIP_MIN_PLANES = 200
#: The plane-free ICHM of a clipped polytope runs at this fraction of the tolerance, so that the
#: clipped polytope is at least as accurate as the in-LP one (its facets kept from the
#: plane-free hull carry their gap over the whole plane-free set; bench_planes.py measures both
#: against a fine reference and pycapacity)
CLIP_TOLERANCE = 0.5
#: The two reasons an EMPTY polytope can have (the start of status_message).
# the centre of a kept dual hull lies at least this far (relative to H's size) inside every
# plane (its dual points stay well scaled)
_KEPT_PLANE_SLACK = 1e-3
# ticks a frame waits before trying again to build a kept dual hull after it could not
_KEPT_RETRY = 20
EMPTY_PLANES = "environment planes exclude every reachable point"
EMPTY_LIMITS = "joint position limits cannot be met within the horizon"
#: The emptiness decision's relative tolerance. A set is non-empty when phase 1 of the LP
#: backend finds a point within its feasibility tolerance (lp_backends.FEASIBILITY_TOLERANCE,
#: rows a.y <= b with unit a, y in rad, met to 1e-9 max(1, |b|)); when the support LPs of such a
#: set then fail (a sliver thinner than the solvers can resolve), the rows are loosened by
#: EMPTY_TOLERANCE max(1, |b|): still empty -> EMPTY, else the loosened set's polytope,
#: DEGENERATE (never FAILED).
EMPTY_TOLERANCE = 1e-8


class OptionsError(ReachableSpaceError, ValueError):
    """ReachableSpaceOptions has an invalid value."""


def check_model(model: object) -> str:
    """``model`` if it is one of KNOWN_MODELS, else OptionsError naming the valid ones."""
    valid = ", ".join(KNOWN_MODELS)
    if model in KNOWN_MODELS:
        return str(model)
    if model in MODELS:
        raise OptionsError(f"model {model!r} is not implemented yet; valid models: {valid}")
    raise OptionsError(f"unknown model {model!r}; valid models: {valid}")


def check_nonlinear_preset(name: object) -> str:
    """``name`` if it names a preset of core/nonlinear.py's NONLINEAR_PRESETS (the settings of
    ``model: nonlinear``), else OptionsError naming the valid ones.
    """
    if isinstance(name, str) and name in NONLINEAR_PRESETS:
        return name
    raise OptionsError(f"unknown nonlinear preset {name!r}; valid presets: "
                       f"{', '.join(NONLINEAR_PRESETS)}")


@dataclass(frozen=True)
class ReachableSpaceOptions:
    """How a polytope is computed (every option is validated here: OptionsError).

    The polytope is eq. 10's P_x = {x_{k+1} = J M^-1 (t_h²/2) tau + x* | tau within the torque
    limits, the velocity and position limits met at t_h (eq. 2, 4), A_e x_{k+1} <= b_e (eq. 9)},
    approximated from inside by ICHM within δ (Hausdorff distance).

    Parameters
    ----------
    horizon : float
        t_h [s], > 0: the time the constant torque is held (eq. 4).
    tolerance : float
        δ of ICHM [m], > 0: max_gap, the certified bound on the Hausdorff distance.
    backend : str
        LP support solver (KNOWN_BACKENDS); "native" falls back to "highs" when the C
        extension is not built.
    planes : Planes, tuple of (A, b), array_like or None
        Environment half-spaces A_e x <= b_e in the base frame (eq. 8), as Planes, (A, b) or
        (k, 4) rows.
    max_iterations, max_lps : int
        ICHM budgets (>= 1): query rounds and LPs. A polytope that runs out is returned
        uncertified (converged False).
    time_limit : float or None
        ICHM budget of wall time [s] (None: none).
    warm_start : bool
        Start ICHM from the previous polytope's facet normals (same frame; single frames only).
    certify_hausdorff : bool
        Certify with the Python outer-polytope certificate (core/ichm.py
        iterative_convex_hull) instead of the C vertex cones. Either way max_gap bounds the
        Hausdorff distance to the exact polytope; this one is tighter and slower.
    model : str
        Which polytope (MODELS; KNOWN_MODELS are computed): "linear" (default, the paper's).
    nonlinear_preset : str
        The settings of ``model: nonlinear``, a name of NONLINEAR_PRESETS (core/nonlinear.py):
        "default", "accurate" (more coverage of the admissible set at ~2x the CPU) or "fast".
        The other models ignore it.
    plane_method : str
        "clip" computes a single frame's polytope without the planes (warm started; refined to
        CLIP_TOLERANCE·δ when a plane cuts it) and intersects it exactly with them
        (core/clipping.py: plane facets exact, the others keep their ICHM gap); "lp" puts every
        plane in every ICHM LP (eq. 10 as written); "auto" (default) clips when more than
        CLIP_MIN_PLANES planes can cut the polytope. Envelopes (segments, boxes, arm) always
        use "lp": the hull of the clipped points' polytopes is not the clipped hull of their
        union.
    obstacles : ObstacleSet or None
        Convex obstacles in the base frame (core/obstacles.py); each computation adds one plane
        per obstacle separating it from the current geometry (the frame's origin, the link's
        points).
    obstacle_margin : float
        How far those planes move towards the geometry [m], >= 0.
    torques : bool
        Compute each vertex's joint torque (`Polytope.torques`, model linear; default True).
        False: `torques` is (0, n) and none is computed, nor the clipped vertices' witnesses
        (core/clipping.py), the same polytope otherwise (the node's engine: its messages
        carry no torques, and a 10,000-plane polytope's 6,000-14,000 vertices cost ~2 ms).
    """

    horizon: float = 0.15
    tolerance: float = 1e-3
    backend: str = "native"
    planes: Planes | None = None
    max_iterations: int = 100
    max_lps: int = 20000
    time_limit: float | None = 1.0
    warm_start: bool = True
    certify_hausdorff: bool = False
    model: str = "linear"
    nonlinear_preset: str = "default"
    plane_method: str = "auto"
    obstacles: ObstacleSet | None = None
    obstacle_margin: float = 0.0
    torques: bool = True

    def __post_init__(self) -> None:
        for name in ("horizon", "tolerance"):
            value = getattr(self, name)
            if not (isinstance(value, (int, float, np.floating)) and np.isfinite(value)
                    and value > 0):
                raise OptionsError(f"{name} must be a finite number > 0, got {value!r}")
            object.__setattr__(self, name, float(value))
        if self.backend not in KNOWN_BACKENDS:
            raise OptionsError(f"unknown backend {self.backend!r}; known: {KNOWN_BACKENDS}")
        check_model(self.model)
        check_nonlinear_preset(self.nonlinear_preset)
        if not (np.isfinite(self.obstacle_margin) and self.obstacle_margin >= 0):
            raise OptionsError(f"obstacle_margin must be a finite number >= 0, got "
                               f"{self.obstacle_margin!r}")
        if self.obstacles is not None and not isinstance(self.obstacles, ObstacleSet):
            raise OptionsError("obstacles must be an ObstacleSet")
        if self.plane_method not in PLANE_METHODS:
            raise OptionsError(f"unknown plane_method {self.plane_method!r}; known: "
                               f"{PLANE_METHODS}")
        if int(self.max_iterations) < 1 or int(self.max_lps) < 1:
            raise OptionsError("max_iterations and max_lps must be >= 1")
        if self.time_limit is not None and not (self.time_limit > 0):
            raise OptionsError(f"time_limit must be > 0 or None, got {self.time_limit!r}")
        try:
            object.__setattr__(self, "planes", Planes.coerce(self.planes))
        except PlaneError as exc:
            raise OptionsError(f"bad planes: {exc}") from exc

    def replace(self, **changes) -> ReachableSpaceOptions:
        """A copy with some options changed (validated again).

        Parameters
        ----------
        **changes
            Option names and their new values.

        Returns
        -------
        ReachableSpaceOptions
            The changed copy.
        """
        return dataclasses.replace(self, **changes)


class _Failure(Exception):
    """Internal: stop the pipeline with a status and a reason."""

    def __init__(self, status: Status, message: str) -> None:
        super().__init__(message)
        self.status = status
        self.message = message


class ReachableSpaceComputer:
    """Computes reachable-space polytopes of one robot (see the module docstring).

    One instance keeps the Pinocchio data and, per frame/link, the previous facet normals used
    as the next warm start. Not thread-safe: use one instance per thread. No method raises on
    numeric trouble or bad input: the Polytope's status (FAILED, EMPTY, DEGENERATE) and
    status_message say what happened.

    Parameters
    ----------
    robot : RobotModel
        The chain (its limits are eq. 2's).
    options : ReachableSpaceOptions, optional
        The default options of every call (default: ReachableSpaceOptions()).
    background_hulls : bool, optional
        Build a new plane set's kept dual hull (core/clipping.py; sets of more than
        CLIP_MIN_PLANES planes, warm-started frames) in a background thread (its C code
        releases the GIL) instead of on the tick: until it is ready the ticks clip without it
        (clip_hull), the same polytope up to rounding and the order of its rows, so which rows
        come first depends on the thread's timing. For the node (no tick waits ~40 ms for a
        10,000-plane hull); default False: every result depends on the inputs only.
    """

    def __init__(self, robot: RobotModel, options: ReachableSpaceOptions | None = None, *,
                 background_hulls: bool = False) -> None:
        self.robot = robot
        self.options = options or ReachableSpaceOptions()
        self.evaluator = StateEvaluator(robot)
        self._warm: dict[tuple, np.ndarray] = {}
        # per warm-started frame: its plane set and their kept dual hull (core/clipping.py),
        # or None and the ticks to wait before trying to build one again
        self._dual: dict[tuple, tuple[Planes, DualHull | None, int]] = {}
        # background_hulls: per frame, the plane set whose kept hull a thread is building
        self.background_hulls = background_hulls
        self._building: dict[tuple, tuple[Planes, Future]] = {}
        self._builder: ThreadPoolExecutor | None = None   # its one thread, on first use
        self._wanted: tuple | None = None   # (key, planes) whose build _clip_kept asked for
        # background_hulls: the set of the last prepare_planes, whose builds the ticks of
        # another set (the one still in use) leave running (app/engine.py: the set in use is
        # replaced once they are done)
        self._prepared: Planes | None = None
        # per warm-started frame: the vertex centroid of its last clipped polytope (of any
        # plane set: a hint for the next clip's interior point, checked before use)
        self._inner: dict[tuple, np.ndarray] = {}
        # per warm-started frame: its last plane-free inner hull H (background_hulls: what
        # prepare_planes builds a new plane set's kept hull about, before the next tick)
        self._free: dict[tuple, HullGeometry] = {}
        self._native_missing = False
        self._arm_spec: PointSpec | None = None
        self._native_ichm = native_available()
        self._nonlinear: NonlinearModel | None = None  # built on first use
        self._outer: OuterBound | None = None  # built on the first `model: outer` call

    # -- public entry points ----------------------------------------------------------------
    def compute(self, q, dq, frame: str | None = None,
                options: ReachableSpaceOptions | None = None, *, offset=None) -> Polytope:
        """P_x of one point at (q, dq) (eq. 10).

        Parameters
        ----------
        q, dq : array_like
            (n,) joint positions and velocities.
        frame : str, optional
            The point's frame (default: the robot's tip frame).
        options : ReachableSpaceOptions, optional
            This call's options (default: the computer's).
        offset : array_like, optional
            (3,) the point in `frame` (frame coordinates) [m]; default: the frame origin.

        Returns
        -------
        Polytope
            The inner approximation of P_x in the base frame (V-rep, H-rep, max_gap), with
            its status.
        """
        frame = frame or self.robot.tip_frame
        off = None if offset is None else np.asarray(offset, dtype=float).reshape(-1)
        label = frame if off is None else f"{frame}+{np.round(off, 6).tolist()}"

        def spec() -> PointSpec:
            if off is not None and (off.shape != (3,) or not np.isfinite(off).all()):
                raise ModelError(f"offset must be 3 finite numbers, got {offset!r}")
            offsets = np.zeros((1, 3)) if off is None else off.reshape(1, 3)
            return PointSpec((frame,), offsets, np.zeros(1, dtype=int), (frame,))
        return self._run("frame", label, q, dq, options, spec)

    def compute_frames(self, q, dq, frames: Sequence[str],
                       options: ReachableSpaceOptions | None = None) -> list[Polytope]:
        """P_x of several frame origins at one state (one set of Pinocchio passes).

        Parameters
        ----------
        q, dq : array_like
            (n,) joint positions and velocities.
        frames : sequence of str
            The frames.
        options : ReachableSpaceOptions, optional
            This call's options (default: the computer's).

        Returns
        -------
        list of Polytope
            One per frame, in order.
        """
        opts = options or self.options
        t0 = time.perf_counter()
        try:
            dyn = self._evaluate(q, dq, opts)
        except _Failure as f:
            return [self._failed("frame", fr, opts, f, t0) for fr in frames]
        out = []
        for fr in frames:
            spec = PointSpec((fr,), np.zeros((1, 3)), np.zeros(1, dtype=int), (fr,))
            out.append(self._solve("frame", fr, dyn, spec, opts, time.perf_counter()))
        return out

    def compute_link(self, q, dq, link: LinkSpec,
                     options: ReachableSpaceOptions | None = None) -> Polytope:
        """Envelope of one link: a Segment (eq. 11) or a LinkBox (eq. 13).

        The convex hull of its points' polytopes, CH(P_x1, ..., P_xk), computed by one ICHM on
        the union's support (the max of the points' supports).

        Parameters
        ----------
        q, dq : array_like
            (n,) joint positions and velocities.
        link : LinkSpec
            A Segment (two frames) or a LinkBox (8 corners in one frame).
        options : ReachableSpaceOptions, optional
            This call's options (default: the computer's).

        Returns
        -------
        Polytope
            The envelope (kind "segment" or "box").
        """
        kind = "segment" if isinstance(link, Segment) else "box"
        return self._run(kind, link.name, q, dq, options, lambda: envelope_points([link]))

    def compute_arm(self, q, dq, links: Sequence[LinkSpec] | None = None,
                    options: ReachableSpaceOptions | None = None, name: str = "arm") -> Polytope:
        """Envelope of the whole arm: CH of every link's points' polytopes (eq. 11/13), one
        ICHM.

        Parameters
        ----------
        q, dq : array_like
            (n,) joint positions and velocities.
        links : sequence of LinkSpec, optional
            The links (default: the robot's collision boxes on moving links).
        options : ReachableSpaceOptions, optional
            This call's options (default: the computer's).
        name : str
            The envelope's frame label.

        Returns
        -------
        Polytope
            The envelope (kind "arm").
        """
        return self._run("arm", name, q, dq, options,
                         lambda: envelope_points(list(links)) if links else self._arm_points())

    def _arm_points(self) -> PointSpec:
        """The default whole-arm points (the robot's moving collision boxes), built once."""
        if self._arm_spec is None:
            self._arm_spec = envelope_points(arm_links(self.robot))
        return self._arm_spec

    def compute_cube(self, q, dq, frame: str | None = None,
                     limits: CartesianLimits = FRANKA_PANDA_CARTESIAN,
                     options: ReachableSpaceOptions | None = None) -> Polytope:
        """The Cartesian-limits baseline C_x of eq. 24 for `frame` (see core/cube.py).

        Parameters
        ----------
        q, dq : array_like
            (n,) joint positions and velocities.
        frame : str, optional
            The frame (default: the robot's tip frame).
        limits : CartesianLimits
            Per-axis Cartesian velocity and acceleration limits of eq. 23 (default: the Franka
            Panda's).
        options : ReachableSpaceOptions, optional
            This call's options (its horizon; default: the computer's).

        Returns
        -------
        Polytope
            The box C_x (kind "cube").
        """
        opts = options or self.options
        frame = frame or self.robot.tip_frame
        t0 = time.perf_counter()
        try:
            self._evaluate(q, dq)
            pt = self.evaluator.point(frame)
        except _Failure as f:
            return self._failed("cube", frame, opts, f, t0)
        except ModelError as exc:
            return self._failed("cube", frame, opts, _Failure(Status.FAILED, str(exc)), t0)
        poly = cube_polytope(pt.x, pt.J @ pt.dq, opts.horizon, limits, frame=frame,
                             base_frame=self.robot.base_frame)
        poly.compute_ms = (time.perf_counter() - t0) * 1e3
        return poly

    def reset_warm_start(self) -> None:
        """Forget the previous polytopes: the next computations start cold (the default
        initial directions of ICHM).
        """
        self._warm.clear()
        self._dual.clear()
        self._building.clear()   # a build under way finishes unused
        self._prepared = None
        self._inner.clear()
        self._free.clear()
        if self._nonlinear is not None:
            self._nonlinear.reset_warm_start()

    # -- pipeline ------------------------------------------------------------------------------
    def _run(self, kind, label, q, dq, options, make_spec) -> Polytope:
        opts = options or self.options
        t0 = time.perf_counter()
        try:
            spec = make_spec()
            dyn = self._evaluate(q, dq, opts)
        except _Failure as f:
            return self._failed(kind, label, opts, f, t0)
        except ModelError as exc:
            return self._failed(kind, label, opts, _Failure(Status.FAILED, str(exc)), t0)
        return self._solve(kind, label, dyn, spec, opts, t0)

    def _evaluate(self, q, dq, opts: ReachableSpaceOptions | None = None) -> JointState:
        """The state's terms: for `model: outer` the kinematic passes only (it needs no M and
        no tau_d: core/outer.py bounds the motion by the limits), else all of them.
        """
        try:
            if opts is not None and opts.model == "outer":
                return self.evaluator.evaluate_kinematics(q, dq)
            return self.evaluator.evaluate(q, dq)
        except StateError as exc:
            raise _Failure(Status.FAILED, f"bad state: {exc}") from exc
        except Exception as exc:  # pinocchio failure on odd input
            raise _Failure(Status.FAILED, f"dynamics evaluation failed: {exc}") from exc

    def _failed(self, kind, label, opts, failure: _Failure, t0: float,
                x=None, x_free=None) -> Polytope:
        n = self.robot.n
        return Polytope(
            status=failure.status, status_message=failure.message, frame=label,
            base_frame=self.robot.base_frame, kind=kind, horizon=opts.horizon,
            tolerance=opts.tolerance, torques=np.zeros((0, n)),
            current_position=np.zeros(3) if x is None else x,
            free_position=np.zeros(3) if x_free is None else x_free,
            compute_ms=(time.perf_counter() - t0) * 1e3, backend="")

    def _make_solver(self, name: str, lower, upper, G, h, trusted: bool = False):
        """(solver, backend used): "native" falls back to "highs" when it is not built.
        The rows of G come unit-norm from formulation.py (torque rows, plane_rows); `trusted`:
        fresh finite arrays built here (lp_backends.make_solver).
        """
        if name == "native" and self._native_missing:
            name = "highs"
        try:
            return lp_backends.make_solver(name, lower, upper, G, h, normalized=True,
                                           trusted=trusted), name
        except ImportError as exc:
            if name != "native":
                raise _Failure(Status.FAILED,
                               f"LP backend {name!r} is not available: {exc}") from exc
            self._native_missing = True
            _LOG.warning("LP backend 'native' is not built (%s); using 'highs' "
                         "(build it: python setup.py build_ext --inplace)", exc)
            return lp_backends.make_solver("highs", lower, upper, G, h, normalized=True), "highs"

    def warmup(self) -> None:
        """One computation at the mid-range state, so the first real call does not pay for
        lazy imports and first-use initialisation (call it at start-up).
        """
        self.compute(self.robot.neutral(), np.zeros(self.robot.n),
                     options=self.options.replace(warm_start=False))
        try:  # the default whole-arm points (collision boxes: mesh AABBs) and one envelope
            self._arm_points()
            self.compute_arm(self.robot.neutral(), np.zeros(self.robot.n))
        except (ModelError, ValueError):  # no (usable) collision geometry: nothing to warm
            pass

    def _solve(self, kind: str, label: str, dyn: JointState, spec: PointSpec,
               opts: ReachableSpaceOptions, t0: float) -> Polytope:
        """The polytope of the points of `spec` at the evaluated state, by ``opts.model``
        (``dyn`` the DynamicsTerms of every model but `outer`'s, ``_evaluate``).
        """
        return getattr(self, _MODEL_SOLVERS[opts.model])(kind, label, dyn, spec, opts, t0)

    def _solve_nonlinear(self, kind: str, label: str, dyn: DynamicsTerms, spec: PointSpec,
                         opts: ReachableSpaceOptions, t0: float) -> Polytope:
        """``model: nonlinear`` (core/nonlinear.py): frame polytopes only."""
        if kind != "frame" or np.any(spec.offsets != 0.0):
            return self._failed(kind, label, opts, _Failure(
                Status.FAILED, "model nonlinear computes the polytope of a frame (no offset, "
                               "link or arm envelopes yet): use model linear for those"), t0)
        settings = NONLINEAR_PRESETS[opts.nonlinear_preset]
        if self._nonlinear is None or self._nonlinear.settings != settings:
            from .nonlinear import NonlinearModel  # built on first use: linear never pays it
            self._nonlinear = NonlinearModel(self.robot, settings)  # a new preset: cold start
        return self._nonlinear.compute(dyn.q, dyn.dq, dyn.tau_d, spec.frames[0], opts,
                                       label=label, t0=t0, warm_start=opts.warm_start)

    def _points(self, kind: str, spec: PointSpec, horizon: float):
        """(PointSet, current position, free position, free positions of every point): the
        frame's own, or the mean of an envelope's points.
        """
        ps = self.evaluator.points(spec.frames, spec.offsets, horizon)
        x_free_all = ps.free_positions(horizon)
        if kind == "frame":
            return ps, ps.x[0], x_free_all[0], x_free_all
        return ps, ps.x.mean(axis=0), x_free_all.mean(axis=0), x_free_all

    def _solve_linear(self, kind: str, label: str, dyn: DynamicsTerms, spec: PointSpec,
                      opts: ReachableSpaceOptions, t0: float) -> Polytope:
        x = x_free = None
        remark = ""   # notes on the obstacles (core/obstacles.py)
        try:
            ps, x, x_free, x_free_all = self._points(kind, spec, opts.horizon)
            cons = build_constraints(dyn, self.robot.limits, opts.horizon, self.robot.joint_names,
                                     native=self.evaluator.native)
            key = (kind, label)
            # warm start for single-frame polytopes only: for envelopes the previous normals
            # cost more support evaluations than they save (benchmarks/bench_reachable_space.py)
            use_warm = opts.warm_start and kind == "frame"
            warm = self._warm.get(key) if use_warm else None
            planes, remark = self._planes(opts, ps)
            pruned = None   # the planes' pruning of a single frame, shared by both paths
            if kind == "frame" and planes is not None and opts.plane_method != "lp":
                if cons.box_conflict is not None:   # as _support, before the planes
                    raise _Failure(Status.EMPTY, f"{EMPTY_LIMITS}: {cons.box_conflict}")
                kept = None
                if warm is not None:   # (a background build finished since: taken now)
                    self._kept_ready(key, planes)
                    kept = self._dual.get(key)
                # a thread builds these planes' kept hull (background_hulls): many cut H (a
                # new message's first ticks), so the clip takes the planes that cut this H
                # without the pruning (~1.3 ms for 10,000 planes), as through a kept hull
                building = self._building.get(key) if warm is not None else None
                lazy = building is not None and building[0] is planes
                # a cold computation clips the planes that cut its H, found in the whole set
                # (as `lazy`): the pruning (~2.5 ms for 10,000 planes) only when "auto" may need
                # its count (few planes) or few of them cut H (_clipped)
                lazy = lazy or (warm is None and (opts.plane_method == "clip"
                                                  or planes.b.size > CLIP_MIN_PLANES))
                if (kept is None or kept[0] is not planes or kept[1] is None) and not lazy:
                    # (with a kept dual hull of these planes the pruning waits: the clip
                    # through it needs none, it runs only when that clip cannot be used)
                    pruned = prune_planes_many(planes, ps.J[:1], x_free_all[:1],
                                               cons.support_bound, cons.support_bounds)
                late: list[tuple[np.ndarray, np.ndarray]] = []   # a pruning _clipped did
                try:
                    clipped = self._clipped(ps, x_free_all, cons, opts, planes, pruned, warm,
                                            key if use_warm else None, lazy, late)
                except lp_backends.LpError:
                    clipped = None   # a sliver: the in-LP path below decides, as without planes
                if pruned is None and late:
                    pruned = late[0]   # the in-LP path takes it: the same pruning, not twice
                if clipped is not None:
                    free, result, backend = clipped
                    if use_warm and free.hull.dimension == 3:  # the plane-free normals
                        self._warm[key] = free.hull.normals
                        if self.background_hulls:
                            self._free[key] = free.hull
                    return self._assemble(kind, label, opts, backend, result, cons, ps, x,
                                          x_free, t0, remark=remark)
            sources, backend = self._support(ps, x_free_all, cons, opts, planes, pruned=pruned)
            note = ""
            try:
                result = self._ichm(sources, opts, warm)
            except lp_backends.LpError as exc:
                # the LPs of a set that phase 1 called non-empty within the feasibility
                # tolerance failed: the set is (at most) a sliver of that thickness. Decide on
                # the rows relaxed by EMPTY_TOLERANCE: empty -> EMPTY, else its (flat) polytope
                sources, backend = self._support(ps, x_free_all, cons, opts, planes,
                                                 relax=EMPTY_TOLERANCE)
                result = self._ichm(sources, opts, None)
                note = (f"the set is thinner than the emptiness tolerance (rows relaxed by "
                        f"{EMPTY_TOLERANCE:g} relative; exact LPs: {exc})")
            poly = self._assemble(kind, label, opts, backend, result, cons, ps, x, x_free, t0,
                                  note, remark=remark)
            if poly.status == Status.OK and use_warm:
                # facet normals only: adding one direction per vertex cone halves the rounds
                # but doubles the LPs (measured)
                self._warm[key] = result.hull.normals
                if self.background_hulls and planes is None and result.hull.dimension == 3:
                    self._free[key] = result.hull   # (with planes in the LPs: not plane-free)
            return poly
        except _Failure as f:
            if remark:
                f.message = f"{f.message}; {remark}"
            return self._failed(kind, label, opts, f, t0, x, x_free)
        except ModelError as exc:
            failure = _Failure(Status.FAILED, str(exc))
            return self._failed(kind, label, opts, failure, t0, x, x_free)
        except lp_backends.LpError as exc:
            return self._failed(kind, label, opts, _Failure(
                Status.FAILED, f"LP solver failed: {exc}"), t0, x, x_free)
        except (ValueError, FloatingPointError, np.linalg.LinAlgError) as exc:
            return self._failed(kind, label, opts, _Failure(
                Status.FAILED, f"numerical failure: {exc}"), t0, x, x_free)
        except Exception as exc:  # noqa: BLE001 - the computer never raises (issue #11)
            _LOG.exception("unexpected error computing %s %s", kind, label)
            return self._failed(kind, label, opts, _Failure(
                Status.FAILED, f"internal error: {type(exc).__name__}: {exc}"), t0, x, x_free)

    def _solve_outer(self, kind: str, label: str, dyn: JointState, spec: PointSpec,
                     opts: ReachableSpaceOptions, t0: float) -> Polytope:
        """`model: outer` (core/outer.py): the guaranteed outer bound of every position of the
        points over [0, t_h] under any torque profile within the limits; no torques.
        """
        from .outer import OuterBound, OuterError  # on first use: linear never pays the import
        x = x_free = None
        try:
            _, x, x_free, _ = self._points(kind, spec, opts.horizon)
            lim, tol = self.robot.limits, 1e-9
            outside = np.flatnonzero((dyn.q < lim.q_min - tol) | (dyn.q > lim.q_max + tol)
                                     | (dyn.dq < lim.dq_min - tol) | (dyn.dq > lim.dq_max + tol))
            if outside.size:
                j = self.robot.joint_names[int(outside[0])]
                raise _Failure(Status.EMPTY, f"{EMPTY_LIMITS}: joint {j} is outside its position "
                                             "or velocity limits now")
            if self._outer is None:
                self._outer = OuterBound(self.robot)
            res = self._outer.polytope(dyn.q, opts.horizon, spec.frames, spec.offsets,
                                       opts.planes)
            if res is None:
                raise _Failure(Status.EMPTY, EMPTY_PLANES)
            total = res.vertices.sum() + res.normals.sum() + res.offsets.sum() + res.volume
            if not np.isfinite(total):
                raise _Failure(Status.FAILED, "the outer bound contains NaN or inf")
            status, msg = Status.OK, ""
            if res.dimension < 3:
                status = Status.DEGENERATE
                msg = (f"outer bound of dimension {res.dimension}: the point cannot move "
                       "in every direction within the horizon")
            return Polytope(
                vertices=res.vertices, triangles=res.triangles, normals=res.normals,
                offsets=res.offsets, volume=float(res.volume), status=status, status_message=msg,
                frame=label, base_frame=self.robot.base_frame, kind=kind, horizon=opts.horizon,
                tolerance=opts.tolerance, compute_ms=(time.perf_counter() - t0) * 1e3,
                torques=np.zeros((0, self.robot.n)), current_position=np.asarray(x, float),
                free_position=np.asarray(x_free, float), converged=True, backend="")
        except _Failure as f:
            return self._failed(kind, label, opts, f, t0, x, x_free)
        except (ModelError, OuterError) as exc:
            return self._failed(kind, label, opts, _Failure(Status.FAILED, f"outer model: {exc}"),
                                t0, x, x_free)
        except (ValueError, FloatingPointError, np.linalg.LinAlgError) as exc:
            return self._failed(kind, label, opts, _Failure(
                Status.FAILED, f"numerical failure: {exc}"), t0, x, x_free)

    @staticmethod
    def _planes(opts: ReachableSpaceOptions, ps: PointSet) -> tuple[Planes | None, str]:
        """The planes of one computation: the options' planes and one separating plane per
        obstacle between it and the current geometry CH(ps.x) (core/obstacles.py), with the
        note on obstacles within the margin.
        """
        if opts.obstacles is None or len(opts.obstacles) == 0:
            return opts.planes, ""
        sep = opts.obstacles.planes_for(ps.x, opts.obstacle_margin)
        sets = [p for p in (opts.planes, sep.planes) if p is not None]
        if not sets:
            return None, sep.note()
        if len(sets) == 1:
            return sets[0], sep.note()
        return Planes(np.vstack([p.A for p in sets]),
                      np.concatenate([p.b for p in sets])), sep.note()

    def _clipped(self, ps: PointSet, x_free: np.ndarray, cons: YConstraints,
                 opts: ReachableSpaceOptions, planes: Planes,
                 prune: tuple[np.ndarray, np.ndarray] | None, warm: np.ndarray | None,
                 key: tuple | None = None, lazy: bool = False,
                 late: list[tuple[np.ndarray, np.ndarray]] | None = None
                 ) -> tuple[IchmResult, IchmResult, str] | None:
        """(plane-free result, clipped result, backend) of one frame with planes (module
        core/clipping.py: P_x(planes) = P_x ∩ {A_e x <= b_e}), or None when the clipped inner
        polytope is empty or not full-dimensional: the in-LP path then decides (EMPTY or
        DEGENERATE from the constrained set itself, as without clipping) or when "auto" finds
        too few planes to clip.

        `prune`: prune_planes_many of the frame (kept (1, k), excluded (1,)); None when the
        frame keeps a dual hull of these planes (self._dual[key], warm started): computed here
        only if the clip through that hull cannot be used. `key`: the warm-started frame's key
        (its kept dual hull), None for a cold computation. `lazy` (with `prune` None: warm
        started while a thread builds this set's kept hull, or cold): when no kept hull
        serves, the planes that cut H are taken from the whole set, unpruned (the same rows in
        the same order as from the pruned set: a plane the pruning drops cannot cut H); an
        empty set is then found by the clip (no interior point: None, and the in-LP path
        decides). Cold with "auto", the pruning runs once at most CLIP_MIN_PLANES planes cut
        H (fewer than that many planes that can cut P_x go in-LP, as decided before); it is
        appended to `late` so that the in-LP path reuses it instead of pruning again.
        Raises _Failure(EMPTY, ...) for the same reasons and in the same order as _support.
        """
        def pruned_set(prune: tuple[np.ndarray, np.ndarray]) -> PrunedPlanes:
            p = pruned_for(planes, prune[0][0], int(prune[1][0]))
            if p.excluded_by is not None:
                raise _Failure(Status.EMPTY, EMPTY_PLANES)
            return p

        pruned = None
        if prune is not None:
            pruned = pruned_set(prune)
            if opts.plane_method == "auto" and 0 < pruned.b.size <= CLIP_MIN_PLANES:
                return None   # before any LP set is built: the in-LP path reuses `prune`
        sources, backend = self._support(ps, x_free, cons, opts, None)
        if pruned is not None and pruned.b.size == 0:
            free = self._ichm(sources, opts, warm)
            return free, free, backend
        fine = opts.replace(tolerance=opts.tolerance * CLIP_TOLERANCE)
        lps = 0
        if warm is None:
            free = self._ichm(sources, opts, None)
            if free.hull.dimension != 3:
                return None
            rows0: Planes | PrunedPlanes = planes if pruned is None else pruned
            cuts_h = violating_planes(free.hull.vertices, rows0.A, rows0.b).size
            if pruned is None and opts.plane_method == "auto" and cuts_h <= CLIP_MIN_PLANES:
                # (more cut H: more can cut P_x, "auto" clips) the pruning decides, as above
                raw = prune_planes_many(planes, ps.J[:1], x_free[:1], cons.support_bound,
                                        cons.support_bounds)
                if late is not None:
                    late.append(raw)
                pruned = pruned_set(raw)
                if 0 < pruned.b.size <= CLIP_MIN_PLANES:
                    return None
            if cuts_h == 0:
                # no plane cuts the inner hull: H ⊆ P ∩ Π ⊆ P ⊆ H + max_gap, certified as it is
                return free, free, backend
            # some plane cuts it: the kept facets carry their gap over the whole plane-free
            # set, so refine to CLIP_TOLERANCE·δ (warm started from this hull) before clipping
            lps, warm = free.lp_count, free.hull.normals
        # warm started (the previous tick's refined plane-free facets): straight at
        # CLIP_TOLERANCE·δ, one ICHM instead of two, so a warm tick never does a cold one's work
        free = self._ichm(sources, fine, warm)
        free = dataclasses.replace(free, lp_count=free.lp_count + lps)
        if free.hull.dimension != 3:
            return None
        wit = free.witnesses if opts.torques else None   # no torques: no witnesses either
        clip = self._clip_kept(key, planes, free, wit) if key is not None else None
        if clip is None:
            rows: Planes | PrunedPlanes
            if pruned is not None:
                rows = pruned
            elif lazy:
                rows = planes
            else:   # the kept dual hull could not be used: prune now
                rows = pruned = pruned_set(prune_planes_many(
                    planes, ps.J[:1], x_free[:1], cons.support_bound, cons.support_bounds))
            cut = violating_planes(free.hull.vertices, rows.A, rows.b)
            if cut.size == 0:
                self._submit_kept(key, planes, free.hull, free.hull)
                return free, free, backend
            # interior points to try before an LP: the last clipped centroid (H moves little
            # from tick to tick; of the previous plane set too, when it is still inside the new
            # one's planes), the frame's free position
            last = self._inner.get(key) if key is not None else None
            clip = clip_hull(free.hull, wit, rows.A[cut], rows.b[cut], cutting=True,
                             centres=(last, x_free[0]))
            if clip is None:
                return None
            self._submit_kept(key, planes, free.hull, clip.hull)
        if key is not None:
            self._inner[key] = clip.hull.vertices.mean(axis=0)
        # given free.witnesses, clip_hull combines them (else none: opts.torques False)
        witnesses = clip.witnesses if clip.witnesses is not None else free.witnesses[:0]
        # plane facets are exact (gap 0); the facets kept from the ICHM hull keep its bound
        gap = free.max_gap if not clip.plane_facets.all() else 0.0
        return free, dataclasses.replace(free, hull=clip.hull, witnesses=witnesses,
                                         max_gap=gap), backend

    def _clip_kept(self, key: tuple, planes: Planes, free: IchmResult,
                   witnesses: np.ndarray | None) -> ClipResult | None:
        """H ∩ Π through the kept dual hull of `planes` (core/clipping.py clip_hull_kept) for
        a set of more than CLIP_MIN_PLANES planes, built (or rebuilt) about an interior point
        of H ∩ Π when this frame has none for these planes, moved to H's centroid (recentred:
        the same faces, O(k)) when H has moved off its centre;
        None when no kept hull serves (few planes, planes leaving the region unbounded, no
        interior point deep enough in H, numerical trouble, or with background_hulls while a
        thread builds it): the caller clips without one. `witnesses`: free's (combined for the
        clipped vertices), or None (none wanted).
        """
        self._wanted = None
        if planes.b.size <= CLIP_MIN_PLANES:
            return None
        hull = free.hull
        if not self._kept_ready(key, planes):
            return None   # a thread builds it: this tick clips without it
        kept = self._dual.get(key)
        if kept is not None and kept[0] is planes and kept[1] is None:
            if kept[2] > 0:   # building one failed lately: not every tick (its cost)
                self._dual[key] = (planes, None, kept[2] - 1)
                return None
            kept = None
        dual = kept[1] if kept is not None and kept[0] is planes else None
        if dual is None or not kept_hull_fits(dual, hull):
            # none yet, or H moved off the kept centre: the same hull about a new centre (no
            # new hull), else a new hull (background_hulls: by the thread, asked for by
            # _submit_kept once this tick has clipped without it)
            if dual is None and self.background_hulls:
                self._wanted = (key, planes)
                return None
            # the last clipped centroid before a Chebyshev LP (~5 ms with 10,000 planes)
            dual = self._build_kept(planes, hull, dual, self._inner.get(key))
            self._dual[key] = (planes, dual, 0 if dual is not None else _KEPT_RETRY)
            if dual is None:
                return None
        return clip_hull_kept(hull, witnesses, dual)

    def _kept_ready(self, key: tuple, planes: Planes) -> bool:
        """False while a background build of this frame's kept hull of `planes` runs; a
        finished one becomes the frame's kept hull (or its failure, retried later); a build
        for planes replaced since is dropped.
        """
        building = self._building.get(key)
        if building is None:
            return True
        if building[0] is not planes:
            if building[0] is self._prepared:
                return True   # the next set's (prepare_planes): kept for its first tick
            building[1].cancel()   # the planes changed: that hull is of no use now
            del self._building[key]
            return True
        if not building[1].done():
            return False
        del self._building[key]
        try:
            dual = building[1].result()
        except Exception:  # noqa: BLE001 - as a hull that cannot be built: clip without it
            _LOG.exception("building a kept dual hull failed")
            dual = None
        self._dual[key] = (planes, dual, 0 if dual is not None else _KEPT_RETRY)
        return True

    def _submit_kept(self, key: tuple | None, planes: Planes, hull: HullGeometry,
                     inner: HullGeometry) -> None:
        """background_hulls: hand the build of the kept dual hull of `planes` that
        _clip_kept asked for this tick to the thread (self._building[key]), with the
        vertex centroid of this tick's H ∩ Π (`inner`) as a candidate centre.
        """
        wanted, self._wanted = self._wanted, None
        if key is None or wanted is None or wanted[0] != key or wanted[1] is not planes:
            return
        self._start_kept(key, planes, hull, inner.vertices.mean(axis=0))

    def _start_kept(self, key: tuple, planes: Planes, hull: HullGeometry,
                    hint: np.ndarray | None) -> None:
        """Hand the build of this frame's kept dual hull of `planes` about an interior point
        of H ∩ Π (`_build_kept`: H's vertex centroid, else `hint`) to the thread.
        """
        if self._builder is None:
            self._builder = ThreadPoolExecutor(1, thread_name_prefix="kept-dual-hull")
        # (its fit is checked again against the H of the tick that takes it)
        self._building[key] = (planes, self._builder.submit(
            self._build_kept, planes, hull, None, hint))

    def prepare_planes(self, planes: Planes | None) -> bool:
        """background_hulls: start building the kept dual hull of a new plane set now (the
        node calls it from the planes message's callback), for every warm-started frame whose
        last plane-free hull H is known, about H's vertex centroid or else the frame's last
        clipped centroid (each checked against the new planes, as on a tick), when more than
        CLIP_MIN_PLANES of the planes cut that H. The next tick takes the hull if the thread
        has finished it (else it clips without it and the thread goes on), so a new message's
        first ticks skip the cold clip of its cutting planes (~4-7 ms for 10,000 planes).
        `planes` must be the object the ticks' options hold (kept hulls are matched by
        identity). Nothing without background_hulls, for sets of at most CLIP_MIN_PLANES
        planes, or when the frame has this set's hull already or in progress. Ticks with
        another plane set (the one in use until this one's builds are done: app/engine.py)
        leave these builds running.

        Returns
        -------
        bool
            Whether a build of `planes` is under way (``building(planes)``).
        """
        if not self.background_hulls:
            return False
        self._prepared = planes
        if planes is None or planes.b.size <= CLIP_MIN_PLANES:
            # used at once (no build to wait for): every queued build is of a replaced set
            for _, future in self._building.values():
                future.cancel()
            self._building.clear()
            return False
        for key, hull in self._free.items():
            if violating_planes(hull.vertices, planes.A, planes.b).size <= CLIP_MIN_PLANES:
                continue   # too few cut H now to be clipped (in C, ~0.3 ms for 10,000)
            kept, building = self._dual.get(key), self._building.get(key)
            if (kept is not None and kept[0] is planes) or \
                    (building is not None and building[0] is planes):
                continue
            if building is not None:   # a hull of planes replaced since: of no use now
                building[1].cancel()
            self._start_kept(key, planes, hull, self._inner.get(key))
        return self.building(planes)

    def building(self, planes: Planes | None) -> bool:
        """background_hulls: whether a thread still builds a kept dual hull of `planes` (the
        object) for some frame.
        """
        return any(p is planes and not f.done() for p, f in self._building.values())

    @staticmethod
    def _build_kept(planes: Planes, hull: HullGeometry, old: DualHull | None,
                    hint: np.ndarray | None = None) -> DualHull | None:
        """The dual hull of `planes` about an interior point of H ∩ Π deep enough in H
        (kept_hull_fits): H's vertex centroid, else `hint` (a point of H ∩ Π), else the
        Chebyshev centre of H and the planes that cut it; `old` (the kept hull of the same
        planes about another centre) moved there when given (clipping.recentred, O(k)), else
        a new one; None when there is none.
        """
        V = hull.vertices
        size = float(np.ptp(V, axis=0).max())

        def inside(c: np.ndarray) -> bool:
            return bool((planes.b - planes.A @ c).min() > _KEPT_PLANE_SLACK * size)

        c = V.mean(axis=0)
        if not inside(c):
            if hint is not None and inside(hint) and \
                    (hull.offsets - hull.normals @ hint).min() > KEPT_INTERIOR * size:
                c = hint
            else:
                cut = violating_planes(V, planes.A, planes.b)
                cheb = chebyshev_center(np.vstack([hull.normals, planes.A[cut]]),
                                        np.concatenate([hull.offsets, planes.b[cut]]),
                                        V.min(axis=0), V.max(axis=0))
                if cheb is None or not inside(cheb[0]):
                    return None
                c = cheb[0]
        dual = recentred(old, c) if old is not None else None
        if dual is None:
            dual = dual_hull(planes.A, planes.b, c)
        return dual if dual is not None and kept_hull_fits(dual, hull) else None

    def _ichm(self, sources: _Sources, opts: ReachableSpaceOptions,
              warm: np.ndarray | None) -> IchmResult:
        """ICHM on the support of CH(∪ P_i): in C (core/_ichm.c) when every source's LPs run on
        the native simplex; else (other backends, certify_hausdorff, and the C path's
        DEGENERATE / LP / hull failures) the Python loop of core/ichm.py.
        """
        native = None
        if not opts.certify_hausdorff and self._native_ichm:
            native = sources.native_solvers()
        if native is not None:
            _, result = native_iterative_convex_hull(
                native, sources.J, sources.x_free, opts.tolerance, initial_directions=warm,
                max_iterations=opts.max_iterations, max_lps=opts.max_lps,
                time_limit=opts.time_limit, bound=sources.native_bound(),
                cuts=sources.cuts)
            if result is not None:
                return result
        return iterative_convex_hull(
            sources.oracle(), opts.tolerance, initial_directions=warm,
            max_iterations=opts.max_iterations, max_lps=opts.max_lps,
            time_limit=opts.time_limit, bounding_ball=sources.ball(),
            certify_hausdorff=opts.certify_hausdorff)

    def _support(self, ps: PointSet, x_free: np.ndarray, cons: YConstraints,
                 opts: ReachableSpaceOptions, planes: Planes | None, relax: float = 0.0,
                 pruned: tuple[np.ndarray, np.ndarray] | None = None
                 ) -> tuple[_Sources, str]:
        """The LP sources of CH(∪ P_i) with `planes` in every LP (one per reachable point) and
        the backend.

        `relax` > 0: every dense row (torque and plane) a.y <= b is loosened to
        a.y <= b + relax max(1, |b|) (the emptiness decision, see EMPTY_TOLERANCE).
        `pruned`: prune_planes_many(planes, ...) of these points when already computed.
        Raises _Failure(EMPTY, reason) when no point can be reached.
        """
        if cons.box_conflict is not None:
            raise _Failure(Status.EMPTY, f"{EMPTY_LIMITS}: {cons.box_conflict}")
        if relax > 0:
            cons = dataclasses.replace(cons, h=cons.h + relax * np.maximum(1.0, np.abs(cons.h)),
                                       zero_feasible=None, h_finite=None)
        h_finite = cons.h_finite if cons.h_finite is not None else bool(np.isfinite(cons.h).all())
        backend = opts.backend
        base = None  # the set without planes: built only when some point needs it
        cuts = None  # each source's planes in x, for the C union's bounds (_Sources.cuts)

        def base_solver():
            nonlocal base, backend
            if base is None:
                # build_constraints' own arrays, no box conflict (above): with h finite,
                # prepare_lp would only copy them (as for the plane sources below)
                base, backend = self._make_solver(backend, cons.lower, cons.upper, cons.G, cons.h,
                                                  trusted=h_finite)
            return base

        zero_box = cons.zero_feasible if cons.zero_feasible is not None else bool(
            (cons.lower <= 0).all() and (cons.upper >= 0).all() and (cons.h >= 0).all()
        )
        if planes is None or planes.b.size == 0:   # every point shares the plane-free set
            solver = base_solver()
            P = len(ps)
            keep = list(range(P)) if solver.feasible else []
            solvers = [solver] * len(keep)
            zero_ok = [zero_box] * len(keep)
        else:
            solvers, keep, zero_ok = [], [], []   # zero_ok: y = 0 feasible, x_free reachable
            # one batch for every point (the whole arm: 128), then a solver only for the points
            # some plane can cut; the others share the plane-free one
            kept, excluded = pruned if pruned is not None else prune_planes_many(
                planes, ps.J, x_free, cons.support_bound, cons.support_bounds)
            cut = np.asarray(kept.any(axis=1))
            if cut.any():   # eq. 9 rows of every point at once (formulation.plane_rows)
                G_all, h_all, rows = plane_rows_many(planes.A, planes.b, ps.J, x_free)
                rows &= kept
                trusted = h_finite
                if relax > 0:
                    h_all = h_all + relax * np.maximum(1.0, np.abs(h_all))
            cut_rows: list[np.ndarray] = []   # each kept source's plane rows (the C bounds)
            for i in range(len(ps)):
                if excluded[i] >= 0:
                    continue
                if not cut[i]:
                    solver, zero = base_solver(), zero_box
                    r = None
                else:
                    r = rows[i]
                    hp = h_all[i, r]
                    solver, backend = self._make_solver(
                        backend, cons.lower, cons.upper, np.concatenate([cons.G, G_all[i, r]]),
                        np.concatenate([cons.h, hp]), trusted=trusted)
                    zero = zero_box and bool((hp >= 0).all())
                if solver.feasible:
                    solvers.append(solver)
                    zero_ok.append(zero)
                    keep.append(i)
                    cut_rows.append(np.flatnonzero(r) if r is not None else np.zeros(0, int))
            if len(keep) > 1 and relax == 0.0 and any(c.size for c in cut_rows):
                start = np.zeros(len(keep) + 1, dtype=np.int32)
                start[1:] = np.cumsum([c.size for c in cut_rows])
                allr = np.concatenate(cut_rows)
                cuts = (start, np.ascontiguousarray(planes.A[allr]),
                        np.ascontiguousarray(planes.b[allr]))
        if not keep:
            # which family is to blame: re-solve feasibility without the planes
            if not base_solver().feasible:
                raise _Failure(Status.EMPTY, f"{EMPTY_LIMITS}: the torque limits cannot produce "
                                             "a displacement within the joint position/velocity "
                                             "limits")
            raise _Failure(Status.EMPTY, EMPTY_PLANES)
        idx = np.asarray(keep)
        J, xf = (ps.J, x_free) if idx.size == len(ps) else (ps.J[idx], x_free[idx])
        return _Sources(solvers, J, xf, np.asarray(zero_ok, dtype=bool), cons, cuts), backend

    def _assemble(self, kind, label, opts, backend, result: IchmResult, cons: YConstraints,
                  ps: PointSet, x, x_free, t0, note: str = "", remark: str = "") -> Polytope:
        """The Polytope of an ICHM result; `note`: the set is a sliver within the emptiness
        tolerance (DEGENERATE, said why); `remark`: appended to the message (obstacles).
        """
        hull = result.hull
        Y = result.witnesses[:, :cons.n]
        # y meets the torque rows to the LP's tolerance only: at tiny horizons an absolute
        # ~1e-7 rad (HiGHS) is N m of torque ((2 / t_h^2) M y); the torque reported is the
        # nearest one within the limits (it moves the vertex by J (t_h^2 / 2) M^-1 of the
        # difference: far below the tolerance)
        # (np.minimum(np.maximum()) is np.clip without its ~5 us Python wrapper: this runs per
        # polytope at 100 Hz)
        if opts.torques:
            torques = np.minimum(np.maximum(cons.torques(Y), cons.tau_mid - cons.tau_rad),
                                 cons.tau_mid + cons.tau_rad)
            check = torques.sum()
        else:
            torques, check = np.zeros((0, cons.n)), Y.sum()
        # one NaN/inf anywhere makes the sum non-finite (the values are far from overflow)
        total = (hull.vertices.sum() + hull.normals.sum() + hull.offsets.sum() + check)
        if not np.isfinite(total):
            raise _Failure(Status.FAILED, "the LP solutions contain NaN or inf")
        if hull.dimension == 3:
            status, msg = Status.OK, ""
        else:
            status = Status.DEGENERATE
            msg = {2: "flat polytope (dimension 2): the point can only move in a plane "
                      "(kinematic singularity or planes squeezing it)",
                   1: "segment polytope (dimension 1)",
                   0: "single point: the point cannot move within the horizon"}[hull.dimension]
        if note:
            status = Status.DEGENERATE  # a sliver within the emptiness tolerance
            msg = f"{msg}; {note}" if msg else note
        if not result.converged:
            uncert = (f"not certified ({result.stop_reason}): max_gap {result.max_gap:.3g} m > "
                      f"tolerance {opts.tolerance:.3g} m")
            msg = f"{msg}; {uncert}" if msg else uncert
        if remark:
            msg = f"{msg}; {remark}" if msg else remark
        return Polytope(
            vertices=hull.vertices, triangles=hull.triangles, normals=hull.normals,
            offsets=hull.offsets, volume=float(hull.volume), status=status, status_message=msg,
            frame=label, base_frame=self.robot.base_frame, kind=kind, horizon=opts.horizon,
            tolerance=opts.tolerance, lp_count=result.lp_count, max_gap=result.max_gap,
            iterations=result.iterations, compute_ms=(time.perf_counter() - t0) * 1e3,
            torques=torques, current_position=np.asarray(x, float),
            free_position=np.asarray(x_free, float), converged=result.converged,
            backend=backend, hausdorff_bound=result.hausdorff_bound)


#: model -> the ReachableSpaceComputer method computing it (one per name of KNOWN_MODELS).
_MODEL_SOLVERS: dict[str, str] = {"linear": "_solve_linear", "nonlinear": "_solve_nonlinear",
                                  "outer": "_solve_outer"}
assert set(_MODEL_SOLVERS) == set(KNOWN_MODELS) <= set(MODELS)


class _Sources:
    """The support sources of CH(∪_i P_i) (eq. 10-13): point i is x_free[i] + J[i] y over the
    set of solvers[i] (points without planes share one solver). The Python oracles, the
    bounding ball and the C path's inputs are built only when used.
    """

    __slots__ = ("solvers", "J", "x_free", "zero_ok", "cons", "cuts")

    def __init__(self, solvers: list, J: np.ndarray, x_free: np.ndarray, zero_ok: np.ndarray,
                 cons: YConstraints,
                 cuts: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None) -> None:
        self.solvers, self.J, self.x_free, self.zero_ok, self.cons = (
            solvers, J, x_free, zero_ok, cons)
        # each source's environment planes in x (start, A, b) for the C union's bounds
        # (native_iterative_convex_hull `cuts`), None without planes
        self.cuts = cuts

    def native_solvers(self) -> list | None:
        """The C solvers of every source, or None if some source is not native."""
        native = [getattr(s, "c_solver", None) for s in self.solvers]
        return None if any(c is None for c in native) else native

    def native_bound(self):
        """(mid, rad, zc, zg) of YConstraints.support_bound for the C union (None: one point,
        nothing to skip).
        """
        if len(self.solvers) == 1:
            return None
        c = self.cons
        mid = 0.5 * (c.lower + c.upper)
        return (np.where(np.isfinite(mid), mid, 0.0), 0.5 * (c.upper - c.lower),
                np.ascontiguousarray(c.y_torque_center), np.ascontiguousarray(c.y_torque_gens))

    def oracle(self):
        """The Python support oracle (for core/ichm.iterative_convex_hull)."""
        if len(self.solvers) == 1:
            return _PointSupport(self.solvers[0], self.J[0], self.x_free[0])
        return UnionSupport(self.solvers, self.J, self.x_free, self.cons.support_bound,
                            self.zero_ok)

    def ball(self) -> tuple[np.ndarray, float] | None:
        """A ball containing the union, from every point's zonotope bound along the ± axes
        (None for one point: ICHM bounds it exactly from its ± axis queries).
        """
        if len(self.solvers) == 1:
            return None
        axes = np.vstack([np.eye(3), -np.eye(3)])
        n = self.cons.n
        C = np.einsum("kd,pdn->kpn", axes, self.J).reshape(-1, n)
        bnd = (self.x_free @ axes.T).T.reshape(-1) + self.cons.support_bound(C)  # k-major
        bnd = bnd.reshape(6, -1).max(axis=1)
        if not np.isfinite(bnd).all():
            return None
        hi, lo = bnd[:3], -bnd[3:]
        return 0.5 * (hi + lo), float(np.linalg.norm(0.5 * (hi - lo)))


class _PointSupport:
    """Support oracle of one point's polytope: d -> x_free + J argmax_{y ∈ Y} (J^T d).y."""

    def __init__(self, solver, J: np.ndarray, x_free: np.ndarray) -> None:
        self.solver, self.J, self.x_free = solver, J, x_free

    def __call__(self, D: np.ndarray):
        Y, _ = self.solver.maximize(D @ self.J)
        pts = self.x_free + Y @ self.J.T
        return pts, np.einsum("kd,kd->k", D, pts), Y
