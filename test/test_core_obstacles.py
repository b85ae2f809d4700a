"""Obstacles -> separating planes (core/obstacles.py) and the polytopes cut by them."""
from __future__ import annotations

import numpy as np
import pytest

from reachable_space_ros.core import (
    ReachableSpaceComputer,
    ReachableSpaceOptions,
    RobotModel,
    StateEvaluator,
    Status,
)
from reachable_space_ros.core.link_envelope import Segment
from reachable_space_ros.core.obstacles import Obstacle, ObstacleError, ObstacleSet, parse_obstacle


def _surface_samples(ob: Obstacle, rng, n=400) -> np.ndarray:
    """Points of the obstacle (its surface and inside), base frame."""
    u = rng.uniform(-1, 1, (n, 3))
    if ob.kind == "box":
        local = 0.5 * np.asarray(ob.size) * np.sign(u) * np.where(
            np.abs(u) == np.abs(u).max(axis=1, keepdims=True), 1.0, np.abs(u))
    elif ob.kind == "sphere":
        local = ob.size[0] * u / np.linalg.norm(u, axis=1, keepdims=True)
    elif ob.kind == "cylinder":
        ang = np.arctan2(u[:, 1], u[:, 0])
        local = np.stack([ob.size[0] * np.cos(ang), ob.size[0] * np.sin(ang),
                          0.5 * ob.size[1] * u[:, 2]], axis=1)
    else:
        return ob.points
    return local @ ob.rotation.T + ob.position


def _scene(rng, around):
    return [
        Obstacle.box("table", (1.0, 1.0, 0.05), around + [0.0, 0.0, -0.3]),
        Obstacle.box("tilted", (0.1, 0.2, 0.3), around + [0.25, 0.1, 0.0], (0.3, 0.1, 0.2, 0.9)),
        Obstacle.sphere("ball", 0.06, around + [-0.2, 0.15, 0.05]),
        Obstacle.cylinder("post", 0.04, 0.5, around + [0.0, -0.25, 0.0], (0.5, 0, 0, 0.8)),
        Obstacle.convex("cloud", around + [0.05, 0.3, 0.2] + rng.normal(size=(500, 3)) * 0.03),
    ]


@pytest.mark.parametrize("margin", [0.0, 0.02])
def test_planes_separate_every_obstacle_from_the_geometry(margin):
    rng = np.random.default_rng(1)
    x = np.array([0.4, 0.0, 0.5])
    obs = _scene(rng, x)
    oset = ObstacleSet(obs)
    for geom in (x[None], np.array([x, x + [0.05, 0.05, 0.05]]),
                 x + rng.uniform(-0.03, 0.03, (8, 3))):
        sep = oset.planes_for(geom, margin)
        assert len(sep.planes) == len(obs) and not sep.skipped
        A, b = sep.planes.A, sep.planes.b
        assert (geom @ A.T <= b + 1e-9).all()                       # the geometry is allowed
        for ob, a, bi in zip(obs, A, b):
            pts = _surface_samples(ob, rng)
            assert (pts @ a >= bi + margin - 1e-7).all(), ob.name   # the obstacle is not
        # each plane touches its obstacle (inflated by the margin): not needlessly conservative
        for ob, a, bi in zip(obs, A, b):
            if ob.kind in ("box", "convex"):
                assert (_surface_samples(ob, rng, 4000) @ a).min() <= bi + margin + 5e-3


def _coal_planes(obs, p, margin):
    """The separating planes of the point p by coal's distance queries alone (the reference of
    the closed forms): rows, touching and skipped names."""
    import coal

    point, req, res = coal.Sphere(0.0), coal.DistanceRequest(), coal.DistanceResult()
    rows, touching, skipped = [], [], []
    for o in obs:
        kind = {"box": coal.Box, "sphere": coal.Sphere, "cylinder": coal.Cylinder}[o.kind]
        shape = kind(*o.size)
        res.clear()
        dist = coal.distance(shape, coal.Transform3s(o.rotation, o.position), point,
                             coal.Transform3s(np.eye(3), p), req, res)
        c_o = np.asarray(res.getNearestPoint1())
        d = np.asarray(res.getNearestPoint2()) - c_o
        if dist <= margin:
            touching.append(o.name)
        if dist <= 0 or np.linalg.norm(d) < 1e-12:
            skipped.append(o.name)
            continue
        n = d / np.linalg.norm(d)
        rows.append(np.append(-n, -(n @ c_o + margin)))
    return np.reshape(rows, (-1, 4)), tuple(touching), tuple(skipped)


def test_closed_forms_of_one_point_equal_coal():
    """Boxes, spheres and cylinders against one point (a frame's origin) are computed in closed
    form, all at once: the same planes, touching and skipped obstacles as coal's queries, for
    points outside, within the margin and inside."""
    rng = np.random.default_rng(4)
    obs = []
    for i in range(12):
        obs += [Obstacle.box(f"box{i}", rng.uniform(0.05, 0.3, 3), rng.uniform(-0.4, 0.4, 3),
                             rng.normal(size=4)),
                Obstacle.sphere(f"ball{i}", rng.uniform(0.03, 0.2), rng.uniform(-0.4, 0.4, 3)),
                Obstacle.cylinder(f"post{i}", rng.uniform(0.03, 0.2), rng.uniform(0.05, 0.5),
                                  rng.uniform(-0.4, 0.4, 3), rng.normal(size=4))]
    oset = ObstacleSet(obs)
    inside = 0
    for p in rng.uniform(-0.6, 0.6, (150, 3)):
        sep = oset.planes_for(p[None], 0.02)
        rows, touching, skipped = _coal_planes(obs, p, 0.02)
        assert (sep.touching, sep.skipped) == (touching, skipped)
        inside += len(skipped)
        got = np.zeros((0, 4)) if sep.planes is None else sep.planes.as_rows()
        np.testing.assert_allclose(got, rows, rtol=0, atol=1e-9)
    assert inside > 0   # some points inside an obstacle: the skipped path is exercised


def test_inside_an_obstacle_is_reported_and_skipped():
    oset = ObstacleSet([Obstacle.sphere("ball", 0.1, [0, 0, 0]),
                        Obstacle.box("near", (0.1, 0.1, 0.1), [0.2, 0, 0])])
    sep = oset.planes_for(np.zeros((1, 3)), margin=0.2)
    assert sep.skipped == ("ball",)
    assert sep.touching == ("ball", "near")
    assert len(sep.planes) == 1
    assert "inside obstacle(s) ball" in sep.note() and "near" in sep.note()


def test_parse_obstacle_and_errors():
    box = parse_obstacle("box 0.5 0 0.2 0.4 0.3 0.1")
    assert box.kind == "box" and box.size == (0.4, 0.3, 0.1)
    np.testing.assert_allclose(box.position, [0.5, 0, 0.2])
    cyl = parse_obstacle("cylinder 0 0 0 0.1 0.5 0 0.7071068 0 0.7071068")
    np.testing.assert_allclose(cyl.rotation @ [0, 0, 1], [1, 0, 0], atol=1e-6)
    assert parse_obstacle("points 0 0 0 1 0 0 0 1 0 0 0 1").points.shape == (4, 3)
    for bad in ("", "cone 0 0 0 1", "sphere 0 0 0", "sphere 0 0 0 -1", "box 0 0 0 1 1 nan",
                "points 0 0", "box 0 0 0 1 1 1 0 0 0 0"):
        with pytest.raises(ObstacleError):
            parse_obstacle(bad)


@pytest.fixture(scope="module")
def panda():
    return RobotModel.panda()


Q0 = np.array([0, -0.3, 0, -2, 0, 1.9, 0.7])


def test_polytopes_exclude_the_obstacles(panda):
    """End effector (clipped) and a link segment (in-LP): every vertex on the robot's side of
    every obstacle's plane, so no obstacle point is inside the polytope."""
    ev = StateEvaluator(panda)
    ev.evaluate(Q0, np.zeros(panda.n))
    x = ev.point(panda.tip_frame).x
    rng = np.random.default_rng(2)
    obs = [Obstacle.box("table", (1.0, 1.0, 0.05), x + [0, 0, -0.12]),
           Obstacle.sphere("ball", 0.04, x + [0.1, 0.05, 0.0]),
           Obstacle.convex("cloud", x + [-0.05, -0.12, 0.03] + rng.normal(size=(300, 3)) * 0.01)]
    comp = ReachableSpaceComputer(panda, ReachableSpaceOptions(warm_start=False))
    free = comp.compute(Q0, np.zeros(panda.n))
    opts = comp.options.replace(obstacles=ObstacleSet(obs), obstacle_margin=0.01)
    for poly in (comp.compute(Q0, np.zeros(panda.n), options=opts),
                 comp.compute(Q0, np.zeros(panda.n), options=opts.replace(plane_method="clip")),
                 comp.compute_link(Q0, np.zeros(panda.n),
                                   Segment("hand", "panda_link7", "panda_hand_tcp"),
                                   options=opts)):
        assert poly.status == Status.OK, poly.status_message
        for ob in obs:
            pts = _surface_samples(ob, rng)
            # no obstacle point satisfies all the polytope's half-spaces
            assert not poly.contains(pts, tol=-1e-9).any(), ob.name
    assert comp.compute(Q0, np.zeros(panda.n), options=opts).volume < free.volume
