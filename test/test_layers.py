"""Imports point one way: core <- app/evaluation <- ros <- bag/sim <- viz/viewer <- cli
(docs/DESIGN.md)."""

from __future__ import annotations

import ast
from pathlib import Path

PKG = Path(__file__).resolve().parents[1] / "reachable_space_ros"

# layer -> project layers it may import
ALLOWED = {
    "core": {"core"},
    "app": {"core", "app"},
    "evaluation": {"core", "evaluation"},
    "ros": {"core", "app", "ros"},
    "bag": {"core", "app", "ros", "bag"},
    "sim": {"core", "app", "ros", "sim"},
    "viz": {"core", "app", "ros", "bag", "viz"},
    "viewer": {"core", "app", "ros", "bag", "viewer"},
    "cli": {"core", "app", "evaluation", "ros", "bag", "sim", "viz", "viewer", "cli"},
}
PURE_LAYERS = {"core", "app", "evaluation"}
ROS_MODULES = ("rclpy", "rosidl", "rmw")


def _project_and_external_imports(path: Path) -> tuple[set[str], set[str]]:
    project, external = set(), set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.ImportFrom):
            if node.level:  # relative: resolve against the module's own package
                pkg_parts = list(path.relative_to(PKG).parts[:-1])
                base = pkg_parts[: len(pkg_parts) - (node.level - 1)]
                target = base + (node.module.split(".") if node.module else [])
                project.add(target[0] if target else "__init__")
            elif node.module and node.module.startswith("reachable_space_ros."):
                project.add(node.module.split(".")[1])
            elif node.module:
                external.add(node.module.split(".")[0])
        elif isinstance(node, ast.Import):
            for alias in node.names:
                if alias.name.startswith("reachable_space_ros."):
                    project.add(alias.name.split(".")[1])
                else:
                    external.add(alias.name.split(".")[0])
    return project, external


def test_layers_import_one_way() -> None:
    modules = [p for p in PKG.rglob("*.py") if len(p.relative_to(PKG).parts) > 1]
    assert modules, "no modules found"
    problems = []
    for path in modules:
        layer = path.relative_to(PKG).parts[0]
        project, external = _project_and_external_imports(path)
        bad = project - ALLOWED[layer] - {"__init__"}
        if bad:
            problems.append(f"{path.relative_to(PKG)} imports layer(s) {sorted(bad)}")
        if layer in PURE_LAYERS:
            ros = {m for m in external if m.startswith(ROS_MODULES) or m.endswith("_msgs")}
            if ros:
                problems.append(f"{path.relative_to(PKG)} (pure layer) imports {sorted(ros)}")
    assert not problems, "\n".join(problems)


NATIVE = ("_simplex", "_ichm", "_clip", "_rollout")


def test_native_modules_are_core_private() -> None:
    """The C modules (setup.py) are core's private parts: no other layer imports them."""
    problems = []
    for path in PKG.rglob("*.py"):
        rel = path.relative_to(PKG)
        if rel.parts[0] == "core":
            continue
        for node in ast.walk(ast.parse(path.read_text())):
            names = ([a.name for a in node.names] if isinstance(node, (ast.Import, ast.ImportFrom))
                     else [])
            mod = node.module or "" if isinstance(node, ast.ImportFrom) else ""
            if any(n.split(".")[-1] in NATIVE for n in names) or mod.split(".")[-1] in NATIVE:
                problems.append(str(rel))
    assert not problems, problems
