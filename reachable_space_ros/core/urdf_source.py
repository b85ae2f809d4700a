"""URDF text -> Pinocchio model, with the facts Pinocchio's parser drops or refuses.

`read_urdf(urdf_path=None, urdf_xml=None) -> UrdfSource` reads the XML once and, before Pinocchio
parses it:

- **continuous joints** (Pinocchio: nq = 2 (cos, sin), nv = 1) become revolute joints whose
  position limits are recorded as infinite (``continuous``); their dynamics are the same, and
  every configuration vector of the rest of the package stays one angle per joint (nq = nv);
- **mimic joints** (``<mimic joint=...>``, e.g. the Panda's second finger) are listed in
  ``mimic`` so the model locks them by default;
- **missing limits**: a revolute/prismatic/continuous joint without ``effort`` or ``velocity``
  (or with 0) is listed in ``missing_effort`` / ``missing_velocity`` and given 0 so that the
  parser accepts it; `RobotModel` refuses to control such a joint unless the value comes from
  ``effort_limits`` / ``velocity_limits`` (by joint name).
"""
from __future__ import annotations

import os
import xml.etree.ElementTree as ET
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from .errors import ModelError
from .robot_catalog import resolve_urdf_path

__all__ = ["UrdfSource", "read_urdf", "CONTINUOUS_BOUND"]

# Stand-in position bound given to continuous joints for the parser; replaced by +-inf.
CONTINUOUS_BOUND = 1.0e4
_LIMITED_TYPES = ("revolute", "prismatic", "continuous")


@dataclass(frozen=True)
class UrdfSource:
    """A parsed URDF: the Pinocchio model (continuous joints made revolute) and its notes."""

    model: pin.Model
    xml: str                   # the XML Pinocchio parsed (continuous joints rewritten)
    path: str | None           # the file, when read from one (mesh paths resolve from it)
    continuous: frozenset[str]
    mimic: frozenset[str]
    missing_effort: frozenset[str]
    missing_velocity: frozenset[str]


def _positive(text: str | None) -> bool:
    try:
        return text is not None and float(text) > 0.0
    except ValueError:
        return False


def _rewrite(root: ET.Element) -> tuple[set[str], set[str], set[str], set[str]]:
    continuous: set[str] = set()
    mimic: set[str] = set()
    no_effort: set[str] = set()
    no_velocity: set[str] = set()
    for joint in root.iter("joint"):
        name, kind = joint.get("name", ""), joint.get("type", "")
        if joint.find("mimic") is not None:
            mimic.add(name)
        if kind not in _LIMITED_TYPES:
            continue
        limit = joint.find("limit")
        if limit is None:
            limit = ET.SubElement(joint, "limit")
        for attr, missing in (("effort", no_effort), ("velocity", no_velocity)):
            if not _positive(limit.get(attr)):
                missing.add(name)
                limit.set(attr, "0")
        if kind == "continuous":
            continuous.add(name)
            joint.set("type", "revolute")
            limit.set("lower", repr(-CONTINUOUS_BOUND))
            limit.set("upper", repr(CONTINUOUS_BOUND))
    return continuous, mimic, no_effort, no_velocity


def read_urdf(urdf_path: str | None = None, urdf_xml: str | None = None) -> UrdfSource:
    """Read and parse a URDF file (a path or a package:// URI) or XML string (exactly one);
    ModelError when unusable.
    """
    if (urdf_path is None) == (urdf_xml is None):
        raise ModelError("give exactly one of urdf_path or urdf_xml")
    if urdf_path is not None:
        urdf_path = resolve_urdf_path(urdf_path)
        if not os.path.isfile(urdf_path):
            raise ModelError(f"URDF file not found: {urdf_path}")
        try:
            with open(urdf_path, encoding="utf-8") as fh:
                urdf_xml = fh.read()
        except (OSError, UnicodeDecodeError) as exc:
            raise ModelError(f"cannot read URDF {urdf_path}: {exc}") from exc
    assert urdf_xml is not None
    try:
        root = ET.fromstring(urdf_xml)
    except ET.ParseError as exc:
        raise ModelError(f"cannot parse URDF: {exc}") from exc
    if root.tag != "robot":
        raise ModelError(f"cannot parse URDF: the root element is <{root.tag}>, not <robot>")
    if not root.get("name"):
        root.set("name", "robot")  # urdfdom refuses a nameless robot
    continuous, mimic, no_effort, no_velocity = _rewrite(root)
    xml = ET.tostring(root, encoding="unicode")
    try:
        model = pin.buildModelFromXML(xml)
    except Exception as exc:  # pinocchio raises plain RuntimeError/ValueError
        first = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
        raise ModelError(f"cannot parse URDF: {first}") from exc
    for name in continuous:
        if model.existJointName(name):
            jid = model.getJointId(name)
            k = model.joints[jid].idx_q
            lo, hi = np.array(model.lowerPositionLimit), np.array(model.upperPositionLimit)
            lo[k], hi[k] = -np.inf, np.inf
            model.lowerPositionLimit, model.upperPositionLimit = lo, hi
    return UrdfSource(model=model, xml=xml, path=urdf_path, continuous=frozenset(continuous),
                      mimic=frozenset(mimic), missing_effort=frozenset(no_effort),
                      missing_velocity=frozenset(no_velocity))
