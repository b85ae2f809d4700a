"""What can be checked here of the ROS 2 installs' files: config/reachable_space.rviz (YAML naming
the node's topics, QoS and frames), launch/demo.launch.py (its arguments, by parsing: `launch`
is not installable here) and config/foxglove_layout.json (panels, topics the view and the bags
carry)."""
from __future__ import annotations

import ast
import json
from pathlib import Path

import yaml

from reachable_space_ros.core.robot_model import RobotModel
from reachable_space_ros.ros import qos
from reachable_space_ros.ros.robot_tf import ROBOT_DESCRIPTION_TOPIC, TF_TOPIC
from reachable_space_ros.ros.topics import MARKERS_TOPIC, POLYTOPE_TOPIC

REPO = Path(__file__).resolve().parents[1]
RVIZ = REPO / "config" / "reachable_space.rviz"
LAUNCH = REPO / "launch" / "demo.launch.py"
LAYOUT = REPO / "config" / "foxglove_layout.json"
QOS_NAMES = {"reliability": {1: "Reliable", 2: "Best Effort"},
             "durability": {1: "Transient Local", 2: "Volatile"}}


def _displays() -> dict[str, dict]:
    manager = yaml.safe_load(RVIZ.read_text())["Visualization Manager"]
    return {d["Class"]: d for d in manager["Displays"]}, manager


def _qos_matches(topic: dict, profile) -> None:
    assert topic["Reliability Policy"] == QOS_NAMES["reliability"][int(profile.reliability)]
    assert topic["Durability Policy"] == QOS_NAMES["durability"][int(profile.durability)]
    assert topic["History Policy"] == "Keep Last" and topic["Depth"] == profile.depth


def test_rviz_config_names_the_nodes_topics_qos_and_base_frame() -> None:
    displays, manager = _displays()
    assert {"rviz_default_plugins/RobotModel", "rviz_default_plugins/TF",
            "rviz_default_plugins/MarkerArray"} <= set(displays)
    markers = displays["rviz_default_plugins/MarkerArray"]["Topic"]
    assert markers["Value"] == "/" + MARKERS_TOPIC
    _qos_matches(markers, qos.MARKERS)
    model = displays["rviz_default_plugins/RobotModel"]
    assert model["Description Source"] == "Topic"
    assert model["Description Topic"]["Value"] == ROBOT_DESCRIPTION_TOPIC
    _qos_matches(model["Description Topic"], qos.ROBOT_DESCRIPTION)
    base = RobotModel.panda().base_frame
    assert manager["Global Options"]["Fixed Frame"] == base
    assert manager["Views"]["Current"]["Target Frame"] == "<Fixed Frame>"


def _launch_tree() -> ast.Module:
    return ast.parse(LAUNCH.read_text(), filename=str(LAUNCH))


def _calls(tree: ast.AST, name: str) -> list[ast.Call]:
    return [n for n in ast.walk(tree) if isinstance(n, ast.Call)
            and getattr(n.func, "id", getattr(n.func, "attr", None)) == name]


def _constants(tree: ast.Module) -> dict[str, object]:
    """Module-level NAME = <literal> assignments."""
    return {t.id: ast.literal_eval(n.value) for n in tree.body if isinstance(n, ast.Assign)
            and isinstance(n.value, ast.Constant) for t in n.targets if isinstance(t, ast.Name)}


def _kw(call: ast.Call, key: str, names: dict | None = None):
    for k in call.keywords:
        if k.arg == key and isinstance(k.value, ast.Constant):
            return k.value.value
        if k.arg == key and isinstance(k.value, ast.Name) and names:
            return names.get(k.value.id)
    return None


def test_demo_launch_declares_its_arguments_and_starts_the_picture() -> None:
    tree = _launch_tree()
    imported = {(n.module, a.name) for n in ast.walk(tree) if isinstance(n, ast.ImportFrom)
                for a in n.names}
    for needed in [("launch", "LaunchDescription"), ("launch.actions", "DeclareLaunchArgument"),
                   ("launch.substitutions", "LaunchConfiguration"),
                   ("launch_ros.actions", "Node"), ("launch.conditions", "IfCondition")]:
        assert needed in imported, needed
    names = _constants(tree)
    declared = {ast.literal_eval(c.args[0]): _kw(c, "default_value", names)
                for c in _calls(tree, "DeclareLaunchArgument")}
    assert {"robot", "params_file", "use_rviz", "simulate"} <= set(declared), declared
    assert declared["robot"] == "panda" and declared["params_file"] == ""
    # robot:=<name> takes the names of reachable_space.launch.py, from the one list
    assert ("reachable_space_ros.core.robot_catalog", "CONFIGURED_ROBOTS") in imported
    assert declared["use_rviz"] == "true"
    used = {ast.literal_eval(c.args[0]) for c in _calls(tree, "LaunchConfiguration")}
    assert set(declared) <= used, set(declared) - used  # every argument is used
    packages = {_kw(c, "package", names) for c in _calls(tree, "Node")}
    assert {"robot_state_publisher", "rviz2", "reachable_space_ros"} <= packages, packages
    executables = {_kw(c, "executable", names) for c in _calls(tree, "Node")}
    assert "reachable_space_node" in executables, executables
    text = LAUNCH.read_text()
    assert (
        '"reachable_space.rviz"' in text and (REPO / "config" / "reachable_space.rviz").is_file()
    )
    compile(text, str(LAUNCH), "exec")


def test_every_configured_robot_has_its_config_naming_a_urdf() -> None:
    """robot:=NAME of both launch files: config/<NAME>.yaml exists, and the URDF it names (the
    one demo.launch.py gives robot_state_publisher) is a file of that robot."""
    from reachable_space_ros.app.config import NodeConfig
    from reachable_space_ros.core.robot_catalog import CONFIGURED_ROBOTS, ROBOT_MATRIX
    from reachable_space_ros.ros.robot_tf import urdf_path

    assert {"panda", "ur5", "xarm7", "kinova"} <= set(CONFIGURED_ROBOTS)
    for name in CONFIGURED_ROBOTS:
        urdf = Path(urdf_path(NodeConfig.from_yaml(REPO / "config" / f"{name}.yaml")))
        entry = next(e for e in ROBOT_MATRIX if e.config == name)
        assert urdf.is_file() and urdf.name == Path(entry.urdf).name, (name, urdf)


def test_demo_launch_resolves_names_and_urdf_paths(tmp_path: Path) -> None:
    """_robot_files of demo.launch.py (compiled alone: `launch` is not installable here): a
    config name takes its config/<name>.yaml and the URDF that file names; a URDF path is told
    to the node."""
    from reachable_space_ros.core.robot_catalog import CONFIGURED_ROBOTS

    tree = _launch_tree()
    fn = next(n for n in tree.body if isinstance(n, ast.FunctionDef) and n.name == "_robot_files")
    scope: dict = {"os": __import__("os"), "CONFIGURED_ROBOTS": CONFIGURED_ROBOTS,
                   **_constants(tree)}
    exec(compile(ast.Module([fn], []), str(LAUNCH), "exec"), scope)
    share = str(REPO)
    urdf, params, over = scope["_robot_files"]("ur5", "", share)
    assert params == str(REPO / "config" / "ur5.yaml") and over == {}
    assert urdf.endswith("ur5_robot.urdf") and Path(urdf).is_file()
    urdf, params, over = scope["_robot_files"]("panda", "", share)
    assert params == str(REPO / "config" / "panda.yaml") and Path(urdf).name == "panda.urdf"
    mine = tmp_path / "mine.yaml"   # a params_file given names the URDF
    mine.write_text((REPO / "config" / "xarm7.yaml").read_text())
    urdf, params, over = scope["_robot_files"]("panda", str(mine), share)
    assert params == str(mine) and Path(urdf).name == "xarm7.urdf" and over == {}
    urdf, params, over = scope["_robot_files"]("~/arm.urdf", "", share)
    assert urdf == str(Path("~/arm.urdf").expanduser()) and over == {"robot.urdf_path": urdf}
    assert params == str(REPO / "config" / "panda.yaml")


def _panel_ids(node) -> list[str]:
    if isinstance(node, str):
        return [node]
    return _panel_ids(node["first"]) + _panel_ids(node["second"])


def test_foxglove_layout_panels_and_topics_exist() -> None:
    from reachable_space_ros.viewer.bridge import LIVE_TOPIC
    from reachable_space_ros.viewer.scene import SCENE_TOPIC

    layout = json.loads(LAYOUT.read_text())
    panels = _panel_ids(layout["layout"])
    assert set(panels) == set(layout["configById"]), panels
    kinds = {p.split("!")[0] for p in panels}
    assert {"3D", "Plot", "DiagnosticSummary", "RawMessages"} <= kinds
    known = {"/" + MARKERS_TOPIC, "/" + POLYTOPE_TOPIC, "/reachable_space/polytopes",
             ROBOT_DESCRIPTION_TOPIC, TF_TOPIC, "/diagnostics", LIVE_TOPIC, SCENE_TOPIC}
    paths = [p["value"] for c in layout["configById"].values() for p in c.get("paths", [])]
    paths += [c["topicPath"] for c in layout["configById"].values() if "topicPath" in c]
    assert any(".volume" in p for p in paths) and any("latency" in p for p in paths)
    for path in paths:
        assert path.split(".")[0] in known, path
    scene = layout["configById"]["3D!reachable"]
    assert scene["followTf"] == RobotModel.panda().base_frame
    assert set(scene["topics"]) <= known
