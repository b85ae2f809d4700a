"""Start-up of the node: bad parameters and models fail fast and cleanly (exit 2, one line, no
traceback); waiting for robot_description is reported; the launch file is valid; warnings are
throttled per cause."""
from __future__ import annotations

import ast
import signal
import subprocess
import sys
import time

import pytest
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus

from reachable_space_ros.ros.node import _Throttle
from support.node_harness import REPO, NodeProcess, RosSide


@pytest.mark.parametrize("params, words", [
    ({"horizon": 5.0}, "horizon"),
    ({"planes": [0.0, 0.0, 0.0, 1.0]}, "zero normal"),
    ({"robot.urdf_path": "/no/such/robot.urdf"}, "not found"),
    ({"end_effector_frame": "no_such_frame"}, "no_such_frame"),
    ({"envelope_links": ["panda_link42"]}, "panda_link42"),
    ({"base_frame": "panda_link3"}, "fixed"),
])
def test_bad_setup_exits_2_with_the_reason(params, words) -> None:
    node = NodeProcess(params)
    try:
        code = node.wait_exit(timeout=30)
        out = node.output()
        assert code == 2, out
        assert words in out and "Traceback" not in out, out
    finally:
        node.kill()


def test_waiting_for_robot_description_is_a_warning() -> None:
    ros = RosSide("startup_test")
    node = NodeProcess({"robot.use_robot_description": True, "diagnostics_period": 0.2},
                       namespace="/lonely")
    try:
        diag = ros.collector(DiagnosticArray, "/diagnostics")
        assert diag.wait_for(lambda ms: any(m.status[0].name.startswith("lonely/") for m in ms),
                             20.0), node.output()
        st = next(m.status[0] for m in diag.messages if m.status[0].name.startswith("lonely/"))
        assert st.level == DiagnosticStatus.WARN and "robot_description" in st.message
        assert node.stop(signal.SIGINT) == 0
    finally:
        node.kill()
        ros.close()


def test_launch_file_is_valid_python_naming_package_and_executable() -> None:
    path = REPO / "launch" / "reachable_space.launch.py"
    tree = ast.parse(path.read_text())
    compile(tree, str(path), "exec")
    consts = {n.value for n in ast.walk(tree) if isinstance(n, ast.Constant)}
    assert {"reachable_space_ros", "reachable_space_node", "namespace", "params_file",
            "robot", "panda", "config", ".yaml"} <= consts
    # robot:=<name> loads config/<name>.yaml, the names from the one list (robot_catalog)
    assert ("reachable_space_ros.core.robot_catalog", "CONFIGURED_ROBOTS") in {
        (n.module, a.name) for n in ast.walk(tree) if isinstance(n, ast.ImportFrom)
        for a in n.names}
    choices = next(k.value for n in ast.walk(tree) if isinstance(n, ast.Call)
                   and getattr(n.func, "id", "") == "DeclareLaunchArgument"
                   and ast.literal_eval(n.args[0]) == "robot" for k in n.keywords
                   if k.arg == "choices")
    assert ast.unparse(choices) == "list(CONFIGURED_ROBOTS)"
    assert any(isinstance(n, ast.FunctionDef) and n.name == "generate_launch_description"
               for n in tree.body)
    # the executable it names is the one setup.py installs
    assert "reachable_space_node = reachable_space_ros.ros.node:main" in \
        (REPO / "setup.py").read_text()


class _Logger:
    def __init__(self) -> None:
        self.lines: list[str] = []

    def warning(self, text: str) -> None:
        self.lines.append(text)


def test_warnings_are_throttled_per_cause_with_a_count() -> None:
    log = _Logger()
    t = _Throttle(log, period=0.2)
    for _ in range(5):
        t.warn("nan", "bad nan")
    t.warn("missing", "bad missing")
    assert log.lines == ["bad nan", "bad missing"]
    time.sleep(0.25)
    t.warn("nan", "bad nan")
    assert log.lines[-1] == "bad nan (4 more since the last report)"


_ABANDONED_EXECUTOR = """
import gc, rclpy
from {module} import {cls} as E
rclpy.init()
rclpy.shutdown()  # what a SIGTERM during start-up does before the executor is built
try:
    E()
except Exception as exc:
    print("init failed:", type(exc).__name__)
gc.collect()
"""


@pytest.mark.parametrize("module, cls, clean", [
    ("reachable_space_ros.ros.executor", "Executor", True),
    ("rclpy.executors", "SingleThreadedExecutor", False),  # the bug the class exists for
])
def test_an_executor_built_on_a_shut_down_context_leaves_no_traceback(module, cls, clean) -> None:
    code = _ABANDONED_EXECUTOR.format(module=module, cls=cls)
    run = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert run.returncode == 0 and "init failed" in run.stdout, run.stdout + run.stderr
    assert ("Traceback" not in run.stderr) is clean, run.stderr
