"""app/config.py: NodeConfig validation, the params YAML and the spec table."""
from __future__ import annotations

import numpy as np
import pytest
import yaml

from reachable_space_ros.app.config import (
    PARAMETERS,
    RUNTIME_PARAMETERS,
    ConfigError,
    NodeConfig,
    parameter_table_markdown,
)


def test_panda_yaml_matches_the_declared_parameters(repo_root) -> None:
    doc = yaml.safe_load((repo_root / "config" / "panda.yaml").read_text())
    config = NodeConfig.from_yaml(repo_root / "config" / "panda.yaml")
    # every parameter is in the file (the file documents them all) with its default value
    flat = {}

    def walk(d, prefix=""):
        for k, v in d.items():
            if isinstance(v, dict):
                walk(v, f"{prefix}{k}.")
            else:
                flat[f"{prefix}{k}"] = v
    walk(doc["/**"]["ros__parameters"])
    assert set(flat) == {s.name for s in PARAMETERS}
    # the defaults, but for the Panda's end effector named (the default finds the same tip)
    assert config == NodeConfig().with_params({"end_effector_frame": "panda_hand_tcp"})


def test_yaml_node_section_overrides_wildcard(tmp_path) -> None:
    path = tmp_path / "p.yaml"
    path.write_text(
        "/**:\n  ros__parameters:\n    horizon: 0.1\n    rate: 50\n"
        "/robot1/reachable_space_node:\n  ros__parameters:\n    horizon: 0.2\n"
        "    payload:\n      mass: 1\n      com: [0, 0, 0.1]\n")
    c = NodeConfig.from_yaml(path)
    assert c.horizon == 0.2 and c.rate == 50.0 and c.payload_mass == 1.0
    assert c.payload_com == (0.0, 0.0, 0.1)  # integers accepted for doubles
    assert NodeConfig.from_yaml(path, node_name="other").horizon == 0.1


@pytest.mark.parametrize("params, words", [
    ({"horizon": 0.0}, "horizon"),
    ({"horizon": float("nan")}, "finite"),
    ({"tolerance": 1.0}, "tolerance"),
    ({"rate": -1.0}, "rate"),
    ({"rate": "fast"}, "number"),
    ({"payload.mass": -1.0}, "payload.mass"),
    ({"payload.com": [0.0, 0.0]}, "3 numbers"),
    ({"payload.inertia": [1.0, 2.0, 0.0, 1.0, 0.0, 1.0]}, "semi-definite"),
    ({"planes": [0.0, 0.0, 1.0]}, "multiple of 4"),
    ({"planes": [0.0, 0.0, 0.0, 1.0]}, "zero normal"),
    ({"planes": [0.0, float("nan"), 1.0, 1.0]}, "finite"),
    ({"markers.mesh_color": [0.1, 0.2, 0.3, 0.0]}, "alpha"),
    ({"markers.edge_color": [2.0, 0.2, 0.3, 1.0]}, "RGBA"),
    ({"backend": "cplex"}, "backend"),
    ({"model": "quadratic"}, "model: unknown model 'quadratic'; valid models: "),
    ({"model": 3}, "string"),
    ({"nonlinear_preset": "fastest"},
     "nonlinear_preset: unknown nonlinear preset 'fastest'; valid presets: default, accurate"),
    ({"robot.effort_limits": ["j1"]}, "joint:value"),
    ({"robot.velocity_limits": ["j1:-2.0"]}, "> 0"),
    ({"robot.effort_limits": ["j1:2.0", "j1:3.0"]}, "twice"),
    ({"robot.locked_joints": ["j1:x"]}, "joint:number"),
    ({"robot.effort_limits": ["j1:1.0,2.0"]}, "joint:number"),
    ({"robot.urdf_path": "/x.urdf", "robot.use_robot_description": True}, "exclusive"),
    ({"envelope_links": ["a", "a"]}, "duplicate"),
    ({"publish.markers": 1}, "bool"),
    ({"no_such_parameter": 1.0}, "unknown"),
])
def test_invalid_values_raise_with_the_reason(params, words) -> None:
    with pytest.raises(ConfigError, match=words):
        NodeConfig().with_params(params)


def test_payload_and_planes_views() -> None:
    c = NodeConfig().with_params({
        "payload.mass": 2.0, "payload.com": [0.0, 0.0, 0.05],
        "payload.inertia": [0.01, 0.0, 0.0, 0.02, 0.0, 0.03],
        "planes": [0.0, 0.0, -2.0, -1.0, 1.0, 0.0, 0.0, 0.8]})
    p = c.payload()
    assert p.mass == 2.0 and np.allclose(p.com, [0, 0, 0.05])
    assert np.allclose(p.inertia, np.diag([0.01, 0.02, 0.03]))
    planes = c.static_planes()
    # -2 z <= -1  <=>  -z <= -0.5 (normalised), x <= 0.8
    assert np.allclose(planes.A, [[0, 0, -1], [1, 0, 0]]) and np.allclose(planes.b, [-0.5, 0.8])
    assert NodeConfig().payload() is None and NodeConfig().static_planes() is None


def test_changed_and_round_trip() -> None:
    base = NodeConfig()
    new = base.with_params({"horizon": 0.2, "markers.show_vertices": True})
    assert base.changed(new) == {"horizon", "markers.show_vertices"}
    assert NodeConfig.from_params(new.to_params()) == new
    assert base.frame_id("panda_link0") == "panda_link0"
    assert base.with_params({"frame_prefix": "r1/"}).frame_id("panda_link0") == "r1/panda_link0"


def test_runtime_set_is_what_the_issue_requires() -> None:
    for name in ("horizon", "model", "nonlinear_preset", "tolerance", "payload.mass",
                 "payload.com", "payload.inertia", "planes", "rate"):
        assert name in RUNTIME_PARAMETERS
    for name in ("robot.urdf_path", "end_effector_frame", "frame_prefix", "base_frame"):
        assert name not in RUNTIME_PARAMETERS


def test_every_parameter_is_documented_with_a_range_when_numeric() -> None:
    table = parameter_table_markdown()
    for spec in PARAMETERS:
        assert spec.description and f"`{spec.name}`" in table
        if isinstance(spec.default, float):
            assert spec.range is not None, spec.name


def test_node_docs_list_the_current_parameter_table(repo_root) -> None:
    """docs/NODE.md embeds parameter_table_markdown(): regenerate it when a parameter changes."""
    assert parameter_table_markdown() in (repo_root / "docs" / "NODE.md").read_text()


def test_params_files_layer_like_several_params_file_arguments(tmp_path) -> None:
    """A later file wins for every parameter it sets, even when it sets the default back."""
    a, b = tmp_path / "a.yaml", tmp_path / "b.yaml"
    a.write_text("/**:\n  ros__parameters:\n    horizon: 0.25\n    rate: 20.0\n")
    b.write_text("/**:\n  ros__parameters:\n    horizon: 0.15\n")
    both = NodeConfig.from_yaml_files([a, b])
    assert (both.horizon, both.rate) == (0.15, 20.0)
    assert NodeConfig.from_yaml_files([b, a]).horizon == 0.25
    assert NodeConfig.from_yaml_files([]) == NodeConfig()


def test_malformed_params_file_is_a_one_line_error(tmp_path) -> None:
    bad = tmp_path / "bad.yaml"
    bad.write_text("/**:\n  ros__parameters:\n    horizon: [0.1\n")
    with pytest.raises(ConfigError) as info:
        NodeConfig.from_yaml(bad)
    assert "\n" not in str(info.value)
