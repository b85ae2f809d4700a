"""`reachable-space render`: PNG pictures from a state or from a bag at a time."""
from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import matplotlib.image as mpimg
import numpy as np

from reachable_space_ros.core.reachable_space import ReachableSpaceComputer
from reachable_space_ros.core.robot_model import RobotModel
from reachable_space_ros.viz.render import Layer, Scene, render, stick_points, view_box

REPO = Path(__file__).resolve().parents[1]
CLI = [
    sys.executable,
    "-c",
    "import sys; from reachable_space_ros.cli.main import main; sys.exit(main())",
]


def _run(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([*CLI, "render", *args], cwd=REPO, capture_output=True, text=True,
                          timeout=120)


def test_stick_figure_ends_at_the_tool_frame_and_view_is_cubic():
    robot = RobotModel.panda()
    q = robot.neutral()
    pts = stick_points(robot, q)
    p = ReachableSpaceComputer(robot).compute(q, np.zeros(robot.n))
    assert pts.shape == (robot.n + 2, 3)
    np.testing.assert_allclose(pts[-1], p.current_position, atol=1e-9)
    centre, half = view_box(Scene(robot, q, [Layer(p)]))
    lo, hi = p.vertices.min(axis=0), p.vertices.max(axis=0)
    assert np.all(centre - half <= lo) and np.all(hi <= centre + half)


def test_render_from_state_writes_a_small_png(tmp_path):
    out = tmp_path / "state.png"
    proc = _run("--q", "0", "0", "0", "-1.5708", "0", "1.885", "0", "-o", str(out),
                "--horizon", "0.1", "0.2", "--planes", "0", "0", "-1", "-0.5")
    assert proc.returncode == 0, proc.stderr
    assert "t_h=0.2 s: OK" in proc.stdout and "t_h=0.1 s: OK" in proc.stdout
    img = mpimg.imread(out)
    assert img.shape[0] > 300 and img.shape[1] > 300
    assert out.stat().st_size < 300_000
    assert np.std(img[..., :3]) > 0.02  # not a blank canvas


def test_render_from_bag_uses_the_bag_state_and_planes(tmp_path):
    out = tmp_path / "bag.png"
    proc = _run("--bag", str(REPO / "bags" / "panda_planes"), "--time", "19", "-o", str(out))
    assert proc.returncode == 0, proc.stderr
    # at 19 s the recorded planes (z >= 2 m) exclude every reachable point
    assert "EMPTY" in proc.stdout and out.is_file()


def test_render_bad_arguments_are_errors_not_crashes(tmp_path):
    proc = _run("--q", "0", "0", "-o", str(tmp_path / "x.png"))
    assert proc.returncode == 2 and "7 values" in proc.stderr
    proc = _run("--q", *["0"] * 7, "--planes", "1", "2", "3", "-o", str(tmp_path / "x.png"))
    assert proc.returncode == 2 and "4 numbers" in proc.stderr
    proc = _run("--bag", str(tmp_path / "missing"), "-o", str(tmp_path / "x.png"))
    assert proc.returncode == 2 and "cannot open bag" in proc.stderr


def test_render_api_multi_panel(tmp_path):
    robot = RobotModel.panda()
    q = robot.neutral()
    p = ReachableSpaceComputer(robot).compute(q, np.zeros(robot.n))
    path = render([Scene(robot, q, [Layer(p)], title="a"), Scene(robot, q, [], focus="robot")],
                  tmp_path / "two.png", shared_box=True)
    img = mpimg.imread(path)
    assert img.shape[1] > 1.5 * img.shape[0]


def test_render_reads_a_bag_as_the_node_does():
    """The node's input path (ros/inputs.py): a plane set in another frame than the base frame is
    ignored (the previous set stays), malformed planes and joint states are skipped."""
    from reachable_space_ros.viz.render import state_from_bag

    robot, bag = RobotModel.panda(), REPO / "bags" / "panda_malformed"
    # 0.85 s: a valid plane in frame 'world_that_does_not_exist'; every earlier plane is malformed
    assert state_from_bag(bag, 0.9, robot).planes is None
    state = state_from_bag(bag, 1.2, robot)  # 1.10 s: the same plane in panda_link0
    assert state.planes is not None and len(state.planes) == 1
    assert np.all(np.isfinite(state.q)) and state.q.shape == (robot.n,)
