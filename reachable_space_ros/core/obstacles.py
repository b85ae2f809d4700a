"""Obstacles -> environment planes, one separating plane per obstacle and per geometry, each tick.

The reachable space is a convex polytope, so it cannot go around an obstacle; what it can do is
stay on the near side of one. For a convex obstacle O and the current geometry G of the moving
part (the frame's origin, a link's segment or box, the whole arm), both convex and disjoint, the
closest points c_O ∈ O, c_G ∈ G define the separating plane

    n = (c_G - c_O) / |c_G - c_O|,        O ⊆ {x | n.x <= n.c_O}     (c_O is O's support along n)

and the environment half-space  n.x >= n.c_O + margin,  i.e.  (-n).x <= -(n.c_O + margin)
(eq. 8 with A_e = -n^T, b_e = -(n.c_O + margin)). The polytope cut by one such plane per obstacle
(core/clipping.py) is a convex region that contains the current geometry (when it is further
than `margin` from every obstacle) and excludes every obstacle inflated by `margin`.

This is conservative: it keeps the side of each obstacle facing the robot's current geometry and
drops the rest of the reachable space, including places beyond or beside an obstacle that the
robot could reach by going around it; and a non-convex obstacle (a mesh, a point cloud) is
replaced by its convex hull. The plane moves with the geometry every tick, so the region
follows the robot. A geometry already within `margin` of (or inside) an obstacle gets no
separating plane with the current position on its side: that obstacle is reported in
`ObstaclePlanes.touching` and, when they intersect, its plane is skipped.

Distances and closest points are computed by coal (the Flexible Collision Library's successor,
already a dependency of Pinocchio): boxes, spheres, ellipsoids, cylinders and convex hulls
(built with scipy's qhull once per set, as coal's wheels come without qhull). For the commonest
geometry, a single point (a frame's origin), the boxes, spheres and cylinders have closed-form
closest points, computed for all of them at once in numpy (one coal query costs 10-40 µs; 50
obstacles were 0.7 ms per tick): with p_l = R^T (p - c) the point in the obstacle's frame,

    box (half sizes h):          c_l = clamp(p_l, -h, h)
    sphere (radius r):           c_l = r p_l / |p_l|
    cylinder (radius r, half length h along z):
                                 c_l = (p_l,xy min(1, r / |p_l,xy|), clamp(p_l,z, -h, h))

and c_O = c + R c_l; p inside the obstacle (|p_l - c_l| = 0, or |p_l| <= r) has distance 0.
Ellipsoids and convex hulls, and every obstacle against a segment or a hull, go to coal.
"""
from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import cast

import numpy as np

from .errors import ReachableSpaceError
from .hull import HullError, convex_hull
from .planes import Planes

__all__ = ["ObstacleError", "Obstacle", "ObstacleSet", "ObstaclePlanes", "parse_obstacle",
           "OBSTACLE_KINDS"]

#: Shapes an obstacle can have (the `obstacles` parameter and the marker types).
OBSTACLE_KINDS = ("box", "sphere", "ellipsoid", "cylinder", "convex")


class ObstacleError(ReachableSpaceError, ValueError):
    """An obstacle is malformed (non-finite numbers, a size <= 0, too few points)."""


def _rotation(quat) -> np.ndarray:
    """Rotation matrix of a quaternion (x, y, z, w), normalised (ObstacleError when zero)."""
    q = np.asarray(quat, dtype=float).reshape(4)
    norm = float(np.linalg.norm(q))
    if not np.isfinite(q).all() or norm < 1e-9:
        raise ObstacleError(f"orientation must be a non-zero finite quaternion, got {q.tolist()}")
    x, y, z, w = q / norm
    return np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
        [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
        [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])


@dataclass(frozen=True)
class Obstacle:
    """One convex obstacle in the base frame: `kind` (OBSTACLE_KINDS), `size` (box: edge
    lengths; sphere: radius; ellipsoid: 3 radii; cylinder: radius, length along its z axis;
    convex: unused), pose (`rotation` 3x3, `position` 3) and, for "convex", the hull `points`
    (base frame, pose ignored).
    """

    name: str
    kind: str
    size: tuple[float, ...] = ()
    position: np.ndarray = field(default_factory=lambda: np.zeros(3))
    rotation: np.ndarray = field(default_factory=lambda: np.eye(3))
    points: np.ndarray | None = None

    def __post_init__(self) -> None:
        if self.kind not in OBSTACLE_KINDS:
            raise ObstacleError(f"obstacle {self.name!r}: unknown kind {self.kind!r}; "
                                f"known: {OBSTACLE_KINDS}")
        need = {"box": 3, "sphere": 1, "ellipsoid": 3, "cylinder": 2, "convex": 0}[self.kind]
        size = tuple(float(s) for s in self.size)
        if len(size) != need or not all(np.isfinite(s) and s > 0 for s in size):
            raise ObstacleError(f"obstacle {self.name!r}: a {self.kind} needs {need} finite "
                                f"size(s) > 0, got {list(size)}")
        pos = np.asarray(self.position, dtype=float).reshape(3)
        rot = np.asarray(self.rotation, dtype=float).reshape(3, 3)
        if not (np.isfinite(pos).all() and np.isfinite(rot).all()):
            raise ObstacleError(f"obstacle {self.name!r}: non-finite pose")
        object.__setattr__(self, "size", size)
        object.__setattr__(self, "position", pos)
        object.__setattr__(self, "rotation", rot)
        if self.kind == "convex":
            pts = np.asarray(self.points, dtype=float).reshape(-1, 3)
            if pts.shape[0] == 0 or not np.isfinite(pts).all():
                raise ObstacleError(f"obstacle {self.name!r}: needs finite points")
            object.__setattr__(self, "points", pts)

    @classmethod
    def box(cls, name: str, size, position, quaternion=(0, 0, 0, 1)) -> Obstacle:
        """A box of full ``size`` (3,) at ``position``, rotated by ``quaternion`` (x, y, z, w)."""
        return cls(name, "box", tuple(size), np.asarray(position, float), _rotation(quaternion))

    @classmethod
    def sphere(cls, name: str, radius: float, position) -> Obstacle:
        """A sphere of ``radius`` at ``position``."""
        return cls(name, "sphere", (radius,), np.asarray(position, float))

    @classmethod
    def ellipsoid(cls, name: str, radii, position, quaternion=(0, 0, 0, 1)) -> Obstacle:
        """An ellipsoid of ``radii`` (3,) at ``position``, rotated by ``quaternion``."""
        return cls(name, "ellipsoid", tuple(radii), np.asarray(position, float),
                   _rotation(quaternion))

    @classmethod
    def cylinder(cls, name: str, radius: float, length: float, position,
                 quaternion=(0, 0, 0, 1)) -> Obstacle:
        """A cylinder of ``radius`` and ``length`` (along its z) at ``position``."""
        return cls(name, "cylinder", (radius, length), np.asarray(position, float),
                   _rotation(quaternion))

    @classmethod
    def convex(cls, name: str, points) -> Obstacle:
        """The convex hull of `points` (a point cloud, a mesh's vertices) in the base frame."""
        return cls(name, "convex", (), np.zeros(3), np.eye(3), np.asarray(points, float))

    def surface_points(self, count: int = 200) -> np.ndarray:
        """About `count` points on the obstacle's boundary whose convex hull approximates it
        from inside (box: its 8 corners; convex: its points), base frame; for pictures.
        """
        if self.kind == "convex":
            return cast(np.ndarray, self.points)
        if self.kind == "box":
            local = 0.5 * np.array([[i, j, k] for i in (-1, 1) for j in (-1, 1)
                                    for k in (-1, 1)], float) * self.size
        elif self.kind == "cylinder":
            ang = np.linspace(0, 2 * np.pi, max(count // 2, 8), endpoint=False)
            ring = np.stack([self.size[0] * np.cos(ang), self.size[0] * np.sin(ang)], axis=1)
            half = 0.5 * self.size[1]
            local = np.vstack([np.hstack([ring, np.full((ang.size, 1), z)])
                               for z in (-half, half)])
        else:  # sphere, ellipsoid: a Fibonacci sphere scaled by the radii
            i = np.arange(count) + 0.5
            z = 1.0 - 2.0 * i / count
            r = np.sqrt(1.0 - z * z)
            phi = np.pi * (3.0 - np.sqrt(5.0)) * i
            unit = np.stack([r * np.cos(phi), r * np.sin(phi), z], axis=1)
            local = unit * (np.asarray(self.size * 3 if self.kind == "sphere" else self.size))
        return local @ self.rotation.T + self.position

    def transformed(self, R: np.ndarray, p: np.ndarray) -> Obstacle:
        """The same obstacle after x -> R x + p."""
        pts = None if self.points is None else self.points @ R.T + p
        return Obstacle(self.name, self.kind, self.size, R @ self.position + p,
                        R @ self.rotation, pts)


def parse_obstacle(text: str, name: str = "") -> Obstacle:
    """One entry of the `obstacles` parameter (base frame, metres; quaternion x y z w optional):

    ``box cx cy cz sx sy sz [qx qy qz qw]``, ``sphere cx cy cz r``,
    ``cylinder cx cy cz r length [qx qy qz qw]`` (axis along its z),
    ``points x1 y1 z1 x2 y2 z2 ...`` (their convex hull).
    """
    parts = text.split()
    if not parts:
        raise ObstacleError("empty obstacle entry")
    kind, rest = parts[0].lower(), parts[1:]
    name = name or text
    try:
        nums = [float(v) for v in rest]
    except ValueError as exc:
        raise ObstacleError(f"obstacle {text!r}: {exc}") from exc
    counts = {"box": (6, 10), "sphere": (4,), "cylinder": (5, 9)}
    if kind == "points":
        if not nums or len(nums) % 3:
            raise ObstacleError(f"obstacle {text!r}: points need x y z triples")
        return Obstacle.convex(name, np.reshape(nums, (-1, 3)))
    if kind not in counts:
        raise ObstacleError(f"obstacle {text!r}: unknown shape {kind!r}; "
                            "known: box, sphere, cylinder, points")
    if len(nums) not in counts[kind]:
        raise ObstacleError(f"obstacle {text!r}: a {kind} takes "
                            f"{' or '.join(map(str, counts[kind]))} numbers, got {len(nums)}")
    c = nums[:3]
    if kind == "box":
        return Obstacle.box(name, nums[3:6], c, nums[6:10] or (0, 0, 0, 1))
    if kind == "sphere":
        return Obstacle.sphere(name, nums[3], c)
    return Obstacle.cylinder(name, nums[3], nums[4], c, nums[5:9] or (0, 0, 0, 1))


@dataclass(frozen=True)
class ObstaclePlanes:
    """The separating planes of one geometry: `planes` (None when there are none), the
    obstacles within the margin of the geometry (`touching`) and the ones intersecting it
    (`skipped`: no separating plane exists).
    """

    planes: Planes | None
    touching: tuple[str, ...] = ()
    skipped: tuple[str, ...] = ()

    def note(self) -> str:
        """A status-message note ("" when every obstacle was separated with its margin)."""
        parts = []
        if self.skipped:
            parts.append(f"inside obstacle(s) {', '.join(self.skipped)}: no separating plane")
        within = [t for t in self.touching if t not in self.skipped]
        if within:
            parts.append(f"within obstacle_margin of {', '.join(within)}")
        return "; ".join(parts)


class ObstacleSet:
    """Convex obstacles as coal shapes, built once per set (a point cloud is hulled here)."""

    def __init__(self, obstacles: Sequence[Obstacle]) -> None:
        import coal

        self._coal = coal
        self.obstacles = tuple(obstacles)
        self._request = coal.DistanceRequest()
        self._result = coal.DistanceResult()
        self._point = coal.Sphere(0.0)
        self._identity = coal.Transform3s()
        self._shapes = [self._shape(o) for o in self.obstacles]
        self._closed = _ClosedForm(self.obstacles)
        self._names = [o.name for o in self.obstacles]

    def __len__(self) -> int:
        return len(self.obstacles)

    def transformed(self, R: np.ndarray, p: np.ndarray) -> ObstacleSet:
        """The set moved by x -> R x + p."""
        return ObstacleSet([o.transformed(R, p) for o in self.obstacles])

    def _shape(self, o: Obstacle):
        coal = self._coal
        if o.kind == "convex":
            return self._convex(o.name, cast(np.ndarray, o.points)), self._identity
        tf = coal.Transform3s(o.rotation, o.position)
        if o.kind == "box":
            return coal.Box(*o.size), tf
        if o.kind == "sphere":
            return coal.Sphere(o.size[0]), tf
        if o.kind == "ellipsoid":
            return coal.Ellipsoid(*o.size), tf
        return coal.Cylinder(o.size[0], o.size[1]), tf

    def _convex(self, name: str, points: np.ndarray):
        """A coal.Convex of CH(points) (a flat or tiny cloud is thickened by 1 µm so it stays a
        solid the distance query accepts).
        """
        coal = self._coal
        pts = np.unique(np.asarray(points, float), axis=0)
        if pts.shape[0] < 4:
            pts = np.vstack([pts, pts[0] + 1e-6 * np.eye(3)])
        try:
            hull = convex_hull(pts)
            if hull.dimension < 3:
                raise HullError("flat")
        except HullError:
            jitter = 1e-6 * np.vstack([np.eye(3), -np.eye(3)])
            hull = convex_hull((pts[:, None, :] + jitter[None]).reshape(-1, 3))
        verts = coal.StdVec_Vec3s()
        for v in hull.vertices:
            verts.append(v)
        tris = coal.StdVec_Triangle()
        for a, b, c in hull.triangles:
            tris.append(coal.Triangle(int(a), int(b), int(c)))
        return coal.Convex(verts, tris)

    def geometry_shape(self, points: np.ndarray):
        """The coal shape and pose of CH(points): a point, a segment (capsule of radius 0) or
        a convex hull.
        """
        coal = self._coal
        pts = np.asarray(points, float).reshape(-1, 3)
        if pts.shape[0] == 1:
            return self._point, coal.Transform3s(np.eye(3), pts[0])
        if pts.shape[0] == 2:
            axis = pts[1] - pts[0]
            length = float(np.linalg.norm(axis))
            if length < 1e-9:
                return self._point, coal.Transform3s(np.eye(3), pts[0])
            z = axis / length
            helper = np.array([1.0, 0, 0]) if abs(z[0]) < 0.9 else np.array([0, 1.0, 0])
            x = np.cross(helper, z)
            x /= np.linalg.norm(x)
            R = np.stack([x, np.cross(z, x), z], axis=1)
            return coal.Capsule(0.0, length), coal.Transform3s(R, 0.5 * (pts[0] + pts[1]))
        return self._convex("geometry", pts), self._identity

    def planes_for(self, points: np.ndarray, margin: float = 0.0) -> ObstaclePlanes:
        """One separating plane per obstacle between it and CH(points) (module docstring):
        rows -n.x <= -(n.c_O + margin), n from the obstacle's closest point towards the
        geometry's.
        """
        count = len(self.obstacles)
        if not count:
            return ObstaclePlanes(None)
        pts = np.asarray(points, float).reshape(-1, 3)
        c_o = np.empty((count, 3))   # the obstacle's closest point
        d = np.empty((count, 3))     # from it to the geometry's closest point
        dist = np.empty(count)       # coal's distance (<= 0: intersecting)
        rest: Sequence[int] | np.ndarray = range(count)
        if pts.shape[0] == 1 or not np.ptp(pts, axis=0).any():   # one point: closed forms
            rest = self._closed.closest(pts[0], c_o, d, dist)
        if len(rest):
            coal = self._coal
            geom, gtf = self.geometry_shape(pts)
            req, res = self._request, self._result
            for i in rest:
                shape, tf = self._shapes[i]
                res.clear()
                dist[i] = coal.distance(shape, tf, geom, gtf, req, res)
                c_o[i] = res.getNearestPoint1()
                d[i] = np.asarray(res.getNearestPoint2(), float) - c_o[i]
        norm = np.sqrt(np.einsum("ij,ij->i", d, d))
        keep = (dist > 0) & (norm >= 1e-12)
        names, near = self._names, dist <= margin
        touching = tuple(names[i] for i in np.flatnonzero(near)) if near.any() else ()
        skipped = tuple(names[i] for i in np.flatnonzero(~keep)) if not keep.all() else ()
        if not keep.any():
            return ObstaclePlanes(None, touching, skipped)
        if not keep.all():
            d, c_o, norm = d[keep], c_o[keep], norm[keep]
        n = d / norm[:, None]
        b = -(np.einsum("ij,ij->i", n, c_o) + margin)
        return ObstaclePlanes(Planes.unit(-n, b), touching, skipped)


class _ClosedForm:
    """The boxes, spheres and cylinders of a set, stacked (in that order) for closest-point
    queries from one point in closed form (module docstring); the other obstacles are left to
    coal.
    """

    def __init__(self, obstacles: Sequence[Obstacle]) -> None:
        kinds = [[i for i, o in enumerate(obstacles) if o.kind == k]
                 for k in ("box", "sphere", "cylinder")]
        self.idx = np.array([i for k in kinds for i in k], dtype=np.intp)
        self.n_box, n_sphere = len(kinds[0]), len(kinds[1])
        self.n_round = self.n_box + n_sphere   # boxes, then spheres, then cylinders
        obs = [obstacles[i] for i in self.idx]
        self.centre = np.array([o.position for o in obs]).reshape(-1, 3)
        self.rot = np.array([o.rotation for o in obs]).reshape(-1, 3, 3)
        self.rot_t = np.ascontiguousarray(self.rot.transpose(0, 2, 1))
        self.half = np.array([0.5 * np.asarray(obstacles[i].size) for i in kinds[0]]
                             ).reshape(-1, 3)
        self.radius = np.array([obstacles[i].size[0] for k in kinds[1:] for i in k])
        self.half_length = np.array([0.5 * obstacles[i].size[1] for i in kinds[2]])
        self.rest = np.setdiff1d(np.arange(len(obstacles)), self.idx)

    def closest(self, p: np.ndarray, c_o: np.ndarray, d: np.ndarray,
                dist: np.ndarray) -> np.ndarray:
        """Fill c_o, d = p - c_o and dist (0 inside) of the closed-form obstacles; return the
        indices of the others.
        """
        if not self.idx.size:
            return self.rest
        local = (self.rot_t @ (p - self.centre)[:, :, None])[:, :, 0]   # R^T (p - c)
        gap = np.zeros_like(local)   # p_l - c_l
        nb, nr = self.n_box, self.n_round
        box = local[:nb]
        gap[:nb] = box - np.clip(box, -self.half, self.half)
        r = np.sqrt((local[nb:nr] ** 2).sum(axis=1))                      # spheres
        rxy = np.hypot(local[nr:, 0], local[nr:, 1])                      # cylinders
        radial = np.concatenate([r, rxy])
        out = radial > self.radius
        scale = np.where(out, 1.0 - self.radius / np.where(out, radial, 1.0), 0.0)
        gap[nb:nr] = local[nb:nr] * scale[:nr - nb, None]
        gap[nr:, :2] = local[nr:, :2] * scale[nr - nb:, None]
        z = local[nr:, 2]
        gap[nr:, 2] = z - np.clip(z, -self.half_length, self.half_length)
        gap = (self.rot @ gap[:, :, None])[:, :, 0]
        d[self.idx] = gap
        c_o[self.idx] = p - gap
        dist[self.idx] = np.sqrt((gap * gap).sum(axis=1))
        return self.rest
