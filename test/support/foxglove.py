"""Decoding MCAP files with Foxglove's own libraries (tools/foxglove_decode, node + npm).

``foxglove_decode(paths)`` runs tools/foxglove_decode/decode_mcap.mjs (@mcap/core,
@foxglove/rosmsg, @foxglove/rosmsg2-serialization, fzstd) and returns its JSON summary per file.
The npm packages are installed from the registry on first use (``npm ci``, pinned by
package-lock.json); without node/npm the caller's test fails with how to install them (.ci/run
installs them).
"""
from __future__ import annotations

import json
import shutil
import subprocess
from pathlib import Path

import pytest

DECODER = Path(__file__).resolve().parents[2] / "tools" / "foxglove_decode"


def ensure_node_packages() -> None:
    """node, npm and the pinned packages of tools/foxglove_decode (npm ci when missing)."""
    if shutil.which("node") is None or shutil.which("npm") is None:
        pytest.fail("node and npm are needed to decode with Foxglove's libraries: "
                    "apt-get install nodejs npm (.ci/run does)")
    if not (DECODER / "node_modules" / "@foxglove" / "rosmsg2-serialization").is_dir():
        proc = subprocess.run(["npm", "ci", "--no-audit", "--no-fund"], cwd=DECODER,
                              capture_output=True, text=True, timeout=600)
        assert proc.returncode == 0, proc.stdout[-2000:] + proc.stderr[-2000:]


def foxglove_decode(paths: list[Path]) -> list[dict]:
    """Foxglove's reading of every message of these MCAP files (decode_mcap.mjs's summary)."""
    ensure_node_packages()
    proc = subprocess.run(["node", str(DECODER / "decode_mcap.mjs"), *map(str, paths)],
                          capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr[-3000:]
    return json.loads(proc.stdout)


def check_robot_topics(summary: dict) -> None:
    """The bag shows the robot: URDF (latched), /tf + /tf_static covering every URDF link."""
    topics = summary["topics"]
    for topic in ("/robot_description", "/tf_static", "/tf", "/joint_states"):
        assert topics.get(topic, {}).get("count", 0) > 0, (topic, topics.get(topic))
    for topic in ("/robot_description", "/tf_static"):
        qos = topics[topic]["metadata"]["offered_qos_profiles"]
        assert "durability: transient_local" in qos and "reliability: reliable" in qos, qos
    links = summary["urdfLinks"]
    assert summary["robotDescription"] > 0 and links
    children = set(summary["tf"]) | set(summary["tfStatic"])
    # Every URDF link is a TF child but the root (the fixed frame everything hangs from).
    assert len(set(links) - children) == 1, set(links) - children
    for topic, entry in topics.items():
        assert entry["failed"] == 0, (topic, entry.get("error"))
        assert entry["nonFinite"] == 0, topic
        assert entry["encoding"] == "ros2msg" and entry["messageEncoding"] == "cdr", topic
