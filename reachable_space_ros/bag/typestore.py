"""A rosbags Typestore for ROS 2 Jazzy plus the reachable_space_msgs types.

The custom messages are registered from the *installed* interface files
(`<prefix>/share/reachable_space_msgs/msg/*.msg`), i.e. the very files rosidl built the
Python classes and the RIHS01 type hashes from, so rosbags' CDR (de)serializer and
`hash_rihs01` agree with the live graph and with `<prefix>/share/.../msg/*.json`.
"""
from __future__ import annotations

import json
import os
import sys
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

from rosbags.typesys import Stores, get_types_from_msg, get_typestore
from rosbags.typesys.store import Typestore

from reachable_space_ros.core.errors import ReachableSpaceError

MSGS_PACKAGE = "reachable_space_msgs"
POLYTOPE_TYPE = f"{MSGS_PACKAGE}/msg/ReachablePolytope"
POLYTOPE_ARRAY_TYPE = f"{MSGS_PACKAGE}/msg/ReachablePolytopeArray"
PLANES_TYPE = f"{MSGS_PACKAGE}/msg/EnvironmentPlanes"
JOINT_STATE_TYPE = "sensor_msgs/msg/JointState"
TF_TYPE = "tf2_msgs/msg/TFMessage"
ROBOT_DESCRIPTION_TYPE = "std_msgs/msg/String"
DIAGNOSTICS_TYPE = "diagnostic_msgs/msg/DiagnosticArray"
MARKER_ARRAY_TYPE = "visualization_msgs/msg/MarkerArray"


class TypestoreError(ReachableSpaceError, RuntimeError):
    """The message package's installed interface files cannot be found or parsed."""


def _prefix_candidates() -> list[Path]:
    """Install prefixes to look in: AMENT_PREFIX_PATH, the interpreter's, the msg module's."""
    found = [Path(p) for p in os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep) if p]
    found += [Path(sys.prefix), Path(sys.base_prefix)]
    try:
        import reachable_space_msgs  # noqa: PLC0415  (only to locate its install prefix)

        found += list(Path(reachable_space_msgs.__file__).resolve().parents)
    except ImportError:
        pass
    return found


@lru_cache(maxsize=1)
def msgs_share_dir() -> Path:
    """`<prefix>/share/reachable_space_msgs` of the installed message package."""
    for prefix in _prefix_candidates():
        share = prefix / "share" / MSGS_PACKAGE
        if (share / "msg").is_dir():
            return share
    raise TypestoreError(
        f"cannot find share/{MSGS_PACKAGE}/msg in any install prefix; build and source the "
        f"{MSGS_PACKAGE} package (AMENT_PREFIX_PATH)"
    )


def installed_msg_files() -> dict[str, Path]:
    """Full type name -> installed .msg file of every reachable_space_msgs message."""
    msg_dir = msgs_share_dir() / "msg"
    files = {f"{MSGS_PACKAGE}/msg/{p.stem}": p for p in sorted(msg_dir.glob("*.msg"))}
    if not files:
        raise TypestoreError(f"no .msg files in {msg_dir}")
    return files


def rosidl_type_hashes() -> dict[str, str]:
    """Type name -> RIHS01 hash that rosidl generated at build (share/.../msg/*.json)."""
    hashes: dict[str, str] = {}
    for path in sorted((msgs_share_dir() / "msg").glob("*.json")):
        data = json.loads(path.read_text())
        own = f"{MSGS_PACKAGE}/msg/{path.stem}"
        for entry in data.get("type_hashes", []):
            if entry["type_name"] == own:
                hashes[own] = entry["hash_string"]
    return hashes


@lru_cache(maxsize=1)
def typestore() -> Typestore:
    """The ROS2_JAZZY typestore with reachable_space_msgs registered (cached, shared)."""
    store = get_typestore(Stores.ROS2_JAZZY)
    types: dict = {}
    for name, path in installed_msg_files().items():
        types.update(get_types_from_msg(path.read_text(), name))
    store.register(types)
    return store


@dataclass(frozen=True)
class TypeInfo:
    """What a bag connection needs for a message type: its ros2msg text and RIHS01 hash."""

    name: str
    msgdef: str
    rihs01: str


def type_info(name: str) -> TypeInfo:
    """The concatenated ros2msg definition (as Foxglove decodes it) and the RIHS01 hash."""
    store = typestore()
    if name not in store.types:
        raise TypestoreError(f"unknown message type {name!r}")
    msgdef, _ = store.generate_msgdef(name, ros_version=2)
    return TypeInfo(name, msgdef, store.hash_rihs01(name))
