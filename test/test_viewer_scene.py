"""viewer/scene.py: the polytope read from its CDR bytes, and its foxglove.SceneUpdate."""
from __future__ import annotations

import numpy as np
import pytest

from reachable_space_ros.core import ReachableSpaceComputer, ReachableSpaceOptions
from reachable_space_ros.core.robot_model import RobotModel
from reachable_space_ros.ros.messages import polytope_to_cdr, polytope_to_msg
from reachable_space_ros.viewer.scene import (
    LIGHT,
    SHADE_MIN,
    face_colours,
    read_polytope_mesh,
    read_polytope_summary,
)

RGBA = (0.1, 0.5, 1.0, 0.35)


@pytest.fixture(scope="module")
def polytopes():
    robot = RobotModel.panda()
    comp = ReachableSpaceComputer(robot, ReachableSpaceOptions(horizon=0.15))
    q = 0.5 * (robot.limits.q_min + robot.limits.q_max)
    ok = comp.compute(q, np.zeros(robot.n))
    empty = comp.compute(q, np.full(robot.n, 5.0))   # beyond the velocity limits: EMPTY
    return ok, empty


def test_mesh_read_from_bytes_is_the_message(polytopes) -> None:
    for p in polytopes:
        data = polytope_to_cdr(p, 1_234_567_890_123, "panda_link0")
        msg = polytope_to_msg(p, 1_234_567_890_123, "panda_link0")
        mesh = read_polytope_mesh(data)
        assert (mesh.stamp_ns, mesh.frame_id, mesh.frame) == (
            1_234_567_890_123, "panda_link0", msg.frame)
        np.testing.assert_array_equal(mesh.vertices, [(v.x, v.y, v.z) for v in msg.vertices]
                                      or np.zeros((0, 3)))
        np.testing.assert_array_equal(mesh.triangles.ravel(), msg.triangles)
        np.testing.assert_array_equal(mesh.normals, [(n.x, n.y, n.z) for n in msg.normals]
                                      or np.zeros((0, 3)))
        assert (mesh.volume, mesh.status) == (msg.volume, msg.status)
        # the live status's reader (arrays skipped): the same stamp, volume and status
        assert read_polytope_summary(data) == (1_234_567_890_123, msg.volume, msg.status)
        for cut in (3, 40, len(data) // 2):   # within the fields the scene reads
            with pytest.raises(ValueError):
                read_polytope_mesh(data[:cut])
            with pytest.raises(ValueError):
                read_polytope_summary(data[:cut])
    assert polytopes[1].status.name == "EMPTY"


def test_scene_update_one_colour_per_face(polytopes) -> None:
    from reachable_space_ros.viewer.scene import scene_update

    mesh = read_polytope_mesh(polytope_to_cdr(polytopes[0], 5, "panda_link0"))
    colours = face_colours(mesh, RGBA)
    assert colours.shape == (len(mesh.triangles), 4)
    # each triangle takes the shade of its facet's normal (coplanar triangles: one colour)
    V, T = mesh.vertices, mesh.triangles
    own = np.cross(V[T[:, 1]] - V[T[:, 0]], V[T[:, 2]] - V[T[:, 0]])
    facet = mesh.normals[np.argmax(own @ mesh.normals.T, axis=1)]
    shade = SHADE_MIN + (1 - SHADE_MIN) * np.clip(facet @ LIGHT, 0, 1)
    np.testing.assert_allclose(colours[:, :3], np.outer(shade, RGBA[:3]))
    assert len(np.unique(colours, axis=0)) > 3 and (colours[:, 3] == RGBA[3]).all()
    update = scene_update(mesh, RGBA)
    assert len(update.encode()) > 24 * 3 * len(T)   # the points are in it
    empty = read_polytope_mesh(polytope_to_cdr(polytopes[1], 5, "panda_link0"))
    assert len(scene_update(empty, RGBA).encode()) < 100   # an entity without triangles
