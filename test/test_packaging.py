"""The packaging itself: a colcon build of both packages, the installed executables, the built
messages, and package.xml against what the code really imports."""
from __future__ import annotations

import ast
import os
import shutil
import signal
import subprocess
import sys
import time
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
PREFIX = Path(sys.prefix)  # the project venv is the ROS underlay
EXECUTABLES = ("reachable_space_node", "reachable-space")

# Imported top-level module -> its rosdep key.
MODULE_KEYS = {
    "numpy": "python3-numpy",
    "scipy": "python3-scipy",
    "yaml": "python3-yaml",
    "ruamel": "python3-ruamel.yaml",
    "matplotlib": "python3-matplotlib",
    "mpl_toolkits": "python3-matplotlib",
    "pinocchio": "pinocchio",
    "coal": "coal",
    "osqp": "python3-osqp-pip",
    "highspy": "python3-highspy-pip",
    "cvxopt": "python3-cvxopt",
    "mcap": "python3-mcap-pip",
    "rosbags": "python3-rosbags-pip",
    "foxglove": "python3-foxglove-sdk-pip",
    "pyarrow": "python3-pyarrow-pip",
    "dask": "python3-dask-distributed-pip",
    "distributed": "python3-dask-distributed-pip",
    "websockets": "python3-websockets",
    "google": "python3-protobuf",
    "pytest": "python3-pytest",
    "pycapacity": "python3-pycapacity-pip",
    "example_robot_data": "example-robot-data",
}
# ROS packages imported under their own name.
ROS_PACKAGES = {
    "rclpy", "std_msgs", "sensor_msgs", "geometry_msgs", "shape_msgs", "visualization_msgs",
    "diagnostic_msgs", "builtin_interfaces", "rcl_interfaces", "reachable_space_msgs",
}
# Run dependencies used without an import: the Panda URDF is located on disk.
DATA_ONLY_KEYS = {"example-robot-data"}
# Keys the public rosdistro defines; the -pip ones are defined by rosdep/reachable_space.yaml.
ROSDISTRO_KEYS = {
    "python3-numpy", "python3-scipy", "python3-yaml", "python3-ruamel.yaml", "python3-matplotlib",
    "python3-cvxopt",
    "python3-pytest", "pinocchio", "eigen", "coal", "example-robot-data", "python3-websockets",
    "python3-protobuf",
}
ROSDEP_BLOCKS = ("rosidl_", "ament_", "rpyutils", "rcutils")  # runtime pieces of the ROS wheels


def _imports(paths: list[Path]) -> set[str]:
    found: set[str] = set()
    for path in paths:
        tree = ast.parse(path.read_text(), filename=str(path))
        for node in ast.walk(tree):
            if isinstance(node, ast.Import):
                found.update(alias.name.split(".")[0] for alias in node.names)
            elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
                found.add(node.module.split(".")[0])
    return {m for m in found if m not in sys.stdlib_module_names and m != "reachable_space_ros"
            and m != "_simplex" and not m.startswith(ROSDEP_BLOCKS)}


def _package_deps(kinds: tuple[str, ...]) -> set[str]:
    root = ET.parse(REPO / "package.xml").getroot()
    return {e.text.strip() for k in kinds for e in root.findall(k)}


def test_package_xml_matches_imports() -> None:
    run_keys = _package_deps(("depend", "exec_depend"))
    test_keys = _package_deps(("test_depend",))
    code = _imports(sorted((REPO / "reachable_space_ros").rglob("*.py")))
    local = {p.stem for p in (REPO / "test").rglob("*.py")} | {"support"}  # test helper modules
    tests = _imports(sorted((REPO / "test").rglob("*.py"))) - code - local

    def key(module: str) -> str:
        if module in ROS_PACKAGES:
            return module
        assert module in MODULE_KEYS, f"imported module {module!r} has no rosdep key mapping"
        return MODULE_KEYS[module]

    code_keys = {key(m) for m in code}
    assert code_keys <= run_keys, f"imported but not declared: {sorted(code_keys - run_keys)}"
    unused = run_keys - code_keys - DATA_ONLY_KEYS
    assert not unused, f"declared in package.xml but never imported: {sorted(unused)}"
    test_only = {key(m) for m in tests} - run_keys
    assert test_only <= test_keys, f"tests import undeclared: {sorted(test_only - test_keys)}"

    custom = set((REPO / "rosdep" / "reachable_space.yaml").read_text().split())
    for k in run_keys | test_keys:
        if k in ROS_PACKAGES or k in ROSDISTRO_KEYS:
            continue
        assert f"{k}:" in custom, (
            f"rosdep key {k} is neither public nor in rosdep/reachable_space.yaml"
        )


def test_messages_round_trip_through_rclpy_serialization() -> None:
    from geometry_msgs.msg import Point, Vector3
    from rclpy.serialization import deserialize_message, serialize_message
    from shape_msgs.msg import Plane

    from reachable_space_msgs.msg import (
        EnvironmentPlanes,
        ReachablePolytope,
        ReachablePolytopeArray,
    )

    poly = ReachablePolytope()
    poly.header.frame_id = "panda_link0"
    poly.frame = "panda_hand_tcp"
    poly.horizon = 0.15
    poly.vertices = [Point(x=0.1, y=0.2, z=0.3), Point(x=-1.0, y=2.0, z=0.5)]
    poly.triangles = [0, 1, 0]
    poly.normals = [Vector3(x=0.0, y=0.0, z=1.0)]
    poly.offsets = [0.5]
    poly.status = ReachablePolytope.STATUS_DEGENERATE
    poly.status_message = "flat"
    array = ReachablePolytopeArray(polytopes=[poly, poly])
    planes = EnvironmentPlanes(planes=[Plane(coef=[0.0, 0.0, -1.0, 0.5])])
    for msg in (poly, array, planes):
        back = deserialize_message(serialize_message(msg), type(msg))
        assert back == msg


def _copy_sources(dst: Path) -> None:
    ignore = shutil.ignore_patterns(".venv", ".git", "build", "install", "log", "__pycache__",
                                    "*.so", "*.egg-info", ".pytest_cache", "bags", "out")
    shutil.copytree(REPO, dst, ignore=ignore)


@pytest.fixture(scope="module")
def colcon_install(tmp_path_factory) -> Path:
    """colcon build of both packages (the nested one named explicitly) in a fresh workspace."""
    ws = tmp_path_factory.mktemp("ws")
    src = ws / "src" / "reachable_space_ros"
    _copy_sources(src)
    env = dict(os.environ, AMENT_PREFIX_PATH=str(PREFIX), CMAKE_PREFIX_PATH=str(PREFIX),
               PATH=f"{PREFIX / 'bin'}:{os.environ['PATH']}")
    cmd = [str(PREFIX / "bin" / "colcon"), "build", "--paths", str(src),
           str(src / "reachable_space_msgs"), "--cmake-args", "-DBUILD_TESTING=OFF",
           f"-DPython3_EXECUTABLE={PREFIX / 'bin' / 'python'}"]
    proc = subprocess.run(cmd, cwd=ws, env=env, capture_output=True, text=True, timeout=900)
    assert proc.returncode == 0, (
        f"colcon build failed:\n{proc.stdout[-4000:]}\n{proc.stderr[-4000:]}"
    )
    return ws / "install"


def _sourced_env(install: Path) -> dict[str, str]:
    """The environment `source install/setup.bash` gives on top of the venv underlay."""
    out = subprocess.run(
        ["bash", "-c", f"source {install / 'setup.bash'} && env -0"],
        env=dict(os.environ, AMENT_PREFIX_PATH=str(PREFIX)), capture_output=True, timeout=60,
        check=True).stdout
    return dict(item.split("=", 1) for item in out.decode().split("\0") if "=" in item)


def test_colcon_installs_executables_and_data(colcon_install: Path) -> None:
    share = colcon_install / "reachable_space_ros" / "share" / "reachable_space_ros"
    for exe in EXECUTABLES:
        path = colcon_install / "reachable_space_ros" / "lib" / "reachable_space_ros" / exe
        assert path.is_file() and os.access(path, os.X_OK), path
    assert (share / "package.xml").is_file()
    assert (share / "config" / "panda.yaml").is_file()
    assert (share / "launch" / "reachable_space.launch.py").is_file()
    for installed in ("config/reachable_space.rviz", "config/foxglove_layout.json",
                      "launch/demo.launch.py"):
        assert (share / installed).is_file(), installed
    index = colcon_install / "reachable_space_ros" / "share" / "ament_index" / "resource_index"
    assert (index / "packages" / "reachable_space_ros").is_file()
    msgs_share = colcon_install / "reachable_space_msgs" / "share" / "reachable_space_msgs" / "msg"
    assert {p.name for p in msgs_share.glob("*.msg")} == {
        "ReachablePolytope.msg", "ReachablePolytopeArray.msg", "EnvironmentPlanes.msg"}


def test_colcon_built_messages_import_and_round_trip(colcon_install: Path) -> None:
    env = _sourced_env(colcon_install)
    code = (
        "import reachable_space_msgs, reachable_space_ros\n"
        "from rclpy.serialization import serialize_message, deserialize_message\n"
        "from reachable_space_msgs.msg import ReachablePolytope\n"
        "m = ReachablePolytope(frame='f', volume=0.25, offsets=[1.0, 2.0])\n"
        "assert deserialize_message(serialize_message(m), ReachablePolytope) == m\n"
        "from reachable_space_ros.ros import fastdds\n"
        "assert fastdds.PROFILE.is_file(), fastdds.PROFILE  # the node's Fast DDS profile\n"
        "print(reachable_space_msgs.__file__); print(reachable_space_ros.__file__)\n"
    )
    # cwd outside the source tree: `python -c` puts the cwd first on sys.path.
    proc = subprocess.run(
        [str(PREFIX / "bin" / "python"), "-c", code],
        env=env,
        cwd=colcon_install,
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert proc.returncode == 0, proc.stderr
    msgs_file, pkg_file = proc.stdout.split()
    assert msgs_file.startswith(str(colcon_install)), msgs_file
    assert pkg_file.startswith(str(colcon_install)), pkg_file


def _wait_for_node(name: str, proc: subprocess.Popen, timeout: float) -> bool:
    import rclpy

    context = rclpy.Context()
    rclpy.init(context=context)
    try:
        probe = rclpy.create_node("packaging_probe", context=context)
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline and proc.poll() is None:
            if name in probe.get_node_names():
                return True
            time.sleep(0.2)
        return False
    finally:
        rclpy.shutdown(context=context)


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM])
def test_installed_node_starts_and_stops_cleanly(
    colcon_install: Path, sig: signal.Signals
) -> None:
    exe = (
        colcon_install
        / "reachable_space_ros"
        / "lib"
        / "reachable_space_ros"
        / "reachable_space_node"
    )
    env = _sourced_env(colcon_install)
    proc = subprocess.Popen([str(exe)], env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                            text=True)
    try:
        assert _wait_for_node("reachable_space_node", proc, timeout=60), \
            f"node never joined the graph (exit {proc.poll()})"
        proc.send_signal(sig)
        out, _ = proc.communicate(timeout=20)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.communicate()
    assert proc.returncode == 0, out[-3000:]
    assert "Traceback" not in out, out[-3000:]


def test_venv_is_a_ros_prefix_for_ros2_run() -> None:
    """`ros2 run reachable_space_ros X` executes <prefix>/lib/reachable_space_ros/X."""
    lib = PREFIX / "lib" / "reachable_space_ros"
    for exe in EXECUTABLES:
        assert (lib / exe).is_file() and os.access(lib / exe, os.X_OK), lib / exe
    assert (
        PREFIX / "share" / "ament_index" / "resource_index" / "packages" / "reachable_space_ros"
    ).is_file()
    proc = subprocess.run([str(lib / "reachable-space"), "--help"], capture_output=True, text=True,
                          timeout=60)
    assert proc.returncode == 0 and "polytope" in proc.stdout, proc.stderr


# The native modules (setup.py _c_extensions): one job each, what each exports.
NATIVE_JOBS = {
    "_simplex": {"Solver"},                                          # the LP solver
    "_ichm": {"ichm", "hull_mesh", "IchmResult", "HullMeshResult"},  # ICHM and its hull mesh
    "_clip": {"clip_cutting", "clip_mesh", "clip_witnesses", "clip_dual_hull",
              "clip_mesh_cached", "clip_recentre"},                # clipping by planes
    "_outer": {"outer_cover", "outer_hull", "outer_support"},        # the outer bound's geometry
    "_terms": {"point", "constraints"},          # the linear model's per-state arithmetic
}


def _stub_names(path: Path) -> set[str]:
    names: set[str] = set()
    for node in ast.parse(path.read_text()).body:
        if isinstance(node, (ast.FunctionDef, ast.ClassDef)):
            names.add(node.name)
        elif isinstance(node, ast.AnnAssign) and isinstance(node.target, ast.Name):
            names.add(node.target.id)
    return names


def test_native_modules_one_job_each_with_their_stubs() -> None:
    """Each C module holds one job (_simplex the simplex, _ichm the ICHM, _clip the clipping,
    _outer the outer bound's arc covers and hulls, _terms the linear model's per-state
    arithmetic), its .pyi stub names exactly what it
    exports, and _ichm reaches _simplex's Solvers through the C API capsule (a non-Solver is
    refused there)."""
    import importlib

    import numpy as np

    for name, job in NATIVE_JOBS.items():
        mod = importlib.import_module(f"reachable_space_ros.core.{name}")
        exported = {n for n in dir(mod) if not n.startswith("_")}
        assert {n for n in exported if not n.isupper()} == job, name
        stub = REPO / "reachable_space_ros" / "core" / f"{name}.pyi"
        assert _stub_names(stub) - {"__getattr__"} == exported, name
    from reachable_space_ros.core import _ichm, _simplex

    assert type(_simplex._C_API).__name__ == "PyCapsule"
    with pytest.raises(TypeError, match="Solver objects"):
        _ichm.ichm([object()], np.zeros((1, 3, 2)), np.zeros((1, 3)),
                   np.vstack([np.eye(3), -np.eye(3)]), 1e-3, 1e-6, 1e-9, 10, 100, 0.0)
