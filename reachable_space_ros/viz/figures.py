"""The README pictures: the paper's scenarios (Skuric, Padois, Daney 2022, Fig. 1-4) on the Panda.

    python -m reachable_space_ros.viz.figures docs/img

writes fig1_horizons.png, fig1_joint_limits.png, fig2_velocities.png, fig2_payloads.png,
fig3_planes.png, fig4_link_envelopes.png and scene_obstacles.png (the offline replay of the
bundled bag bags/panda_scene: the end-effector polytopes the node publishes, cut by the table,
the moving box and the point cluster, beside the plane-free polytope of the same state).
Configurations are the paper's: the initial
q0 = [0, 0, 0, -pi/2, 0, 3 pi/5, 0] and, for the joint limits, q with joints 2 and 4 at their
limits and q with joints 1 and 3 at their limits (1-based joint numbers).
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np
import pinocchio as pin

from reachable_space_ros.core.link_envelope import Segment
from reachable_space_ros.core.planes import Planes
from reachable_space_ros.core.reachable_space import ReachableSpaceComputer, ReachableSpaceOptions
from reachable_space_ros.core.robot_model import Payload, RobotModel

from .render import COLORS, Layer, Scene, render

Q0 = np.array([0.0, 0.0, 0.0, -np.pi / 2, 0.0, 3 * np.pi / 5, 0.0])
Q_LIMITS_2_4 = np.array([0.0, -1.59, 0.0, -2.9, 0.0, 3 * np.pi / 5, 0.0])
Q_LIMITS_1_3 = np.array([-2.72, 0.0, -2.72, -np.pi / 2, 0.0, 3 * np.pi / 5, 0.0])
HORIZON = 0.15
FIG3_PLANES = Planes.from_rows([[0.0, 0.0, -1.0, -0.5],   # z >= 0.5 m
                                [0.0, -1.0, 0.0, 0.2]])   # y >= -0.2 m


def _computer(robot: RobotModel, **options) -> ReachableSpaceComputer:
    return ReachableSpaceComputer(robot, ReachableSpaceOptions(warm_start=False, **options))


def _volume(p) -> str:
    return f"{p.volume * 1e3:.1f} dm$^3$" if p.ok else p.status.name.lower()


def joint_velocity_for(robot: RobotModel, q: np.ndarray, v: np.ndarray) -> np.ndarray:
    """dq giving the tool the Cartesian velocity v (least squares, J^+ v)."""
    model, data = robot.model, robot.model.createData()
    jac = pin.computeFrameJacobian(model, data, q, robot.frame_id(robot.tip_frame),
                                   pin.LOCAL_WORLD_ALIGNED)[:3]
    return np.linalg.pinv(jac) @ v


def fig1_horizons(robot: RobotModel) -> list[Scene]:
    scenes = []
    for th in (0.05, 0.15, 0.25):
        p = _computer(robot, horizon=th).compute(Q0, np.zeros(robot.n))
        scenes.append(Scene(robot, Q0, [Layer(p, COLORS[0])], focus="robot",
                            title=f"$t_h$ = {th:.2f} s  ({_volume(p)})"))
    return scenes


def fig1_joint_limits(robot: RobotModel) -> list[Scene]:
    cases = [(Q0, "initial q (mid-range)"), (Q_LIMITS_2_4, "$q_2$, $q_4$ at their limits"),
             (Q_LIMITS_1_3, "$q_1$, $q_3$ at their limits")]
    scenes = []
    for q, title in cases:
        p = _computer(robot, horizon=HORIZON).compute(q, np.zeros(robot.n))
        scenes.append(Scene(robot, q, [Layer(p, COLORS[0])], focus="robot",
                            title=f"{title}\n{_volume(p)}"))
    return scenes


def fig2_velocities(robot: RobotModel) -> list[Scene]:
    still = _computer(robot, horizon=HORIZON).compute(Q0, np.zeros(robot.n))
    scenes = []
    for v in ([0.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, -1.0]):
        dq = joint_velocity_for(robot, Q0, np.array(v))
        p = _computer(robot, horizon=HORIZON).compute(Q0, dq)
        layers = [Layer(p, COLORS[0], "moving")]
        if any(v):
            layers.insert(0, Layer(still, "0.6", "at rest", alpha=0.12))
        scenes.append(Scene(robot, Q0, layers, title=f"$\\dot{{x}}$ = {v} m/s"))
    return scenes


def fig2_payloads(robot: RobotModel) -> list[Scene]:
    scenes = []
    for i, mass in enumerate((0.0, 2.0, 5.0)):
        loaded = robot.with_payload(Payload(mass) if mass > 0 else None)
        p = _computer(loaded, horizon=HORIZON).compute(Q0, np.zeros(robot.n))
        scenes.append(Scene(robot, Q0, [Layer(p, COLORS[i])],
                            title=f"payload {mass:g} kg  ({_volume(p)})"))
    return scenes


def fig3_planes(robot: RobotModel) -> list[Scene]:
    free = _computer(robot, horizon=HORIZON).compute(Q0, np.zeros(robot.n))
    cut = _computer(robot, horizon=HORIZON, planes=FIG3_PLANES).compute(Q0, np.zeros(robot.n))
    return [
        Scene(robot, Q0, [Layer(free, COLORS[0])], title=f"no planes ({_volume(free)})"),
        Scene(robot, Q0, [Layer(free, "0.6", "without planes", alpha=0.1),
                          Layer(cut, COLORS[2], "z ≥ 0.5 m, y ≥ −0.2 m")],
              planes=FIG3_PLANES, title=f"z ≥ 0.5 m and y ≥ −0.2 m ({_volume(cut)})"),
    ]


def fig4_link_envelopes(robot: RobotModel) -> list[Scene]:
    comp = _computer(robot, horizon=HORIZON)
    dq = np.zeros(robot.n)
    data = robot.model.createData()
    pin.framesForwardKinematics(robot.model, data, Q0)

    def origin(frame: str) -> np.ndarray:
        return data.oMf[robot.frame_id(frame)].translation.copy()

    a, b = origin("panda_link3"), origin("panda_link4")
    p_a, p_b = comp.compute(Q0, dq, "panda_link3"), comp.compute(Q0, dq, "panda_link4")
    segment = comp.compute_link(Q0, dq, Segment("link 3", "panda_link3", "panda_link4"))
    box = next(bx for bx in robot.link_boxes() if bx.frame == "panda_link3")
    placement = data.oMf[robot.frame_id(box.frame)]
    corners = (placement.rotation @ box.corners().T).T + placement.translation
    box_env = comp.compute_link(Q0, dq, box)
    links = [bx for bx in robot.link_boxes()
             if bx.frame in ("panda_link3", "panda_link4", "panda_link5", "panda_link7")]
    envs = [comp.compute_link(Q0, dq, bx) for bx in links]
    return [
        Scene(robot, Q0, [Layer(p_a, COLORS[0]), Layer(p_b, COLORS[1])],
              segments=[(a, b, "red")], title="link 3 as a segment:\n$P_{xs}$, $P_{xe}$"),
        Scene(robot, Q0, [Layer(segment, COLORS[2])], segments=[(a, b, "red")],
              title=f"segment envelope (eq. 11)\n{_volume(segment)}"),
        Scene(robot, Q0, [Layer(box_env, COLORS[4])], points=[(corners, "#d4a000")],
              title=f"box $L_3$ envelope (eq. 13)\n{_volume(box_env)}"),
        Scene(robot, Q0, [Layer(p, COLORS[i % len(COLORS)], alpha=0.25)
                          for i, p in enumerate(envs)], focus="robot",
              title="envelopes of links 3, 4, 5, 7"),
    ]


SCENE_BAG = Path(__file__).resolve().parents[2] / "bags" / "panda_scene"
SCENE_TIMES = (5.0, 9.5, 13.8)  # [s] the table, the box, the cluster cut the polytope


def scene_obstacles(robot: RobotModel, bag: Path = SCENE_BAG) -> list[Scene]:
    """The replay output of the scene bag at SCENE_TIMES: what the node publishes (read back
    from the replayed MCAP bag) with the obstacles of that time, and the plane-free polytope."""
    import tempfile

    from rclpy.serialization import deserialize_message

    from reachable_space_msgs.msg import ReachablePolytope
    from reachable_space_ros.bag.bagio import read_bag
    from reachable_space_ros.bag.replay import POLYTOPE_TOPIC, replay
    from reachable_space_ros.ros.messages import polytope_from_msg

    from .render import state_from_bag

    comp = _computer(robot, horizon=HORIZON)
    scenes = []
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "replay"
        replay(bag, out, progress=None)
        start, published = None, []
        for msg in read_bag(out, [POLYTOPE_TOPIC]):
            start = msg.timestamp if start is None else start
            published.append(((msg.timestamp - start) * 1e-9, msg.data))
        for t in SCENE_TIMES:
            state = state_from_bag(bag, t, robot)
            _, data = min(published, key=lambda item: abs(item[0] - t))
            cut = polytope_from_msg(deserialize_message(data, ReachablePolytope))
            free = comp.compute(state.q, state.dq)
            scenes.append(Scene(
                robot, state.q, [Layer(free, "0.6", "without obstacles", alpha=0.08),
                                 Layer(cut, COLORS[0], "published")],
                obstacles=state.obstacles, focus="robot",
                title=f"t = {t:g} s: {_volume(cut)} (free {_volume(free)})"))
    return scenes


FIGURES = {
    "fig1_horizons": (fig1_horizons, dict(shared_box=True)),
    "fig1_joint_limits": (fig1_joint_limits, dict(shared_box=True)),
    "fig2_velocities": (fig2_velocities, dict(shared_box=True)),
    "fig2_payloads": (fig2_payloads, dict(shared_box=True)),
    "fig3_planes": (fig3_planes, dict(shared_box=True)),
    "fig4_link_envelopes": (fig4_link_envelopes, dict(ncols=4)),
    "scene_obstacles": (scene_obstacles, dict(ncols=3, panel_size=4.0)),
}


def make_all(out_dir: Path | str, names: list[str] | None = None) -> list[Path]:
    robot = RobotModel.panda()
    out = []
    for name, (build, kw) in FIGURES.items():
        if names and name not in names:
            continue
        out.append(render(build(robot), Path(out_dir) / f"{name}.png", **kw))
    return out


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("out_dir", nargs="?", default="docs/img")
    parser.add_argument("--only", nargs="+", choices=list(FIGURES), help="only these figures")
    args = parser.parse_args(argv)
    for path in make_all(args.out_dir, args.only):
        print(f"{path}  {path.stat().st_size // 1024} KiB")
    return 0


if __name__ == "__main__":
    sys.exit(main())
