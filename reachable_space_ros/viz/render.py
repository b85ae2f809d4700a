"""Pictures: the robot as a stick figure with reachable-space polytopes, as a small PNG.

The stick figure joins the joint origins of the model (Pinocchio forward kinematics, base frame
first, tool frame last). Polytopes are drawn as translucent meshes (Poly3DCollection of their
triangles) with their facet edges (`ros.markers.facet_edges`, the same edges rviz shows);
environment planes as translucent patches clipped to the view box. Axes have equal aspect so
shapes and sizes are true. Matplotlib runs headless (Agg).
"""
from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pinocchio as pin  # noqa: E402
from mpl_toolkits.mplot3d.art3d import Line3DCollection, Poly3DCollection  # noqa: E402

from reachable_space_ros.core.errors import ReachableSpaceError  # noqa: E402
from reachable_space_ros.core.hull import convex_hull  # noqa: E402
from reachable_space_ros.core.planes import Planes  # noqa: E402
from reachable_space_ros.core.polytope import Polytope  # noqa: E402
from reachable_space_ros.core.robot_model import RobotModel  # noqa: E402
from reachable_space_ros.ros.markers import facet_edges, mesh_triangles  # noqa: E402
from reachable_space_ros.ros.topics import (  # noqa: E402
    ENVIRONMENT_OBSTACLES_TOPIC,
    ENVIRONMENT_PLANES_TOPIC,
    JOINT_STATES_TOPIC,
    absolute,
)

COLORS = ("#1f77b4", "#ff7f0e", "#2ca02c", "#d62728", "#9467bd", "#8c564b")


class RenderError(ReachableSpaceError, ValueError):
    """Nothing drawable, or bad picture options."""


@dataclass
class Layer:
    """One polytope to draw, with its colour and legend label."""

    polytope: Polytope
    color: str = COLORS[0]
    label: str = ""
    alpha: float = 0.3
    edges: bool = True


@dataclass
class Scene:
    """One panel: a robot configuration, polytopes, optional planes, points and segments."""

    robot: RobotModel
    q: np.ndarray
    layers: list[Layer] = field(default_factory=list)
    title: str = ""
    planes: Planes | None = None
    points: list[tuple[np.ndarray, str]] = field(default_factory=list)  # ((K,3), colour)
    segments: list[tuple[np.ndarray, np.ndarray, str]] = field(default_factory=list)
    obstacles: list = field(default_factory=list)  # core Obstacles, drawn as grey solids
    focus: str = "polytopes"  # "polytopes": zoom on the layers; "robot": the whole arm
    view: tuple[float, float] = (22.0, -60.0)  # (elevation, azimuth) [deg]


def stick_points(robot: RobotModel, q) -> np.ndarray:
    """Joint origins along the arm, (n + 2, 3): base frame origin, joints 1..n, tool frame."""
    model, data = robot.model, robot.model.createData()
    q = np.asarray(q, dtype=float)
    pin.forwardKinematics(model, data, q)
    pin.updateFramePlacements(model, data)
    tip = data.oMf[robot.frame_id(robot.tip_frame)].translation
    joints = [data.oMi[j].translation for j in range(1, model.njoints)]
    return np.vstack([np.zeros(3), *joints, tip])


def _layer_points(scene: Scene) -> np.ndarray:
    pts = [layer.polytope.vertices for layer in scene.layers if layer.polytope.ok]
    pts += [p for p, _ in scene.points]
    pts += [np.vstack([a, b]) for a, b, _ in scene.segments]
    pts += [ob.surface_points(24) for ob in scene.obstacles]
    return np.vstack(pts) if pts else np.zeros((0, 3))


def view_box(scene: Scene, margin: float = 0.25) -> tuple[np.ndarray, float]:
    """Centre and half-size of a cubic view box (equal aspect) around what the panel focuses on."""
    focus = _layer_points(scene)
    if scene.focus == "robot" or len(focus) == 0:
        focus = np.vstack([stick_points(scene.robot, scene.q), focus]) if len(focus) else \
            stick_points(scene.robot, scene.q)
    lo, hi = focus.min(axis=0), focus.max(axis=0)
    centre = 0.5 * (lo + hi)
    half = max(0.5 * float(np.max(hi - lo)) * (1.0 + margin), 0.02)
    return centre, half


def _plane_patch(a: np.ndarray, b: float, centre: np.ndarray, half: float) -> np.ndarray | None:
    """Polygon of {a.x = b} inside the cube centre +- half (None when they do not meet)."""
    corners = centre + half * np.array(
        [[i, j, k] for i in (-1, 1) for j in (-1, 1) for k in (-1, 1)]
    )
    pts = []
    for i in range(8):
        for j in range(i + 1, 8):
            if np.count_nonzero(corners[i] != corners[j]) != 1:
                continue  # not a cube edge
            fi, fj = a @ corners[i] - b, a @ corners[j] - b
            if fi * fj < 0:
                pts.append(corners[i] + (fi / (fi - fj)) * (corners[j] - corners[i]))
            elif fi == 0:
                pts.append(corners[i])
    if len(pts) < 3:
        return None
    pts = np.unique(np.round(np.array(pts), 12), axis=0)
    u = np.cross(a, [1.0, 0.0, 0.0] if abs(a[0]) < 0.9 else [0.0, 1.0, 0.0])
    u /= np.linalg.norm(u)
    v = np.cross(a, u)
    c = pts.mean(axis=0)
    order = np.argsort(np.arctan2((pts - c) @ v, (pts - c) @ u))
    return pts[order]


def draw_scene(ax, scene: Scene, box: tuple[np.ndarray, float] | None = None,
               legend: bool = True) -> None:
    """Draw `scene` on a 3D axes (equal aspect, metres, base frame)."""
    centre, half = box or view_box(scene)
    stick = stick_points(scene.robot, scene.q)
    ax.plot(*stick.T, "-", color="0.25", lw=3.0, solid_capstyle="round", zorder=1, axlim_clip=True)
    ax.plot(*stick[1:-1].T, "o", color="0.1", ms=4, zorder=2, axlim_clip=True)
    ax.plot(*stick[-1:].T, "s", color="k", ms=4, zorder=2, axlim_clip=True)
    for layer in scene.layers:
        p = layer.polytope
        if not p.ok or len(p.vertices) < 3:
            continue
        tris = mesh_triangles(p.vertices, p.triangles)
        mesh = Poly3DCollection(p.vertices[tris], facecolor=layer.color, alpha=layer.alpha,
                                edgecolor="none", label=layer.label or None, axlim_clip=True)
        ax.add_collection3d(mesh)
        if layer.edges:
            edges = facet_edges(p.vertices, p.triangles)
            ax.add_collection3d(Line3DCollection(p.vertices[edges], colors=layer.color,
                                                 linewidths=0.7, alpha=0.9, axlim_clip=True))
    for pts, color in scene.points:
        ax.scatter(*np.asarray(pts).T, color=color, s=10, depthshade=False, axlim_clip=True)
    for a, b, color in scene.segments:
        ax.plot(*np.vstack([a, b]).T, "-", color=color, lw=2.5, axlim_clip=True)
    for ob in scene.obstacles:
        pts = ob.surface_points()
        if ob.kind == "convex":
            ax.scatter(*pts.T, color="0.3", s=2, depthshade=False, axlim_clip=True)
            continue
        hull = convex_hull(pts)
        ax.add_collection3d(Poly3DCollection(hull.vertices[hull.triangles], facecolor="0.45",
                                             alpha=0.35, edgecolor="none", axlim_clip=True))
    if scene.planes is not None:
        for a, b in zip(scene.planes.A, scene.planes.b):
            patch = _plane_patch(np.asarray(a), float(b), centre, half)
            if patch is not None:
                ax.add_collection3d(Poly3DCollection([patch], facecolor="0.5", alpha=0.18,
                                                     edgecolor="0.35", linewidths=0.6))
    ax.set_xlim(centre[0] - half, centre[0] + half)
    ax.set_ylim(centre[1] - half, centre[1] + half)
    ax.set_zlim(centre[2] - half, centre[2] + half)
    ax.set_box_aspect((1, 1, 1))
    ax.view_init(*scene.view)
    ax.set_xlabel("x [m]", labelpad=-6, fontsize=8)
    ax.set_ylabel("y [m]", labelpad=-6, fontsize=8)
    ax.set_zlabel("z [m]", labelpad=-6, fontsize=8)
    ax.tick_params(labelsize=6, pad=-2)
    for axis in (ax.xaxis, ax.yaxis, ax.zaxis):
        axis.set_major_locator(matplotlib.ticker.MaxNLocator(4))
    if scene.title:
        ax.set_title(scene.title, fontsize=9, pad=2)
    if legend and any(layer.label and layer.polytope.ok for layer in scene.layers):
        ax.legend(loc="upper left", fontsize=7, frameon=False, borderaxespad=0.0)


def render(scenes: Sequence[Scene], path: Path | str, *, ncols: int | None = None,
           panel_size: float = 3.2, dpi: int = 100, shared_box: bool = False,
           suptitle: str = "") -> Path:
    """Write the panels as one PNG; `shared_box` gives every panel the same view (same scale)."""
    if not scenes:
        raise RenderError("nothing to render")
    ncols = ncols or len(scenes)
    nrows = -(-len(scenes) // ncols)
    title_lines = max(s.title.count("\n") + 1 if s.title else 0 for s in scenes)
    head = 0.18 * title_lines + (0.3 if suptitle else 0.0) + 0.05  # [in] above the panels
    height = panel_size * nrows + head
    fig = plt.figure(figsize=(panel_size * ncols, height), dpi=dpi)
    box = None
    if shared_box:
        boxes = [view_box(s) for s in scenes]
        lo = np.min([c - h for c, h in boxes], axis=0)
        hi = np.max([c + h for c, h in boxes], axis=0)
        box = (0.5 * (lo + hi), 0.5 * float(np.max(hi - lo)))
    for i, scene in enumerate(scenes):
        ax = fig.add_subplot(nrows, ncols, i + 1, projection="3d", computed_zorder=False)
        draw_scene(ax, scene, box)
    if suptitle:
        fig.suptitle(suptitle, fontsize=10)
    fig.subplots_adjust(left=0.0, right=0.965, bottom=0.02, top=1.0 - head / height,
                        wspace=0.02, hspace=0.05)
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=dpi, metadata={"Software": None})
    plt.close(fig)
    return path


# ----------------------------------------------------------------------------- CLI helpers
@dataclass
class BagState:
    """The robot state of a bag at a time: the last valid joint state and the planes then."""

    q: np.ndarray
    dq: np.ndarray
    stamp_ns: int
    planes: Planes | None
    obstacles: list = field(default_factory=list)  # the environment_obstacles then


def state_from_bag(bag: Path | str, t: float, robot: RobotModel,
                   joint_topic: str = absolute(JOINT_STATES_TOPIC),
                   planes_topic: str = absolute(ENVIRONMENT_PLANES_TOPIC),
                   obstacles_topic: str = absolute(ENVIRONMENT_OBSTACLES_TOPIC)) -> BagState:
    """The last joint state valid for the node at `t` s after the bag's start, and the planes
    and obstacles then: the node's own input path (ros/inputs.py: undecodable messages,
    rejected states, planes or obstacles in another frame than the base frame are skipped as the
    node skips them)."""
    from reachable_space_ros.app.config import NodeConfig
    from reachable_space_ros.app.engine import ReachableSpaceEngine
    from reachable_space_ros.bag.bagio import read_bag
    from reachable_space_ros.ros.inputs import (
        InputReport,
        apply_obstacles,
        apply_planes,
        decode_obstacles,
        decode_planes,
        read_joint_state,
        read_obstacles,
        read_planes,
    )

    engine = ReachableSpaceEngine(NodeConfig(), robot=robot, warm_up=False)
    start = None
    found: BagState | None = None
    for msg in read_bag(bag, [joint_topic, planes_topic, obstacles_topic]):
        start = msg.timestamp if start is None else start
        if msg.timestamp - start > t * 1e9:
            break
        if msg.topic == planes_topic:
            planes_msg = decode_planes(msg.data)
            if not isinstance(planes_msg, InputReport):
                apply_planes(engine, read_planes(planes_msg)[0])
            continue
        if msg.topic == obstacles_topic:
            markers = decode_obstacles(msg.data)
            if not isinstance(markers, InputReport):
                apply_obstacles(engine, read_obstacles(markers, engine.input_frames)[0])
            continue
        got = read_joint_state(engine, msg.data)
        if got.ok and got.reading is not None:
            found = BagState(got.reading.q, got.reading.dq, got.stamp_ns, None)
    if found is None:
        raise RenderError(f"no valid {joint_topic} message in {bag} up to t = {t} s")
    found.planes = engine.dynamic_planes
    found.obstacles = list(engine.dynamic_obstacles)
    return found


def render_state(robot: RobotModel, q, dq, path: Path | str, *,
                 horizons: Sequence[float] = (0.15,),
                 masses: Sequence[float] = (0.0,), planes: Planes | None = None,
                 links: bool = False, whole_robot: bool = False, title: str = "",
                 obstacles: Sequence = (), obstacle_margin: float = 0.0
                 ) -> tuple[Path, list[tuple[str, Polytope]]]:
    """One panel: a polytope per (horizon, payload mass), optionally the link envelopes; the
    obstacles (core Obstacles) cut every polytope by their separating planes and are drawn."""
    from reachable_space_ros.core.link_envelope import arm_links
    from reachable_space_ros.core.obstacles import ObstacleSet
    from reachable_space_ros.core.reachable_space import (
        ReachableSpaceComputer,
        ReachableSpaceOptions,
    )
    from reachable_space_ros.core.robot_model import Payload

    q, dq = np.asarray(q, float), np.asarray(dq, float)
    oset = ObstacleSet(list(obstacles)) if len(obstacles) else None
    layers, out = [], []
    combos = [(h, m) for h in sorted(horizons, reverse=True) for m in sorted(masses)]
    for i, (h, m) in enumerate(combos):
        loaded = robot.with_payload(Payload(m) if m > 0 else None)
        comp = ReachableSpaceComputer(loaded, ReachableSpaceOptions(
            horizon=h, planes=planes, obstacles=oset, obstacle_margin=obstacle_margin))
        p = comp.compute(q, dq)
        label = f"$t_h$={h:g} s" + (f", {m:g} kg" if len(masses) > 1 or m > 0 else "")
        layers.append(Layer(p, COLORS[i % len(COLORS)], label if len(combos) > 1 else ""))
        out.append((label.replace("$", ""), p))
    if links:
        comp = ReachableSpaceComputer(robot, ReachableSpaceOptions(
            horizon=max(horizons), planes=planes, obstacles=oset,
            obstacle_margin=obstacle_margin))
        largest: dict[str, object] = {}  # one box per link frame: its largest
        for box in arm_links(robot):
            best = largest.get(box.frame)
            if best is None or np.prod(box.half_extents) > np.prod(best.half_extents):
                largest[box.frame] = box
        for box in largest.values():
            p = comp.compute_link(q, dq, box)
            layers.append(Layer(p, "0.55", alpha=0.12, edges=False))
            out.append((f"envelope {box.name}", p))
    if not any(layer.polytope.ok for layer in layers):
        whole_robot = True  # nothing to zoom on (e.g. EMPTY): show the arm
    scene = Scene(robot, q, layers, title=title, planes=planes, obstacles=list(obstacles),
                  focus="robot" if whole_robot or links else "polytopes")
    return render([scene], path, panel_size=4.5), out
