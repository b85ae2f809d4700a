"""`model: outer`: a convex polytope guaranteed to contain every position the robot can reach.

The set bounded is the ``any`` semantics (docs/EVALUATION.md): every position x(t), t ∈ [0, t_h],
of a point of the robot from the state (q, q̇), under any torque profile within the torque box,
with the joint positions and velocities within their limits at every step, under the nonlinear
dynamics (eq. 18) and the environment planes. The bound rests on two facts only, both
independent of the dynamic model (masses, payload, friction, the torque limits: these can only
shrink the set, so the bound holds whatever they are):

1. **Joint intervals.** With q̇_i within [q̇_min,i, q̇_max,i] at every step, the simulation's
   position update q_k+1 = q_k + (q̇_k + q̇_k+1) Δt / 2 (core/simulation.py; as well any update by
   a velocity within the limits, and continuous time) moves joint i by at most
   [q̇_min,i Δt, q̇_max,i Δt] per step, so for every t ∈ [0, t_h]

       q_i(t) ∈ I_i = [max(q_min,i, q_i + q̇_min,i t_h), min(q_max,i, q_i + q̇_max,i t_h)].

2. **The exact image of the joint box, bounded by a rotational sweep.** For a revolute chain the
   point is x = T_1(q_1) ... T_n(q_n) p with T_j(q) = P_j Rot(a_j, q) (P_j the joint placement).
   Rotations are linear, so for any finite set S, Rot(a, θ) conv(S) = conv(Rot(a, θ) S), and

       {T_j(θ) s : θ ∈ I_j, s ∈ conv(S)} ⊂ conv(∪_{s ∈ S} P_j arc_j(s)),

   with arc_j(s) the circular arc of s about a_j over I_j. Split I_j into m equal pieces of
   at most ``max_arc_step`` rad (< π); the tangents to the arc at the m + 1 piece ends bound a
   polygon containing the arc (each tangent touches it between its crossings with the
   neighbouring tangents), whose corners are the arc's two end points and the m crossings of
   consecutive tangents (at each piece's mid angle, radius ρ / cos(half piece)): m + 2 points
   per point of S cover its arc exactly (no sampling), and a point on the axis stays one point.
   Sweeping from the tip to the base, joint by joint (points of several links are merged at
   the joint they share; a set of more than 800 points (2000 on the qhull path) is cut to its
   hull's vertices and, with more than ``MAX_VERTICES`` of them, replaced by the vertices of
   its support polytope {x | u·x <= max_S u·x} in 200 fixed directions, which contains it),
   gives a finite set whose convex hull contains x(q) for every q in the box, hence every
   reachable position.
   Its excess over CH({x(q) : q ∈ box}) is the tangent-point bulge, at most a factor
   1/cos(max_arc_step/2) - 1 (1.7 % at 0.37 rad) of each arc's radius, and the support
   polytopes' corners (long horizons only).

The polytope is that hull (above ``MAX_VERTICES`` vertices its support polytope) cut by the
environment planes (the positions obeying them lie in both). The arc covers and the hulls run in
C (core/_outer.c: the quickhull of core/_hull3.c, the GIL released; every swept point lies
within 1e-11 half extents of the hull; the support polytope by the dual quickhull of
core/clipping.py); qhull and numpy are the fallback on numerical trouble and the reference
(``OuterBound(native=False)``, the path before the C one: the same volumes within 1e-9,
tested).

What the bound does not use: the torque limits and the dynamics. A per-joint acceleration bound
cannot help on arms like the Panda: the exact largest |q̈_i| = |(M⁻¹(τ − C q̇ − g))_i| over the
torque box *at the start state alone* (so a lower bound of any valid bound over a box) is 300 to
5000 rad/s² (the light directions of M: joints 1 and 3, say, counter-rotating), so each joint
can reach its velocity limit within 0.5-8 ms and even that perfect bound narrows the joint
intervals by at most 10 % (median 2-4 %) at 0.05 s and 3 % at 0.15 s (``benchmarks/
bench_outer.py`` prints it). What the torque limits do bound is the *coupled* motion, which
needs a joint set that is not a box (docs/CORE.md, "The outer bound": the momentum inequality
and why it is not used yet). Only revolute joints are bounded (a prismatic joint changes the
lengths): a model with another joint type gives FAILED.

No torque reaches a vertex of this set (it is an outer bound): ``torques`` is empty.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from types import ModuleType
from typing import cast

import numpy as np
import pinocchio as pin
from scipy.spatial import ConvexHull, HalfspaceIntersection, QhullError

from .clipping import chebyshev_center, clip_hull, halfspace_mesh
from .errors import ReachableSpaceError
from .hull import _KEY_WEIGHTS, HullGeometry, _qhull, convex_hull
from .nonlinear import fibonacci_directions
from .planes import Planes
from .robot_model import JointLimits, ModelError, RobotModel

__all__ = ["DEFAULT_ARC_STEP", "OuterBound", "OuterError", "OuterResult", "joint_intervals"]

#: largest angle [rad] covered by one arc piece (its tangent point bulges 1/cos(step/2) - 1, at
#: most 1.7 %); 0.37 rather than session 10's 0.35 puts the 1.0875 rad of joints 1-4 at 0.25 s
#: into 3 pieces instead of 4 (5 cover points per point instead of 6): -24 % of the hulls'
#: instructions there for +2.2 % volume (docs/CORE.md, "Session 11"); the same pieces, so the
#: same polytope, at 0.05 and 0.15 s
DEFAULT_ARC_STEP = 0.37
#: point sets larger than this are cut to their hull's vertices between two joints: by qhull
#: (``native=False``), and by the C hull (cheaper per call, so it pays from fewer points: its
#: cost follows the points it reads; the hull, so the polytope, is the same; 800 rather than
#: 1000 cuts the 900 points of joint 3 at 0.25 s)
_REDUCE_ABOVE = 2000
_REDUCE_ABOVE_NATIVE = 800
#: a hull with more vertices is replaced by its support polytope in _CAP_DIRECTIONS directions
#: (which contains it), so that long horizons publish meshes of bounded size
MAX_VERTICES = 1000
_CAP_DIRECTIONS = fibonacci_directions(200)
#: adjacent hull triangles whose unit normals agree within this (and offsets within this many
#: half extents) are one facet (the C hull; qhull's rows are merged by rounding to 9 decimals)
_MERGE_TOL = 1e-9

try:   # the C arc cover and hull (core/_outer.c); without the build, numpy and qhull
    from . import _outer
except ImportError:  # pragma: no cover - the extension is built by setup.py
    _native_outer: ModuleType | None = None
else:   # a build older than one of the functions used here is no build (qhull then)
    _native_outer = _outer if all(hasattr(_outer, f) for f in
                                  ("outer_cover", "outer_hull", "outer_support")) else None


class OuterError(ReachableSpaceError, ValueError):
    """The outer bound cannot be computed (a joint that is not revolute, a flat result)."""


def joint_intervals(q: np.ndarray, limits: JointLimits,
                    horizon: float) -> tuple[np.ndarray, np.ndarray]:
    """(lo, hi): every q(t), t ∈ [0, t_h], of a trajectory keeping the velocity limits at every
    step lies in [lo, hi] (fact 1 of the module docstring), within the position limits.
    """
    lo = np.maximum(limits.q_min, q + limits.dq_min * horizon)
    hi = np.minimum(limits.q_max, q + limits.dq_max * horizon)
    return np.minimum(lo, q), np.maximum(hi, q)


def _pieces(lo: float, hi: float, step: float) -> int:
    """The number m of equal arc pieces of at most ``step`` rad over [lo, hi] (0: no width)."""
    width = hi - lo
    return 0 if width <= 0.0 else max(1, math.ceil(width / step))


def _arc_maps(axis: np.ndarray, lo: float, hi: float, step: float) -> np.ndarray:
    """(A, 3, 3) linear maps L with {L s} the cover points of the arc of s (``_arc_cover``):
    Rot(axis, lo), Rot(axis, hi) and, per piece, its mid-angle rotation scaled by 1/cos(half
    piece) across the axis.
    """
    m = _pieces(lo, hi, step)
    if m == 0:
        angles, scale = np.array([lo]), np.array([1.0])
    else:
        half = 0.5 * (hi - lo) / m
        angles = np.concatenate([[lo, hi], lo + half * (2.0 * np.arange(m) + 1.0)])
        scale = np.concatenate([[1.0, 1.0], np.full(m, 1.0 / math.cos(half))])
    aa = np.outer(axis, axis)
    K = np.array([[0.0, -axis[2], axis[1]], [axis[2], 0.0, -axis[0]],
                  [-axis[1], axis[0], 0.0]])
    c = (np.cos(angles) * scale)[:, None, None]
    s = (np.sin(angles) * scale)[:, None, None]
    return aa[None] + c * (np.eye(3) - aa)[None] + s * K[None]


def _arc_cover(S: np.ndarray, axis: np.ndarray, lo: float, hi: float,
               step: float, place: np.ndarray | None = None) -> np.ndarray:
    """Points whose hull contains every Rot(axis, θ) s, θ ∈ [lo, hi], s ∈ conv(S): for each s
    off the axis, the arc's two end points and the crossings of the tangents at the ends of
    ``m`` equal pieces (the polygon circumscribing the arc: each crossing at the piece's mid
    angle and radius ρ / cos(half piece)); a point on the axis once (it does not move).
    ``place``: a rotation applied to the result (the joint's placement).
    """
    L = _arc_maps(axis, lo, hi, step)
    if place is not None:
        L = place @ L
    perp = S - np.outer(S @ axis, axis)
    moves = (perp * perp).sum(axis=1) > 1e-24 * (1.0 + (S * S).sum(axis=1))
    if len(L) == 1 or moves.all():
        return (S @ L.transpose(2, 0, 1).reshape(3, -1)).reshape(-1, 3)
    fixed = S[~moves] @ L[0].T
    swept = (S[moves] @ L.transpose(2, 0, 1).reshape(3, -1)).reshape(-1, 3)
    return np.vstack([fixed, swept])


def _placed_cover(S: np.ndarray, axis: np.ndarray, lo: float, hi: float, step: float,
                  rotation: np.ndarray, translation: np.ndarray, native: bool) -> np.ndarray:
    """``_arc_cover`` of S placed by the joint's placement (rotation, translation): in C
    (core/_outer.c, the same points in the same order) when built and ``native``.
    """
    if not native or _native_outer is None:
        return _arc_cover(S, axis, lo, hi, step, rotation) + translation
    m = _pieces(lo, hi, step)
    S = np.ascontiguousarray(S, dtype=float)
    out = np.empty((len(S) * (m + 2 if m else 1), 3))
    n = _native_outer.outer_cover(S, axis, float(lo), float(hi), m, rotation, translation, out)
    return out[:n]


def _hull_native(S: np.ndarray, mesh: bool) -> tuple[np.ndarray, HullGeometry | None] | None:
    """(vertex indices into S, ascending; the hull as HullGeometry when ``mesh``) by the C
    quickhull (core/_outer.c: every point of S within 1e-11 half extents of it, facets merged
    within _MERGE_TOL), or None: not built, flat, or numerical trouble (qhull decides).
    """
    if _native_outer is None:
        return None
    S = np.ascontiguousarray(S, dtype=float)
    n = len(S)
    k = 2 * n if mesh else 0
    vidx = np.empty(n, dtype=np.int32)
    T = np.empty((k, 3), dtype=np.int32)
    TF = np.empty(k, dtype=np.int32)
    normals = np.empty((k, 3))
    offsets = np.empty(k)
    st, nv, nt, nk, volume = _native_outer.outer_hull(S, mesh, _MERGE_TOL, vidx, T, TF,
                                                      normals, offsets)
    if st != 0:
        return None
    idx = vidx[:nv].astype(np.intp)
    if not mesh:
        return idx, None
    return idx, HullGeometry(vertices=S[idx], triangles=T[:nt].astype(np.intp),
                             normals=normals[:nk], offsets=offsets[:nk], volume=float(volume),
                             dimension=3,
                             source_indices=idx, triangle_facets=TF[:nt].astype(np.intp))


def _reduce(S: np.ndarray, native: bool = False, above: int | None = None) -> np.ndarray:
    """The vertices of conv(S) (the C hull when built and ``native``, else qhull) when S has
    more than ``above`` points (default _REDUCE_ABOVE_NATIVE with ``native``, else
    _REDUCE_ABOVE), else S (S itself when it cannot be hulled: flat or tiny); above
    MAX_VERTICES vertices of more than _REDUCE_ABOVE points, those of its support polytope
    (``_support_vertices``): both paths cap the same sets.
    """
    if above is None:
        above = _REDUCE_ABOVE_NATIVE if native else _REDUCE_ABOVE
    if len(S) <= above:
        return S
    found = _hull_native(S, False) if native else None
    if found is not None:
        V = S[found[0]]
    else:
        try:
            V = S[_qhull(S, False).vertices]
        except (QhullError, ValueError):
            return S
    if len(V) <= MAX_VERTICES or len(S) <= _REDUCE_ABOVE:   # (as the qhull path: no cap)
        return V
    return _support_vertices(V, native)


@dataclass(frozen=True)
class _Hull:
    """qhull's triangulated hull of ``points`` (the fields of scipy's ConvexHull that
    ``_geometry`` reads), from the lighter private binding of core/hull.py.
    """

    points: np.ndarray
    vertices: np.ndarray
    simplices: np.ndarray
    equations: np.ndarray
    volume: float


def _hull(S: np.ndarray) -> _Hull | None:
    """The hull of S, None when qhull cannot build it (flat or too few points)."""
    try:
        tri = _qhull(S, False)
    except (QhullError, ValueError):
        return None
    V = S[tri.simplices]
    c = S[tri.vertices].mean(axis=0)
    volume = float(np.abs(np.einsum("fd,fd->f", np.cross(V[:, 1] - c, V[:, 2] - c),
                                    V[:, 0] - c)).sum() / 6.0)
    return _Hull(S, tri.vertices, tri.simplices, tri.equations, volume)


def _support_polytope(V: np.ndarray, directions: np.ndarray) -> np.ndarray:
    """The vertices of {x | u·x <= max_V u·x, u ∈ directions}, which contains conv(V) (V: the
    vertices of a 3-D hull, so their mean is an interior point).
    """
    b = (V @ directions.T).max(axis=0)
    return HalfspaceIntersection(np.hstack([directions, -b[:, None]]),
                                 V.mean(axis=0)).intersections


def _support_mesh(V: np.ndarray) -> HullGeometry | None:
    """The support polytope of V in the _CAP_DIRECTIONS (``_support_polytope``) as a mesh by
    the C dual quickhull of core/clipping.py (its facets the directions' rows), or None (not
    built, or numerical trouble).
    """
    if _native_outer is None:
        return None
    V = np.ascontiguousarray(V, dtype=float)
    b = np.empty(len(_CAP_DIRECTIONS))
    _native_outer.outer_support(V, _CAP_DIRECTIONS, b)   # (BLAS threads: slower under load)
    found = halfspace_mesh(_CAP_DIRECTIONS, b, V.mean(axis=0), float(np.ptp(V, axis=0).max()))
    if found is None:
        return None
    verts, tris, facets, rows, volume = found
    return HullGeometry(vertices=verts, triangles=tris, normals=_CAP_DIRECTIONS[rows],
                        offsets=b[rows], volume=volume, dimension=3,
                        source_indices=np.arange(len(verts)), triangle_facets=facets)


def _support_vertices(V: np.ndarray, native: bool) -> np.ndarray:
    """The vertices of V's support polytope (``_support_polytope``; by ``_support_mesh`` when
    ``native`` and it succeeds).
    """
    g = _support_mesh(V) if native else None
    return g.vertices if g is not None else _support_polytope(V, _CAP_DIRECTIONS)


def _facet_rows(equations: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(first, facet): the index of the first triangle of each facet (the triangles whose
    plane rows agree to 9 decimals, qhull's triangles of one plane), in order of first
    appearance, and each triangle's facet in that order. One stable sort of a linear key of
    the rows (core/hull.py's), a lexicographic one if two different rows share a key.
    """
    E = np.round(equations, 9)
    key = E @ _KEY_WEIGHTS   # equal rows have equal keys; sorting one key is cheap
    order = np.argsort(key, kind="stable")
    Es = E[order]
    new = np.empty(len(E), dtype=bool)
    new[:1] = True
    new[1:] = (Es[1:] != Es[:-1]).any(axis=1)
    if (new[1:] & (key[order][1:] == key[order][:-1])).any():   # two rows share a key
        order = np.lexsort(E.T[::-1])
        Es = E[order]
        new[1:] = (Es[1:] != Es[:-1]).any(axis=1)
    group = np.empty(len(E), dtype=np.intp)
    group[order] = np.cumsum(new) - 1
    lead = order[new]   # stable sort: the smallest triangle index of each group
    rank = np.empty(len(lead), dtype=np.intp)
    by_first = np.argsort(lead)
    rank[by_first] = np.arange(len(lead))
    return lead[by_first], rank[group]


def _geometry(hull: ConvexHull | _Hull) -> HullGeometry:
    """The hull of qhull as core/hull.py's HullGeometry (also the input of ``clipping.clip_hull``):
    its vertices, triangles wound outward, and one unit row per facet (qhull's triangles of one
    plane merged).
    """
    V = hull.points[hull.vertices]
    remap = np.full(len(hull.points), -1)
    remap[hull.vertices] = np.arange(len(hull.vertices))
    tri = remap[hull.simplices]
    n = hull.equations[:, :3]
    e = np.einsum(
        "fd,fd->f", np.cross(V[tri[:, 1]] - V[tri[:, 0]], V[tri[:, 2]] - V[tri[:, 0]]), n
    )
    tri[e < 0] = tri[e < 0][:, ::-1]
    first, facets = _facet_rows(hull.equations)
    return HullGeometry(vertices=V, triangles=tri, normals=n[first].copy(),
                        offsets=-hull.equations[first, 3], volume=float(hull.volume),
                        dimension=3, source_indices=np.asarray(hull.vertices, dtype=np.intp),
                        triangle_facets=facets)


class OuterBound:
    """Outer bounds of the positions of robot points (module docstring); one per robot.

    The chain (parents, placements, joint axes) is read once from the Pinocchio model.

    Parameters
    ----------
    robot : RobotModel
        The arm (revolute joints only; others give FAILED in ``compute``).
    max_arc_step : float
        Largest angle [rad] one arc piece covers, in (0, 1]; the tangent polygon of a piece of
        angle a bulges by 1/cos(a/2) - 1 of the radius (module docstring, fact 2).
    native : bool
        True: the arc cover and hulls in C (core/_outer.c) when built, qhull only as the fallback
        of flat or numerically hard sets; False: numpy and qhull throughout (the reference: the
        same polytope, volumes within 1e-9).
    reduce_above : int, optional
        A swept set of more points is cut to its hull's vertices before the next joint
        (default: 800 on the C path, 2000 on qhull's). The hull's vertices are the same for any
        value: only the cost changes (benchmarks/bench_outer.py --tables arcs) and, at long
        horizons, which sets the 200-direction cap replaces.
    """

    def __init__(self, robot: RobotModel, max_arc_step: float = DEFAULT_ARC_STEP,
                 native: bool = True, reduce_above: int | None = None) -> None:
        if not (0.0 < max_arc_step <= 1.0):
            raise OuterError(f"max_arc_step must be in (0, 1] rad, got {max_arc_step!r}")
        if reduce_above is not None and reduce_above < 4:
            raise OuterError(f"reduce_above must be at least 4 points, got {reduce_above!r}")
        model = robot.model
        self.robot = robot
        self.step = float(max_arc_step)
        #: the C arc cover and hulls (core/_outer.c) when built; False: numpy and qhull
        #: throughout (the reference of the tests and of benchmarks/bench_outer.py)
        self.native = bool(native) and _native_outer is not None
        self.reduce_above = reduce_above
        self._parents = [int(p) for p in model.parents]
        self._place = [pin.SE3(model.jointPlacements[j]) for j in range(model.njoints)]
        self._rot = [np.ascontiguousarray(p.rotation, dtype=float) for p in self._place]
        self._trans = [np.ascontiguousarray(p.translation, dtype=float) for p in self._place]
        self._idx_q = [int(model.joints[j].idx_q) if j else -1 for j in range(model.njoints)]
        self._supports = [[int(k) for k in model.supports[j]][1:] for j in range(model.njoints)]
        self._axes = self._joint_axes(model)
        self._frames: dict[str, tuple[int, pin.SE3]] = {}

    @staticmethod
    def _joint_axes(model: pin.Model) -> list[np.ndarray | None]:
        """The unit rotation axis of every joint in its own frame (None: the universe), read from
        its motion subspace; OuterError if a joint is not a 1-dof revolute joint.
        """
        data = model.createData()
        axes: list[np.ndarray | None] = [None]
        for j in range(1, model.njoints):
            joint = model.joints[j]
            if joint.nv != 1 or joint.nq != 1:
                raise OuterError(f"joint {model.names[j]!r} is not a 1-dof joint")
            v = np.zeros(model.nv)
            v[joint.idx_v] = 1.0
            pin.forwardKinematics(model, data, pin.neutral(model), v)
            rel = data.v[j]   # only joint j moves: its frame's velocity is its motion subspace
            w, lin = np.array(rel.angular), np.array(rel.linear)
            if abs(np.linalg.norm(w) - 1.0) > 1e-9 or np.linalg.norm(lin) > 1e-9:
                raise OuterError(f"joint {model.names[j]!r} is not revolute: the outer model "
                                 "bounds revolute joints only")
            axes.append(w / np.linalg.norm(w))
        return axes

    def _frame(self, name: str) -> tuple[int, pin.SE3]:
        cached = self._frames.get(name)
        if cached is None:
            model = self.robot.model
            if not model.existFrame(name):
                raise ModelError(f"frame {name!r} not in the model")
            frame = model.frames[model.getFrameId(name)]
            cached = self._frames[name] = (int(frame.parentJoint), pin.SE3(frame.placement))
        return cached

    def vertices(self, q: np.ndarray, horizon: float, frames, offsets) -> np.ndarray:
        """Points (base frame) whose convex hull contains every position of the points
        (frames[i], offsets[i]) over t ∈ [0, t_h] (module docstring).
        """
        lo, hi = joint_intervals(np.asarray(q, float), self.robot.limits, horizon)
        sets: dict[int, list[np.ndarray]] = {}
        for name, off in zip(frames, offsets):
            jid, placement = self._frame(name)
            sets.setdefault(jid, []).append(placement.act(np.asarray(off, float)).reshape(1, 3))
        joints = sorted({k for j in sets for k in self._supports[j]}, reverse=True)
        for j in joints:   # children have larger indices than their parents
            parts = sets.pop(j)
            S = _reduce(parts[0] if len(parts) == 1 else np.vstack(parts), self.native,
                        self.reduce_above)
            i = self._idx_q[j]
            axis = cast(np.ndarray, self._axes[j])  # a moving joint: revolute, so an axis
            placed = _placed_cover(S, axis, lo[i], hi[i], self.step, self._rot[j],
                                   self._trans[j], self.native)
            sets.setdefault(self._parents[j], []).append(placed)
        parts = sets[0]
        return parts[0] if len(parts) == 1 else np.vstack(parts)

    def _bounded_hull(self, S: np.ndarray) -> HullGeometry | None:
        """The hull of S; with more than MAX_VERTICES vertices, its support polytope in the
        _CAP_DIRECTIONS (which contains it). By the C hull (core/_outer.c) and the C support
        mesh when ``native`` and they succeed, else qhull. None: qhull cannot hull S (flat).
        """
        found = _hull_native(S, True) if self.native else None
        if found is not None:
            g = cast(HullGeometry, found[1])
            if len(g.vertices) <= MAX_VERTICES:
                return g
            capped = _support_mesh(g.vertices)
            if capped is not None:
                return capped
            hull = _hull(_support_polytope(g.vertices, _CAP_DIRECTIONS))
            return None if hull is None else _geometry(hull)
        hull = _hull(S)
        if hull is not None and len(hull.vertices) > MAX_VERTICES:
            hull = _hull(_support_polytope(S[hull.vertices], _CAP_DIRECTIONS))
        return None if hull is None else _geometry(hull)

    def polytope(self, q: np.ndarray, horizon: float, frames, offsets,
                 planes: Planes | None) -> OuterResult | None:
        """The outer polytope: the hull of ``vertices``, cut by the planes. None: the planes
        exclude every reachable position.
        """
        S = self.vertices(q, horizon, frames, offsets)
        g = self._bounded_hull(S)
        if g is not None and g.volume > 1e-15:
            return cut(g, planes)
        # flat: core/hull.py handles every dimension
        if planes is not None and planes.b.size:
            S = S[(S @ planes.A.T <= planes.b).all(axis=1)]
            if not len(S):
                return None
        g = convex_hull(S)
        return OuterResult(g.vertices, g.triangles, g.normals, g.offsets, float(g.volume),
                           g.dimension)


def cut(hull: HullGeometry, planes: Planes | None) -> OuterResult | None:
    """A full-dimensional hull cut by the planes (``clipping.clip_hull`` without witnesses,
    exact); None: empty. OuterError when the planes leave a flat piece.
    """
    V = hull.vertices   # (the points of the cap when the hull was capped)
    if planes is None or planes.b.size == 0 or (V @ planes.A.T <= planes.b).all():
        return OuterResult.from_geometry(hull)
    clipped = clip_hull(hull, None, planes.A, planes.b)
    if clipped is not None:
        return OuterResult.from_geometry(clipped.hull)
    # empty, or flat (clip_hull cannot tell): the Chebyshev depth decides
    A = np.vstack([hull.normals, planes.A])
    b = np.concatenate([hull.offsets, planes.b])
    found = chebyshev_center(A, b, V.min(axis=0), V.max(axis=0))
    if found is None:
        return None
    if found[1] <= 1e-6 * float(np.ptp(V, axis=0).max()):
        raise OuterError("the environment planes leave a flat piece of the outer bound")
    raise OuterError("the clipping of the outer bound failed numerically")


@dataclass(frozen=True)
class OuterResult:
    """Both representations of the outer polytope (as core/hull.py's HullGeometry)."""

    vertices: np.ndarray    # (N, 3)
    triangles: np.ndarray   # (F, 3) counter-clockwise seen from outside
    normals: np.ndarray     # (K, 3) unit, non-redundant
    offsets: np.ndarray     # (K,)
    volume: float
    dimension: int

    @classmethod
    def from_geometry(cls, g: HullGeometry) -> OuterResult:
        """From core/hull.py's HullGeometry (the clipped hull of ``clipping.clip_hull``)."""
        return cls(g.vertices, g.triangles, g.normals, g.offsets, float(g.volume), g.dimension)
