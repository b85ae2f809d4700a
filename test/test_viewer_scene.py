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
    # the wire writer's bytes decode, with the advertised schema, to the SDK's own message
    scene_class = _scene_class()
    for p, stamp_ns in ((polytopes[0], 1_234_567_890_123), (polytopes[0], 5),
                        (polytopes[1], 1_234_567_890_123)):   # EMPTY: an entity, no triangles
        mesh = read_polytope_mesh(polytope_to_cdr(p, stamp_ns, "panda_link0"))
        decoded = scene_class.FromString(scene_update(mesh, RGBA))
        assert decoded == scene_class.FromString(_sdk_scene(mesh).encode())
        assert len(decoded.entities[0].triangles) == (p.status.name == "OK")


def _scene_class():
    """The protobuf class of foxglove.SceneUpdate built from the schema the view advertises."""
    from google.protobuf import descriptor_pb2, descriptor_pool, message_factory

    from reachable_space_ros.viewer.scene import SCENE_SCHEMA

    assert SCENE_SCHEMA.encoding == "protobuf" and SCENE_SCHEMA.name == "foxglove.SceneUpdate"
    files = list(descriptor_pb2.FileDescriptorSet.FromString(SCENE_SCHEMA.data).file)
    pool, added = descriptor_pool.DescriptorPool(), set()
    while files:  # each file after its dependencies
        for f in [f for f in files if set(f.dependency) <= added]:
            pool.Add(f)
            added.add(f.name)
            files.remove(f)
    return message_factory.GetMessageClass(pool.FindMessageTypeByName("foxglove.SceneUpdate"))


def _sdk_scene(mesh):
    """The same scene made of the SDK's message objects (the reference of the wire writer)."""
    from foxglove.messages import (
        Color,
        Point3,
        Pose,
        Quaternion,
        SceneEntity,
        SceneUpdate,
        Timestamp,
        TriangleListPrimitive,
        Vector3,
    )

    primitives = []
    if len(mesh.triangles):
        corners = mesh.vertices[mesh.triangles].reshape(-1, 3)
        colours = np.repeat(face_colours(mesh, RGBA), 3, axis=0)
        primitives.append(TriangleListPrimitive(
            pose=Pose(position=Vector3(x=0.0, y=0.0, z=0.0),
                      orientation=Quaternion(x=0.0, y=0.0, z=0.0, w=1.0)),
            points=[Point3(x=x, y=y, z=z) for x, y, z in corners.tolist()],
            colors=[Color(r=r, g=g, b=b, a=a) for r, g, b, a in colours.tolist()]))
    sec, nsec = divmod(mesh.stamp_ns, 1_000_000_000)
    return SceneUpdate(entities=[SceneEntity(
        timestamp=Timestamp(sec, nsec), frame_id=mesh.frame_id, id=mesh.frame,
        frame_locked=True, triangles=primitives)])
